"""The probe's two slopes against the static solve of the same object (docs/generic_objects.md).

    python benchmarks/bench_force_curve.py [--curve-strain 0.1]

A 4 cm cube and a 5 cm sphere (E = 200 kPa) without a law and with strain stiffening,
probed on the particle backend with ``ProbeSettings(curve_strain=...)``. Truths, from
``stiffness.secant_stiffness_n_per_m`` (the static solve, which takes the stiffening law):
D_s and D_l against the static tangent over the probe's own first and top four
compressions, the knee's compression against the springs' knee strain. A sphere
stiffens without any law: its contact area grows as it is squeezed (Hertz).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import (  # noqa: E402
    secant_stiffness_n_per_m,
    static_stiffness_n_per_m,
)
from softgrasp.envs.physics.particles.backend import ParticleBackend  # noqa: E402
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability  # noqa: E402

E_PA = 2e5
OBJECTS = {
    "cube": {"shape": "box", "size_m": (0.04,) * 3, "mass_kg": 0.064,
             "lattice_spacing_m": 0.01},
    "sphere": {"shape": "sphere", "size_m": (0.05,) * 3, "mass_kg": 0.065,
               "lattice_spacing_m": 0.05 / 6},
}
LAWS = {"linear": {}, "e_s 2%, r 4": {"stiffening_strain": 0.02, "stiffening_ratio": 4.0},
        "e_s 4%, r 3": {"stiffening_strain": 0.04, "stiffening_ratio": 3.0}}


def _row(name: str, law: str, curve_strain: float) -> str:
    spec = ObjectSpec(**OBJECTS[name], youngs_modulus_pa=E_PA, friction=0.6, **LAWS[law])
    lattice = discretize(spec)
    start = time.perf_counter()
    probe = measure_deformability(ParticleBackend(), spec, ProbeSettings(
        curve_strain=curve_strain), lattice)[0]
    wall = time.perf_counter() - start
    c, width = probe.curve, float(spec.size_m[0])
    x = c.displacements_m
    low, high = _tangent(lattice, x[0], x[3]), _tangent(lattice, x[-4], x[-1])
    knee = LAWS[law].get("stiffening_strain")
    return (f"| {name} | {law} | {static_stiffness_n_per_m(lattice):,.0f} |"
            f" {probe.deformability_n_per_m:,.0f} | {_strains(x[:4], width)} | {low:,.0f} |"
            f" {c.small_strain_n_per_m:,.0f} ({c.small_strain_n_per_m / low - 1:+.1%}) |"
            f" {_strains(x[-4:], width)} | {high:,.0f} |"
            f" {c.large_strain_n_per_m:,.0f} ({c.large_strain_n_per_m / high - 1:+.1%}) |"
            f" {c.stiffening:.2f} | {100 * c.knee_m / width:.2f}%"
            f"{f' ({100 * knee:.0f}%)' if knee else ''} | {wall:.1f} |")


def _tangent(lattice, a: float, b: float) -> float:
    """The static force's slope between compressions a and b, N/m."""
    a, b = float(a), float(b)
    return (secant_stiffness_n_per_m(lattice, b) * b
            - secant_stiffness_n_per_m(lattice, a) * a) / (b - a)


def _strains(x, width: float) -> str:
    return f"{100 * x[0] / width:.2f}-{100 * x[-1] / width:.2f}%"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--curve-strain", type=float, default=0.1)
    args = p.parse_args(argv)
    measure_deformability(ParticleBackend(), ObjectSpec(**OBJECTS["cube"],
                          youngs_modulus_pa=E_PA))  # compile the kernel outside the timing
    print(f"curve_strain = {args.curve_strain}; E = {E_PA:g} Pa; D in N/m; wall: one probe, s")
    print("| object | law | static D at rest | probe D (line) | first 4 points' strain |"
          " static tangent there | D_s (vs it) | top 4 points' strain | static tangent there |"
          " D_l (vs it) | D_l / D_s | knee strain (law's) | wall |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in OBJECTS:
        for law in LAWS:
            print(_row(name, law, args.curve_strain), flush=True)


if __name__ == "__main__":
    main()
