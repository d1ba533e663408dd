"""SB3's training envs off the driver: worker processes or Ray actors, each holding several
envs that it steps in lockstep.

:class:`ShardedVecEnv` is a ``VecEnv`` of ``workers × envs_per_worker`` envs. Each worker
holds an :class:`EnvShard`, a :class:`softgrasp.agents.sb3.vec_env.LockstepVecEnv` of its
envs, and the driver only splits the actions and joins the results. A worker is a spawned
process on this machine (:func:`process_shards`) or a Ray actor on a cluster
(:func:`ray_shards`, which imports Ray). ``LockstepVecEnv`` gives ``DummyVecEnv``'s
transitions bit for bit, and each env gets the seed and the calls it would get in a
``DummyVecEnv`` of all the envs, so the transitions do not depend on how the envs are split
or where they run: for the same ``n_envs`` and seeds, SB3 learns the same model.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)
from stable_baselines3.common.vec_env.subproc_vec_env import CloudpickleWrapper

from softgrasp.agents.sb3.vec_env import LockstepVecEnv

EnvFactory = Callable[[], gym.Env]
logger = logging.getLogger(__name__)


class EnvShard:
    """The envs one worker holds, stepped together (runs inside the worker)."""

    def __init__(self, factory: EnvFactory, n_envs: int) -> None:
        self.venv = LockstepVecEnv([factory] * n_envs)

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        return self.venv.observation_space, self.venv.action_space

    def reset(self, seeds: list[int | None], options: list[dict]) -> tuple[VecEnvObs, list]:
        # The seeds and options the driver's VecEnv holds for these envs, as its own reset
        # would pass them (VecEnv.seed gives consecutive seeds across all the envs).
        self.venv._seeds, self.venv._options = list(seeds), list(options)
        obs = self.venv.reset()
        return obs, list(self.venv.reset_infos)

    def step(self, actions: np.ndarray) -> VecEnvStepReturn:
        return self.venv.step(actions)

    def get_attr(self, name: str, indices: list[int]) -> list[Any]:
        return self.venv.get_attr(name, indices)

    def set_attr(self, name: str, value: Any, indices: list[int]) -> None:
        self.venv.set_attr(name, value, indices)

    def env_method(self, name: str, args: tuple, kwargs: dict, indices: list[int]) -> list:
        return self.venv.env_method(name, *args, indices=indices, **kwargs)

    def env_is_wrapped(self, wrapper_class: type, indices: list[int]) -> list[bool]:
        return self.venv.env_is_wrapped(wrapper_class, indices)

    def close(self) -> None:
        self.venv.close()


class ShardHandle:
    """A worker seen from the driver: ``submit`` a call to its :class:`EnvShard`, then
    ``result`` waits for it (one call in flight at a time, as in ``SubprocVecEnv``)."""

    def submit(self, method: str, *args: Any) -> None:
        raise NotImplementedError

    def result(self) -> Any:
        raise NotImplementedError

    def terminate(self) -> None:
        """Stop the worker without waiting for it (after ``close``, or on an error)."""


class ShardedVecEnv(VecEnv):
    """``VecEnv`` over workers that each hold ``envs_per_worker`` envs (module docstring)."""

    def __init__(self, shards: Sequence[ShardHandle], envs_per_worker: int) -> None:
        self.shards = list(shards)
        self.envs_per_worker = envs_per_worker
        self.shards[0].submit("spaces")
        observation_space, action_space = self.shards[0].result()
        self.closed = False
        super().__init__(len(self.shards) * envs_per_worker, observation_space, action_space)

    # -- calls on every shard, results in env order ------------------------------------
    def _all(self, method: str, per_shard: Iterable[tuple]) -> list[Any]:
        for shard, args in zip(self.shards, per_shard, strict=True):
            shard.submit(method, *args)
        return [shard.result() for shard in self.shards]

    def _slices(self, values: Sequence[Any]) -> list[list[Any]]:
        k = self.envs_per_worker
        return [list(values[i * k:(i + 1) * k]) for i in range(len(self.shards))]

    def _by_shard(self, indices: VecEnvIndices) -> tuple[list[tuple[int, int]],
                                                         dict[int, list[int]]]:
        """Each asked env as (shard, index in it), and the asked indices of each shard."""
        k = self.envs_per_worker
        asked = [(int(i) // k, int(i) % k) for i in self._get_indices(indices)]
        groups: dict[int, list[int]] = {}
        for s, j in asked:
            groups.setdefault(s, []).append(j)
        return asked, groups

    def _some(self, method: str, indices: VecEnvIndices, *args: Any) -> list[Any]:
        asked, groups = self._by_shard(indices)
        for s, local in groups.items():
            self.shards[s].submit(method, *args, local)
        values = {(s, j): value for s, local in groups.items()
                  for j, value in zip(local, self.shards[s].result() or [None] * len(local),
                                      strict=True)}
        return [values[key] for key in asked]

    # -- VecEnv ----------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        results = self._all("reset", zip(self._slices(self._seeds),
                                         self._slices(self._options), strict=True))
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return _concat([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        for shard, chunk in zip(self.shards, self._slices(actions), strict=True):
            shard.submit("step", np.asarray(chunk))

    def step_wait(self) -> VecEnvStepReturn:
        results = [shard.result() for shard in self.shards]
        obs, rewards, dones, infos = zip(*results, strict=True)
        return (_concat(list(obs)), np.concatenate(rewards), np.concatenate(dones),
                [info for part in infos for info in part])

    def close(self) -> None:
        if self.closed:
            return
        try:
            self._all("close", [()] * len(self.shards))
        finally:
            for shard in self.shards:
                shard.terminate()
            self.closed = True

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._some("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._some("set_attr", indices, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return self._some("env_method", indices, method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return self._some("env_is_wrapped", indices, wrapper_class)


def _concat(parts: list[VecEnvObs]) -> VecEnvObs:
    if isinstance(parts[0], dict):
        return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    return np.concatenate(parts)


# -- workers on this machine: spawned processes ------------------------------------------------
def _shard_loop(remote: Any, parent_remote: Any, factory: CloudpickleWrapper, n_envs: int) -> None:
    parent_remote.close()
    shard = EnvShard(factory.var, n_envs)
    while True:
        try:
            method, args = remote.recv()
        except EOFError:
            return
        try:
            remote.send((True, getattr(shard, method)(*args)))
        except Exception as exc:  # the driver raises it, as SubprocVecEnv's would
            remote.send((False, exc))
        if method == "close":
            remote.close()
            return


class _ProcessShard(ShardHandle):
    def __init__(self, ctx: Any, factory: EnvFactory, n_envs: int) -> None:
        self.remote, work_remote = ctx.Pipe()
        self.process = ctx.Process(target=_shard_loop, daemon=True,
                                   args=(work_remote, self.remote,
                                         CloudpickleWrapper(factory), n_envs))
        self.process.start()
        work_remote.close()

    def submit(self, method: str, *args: Any) -> None:
        self.remote.send((method, args))

    def result(self) -> Any:
        ok, value = self.remote.recv()
        if not ok:
            raise value
        return value

    def terminate(self) -> None:
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.terminate()


def process_shards(factory: EnvFactory, workers: int, envs_per_worker: int) -> ShardedVecEnv:
    """``workers`` spawned processes of ``envs_per_worker`` envs each (spawn: numba and
    PyBullet state must not be forked mid-flight)."""
    ctx = mp.get_context("spawn")
    return ShardedVecEnv([_ProcessShard(ctx, factory, envs_per_worker)
                          for _ in range(workers)], envs_per_worker)


# -- workers on a Ray cluster: actors ---------------------------------------------------------
class _ActorShard(ShardHandle):
    def __init__(self, actor: Any) -> None:
        self.actor = actor
        self.pending: Any = None

    def submit(self, method: str, *args: Any) -> None:
        self.pending = getattr(self.actor, method).remote(*args)

    def result(self) -> Any:
        import ray

        ref, self.pending = self.pending, None
        return ray.get(ref)

    def terminate(self) -> None:
        import ray

        ray.kill(self.actor)


def ray_shards(factory: EnvFactory, workers: int, envs_per_worker: int) -> ShardedVecEnv:
    """``workers`` Ray actors of one CPU and ``envs_per_worker`` envs each, on the cluster
    this process has joined (``softgrasp.envs.labels.ray_jobs.connect``), with the BLAS
    thread settings a local worker would have."""
    import ray

    from softgrasp.envs.labels.ray_jobs import blas_thread_env

    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < workers:
        # Not an error: an autoscaling cluster adds nodes for actors that wait.
        logger.warning("%d SB3 env actors of one CPU each wait for CPUs: the cluster has %d"
                       " now (sb3.envs_per_worker puts more envs in each)", workers, cpus)
    actor_class = ray.remote(num_cpus=1)(EnvShard).options(
        runtime_env={"env_vars": blas_thread_env()})
    return ShardedVecEnv([_ActorShard(actor_class.remote(factory, envs_per_worker))
                          for _ in range(workers)], envs_per_worker)
