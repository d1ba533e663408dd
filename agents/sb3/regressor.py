"""An SB3 agent on SqueezeLift-v0 whose deterministic policy maps the probe observation to
the grasp command, warm-started from oracle labels.

Why a warm start: RL alone needs far more grasp trials than a regressor on the oracle labels
to come near F* (docs/measurements.md, 'SB3 agent'). So, before any RL trial, the actor is
regressed on the labels, the replay buffer is pre-filled with grasp trials around F* and
the critic is fitted to them (:mod:`softgrasp.agents.sb3.warm_start`).

Then ``model.learn`` runs ``total_timesteps`` env trials. Observations pass through
:class:`~softgrasp.agents.sb3.training_envs.LogFeatures` (weight, D and the probe compression span
decades) and
SB3's ``VecNormalize`` (``norm_obs=True``, ``norm_reward=False``), whose statistics are
seeded from the labels and saved with the model. The command is the env's own
:func:`~softgrasp.envs.actions.action_to_command` of the action.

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

import dataclasses
import io
import json
import logging
import math
import pickle
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from softgrasp.agents.sb3.logs import sb3_logger
from softgrasp.agents.sb3.settings import ALGORITHMS, PREFILL_MODES, SB3Settings
from softgrasp.agents.sb3.training_envs import (
    PROGRESS_COLUMNS,
    PROGRESS_FILE,
    ActionMap,
    ProgressCallback,
    TrialsProgressBar,
    env_kwargs_from_json,
    env_kwargs_to_json,
    log_features,
    make_vec_env,
    training_env_kwargs,
)
from softgrasp.agents.sb3.warm_start import TD3BC, build_model, warm_start
from softgrasp.envs.labels.executors import LOCAL, ExecutorSettings
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.model.families import family_friction
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.envs.util.files import atomic_write_bytes, atomic_write_json

__all__ = ["ALGORITHMS", "META_FILE", "MODEL_FILE", "PREFILL_MODES", "PROGRESS_COLUMNS",
           "PROGRESS_FILE", "REPLAY_FILE", "VECNORMALIZE_FILE", "WARM_START_DIR", "SB3Regressor",
           "SB3Settings"]

logger = logging.getLogger(__name__)

_ALGORITHM_CLASSES: dict[str, type[BaseAlgorithm]] = {"td3": TD3BC, "sac": SAC, "ppo": PPO}

MODEL_FILE = "sb3_model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
REPLAY_FILE = "sb3_replay.pkl"
META_FILE = "sb3_meta.json"
BC_FILE = "sb3_bc.npz"
WARM_START_DIR = "sb3_warm_start"
"""Where train.py saves the agent before its first RL trial (evaluate.py scores it too)."""
META_VERSION = 2
"""2: the action map (residual on the Coulomb prior) is saved; a version-1 save was
trained with the env's linear action map and loads with ``action_mode="absolute"``."""

@contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Run torch single-threaded, then restore the caller's setting.

    These networks are a few 64-unit layers: with the env workers busy, torch's extra
    threads spin-wait on each other and a gradient step gets far slower
    (docs/measurements.md, 'SB3 agent').
    """
    previous = th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(previous)


def _to_bytes(write: Callable[[io.BytesIO], None]) -> bytes:
    """What ``write`` writes to a file object (SB3's savers take one as well as a path)."""
    buf = io.BytesIO()
    write(buf)
    return buf.getvalue()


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
        self.command_max: float = probe_env.command_max
        self._reward_weights = probe_env.reward_weights
        self.action_map = self._make_action_map(probe_env)
        """Policy action -> command: linear, or the residual on the Coulomb prior."""
        self._train_env_kwargs = training_env_kwargs(self.env_kwargs,
                                                     settings.train_weight_margin)
        """The RL envs' and the pre-fill's kwargs: the saved ones, with the weight margin."""
        self._train_rig = dataclasses.replace(
            probe_env.rig_setup,
            trial=self._train_env_kwargs.get("trial_settings") or probe_env.rig_setup.trial)
        probe_env.close()
        self._model: BaseAlgorithm | None = None
        self._vecnorm: VecNormalize | None = None
        self._venv: VecEnv | None = None
        self.warm_start_summary: dict[str, Any] = {}
        """What the warm start did (saved with the model, so a resumed run still tells it)."""
        self.episodes = 0
        """RL episodes so far (saved with the model: a resumed run's count goes on)."""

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
        warm_start_dir: str | Path | None = None,
        executor: ExecutorSettings = LOCAL,
    ) -> dict[str, Any]:
        """Warm-start from ``labels`` (if enabled and any are feasible), then RL.

        With ``warm_start_dir`` the warm-started agent is saved there before any RL trial,
        so that evaluation can score the policy before RL beside the one after it.

        ``executor`` Ray runs the training envs as Ray actors on the cluster this process
        has joined (``settings.n_envs / settings.envs_per_worker`` of them); the model is
        the local run's for the same settings and seeds.

        With ``reset_num_timesteps=False`` on an agent already trained (or loaded), the
        warm start is skipped and RL continues until ``settings.total_timesteps`` trials in
        all: the resume path after a ``KeyboardInterrupt`` and ``save``. A
        ``KeyboardInterrupt`` propagates after the training envs are closed; the model and
        its normalization stay consistent and can be saved.

        Returns a summary: timesteps, wall times, pre-training losses, the final success
        rate and mean reward over the last ~100 training episodes, and where logs went.
        """
        with _one_torch_thread():
            return self._fit(labels, log_dir, progress, callback, reset_num_timesteps,
                             warm_start_dir, executor)

    def _fit(self, labels: Sequence[OracleLabel], log_dir: str | Path | None, progress: bool,
             callback: BaseCallback | list[BaseCallback] | None,
             reset_num_timesteps: bool, warm_start_dir: str | Path | None,
             executor: ExecutorSettings) -> dict[str, Any]:
        s = self.settings
        t0 = time.perf_counter()
        log_path = None if log_dir is None else Path(log_dir)
        summary: dict[str, Any] = {"algorithm": s.algorithm, "backend": self.backend,
                                   "warm_start": False, "pretrain_loss": math.nan,
                                   "pretrain_median_rel_error": math.nan,
                                   "prefill_transitions": 0, "critic_pretrain_loss": math.nan,
                                   "warm_start_wall_s": 0.0}
        resume = not reset_num_timesteps and self._model is not None
        tracker: ProgressCallback | None = None
        self._venv = venv = make_vec_env(self._train_env_kwargs, s.n_envs, s.log_features,
                                         self.action_map, s.envs_per_worker, executor)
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
                self._model = build_model(s, vecnorm, warm=do_warm, n_prefill=prefilled)
                if do_warm:
                    self.warm_start_summary = warm_start(
                        self._model, vecnorm, usable, s, control_mode=self.control_mode,
                        command_max=self.action_map, rig=self._train_rig,
                        weights=self._reward_weights, progress=progress)
                    if warm_start_dir is not None:
                        self.save(warm_start_dir)
            summary.update(self.warm_start_summary)
            remaining = s.total_timesteps - (self._model.num_timesteps if resume else 0)
            tracker = ProgressCallback(None if log_path is None else log_path / PROGRESS_FILE,
                                        s.progress_interval, self.episodes if resume else 0)
            if log_path is not None:
                formats = ["csv"]
                summary["tensorboard"] = _tensorboard_available()
                if summary["tensorboard"]:
                    formats.append("tensorboard")
                else:
                    logger.info("tensorboard is not installed: SB3 logs to CSV only")
                self._model.set_logger(sb3_logger(log_path, formats, resume))
            else:
                # SB3's own default would make an empty SB3-<time> folder in the temp dir at
                # every learn() call.
                self._model.set_logger(Logger(folder=None, output_formats=[]))
            callbacks: list[BaseCallback] = [tracker]
            if progress and remaining > 0:
                callbacks.append(TrialsProgressBar(remaining))
            if callback is not None:
                callbacks += callback if isinstance(callback, list) else [callback]
            t_rl = time.perf_counter()
            if remaining > 0:
                self._model.learn(remaining, callback=CallbackList(callbacks),
                                  reset_num_timesteps=not resume)
            summary.update(tracker.summary())
            summary["rl_wall_s"] = time.perf_counter() - t_rl
        finally:
            # Reached on KeyboardInterrupt too: the envs are closed, the model stays usable.
            self._close_envs()
            if tracker is not None:
                self.episodes = tracker.episodes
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
        weight_n = self.action_map.basis(obs)
        return np.asarray(self.action_map.command(
            np.asarray(actions, dtype=np.float64).reshape(len(obs)), weight_n), dtype=np.float64)

    def save(self, directory: str | Path) -> None:
        """Write sb3_model.zip, vecnormalize.pkl (+ sb3_replay.pkl for TD3/SAC) and
        sb3_meta.json into ``directory``, each via a temporary file and a rename; the meta
        file is written last, so its presence marks a complete save."""
        model = self._require_model()
        assert self._vecnorm is not None
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / MODEL_FILE, _to_bytes(model.save))
        atomic_write_bytes(out / VECNORMALIZE_FILE, self._vecnorm_bytes())
        if getattr(model, "replay_buffer", None) is not None:
            atomic_write_bytes(out / REPLAY_FILE, _to_bytes(model.save_replay_buffer))
        if isinstance(model, TD3BC) and model.bc_feats is not None:
            # The behaviour-cloning targets: a resumed TD3+BC run goes on cloning them.
            assert model.bc_actions is not None
            atomic_write_bytes(out / BC_FILE, _to_bytes(lambda fh: np.savez(
                fh, feats=model.bc_feats, actions=model.bc_actions.numpy()[:, 0])))
        env_json, dropped = env_kwargs_to_json(self.env_kwargs)
        meta = {"version": META_VERSION, "settings": self.settings.to_dict(),
                "env_kwargs": env_json, "env_kwargs_dropped": dropped,
                "backend": self.backend, "control_mode": self.control_mode,
                "command_max": self.command_max, "action_map": self.action_map.to_dict(),
                "observation_names": list(self.observation_names),
                "num_timesteps": self.num_timesteps, "episodes": self.episodes,
                "warm_start_summary": self.warm_start_summary}
        atomic_write_json(out / META_FILE, meta)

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
        saved = dict(meta["settings"])
        saved.setdefault("action_mode", "absolute")  # a version-1 save: the linear map
        settings = SB3Settings.from_dict(saved)
        kwargs = env_kwargs if env_kwargs is not None else env_kwargs_from_json(
            meta["env_kwargs"])
        agent = cls(settings, kwargs)
        if meta.get("action_map"):  # the map it was trained with, whatever the env now says
            agent.action_map = ActionMap(**meta["action_map"])
        if tuple(meta["observation_names"]) != agent.observation_names:
            raise ValueError(f"{path}: saved observation_names {meta['observation_names']}"
                             f" differ from the env's {list(agent.observation_names)}")
        algo = _ALGORITHM_CLASSES[settings.algorithm]
        agent._model = algo.load(path / MODEL_FILE, device="cpu")
        bc_path = path / BC_FILE
        if bc_path.is_file() and isinstance(agent._model, TD3BC):
            with np.load(bc_path) as bc:
                agent._model.set_bc(bc["feats"], bc["actions"], settings.bc_alpha)
        replay = path / REPLAY_FILE
        if replay.is_file() and hasattr(agent._model, "load_replay_buffer"):
            agent._model.load_replay_buffer(replay)
        with (path / VECNORMALIZE_FILE).open("rb") as fh:
            agent._vecnorm = pickle.load(fh)  # noqa: S301 - our own file, as SB3's load does
        agent._vecnorm.training = False
        agent.warm_start_summary = dict(meta.get("warm_start_summary") or {})
        agent.episodes = int(meta.get("episodes", 0))  # a save before it was kept: 0
        return agent

    # -- helpers ----------------------------------------------------------------------------
    def _make_action_map(self, env: SqueezeLiftEnv) -> ActionMap:
        if self.settings.action_mode == "absolute":
            return ActionMap(self.command_max)
        names = self.observation_names
        return ActionMap(self.command_max, self.settings.residual_scale,
                         family_friction(env.object_family),
                         env.trial_settings.lift_peak_accel_m_s2(), names.index("weight_n"),
                         names.index("friction") if "friction" in names else None,
                         names.index("deformability_n_per_m")
                         if self.control_mode == "displacement" else None)

    def _require_model(self) -> BaseAlgorithm:
        if self._model is None:
            raise RuntimeError("the SB3Regressor has no model yet: call fit() or load() first")
        return self._model

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        assert self._vecnorm is not None
        feats = log_features(obs) if self.settings.log_features else obs
        return self._vecnorm.normalize_obs(feats)

    def _vecnorm_bytes(self) -> bytes:
        """The pickle ``VecNormalize.save`` writes (and :meth:`load` reads)."""
        vecnorm = self._vecnorm
        assert vecnorm is not None
        # VecNormalize pickles itself without its envs but expects the attributes it drops
        # to exist; a loaded one lacks them (read __dict__: its __getattr__ would recurse).
        for name, default in (("class_attributes", {}), ("returns", np.zeros(1))):
            if name not in vecnorm.__dict__:
                vecnorm.__dict__[name] = default
        return pickle.dumps(vecnorm)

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
