"""The SB3 agent's model as the warm start shapes it, and the warm start from oracle labels,
before any RL trial (:func:`build_model`, then :func:`warm_start`).

1. **Actor pre-training**: the actor's deterministic output is regressed on the labels'
   command F*(1 + ``force_margin``) with a relative-error loss (excess force is judged
   relative to F*, and F* spans a factor of several across a family).
2. **Replay pre-fill** (TD3, SAC): for every label, grasp trials at a few multiples of F*
   (``prefill_force_factors``) become transitions (observation, action, reward). With
   ``prefill="trials"`` they are real trials on the training env's rig (batched where its
   backend batches: one pass per label); with ``prefill="labels"`` the outcome is read off
   the label (success iff force >= F*), which is free but blind to crushing. Either way the
   reward is the env's own :func:`~softgrasp.envs.squeeze_lift.grasp_reward`.
3. **Critic pre-training** on that buffer. SqueezeLift episodes are one step long, so
   Q(s, a) = E[r | s, a] and the critic is fitted by plain regression on rewards, so that
   the first actor updates follow a critic that has seen the labels rather than a random one.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import torch as th
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecNormalize

from softgrasp.agents.sb3.training_envs import ActionMap, log_features
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.reward import RewardWeights, grasp_reward
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import grasp_trial

if TYPE_CHECKING:
    from softgrasp.agents.sb3.settings import SB3Settings

logger = logging.getLogger(__name__)
T = TypeVar("T")

LOG_STD_MIN = 1e-4
"""Floor of a log-std target when ``action_noise_std`` is 0."""
# SB3's off-policy default: uniform random actions for the first 100 steps when nothing is
# known. A warm-started agent acts with its pre-trained actor from the first step.
_COLD_LEARNING_STARTS = 100
# PPO rollout length per env: short, because trials are expensive and episodes one step.
_PPO_STEPS_PER_ENV = 64
_PPO_MIN_STEPS = 4


# -- the SB3 algorithm --------------------------------------------------------------------
class TD3BC(TD3):
    """TD3 with TD3+BC's actor loss (Fujimoto & Gu 2021), -λ·Q(s, π(s)) + (π(s') - a')²,
    λ = bc_alpha / mean|Q|, where (s', a') are the warm start's label observations and
    target actions (not the replay buffer's actions: the pre-fill spreads those over
    0.7 … 1.6 F* on purpose, and cloning them would pull toward their mean). Without
    :meth:`set_bc` (or after a load) it is plain TD3."""

    bc_feats: np.ndarray | None = None
    bc_actions: th.Tensor | None = None
    bc_alpha: float = 0.0

    def set_bc(self, feats: np.ndarray, actions: np.ndarray, alpha: float) -> None:
        """Label features (un-normalized: the obs statistics move during RL), actions."""
        self.bc_feats = np.asarray(feats, dtype=np.float32)
        self.bc_actions = th.as_tensor(np.asarray(actions, dtype=np.float32).reshape(-1, 1))
        self.bc_alpha = float(alpha)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "bc_feats", "bc_actions"]

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.bc_feats is None or self.bc_alpha <= 0:
            return super().train(gradient_steps, batch_size)
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        vecnorm = self._vec_normalize_env
        feats = self.bc_feats if vecnorm is None else vecnorm.normalize_obs(self.bc_feats)
        bc_obs = th.as_tensor(feats, dtype=th.float32)
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=vecnorm)  # type: ignore[union-attr]
            with th.no_grad():
                noise = data.actions.clone().normal_(0, self.target_policy_noise).clamp(
                    -self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                target = data.rewards + (1 - data.dones) * self.gamma * th.min(
                    next_q, dim=1, keepdim=True)[0]
            critic_loss = sum(th.nn.functional.mse_loss(q, target)
                              for q in self.critic(data.observations, data.actions))
            self.critic.optimizer.zero_grad()
            critic_loss.backward()  # type: ignore[union-attr]
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                q = self.critic.q1_forward(data.observations, self.actor(data.observations))
                lam = self.bc_alpha / q.abs().mean().detach().clamp(min=1e-6)
                idx = th.randint(len(bc_obs), (min(batch_size, len(bc_obs)),))
                bc = th.mean((self.actor(bc_obs[idx]) - self.bc_actions[idx]) ** 2)
                actor_loss = -lam * q.mean() + bc
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        return None


def sac_target_entropy(settings: SB3Settings) -> float | str:
    """SAC's target entropy: that of a 1-D Gaussian of the exploration std,
    ln(std sqrt(2 pi e)), so SAC explores as much as TD3 does around its action; SB3's
    "auto" (-1, a std of about 0.09 before the tanh) when ``sac_target_entropy`` is off."""
    if not settings.sac_target_entropy or settings.action_noise_std <= 0:
        return "auto"
    return float(math.log(settings.action_noise_std * math.sqrt(2.0 * math.pi * math.e)))


def build_model(settings: SB3Settings, env: VecNormalize, warm: bool,
                n_prefill: int) -> BaseAlgorithm:
    """The SB3 algorithm of ``settings`` on ``env``; ``warm``: acting with the
    pre-trained actor from the first step, with room for ``n_prefill`` transitions."""
    s = settings
    common: dict[str, Any] = {"learning_rate": s.learning_rate, "seed": s.seed, "gamma": s.gamma,
                              "verbose": 0, "device": "cpu"}
    arch = list(s.net_arch)
    # Room for every transition of this run: a buffer that wraps would drop the pre-fill.
    buffer_size = (s.total_timesteps + n_prefill) // s.n_envs + s.n_envs + 1
    learning_starts = 0 if warm else _COLD_LEARNING_STARTS
    if s.algorithm == "td3":
        noise = (NormalActionNoise(np.zeros(1), np.full(1, s.action_noise_std))
                 if s.action_noise_std > 0 else None)
        # Target-policy noise is inert in one-step episodes (docs/measurements.md, 'Design
        # notes'); kept equal to the action noise as in the measured run.
        return TD3BC("MlpPolicy", env, buffer_size=buffer_size, batch_size=s.batch_size,
                   learning_starts=learning_starts, action_noise=noise,
                   target_policy_noise=max(s.action_noise_std, LOG_STD_MIN),
                   train_freq=1, gradient_steps=-1,
                   policy_kwargs={"net_arch": arch}, **common)
    if s.algorithm == "sac":
        return SAC("MlpPolicy", env, buffer_size=buffer_size, batch_size=s.batch_size,
                   learning_starts=learning_starts, train_freq=1, gradient_steps=-1,
                   target_entropy=sac_target_entropy(s), policy_kwargs={"net_arch": arch},
                   **common)
    # Never more rollout steps than the budget: PPO always completes a whole rollout.
    n_steps = max(min(_PPO_STEPS_PER_ENV, s.total_timesteps // s.n_envs), _PPO_MIN_STEPS)
    return PPO("MlpPolicy", env, n_steps=n_steps,
               batch_size=min(s.batch_size, n_steps * s.n_envs),
               policy_kwargs={"net_arch": {"pi": arch, "vf": arch},
                              "log_std_init": math.log(max(s.action_noise_std,
                                                           LOG_STD_MIN))},
               **common)


# -- the warm start -----------------------------------------------------------------------
def warm_start(model: BaseAlgorithm, vecnorm: VecNormalize, labels: list[OracleLabel],
               settings: SB3Settings, *, control_mode: str, command_max: float | ActionMap,
               rig: RigSetup, weights: RewardWeights, progress: bool = False
               ) -> dict[str, Any]:
    """Seed the obs statistics, pre-train the actor, pre-fill and pre-train the critic.

    ``control_mode``, ``rig`` and ``weights`` are the training env's; ``command_max`` its
    command range or the agent's :class:`ActionMap` (residual on the Coulomb prior).
    Returns the summary entries of the warm start.
    """
    s = settings
    amap = _as_map(command_max)
    t0 = time.perf_counter()
    rng = np.random.default_rng(s.seed)
    raw = np.stack([np.asarray(lab.observation, dtype=np.float32) for lab in labels])
    feats = log_features(raw) if s.log_features else raw
    rms = vecnorm.obs_rms
    rms.mean = feats.mean(axis=0).astype(np.float64)
    rms.var = feats.var(axis=0).astype(np.float64)
    rms.count = float(len(feats))
    # The labels' command: F* (N), or in displacement control the smallest travel x* (m).
    target_n = np.array([label_command(lab, control_mode) for lab in labels]) * (
        1.0 + s.force_margin)
    weight_n = amap.basis(raw)
    loss, rel = pretrain_actor(model, vecnorm.normalize_obs(feats), target_n, rng, s,
                               amap, progress, weight_n=weight_n)
    out: dict[str, Any] = {"warm_start": True, "pretrain_loss": loss,
                           "pretrain_median_rel_error": rel, "pretrain_labels": len(labels)}
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None and s.prefill != "none":
        obs, actions, rewards = prefill_transitions(labels, feats, s, rig, weights, amap,
                                                    progress, control_mode)
        add_to_buffer(model, obs, actions, rewards)
        out["prefill_transitions"] = len(rewards)
        out["prefill_success_rate"] = float(np.mean(rewards > 0))
        out["critic_pretrain_loss"] = pretrain_critic(model, vecnorm, s, progress)
    if s.bc_alpha > 0 and isinstance(model, TD3BC):
        model.set_bc(feats, amap.action(target_n, weight_n), s.bc_alpha)
        out["bc_alpha"] = s.bc_alpha
    out["warm_start_wall_s"] = time.perf_counter() - t0
    return out


def label_command(label: OracleLabel, control_mode: str) -> float:
    """The label's minimum command: F* in force control, x* in displacement control."""
    return label.palm_travel_m if control_mode == "displacement" else label.force_n


