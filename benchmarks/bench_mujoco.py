"""The two-palm squeeze on MuJoCo's flexcomp, for speed comparisons only (the benchmark
extra ``mujoco``: ``.venv/bin/pip install -e '.[mujoco]'``; nothing else imports it).

    python benchmarks/bench_mujoco.py

Without the extra it says so in one line and measures nothing.

The object is a ``type="grid"`` flexcomp box of n x n x n vertices (n = 3 or 5), the
same size and mass as the particle cube, with linear FEM elasticity (``<elasticity>``,
Young's modulus E, Poisson ratio ``POISSON``) on the grid's tetrahedra. The palms are two
thin boxes on x slide joints driven by motors (force control, with joint damping), both
children of a "lift" body, a stiff position servo on a z slide that follows the same
minimum-jerk profile as the rig's lift. Ground, palms and object collide with friction
``FRICTION``; palms and ground do not.

E is the *nominal* modulus of the particle lattice: its exact static stiffness D read as
a bar, E = D L / A (``softgrasp.experiments.baselines.estimated_modulus_pa``). The static stiffness
MuJoCo gives for that E is measured without gravity from the palm travel between two
squeeze forces, so the two models' D can be compared like for like.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

from optional_extras import missing_extra

from softgrasp.envs.physics.base import lift_profile

SIDE_M = 0.04
MASS_KG = 0.05
FRICTION = 0.5
POISSON = 0.25  # a Cauchy central-force lattice's own Poisson ratio
PALM_HALF_M = (0.004, 0.04, 0.03)  # half sizes of a palm box
PALM_MASS_KG = 0.05
PALM_DAMPING_N_S_PER_M = 2.0
VERTEX_RADIUS_M = 0.001
DT_S = 1e-4
# The lift is a stiff position servo on a z slide (a mocap body would move the palms
# without a velocity, so their friction would not carry the object up).
LIFT_MASS_KG = 0.1
LIFT_KP_N_PER_M = 2e4
LIFT_KV_N_S_PER_M = 2 * math.sqrt(LIFT_KP_N_PER_M * (LIFT_MASS_KG + 2 * PALM_MASS_KG))
RAMP_S, SETTLE_S, LIFT_S, HOLD_S, LIFT_M = 0.1, 0.15, 0.4, 0.2, 0.05
CLEARANCE_M = 0.002
# Squeeze forces of the static stiffness reading (gravity off), N.
STIFFNESS_FORCES_N = (0.2, 0.4)
STIFFNESS_HOLD_S = 0.4


def model_xml(n: int, young_pa: float, gravity: bool = True) -> str:
    sp = SIDE_M / (n - 1)
    px = SIDE_M / 2 + PALM_HALF_M[0] + CLEARANCE_M
    hx, hy, hz = PALM_HALF_M
    g = "0 0 -9.81" if gravity else "0 0 0"
    palm = ('<body name="palm{i}" pos="{x} 0 {z}" gravcomp="1">'
            '<joint name="p{i}" type="slide" axis="1 0 0"'
            f' damping="{PALM_DAMPING_N_S_PER_M}"/><geom type="box" size="{hx} {hy} {hz}"'
            f' mass="{PALM_MASS_KG}" contype="2" conaffinity="1" friction="{FRICTION}"/></body>')
    return f"""
