"""The shake test (envs/rig/shake.py) against the rigid Coulomb bounds of a stiff box, and a
shake that diverges, forced mid-ladder: its own result, counted apart."""

import dataclasses
import math

import numpy as np
import pytest

from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GRAVITY_M_S2, SimulationDiverged
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.oracle import coulomb_force_n
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.shake import ShakeSettings, shake_after_trial
from softgrasp.experiments.reporting.shake_figure import shake_divergence_markdown, shake_figure
from softgrasp.experiments.scoring import score

SPEC = ObjectSpec("box", (0.05, 0.05, 0.05), 0.15, 500.0, 0.05, friction=0.6)
FACTORS = (0.5, 1.5, 3.0)  # of the rigid Coulomb force: a slip, then two margins


@pytest.fixture(scope="module")
def shaken():
    rig = RigSetup("particles")
    a_lift = rig.trial.lift_peak_accel_m_s2()
    f_c = coulomb_force_n(SPEC.friction, mass_kg=SPEC.mass_kg, accel_m_s2=a_lift)
    outcomes, shakes = rig.shake_trials(SPEC, [f * f_c for f in FACTORS])
    return a_lift, outcomes, shakes


def test_a_failed_grasp_holds_no_acceleration(shaken):
    _, outcomes, shakes = shaken
    assert not outcomes[0].success
    assert shakes[0].accel_held_m_s2 == 0.0 and shakes[0].lateral_accel_held_m_s2 == 0.0


def test_accelerations_held_follow_the_coulomb_bounds(shaken):
    # Friction 2 mu F carries m (g + a) vertically and m sqrt(g^2 + a^2) sideways: the
    # level held is at least the static bound's, less one ladder step. A stroke's peak
    # lasts a few ms and the contacts' stick springs ride it out, so a grasp holds a little
    # more than the static bound (1.06-1.53x measured on this box); never 1.6x.
    a_lift, outcomes, shakes = shaken
    step = ShakeSettings().growth
    g = GRAVITY_M_S2
    for factor, o, s in zip(FACTORS[1:], outcomes[1:], shakes[1:], strict=True):
        assert o.success
        capacity = factor * (g + a_lift)
        vertical, lateral = capacity - g, math.sqrt(capacity**2 - g**2)
        assert vertical / step <= s.accel_held_m_s2 <= 1.6 * vertical, factor
        assert lateral / step <= s.lateral_accel_held_m_s2 <= 1.6 * lateral, factor
        assert s.lateral_accel_held_m_s2 > s.accel_held_m_s2  # sideways needs less friction
    held = np.array([[s.accel_held_m_s2, s.lateral_accel_held_m_s2] for s in shakes[1:]])
    assert np.all(held[1] > held[0])


def test_lateral_shake_can_be_turned_off():
    rig = RigSetup("particles")
    _, (s,) = rig.shake_trials(SPEC, [2.0], shake=ShakeSettings(lateral=False,
                                                                  max_accel_m_s2=2.0))
    assert math.isnan(s.lateral_accel_held_m_s2)


def test_bad_shake_settings_name_the_field():
    with pytest.raises(ValueError, match="lateral_chunk_s"):
        ShakeSettings(lateral_chunk_s=0.5)


# -- a shake that diverges is its own result ------------------------------------------------
SHORT_LADDER = ShakeSettings(max_accel_m_s2=4.0)  # 1 to 3.8 m/s2: seven levels
BLOW_UP_LEVEL = 3
"""The vertical ladder's level (0-based) in whose first stroke the forced blow-up comes."""


