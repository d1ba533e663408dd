"""Stable-Baselines3's view of the lockstep batch: a ``VecEnv`` whose sub-envs step their
objects together (``softgrasp.envs.physics.ragged.lockstep_map``).

:class:`LockstepVecEnv` is SB3's ``DummyVecEnv`` (same constructor: a list of env
factories, e.g. ``Monitor`` over a ``SqueezeLiftEnv``), except that the sub-envs' steps
and same-step resets run in lockstep: N objects per kernel pass, on every core, in one
process. Each sub-env gets exactly the calls ``DummyVecEnv`` makes, so observations,
rewards, dones and infos (``terminal_observation`` included) are ``DummyVecEnv``'s, bit
for bit; ``DummyVecEnv`` then assembles them.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from softgrasp.envs.physics.ragged import lockstep_map
from softgrasp.envs.vector import with_replayed_envs


class LockstepVecEnv(DummyVecEnv):
    """``DummyVecEnv`` with its sub-envs stepped in lockstep (module docstring)."""

    def _with_replay(self, calls: list, method: Any) -> Any:
        results = lockstep_map(lambda call: call(), calls, width=max(len(calls), 1))
        return with_replayed_envs(self, results, method)

    def step_wait(self) -> VecEnvStepReturn:
        def call(i: int):
            env, action = self.envs[i], self.actions[i]

            def run() -> list[tuple]:
                out = env.step(action)
                return [out, env.reset()] if (out[2] or out[3]) else [out]

            return run

        return self._with_replay([call(i) for i in range(self.num_envs)],
                                 super().step_wait)

    def reset(self) -> VecEnvObs:
        def call(i: int):
            env, seed, options = self.envs[i], self._seeds[i], self._options[i]
            maybe_options = {"options": options} if options else {}
            return lambda: [env.reset(seed=seed, **maybe_options)]

        return self._with_replay([call(i) for i in range(self.num_envs)], super().reset)
