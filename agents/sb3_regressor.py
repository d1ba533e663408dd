"""An SB3 agent on SqueezeLift-v0 whose deterministic policy maps the probe observation to
the grasp command, warm-started from oracle labels.

Why a warm start: design.md ("Measured: how fast SB3 learns a grasp-force regressor") found
that TD3 needs ~10^4 grasp trials to come within ~10% of F*, while a 2x64 MLP regressed on
1k oracle labels reached 0.7% median excess. So, before any RL trial:

1. **Actor pre-training**: the actor's deterministic output is regressed on the labels'
   command F*(1 + ``force_margin``) with a relative-error loss (excess force is judged
   relative to F*, and F* spans a factor of several across a family).
2. **Replay pre-fill** (TD3, SAC): for every label, grasp trials at a few multiples of F*
   (``prefill_force_factors``) become transitions (observation, action, reward). With
   ``prefill="trials"`` they are real trials on the env's backend (batched on the particle
   backend: one pass per label); with ``prefill="labels"`` the outcome is read off the label
   (success iff force >= F*), which is free but blind to crushing.
3. **Critic pre-training** on that buffer. SqueezeLift episodes are one step long, so
   Q(s, a) = E[r | s, a] and the critic is fitted by plain regression on rewards, so that
   the first actor updates follow a critic that has seen the labels rather than a random one.

Then ``model.learn`` runs ``total_timesteps`` env trials. Observations pass through
:class:`LogFeatures` (weight, D and the probe compression span decades) and SB3's
``VecNormalize`` (``norm_obs=True``, ``norm_reward=False``), whose statistics are seeded
from the labels and saved with the model.

Measured (benchmarks/bench_sb3_warmstart.py, particle backend, "train" family, 199 train
labels, 49 held-out objects, default settings, seeds 0 and 1): the warm start alone gives
+4.9% median excess force but only 76-84% success; warm start + 2000 TD3 trials +34/+38% at
98%; no warm start + 2000 trials +180/+135% at 98/94%; SAC (default entropy, seed 0) warm
start + 2000 trials +207%. RL after the warm start trades force for reliability: with the env's
default ``force_cost`` 0.5 a failed grasp costs ~2 reward while 30% excess at F* ~ 2 N costs
0.03, so the reward's optimum lies well above F*; ``force_cost=5`` gave +21% at 96%.

Use (train.py)::

    agent = SB3Regressor(SB3Settings(), {"backend": "particles", "object_family": "train"})
    try:
        summary = agent.fit(labels, log_dir=run_dir)
    except KeyboardInterrupt:
        agent.save(run_dir / "checkpoint")  # consistent: envs closed, model intact
        raise
    agent.save(run_dir)
    # later: continue an interrupted run up to settings.total_timesteps
    agent = SB3Regressor.load(run_dir / "checkpoint")
    agent.fit([], log_dir=run_dir, reset_num_timesteps=False)
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import os
import pickle
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from agents.oracle_labels import OracleLabel
from envs.objects import ObjectFamily, ObjectSpec
from envs.physics import SimulationDiverged, make_backend
from envs.procedures import TrialSettings, grasp_trial
from envs.squeeze_lift import SqueezeLiftEnv

logger = logging.getLogger(__name__)

ALGORITHMS = ("td3", "sac", "ppo")
PREFILL_MODES = ("trials", "labels", "none")
_ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {"td3": TD3, "sac": SAC, "ppo": PPO}

MODEL_FILE = "sb3_model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
REPLAY_FILE = "sb3_replay.pkl"
META_FILE = "sb3_meta.json"
PROGRESS_FILE = "sb3_progress.csv"
PROGRESS_COLUMNS = ("timesteps", "episodes", "mean_reward", "success_rate", "mean_command",
                    "wall_s")
META_VERSION = 1

# log(x + floor): the floor keeps a zero reading (e.g. damping on a backend without it)
# finite; it lies far below every measured quantity's resolution.
_LOG_FLOOR = 1e-6
# SB3's off-policy default: uniform random actions for the first 100 steps when nothing is
# known. A warm-started agent acts with its pre-trained actor from the first step.
_COLD_LEARNING_STARTS = 100
# PPO rollout length per env: short, because trials are expensive and episodes one step.
_PPO_STEPS_PER_ENV = 64
_PPO_MIN_STEPS = 4
# Episodes over which the training progress (reward, success) is averaged.
_PROGRESS_WINDOW = 100
_LOG_STD_MIN = 1e-4  # floor of a log-std target when action_noise_std is 0
# Objects redrawn in a row before a diverging probe is taken as a broken setup.
_MAX_RESET_REDRAWS = 10


@contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Run torch single-threaded, then restore the caller's setting.

    These networks are a few 64-unit layers: on this project's 2-core machines with the env
    workers busy, one gradient step took 116 ms with torch's default 2 threads against
    2 ms with one (oversubscribed threads spin-wait on each other).
    """
    previous = th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(previous)


