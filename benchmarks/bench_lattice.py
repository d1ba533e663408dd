"""How long the paper's discretization takes: particles, springs and seconds per shape.

    python benchmarks/bench_lattice.py [--repeats 5] [--out results/bench_lattice.txt]

Each time is the median of ``--repeats`` runs of ``discretize`` (and, separately, of the
tetrahedral export that PyBullet loads), measured one after another in this process.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import OBJECTS_DIR, ObjectSpec

PEAR = str(OBJECTS_DIR / "meshes" / "pear.obj")
CASES = [
    # (label, spec, alpha_m or None for the density rule)
    ("4 cm cube", ObjectSpec("box", (0.04,) * 3, 0.1, 500.0), 0.01),
    ("4 cm cube", ObjectSpec("box", (0.04,) * 3, 0.1, 500.0), 0.005),
    ("4 cm cube, density rule", ObjectSpec("box", (0.04,) * 3, 0.1, 500.0), None),
    ("10 cm sphere", ObjectSpec("sphere", (0.1,) * 3, 0.5, 500.0), 0.005),
    ("4x8 cm cylinder", ObjectSpec("cylinder", (0.04, 0.08, 0.04), 0.1, 500.0), 0.005),
    ("4x8 cm capsule", ObjectSpec("capsule", (0.04, 0.08, 0.04), 0.1, 500.0), 0.005),
    ("4x6x8 cm ellipsoid", ObjectSpec("ellipsoid", (0.04, 0.06, 0.08), 0.1, 500.0), 0.005),
    ("5x5x6 cm mesh (pear.obj)", ObjectSpec("mesh", (0.05, 0.05, 0.06), 0.1, 500.0,
                                            mesh_path=PEAR), 0.005),
]
MAX_PARTICLES = 20_000


def _median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()

    header = f"{'shape':<26} {'alpha mm':>8} {'particles':>9} {'springs':>8} " \
             f"{'tets':>7} {'discretize s':>12} {'vtk export s':>12}"
    rows = [header, "-" * len(header)]
    with tempfile.TemporaryDirectory() as tmp:
        for label, spec, alpha in CASES:
            lat = discretize(spec, alpha_m=alpha, max_particles=MAX_PARTICLES)
            t_disc = _median_s(
                lambda s=spec, a=alpha: discretize(s, alpha_m=a, max_particles=MAX_PARTICLES),
                args.repeats,
            )
            vtk = Path(tmp) / "lattice.vtk"
            t_vtk = _median_s(lambda lat=lat, v=vtk: lat.to_vtk_tetra(v), args.repeats)
            rows.append(
                f"{label:<26} {lat.alpha_m * 1e3:>8.2f} {lat.num_particles:>9d} "
                f"{lat.num_springs:>8d} {len(lat.tetrahedra()):>7d} {t_disc:>12.4f} "
                f"{t_vtk:>12.4f}"
            )
            print(rows[-1] if len(rows) > 3 else "\n".join(rows), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
