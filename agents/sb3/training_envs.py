"""The SB3 agent's training envs: observation features, the training wrappers, the vec-env,
the progress callback, and the JSON form of the env kwargs saved with a model.

Module level on purpose: ``SubprocVecEnv`` pickles the env factory into spawned workers.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import os
import time
from collections import deque
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from softgrasp.agents.sb3.worker_vec_env import process_shards, ray_shards
from softgrasp.envs.actions import action_to_command, command_to_action
from softgrasp.envs.labels.executors import LOCAL, ExecutorSettings
from softgrasp.envs.model.object_family import ObjectFamily
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.oracle import MIN_FRICTION, coulomb_force_n, palm_travel_m
from softgrasp.envs.rig.setup import SimulationDiverged
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

logger = logging.getLogger(__name__)

PROGRESS_FILE = "sb3_progress.csv"
PROGRESS_COLUMNS = ("timesteps", "episodes", "mean_reward", "success_rate", "mean_command",
                    "wall_s")

# log(x + floor): the floor keeps a zero reading (e.g. damping on a backend without it)
# finite; it lies far below every measured quantity's resolution.
_LOG_FLOOR = 1e-6
# Episodes over which the training progress (reward, success) is averaged.
_PROGRESS_WINDOW = 100
# Weight floor of the Coulomb prior (a zero reading would give a zero prior and log(0)).
_MIN_WEIGHT_N = 1e-6
# Objects redrawn in a row before a diverging probe is taken as a broken setup.
_MAX_RESET_REDRAWS = 10


# -- the policy's action and the grasp command --------------------------------------------
@dataclass(frozen=True)
class ActionMap:
    """Policy action in [-1, 1] -> grasp command (N or m), and back.

    ``residual_scale == 0``: the env's own linear :func:`action_to_command`. Otherwise the
    residual on the physics prior: F = F_c(W) · exp(residual_scale · a), with F_c the rigid
    two-palm Coulomb estimate from the scale's weight W (observation ``weight_index``), the
    family's documented ``friction`` and the lift's peak acceleration; action 0 is the prior
    itself, and the policy learns a bounded log-correction (scale 0.5: ×0.61 … ×1.65).
    Where the observation has the probed friction (``friction_index``) the prior uses it
    instead of the documented one; in displacement control (``deformability_index``) the
    prior is each palm's travel F_c / (2 D) from the measured D. Both enter through
    :meth:`basis`, the weight the documented-friction Coulomb force is taken of.
    Works on scalars, NumPy arrays and torch tensors (the warm start differentiates it).
    """

    command_max: float
    residual_scale: float = 0.0
    friction: float = 1.0
    accel_m_s2: float = 0.0
    weight_index: int = 0
    friction_index: int | None = None
    deformability_index: int | None = None

    def basis(self, observation: Any) -> np.ndarray:
        """The prior's argument of each observation row (float64): W, times mu_doc / mu_hat
        with a friction index, over 2 D with a deformability index."""
        obs = np.asarray(observation, dtype=np.float64)
        out = obs[..., self.weight_index].copy()
        if self.friction_index is not None:
            out = out * self.friction / np.maximum(obs[..., self.friction_index], MIN_FRICTION)
        if self.deformability_index is not None:
            out = palm_travel_m(out, obs[..., self.deformability_index])
        return out

    @property
    def residual(self) -> bool:
        return self.residual_scale > 0

    def prior_n(self, weight_n: Any) -> Any:
        """The Coulomb prior F_c(W), N (weights floored at 1 µN to keep logs finite)."""
        w = weight_n.clamp(min=_MIN_WEIGHT_N) if hasattr(weight_n, "clamp") else np.maximum(
            np.asarray(weight_n, dtype=np.float64), _MIN_WEIGHT_N)
        return coulomb_force_n(self.friction, weight_n=w, accel_m_s2=self.accel_m_s2)

    def command(self, action: Any, weight_n: Any) -> Any:
        """The command of ``action`` for an object of weight ``weight_n``."""
        if not self.residual:
            return action_to_command(action, self.command_max)
        if hasattr(action, "clamp"):
            import torch as th

            factor = th.exp(self.residual_scale * action.clamp(-1.0, 1.0))
            return (self.prior_n(weight_n) * factor).clamp(max=self.command_max)
        factor = np.exp(self.residual_scale * np.clip(action, -1.0, 1.0))
        return np.minimum(self.prior_n(weight_n) * factor, self.command_max)

    def action(self, command: Any, weight_n: Any) -> Any:
        """The policy action whose command is ``command`` (clipped to [-1, 1])."""
        if not self.residual:
            return command_to_action(command, self.command_max)
        ratio = np.maximum(np.asarray(command, dtype=np.float64), 1e-9) / self.prior_n(
            np.asarray(weight_n, dtype=np.float64))
        return np.clip(np.log(ratio) / self.residual_scale, -1.0, 1.0)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


class ResidualAction(gym.Wrapper):
    """Maps the policy's action through an :class:`ActionMap` to the env's own action, so
    the env stays unchanged; it must see the raw observation (the weight)."""

    def __init__(self, env: gym.Env, action_map: ActionMap) -> None:
        super().__init__(env)
        self.action_map = action_map
        self._weight_n = 0.0

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._weight_n = float(self.action_map.basis(obs))
        return obs, info

    def step(self, action):
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        command = float(self.action_map.command(a, self._weight_n))
        env_action = np.array([command_to_action(command, self.action_map.command_max)],
                              dtype=np.float32)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        info["policy_action"] = a
        return obs, reward, terminated, truncated, info


# -- observation features and env construction -------------------------------------------
def log_features(observations: np.ndarray) -> np.ndarray:
    """The fixed transform the networks see: log(x + 1e-6), float32, any shape."""
    x = np.asarray(observations, dtype=np.float64)
    return np.log(np.maximum(x, 0.0) + _LOG_FLOOR).astype(np.float32)


class LogFeatures(gym.ObservationWrapper):
    """Observation wrapper applying :func:`log_features` (saved implicitly: it is code)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = env.observation_space
        self.observation_space = spaces.Box(log_features(box.low), log_features(box.high),
                                            dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return log_features(observation)


class TrainingInfo(gym.Wrapper):
    """Adds ``info["is_success"]`` (SB3 logs rollout/success_rate from it) and redraws the
    object when its probe diverges, so one unstable object cannot end a training run."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if options and "object" in options:
            return self.env.reset(seed=seed, options=options)  # a chosen object: no redraw
        for attempt in range(_MAX_RESET_REDRAWS):
            try:
                obs, info = self.env.reset(seed=seed if attempt == 0 else None, options=options)
            except RuntimeError as exc:
                if not isinstance(exc.__cause__, SimulationDiverged):
                    raise
                logger.warning("redrawing the training object: %s", exc)
                continue
            info["redraws"] = attempt
            return obs, info
        raise RuntimeError(f"{_MAX_RESET_REDRAWS} objects in a row diverged in the probe;"
                           " check the backend settings")

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = info.get("outcome") == "success"
        return obs, reward, terminated, truncated, info


def make_training_env(env_kwargs: dict[str, Any], use_log_features: bool,
                      action_map: ActionMap | None = None) -> gym.Env:
    """One training env: SqueezeLiftEnv → TrainingInfo → (residual action) → (log features)
    → Monitor."""
    env: gym.Env = TrainingInfo(SqueezeLiftEnv(**env_kwargs))
    if action_map is not None and action_map.residual:
        env = ResidualAction(env, action_map)
    if use_log_features:
        env = LogFeatures(env)
    return Monitor(env)


def make_vec_env(env_kwargs: dict[str, Any], n_envs: int, use_log_features: bool,
                 action_map: ActionMap | None = None, envs_per_worker: int = 1,
                 executor: ExecutorSettings = LOCAL) -> VecEnv:
    """``n_envs`` training envs: in-process for one, else spawned workers of
    ``envs_per_worker`` envs each, or Ray actors with ``executor`` Ray (whose cluster this
    process has joined: ``softgrasp.envs.labels.parallel.start_executor``)."""
    factory = partial(make_training_env, dict(env_kwargs), use_log_features, action_map)
    workers = n_envs // envs_per_worker
    if executor.kind == "ray":
        return ray_shards(factory, workers, envs_per_worker)
    if n_envs == 1:
        return DummyVecEnv([factory])
    if envs_per_worker > 1:
        return process_shards(factory, workers, envs_per_worker)
    # spawn: numba and PyBullet state must not be forked mid-flight (as in oracle_labels).
    return SubprocVecEnv([factory] * n_envs, start_method="spawn")


# -- progress ---------------------------------------------------------------------------
class ProgressCallback(BaseCallback):
    """Tracks the last episodes' reward, success and command; writes sb3_progress.csv.
    ``episodes``: those before this training (a resumed run's, saved with its model)."""

    def __init__(self, path: Path | None, interval: int, episodes: int = 0) -> None:
        super().__init__()
        self.path = path
        self.interval = interval
        self.rewards: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.successes: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.commands: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.episodes = episodes
        self._next_row = 0
        self._last_row = -1
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._next_row = self.num_timesteps + self.interval
        self._last_row = -1
        if self.path is None:
            return
        if self.path.is_file():
            # A resumed run continues the file: its episode count and clock go on (the
            # saved count is the later one where episodes ended after the last row).
            with self.path.open(newline="") as fh:
                rows = list(csv.DictReader(fh))
            if rows:
                self.episodes = max(self.episodes, int(rows[-1]["episodes"]))
                self._t0 -= float(rows[-1]["wall_s"])
                self._last_row = int(rows[-1]["timesteps"])
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(PROGRESS_COLUMNS)

    def _on_step(self) -> bool:
        for done, info, reward in zip(self.locals["dones"], self.locals["infos"],
                                      self.locals["rewards"], strict=True):
            if done:
                self.episodes += 1
                self.rewards.append(float(reward))
                self.successes.append(float(info.get("outcome") == "success"))
                self.commands.append(float(info.get("command", math.nan)))
        if self.num_timesteps >= self._next_row:
            self._write_row()
            self._next_row = self.num_timesteps + self.interval
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last_row:  # the last interval may have written it
            self._write_row()

    def summary(self) -> dict[str, float]:
        def mean(values: deque[float]) -> float:
            return float(np.mean(values)) if values else math.nan

        return {"mean_reward": mean(self.rewards), "success_rate": mean(self.successes),
                "mean_command": mean(self.commands)}

    def _write_row(self) -> None:
        s = self.summary()
        self.logger.record("softgrasp/success_rate", s["success_rate"])
        self.logger.record("softgrasp/mean_command", s["mean_command"])
        if self.path is None:
            return
        row = [self.num_timesteps, self.episodes, s["mean_reward"], s["success_rate"],
               s["mean_command"], round(time.perf_counter() - self._t0, 3)]
        with self.path.open("a", newline="") as fh:
            csv.writer(fh).writerow(row)
        self._last_row = self.num_timesteps


class TrialsProgressBar(BaseCallback):
    """A tqdm bar over the RL trials: the one progress-bar library of every phase (SB3's own
    ``progress_bar=True`` draws with rich, a second style)."""

    def __init__(self, total: int, desc: str = "SB3 RL trials") -> None:
        super().__init__()
        self.total, self.desc = total, desc
        self._bar = None
        self._start = 0

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self._start = self.num_timesteps
        self._bar = tqdm(total=self.total, desc=self.desc, unit="trial")

    def _on_step(self) -> bool:
        assert self._bar is not None
        self._bar.update(self.num_timesteps - self._start - self._bar.n)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


def training_env_kwargs(env_kwargs: dict[str, Any], weight_margin: float) -> dict[str, Any]:
    """``env_kwargs`` whose trials lift the object's weight times (1 + ``weight_margin``)
    (``SB3Settings.train_weight_margin``); unchanged at 0."""
    if weight_margin == 0.0:
        return dict(env_kwargs)
    trial = env_kwargs.get("trial_settings") or TrialSettings()
    return {**env_kwargs, "trial_settings": dataclasses.replace(
        trial, lift_weight_scale=trial.lift_weight_scale * (1.0 + weight_margin))}


# -- the env kwargs saved with a model ---------------------------------------------------
def env_kwargs_to_json(env_kwargs: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """JSON form of the env kwargs (specs and trial settings tagged); names of those dropped."""
    out: dict[str, Any] = {}
    dropped: list[str] = []
    for key, value in env_kwargs.items():
        if isinstance(value, TrialSettings):
            out[key] = {"__trial_settings__": dataclasses.asdict(value)}
        elif isinstance(value, ObjectFamily):
            out[key] = value.name  # a shipped family reloads by name; a custom one may not
        elif isinstance(value, os.PathLike):
            out[key] = os.fspath(value)
        elif (isinstance(value, (list, tuple)) and value
              and all(isinstance(v, ObjectSpec) for v in value)):
            out[key] = {"__object_specs__": [v.to_dict() for v in value]}
        else:
            if isinstance(value, tuple):
                value = list(value)
            try:
                json.dumps(value)
            except (TypeError, ValueError):
                dropped.append(key)
                continue
            out[key] = value
    return out, dropped


def env_kwargs_from_json(data: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`env_kwargs_to_json` (dropped kwargs stay dropped)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and "__trial_settings__" in value:
            out[key] = TrialSettings(**value["__trial_settings__"])
        elif isinstance(value, dict) and "__object_specs__" in value:
            out[key] = [ObjectSpec.from_dict(d) for d in value["__object_specs__"]]
        else:
            out[key] = value
    return out
