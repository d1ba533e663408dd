"""SoftGrasp/GripForce-v0 against Gymnasium's and SB3's checkers, and its contract."""

from __future__ import annotations

import inspect
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import softgrasp.envs
from softgrasp.envs.grip_force import ACTION_MODES, DYNAMIC_NAMES, GripForceEnv
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import SimulationDiverged
from softgrasp.envs.rig import trial as trial_module
from softgrasp.envs.rig.grip_schedule import GripSchedule
from softgrasp.envs.rig.trial import OUTCOMES

OBJECTS = [
    ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.05, friction=0.6),
    ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.15, 1200.0, 0.05, friction=0.6),
]
# A short schedule (25 control steps) keeps the Bullet checks quick.
SHORT = GripSchedule(squeeze_s=0.06, lift_s=0.14, carry_s=0.2, hold_s=0.1, vertical_move_s=0.06,
                     lateral_period_s=0.12, jerk_s=0.04, pour_s=0.04)
BACKENDS = ["particles", "bullet"]


def quick_env(backend: str = "particles", **kw) -> GripForceEnv:
    kw = {"object_family": OBJECTS, "probe_forces_n": (0.5, 1.0, 1.5), "schedule": SHORT, **kw}
    return GripForceEnv(backend=backend, **kw)


def run_episode(env: GripForceEnv, force_action: float, seed: int = 0):
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(
            np.array([force_action], dtype=np.float32))
        rows.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            return rows


def test_registered_id_makes_the_env():
    env = gym.make(softgrasp.envs.GRIP_ENV_ID, backend="particles", object_family=OBJECTS)
    assert env.unwrapped.schedule.control_hz == 50.0
    assert env.unwrapped.action_mode == "absolute"
    env.close()


