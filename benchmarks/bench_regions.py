"""Objects of several materials against closed forms and FEM (docs/generic_objects.md;
extra ``fem``).

    python benchmarks/bench_regions.py [--youngs-modulus-pa 2e5]

A 4 cm cube of E (nu = 1/4) and a 5 cm sphere, at several spacings (cells across x), each
with one region: two layers (E and 4E) across or along the squeeze axis against their
series or parallel springs (frictionless plates); a rigid middle layer; a rigid centred
core of half the size against scikit-fem's D of the same core (bonded plates). The rigid
rows also give the lattice's D with a 1000x core, a stand-in for a truly rigid one, over the
default ``RIGID_MODULUS_RATIO``'s. The lattice's D is the exact static solve.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.optional_extras import missing_extra  # noqa: E402
from softgrasp.envs.model.generic import regions  # noqa: E402
from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m  # noqa: E402

POISSON = 0.25
CUBE_M = 0.04
SPHERE_M = 0.05
CELLS_ACROSS = (2, 4, 6, 8)
# Stick-free plates for the static solve: stiff along x, next to nothing along y and z.
FRICTIONLESS = (1e10, 1e-3)
TRULY_RIGID_RATIO = 1000.0
GAPS_M = (0.5e-3, 1e-3, 2e-3)


def _d(shape: str, size: float, e_pa: float, cells: int, region: dict | None,
       plates: tuple = ()) -> float:
    spec = ObjectSpec(shape, (size,) * 3, 0.1, youngs_modulus_pa=e_pa,
                      poisson_ratio=POISSON, lattice_spacing_m=size / cells,
                      regions=None if region is None else (region,))
    return static_stiffness_n_per_m(discretize(spec), *plates)


def _rigid(shape: str, size: float, e_pa: float, cells: int, region: dict,
           plates: tuple = ()) -> tuple:
    """D at the default rigid ratio and at ``TRULY_RIGID_RATIO``."""
    default = regions.RIGID_MODULUS_RATIO
    try:
        regions.RIGID_MODULUS_RATIO = TRULY_RIGID_RATIO
        stiff = _d(shape, size, e_pa, cells, region, plates)
    finally:
        regions.RIGID_MODULUS_RATIO = default
    return _d(shape, size, e_pa, cells, region, plates), stiff


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--youngs-modulus-pa", type=float, default=2e5, help="E, Pa")
    args = ap.parse_args(argv)
    why = missing_extra("skfem", "fem", "bench_regions.py")
    if why:
        print(why, file=sys.stderr)
        return 1
    from softgrasp.envs.model import fem_reference as fem

    e = args.youngs_modulus_pa
    area, half = CUBE_M**2, CUBE_M / 2
    series = 1.0 / (half / (e * area) + half / (4 * e * area))
    parallel = 5 * e * (area / 2) / CUBE_M
    across = {"kind": "layer", "axis": "x", "from_fraction": 0.5, "to_fraction": 1.0,
              "youngs_modulus_pa": 4 * e}
    along = {**across, "axis": "y"}
    print("| object | reference | reference D (N/m) | cells across | lattice D (N/m) |"
          " lattice / reference | 1000x core / default |")
    print("|---|---|---|---|---|---|---|")
    for cells in CELLS_ACROSS:
        d = _d("box", CUBE_M, e, cells, across, FRICTIONLESS)
        print(f"| cube, E and 4E across x | series | {series:,.0f} | {cells} | {d:,.0f} |"
              f" {d / series:.3f} | |")
    for cells in CELLS_ACROSS:
        d = _d("box", CUBE_M, e, cells, along, FRICTIONLESS)
        print(f"| cube, E and 4E along y | parallel | {parallel:,.0f} | {cells} | {d:,.0f} |"
              f" {d / parallel:.3f} | |")
    middle = {"kind": "layer", "axis": "x", "from_fraction": 0.25, "to_fraction": 0.75,
              "rigid": True}
    rigid_series = e * area / half
    for cells in CELLS_ACROSS:
        d, stiff = _rigid("box", CUBE_M, e, cells, middle, FRICTIONLESS)
        print(f"| cube, rigid middle half across x | E A / (L/2), frictionless |"
              f" {rigid_series:,.0f} | {cells} | {d:,.0f} | {d / rigid_series:.3f} |"
              f" {stiff / d:.3f} |")
    core = {"kind": "core", "fraction": 0.5, "rigid": True}
    ratio = regions.RIGID_MODULUS_RATIO
    box_fem = fem.plate_stiffness_n_per_m("box", (CUBE_M,) * 3, e, POISSON, "bonded", 8,
                                          core_fraction=0.5, core_modulus_ratio=ratio)
    for cells in CELLS_ACROSS:
        d, stiff = _rigid("box", CUBE_M, e, cells, core)
        print(f"| cube, rigid core of half its side | FEM bonded, {ratio:g}x core |"
              f" {box_fem:,.0f} | {cells} | {d:,.0f} | {d / box_fem:.3f} | {stiff / d:.3f} |")
    sizes = (SPHERE_M,) * 3
    alone = fem.plate_force_curve_n("sphere", sizes, e, POISSON, "bonded", GAPS_M)
    cored = fem.plate_force_curve_n("sphere", sizes, e, POISSON, "bonded", GAPS_M,
                                    core_fraction=0.5, core_modulus_ratio=ratio)
    gains = ", ".join(f"{g * 1e3:g} mm {c / a:.3f}" for g, a, c in zip(GAPS_M, alone, cored,
                                                                        strict=True))
    for cells in (4, 6, 8, 10):
        plain = _d("sphere", SPHERE_M, e, cells, None)
        d = _d("sphere", SPHERE_M, e, cells, core)
        print(f"| sphere, rigid core of half its radius: D over the sphere alone's |"
              f" FEM bonded gain at {gains} | | {cells} | {d:,.0f} | gain {d / plain:.3f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