def _check_number(name: str, value: Any, low: float, high: float, integer: bool = False) -> None:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value)) and low <= value <= high
    if ok and integer:
        ok = isinstance(value, (int, np.integer))
    if not ok:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"SB3Settings.{name}={value!r} must be {kind} in [{low:g}, {high:g}]")


@dataclass(frozen=True)
class SB3Settings:
    """How the SB3 grasp-force agent is built, warm-started and trained."""

    algorithm: str = "td3"
    """SB3 algorithm: "td3" (default: best measured, here and in design.md), "sac" or
    "ppo"."""
    total_timesteps: int = 2000
    """Env trials (one grasp each) of RL after the warm start."""
    warm_start: bool = True
    """Pre-train the actor (and pre-fill/pre-train the critic) from the oracle labels."""
    pretrain_epochs: int = 300
    """Epochs of supervised actor regression over the labels."""
    action_noise_std: float = 0.05
    """Exploration std in action units ([-1, 1]): TD3's Gaussian action and target noise,
    PPO's initial policy std, SAC's warm-start std (SAC then tunes its entropy itself)."""
    learning_rate: float = 1e-3
    """Adam step size of the RL updates and of the pre-training."""
    batch_size: int = 128
    """Minibatch size of the RL updates and of the pre-training."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the actor and the critic."""
    force_margin: float = 0.05
    """Pre-training target is F*(1 + force_margin): a little above the minimum, for safety."""
    n_envs: int = 2
    """Parallel training envs: SubprocVecEnv workers (1 runs a DummyVecEnv in-process)."""
    seed: int = 0
    """Seeds torch, numpy, the envs and the pre-training shuffles."""
    prefill: str = "trials"
    """Replay pre-fill (TD3/SAC): "trials" (real grasp trials), "labels" (outcome read off
    F*, blind to crushing) or "none"."""
    prefill_force_factors: tuple[float, ...] = (0.7, 0.85, 0.95, 1.0, 1.05, 1.15, 1.3, 1.6)
    """Multiples of F* tried per label for the pre-fill."""
    critic_pretrain_steps: int = 2000
    """Gradient steps of critic regression on the pre-filled buffer."""
    log_features: bool = True
    """Feed log(observation + 1e-6) to the networks (weight and D span decades)."""
    progress_interval: int = 100
    """Timesteps between rows of sb3_progress.csv."""

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"SB3Settings.algorithm={self.algorithm!r} is unknown; allowed:"
                             f" {ALGORITHMS}")
        if self.prefill not in PREFILL_MODES:
            raise ValueError(f"SB3Settings.prefill={self.prefill!r} is unknown; allowed:"
                             f" {PREFILL_MODES}")
        for name in ("warm_start", "log_features"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"SB3Settings.{name}={getattr(self, name)!r} must be a bool")
        _check_number("total_timesteps", self.total_timesteps, 0, 1e9, integer=True)
        _check_number("pretrain_epochs", self.pretrain_epochs, 0, 1e6, integer=True)
        _check_number("action_noise_std", self.action_noise_std, 0.0, 1.0)
        _check_number("learning_rate", self.learning_rate, 1e-8, 1.0)
        _check_number("batch_size", self.batch_size, 1, 1e6, integer=True)
        _check_number("force_margin", self.force_margin, 0.0, 1.0)
        _check_number("n_envs", self.n_envs, 1, 256, integer=True)
        _check_number("seed", self.seed, 0, 2**32 - 1, integer=True)
        _check_number("critic_pretrain_steps", self.critic_pretrain_steps, 0, 1e7, integer=True)
        _check_number("progress_interval", self.progress_interval, 1, 1e9, integer=True)
        arch = self.net_arch
        if not isinstance(arch, (tuple, list)) or not arch:
            raise ValueError(f"SB3Settings.net_arch={arch!r} must be a non-empty tuple of layer"
                             " widths")
        for width in arch:
            _check_number("net_arch", width, 1, 1e5, integer=True)
        object.__setattr__(self, "net_arch", tuple(int(w) for w in arch))
        factors = self.prefill_force_factors
        if not isinstance(factors, (tuple, list)) or not factors:
            raise ValueError(f"SB3Settings.prefill_force_factors={factors!r} must be a"
                             " non-empty tuple of multiples of F*")
        for f in factors:
            _check_number("prefill_force_factors", f, 1e-3, 1e3)
        object.__setattr__(self, "prefill_force_factors", tuple(float(f) for f in factors))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SB3Settings:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown SB3Settings field(s) {unknown}; allowed: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