<mujoco>
  <option timestep="{DT_S}" gravity="{g}"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1" contype="2" conaffinity="1" friction="{FRICTION}"/>
    <body name="lift" pos="0 0 0" gravcomp="1">
      <joint name="lz" type="slide" axis="0 0 1"/>
      <geom type="sphere" size="0.001" mass="{LIFT_MASS_KG}" contype="0" conaffinity="0"/>
      {palm.format(i=0, x=-px, z=SIDE_M / 2 + VERTEX_RADIUS_M)}
      {palm.format(i=1, x=px, z=SIDE_M / 2 + VERTEX_RADIUS_M)}
    </body>
    <flexcomp name="obj" type="grid" count="{n} {n} {n}" spacing="{sp} {sp} {sp}"
              pos="0 0 {SIDE_M / 2 + VERTEX_RADIUS_M}" dim="3" mass="{MASS_KG}"
              radius="{VERTEX_RADIUS_M}">
      <edge equality="false"/>
      <elasticity young="{young_pa}" poisson="{POISSON}" damping="0"/>
      <contact condim="3" friction="{FRICTION}" selfcollide="none" contype="1"
               conaffinity="2"/>
    </flexcomp>
  </worldbody>
  <actuator>
    <motor joint="p0" gear="1"/>
    <motor joint="p1" gear="-1"/>
    <position joint="lz" kp="{LIFT_KP_N_PER_M}" kv="{LIFT_KV_N_S_PER_M}"/>
  </actuator>
</mujoco>"""


@dataclass(frozen=True)
class MujocoTrial:
    outcome: str
    risen_m: float
    steady_force_n: float
    wall_s: float
    steps: int


class FlexSqueeze:
    """One MuJoCo model of the rig and its state."""

    def __init__(self, n: int, young_pa: float, gravity: bool = True) -> None:
        import mujoco

        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(model_xml(n, young_pa, gravity))
        self.data = mujoco.MjData(self.model)
        self.n = n

    def run(self, seconds: float, force_n: float | None = None, ramp_from: float = 0.0,
            t_ramp0: float = 0.0, lift: tuple[float, float] | None = None) -> int:
        """Step ``seconds``: motors at the ramped force, mocap on the lift profile."""
        m, d = self.model, self.data
        steps = int(math.ceil(seconds / m.opt.timestep - 1e-9))
        for _ in range(steps):
            if force_n is not None:
                s = min(max((d.time - t_ramp0) / RAMP_S, 0.0), 1.0)
                d.ctrl[:2] = ramp_from + (force_n - ramp_from) * s
            if lift is not None:
                d.ctrl[2] = float(lift_profile(d.time - lift[0], LIFT_M, lift[1]))
            self.mj.mj_step(m, d)
        return steps

    def lowest_z(self) -> float:
        return float(self.data.flexvert_xpos[:, 2].min())

    def face_gap(self) -> float:
        """Mean x of the +x face vertices minus that of the -x face: the object's own
        compression, without the contacts' penetration."""
        x = self.data.flexvert_xpos[:, 0]
        x0 = self.model.flex_vert0[:, 0] if self.model.flex_vert0.size else x
        lo, hi = x0 <= x0.min() + 1e-9, x0 >= x0.max() - 1e-9
        return float(x[hi].mean() - x[lo].mean())

    def palm_gap(self) -> float:
        d = self.data
        return float(d.xpos[self.model.body("palm1").id, 0] - d.xpos[self.model.body("palm0").id, 0]
                     - 2 * PALM_HALF_M[0])


def squeeze_trial(n: int, young_pa: float, force_n: float) -> MujocoTrial:
    """Settle, squeeze (ramp + settle), lift h in LIFT_S, hold; dropped/slipped/success."""
    t0 = time.perf_counter()
    rig = FlexSqueeze(n, young_pa)
    steps = rig.run(0.05)
    t_squeeze = rig.data.time
    steps += rig.run(RAMP_S + SETTLE_S, force_n, 0.0, t_squeeze)
    steady = float(rig.data.actuator_force[0])
    before = rig.lowest_z()
    steps += rig.run(LIFT_S + HOLD_S, force_n, 0.0, t_squeeze, (rig.data.time, LIFT_S))
    risen = rig.lowest_z() - before
    trail = LIFT_M - risen
    outcome = ("dropped" if risen < 0.5 * LIFT_M else "slipped" if trail > 0.005 else "success")
    return MujocoTrial(outcome, risen, steady, time.perf_counter() - t0, steps)


