"""Other agents' code on the registered envs, unchanged: a CleanRL-style PPO loop
(tests/cleanrl_style.py) and SB3's ``make_vec_env`` with its ``Monitor``, on every id."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import softgrasp.envs
from tests.cleanrl_style import Args, train
from tests.test_vector_clients import GRIP_FAST, SQUEEZE_FAST

# The default run uses small objects and short trials; the slow tests the ids' defaults.
PARTICLE_IDS = {softgrasp.envs.PARTICLES_ID: {"grasps_per_episode": 16, **SQUEEZE_FAST},
                softgrasp.envs.GRIP_PARTICLES_ID: GRIP_FAST}
DEFAULTS = {softgrasp.envs.PARTICLES_ID: ({"grasps_per_episode": 16}, 256, 128),
            softgrasp.envs.GRIP_PARTICLES_ID: ({}, 400, 200),
            softgrasp.envs.ENV_ID_V2: ({"grasps_per_episode": 8}, 48, 24),
            softgrasp.envs.GRIP_ENV_ID: ({}, 210, 105)}
"""id -> (kwargs, env steps in all, steps per env per rollout) for the slow runs."""


def _ppo(env_id: str, kwargs: dict, total: int, num_steps: int) -> dict:
    out = train(env_id, Args(total_timesteps=total, num_steps=num_steps), **kwargs)
    assert out["steps"] == total
    assert out["episodic_returns"], "RecordEpisodeStatistics reported no episode"
    assert all(np.isfinite(out["episodic_returns"]))
    return out


@pytest.mark.parametrize("env_id", list(PARTICLE_IDS))
def test_a_cleanrl_style_ppo_loop_sees_episodic_returns(env_id):
    # 16 grasps an episode: 2 envs x 64 steps end 3 episodes each (NEXT_STEP wastes 1 in 17);
    # GripForce's short schedule is 25 steps.
    total, per_env = (128, 64) if "SqueezeLift" in env_id else (300, 150)
    _ppo(env_id, PARTICLE_IDS[env_id], total, per_env)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(DEFAULTS))
def test_the_cleanrl_style_loop_on_every_id_at_its_defaults(env_id):
    kwargs, total, per_env = DEFAULTS[env_id]
    _ppo(env_id, kwargs, total, per_env)


@pytest.mark.parametrize("env_id", list(PARTICLE_IDS))
def test_sb3_make_vec_env_with_monitor_logs_episodes(env_id):
    # Monitor around each env, in SB3's DummyVecEnv
    env = make_vec_env(env_id, n_envs=2, seed=0, env_kwargs=PARTICLE_IDS[env_id])
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0)
    model.learn(total_timesteps=128)
    assert len(model.ep_info_buffer) > 0 and all(np.isfinite(e["r"])
                                                 for e in model.ep_info_buffer)
    env.close()
