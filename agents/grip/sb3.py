"""SB3 on SoftGrasp/GripForce-v0: the learning table's force as feed-forward, the policy's
action as feedback on top of it, and a behaviour-cloning warm start from the slip reflex.

The policy sees scale-free features (:class:`GripTransform`: forces over the reference
F_ref = W / (2 mu_ref), shear over W / 2, slip speeds over the reflex's threshold, log
weight and stiffness) and acts in [-1, 1]; the env receives the absolute force, clipped to
[0, ``max_force_n``], built on a base force F_base by the residual form:

| ``residual_form`` | force |
|---|---|
| ``additive`` | F = F_base + ``residual_scale`` x a x F_ref |
| ``multiplicative`` | F = F_base x exp(``residual_scale`` x a) |

| ``residual_base`` | F_base |
|---|---|
| ``table`` | the learning table's force, constant per episode (the default; the first version) |
| ``reflex`` | the slip reflex's own command at this step (F_base / F_ref is one more feature) |

On the reflex the transform carries the reflex's state (its decaying slip boost), so action
0 is the reflex's command exactly and RL learns only where it over- or under-grips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from softgrasp.agents.grip.controllers import ReflexSettings, SlipReflex, TableForce, _action
from softgrasp.envs.util.validation import (
    POSITIVE,
    Bounds,
    check_choice,
    check_range,
    validate_fields,
)

ALGORITHMS = ("PPO", "SAC", "TD3")
RESIDUAL_BASES = ("table", "reflex")
RESIDUAL_FORMS = ("additive", "multiplicative")
# A multiplicative residual's scale is a log factor: exp(5) = 148 x already spans any grip.
MAX_LOG_SCALE = 5.0
# Features are clipped to this magnitude: a policy network wants O(1) inputs.
_FEATURE_CLIP = 10.0
# Normalizers of the features that have no natural reference, in their SI units.
_EXTENT_SCALE_M = 0.1
_SLIP_TOTAL_SCALE_M = 0.01
_LIFT_SCALE_M = 0.05


@dataclass(frozen=True)
class GripSB3Settings:
    """What trains (see ``configs/grip_force.yaml``)."""

    algorithm: str = "SAC"
    total_timesteps: int = 10_000
    residual_scale: float = 1.5
    """additive: the action ±1 moves the force by this many F_ref from the base force;
    multiplicative: by the factor exp(±residual_scale)."""
    residual_base: str = "table"
    """What action 0 commands: ``table`` (its force) or ``reflex`` (the reflex's command)."""
    residual_form: str = "additive"
    reference_friction: float = 0.6
    learning_rate: float = 3e-4
    gamma: float = 0.98
    bc_episodes: int = 0
    """Reflex episodes cloned into the actor before RL (0: no warm start)."""
    bc_epochs: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        check_choice("algorithm", self.algorithm, ALGORITHMS)
        check_residual(self.residual_base, self.residual_form, self.residual_scale)
        validate_fields(self, {"total_timesteps": Bounds(0, 10**8, integer=True),
                               "reference_friction": POSITIVE,
                               "learning_rate": POSITIVE, "gamma": Bounds(0.0, 1.0),
                               "bc_episodes": Bounds(0, 10**5, integer=True),
                               "bc_epochs": Bounds(0, 10**5, integer=True),
                               "seed": Bounds(0, 2**31, integer=True)})


def check_residual(base: str, form: str, scale: float) -> None:
    """Raise ``ValueError`` naming the setting unless the residual is one this module builds."""
    check_choice("residual_base", base, RESIDUAL_BASES)
    check_choice("residual_form", form, RESIDUAL_FORMS)
    check_range("residual_scale", scale, POSITIVE)
    if form == "multiplicative":
        check_range("residual_scale", scale, Bounds(0.0, MAX_LOG_SCALE, low_inclusive=False))


class GripTransform:
    """Observation → features and policy action → env action, per episode.

    With ``residual_base="reflex"`` the transform holds a :class:`SlipReflex` and
    :meth:`features` advances it by one control step: call it once per observation, as the
    wrapper and :class:`~softgrasp.agents.grip.controllers.PolicyController` do.
    """

    def __init__(self, table: TableForce, observation_names: tuple[str, ...],
                 settings: GripSB3Settings, reflex: SlipReflex | None = None) -> None:
        self.settings = settings
        if settings.residual_base == "reflex":
            if reflex is None:
                raise ValueError("residual_base='reflex' needs the reflex (reflex=SlipReflex)")
            table = reflex.table
        self.reflex = reflex if settings.residual_base == "reflex" else None
        self.table = table
        self.names = tuple(observation_names)
        self._i = {n: k for k, n in enumerate(self.names)}
        self.size = 6 + len(self._dynamic) + 1 + (self.reflex is not None)
        self.base_force_n = math.nan

    _dynamic = ("palm_force_0_n", "palm_force_1_n", "shear_0_n", "shear_1_n",
                "slip_speed_0_m_s", "slip_speed_1_m_s", "slip_total_m", "lift_height_m",
                "command_n", "phase_squeeze", "phase_lift", "phase_carry", "phase_hold",
                "time_fraction")

    def reset(self, obs: np.ndarray) -> None:
        if self.reflex is not None:
            self.reflex.reset(obs)  # resets its table, which is self.table
        else:
            self.table.reset(obs)
        self.base_force_n = self.table.force_n
        w = max(float(obs[self._i["weight_n"]]), 1e-6)
        self.weight_n = w
        self.ref_n = w / (2.0 * self.settings.reference_friction)

    def features(self, obs: np.ndarray) -> np.ndarray:
        g = lambda name: float(obs[self._i[name]])  # noqa: E731
        ref, half_w = self.ref_n, self.weight_n / 2.0
        x = [math.log(self.weight_n), math.log(max(g("deformability_n_per_m"), 1.0)) / 10.0,
             g("extent_x_m") / _EXTENT_SCALE_M, g("extent_y_m") / _EXTENT_SCALE_M,
             g("extent_z_m") / _EXTENT_SCALE_M, self.table.force_n / ref,
             g("palm_force_0_n") / ref, g("palm_force_1_n") / ref,
             g("shear_0_n") / half_w, g("shear_1_n") / half_w,
             g("slip_speed_0_m_s") / 0.01, g("slip_speed_1_m_s") / 0.01,
             g("slip_total_m") / _SLIP_TOTAL_SCALE_M, g("lift_height_m") / _LIFT_SCALE_M,
             g("command_n") / ref, g("phase_squeeze"), g("phase_lift"), g("phase_carry"),
             g("phase_hold"), g("time_fraction"), 1.0]
        if self.reflex is not None:
            self.base_force_n = self.reflex.force_for(obs)
            x.append(self.base_force_n / ref)
        return np.clip(np.array(x, dtype=np.float32), -_FEATURE_CLIP, _FEATURE_CLIP)

    def force_n(self, action: Any) -> float:
        """The force ``action`` commands on the base force of the last :meth:`features`."""
        a = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        s = self.settings
        if s.residual_form == "multiplicative":
            return self.base_force_n * math.exp(s.residual_scale * a)
        return self.base_force_n + s.residual_scale * a * self.ref_n

    def to_env_action(self, action: Any, obs: np.ndarray | None = None) -> np.ndarray:
        return _action(self.force_n(action), self.table.max_force_n)

    def to_policy_action(self, force_n: float) -> float:
        """The policy action that commands ``force_n`` (clipped to [-1, 1])."""
        s = self.settings
        if s.residual_form == "multiplicative":
            if self.base_force_n <= 0.0 or force_n <= 0.0:
                return 0.0  # no factor moves a zero base; nothing to learn here
            a = math.log(force_n / self.base_force_n) / s.residual_scale
        else:
            a = (force_n - self.base_force_n) / (s.residual_scale * self.ref_n)
        return float(np.clip(a, -1.0, 1.0))


def make_transform(table: TableForce, observation_names: tuple[str, ...],
                   settings: GripSB3Settings, reflex_settings: ReflexSettings,
                   control_dt_s: float) -> GripTransform:
    """The transform ``settings`` asks for; a reflex of its own (on ``table``) when the
    residual is on the reflex."""
    reflex = (SlipReflex(table, reflex_settings, control_dt_s)
              if settings.residual_base == "reflex" else None)
    return GripTransform(table, observation_names, settings, reflex)


class GripResidualEnv(gym.Wrapper):
    """The env as the policy sees it: features in, residual action out."""

    def __init__(self, env: gym.Env, transform: GripTransform) -> None:
        super().__init__(env)
        self.transform = transform
        self.observation_space = spaces.Box(-_FEATURE_CLIP, _FEATURE_CLIP, (transform.size,),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._raw = obs
        self.transform.reset(obs)
        return self.transform.features(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(
            self.transform.to_env_action(action))
        self._raw = obs
        if terminated or truncated:
            info["is_success"] = info["outcome"] == "success"
        return self.transform.features(obs), reward, terminated, truncated, info


def reflex_demonstrations(env: GripResidualEnv, reflex: SlipReflex, episodes: int,
                          seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(features, policy actions) of ``episodes`` reflex episodes on ``env``."""
    xs, ys = [], []
    for ep in range(episodes):
        feats, _ = env.reset(seed=seed + ep)
        raw = env._raw
        reflex.reset(raw)
        done = False
        while not done:
            force = reflex.force_for(raw)
            a = env.transform.to_policy_action(force)
            xs.append(feats)
            ys.append([a])
            feats, _, term, trunc, _ = env.step(np.array([a], dtype=np.float32))
            raw = env._raw
            done = term or trunc
    return np.asarray(xs, dtype=np.float32), np.asarray(ys, dtype=np.float32)


def _deterministic_action(model: Any, obs: torch.Tensor) -> torch.Tensor:
    policy = model.policy
    if hasattr(policy, "actor") and hasattr(policy.actor, "get_action_dist_params"):  # SAC
        mean, _, _ = policy.actor.get_action_dist_params(obs)
        return torch.tanh(mean)
    if hasattr(policy, "actor"):  # TD3: the actor ends in tanh
        return policy.actor(obs)
    return policy.get_distribution(obs).distribution.mean  # PPO: unsquashed, SB3 clips


def behaviour_clone(model: Any, features: np.ndarray, actions: np.ndarray, epochs: int,
                    learning_rate: float = 1e-3, seed: int = 0) -> float:
    """Fit the policy's deterministic action to ``actions`` by MSE (full batch); returns
    the final loss."""
    torch.manual_seed(seed)
    x = torch.as_tensor(features, device=model.device)
    y = torch.as_tensor(actions, device=model.device)
    params = [p for p in model.policy.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=learning_rate)
    loss = torch.tensor(math.nan)
    for _ in range(epochs):
        opt.zero_grad()
        loss = torch.mean((_deterministic_action(model, x) - y) ** 2)
        loss.backward()
        opt.step()
    target = getattr(model, "actor_target", None)  # TD3's target actor follows the clone
    if target is not None:
        target.load_state_dict(model.actor.state_dict())
    return float(loss.detach())


def make_model(env: gym.Env, settings: GripSB3Settings) -> Any:
    import stable_baselines3 as sb3
    from stable_baselines3.common.logger import Logger

    cls = getattr(sb3, settings.algorithm)
    kwargs: dict[str, Any] = {"learning_rate": settings.learning_rate, "gamma": settings.gamma,
                              "seed": settings.seed, "verbose": 0, "device": "cpu"}
    if settings.algorithm == "PPO":
        kwargs.update(n_steps=500, batch_size=100)
    else:
        kwargs.update(learning_starts=500, train_freq=1)
    model = cls("MlpPolicy", env, **kwargs)
    # SB3's own default logger makes an empty SB3-<time> folder in the temp dir at every
    # learn() call; this model logs nothing.
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model
