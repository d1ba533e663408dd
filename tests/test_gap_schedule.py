"""The damping probe's gap schedule in one kernel call is the step-by-step loop, bit for bit
(envs/physics/particles/gap_schedule.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from softgrasp.envs.model.families import load_family
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.damping_probe import DampingProbeSettings, measure_damping
from softgrasp.envs.rig.probes import ProbeSettings

DAMPED = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, 0.05, friction=0.5)
UNDAMPED = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, friction=0.5)
# Recorded from the step-by-step loop at commit 97f7059, before the schedule existed:
# (damping, its standard error, the model's R^2, the stiffness, the probe's time) as hex.
RECORDED = {
    UNDAMPED: ("0x1.22fe638b9c052p-7", "0x1.838efa554c451p-8", "0x1.fffff98f15df1p-1",
               "0x1.2f6d5b378c533p+13", "0x1.0a7c854daf4bbp+0"),
    DAMPED: ("0x1.ed5bfe45537edp-1", "0x1.c87e11a93bf33p-10", "0x1.fffffffe6e30dp-1",
             "0x1.2f6ae7dab2347p+13", "0x1.0a5e517946e3ap+0"),
}


def _fields(result) -> list:
    """Every field but the wall time, arrays as bytes: equal means bit for bit."""
    out = []
    for f in dataclasses.fields(result):
        if f.name == "wall_time_s":
            continue
        v = getattr(result, f.name)
        out.append(v.tobytes() if isinstance(v, np.ndarray) else
                   float(v).hex() if isinstance(v, float) else v)
    return out


@pytest.mark.parametrize("spec", [DAMPED, UNDAMPED])
def test_probe_reproduces_the_recorded_step_by_step_values(spec):
    (res,) = measure_damping(ParticleBackend(1), spec, ProbeSettings())
    got = (res.damping_n_s_per_m, res.stderr_n_s_per_m, res.model_r_squared,
           res.stiffness_n_per_m, res.probe_time_s)
    assert [float(v).hex() for v in got] == list(RECORDED[spec])


@pytest.mark.parametrize("spec", [DAMPED, UNDAMPED])
def test_the_recorded_values_are_the_objects_physics(spec):
    # Beside the bits, a derivation that does not come from the code: the probe reads the
    # lattice's damping D mu / k (envs/rig/damping_probe.py) within the 10% that
    # tests/test_damping_probe.py allows, or no measurable damping when mu = 0; its
    # stiffness is the lattice's exact static D within 10%, on a fit that explains the force.
    damping, stderr, r_squared, stiffness, probe_s = (float.fromhex(v) for v in RECORDED[spec])
    lat = discretize(spec)
    d = static_stiffness_n_per_m(lat)
    truth = d * spec.spring_damping_n_s_per_m / spec.spring_stiffness_n_per_m
    if truth > 0.0:
        assert damping == pytest.approx(truth, rel=0.10)
        assert stderr < 0.01 * truth
    else:
        assert abs(damping) < DampingProbeSettings().zero_tolerance_n_s_per_m
    assert stiffness == pytest.approx(d, rel=0.10)
    assert r_squared > 0.9999
    assert 0.0 < probe_s < 1.5


@pytest.mark.parametrize(("batch", "damping"), [
    (1, DampingProbeSettings()), (3, DampingProbeSettings()),
    (2, DampingProbeSettings(pool_copies=False)), (1, DampingProbeSettings(lift_height_m=0.0)),
])
def test_fused_schedule_is_the_loop_bit_for_bit(batch, damping):
    spec = load_family("unseen").sample(np.random.default_rng(3))
    runs = []
    for fused in (True, False):
        be = ParticleBackend(batch)
        res = measure_damping(be, spec, ProbeSettings(), damping=damping, fused=fused)
        runs.append(([_fields(r) for r in res], be.positions_m().tobytes(),
                     be.velocities_m_s().tobytes(), be.time_s))
    assert runs[0] == runs[1]


def _schedule(be: ParticleBackend, n: int) -> tuple[np.ndarray, np.ndarray]:
    gap0 = be.sensors().palm_gap_m
    x = 0.002 * np.sin(np.linspace(0.0, 3.0, n))[:, None] * np.ones(be.batch_size)
    return gap0 - x, np.full(n, 0.05)


def test_schedule_in_a_lockstep_pass_is_the_schedule_alone():
    def run(spec):
        be = ParticleBackend(1)
        be.reset(spec)
        t, gap, force = be.follow_gap_schedule(*_schedule(be, 300))
        return t.tobytes(), gap.tobytes(), force.tobytes(), be.positions_m().tobytes()

    specs = [DAMPED, UNDAMPED]
    assert ragged.lockstep_map(run, specs, width=2) == [run(s) for s in specs]


def test_a_refused_command_raises_at_its_step_as_the_loop_does():
    be = ParticleBackend(1)
    be.reset(UNDAMPED)
    gaps, rates = _schedule(be, 50)
    rates[20] = 0.0
    with pytest.raises(ValueError, match="rate_m_s"):
        be.follow_gap_schedule(gaps, rates)
    assert be.time_s == pytest.approx(20 * be.dt_s)