# -- observation features and env construction (module level: SubprocVecEnv pickles them) --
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


def make_training_env(env_kwargs: dict[str, Any], use_log_features: bool) -> gym.Env:
    """One training env: SqueezeLiftEnv → TrainingInfo → (log features) → Monitor."""
    env: gym.Env = TrainingInfo(SqueezeLiftEnv(**env_kwargs))
    if use_log_features:
        env = LogFeatures(env)
    return Monitor(env)


def _make_vec_env(env_kwargs: dict[str, Any], settings: SB3Settings) -> VecEnv:
    factory = partial(make_training_env, dict(env_kwargs), settings.log_features)
    if settings.n_envs == 1:
        return DummyVecEnv([factory])
    # spawn: numba and PyBullet state must not be forked mid-flight (as in oracle_labels).
    return SubprocVecEnv([factory] * settings.n_envs, start_method="spawn")


# -- progress ---------------------------------------------------------------------------
class _ProgressCallback(BaseCallback):
    """Tracks the last episodes' reward, success and command; writes sb3_progress.csv."""

    def __init__(self, path: Path | None, interval: int) -> None:
        super().__init__()
        self.path = path
        self.interval = interval
        self.rewards: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.successes: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.commands: deque[float] = deque(maxlen=_PROGRESS_WINDOW)
        self.episodes = 0
        self._next_row = 0
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._next_row = self.num_timesteps + self.interval
        if self.path is not None and not self.path.exists():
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


