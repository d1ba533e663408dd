"""The oracle with a spare backend guessing its next trial finds what the serial one finds,
trial for trial, bit for bit; and the guesses are used, not only run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from benchmarks.bench_oracle_window import QUICK_ORACLE, objects
from softgrasp.envs.labels.oracle_labels import label_objects
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig import oracle_speculation
from softgrasp.envs.rig.oracle import (
    OracleSettings,
    coulomb_force_n,
    iterative_lifting,
    min_grasp_force,
)
from softgrasp.envs.rig.oracle_speculation import next_command, speculative_search
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import TrialSettings

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, 0.02, friction=0.5)
SHORT = TrialSettings(squeeze_settle_s=0.05, lift_duration_s=0.1, hold_s=0.05, samples=2)
# Objects that take each branch of the search: the geometric rise, the bisection, the scan
# that finds a crush, the step down when the first force lifts, and the cap (infeasible).
CASES = {
    "cube": (CUBE, QUICK_ORACLE),
    "crushes": (dataclasses.replace(CUBE, strain_limit=0.05), QUICK_ORACLE),
    "first force lifts": (CUBE, dataclasses.replace(QUICK_ORACLE, start_fraction=4.0)),
    "cap": (CUBE, dataclasses.replace(QUICK_ORACLE, max_force_n=0.3)),
    **{f"{group} {i}": (spec, QUICK_ORACLE)
       for i, (group, spec) in enumerate(objects(per_group=1, seed=3))},
}


class Counting(ParticleBackend):
    """A particle backend that counts its trials (each starts with a reset)."""

    trials = 0

    def reset(self, *args, **kwargs):
        self.trials += 1
        return super().reset(*args, **kwargs)


def _trials(res):
    """Every field of every trial but its wall time (a clock reading, not a result)."""
    return [dataclasses.replace(t, wall_time_s=0.0) for t in res.trials]


def _same(a, b) -> None:
    assert _trials(a) == _trials(b)
    for f in ("force_n", "palm_travel_m", "lower_force_n", "crush_force_n"):
        x, y = getattr(a, f), getattr(b, f)
        assert x == y or (math.isnan(x) and math.isnan(y)), f
    assert (a.feasible, a.monotone, a.infeasible_reason) == (
        b.feasible, b.monotone, b.infeasible_reason)


@pytest.mark.parametrize("name", list(CASES))
def test_speculation_gives_the_serial_search_trial_for_trial(name):
    spec, oracle = CASES[name]
    lat = discretize(spec, alpha_m=0.02)
    serial = min_grasp_force(ParticleBackend(1), spec, trial=SHORT, settings=oracle,
                             lattice=lat)
    spare = Counting(1)
    fast = min_grasp_force(ParticleBackend(1), spec, trial=SHORT, settings=oracle, lattice=lat,
                           spare=spare)
    _same(serial, fast)
    if name == "crushes":
        assert math.isfinite(serial.crush_force_n)
    if name == "cap":
        assert not serial.feasible and "no force up to" in serial.infeasible_reason
    if len(serial.trials) > 2:
        assert spare.trials > 0  # the spare ran guesses


def test_displacement_search_is_the_same_with_a_spare():
    lat = discretize(CUBE, alpha_m=0.02)
    kw = dict(trial=SHORT, settings=QUICK_ORACLE, lattice=lat, control_mode="displacement",
              start=1e-3)
    _same(min_grasp_force(ParticleBackend(1), CUBE, **kw),
          min_grasp_force(ParticleBackend(1), CUBE, spare=ParticleBackend(1), **kw))


def test_the_replay_asks_for_the_serial_order_and_the_guesses_are_kept():
    """Replaying on the serial trials asks for them in their order; and on the cube the
    rise and the scan are guessed right, so the main backend runs far fewer trials."""
    lat = discretize(CUBE, alpha_m=0.02)
    serial = min_grasp_force(ParticleBackend(1), CUBE, trial=SHORT, settings=QUICK_ORACLE,
                             lattice=lat)
    force = QUICK_ORACLE.start_fraction * coulomb_force_n(
        CUBE.friction, mass_kg=CUBE.mass_kg, accel_m_s2=SHORT.lift_peak_accel_m_s2())

    def search(run):
        return iterative_lifting(run, QUICK_ORACLE, 1, force, QUICK_ORACLE.max_force_n)

    asked, known = [], {}
    for t in serial.trials:
        asked.append(next_command(search, known))
        known[t.command] = t
    assert asked == [t.command for t in serial.trials]
    assert next_command(search, known) is None
    main, spare = Counting(1), Counting(1)
    min_grasp_force(main, CUBE, trial=SHORT, settings=QUICK_ORACLE, lattice=lat, spare=spare)
    n = len(serial.trials)
    assert main.trials < 0.8 * n and main.trials + spare.trials >= n


def test_speculation_refuses_what_it_cannot_run():
    lat = discretize(CUBE, alpha_m=0.02)
    be = ParticleBackend(1)
    with pytest.raises(ValueError, match="batch_size=2"):
        min_grasp_force(ParticleBackend(2), CUBE, lattice=lat, spare=be)
    with pytest.raises(ValueError, match="another backend"):
        min_grasp_force(be, CUBE, lattice=lat, spare=be)
    with pytest.raises(ValueError, match="'particles', not 'bullet'"):
        RigSetup("bullet").min_grasp_force(CUBE, QUICK_ORACLE, speculate=True)
    with pytest.raises(ValueError, match="batch_size=4"):
        RigSetup("particles").min_grasp_force(CUBE, QUICK_ORACLE, 4, speculate=True)
    with pytest.raises(RuntimeError, match="lockstep"):
        ragged.lockstep_map(lambda _: min_grasp_force(ParticleBackend(1), CUBE, lattice=lat,
                                                      spare=ParticleBackend(1)), [0])


def test_a_lone_label_is_the_label_of_a_batch(monkeypatch):
    """label_objects speculates on a lone label; it equals the same object's label in a
    lockstep batch of two."""
    calls = []

    def counted(*args):
        calls.append(1)
        return speculative_search(*args)

    monkeypatch.setattr(oracle_speculation, "speculative_search", counted)
    specs = [spec for _, spec in objects(per_group=1, seed=5)][:2]
    env = {"backend": "particles", "object_family": "train", "max_force_n": 10.0,
           "trial_settings": SHORT}
    oracle = OracleSettings(max_force_n=30.0)
    lone = label_objects(specs[:1], env, oracle=oracle, progress=False)
    pair = label_objects(specs, env, oracle=oracle, progress=False)
    assert len(calls) == 1  # the lone label speculated, the pair did not
    assert lone[0].to_dict() == pair[0].to_dict()
    assert np.isfinite(lone[0].force_n)
