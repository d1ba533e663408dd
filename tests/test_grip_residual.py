"""The SB3 policy's residual on the table or on the slip reflex (agents/grip/sb3.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from softgrasp.agents.grip.controllers import (
    PolicyController,
    ReflexSettings,
    SlipReflex,
    TableForce,
    _action,
)
from softgrasp.agents.grip.sb3 import MAX_LOG_SCALE, GripSB3Settings, GripTransform, make_transform
from softgrasp.envs.grip_force import GripForceEnv
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.grip_schedule import GripSchedule
from softgrasp.experiments.grip.config import load_grip_config

OBJECT = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.05, friction=0.6)
SHORT = GripSchedule(squeeze_s=0.06, lift_s=0.14, carry_s=0.2, hold_s=0.1, vertical_move_s=0.06,
                     lateral_period_s=0.12, jerk_s=0.04, pour_s=0.04)
TABLE_N = 1.5
# A reflex that slips, boosts and decays within SHORT's 25 steps: every term of its law acts.
REFLEX = ReflexSettings(grip_load_ratio=1.1, gain=0.5, decay_s=0.1)
# The same with the options against stacked boosts: the transform's reflex carries their state.
REFLEX_REFRACTORY = ReflexSettings(grip_load_ratio=1.1, gain=0.5, decay_s=0.1, refractory_s=0.06,
                                   boost_in_squeeze=False)


class _FixedTable:
    """The part of LearningTable that TableForce reads: one force for every probe."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.observation_names = names

    def retrieve(self, probe: np.ndarray) -> SimpleNamespace:
        return SimpleNamespace(force_n=TABLE_N)


class _Zero:
    """A policy whose deterministic action is 0."""

    def predict(self, x, deterministic=True):
        return np.zeros(1, dtype=np.float32), None


@pytest.fixture(scope="module")
def env():
    e = GripForceEnv(backend="particles", object_family=[OBJECT], probe_forces_n=(0.5, 1.0, 1.5),
                     schedule=SHORT)
    yield e
    e.close()


def table_force(env) -> TableForce:
    names = env.observation_names
    return TableForce(_FixedTable(names[:11]), names, env.max_force_n)


def episode(env, controller) -> tuple[list[np.ndarray], str]:
    obs, _ = env.reset(seed=3)
    controller.reset(obs)
    actions = []
    while True:
        a = controller.act(obs)
        actions.append(a)
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return actions, info["outcome"]


@pytest.mark.parametrize("form", ["additive", "multiplicative"])
@pytest.mark.parametrize("settings", [REFLEX, REFLEX_REFRACTORY], ids=["first", "refractory"])
def test_action_zero_on_the_reflex_is_the_reflex_exactly(env, form, settings):
    reflex = SlipReflex(table_force(env), settings, env.schedule.dt_s)
    expected, outcome = episode(env, reflex)
    st = GripSB3Settings(residual_base="reflex", residual_form=form, residual_scale=0.5)
    transform = make_transform(table_force(env), env.observation_names, st, settings,
                               env.schedule.dt_s)
    got, outcome_0 = episode(env, PolicyController("zero", _Zero(), transform))
    assert len(got) == len(expected) == 25
    assert all(np.array_equal(a, b) for a, b in zip(got, expected, strict=True))
    assert outcome_0 == outcome == "success"
    # The reflex changed its command during the episode: the check is not of a constant.
    assert len({float(a[0]) for a in expected}) > 5


def test_residual_forms_follow_their_formulas_and_invert(env):
    obs, _ = env.reset(seed=0)
    for form, scale in (("additive", 1.5), ("multiplicative", 0.5)):
        st = GripSB3Settings(residual_base="reflex", residual_form=form, residual_scale=scale)
        t = make_transform(table_force(env), env.observation_names, st, REFLEX,
                           env.schedule.dt_s)
        t.reset(obs)
        feats = t.features(obs)
        base, ref = t.base_force_n, t.ref_n
        assert feats.shape == (t.size,) == (22,)
        assert feats[-1] == np.float32(base / ref)
        for a in (-1.0, -0.3, 0.0, 0.7, 1.0):
            want = (base * math.exp(scale * a) if form == "multiplicative"
                    else base + scale * a * ref)
            assert t.force_n([a]) == pytest.approx(want, rel=1e-12)
            assert t.to_policy_action(t.force_n([a])) == pytest.approx(a, abs=1e-12)
        assert t.force_n([3.0]) == t.force_n([1.0])  # the action is clipped to [-1, 1]


def test_table_base_keeps_the_first_version(env):
    obs, _ = env.reset(seed=0)
    t = GripTransform(table_force(env), env.observation_names, GripSB3Settings())
    t.reset(obs)
    assert t.features(obs).shape == (t.size,) == (21,)
    assert t.force_n([0.4]) == TABLE_N + 1.5 * 0.4 * t.ref_n
    assert np.array_equal(t.to_env_action([0.0], obs), _action(TABLE_N, env.max_force_n))


def test_reflex_base_needs_a_reflex(env):
    with pytest.raises(ValueError, match="residual_base='reflex' needs the reflex"):
        GripTransform(table_force(env), env.observation_names,
                      GripSB3Settings(residual_base="reflex"))


@pytest.mark.parametrize("override, match", [
    ("rl.residual_base=policy", "residual_base='policy' is unknown"),
    ("rl.residual_form=log", "residual_form='log' is unknown"),
    ("rl.residual_scale=0", "residual_scale"),
    (f"rl.residual_scale={MAX_LOG_SCALE + 1}", "residual_scale"),
])
def test_bad_residual_settings_are_named_at_load(override, match):
    overrides = [override]
    if "scale" in override and override.endswith(str(MAX_LOG_SCALE + 1)):
        overrides.append("rl.residual_form=multiplicative")
    with pytest.raises(ValueError, match=match):
        load_grip_config("configs/grip_force.yaml", tuple(overrides))


def test_large_additive_scale_is_allowed_but_not_multiplicative():
    GripSB3Settings(residual_form="additive", residual_scale=MAX_LOG_SCALE + 1)
    with pytest.raises(ValueError, match="residual_scale"):
        GripSB3Settings(residual_form="multiplicative", residual_scale=MAX_LOG_SCALE + 1)


def test_a_grip_model_learns_without_a_temp_folder(env, tmp_path, monkeypatch):
    # SB3's default logger makes an empty SB3-<time> folder in the temp dir at every learn().
    import tempfile

    from softgrasp.agents.grip.sb3 import make_model

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    model = make_model(env, GripSB3Settings(algorithm="SAC", total_timesteps=4))
    model.learn(4)
    assert model.num_timesteps == 4
    assert list(tmp_path.glob("SB3-*")) == []