# -- serialization helpers --------------------------------------------------------------
def _atomic_replace(write: Callable[[Path], None], target: Path, suffix: str) -> None:
    """Call ``write(tmp)`` on a temporary path beside ``target``, then rename it over."""
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _env_kwargs_to_json(env_kwargs: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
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


def _env_kwargs_from_json(data: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and "__trial_settings__" in value:
            out[key] = TrialSettings(**value["__trial_settings__"])
        elif isinstance(value, dict) and "__object_specs__" in value:
            out[key] = [ObjectSpec.from_dict(d) for d in value["__object_specs__"]]
        else:
            out[key] = value
    return out


# -- the agent --------------------------------------------------------------------------
class SB3Regressor:
    """SB3 agent (TD3, SAC or PPO) mapping a SqueezeLift observation to a grasp command.

    Args:
        settings: algorithm, warm start and training settings.
        env_kwargs: ``SqueezeLiftEnv`` constructor kwargs of the training envs (backend,
            object_family, max_force_n, ...).
    """

    def __init__(self, settings: SB3Settings, env_kwargs: dict[str, Any]) -> None:
        self.settings = settings
        self.env_kwargs = dict(env_kwargs)
        # A throwaway env (no physics is built until reset) gives spaces and reward weights.
        probe_env = SqueezeLiftEnv(**self.env_kwargs)
        self.backend: str = probe_env.backend
        self.control_mode: str = probe_env.control_mode
        self.observation_names: tuple[str, ...] = probe_env.observation_names
        self.command_max: float = (probe_env.max_force_n if self.control_mode == "force"
                                   else probe_env.max_travel_m)
        self._reward_weights = (probe_env.success_reward, probe_env.force_cost,
                                probe_env.failure_penalty, probe_env.max_force_n)
        self._trial_settings = probe_env.trial_settings
        self._backend_kwargs = dict(probe_env.backend_kwargs)
        probe_env.close()
        self._model: BaseAlgorithm | None = None
        self._vecnorm: VecNormalize | None = None
        self._venv: VecEnv | None = None

    # -- public API -------------------------------------------------------------------------
    @property
    def num_timesteps(self) -> int:
        """Env trials of RL done so far (0 before ``fit``)."""
        return 0 if self._model is None else int(self._model.num_timesteps)

    @property
    def model(self) -> BaseAlgorithm:
        """The underlying SB3 algorithm (after ``fit`` or ``load``)."""
        return self._require_model()

    def fit(
        self,
        labels: Sequence[OracleLabel],
        log_dir: str | Path | None = None,
        progress: bool = True,
        callback: BaseCallback | list[BaseCallback] | None = None,
        reset_num_timesteps: bool = True,
    ) -> dict[str, Any]:
        """Warm-start from ``labels`` (if enabled and any are feasible), then RL.

        With ``reset_num_timesteps=False`` on an agent already trained (or loaded), the
        warm start is skipped and RL continues until ``settings.total_timesteps`` trials in
        all: the resume path after a ``KeyboardInterrupt`` and ``save``. A
        ``KeyboardInterrupt`` propagates after the training envs are closed; the model and
        its normalization stay consistent and can be saved.

        Returns a summary: timesteps, wall times, pre-training losses, the final success
        rate and mean reward over the last ~100 training episodes, and where logs went.
        """
        with _one_torch_thread():
            return self._fit(labels, log_dir, progress, callback, reset_num_timesteps)

    def _fit(self, labels: Sequence[OracleLabel], log_dir: str | Path | None, progress: bool,
             callback: BaseCallback | list[BaseCallback] | None,
             reset_num_timesteps: bool) -> dict[str, Any]:
        s = self.settings
        t0 = time.perf_counter()
        log_path = None if log_dir is None else Path(log_dir)
        summary: dict[str, Any] = {"algorithm": s.algorithm, "backend": self.backend,
                                   "warm_start": False, "pretrain_loss": math.nan,
                                   "pretrain_median_rel_error": math.nan,
                                   "prefill_transitions": 0, "critic_pretrain_loss": math.nan,
                                   "warm_start_wall_s": 0.0}
        resume = not reset_num_timesteps and self._model is not None
        self._venv = venv = _make_vec_env(self.env_kwargs, s)
        try:
            vecnorm = VecNormalize(venv, norm_obs=True, norm_reward=False)
            if resume:
                assert self._vecnorm is not None and self._model is not None
                # A fresh wrapper around the new envs, carrying the saved statistics.
                vecnorm.obs_rms = self._vecnorm.obs_rms.copy()
                self._vecnorm = vecnorm
                self._model.set_env(vecnorm)
                self._model._last_obs = None  # the old envs are gone: make learn() reset
            else:
                self._vecnorm = vecnorm
                usable = [lab for lab in labels if lab.feasible and math.isfinite(lab.force_n)]
                do_warm = s.warm_start and bool(usable)
                if s.warm_start and not usable:
                    logger.warning("no feasible labels: training without a warm start")
                prefilled = len(usable) * len(s.prefill_force_factors) if (
                    do_warm and s.prefill != "none") else 0
                self._model = self._build_model(vecnorm, warm=do_warm, n_prefill=prefilled)
                if do_warm:
                    summary.update(self._warm_start(usable))
            remaining = s.total_timesteps - (self._model.num_timesteps if resume else 0)
            tracker = _ProgressCallback(None if log_path is None else log_path / PROGRESS_FILE,
                                        s.progress_interval)
            if log_path is not None:
                formats = ["csv"]
                summary["tensorboard"] = _tensorboard_available()
                if summary["tensorboard"]:
                    formats.append("tensorboard")
                else:
                    logger.info("tensorboard is not installed: SB3 logs to CSV only")
                self._model.set_logger(configure(str(log_path), formats))
            callbacks: list[BaseCallback] = [tracker]
            if callback is not None:
                callbacks += callback if isinstance(callback, list) else [callback]
            t_rl = time.perf_counter()
            if remaining > 0:
                self._model.learn(remaining, callback=CallbackList(callbacks),
                                  reset_num_timesteps=not resume, progress_bar=progress)
            summary.update(tracker.summary())
            summary["rl_wall_s"] = time.perf_counter() - t_rl
        finally:
            # Reached on KeyboardInterrupt too: the envs are closed, the model stays usable.
            self._close_envs()
        summary.update(timesteps=self.num_timesteps, rl_timesteps=max(remaining, 0),
                       wall_s=time.perf_counter() - t0,
                       log_dir=None if log_path is None else str(log_path))
        summary["final_success_rate"] = summary.pop("success_rate")
        summary["final_mean_reward"] = summary.pop("mean_reward")
        return summary

    def predict(self, observation: np.ndarray) -> float:
        """Deterministic command for one observation: N (force mode) or m (displacement)."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim != 1:
            raise ValueError(f"observation must be 1-D, got shape {obs.shape}; use"
                             " predict_batch for several")
        return float(self.predict_batch(obs[None, :])[0])

    def predict_batch(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic commands (n,) for observations (n, len(observation_names))."""
        model = self._require_model()
        obs = np.asarray(observations, dtype=np.float32)
        n_obs = len(self.observation_names)
        if obs.ndim != 2 or obs.shape[1] != n_obs:
            raise ValueError(f"observations must have shape (n, {n_obs}), got {obs.shape}")
        with _one_torch_thread():
            actions, _ = model.predict(self._normalize(obs), deterministic=True)
        return self._command(np.asarray(actions, dtype=np.float64).reshape(len(obs)))

    def save(self, directory: str | Path) -> None:
        """Write sb3_model.zip, vecnormalize.pkl (+ sb3_replay.pkl for TD3/SAC) and
        sb3_meta.json into ``directory``, each via a temporary file and a rename; the meta
        file is written last, so its presence marks a complete save."""
        model = self._require_model()
        assert self._vecnorm is not None
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        _atomic_replace(lambda p: model.save(p), out / MODEL_FILE, ".zip")
        _atomic_replace(lambda p: self._save_vecnorm(p), out / VECNORMALIZE_FILE, ".pkl")
        if getattr(model, "replay_buffer", None) is not None:
            _atomic_replace(lambda p: model.save_replay_buffer(p), out / REPLAY_FILE, ".pkl")
        env_json, dropped = _env_kwargs_to_json(self.env_kwargs)
        meta = {"version": META_VERSION, "settings": self.settings.to_dict(),
                "env_kwargs": env_json, "env_kwargs_dropped": dropped,
                "backend": self.backend, "control_mode": self.control_mode,
                "command_max": self.command_max,
                "observation_names": list(self.observation_names),
                "num_timesteps": self.num_timesteps}
        _atomic_replace(lambda p: p.write_text(json.dumps(meta, indent=1)), out / META_FILE,
                        ".json")

    @classmethod
    def load(cls, directory: str | Path,
             env_kwargs: dict[str, Any] | None = None) -> SB3Regressor:
        """Read a directory written by :meth:`save`. ``env_kwargs`` replaces the saved ones
        (needed to resume training when some were not JSON-serializable)."""
        path = Path(directory)
        meta_path = path / META_FILE
        if not meta_path.is_file():
            raise ValueError(f"{path} holds no {META_FILE}: not a saved SB3Regressor (or the"
                             " save was interrupted)")
        meta = json.loads(meta_path.read_text())
        settings = SB3Settings.from_dict(meta["settings"])
        kwargs = env_kwargs if env_kwargs is not None else _env_kwargs_from_json(
            meta["env_kwargs"])
        agent = cls(settings, kwargs)
        if tuple(meta["observation_names"]) != agent.observation_names:
            raise ValueError(f"{path}: saved observation_names {meta['observation_names']}"
                             f" differ from the env's {list(agent.observation_names)}")
        algo = _ALGORITHM_CLASSES[settings.algorithm]
        agent._model = algo.load(path / MODEL_FILE, device="cpu")
        replay = path / REPLAY_FILE
        if replay.is_file() and hasattr(agent._model, "load_replay_buffer"):
            agent._model.load_replay_buffer(replay)
        with (path / VECNORMALIZE_FILE).open("rb") as fh:
            agent._vecnorm = pickle.load(fh)  # noqa: S301 - our own file, as SB3's load does
        agent._vecnorm.training = False
        return agent

    # -- building ---------------------------------------------------------------------------
    def _build_model(self, env: VecNormalize, warm: bool, n_prefill: int) -> BaseAlgorithm:
        s = self.settings
        common: dict[str, Any] = {"learning_rate": s.learning_rate, "seed": s.seed,
                                  "verbose": 0, "device": "cpu"}
        arch = list(s.net_arch)
        # Room for every transition of this run: a buffer that wraps would drop the pre-fill.
        buffer_size = (s.total_timesteps + n_prefill) // s.n_envs + s.n_envs + 1
        learning_starts = 0 if warm else _COLD_LEARNING_STARTS
        if s.algorithm == "td3":
            noise = (NormalActionNoise(np.zeros(1), np.full(1, s.action_noise_std))
                     if s.action_noise_std > 0 else None)
            # Target-policy noise is inert in one-step episodes (design.md); kept equal to
            # the action noise as in the measured run.
            return TD3("MlpPolicy", env, buffer_size=buffer_size, batch_size=s.batch_size,
                       learning_starts=learning_starts, action_noise=noise,
                       target_policy_noise=max(s.action_noise_std, _LOG_STD_MIN),
                       train_freq=1, gradient_steps=-1,
                       policy_kwargs={"net_arch": arch}, **common)
        if s.algorithm == "sac":
            return SAC("MlpPolicy", env, buffer_size=buffer_size, batch_size=s.batch_size,
                       learning_starts=learning_starts, train_freq=1, gradient_steps=-1,
                       policy_kwargs={"net_arch": arch}, **common)
        # Never more rollout steps than the budget: PPO always completes a whole rollout.
        n_steps = max(min(_PPO_STEPS_PER_ENV, s.total_timesteps // s.n_envs), _PPO_MIN_STEPS)
        return PPO("MlpPolicy", env, n_steps=n_steps,
                   batch_size=min(s.batch_size, n_steps * s.n_envs),
                   policy_kwargs={"net_arch": {"pi": arch, "vf": arch},
                                  "log_std_init": math.log(max(s.action_noise_std,
                                                               _LOG_STD_MIN))},
                   **common)

    # -- warm start -------------------------------------------------------------------------
    def _warm_start(self, labels: list[OracleLabel]) -> dict[str, Any]:
        """Seed the obs statistics, pre-train the actor, pre-fill and pre-train the critic."""
        if self.control_mode != "force":
            raise ValueError("warm_start needs control_mode='force' (labels give F*, not a"
                             " palm travel); set SB3Settings.warm_start=False")
        s = self.settings
        t0 = time.perf_counter()
        rng = np.random.default_rng(s.seed)
        raw = np.stack([np.asarray(lab.observation, dtype=np.float32) for lab in labels])
        feats = log_features(raw) if s.log_features else raw
        assert self._vecnorm is not None and self._model is not None
        rms = self._vecnorm.obs_rms
        rms.mean = feats.mean(axis=0).astype(np.float64)
        rms.var = feats.var(axis=0).astype(np.float64)
        rms.count = float(len(feats))
        target_n = np.array([lab.force_n for lab in labels]) * (1.0 + s.force_margin)
        loss, rel = self._pretrain_actor(self._vecnorm.normalize_obs(feats), target_n, rng)
        out: dict[str, Any] = {"warm_start": True, "pretrain_loss": loss,
                               "pretrain_median_rel_error": rel, "pretrain_labels": len(labels)}
        buffer = getattr(self._model, "replay_buffer", None)
        if buffer is not None and s.prefill != "none":
            obs, actions, rewards = self._prefill_transitions(labels, feats)
            self._add_to_buffer(obs, actions, rewards)
            out["prefill_transitions"] = len(rewards)
            out["prefill_success_rate"] = float(np.mean(rewards > 0))
            out["critic_pretrain_loss"] = self._pretrain_critic()
        out["warm_start_wall_s"] = time.perf_counter() - t0
        return out

    def _deterministic_action(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """The policy's deterministic action (differentiable) and its log-std if it has one."""
        model = self._require_model()
        if isinstance(model, TD3):
            return model.actor(obs), None
        if isinstance(model, SAC):
            mean, log_std, _ = model.actor.get_action_dist_params(obs)
            return th.tanh(mean), log_std
        dist = model.policy.get_distribution(obs)
        return dist.distribution.mean, None

    def _actor_parameters(self) -> list[th.nn.Parameter]:
        model = self._require_model()
        if isinstance(model, (TD3, SAC)):
            return list(model.actor.parameters())
        # PPO: the value head gets no gradient from this loss, so Adam leaves it alone.
        return [p for name, p in model.policy.named_parameters() if name != "log_std"]

    def _pretrain_actor(self, obs_norm: np.ndarray, target_n: np.ndarray,
                        rng: np.random.Generator) -> tuple[float, float]:
        """Regress the deterministic command on the target with a relative squared error."""
        s = self.settings
        model = self._require_model()
        obs_t = th.as_tensor(obs_norm, dtype=th.float32)
        target_t = th.as_tensor(target_n, dtype=th.float32)
        log_std_target = math.log(max(s.action_noise_std, _LOG_STD_MIN))
        params = self._actor_parameters()
        optimizer = th.optim.Adam(params, lr=s.learning_rate)
        n = len(obs_norm)
        model.policy.set_training_mode(True)
        for _ in range(s.pretrain_epochs):
            order = rng.permutation(n)
            for start in range(0, n, s.batch_size):
                idx = th.as_tensor(order[start:start + s.batch_size])
                action, log_std = self._deterministic_action(obs_t[idx])
                loss = self._relative_loss(action[:, 0], target_t[idx])
                if log_std is not None:
                    # SAC would otherwise start exploring at std ~1 around a good mean.
                    loss = loss + th.mean((log_std - log_std_target) ** 2)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
        model.policy.set_training_mode(False)
        with th.no_grad():
            action, _ = self._deterministic_action(obs_t)
            final = float(self._relative_loss(action[:, 0], target_t))
            command = self._command(action[:, 0].numpy().astype(np.float64))
        if isinstance(model, TD3):
            model.actor_target.load_state_dict(model.actor.state_dict())
        rel = float(np.median(np.abs(command / target_n - 1.0)))
        logger.info("actor pre-training on %d labels: loss %.4g, median |rel err| %.3f",
                    n, final, rel)
        return final, rel

    def _relative_loss(self, action: th.Tensor, target_n: th.Tensor) -> th.Tensor:
        command = (action.clamp(-1.0, 1.0) + 1.0) / 2.0 * self.command_max
        return th.mean(((command - target_n) / target_n) ** 2)

    def _prefill_transitions(self, labels: list[OracleLabel], feats: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(obs features, actions, rewards) for each label at each F* multiple."""
        s = self.settings
        factors = np.asarray(s.prefill_force_factors)
        success_reward, force_cost, failure_penalty, max_force = self._reward_weights
        obs_rows, actions, rewards = [], [], []
        rig = None
        if s.prefill == "trials":
            kwargs = dict(self._backend_kwargs)
            if self.backend == "particles":
                kwargs["batch_size"] = len(factors)  # one batched pass per label
            rig = make_backend(self.backend, **kwargs)
        try:
            for lab, feat in zip(labels, feats, strict=True):
                forces = np.clip(lab.force_n * factors, 0.0, max_force)
                if rig is None:
                    success = forces >= lab.force_n
                    steady = forces
                else:
                    results = []
                    try:
                        for start in range(0, len(forces), rig.batch_size):
                            chunk = forces[start:start + rig.batch_size]
                            results += grasp_trial(rig, lab.spec, chunk, "force",
                                                   self._trial_settings)
                    except SimulationDiverged as exc:
                        logger.warning("pre-fill skips a label whose trials diverged: %s", exc)
                        continue
                    success = np.array([r.success for r in results])
                    steady = np.array([r.steady_force_n for r in results])
                # The env's reward (SqueezeLiftEnv docstring, Rewards table).
                reward = np.where(success, success_reward - force_cost * steady / max_force,
                                  failure_penalty)
                obs_rows.append(np.repeat(feat[None], len(forces), axis=0))
                actions.append(2.0 * forces / self.command_max - 1.0)
                rewards.append(reward)
        finally:
            if rig is not None:
                rig.close()
        return (np.concatenate(obs_rows), np.concatenate(actions)[:, None].astype(np.float32),
                np.concatenate(rewards).astype(np.float32))

    def _add_to_buffer(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray) -> None:
        """Add terminal one-step transitions, ``n_envs`` at a time (the buffer's layout)."""
        model = self._require_model()
        buffer = model.replay_buffer  # type: ignore[attr-defined]
        k = buffer.n_envs
        pad = (-len(rewards)) % k  # repeat the first rows to fill the last slot row
        idx = np.concatenate([np.arange(len(rewards)), np.arange(pad)])
        for start in range(0, len(idx), k):
            rows = idx[start:start + k]
            buffer.add(obs[rows], obs[rows], actions[rows], rewards[rows],
                       np.ones(k, dtype=np.float32), [{} for _ in range(k)])

    def _pretrain_critic(self) -> float:
        """Fit Q(s, a) to r on the buffer (every pre-filled transition is terminal)."""
        s = self.settings
        model = self._require_model()
        critic = model.critic  # type: ignore[attr-defined]
        loss_value = math.nan
        critic.set_training_mode(True)
        for _ in range(s.critic_pretrain_steps):
            batch = model.replay_buffer.sample(s.batch_size, env=self._vecnorm)  # type: ignore[attr-defined]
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

    # -- helpers ----------------------------------------------------------------------------
    def _require_model(self) -> BaseAlgorithm:
        if self._model is None:
            raise RuntimeError("the SB3Regressor has no model yet: call fit() or load() first")
        return self._model

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        assert self._vecnorm is not None
        feats = log_features(obs) if self.settings.log_features else obs
        return self._vecnorm.normalize_obs(feats)

    def _command(self, actions: np.ndarray) -> np.ndarray:
        """Action in [-1, 1] → physical command, exactly as SqueezeLiftEnv.step maps it."""
        return (np.clip(actions, -1.0, 1.0) + 1.0) / 2.0 * self.command_max

    def _save_vecnorm(self, path: Path) -> None:
        vecnorm = self._vecnorm
        assert vecnorm is not None
        # VecNormalize pickles itself without its envs but expects the attributes it drops
        # to exist; a loaded one lacks them (read __dict__: its __getattr__ would recurse).
        for name, default in (("class_attributes", {}), ("returns", np.zeros(1))):
            if name not in vecnorm.__dict__:
                vecnorm.__dict__[name] = default
        vecnorm.save(str(path))

    def _close_envs(self) -> None:
        venv, self._venv = self._venv, None
        if venv is None:
            return
        try:
            venv.close()
        except (OSError, EOFError, BrokenPipeError) as exc:
            # After Ctrl-C the workers may already have exited with the signal.
            logger.warning("closing the training envs failed: %s", exc)


def _tensorboard_available() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True