class BlowsUpMidShake(ParticleBackend):
    """A particle backend that raises SimulationDiverged at one chosen point of the shake:
    the ``at_lift``-th ``lift_to`` (the trial's lift is the first, then two per vertical
    level), or after ``at_lateral`` sideways loads; once."""

    def __init__(self, *args, at_lift: int = 0, at_lateral: int = 0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.at_lift, self.at_lateral = at_lift, at_lateral
        self.lifts = self.laterals = 0
        self.armed = False

    def lift_to(self, height_m, duration_s) -> None:
        self.lifts += 1
        self.armed |= self.lifts == self.at_lift
        super().lift_to(height_m, duration_s)

    def set_inertial_load(self, lateral_accel_m_s2: float, gravity_scale: float) -> None:
        self.laterals += lateral_accel_m_s2 != 0.0
        self.armed |= self.laterals == self.at_lateral
        super().set_inertial_load(lateral_accel_m_s2, gravity_scale)

    def advance(self, duration_s: float):
        if self.armed:
            self.armed, self.at_lift, self.at_lateral = False, 0, 0
            raise SimulationDiverged(self.time_s, "forced by the test mid-shake")
        return super().advance(duration_s)


def _forced(**where):
    """A slipping grasp and a firm one in one batch, shaken on a backend that blows up."""
    rig = RigSetup("particles")
    f_c = coulomb_force_n(SPEC.friction, mass_kg=SPEC.mass_kg,
                          accel_m_s2=rig.trial.lift_peak_accel_m_s2())
    backend = BlowsUpMidShake(batch_size=2, **where)
    try:
        return shake_after_trial(backend, SPEC, np.array([0.5 * f_c, 3.0 * f_c]),
                                 trial=rig.trial, settings=SHORT_LADDER)
    finally:
        backend.close()


@pytest.fixture(scope="module")
def vertical_blow_up():
    return _forced(at_lift=1 + 2 * BLOW_UP_LEVEL + 1)


def test_a_vertical_divergence_is_flagged_with_the_level_reached(vertical_blow_up):
    outcomes, (slipped, firm) = vertical_blow_up
    ladder = SHORT_LADDER.ladder_m_s2()
    assert [o.success for o in outcomes] == [False, True]
    # The slipping grasp had lost its grip before the blow-up: its result is its own.
    assert not slipped.diverged and slipped.accel_held_m_s2 == 0.0 and slipped.error is None
    assert firm.vertical_diverged and not firm.lateral_diverged and firm.diverged
    assert firm.accel_held_m_s2 == ladder[BLOW_UP_LEVEL - 1]
    assert "forced by the test mid-shake" in firm.error
    # The horizontal ladder is a fresh grasp: it ran to where this grasp lets go.
    assert firm.lateral_accel_held_m_s2 > ladder[BLOW_UP_LEVEL - 1]


def test_a_lateral_divergence_is_flagged_with_the_level_reached():
    chunks = round(2.0 * SHORT_LADDER.stroke_s / SHORT_LADDER.lateral_chunk_s)
    _, (slipped, firm) = _forced(at_lateral=chunks + 1)  # the second level's first chunk
    assert not slipped.diverged and slipped.lateral_accel_held_m_s2 == 0.0
    assert firm.lateral_diverged and not firm.vertical_diverged
    assert firm.lateral_accel_held_m_s2 == SHORT_LADDER.ladder_m_s2()[0]
    assert firm.accel_held_m_s2 == SHORT_LADDER.ladder_m_s2()[-1]  # the top: all held


def test_a_diverged_shake_is_counted_and_kept_out_of_the_shake_medians(vertical_blow_up):
    outcomes, shakes = vertical_blow_up
    # The firm grasp twice: once as shaken (diverged), once as if its ladder had run on.
    ran_on = dataclasses.replace(shakes[1], vertical_diverged=False, error=None,
                                 accel_held_m_s2=3.5)
    r = score([*outcomes, outcomes[1]], [1.0, 1.0, 1.0], [0.0] * 3, [*shakes, ran_on])
    assert r["shake_diverged_rate"] == 0.5
    assert r["median_accel_held_m_s2"] == 3.5  # the diverged ladder's level is left out
    assert r["median_lateral_accel_held_m_s2"] == shakes[1].lateral_accel_held_m_s2
    results = {"methods": {"table_nearest": r, "sb3": {**r, "shake_diverged_rate": 0.0}}}
    (line, _) = shake_divergence_markdown(results)
    assert "table_nearest 1 of 2" in line and "sb3" not in line
    assert score(outcomes, [1.0, 1.0], [0.0, 0.0])["shake_diverged_rate"] is None


def test_results_written_before_the_flag_get_no_divergence_line():
    old = {"methods": {"table_nearest": {"n": 3, "success_rate": 1.0}}}
    assert shake_divergence_markdown(old) == []


def test_the_shake_figure_marks_a_diverged_ladder_apart(vertical_blow_up):
    outcomes, shakes = vertical_blow_up
    fig = shake_figure({"table_nearest": outcomes}, {"table_nearest": shakes}, [1.0, 1.0],
                       lift_accel_m_s2=1.0)
    vertical, horizontal = ([line.get_label() for line in ax.get_lines()] for ax in fig.axes)
    assert "shake diverged (level reached)" in vertical
    assert "shake diverged (level reached)" not in horizontal