def oracle_label(n: int, young_pa: float):
    """F* of the flexcomp cube by the oracle's own search
    (``softgrasp.envs.rig.oracle.iterative_lifting``,
    default settings, one trial at a time), and its wall seconds. MuJoCo's trial has no
    crush, so the scan above F* runs to the cap."""
    from softgrasp.envs.physics.base import lift_peak_accel_m_s2
    from softgrasp.envs.rig.oracle import OracleSettings, coulomb_force_n, iterative_lifting
    from softgrasp.envs.rig.trial import GraspOutcome

    cfg = OracleSettings()
    accel = lift_peak_accel_m_s2(LIFT_M, LIFT_S)
    start = cfg.start_fraction * coulomb_force_n(FRICTION, mass_kg=MASS_KG, accel_m_s2=accel)

    def run(forces: list[float]) -> list[GraspOutcome]:
        out = []
        for f in forces:
            t = squeeze_trial(n, young_pa, f)
            out.append(GraspOutcome(t.outcome, f, "force", t.steady_force_n, math.nan,
                                    t.risen_m, math.nan, t.wall_s, t.steps * DT_S))
        return out

    t0 = time.perf_counter()
    res = iterative_lifting(run, cfg, 1, start, cfg.max_force_n)
    return res, time.perf_counter() - t0


def steps_per_s(n: int, young_pa: float, seconds: float = 0.05) -> float:
    """Steps/s resting on the ground then squeezed at 1 N (contacts on)."""
    rig = FlexSqueeze(n, young_pa)
    rig.run(0.05)
    rig.run(0.05, 1.0, 0.0, rig.data.time)
    t0 = time.perf_counter()
    steps = rig.run(seconds, 1.0)
    return steps / (time.perf_counter() - t0)


def static_stiffness_n_per_m(n: int, young_pa: float) -> tuple[float, float]:
    """D = delta F / delta x between the two ``STIFFNESS_FORCES_N``, gravity off: x the
    object's own face gap, and the palm gap (contacts in series)."""
    rig = FlexSqueeze(n, young_pa, gravity=False)
    faces, palms = [], []
    f_prev = 0.0
    for f in STIFFNESS_FORCES_N:
        rig.run(RAMP_S + STIFFNESS_HOLD_S, f, f_prev, rig.data.time)
        faces.append(rig.face_gap())
        palms.append(rig.palm_gap())
        f_prev = f
    df = STIFFNESS_FORCES_N[1] - STIFFNESS_FORCES_N[0]
    return df / (faces[0] - faces[1]), df / (palms[0] - palms[1])


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split())
                            ).parse_args(argv)
    why = missing_extra("mujoco", "mujoco", "bench_mujoco.py")
    if why:
        print(why, file=sys.stderr)
        return 1
    from softgrasp.envs.model.lattice import discretize
    from softgrasp.envs.model.objects import ObjectSpec
    from softgrasp.envs.model.stiffness import static_stiffness_n_per_m as exact_d

    spec = ObjectSpec("box", (SIDE_M,) * 3, MASS_KG, 500.0, friction=FRICTION)
    d3 = exact_d(discretize(spec, alpha_m=0.02))
    young = d3 * SIDE_M / SIDE_M**2
    print(f"nominal E from the 3x3x3 particle lattice (k = 500 N/m, D = {d3:.1f} N/m):"
          f" {young:.0f} Pa")
    for n in (3, 5):
        alpha = SIDE_M / (n - 1)
        d_particle = exact_d(discretize(spec, alpha_m=alpha))
        d_mj = static_stiffness_n_per_m(n, young)
        trial = squeeze_trial(n, young, 1.0)
        print(f"{n}x{n}x{n}: particles D {d_particle:.1f} N/m (k = 500), MuJoCo D {d_mj:.1f} N/m"
              f" (E = {young:.0f} Pa); {steps_per_s(n, young):.0f} steps/s;"
              f" trial at 1 N: {trial.outcome}, risen {trial.risen_m * 1e3:.1f} mm,"
              f" {trial.wall_s:.2f} s wall, {trial.steps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
