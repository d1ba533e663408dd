"""``gymnasium.make_vec("SoftGrasp/SqueezeLift-v0", num_envs=N)``: vector envs that use
every step.

A SqueezeLift episode is one step long. Gymnasium 1.x vector envs reset a finished
sub-env on the *next* step by default (``AutoresetMode.NEXT_STEP``), which for a one-step
episode wastes every other step: it returns reward 0 and no outcome. The registered
``vector_entry_point`` below builds the vector env with ``AutoresetMode.SAME_STEP``
instead: every step is a grasp. The observation and info returned with ``terminated=True``
are already the next object's (its reset); the finished grasp's are in
``info["final_obs"]`` and ``info["final_info"]`` (``info["final_info"]["outcome"]``, ...).

``make_vec`` uses it when ``vectorization_mode`` is left at its default; asking for
``"sync"`` or ``"async"`` explicitly gets Gymnasium's own classes with their NEXT_STEP
default (pass ``vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv


def make_vector_env(num_envs: int = 1, *, asynchronous: bool = False,
                    max_episode_steps: int | None = None, **env_kwargs: Any) -> VectorEnv:
    """``num_envs`` SqueezeLift envs (one process each with ``asynchronous=True``), SAME_STEP
    autoreset; ``env_kwargs`` go to every env's constructor."""
    from envs import ENV_ID

    if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} must be a positive integer")

    def one() -> gym.Env:
        return gym.make(ENV_ID, max_episode_steps=max_episode_steps, **env_kwargs)

    cls = AsyncVectorEnv if asynchronous else SyncVectorEnv
    return cls([one] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)
