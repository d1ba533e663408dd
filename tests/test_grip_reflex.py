"""The slip reflex's force law (agents.grip_controllers.SlipReflex), against its formula."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.grip_controllers import ReflexSettings, SlipReflex, _Names

NAMES = ("weight_n", "shear_0_n", "shear_1_n", "slip_speed_0_m_s", "slip_speed_1_m_s",
         "phase_squeeze", "phase_lift")
WEIGHT_N = 3.0
TABLE_N = 2.0
DT_S = 0.02


class _Table:
    """The part of TableForce the reflex reads: a fixed feed-forward force."""

    def __init__(self) -> None:
        self._names = _Names(NAMES)
        self.max_force_n = 50.0
        self.force_n = TABLE_N

    def reset(self, obs: np.ndarray) -> None:
        pass


def obs(shear=(0.0, 0.0), slip=(0.0, 0.0), phase: str = "carry") -> np.ndarray:
    return np.array([WEIGHT_N, *shear, *slip, phase == "squeeze", phase == "lift"], dtype=float)


def reflex(**kw) -> SlipReflex:
    r = SlipReflex(_Table(), ReflexSettings(**kw), DT_S)
    r.reset(obs())
    return r


def test_feed_forward_is_the_scaled_table_force_through_the_lift():
    for scale, phase in ((1.2, "lift"), (0.9, "squeeze")):
        force = reflex(feed_forward_scale=scale).force_for(obs(phase=phase))
        assert force == pytest.approx(scale * TABLE_N)


def test_carried_load_gets_the_ratio_times_the_larger_shear_over_mu():
    r = reflex(grip_load_ratio=1.1, friction=0.6, feed_forward_scale=1.2)
    shear = (1.0, 2.0)  # carried: 3 N >= 0.5 x W
    assert r.force_for(obs(shear=shear)) == pytest.approx(1.1 * 2.0 / 0.6)


def test_a_slip_event_adds_gain_times_the_reference_which_then_decays():
    r = reflex(grip_load_ratio=1.1, gain=0.5, decay_s=0.4, friction=0.6)
    shear = (1.5, 1.5)
    base = 1.1 * 1.5 / 0.6
    boost = 0.5 * WEIGHT_N / (2 * 0.6)
    assert r.force_for(obs(shear=shear, slip=(0.02, 0.0))) == pytest.approx(base + boost)
    assert r.force_for(obs(shear=shear)) == pytest.approx(base + boost * math.exp(-DT_S / 0.4))


def test_a_negative_feed_forward_scale_is_refused():
    with pytest.raises(ValueError, match="feed_forward_scale"):
        ReflexSettings(feed_forward_scale=-1.0)
