"""Accuracy of the friction (slip) probe against the spec's true friction (particle backend).

Per family draw, ``softgrasp.envs.rig.probes.measure_friction`` (batch 1) is scored by |mu_hat / mu
- 1|:
median, p90, max, the share above 5% and 10%, and the wall time per probe. ``before`` is the
probe's old settings (max_friction 2, a 0.2 s lift, 6 readings, every reading kept; weighed
on approach as today, not at rest as it was); ``default`` is today's (a firmer squeeze, a
0.8 s lift, readings with contact kept). The settings were chosen on ``train_friction``
objects only; the other families are reported, not tuned on.

    .venv/bin/python benchmarks/bench_friction_probe.py            # 60 objects per family
    .venv/bin/python benchmarks/bench_friction_probe.py --n 20
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.envs.model.families import load_family
from softgrasp.envs.rig.probes import FrictionProbeSettings, measure_friction  # noqa: E402
from softgrasp.envs.rig.setup import RigSetup  # noqa: E402

FAMILIES = (("train_friction", 0), ("unseen_friction", 1), ("household_train", 0),
            ("household_unseen", 1))
VARIANTS = {"before": replace(FrictionProbeSettings(), max_friction=2.0, lift_duration_s=0.2,
                              samples=6, force_tolerance=1e9, min_ground_fraction=0.0),
            "default": FrictionProbeSettings()}


def run(family: str, seed: int, n: int, cfg: FrictionProbeSettings) -> tuple[np.ndarray, float]:
    fam = load_family(family)
    rng = np.random.default_rng(seed)
    specs = [fam.sample(rng) for _ in range(n)]
    rig = RigSetup("particles")
    errs, t0 = [], time.perf_counter()
    for spec in specs:
        backend = rig.make_backend()
        try:
            (mu,) = measure_friction(backend, spec, cfg)
        finally:
            backend.close()
        errs.append(mu / spec.friction - 1.0)
    return np.asarray(errs), (time.perf_counter() - t0) / n


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=60, help="objects per family")
    args = p.parse_args(argv)
    print("| family | probe | n | median abs err | p90 | max | > 5% | > 10% | s/probe |")
    print("|---|---|---|---|---|---|---|---|---|")
    for family, seed in FAMILIES:
        for name, cfg in VARIANTS.items():
            e, dt = run(family, seed, args.n, cfg)
            a = np.abs(e)
            print(f"| {family} | {name} | {len(a)} | {np.median(a):.2%} | "
                  f"{np.percentile(a, 90):.2%} | {a.max():.1%} | {np.mean(a > 0.05):.0%} | "
                  f"{np.mean(a > 0.10):.0%} | {dt:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