@pytest.mark.parametrize("mode", ["absolute", "delta"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(backend, mode):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = quick_env(backend, action_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(env, skip_render_check=True)
        sb3_check(env, warn=True)
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_episode(backend):
    def episode():
        env = quick_env(backend, sensor_noise=0.02)
        rows = run_episode(env, -0.4, seed=5)
        env.close()
        return rows

    a, b = episode(), episode()
    assert len(a) == len(b)
    np.testing.assert_array_equal(a[0], b[0])
    for (oa, ra, ta, ua, ia), (ob, rb, tb, ub, ib) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert (ra, ta, ua) == (rb, tb, ub) and ia == ib


def test_enough_force_holds_to_the_end_and_no_force_drops():
    env = quick_env(object_family=OBJECTS[:1])
    held = run_episode(env, -0.2)  # 4 N: ~2.4x the quasi-static minimum of this box
    *_, terminated, truncated, info = held[-1]
    assert truncated and not terminated and info["outcome"] == "success"
    assert len(held) - 1 == SHORT.total_steps == info["metrics"]["steps"]
    assert info["metrics"]["grip_over_min"] > 1.0
    dropped = run_episode(env, -0.95)  # 0.25 N: far below the weight / (2 mu)
    *_, terminated, truncated, info = dropped[-1]
    assert terminated and not truncated and info["outcome"] in ("dropped", "slipped")
    assert info["reward_drop"] == env.drop_penalty
    env.close()


def test_reward_terms_sum_to_the_reward_and_effort_is_the_command():
    env = quick_env()
    for _, reward, *_, info in run_episode(env, 0.0)[1:]:
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert reward == pytest.approx(sum(terms.values()), abs=0)
        ref = env.weights.reference_force_n(float(env._probe_obs[0]))
        assert terms["reward_effort"] == pytest.approx(-5.0 / ref / SHORT.total_steps)
    env.close()


def test_delta_mode_integrates_the_action_and_clips_at_the_range():
    env = quick_env(action_mode="delta", max_delta_n=0.5)
    env.reset(seed=0)
    cmds = [env.step(np.array([1.0], dtype=np.float32))[-1]["command_n"] for _ in range(3)]
    assert cmds == [0.5, 1.0, 1.5]
    assert env.step(np.array([-1.0], dtype=np.float32))[-1]["command_n"] == 1.0
    env.close()


def test_divergence_ends_the_episode_with_the_error_and_finite_obs(monkeypatch):
    env = quick_env()
    env.reset(seed=0)

    def blow_up(duration_s):
        raise SimulationDiverged(1.0, "test")

    monkeypatch.setattr(env._rig, "advance", blow_up)
    obs, reward, terminated, truncated, info = env.step(np.array([0.0], dtype=np.float32))
    assert terminated and not truncated and info["outcome"] == "diverged"
    assert "test" in info["error"] and np.all(np.isfinite(obs))
    assert reward == env.drop_penalty + info["reward_effort"]
    env.close()


def _table(section: str) -> str:
    return GripForceEnv.__doc__.split(f"## {section}")[1].split("##")[0]


def test_documented_info_keys_are_exactly_the_ones_set():
    env = quick_env()
    rows = run_episode(env, -0.2)
    documented = set(re.findall(r"^\s*\| ``(\w+)`` \|", _table("Info (after ``step``)"),
                                flags=re.M))
    assert all(set(info) == documented for *_, info in rows[1:])
    metrics = rows[-1][-1]["metrics"]
    for key in metrics:
        assert f"``{key}``" in _table("Info (after ``step``)")
    assert rows[-1][-1]["outcome"] in OUTCOMES
    env.close()


def test_documented_observations_are_the_observation_names():
    env = quick_env()
    table = _table("Observation Space")
    row = r"^\s*\| n-\d+(?: … n-\d+)? \| ((?:``\w+``(?:, )?)+)"
    documented = re.findall(row, table, flags=re.M)
    names = [n for row in documented for n in re.findall(r"``(\w+)``", row)]
    assert tuple(names) == DYNAMIC_NAMES == env.observation_names[-len(DYNAMIC_NAMES):]
    assert f"| n-{len(DYNAMIC_NAMES)} |" in table
    assert env.observation_names[:-len(DYNAMIC_NAMES)] == env._probe_env.observation_names
    env.close()


def test_documented_arguments_are_the_constructor_and_attributes():
    documented = re.findall(r"^\s*\| ``(\w+)`` \|", _table("Arguments"), flags=re.M)
    params = list(inspect.signature(GripForceEnv.__init__).parameters)[1:]
    assert documented == params
    env = quick_env()
    for name in params:
        assert hasattr(env, name)
    env.close()


def test_documented_reward_terms_are_the_ones_set():
    terms = re.findall(r"^\s*\| ``(reward_\w+)`` \|", _table("Rewards"), flags=re.M)
    env = quick_env()
    env.reset(seed=0)
    info = env.step(np.array([0.0], dtype=np.float32))[-1]
    assert set(terms) == {k for k in info if k.startswith("reward_")}
    env.close()


def test_documented_action_space_is_the_env_and_its_scaling():
    table = _table("Action Space")
    env = quick_env()
    low, high, size, dtype = re.search(r"``Box\((-?\d+), (-?\d+), \((\d+),\), (\w+)\)``",
                                       table).groups()
    assert env.action_space == gym.spaces.Box(float(low), float(high), (int(size),),
                                              np.dtype(dtype))
    lo, hi = re.search(r"^\s*\| 0 \| .* \| (-?\d+) \| (-?\d+) \| N \|\s*$", table,
                       flags=re.M).groups()
    assert (lo, hi) == (low, high)
    modes = re.findall(r'``(?:action_mode=)?"(\w+)"``', table)
    assert tuple(modes) == ACTION_MODES
    params = inspect.signature(GripForceEnv.__init__).parameters
    assert {"max_force_n", "max_delta_n"} <= set(re.findall(r"``(max_\w+)``", table)) <= set(params)
    # Absolute: the set-point in [0, max_force_n], -1 and +1 its ends.
    for action, command in ((float(lo), 0.0), (float(hi), env.max_force_n)):
        env.reset(seed=0)
        info = env.step(np.array([action], dtype=np.float32))[-1]
        assert info["command_n"] == pytest.approx(command, abs=1e-12)
    env.close()


def test_documented_episode_end_names_the_outcomes_in_their_order():
    text = " ".join(_table("Episode End").split())
    # "uses v0's classes and order (...): crushed (...), dropped (...), slipped (...), success."
    listed = re.findall(r"(?:^|[:,] )(crushed|dropped|slipped|success)\b",
                        text.split("classes and order", 1)[1])
    # trial.py's table of outcomes is in the order they are judged.
    judged = re.findall(r"^\| ``(\w+)`` \|", trial_module.__doc__, flags=re.M)
    assert set(judged) == set(OUTCOMES)
    assert tuple(listed) == tuple(o for o in judged if o != "diverged")
    for phrase in ("``terminated`` when the object is lost", "crushed, or the simulation diverged",
                   "``truncated`` at the end of the schedule"):
        assert phrase in text, phrase
    # What those phrases promise is run by test_enough_force_holds_to_the_end_and_no_force_drops
    # (truncated with success, terminated when dropped) and by
    # test_divergence_ends_the_episode_with_the_error_and_finite_obs.


def test_documented_version_history_is_what_the_env_does():
    history = " ".join(_table("Version History").split())
    entries = re.findall(r"\* (v\d+)[:,]", history)
    assert entries and set(entries) == {softgrasp.envs.GRIP_ENV_ID.rsplit("-", 1)[1]}
    # softgrasp 0.2's fix: the render modes, and max_episode_steps at the default schedule's.
    assert '``render_mode`` "rgb_array" and "human"' in history
    assert GripForceEnv.metadata["render_modes"] == ["rgb_array", "human"]
    steps = int(re.search(r"``max_episode_steps`` \((\d+): the default schedule's", history)[1])
    assert gym.spec(softgrasp.envs.GRIP_ENV_ID).max_episode_steps == steps
    assert steps == GripSchedule().total_steps
    # ... and info["metrics"] a dict on every step, final False until the end.
    env = quick_env()
    rows = run_episode(env, -0.2)[1:]
    assert all(isinstance(r[-1]["metrics"], dict) for r in rows)
    assert [r[-1]["metrics"]["final"] for r in rows] == [False] * (len(rows) - 1) + [True]
    env.close()


def test_make_vec_with_two_envs_steps():
    vec = gym.make_vec(softgrasp.envs.GRIP_ENV_ID, num_envs=2, backend="particles",
                       object_family=OBJECTS, schedule=SHORT)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (2, vec.single_observation_space.shape[0])
    for _ in range(SHORT.total_steps + 1):
        obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1), dtype=np.float32))
        assert np.all(np.isfinite(obs)) and reward.shape == (2,)
    vec.close()


@pytest.mark.slow  # ~16 s: two worker processes import numba, PyBullet and SB3
def test_sb3_subproc_vec_env_with_two_workers():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([lambda: quick_env() for _ in range(2)])
    vec.seed(0)
    obs = vec.reset()
    dones = np.zeros(2, dtype=bool)
    for _ in range(SHORT.total_steps):
        obs, reward, done, infos = vec.step(np.zeros((2, 1), dtype=np.float32))
        dones |= done
    assert obs.shape == (2, vec.observation_space.shape[0]) and dones.all()
    assert all("TimeLimit.truncated" in i for i, d in zip(infos, done, strict=True) if d)
    vec.close()


def test_misuse_gets_a_sentence():
    with pytest.raises(ValueError, match="action_mode"):
        quick_env(action_mode="torque")
    with pytest.raises(ValueError, match="carry_s"):
        GripSchedule(carry_s=0.1)
    env = quick_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], dtype=np.float32))
    env.close()
