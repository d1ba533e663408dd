"""The shake test (envs/rig/shake.py) against the rigid Coulomb bounds of a stiff box."""

import math

import numpy as np
import pytest

from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GRAVITY_M_S2
from softgrasp.envs.rig.oracle import coulomb_force_n
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.shake import ShakeSettings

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
