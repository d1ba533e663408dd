"""The slip reflex's force law (softgrasp.agents.grip.controllers.SlipReflex), against its
formula."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.agents.grip.controllers import ReflexSettings, SlipReflex, _Names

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


def _first_version_force(state: dict, o: np.ndarray, s: ReflexSettings) -> float:
    """The reflex law before refractory_s and boost_in_squeeze existed (issue 16c), verbatim."""
    weight, sh0, sh1, sl0, sl1, squeeze, lift = (float(v) for v in o)
    reference = weight / (2.0 * s.friction)
    state["boost"] *= math.exp(-DT_S / s.decay_s)
    if max(sl0, sl1) > s.slip_speed_m_s:
        state["boost"] += s.gain * reference
    shear = max(sh0, sh1)
    carried = sh0 + sh1 >= s.load_sensed_n * weight
    if not carried or lift > 0 or squeeze > 0:
        base = max(s.feed_forward_scale * TABLE_N, s.grip_load_ratio * shear / s.friction)
    else:
        base = s.grip_load_ratio * shear / s.friction
    return base + state["boost"]


def _scripted_episode(seed: int) -> list[np.ndarray]:
    """Squeeze, lift and carry steps with slip on about half of them, some consecutive."""
    rng = np.random.default_rng(seed)
    phases = ["squeeze"] * 10 + ["lift"] * 20 + ["carry"] * 70
    return [obs(shear=tuple(rng.uniform(0.0, 2.0, 2)),
                slip=tuple(rng.uniform(0.0, 0.02, 2)), phase=p) for p in phases]


def test_the_default_settings_give_the_first_version_bit_for_bit():
    settings = ReflexSettings(grip_load_ratio=1.3, gain=1.0, decay_s=0.1)
    r = reflex(grip_load_ratio=1.3, gain=1.0, decay_s=0.1)
    state = {"boost": 0.0}
    forces = [(r.force_for(o), _first_version_force(state, o, settings))
              for o in _scripted_episode(0)]
    assert all(new == old for new, old in forces)
    assert len({new for new, _ in forces}) > 50  # boosts, decays and shear changes occur


def _boosted(slip_steps: set[int], steps: int, boost_steps: set[int]) -> list[tuple[float, float]]:
    """(reflex's boost, the boost of ``boost_steps`` decayed exactly) over ``steps`` carry steps."""
    r = reflex(refractory_s=0.1, gain=0.5, decay_s=0.2)
    boost_n = 0.5 * WEIGHT_N / (2 * 0.6)
    out = []
    for t in range(steps):
        r.force_for(obs(shear=(1.5, 1.5), slip=(0.02 if t in slip_steps else 0.0, 0.0)))
        expected = sum(boost_n * math.exp(-DT_S * (t - b) / 0.2) for b in boost_steps if b <= t)
        out.append((r.boost_n, expected))
    return out


def test_refractory_time_slip_within_it_adds_no_boost():
    # 0.1 s is 5 control steps: slip on every step boosts at steps 0, 5 and 10 only.
    for got, want in _boosted(set(range(12)), 12, {0, 5, 10}):
        assert got == pytest.approx(want, rel=1e-12)
    # An event 5 steps after the last boost boosts again; one 4 steps after does not.
    for got, want in _boosted({0, 4, 9}, 12, {0, 9}):
        assert got == pytest.approx(want, rel=1e-12)


def test_no_boost_in_the_squeeze_when_boost_in_squeeze_is_false():
    slip = (0.02, 0.0)
    r = reflex(boost_in_squeeze=False, gain=0.5)
    assert r.force_for(obs(slip=slip, phase="squeeze")) == pytest.approx(TABLE_N)
    assert r.boost_n == 0.0
    lift = r.force_for(obs(slip=slip, phase="lift"))
    assert lift == pytest.approx(TABLE_N + 0.5 * WEIGHT_N / (2 * 0.6))
    # The default boosts in the squeeze too.
    r = reflex(gain=0.5)
    assert r.force_for(obs(slip=slip, phase="squeeze")) == pytest.approx(
        TABLE_N + 0.5 * WEIGHT_N / (2 * 0.6))


@pytest.mark.parametrize("field, value", [("refractory_s", -0.1), ("refractory_s", "0.1"),
                                          ("boost_in_squeeze", 1), ("boost_in_squeeze", "no")])
def test_bad_new_settings_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ReflexSettings(**{field: value})


def test_the_config_loader_names_a_bad_new_field():
    from softgrasp.experiments.grip.config import load_grip_config
    for override in ("reflex.refractory_s=-1", "reflex.boost_in_squeeze=maybe"):
        with pytest.raises(ValueError, match=override.split("=")[0].split(".")[1]):
            load_grip_config("configs/grip_force.yaml", (override,))