def _as_map(command_max: float | ActionMap) -> ActionMap:
    return command_max if isinstance(command_max, ActionMap) else ActionMap(float(command_max))


# -- actor ------------------------------------------------------------------------------
def deterministic_action(model: BaseAlgorithm,
                         obs: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
    """The policy's deterministic action (differentiable) and its log-std if it has one."""
    if isinstance(model, TD3):
        return model.actor(obs), None
    if isinstance(model, SAC):
        mean, log_std, _ = model.actor.get_action_dist_params(obs)
        return th.tanh(mean), log_std
    dist = model.policy.get_distribution(obs)
    return dist.distribution.mean, None


def actor_parameters(model: BaseAlgorithm) -> list[th.nn.Parameter]:
    if isinstance(model, (TD3, SAC)):
        return list(model.actor.parameters())
    # PPO: the value head gets no gradient from this loss, so Adam leaves it alone.
    return [p for name, p in model.policy.named_parameters() if name != "log_std"]


def relative_loss(action: th.Tensor, target_n: th.Tensor, command_max: float | ActionMap,
                  weight_n: th.Tensor | None = None) -> th.Tensor:
    """Mean squared relative error of the commanded force (the agent's action mapping:
    the env's linear one, or the residual on the prior of ``weight_n``)."""
    command = _as_map(command_max).command(action, weight_n)
    return th.mean(((command - target_n) / target_n) ** 2)


def pretrain_actor(model: BaseAlgorithm, obs_norm: np.ndarray, target_n: np.ndarray,
                   rng: np.random.Generator, settings: SB3Settings,
                   command_max: float | ActionMap, progress: bool = False,
                   weight_n: np.ndarray | None = None) -> tuple[float, float]:
    """Regress the deterministic command on the target with a relative squared error;
    returns the final loss and the median relative error of the command."""
    s = settings
    amap = _as_map(command_max)
    obs_t = th.as_tensor(obs_norm, dtype=th.float32)
    target_t = th.as_tensor(target_n, dtype=th.float32)
    w = np.ones(len(target_n)) if weight_n is None else np.asarray(weight_n, dtype=np.float64)
    weight_t = th.as_tensor(w, dtype=th.float32)
    log_std_target = math.log(max(s.action_noise_std, LOG_STD_MIN))
    params = actor_parameters(model)
    optimizer = th.optim.Adam(params, lr=s.learning_rate)
    n = len(obs_norm)
    model.policy.set_training_mode(True)
    for _ in _bar(range(s.pretrain_epochs), "SB3 warm start: actor", "epoch", progress):
        order = rng.permutation(n)
        for start in range(0, n, s.batch_size):
            idx = th.as_tensor(order[start:start + s.batch_size])
            action, log_std = deterministic_action(model, obs_t[idx])
            loss = relative_loss(action[:, 0], target_t[idx], amap, weight_t[idx])
            if log_std is not None:
                # SAC would otherwise start exploring at std ~1 around a good mean.
                loss = loss + th.mean((log_std - log_std_target) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    model.policy.set_training_mode(False)
    with th.no_grad():
        action, _ = deterministic_action(model, obs_t)
        final = float(relative_loss(action[:, 0], target_t, amap, weight_t))
        command = amap.command(action[:, 0].numpy().astype(np.float64), w)
    if isinstance(model, TD3):
        model.actor_target.load_state_dict(model.actor.state_dict())
    rel = float(np.median(np.abs(command / target_n - 1.0)))
    logger.info("actor pre-training on %d labels: loss %.4g, median |rel err| %.3f",
                n, final, rel)
    return final, rel


# -- replay pre-fill and critic ------------------------------------------------------------
def prefill_transitions(labels: list[OracleLabel], feats: np.ndarray, settings: SB3Settings,
                        rig: RigSetup, weights: RewardWeights,
                        command_max: float | ActionMap, progress: bool = False,
                        control_mode: str = "force",
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(obs features, actions, rewards) for each label at each F* multiple (with a residual
    map, the multiples the policy can reach: each force is its clipped action's command).

    With ``prefill="trials"`` one backend of ``len(prefill_force_factors)`` copies (where
    it batches) serves every label; a label whose trials diverge is skipped.
    """
    factors = np.asarray(settings.prefill_force_factors)
    amap = _as_map(command_max)
    obs_rows, actions, rewards = [], [], []
    backend = rig.make_backend(batch_size=len(factors)) if settings.prefill == "trials" else None
    try:
        pairs = zip(labels, feats, strict=True)
        for lab, feat in _bar(pairs, "SB3 warm start: replay pre-fill", "label",
                              progress and backend is not None, total=len(labels)):
            w = float(amap.basis(lab.observation))
            target = label_command(lab, control_mode)
            forces = np.clip(target * factors, 0.0, amap.command_max)
            acts = amap.action(forces, w)
            if amap.residual:
                forces = np.asarray(amap.command(acts, w), dtype=np.float64)
            if backend is None:
                # Read off the label: below F* the object slips (crushing is not known).
                outcomes = ["success" if f >= target else "slipped" for f in forces]
                steady = list(forces * (lab.force_n / target))
            else:
                results = []
                for start in range(0, len(forces), backend.batch_size):
                    chunk = forces[start:start + backend.batch_size]
                    results += grasp_trial(backend, lab.spec, chunk, control_mode, rig.trial)
                if any(r.diverged for r in results):
                    # A simulator failure says nothing about the force: not a transition.
                    logger.warning("pre-fill skips a label whose trials diverged: %s",
                                   next(r.error for r in results if r.diverged))
                    continue
                outcomes = [r.outcome for r in results]
                steady = [r.steady_force_n for r in results]
            obs_rows.append(np.repeat(feat[None], len(forces), axis=0))
            actions.append(acts)
            rewards.append(np.array([grasp_reward(o, f, weights, lab.observation)[0]
                                     for o, f in zip(outcomes, steady, strict=True)]))
    finally:
        if backend is not None:
            backend.close()
    return (np.concatenate(obs_rows), np.concatenate(actions)[:, None].astype(np.float32),
            np.concatenate(rewards).astype(np.float32))


def add_to_buffer(model: BaseAlgorithm, obs: np.ndarray, actions: np.ndarray,
                  rewards: np.ndarray) -> None:
    """Add terminal one-step transitions, ``n_envs`` at a time (the buffer's layout)."""
    buffer = model.replay_buffer  # type: ignore[attr-defined]
    k = buffer.n_envs
    pad = (-len(rewards)) % k  # repeat the first rows to fill the last slot row
    idx = np.concatenate([np.arange(len(rewards)), np.arange(pad)])
    for start in range(0, len(idx), k):
        rows = idx[start:start + k]
        buffer.add(obs[rows], obs[rows], actions[rows], rewards[rows],
                   np.ones(k, dtype=np.float32), [{} for _ in range(k)])


def pretrain_critic(model: BaseAlgorithm, vecnorm: VecNormalize, settings: SB3Settings,
                    progress: bool = False) -> float:
    """Fit Q(s, a) to r on the buffer (every pre-filled transition is terminal)."""
    s = settings
    critic = model.critic  # type: ignore[attr-defined]
    loss_value = math.nan
    critic.set_training_mode(True)
    for _ in _bar(range(s.critic_pretrain_steps), "SB3 warm start: critic", "step", progress):
        batch = model.replay_buffer.sample(s.batch_size, env=vecnorm)  # type: ignore[attr-defined]
        q_values = critic(batch.observations, batch.actions)
        loss = sum(th.nn.functional.mse_loss(q, batch.rewards) for q in q_values)
        critic.optimizer.zero_grad()
        loss.backward()
        critic.optimizer.step()
        loss_value = float(loss.detach()) / len(q_values)
    critic.set_training_mode(False)
    model.critic_target.load_state_dict(critic.state_dict())  # type: ignore[attr-defined]
    logger.info("critic pre-training: %d steps, final MSE %.4g", s.critic_pretrain_steps,
                loss_value)
    return loss_value


def _bar(items: Iterable[T], desc: str, unit: str, enabled: bool,
         total: int | None = None) -> Iterable[T]:
    """``items`` with a tqdm bar when ``enabled`` (the project's one bar library)."""
    if not enabled:
        return items
    from tqdm.auto import tqdm

    return tqdm(items, desc=desc, unit=unit, total=total)
