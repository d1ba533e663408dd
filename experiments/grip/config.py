"""Settings of the GripForce-v0 experiment (``configs/grip_force.yaml``), validated at load."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from softgrasp.agents.grip.controllers import ReflexSettings
from softgrasp.agents.grip.sb3 import ALGORITHMS, check_residual
from softgrasp.envs.physics import BACKENDS
from softgrasp.envs.util.validation import Bounds, check_choice, validate_fields
from softgrasp.experiments.config import apply_overrides, from_dict, resolve_config


@dataclass(frozen=True)
class GripRLSettings:
    """What the SB3 comparison trains: each algorithm, BC-warm-started from the reflex."""

    algorithms: tuple[str, ...] = ALGORITHMS
    total_timesteps: int = 10_000
    bc_episodes: int = 20
    bc_epochs: int = 300
    residual_scale: float = 1.5
    residual_base: str = "table"
    """What the policy's action 0 commands: ``table`` (the table's force, the first version)
    or ``reflex`` (the slip reflex's command, its state carried; agents/grip/sb3.py)."""
    residual_form: str = "additive"
    """``additive`` (F_base + scale x a x F_ref) or ``multiplicative`` (F_base x exp(scale x a))."""
    learning_rate: float = 3e-4
    gamma: float = 0.98
    seed: int = 0

    def __post_init__(self) -> None:
        for a in self.algorithms:
            check_choice("algorithms", a, ALGORITHMS)
        check_residual(self.residual_base, self.residual_form, self.residual_scale)
        validate_fields(self, {"total_timesteps": Bounds(0, 10**8, integer=True),
                               "bc_episodes": Bounds(0, 10**5, integer=True),
                               "bc_epochs": Bounds(0, 10**5, integer=True)})


@dataclass(frozen=True)
class GripEvalConfig:
    """The whole experiment: table, controllers, training and the unseen test objects."""

    backend: str = "particles"
    train_family: str = "train"
    train_objects: int = 24
    """Training objects: the table's oracle labels and the RL pool (probes memoized)."""
    train_seed: int = 100
    test_family: str = "unseen"
    test_objects: int = 30
    test_seed: int = 7
    episode_seed: int = 1000
    """Episode i of the test is reset with seed episode_seed + i: the same disturbances for
    every controller."""
    oracle_batch_size: int = 8
    reflex: ReflexSettings = field(default_factory=lambda: ReflexSettings(
        gain=1.0, grip_load_ratio=1.5))
    rl: GripRLSettings = field(default_factory=GripRLSettings)
    env: dict[str, Any] = field(default_factory=dict)
    """Extra GripForceEnv arguments (e.g. sensor_noise)."""

    def __post_init__(self) -> None:
        check_choice("backend", self.backend, BACKENDS)
        validate_fields(self, {"train_objects": Bounds(2, 10**5, integer=True),
                               "test_objects": Bounds(1, 10**5, integer=True),
                               "oracle_batch_size": Bounds(1, 1024, integer=True)})


def load_grip_config(path: str | Path, overrides: tuple[str, ...] = ()) -> GripEvalConfig:
    """Read ``path`` (YAML), apply ``key=value`` overrides, validate."""
    data = yaml.safe_load(resolve_config(path).read_text()) or {}
    return from_dict(GripEvalConfig, apply_overrides(data, list(overrides)))
