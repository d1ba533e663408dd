"""Experiment settings: typed dataclasses filled from YAML, strict about keys and types.

``load_config("configs/quick.yaml", ["sb3.total_timesteps=500"])`` reads the file, applies
``--set`` overrides (dotted paths, values parsed as YAML), and builds :class:`TrainConfig`.
A bad key, type or value fails at load with the dotted name of the field in the message.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agents.learning_table import TableSettings
from agents.sb3_settings import SB3Settings
from envs.oracle import OracleSettings
from envs.probes import ProbeSettings
from envs.reward import FORCE_REFERENCES
from envs.trial import TrialSettings
from envs.validation import Bounds, check_choice, check_range


@dataclass(frozen=True)
class EnvConfig:
    """SqueezeLift-v0 arguments used for probing, labelling and SB3 training."""

    backend: str = "particles"
    """Physics backend: "particles" (fast) or "bullet"."""
    control_mode: str = "force"
    """"force" or "displacement"."""
    object_family: str = "train"
    """Training family: a name in configs/objects/ or a path."""
    max_force_n: float = 10.0
    """Force at action +1, N."""
    max_travel_m: float = 0.006
    """Each palm's travel at action +1 (displacement control), m."""
    sensor_noise: float = 0.0
    """Relative std of the observation noise."""
    force_cost: float = 0.5
    """Weight of the force term of the reward (what SB3 trades against failures)."""
    failure_penalty: float = -1.0
    """Reward of a slip, drop or crush."""
    force_reference: str = "max_force"
    """The force cost's F_ref: "max_force" (SqueezeLift-v0) or "coulomb" (v1: the object's
    own Coulomb force, so a percent of excess costs the same on every object)."""
    observe_friction: bool = False
    """Add the slip probe's friction estimate to the observation."""
    probe_forces_n: tuple[float, ...] = ProbeSettings().forces_n
    """The deformability probe's force ladder, N (its shape: scaled to each object)."""


@dataclass(frozen=True)
class OracleConfig:
    """How oracle labels are computed."""

    settings: OracleSettings = field(default_factory=OracleSettings)
    """Bracketing and bisection of the iterative lifting."""
    batch_size: int = 1
    """Forces tried per pass where the backend batches (1 was fastest: docs/measurements.md,
    'Oracle batch size')."""


@dataclass(frozen=True)
class EvalConfig:
    """Defaults of evaluate.py for runs trained with this config."""

    objects: str = "unseen"
    """Test family name or path, or an objects file."""
    n_objects: int = 40
    """How many test objects to draw."""
    refine_rounds: int = 3
    """Rounds of recursive refinement of the table on the test stream."""
    nominal_friction: float = 0.5
    """Friction the Coulomb baseline assumes."""
    seed: int = 1
    """Seed of the test objects (differs from training's)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs."""

    seed: int = 0
    """Seeds object sampling and SB3."""
    n_train_objects: int = 40
    """Training objects drawn from the env's family and labelled by the oracle."""
    env: EnvConfig = field(default_factory=EnvConfig)
    trial: TrialSettings = field(default_factory=TrialSettings)
    oracle: OracleConfig = field(default_factory=OracleConfig)
    table: TableSettings = field(default_factory=TableSettings)
    sb3: dict[str, Any] = field(default_factory=dict)
    """SB3Settings fields (validated by agents.sb3_regressor.SB3Settings)."""
    supervised: dict[str, Any] = field(default_factory=dict)
    """SupervisedSettings fields (agents.supervised_regressor), seeded by ``seed``."""
    evaluate: EvalConfig = field(default_factory=EvalConfig)

    def __post_init__(self) -> None:
        check_range("seed", self.seed, Bounds(0, 2**32 - 1, integer=True))
        check_choice("env.force_reference", self.env.force_reference, FORCE_REFERENCES)
        check_range("n_train_objects", self.n_train_objects, Bounds(1, 10**6, integer=True))
        check_range("oracle.batch_size", self.oracle.batch_size, Bounds(1, 1024, integer=True))
        check_range("evaluate.n_objects", self.evaluate.n_objects, Bounds(1, 10**6, integer=True))
        check_range("evaluate.refine_rounds", self.evaluate.refine_rounds,
                    Bounds(0, 1000, integer=True))
        self.sb3_settings()  # the sb3 section fails here, at load, not after the labels
        self.supervised_settings()

    def sb3_settings(self) -> SB3Settings:
        """The SB3 agent's settings: the ``sb3`` section, seeded by ``seed`` unless it sets
        its own."""
        return from_dict(SB3Settings, {"seed": self.seed, **self.sb3}, "sb3")

    def supervised_settings(self) -> Any:
        """The supervised regressor's settings: the ``supervised`` section, seeded by
        ``seed`` unless it sets its own."""
        from agents.supervised_regressor import SupervisedSettings

        return from_dict(SupervisedSettings, {"seed": self.seed, **self.supervised},
                         "supervised")

    def env_kwargs(self) -> dict[str, Any]:
        """SqueezeLiftEnv constructor arguments."""
        e = self.env
        return {"backend": e.backend, "control_mode": e.control_mode,
                "object_family": e.object_family, "max_force_n": e.max_force_n,
                "max_travel_m": e.max_travel_m,
                "sensor_noise": e.sensor_noise, "observe_friction": e.observe_friction,
                "force_cost": e.force_cost, "failure_penalty": e.failure_penalty,
                "force_reference": e.force_reference,
                "probe_forces_n": tuple(e.probe_forces_n), "trial_settings": self.trial}


