"""The speed paths give the very numbers of the plain ones: bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, 0.02, friction=0.5)
SHORT = TrialSettings(squeeze_settle_s=0.05, lift_duration_s=0.1, hold_s=0.05, samples=2)


def test_chunks_keep_the_simd_loop_and_cover_the_batch():
    assert ragged.chunk_bounds(7, 2) == [(0, 7)]  # two chunks would drop below 4 copies
    assert ragged.chunk_bounds(9, 2) == [(0, 4), (4, 9)]
    bounds = ragged.chunk_bounds(33, 3)
    assert bounds[0][0] == 0 and bounds[-1][1] == 33
    assert all(b - a >= 4 for a, b in bounds)
    assert all(bounds[i][1] == bounds[i + 1][0] for i in range(len(bounds) - 1))


def test_threads_give_the_results_of_one_thread_bit_for_bit():
    lat = discretize(CUBE, alpha_m=0.02)
    forces = np.linspace(0.1, 3.0, 9)  # drops, successes; chunks of 4 and 5 copies
    runs = []
    for threads in (1, 2):
        be = ParticleBackend(batch_size=len(forces), threads=threads)
        out = grasp_trial(be, CUBE, forces, "force", SHORT, lat)
        runs.append((be.positions_m(), be.velocities_m_s(),
                     [(o.outcome, o.steady_force_n, o.lift_height_m, o.held_strain) for o in out]))
    assert {o[0] for o in runs[0][2]} >= {"success", "dropped"}
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]


def test_lockstep_runs_different_objects_as_alone_bit_for_bit():
    specs = [CUBE, ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.15, 1200.0, friction=0.6),
             ObjectSpec("box", (0.03, 0.05, 0.04), 0.08, 800.0, 0.05, friction=0.5)]

    def trial(spec: ObjectSpec) -> list[tuple]:
        be = ParticleBackend(batch_size=1)
        out = grasp_trial(be, spec, 1.0, "force", SHORT)
        return [(o.outcome, o.steady_force_n, o.lift_height_m, o.held_strain, o.sim_time_s)
                for o in out] + [be.positions_m().tobytes()]

    alone = [trial(s) for s in specs]
    seen = []
    together = ragged.lockstep_map(trial, specs, width=3, on_result=lambda i, _: seen.append(i))
    assert together == alone
    assert sorted(seen) == [0, 1, 2]


def test_lockstep_hands_back_the_first_error_after_all_have_ended():
    def fail_on_two(x: int) -> int:
        if x == 2:
            raise ValueError("two")
        return x

    with pytest.raises(ValueError, match="two"):
        ragged.lockstep_map(fail_on_two, [1, 2, 3], width=2)
