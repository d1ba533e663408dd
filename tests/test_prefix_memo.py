"""Restored prefixes are the simulated ones, bit for bit (envs/physics/particles/prefix_memo.py)."""

from __future__ import annotations

import dataclasses

import numpy as np

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.damping_probe import measure_damping
from softgrasp.envs.rig.oracle import min_grasp_force
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability
from softgrasp.envs.rig.trial import grasp_trial

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, friction=0.5)
SOFT = ObjectSpec("box", (0.03, 0.04, 0.05), 0.04, 200.0, 0.02, friction=0.7)


def _state(be: ParticleBackend) -> tuple:
    return (be.positions_m().tobytes(), be.velocities_m_s().tobytes(), be.time_s,
            be.sensors().palm_force_n.tobytes(), be.sensors().ground_force_n.tobytes())


def _plain(outcomes) -> list:
    return [dataclasses.replace(o, wall_time_s=0.0) for o in outcomes]


def test_oracle_label_with_replayed_prefixes_is_the_simulated_one():
    lat = discretize(CUBE, alpha_m=0.02)
    runs = [min_grasp_force(ParticleBackend(1, replay_prefix=flag), CUBE, lattice=lat)
            for flag in (True, False)]
    assert dataclasses.replace(runs[0], trials=_plain(runs[0].trials)) == dataclasses.replace(
        runs[1], trials=_plain(runs[1].trials))


def test_probes_then_a_grasp_replay_bit_for_bit_and_skip_steps():
    calls = {}
    out = {}
    for flag in (True, False):
        be = ParticleBackend(1, replay_prefix=flag)
        steps = []
        run = be._run_kernel

        def counted(n, run=run, steps=steps):
            steps.append(n)
            run(n)

        be._run_kernel = counted
        probe = measure_deformability(be, SOFT, ProbeSettings())
        damping = measure_damping(be, SOFT, ProbeSettings())
        trial = grasp_trial(be, SOFT, 2.0)
        out[flag] = (probe[0].deformability_n_per_m, damping[0].damping_n_s_per_m,
                     _plain(trial), _state(be))
        calls[flag] = sum(steps)
    assert out[True] == out[False]
    assert calls[True] < calls[False]  # the settles and one closing were restored


def test_other_commands_or_another_object_do_not_hit():
    be = ParticleBackend(1)
    fresh = ParticleBackend(1, replay_prefix=False)
    for spec, rate in ((CUBE, 0.2), (CUBE, 0.1), (SOFT, 0.1), (CUBE, 0.1)):
        for backend in (be, fresh):
            rest = backend.reset(spec)
            backend.squeeze_gap(rest.palm_gap_m * 0.9, rate)
            backend.advance(0.02)
        assert _state(be) == _state(fresh)
    be.reset(CUBE)  # a command between: the prefix ends there
    fresh.reset(CUBE)
    for backend in (be, fresh):
        backend.lift_to(0.001, 0.01)
        backend.squeeze_gap(backend.sensors().palm_gap_m * 0.9, 0.1)
        backend.advance(0.02)
    assert _state(be) == _state(fresh)


def test_replay_inside_a_lockstep_pass():
    def label(spec):
        res = min_grasp_force(ParticleBackend(1), spec, lattice=discretize(spec, alpha_m=0.02))
        return res.force_n, _plain(res.trials)

    specs = [CUBE, SOFT]
    alone = [min_grasp_force(ParticleBackend(1, replay_prefix=False), s,
                             lattice=discretize(s, alpha_m=0.02)) for s in specs]
    assert ragged.lockstep_map(label, specs, width=2) == [
        (r.force_n, _plain(r.trials)) for r in alone]
    assert np.isfinite([r.force_n for r in alone]).all()
