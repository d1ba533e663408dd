"""The SB3 agent's settings: a typed dataclass, validated at construction.

Kept apart from the agent (no torch import), so a config's ``sb3:`` section is checked
when the config is loaded, before any work starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from softgrasp.envs.util.validation import (
    Bounds,
    check_bool,
    check_choice,
    check_sequence,
    settings_from_dict,
    settings_to_dict,
    validate_fields,
)

ALGORITHMS = ("td3", "sac", "ppo")
PREFILL_MODES = ("trials", "labels", "none")
ACTION_MODES = ("residual", "absolute")

_COUNT = Bounds(0, 1e9, integer=True)
_SETTINGS_BOUNDS = {
    "total_timesteps": _COUNT,
    "pretrain_epochs": Bounds(0, 1e6, integer=True),
    "action_noise_std": Bounds(0.0, 1.0),
    "learning_rate": Bounds(1e-8, 1.0),
    "batch_size": Bounds(1, 1e6, integer=True),
    "force_margin": Bounds(0.0, 1.0),
    "n_envs": Bounds(1, 256, integer=True),
    "envs_per_worker": Bounds(1, 256, integer=True),
    "seed": Bounds(0, 2**32 - 1, integer=True),
    "critic_pretrain_steps": Bounds(0, 1e7, integer=True),
    "progress_interval": Bounds(1, 1e9, integer=True),
    "residual_scale": Bounds(0.0, 5.0, low_inclusive=False),
    "gamma": Bounds(0.0, 1.0),
    "bc_alpha": Bounds(0.0, 1e6),
    "train_weight_margin": Bounds(0.0, 1.0),
}
_LAYER_WIDTH = Bounds(1, 1e5, integer=True)
_FORCE_FACTOR = Bounds(1e-3, 1e3)



@dataclass(frozen=True)
class SB3Settings:
    """How the SB3 grasp-force agent is built, warm-started and trained."""

    algorithm: str = "td3"
    """SB3 algorithm: "td3" (default: best measured), "sac" or "ppo"."""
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
    """Training envs. With the local executor: one in-process (a ``DummyVecEnv``), else
    SB3's ``SubprocVecEnv`` of one env per process (``envs_per_worker`` 1) or
    ``n_envs / envs_per_worker`` processes; with ``--executor ray``, that many Ray actors
    (``softgrasp.agents.sb3.worker_vec_env``). The split changes no transition."""
    envs_per_worker: int = 1
    """Envs each worker process or Ray actor holds and steps in lockstep (a divisor of
    ``n_envs``): fewer workers than envs, for clusters whose CPUs are fewer than the envs."""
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
    action_mode: str = "residual"
    """"residual": the action is a log-multiplier on the Coulomb prior from the measured
    weight, F = W(1 + a_max/g)/(2 mu_nominal) · exp(residual_scale · action) (force mode
    only); "absolute": the env's linear map of [-1, 1] onto [0, max_force_n]."""
    residual_scale: float = 0.5
    """Log-range of the residual: 0.5 lets the policy reach ×0.61 … ×1.65 of the prior."""
    gamma: float = 0.0
    """Discount. Episodes are one grasp (terminated=True), so Q is the one-step expected
    reward; 0 makes that explicit (no bootstrapped target at all)."""
    sac_target_entropy: bool = True
    """SAC only: target the entropy of a Gaussian of ``action_noise_std`` (tuned to the
    exploration the other algorithms use) instead of SB3's "auto" (-dim(A) = -1)."""
    bc_alpha: float = 0.0
    """TD3 only: > 0 adds TD3+BC's behaviour-cloning term to the actor loss,
    -λ·Q(s, π(s)) + (π(s) - a_label(s))², λ = bc_alpha / mean|Q|, on the warm-start
    labels' observations and target actions (0: plain TD3)."""
    train_weight_margin: float = 0.0
    """The RL and pre-fill trials lift the object with its weight raised by this fraction
    (``TrialSettings.lift_weight_scale`` = 1 + margin, from the lift's start), so the reward
    pays only for a grasp that would also hold a heavier object: a safety margin inside the
    reward, as the learning table's ``safety_margin`` is one on its retrieval. Scoring and
    the saved env keep the object's own weight."""

    def __post_init__(self) -> None:
        check_choice("SB3Settings.algorithm", self.algorithm, ALGORITHMS)
        check_choice("SB3Settings.prefill", self.prefill, PREFILL_MODES)
        check_choice("SB3Settings.action_mode", self.action_mode, ACTION_MODES)
        for name in ("warm_start", "log_features", "sac_target_entropy"):
            check_bool(f"SB3Settings.{name}", getattr(self, name))
        validate_fields(self, _SETTINGS_BOUNDS)
        if self.n_envs % self.envs_per_worker:
            raise ValueError(f"SB3Settings.envs_per_worker={self.envs_per_worker!r} must divide"
                             f" SB3Settings.n_envs={self.n_envs!r}: each worker holds as many"
                             " envs")
        arch = check_sequence("SB3Settings.net_arch", self.net_arch, _LAYER_WIDTH,
                              "layer widths")
        object.__setattr__(self, "net_arch", tuple(int(w) for w in arch))
        factors = check_sequence("SB3Settings.prefill_force_factors", self.prefill_force_factors,
                                 _FORCE_FACTOR, "multiples of F*")
        object.__setattr__(self, "prefill_force_factors", tuple(float(f) for f in factors))

    def to_dict(self) -> dict[str, Any]:
        return settings_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SB3Settings:
        return settings_from_dict(cls, d)
