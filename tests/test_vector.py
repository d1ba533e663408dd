"""The native vector env: N objects stepped together, the results of N single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import softgrasp.envs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.envs.vector import LockstepVectorEnv

OBJECTS = [
    ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.05, friction=0.6),
    ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.15, 1200.0, 0.05, friction=0.6),
    ObjectSpec("box", (0.03, 0.05, 0.04), 0.08, 600.0, friction=0.5),
]
QUICK = TrialSettings(squeeze_settle_s=0.05, lift_duration_s=0.1, hold_s=0.05, samples=2)
KW = {"backend": "particles", "object_family": OBJECTS, "probe_forces_n": (0.5, 1.0, 1.5),
      "trial_settings": QUICK, "sensor_noise": 0.01}


def run(vec: gym.vector.VectorEnv, steps: int) -> list:
    out = [vec.reset(seed=7)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        out.append(vec.step(rng.uniform(-1, 1, (vec.num_envs, 1)).astype(np.float32)))
    vec.close()
    return out


def same(a, b) -> bool:
    """Exact equality through nested tuples, dicts and arrays (NaN equal to NaN)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and
                (np.array_equal(a, b, equal_nan=a.dtype.kind == "f") if a.dtype != object
                 else all(same(x, y) for x, y in zip(a, b, strict=True))))
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


def check_native_matches_single_envs(num_envs: int, steps: int) -> None:
    native = gym.make_vec(softgrasp.envs.ENV_ID, num_envs=num_envs,
                          vectorization_mode="vector_entry_point", **KW)
    assert isinstance(native, LockstepVectorEnv)
    assert native.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    got = run(native, steps)
    single = gym.vector.SyncVectorEnv(
        [lambda: gym.make(softgrasp.envs.ENV_ID, **KW)] * num_envs,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    want = run(single, steps)
    assert same(got, want)
    outcomes = np.concatenate([step[4]["final_info"]["outcome"] for step in got[1:]])
    assert len(outcomes) == num_envs * steps


def test_native_vector_env_matches_single_envs_bit_for_bit():
    check_native_matches_single_envs(2, 1)  # a grasp and the same-step reset (probe) after it


@pytest.mark.slow
def test_native_vector_env_matches_single_envs_over_several_steps():
    check_native_matches_single_envs(3, 3)


def test_exact_comparison_sees_a_one_ulp_change():
    a = {"x": np.array([1.0, np.nan]), "o": np.array(["success"], dtype=object)}
    b = {"x": np.array([np.nextafter(1.0, 2.0), np.nan]), "o": a["o"].copy()}
    assert same(a, a) and not same(a, b)


def test_sb3_lockstep_vec_env_matches_dummy_vec_env_bit_for_bit():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from softgrasp.agents.sb3.vec_env import LockstepVecEnv
    from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

    def episode(cls) -> list:
        vec = cls([lambda: SqueezeLiftEnv(**KW)] * 2)
        vec.seed(5)
        out = [vec.reset()]
        out.append(vec.step(np.array([[0.3], [-0.6]], dtype=np.float32)))
        vec.close()
        return out

    got, want = episode(LockstepVecEnv), episode(DummyVecEnv)
    assert same(got, want)
    assert all("terminal_observation" in info for info in got[1][3])
