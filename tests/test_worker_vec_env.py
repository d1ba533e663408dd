"""ShardedVecEnv: the training envs split over workers give DummyVecEnv's transitions, with
any split, in processes and in Ray actors; SB3 trained on Ray actors learns the local run's
model."""

from __future__ import annotations

from functools import partial

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from softgrasp.agents.sb3.regressor import SB3Regressor, SB3Settings
from softgrasp.agents.sb3.training_envs import make_training_env
from softgrasp.agents.sb3.worker_vec_env import (
    EnvShard,
    ShardedVecEnv,
    ShardHandle,
    process_shards,
    ray_shards,
)
from softgrasp.envs.labels.executors import ExecutorSettings
from softgrasp.envs.labels.oracle_labels import label_objects
from softgrasp.envs.rig.oracle import OracleSettings
from tests.test_sb3_regressor import ENV_KWARGS, SPECS, TINY, _observations


class _InProcessShard(ShardHandle):
    """A worker that is this process: the split's bookkeeping without any transport."""

    def __init__(self, factory, n_envs: int) -> None:
        self.shard = EnvShard(factory, n_envs)
        self.value = None

    def submit(self, method, *args):
        self.value = getattr(self.shard, method)(*args)

    def result(self):
        return self.value


def _cartpole() -> gym.Env:
    return Monitor(gym.make("CartPole-v1"))


def _rollout(venv, steps: int, seed: int = 3) -> list:
    """Observations, rewards, dones, episode returns and terminal observations of ``steps``
    steps of seeded random actions."""
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        space = venv.action_space
        actions = (rng.integers(0, space.n, size=venv.num_envs)
                   if isinstance(space, gym.spaces.Discrete)
                   else rng.uniform(space.low, space.high, (venv.num_envs, *space.shape)))
        obs, rewards, dones, infos = venv.step(actions)
        out += [obs, rewards, dones, [i.get("episode", {}).get("r") for i in infos],
                [np.asarray(i.get("terminal_observation", 0.0)) for i in infos]]
    venv.close()
    return out


def _assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, list):
            for u, v in zip(x, y, strict=True):
                np.testing.assert_array_equal(u, v)
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("envs_per_worker", [1, 2, 3, 6])
def test_any_split_gives_dummy_vec_envs_transitions(envs_per_worker):
    reference = _rollout(DummyVecEnv([_cartpole] * 6), steps=60)
    workers = 6 // envs_per_worker
    sharded = ShardedVecEnv([_InProcessShard(_cartpole, envs_per_worker)
                             for _ in range(workers)], envs_per_worker)
    _assert_same(_rollout(sharded, steps=60), reference)


def test_indexed_calls_reach_the_envs_asked_for_in_that_order():
    venv = ShardedVecEnv([_InProcessShard(_cartpole, 2) for _ in range(3)], 2)
    venv.set_attr("tag", "x", indices=[4, 1])
    venv.set_attr("tag", "y", indices=[0])
    assert venv.get_attr("tag", indices=[4, 0, 1]) == ["x", "y", "x"]
    assert venv.env_method("get_wrapper_attr", "tag", indices=[1, 4]) == ["x", "x"]
    assert venv.env_is_wrapped(Monitor) == [True] * 6
    assert venv.num_envs == 6 and venv.observation_space.shape == (4,)
    venv.close()


@pytest.mark.slow  # a spawned worker imports torch and numba
def test_an_error_in_a_worker_reaches_the_driver():
    venv = process_shards(_cartpole, workers=1, envs_per_worker=2)
    try:
        with pytest.raises(AttributeError, match="no_such_method"):
            venv.env_method("no_such_method")
    finally:
        venv.close()


def test_envs_per_worker_must_divide_n_envs():
    with pytest.raises(ValueError, match=r"SB3Settings\.envs_per_worker=3 must divide"
                                         r" SB3Settings\.n_envs=4"):
        SB3Settings(n_envs=4, envs_per_worker=3)
    with pytest.raises(ValueError, match=r"SB3Settings\.envs_per_worker="):
        SB3Settings(envs_per_worker=0)


# -- the grasp envs, in worker processes and Ray actors -----------------------------------
def _grasp_factory():
    return partial(make_training_env, dict(ENV_KWARGS), True, None)


@pytest.mark.slow  # spawned workers import torch and numba (~15 s), then probe 12 objects
def test_grasp_envs_in_processes_give_the_in_process_transitions():
    reference = _rollout(DummyVecEnv([_grasp_factory()] * 4), steps=2)
    _assert_same(_rollout(process_shards(_grasp_factory(), 2, 2), steps=2), reference)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_grasp_envs_in_ray_actors_give_the_in_process_transitions(local_ray):
    reference = _rollout(DummyVecEnv([_grasp_factory()] * 4), steps=2)
    _assert_same(_rollout(ray_shards(_grasp_factory(), 2, 2), steps=2), reference)


@pytest.mark.slow
def test_sb3_on_ray_actors_learns_the_local_runs_model(local_ray):
    labels = label_objects(SPECS, ENV_KWARGS, workers=1, progress=False,
                           oracle=OracleSettings(tol=0.05))
    settings = SB3Settings(**{**TINY, "n_envs": 2, "total_timesteps": 6})

    def fit(executor: ExecutorSettings) -> np.ndarray:
        agent = SB3Regressor(settings, ENV_KWARGS)
        assert agent.fit(labels, progress=False, executor=executor)["timesteps"] == 6
        return agent.predict_batch(_observations(labels))

    np.testing.assert_array_equal(fit(ExecutorSettings("ray")), fit(ExecutorSettings()))
