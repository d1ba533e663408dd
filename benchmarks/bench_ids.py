"""Steps per second of every current id through a CleanRL-style PPO client.

    python benchmarks/bench_ids.py [--scale 1.0] [--write]

The client is tests/cleanrl_style.py: Gymnasium's SyncVectorEnv of 2 envs with NEXT_STEP
autoreset and the generic wrappers, PPO updates included, at each id's defaults
(SqueezeLift with ``grasps_per_episode`` 16, the setting its docstring gives such clients).
A figure counts every env step, reset steps included, over the whole run. ``--write``
stores the table in docs/env_speed.json, from which
``python -m softgrasp.experiments.reporting.publish`` fills the README's environment table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import softgrasp.envs  # noqa: E402
from softgrasp.experiments.provenance import provenance  # noqa: E402
from tests.cleanrl_style import Args, train  # noqa: E402

RUNS = {softgrasp.envs.PARTICLES_ID: ({"grasps_per_episode": 16}, 256),
        softgrasp.envs.ENV_ID_V2: ({"grasps_per_episode": 16}, 32),
        softgrasp.envs.GRIP_PARTICLES_ID: ({}, 400),
        softgrasp.envs.GRIP_ENV_ID: ({}, 200)}
"""id -> (kwargs, env steps at --scale 1): each about a minute on one core."""
OUT = ROOT / "docs" / "env_speed.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="multiplies every run's steps")
    ap.add_argument("--write", action="store_true", help=f"store the table in {OUT.name}")
    args = ap.parse_args()
    rows = {}
    print("| id | kwargs | env steps | steps/s |\n|---|---|---|---|")
    for env_id, (kwargs, steps) in RUNS.items():
        total = max(2 * 8, int(round(steps * args.scale / 16)) * 16)
        out = train(env_id, Args(total_timesteps=total, num_steps=total // 2), **kwargs)
        rows[env_id] = {"kwargs": kwargs, "steps": out["steps"],
                        "steps_per_s": round(out["steps_per_s"], 2),
                        "episodes": len(out["episodic_returns"])}
        print(f"| {env_id} | {kwargs} | {out['steps']} | {out['steps_per_s']:.2f} |",
              flush=True)
    if args.write:
        OUT.write_text(json.dumps({"provenance": provenance(), "ids": rows}, indent=2) + "\n")
        print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
