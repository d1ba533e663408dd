"""A compact PPO client in the shape of CleanRL's ``ppo_continuous_action.py``, written from
Gymnasium's and PyTorch's documentation: ``gym.vector.SyncVectorEnv`` over ``gym.make``
with Gymnasium's generic wrappers, Gymnasium's default NEXT_STEP autoreset, a Gaussian
policy and GAE. It knows nothing of softgrasp but an id and its kwargs: it is how another
agent's code meets the registered envs (tests/test_cleanrl_style.py, benchmarks/bench_ids.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions.normal import Normal


@dataclass
class Args:
    num_envs: int = 2
    """parallel envs of the SyncVectorEnv"""
    num_steps: int = 32
    """steps per env per rollout"""
    total_timesteps: int = 128
    """env steps in all, over every env"""
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    update_epochs: int = 2
    num_minibatches: int = 2
    clip_coef: float = 0.2
    seed: int = 0


def make_env(env_id: str, gamma: float, **kwargs) -> callable:
    def thunk() -> gym.Env:
        env = gym.make(env_id, **kwargs)
        env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda o: np.clip(o, -10, 10),
                                                env.observation_space)
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        return gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10, 10)))
    return thunk


def layer(i: int, o: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                    layer(64, 1, 1.0))
        self.actor_mean = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                        layer(64, n_act, 0.01))
        self.actor_logstd = nn.Parameter(torch.zeros(1, n_act))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def train(env_id: str, args: Args, **env_kwargs) -> dict:
    """Run PPO; return the episodic returns seen, the env steps and the steps per second."""
    torch.manual_seed(args.seed)
    envs = gym.vector.SyncVectorEnv([make_env(env_id, args.gamma, **env_kwargs)
                                     for _ in range(args.num_envs)])
    n_obs = int(np.prod(envs.single_observation_space.shape))
    n_act = int(np.prod(envs.single_action_space.shape))
    agent = Agent(n_obs, n_act)
    optim = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    shape = (args.num_steps, args.num_envs)
    obs_b, logp_b = torch.zeros(*shape, n_obs), torch.zeros(shape)
    act_b = torch.zeros(*shape, n_act)
    rew_b, done_b, val_b = torch.zeros(shape), torch.zeros(shape), torch.zeros(shape)
    returns_seen: list[float] = []
    obs, _ = envs.reset(seed=args.seed)
    next_obs, next_done = torch.tensor(obs, dtype=torch.float32), torch.zeros(args.num_envs)
    steps, start = 0, time.perf_counter()
    for _ in range(max(1, args.total_timesteps // (args.num_steps * args.num_envs))):
        for t in range(args.num_steps):
            obs_b[t], done_b[t] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            act_b[t], logp_b[t], val_b[t] = action, logp, value.flatten()
            obs, reward, term, trunc, infos = envs.step(action.numpy())
            steps += args.num_envs
            rew_b[t] = torch.tensor(reward, dtype=torch.float32)
            next_obs = torch.tensor(obs, dtype=torch.float32)
            next_done = torch.tensor(np.logical_or(term, trunc), dtype=torch.float32)
            if "episode" in infos:  # RecordEpisodeStatistics, stacked with its mask
                returns_seen += [float(r) for r in infos["episode"]["r"][infos["_episode"]]]
        with torch.no_grad():  # GAE
            adv, last = torch.zeros(shape), torch.zeros(args.num_envs)
            next_value = agent.value(next_obs).flatten()
            for t in reversed(range(args.num_steps)):
                not_done = 1.0 - (next_done if t == args.num_steps - 1 else done_b[t + 1])
                nv = next_value if t == args.num_steps - 1 else val_b[t + 1]
                delta = rew_b[t] + args.gamma * nv * not_done - val_b[t]
                adv[t] = last = delta + args.gamma * args.gae_lambda * not_done * last
            ret = adv + val_b
        b_obs, b_act, b_logp = obs_b.reshape(-1, n_obs), act_b.reshape(-1, n_act), logp_b.flatten()
        b_adv, b_ret = adv.flatten(), ret.flatten()
        batch = b_obs.shape[0]
        mb = batch // args.num_minibatches
        for _ in range(args.update_epochs):
            for idx in np.array_split(np.random.default_rng(args.seed).permutation(batch),
                                      batch // mb):
                _, logp, ent, value = agent.act(b_obs[idx], b_act[idx])
                ratio = (logp - b_logp[idx]).exp()
                a = b_adv[idx]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef,
                                                            1 + args.clip_coef)).mean()
                loss = pg + 0.5 * ((value.flatten() - b_ret[idx]) ** 2).mean() - 0.0 * ent.mean()
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                optim.step()
    wall = time.perf_counter() - start
    envs.close()
    return {"episodic_returns": returns_seen, "steps": steps, "steps_per_s": steps / wall}
