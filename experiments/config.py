"""Experiment settings: typed dataclasses filled from YAML, strict about keys and types.

``load_config("configs/quick.yaml", ["sb3.total_timesteps=500"])`` reads the file, applies
``--set`` overrides (dotted paths, values parsed as YAML), and builds :class:`TrainConfig`.
A bad key, type or value fails at load with the dotted name of the field in the message.
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from softgrasp.agents.calibration import CalibrationSettings
from softgrasp.agents.learning_table import LearningTable, TableSettings
from softgrasp.agents.sb3.settings import SB3Settings
from softgrasp.envs.model.objects import CONFIG_DIR
from softgrasp.envs.reward import FORCE_REFERENCES
from softgrasp.envs.rig.oracle import OracleSettings
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.envs.util.validation import Bounds, check_choice, check_range
from softgrasp.envs.util.yaml_io import load_yaml

ENV_ARGUMENTS = ("backend", "control_mode", "object_family", "max_force_n", "max_travel_m",
                 "sensor_noise", "observe_friction", "force_cost", "failure_penalty",
                 "force_reference", "probe_forces_n", "probe_curve_strain", "schedule")
"""The SqueezeLiftEnv arguments a config's ``env`` section sets (the env's docstring,
Arguments, says what each means)."""
# A YAML value is narrower than what the env takes from Python: a family by name or path,
# the probe's force ladder as a list.
_YAML_TYPES: dict[str, Any] = {"object_family": str, "probe_forces_n": tuple[float, ...]}


def _env_config_class() -> type:
    """:data:`ENV_ARGUMENTS` as a frozen dataclass whose types and defaults are read from
    ``SqueezeLiftEnv.__init__``: declared once, in the env, so the two cannot disagree."""
    signature = inspect.signature(SqueezeLiftEnv.__init__)
    hints = typing.get_type_hints(SqueezeLiftEnv.__init__)
    fields = [(name, _YAML_TYPES.get(name, hints[name]),
               field(default=signature.parameters[name].default)) for name in ENV_ARGUMENTS]
    cls = dataclasses.make_dataclass("EnvConfig", fields, frozen=True)
    cls.__module__ = __name__
    cls.__doc__ = ("SqueezeLift arguments used for probing, labelling and SB3 training: the"
                   " env's own, with its defaults (ENV_ARGUMENTS).")
    return cls


EnvConfig = _env_config_class()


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
    calibrated: bool = True
    """Score the calibrated learners beside the fixed-margin ones (their margins, the
    reliability diagram and the online rows: softgrasp.agents.calibration)."""
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    """How the calibrated learners' margins are fitted and adapted."""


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
    """SB3Settings fields (validated by softgrasp.agents.sb3.regressor.SB3Settings)."""
    supervised: dict[str, Any] = field(default_factory=dict)
    """SupervisedSettings fields (softgrasp.agents.supervised_regressor), seeded by ``seed``."""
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
        self.check_env()

    def check_env(self) -> None:
        """The env section and the trial settings as the env itself checks them (backend,
        control mode, family, ranges), and the table's keys against its observation, at
        load: an env builds no physics, so this costs milliseconds, and a bad value fails
        before any run directory or label exists."""
        try:
            env = SqueezeLiftEnv(**self.env_kwargs())
        except ValueError as exc:
            raise ValueError(f"env: {exc}") from exc
        env.close()
        try:  # the table's keys must be observations of this env (the table's own rule)
            LearningTable(self.table, env.observation_names)
        except ValueError as exc:
            raise ValueError(f"table: {exc}") from exc

    def sb3_settings(self) -> SB3Settings:
        """The SB3 agent's settings: the ``sb3`` section, seeded by ``seed`` unless it sets
        its own."""
        return from_dict(SB3Settings, {"seed": self.seed, **self.sb3}, "sb3")

    def supervised_settings(self) -> Any:
        """The supervised regressor's settings: the ``supervised`` section, seeded by
        ``seed`` unless it sets its own."""
        from softgrasp.agents.supervised_regressor import SupervisedSettings

        return from_dict(SupervisedSettings, {"seed": self.seed, **self.supervised},
                         "supervised")

    def env_kwargs(self) -> dict[str, Any]:
        """SqueezeLiftEnv constructor arguments."""
        return {**{name: getattr(self.env, name) for name in ENV_ARGUMENTS},
                "trial_settings": self.trial}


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
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ValueError(f"--set {item!r}: the value does not parse as YAML"
                             f" ({' '.join(str(exc).split())}); quote it or fix it") from exc
    return data


def resolve_config(path_or_name: str | Path) -> Path:
    """A config file: ``path_or_name`` if it is one, else the shipped config of that name
    (``quick`` is ``configs/quick.yaml`` inside the package), so that an installed
    ``softgrasp-train --config quick`` needs no checkout."""
    path = Path(path_or_name)
    shipped = CONFIG_DIR / f"{path.stem}.yaml"
    if not path.exists() and path.parent == Path() and shipped.is_file():
        return shipped
    return path


def shipped_configs() -> list[str]:
    """The names :func:`resolve_config` finds inside the package."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> TrainConfig:
    path = resolve_config(path)
    if not path.is_file():
        raise ValueError(f"config {path} is no file; give a path, or one of the shipped"
                         f" configs {shipped_configs()}")
    data = load_yaml(path, "config")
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
