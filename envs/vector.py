"""``gymnasium.make_vec("SoftGrasp/SqueezeLift-v2", num_envs=N)``: vector envs that use
every step.

A SqueezeLift episode is one step long. Gymnasium 1.x vector envs reset a finished
sub-env on the *next* step by default (``AutoresetMode.NEXT_STEP``), which for a one-step
episode wastes every other step: it returns reward 0 and no outcome. The registered
``vector_entry_point`` below builds the vector env with ``AutoresetMode.SAME_STEP``
instead: every step is a grasp. The observation and info returned with ``terminated=True``
are already the next object's (its reset); the finished grasp's are in
``info["final_obs"]`` and ``info["final_info"]`` (``info["final_info"]["outcome"]``, ...).

With the particle backend it is :class:`LockstepVectorEnv`: the N envs in one process,
their objects stepped together in one kernel pass at a time (bit for bit the results of N
single envs with the same seeds); ``softgrasp.agents.sb3.vec_env.LockstepVecEnv`` gives SB3 the
same.

``make_vec`` uses it when ``vectorization_mode`` is left at its default; asking for
``"sync"`` or ``"async"`` explicitly gets Gymnasium's own classes with their NEXT_STEP
default (pass ``vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import iterate

from softgrasp.envs.physics.ragged import lockstep_map


def make_vector_env_v2(num_envs: int = 1, **kwargs: Any) -> VectorEnv:
    """v2's vector entry point: :func:`make_vector_env` of sub-envs that end their own
    episodes (no TimeLimit)."""
    from softgrasp.envs import ENV_ID_V2

    return make_vector_env(num_envs, env_id=ENV_ID_V2, **kwargs)


def make_vector_env(num_envs: int = 1, *, asynchronous: bool = False, native: bool | None = None,
                    max_episode_steps: int | None = None, env_id: str | None = None,
                    **env_kwargs: Any) -> VectorEnv:
    """``num_envs`` SqueezeLift envs, SAME_STEP autoreset; ``env_kwargs`` go to every env's
    constructor. ``asynchronous=True``: one process each. Else, with the particle backend
    (``native`` None or True), :class:`LockstepVectorEnv`: the N envs in one process, their
    N objects stepped in shared passes; ``native=False`` or PyBullet: one after another.
    ``env_id`` is the id each sub-env is made from (default v0's, whose TimeLimit v1 shares)."""
    from softgrasp.envs import ENV_ID

    env_id = env_id or ENV_ID
    if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
    if env_kwargs.get("grasps_per_episode", 1) != 1:
        raise ValueError("grasps_per_episode is for vector envs that reset on the next step"
                         " (NEXT_STEP); this one resets in the same step and wastes none at 1:"
                         " drop it, or use vectorization_mode='sync' or 'async'")

    def one() -> gym.Env:
        # v0's id with the caller's kwargs is v1 too when they carry v1's reward; gymnasium
        # would warn that v0 is out of date on every env built here.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*is out of date", DeprecationWarning)
            return gym.make(env_id, max_episode_steps=max_episode_steps, **env_kwargs)

    if asynchronous:
        return AsyncVectorEnv([one] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)
    if native is None:
        native = env_kwargs.get("backend") == "particles"
    cls = LockstepVectorEnv if native else SyncVectorEnv
    return cls([one] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)


def with_replayed_envs(vec: Any, results: list[list[tuple]], method: Callable[[], Any]) -> Any:
    """``method()`` with ``vec.envs`` (a Gymnasium or SB3 vector env's sub-envs) standing in
    for replays of ``results``, the calls a lockstep pass already made; the real sub-envs
    are back afterwards."""
    real = vec.envs
    vec.envs = [_Replay(env, res) for env, res in zip(real, results, strict=True)]
    try:
        return method()
    finally:
        vec.envs = real


class _Replay:
    """Stands in for one sub-env while ``SyncVectorEnv`` assembles a step: hands back the
    results its env already produced in the lockstep pass, in the order asked."""

    def __init__(self, env: gym.Env, results: list[tuple]) -> None:
        self._env = env
        self._results = list(results)

    def step(self, action: Any) -> tuple:  # noqa: ARG002 - the pass already took it
        return self._results.pop(0)

    def reset(self, **kwargs: Any) -> tuple:  # noqa: ARG002
        return self._results.pop(0)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


class LockstepVectorEnv(SyncVectorEnv):
    """``SyncVectorEnv`` whose sub-envs run their resets (probes) and steps (grasps) in
    lockstep (``softgrasp.envs.physics.ragged.lockstep_map``): the N objects step in one kernel pass
    at a time, on every core, instead of one env after another.

    Each sub-env runs exactly the calls ``SyncVectorEnv`` would make, with the same
    arguments (seeds ``seed + i``), so every observation, reward, flag and info is the one
    N single envs give, bit for bit; ``SyncVectorEnv`` then assembles them as usual.
    """

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], **kwargs: Any) -> None:
        super().__init__(env_fns, **kwargs)

    def _replayed(self, calls: list[Callable[[], list[tuple]] | None]) -> list[list[tuple]]:
        todo = [i for i, call in enumerate(calls) if call is not None]
        done = lockstep_map(lambda i: calls[i](), todo, width=max(len(todo), 1))
        out: list[list[tuple]] = [[] for _ in calls]
        for i, res in zip(todo, done, strict=True):
            out[i] = res
        return out

    def _with_replay(self, results: list[list[tuple]], method: Callable[[], Any]) -> Any:
        return with_replayed_envs(self, results, method)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        seeds = ([None] * self.num_envs if seed is None
                 else [seed + i for i in range(self.num_envs)] if isinstance(seed, int)
                 else list(seed))
        if len(seeds) != self.num_envs:
            return super().reset(seed=seed, options=options)  # its own error message
        mask = (options or {}).get("reset_mask")
        env_options = ({k: v for k, v in options.items() if k != "reset_mask"}
                       if options is not None else None)
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask)

        def call(i: int) -> Callable[[], list[tuple]] | None:
            if not mask[i]:
                return None
            return lambda: [self.envs[i].reset(seed=seeds[i], options=env_options)]

        results = self._replayed([call(i) for i in range(self.num_envs)])
        return self._with_replay(results, lambda: super(LockstepVectorEnv, self).reset(
            seed=seed, options=options))

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        acts = list(iterate(self.action_space, actions))
        mode = self.autoreset_mode

        def call(i: int) -> Callable[[], list[tuple]]:
            env = self.envs[i]

            def run() -> list[tuple]:
                if mode == AutoresetMode.NEXT_STEP and self._autoreset_envs[i]:
                    return [env.reset()]
                out = env.step(acts[i])
                if mode == AutoresetMode.SAME_STEP and (out[2] or out[3]):
                    return [out, env.reset()]
                return [out]

            return run

        results = self._replayed([call(i) for i in range(self.num_envs)])
        return self._with_replay(results, lambda: super(LockstepVectorEnv, self).step(actions))