def _convert(tp: Any, value: Any, name: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ValueError(f"{name} must be a mapping of {tp.__name__} fields, got {value!r}")
        return from_dict(tp, value, name)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, name)
    if origin is tuple:
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise ValueError(f"{name}={value!r} must be a list")
        inner = typing.get_args(tp)[0]
        return tuple(_convert(inner, v, f"{name}[{i}]") for i, v in enumerate(value))
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{name}={value!r} must be a mapping")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name}={value!r} must be true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}={value!r} must be an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}={value!r} must be a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{name}={value!r} must be a string")
        return value
    return value


def from_dict(cls: type, data: Mapping[str, Any], prefix: str = "") -> Any:
    """Build dataclass ``cls`` from ``data``; unknown keys and bad types name the field."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        where = f" in {prefix}" if prefix else ""
        raise ValueError(f"unknown setting(s) {unknown}{where}; allowed: {sorted(names)}")
    kwargs = {k: _convert(hints[k], v, f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{prefix}: {exc}" if prefix else str(exc)) from exc


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``key.sub=value`` strings (values parsed as YAML) to a nested dict."""
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"--set {item!r} must look like key=value (e.g. seed=3)")
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {item!r}: {part!r} is not a section")
        node[parts[-1]] = yaml.safe_load(raw)
    return data


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> TrainConfig:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f"config {path} cannot be read: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ValueError(f"config {path} does not parse as YAML: {exc}") from exc
    if data is None:
        raise ValueError(f"config {path} is empty: it must set at least one setting (see"
                         " configs/quick.yaml)")
    if not isinstance(data, dict):
        raise ValueError(f"config {path} must hold a mapping, got {data!r}")
    data = apply_overrides(data, overrides)
    try:
        return from_dict(TrainConfig, data)
    except ValueError as exc:
        raise ValueError(f"config {path}: {exc}") from exc


def to_dict(cfg: Any) -> Any:
    """A YAML-ready dict of a (nested) dataclass, tuples as lists."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (tuple, list)):
        return [to_dict(v) for v in cfg]
    if isinstance(cfg, dict):
        return {k: to_dict(v) for k, v in cfg.items()}
    return cfg


def on_backend(cfg: TrainConfig, backend: str | None) -> TrainConfig:
    """``cfg`` with its probes and trials on ``backend`` (None: as it is): evaluate.py
    --backend scores a run on another backend than it was trained on."""
    if backend is None:
        return cfg
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, backend=backend))


def trained_backend(run: Path) -> str:
    """The backend a train.py run directory was trained on (its config's env.backend)."""
    return load_config(Path(run) / "config.yaml").env.backend
