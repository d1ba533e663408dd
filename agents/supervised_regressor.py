"""Learning without RL: a supervised regressor fitted on the learning table's oracle labels.

The reference the issue asks for ("a supervised regressor fitted on the same oracle labels"):
what plain regression on the labels achieves, with no lookup and no trials. Features are the
logs of the observation's entries (weight, D and the probe compression span decades, and the
table keys on the same scale), standardized by the training labels. The target is
log(F*/W) — nearly constant across weights, like the table's stored ratio — or, for
displacement control, log(palm travel). A prediction is exp(model) times the measured weight
(force) and times (1 + safety margin), the margin meaning what it means for the table.

Two models share the features, the target and the file format:

- ``"mlp"``: a linear term plus a small tanh MLP (a log-log trend, e.g. travel against D, is
  the linear term's to carry, not the saturating tanh layers'), fitted full-batch (L-BFGS by
  default, or Adam) to the mean squared error plus an L2 penalty on the weights, in float64,
  seeded, single-threaded and with torch's deterministic algorithms, so one seed gives
  bitwise the same weights;
- ``"ridge"``: the closed-form ridge regression on the same features: the linear term alone.

Prediction runs in NumPy from the stored float64 weights: loading needs no torch, and a
saved-and-loaded regressor predicts bitwise what the fitted one did.

Use::

    reg = SupervisedRegressor.fit(labels, observation_names, SupervisedSettings())
    force_n = reg.predict(observation)
    reg.save(run_dir / "supervised.json")
    reg = SupervisedRegressor.load(run_dir / "supervised.json")
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible
from softgrasp.envs.util.files import atomic_write_json, read_json
from softgrasp.envs.util.validation import (
    Bounds,
    check_choice,
    check_sequence,
    settings_from_dict,
    settings_to_dict,
    validate_fields,
)

SCHEMA_VERSION = 1
FILE_KIND = "softgrasp.supervised_regressor"
MODELS = ("mlp", "ridge")
OPTIMIZERS = ("lbfgs", "adam")
TARGETS = ("force", "travel")
TARGET_UNITS = {"force": "N (squeeze force per palm)", "travel": "m (each palm's travel)"}
_STD_FLOOR = 1e-12
"""A feature whose training spread is below this is constant: it is centred, not scaled."""

_SETTINGS_BOUNDS = {
    "epochs": Bounds(1, 1e6, integer=True),
    "learning_rate": Bounds(1e-8, 1.0, low_inclusive=False),
    "weight_decay": Bounds(0.0, 1e3),
    "seed": Bounds(0, 2**32 - 1, integer=True),
    "safety_margin": Bounds(0.0, 1.0),
    "log_floor": Bounds(0.0, 1.0, low_inclusive=False),
}
_LAYER_WIDTH = Bounds(1, 1e4, integer=True)


@dataclass(frozen=True)
class SupervisedSettings:
    """How the supervised regressor is built and fitted."""

    model: str = "mlp"
    """"mlp" (a tanh MLP) or "ridge" (closed-form ridge regression)."""
    hidden_sizes: tuple[int, ...] = (32, 32)
    """Hidden layer widths of the MLP (ignored by ridge)."""
    optimizer: str = "lbfgs"
    """The MLP's full-batch optimizer: "lbfgs" (strong-Wolfe line search) or "adam"."""
    epochs: int = 300
    """The MLP's full-batch iterations (L-BFGS iterations or Adam steps)."""
    learning_rate: float = 1.0
    """L-BFGS's step scale (1: its line search sets the step); Adam's step size (try 0.01)."""
    weight_decay: float = 1e-2
    """L2 penalty on the weights (not the biases), added to the mean squared error of the
    standardized target; ridge's penalty is the same term. 1e-2 rather than less: the oracle's
    F* is bracketed to 2%, and a weaker penalty fits that noise (chosen k-fold on
    training-family labels only, benchmarks/bench_supervised.py)."""
    seed: int = 0
    """Seeds the MLP's initial weights."""
    safety_margin: float = 0.05
    """Predicted force and travel are multiplied by (1 + margin), as the table's are."""
    log_floor: float = 1e-6
    """Observation entries are floored here before the log: damping is exactly 0 for an
    undamped object (the same floor as the SB3 agent's log features)."""
    features: tuple[str, ...] = ()
    """Observation entries used as features; empty: all of them."""

    def __post_init__(self) -> None:
        check_choice("SupervisedSettings.model", self.model, MODELS)
        check_choice("SupervisedSettings.optimizer", self.optimizer, OPTIMIZERS)
        validate_fields(self, _SETTINGS_BOUNDS)
        sizes = check_sequence("SupervisedSettings.hidden_sizes", self.hidden_sizes,
                               _LAYER_WIDTH, "layer widths")
        object.__setattr__(self, "hidden_sizes", tuple(int(w) for w in sizes))
        if not isinstance(self.features, (tuple, list)) or not all(
                isinstance(f, str) for f in self.features):
            raise ValueError(f"SupervisedSettings.features={self.features!r} must be a tuple of"
                             " observation names (empty: all of them)")
        if len(set(self.features)) != len(self.features):
            raise ValueError(f"SupervisedSettings.features={self.features!r} repeats a name")
        object.__setattr__(self, "features", tuple(self.features))

    def to_dict(self) -> dict[str, Any]:
        return settings_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SupervisedSettings:
        return settings_from_dict(cls, d)


@dataclass(frozen=True)
class _Layer:
    weight: np.ndarray
    """(out, in), float64."""
    bias: np.ndarray
    """(out,), float64."""


class SupervisedRegressor:
    """Log features → log(F*/W) or log(palm travel), by an MLP or by ridge regression."""

    def __init__(self, settings: SupervisedSettings, observation_names: Sequence[str],
                 target: str, feature_mean: np.ndarray, feature_std: np.ndarray,
                 target_mean: float, target_std: float, linear: np.ndarray,
                 layers: Sequence[_Layer]) -> None:
        check_choice("target", target, TARGETS)
        self.settings = settings
        self.observation_names = tuple(observation_names)
        self.target = target
        self.feature_names = _feature_names(settings, self.observation_names)
        self._feature_idx = np.array([self.observation_names.index(f)
                                      for f in self.feature_names])
        self._weight_idx = self.observation_names.index("weight_n")
        self.feature_mean = np.asarray(feature_mean, dtype=np.float64)
        self.feature_std = np.asarray(feature_std, dtype=np.float64)
        self.target_mean = float(target_mean)
        self.target_std = float(target_std)
        self.linear = np.asarray(linear, dtype=np.float64)
        self.layers = tuple(layers)
        dim = len(self.feature_names)
        if (self.feature_mean.shape != (dim,) or self.feature_std.shape != (dim,)
                or self.linear.shape != (dim,)):
            raise ValueError(f"feature statistics and the linear term must have the {dim}"
                             f" features {self.feature_names}")
        for layer in self.layers:
            if layer.weight.shape != (layer.bias.shape[0], dim):
                raise ValueError(f"a layer's weight {layer.weight.shape} does not take {dim}"
                                 f" inputs to its {layer.bias.shape[0]} outputs")
            dim = layer.bias.shape[0]
        if self.layers and dim != 1:
            raise ValueError("the layers must end in one output")

    # -- fitting -----------------------------------------------------------------------------
    @classmethod
    def fit(cls, labels: Sequence[OracleLabel], observation_names: Sequence[str],
            settings: SupervisedSettings | None = None,
            target: str = "force") -> SupervisedRegressor:
        """Fit on the feasible labels (those with a finite F*)."""
        settings = settings or SupervisedSettings()
        check_choice("target", target, TARGETS)
        names = tuple(observation_names)
        if "weight_n" not in names:
            raise ValueError(f"observation names {names} have no 'weight_n'")
        feature_names = _feature_names(settings, names)
        good = feasible(labels)
        if not good:
            raise ValueError(f"none of the {len(labels)} oracle labels is feasible: there is"
                             " nothing to fit the supervised regressor to")
        obs = np.stack([np.asarray(lab.observation, dtype=np.float64) for lab in good])
        if obs.shape[1] != len(names):
            raise ValueError(f"labels' observations have {obs.shape[1]} entries but"
                             f" observation_names has {len(names)}: {names}")
        y = _log_target(good, obs[:, names.index("weight_n")], target)
        idx = [names.index(f) for f in feature_names]
        logs = np.log(np.maximum(obs[:, idx], settings.log_floor))
        mean = logs.mean(axis=0)
        std = logs.std(axis=0)
        std = np.where(std > _STD_FLOOR, std, 1.0)
        x = (logs - mean) / std
        y_mean = float(y.mean())
        y_std = float(y.std()) if y.std() > _STD_FLOOR else 1.0
        z = (y - y_mean) / y_std
        if settings.model == "ridge":
            linear, layers = _fit_ridge(x, z, settings), []
        else:
            linear, layers = _fit_mlp(x, z, settings)
        if not (np.all(np.isfinite(linear)) and all(
                np.all(np.isfinite(la.weight)) and np.all(np.isfinite(la.bias)) for la in layers)):
            raise ValueError(f"the {settings.model} fit diverged (non-finite weights): lower"
                             " SupervisedSettings.learning_rate or raise weight_decay")
        return cls(settings, names, target, mean, std, y_mean, y_std, linear, layers)

    # -- prediction ----------------------------------------------------------------------------
    def predict(self, observation: np.ndarray) -> float:
        """The command for one probe observation: force in N, or palm travel in m."""
        obs = np.asarray(observation, dtype=np.float64).reshape(-1)
        if obs.shape[0] != len(self.observation_names):
            raise ValueError(f"observation has {obs.shape[0]} entries but the regressor was"
                             f" fitted on {len(self.observation_names)}:"
                             f" {self.observation_names}")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation {obs} is not finite")
        value = math.exp(self.predict_log(obs[None, :])[0])
        if self.target == "force":
            value *= float(obs[self._weight_idx])
        return value * (1.0 + self.settings.safety_margin)

    def predict_log(self, observations: np.ndarray) -> np.ndarray:
        """The model's log(F*/W) or log(travel / m) for each row, without the margin."""
        obs = np.atleast_2d(np.asarray(observations, dtype=np.float64))
        x = (np.log(np.maximum(obs[:, self._feature_idx], self.settings.log_floor))
             - self.feature_mean) / self.feature_std
        z = x @ self.linear
        h = x
        for i, layer in enumerate(self.layers):
            h = h @ layer.weight.T + layer.bias
            if i < len(self.layers) - 1:
                h = np.tanh(h)
        if self.layers:
            z = z + h[:, 0]
        return z * self.target_std + self.target_mean

    # -- persistence -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": SCHEMA_VERSION,
            "kind": FILE_KIND,
            "target": self.target,
            "units": TARGET_UNITS[self.target],
            "settings": self.settings.to_dict(),
            "observation_names": list(self.observation_names),
            "feature_names": list(self.feature_names),
            "features": {"log_mean": self.feature_mean.tolist(),
                         "log_std": self.feature_std.tolist()},
            "target_stats": {"log_mean": self.target_mean, "log_std": self.target_std},
            "linear": self.linear.tolist(),
            "layers": [{"weight": layer.weight.tolist(), "bias": layer.bias.tolist()}
                       for layer in self.layers],
        }

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically (a temporary file, then a rename); float64 round-trips
        exactly through JSON's shortest repr."""
        path = Path(path)
        atomic_write_json(path, self.to_dict())
        return path

    @classmethod
    def load(cls, path: str | Path) -> SupervisedRegressor:
        path = Path(path)
        data = read_json(path, "supervised regressor")
        if not isinstance(data, dict) or data.get("kind") != FILE_KIND:
            found = data.get("kind") if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"{path} is not a supervised regressor file (kind={found!r},"
                             f" expected {FILE_KIND!r})")
        if data.get("schema_version") != SCHEMA_VERSION:
            raise ValueError(f"supervised regressor {path} has schema_version="
                             f"{data.get('schema_version')!r}; this version reads"
                             f" schema_version={SCHEMA_VERSION}: refit it")
        try:
            settings = SupervisedSettings.from_dict(data["settings"])
            reg = cls(settings, data["observation_names"], data["target"],
                      np.asarray(data["features"]["log_mean"], dtype=np.float64),
                      np.asarray(data["features"]["log_std"], dtype=np.float64),
                      data["target_stats"]["log_mean"], data["target_stats"]["log_std"],
                      np.asarray(data["linear"], dtype=np.float64),
                      [_Layer(np.asarray(layer["weight"], dtype=np.float64).reshape(
                          len(layer["bias"]), -1), np.asarray(layer["bias"], dtype=np.float64))
                       for layer in data["layers"]])
            if list(reg.feature_names) != data["feature_names"]:
                raise ValueError(f"feature_names {data['feature_names']} do not match the"
                                 f" settings' features {list(reg.feature_names)}")
        except (KeyError, TypeError) as exc:
            raise ValueError(f"supervised regressor {path} is missing or mistypes {exc}") from exc
        except ValueError as exc:
            raise ValueError(f"supervised regressor {path}: {exc}") from exc
        return reg


def _feature_names(settings: SupervisedSettings, names: tuple[str, ...]) -> tuple[str, ...]:
    missing = [f for f in settings.features if f not in names]
    if missing:
        raise ValueError(f"SupervisedSettings.features {missing} are not in the observation"
                         f" names {names}")
    return settings.features or names


def _log_target(labels: Sequence[OracleLabel], weight_n: np.ndarray, target: str) -> np.ndarray:
    if target == "force":
        if np.any(weight_n <= 0):
            raise ValueError("a label's measured weight_n is not positive: F*/W is undefined")
        return np.log(np.array([lab.force_n for lab in labels]) / weight_n)
    travel = np.array([lab.palm_travel_m for lab in labels], dtype=np.float64)
    bad = [lab.spec for lab, t in zip(labels, travel, strict=True)
           if not (math.isfinite(t) and t > 0)]
    if bad:
        raise ValueError(f"{len(bad)} feasible label(s) have no positive palm_travel_m (first:"
                         f" {bad[0]}): target='travel' needs the travel at F*")
    return np.log(travel)


def _fit_ridge(x: np.ndarray, z: np.ndarray, settings: SupervisedSettings) -> np.ndarray:
    """argmin mean((x w − z)²) + weight_decay·|w|²; x and z are centred, so no intercept."""
    n, dim = x.shape
    gram = x.T @ x / n + settings.weight_decay * np.eye(dim)
    w = np.linalg.lstsq(gram, x.T @ z / n, rcond=None)[0]
    return w


def _fit_mlp(x: np.ndarray, z: np.ndarray,
             settings: SupervisedSettings) -> tuple[np.ndarray, list[_Layer]]:
    # torch only here: loading and predicting need NumPy alone.
    import torch

    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    # One thread and deterministic kernels: a reduction's order, hence its bits, then
    # depends on nothing but the seed. fork_rng keeps the caller's torch RNG untouched.
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(settings.seed)
            widths = (x.shape[1], *settings.hidden_sizes, 1)
            linears = [torch.nn.Linear(a, b, dtype=torch.float64)
                       for a, b in zip(widths[:-1], widths[1:], strict=True)]
            skip = torch.nn.Linear(x.shape[1], 1, bias=False, dtype=torch.float64)
        net = torch.nn.Sequential(*[m for lin in linears[:-1] for m in (lin, torch.nn.Tanh())],
                                  linears[-1])
        params = [*net.parameters(), skip.weight]
        xt = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float64))
        zt = torch.from_numpy(np.ascontiguousarray(z, dtype=np.float64))[:, None]

        def closure() -> torch.Tensor:
            opt.zero_grad()
            penalty = sum(lin.weight.pow(2).sum() for lin in (*linears, skip))
            loss = (torch.mean((net(xt) + skip(xt) - zt) ** 2)
                    + settings.weight_decay * penalty)
            loss.backward()
            return loss

        if settings.optimizer == "lbfgs":
            # torch's default tolerances stop it once converged: iterating on, the
            # steps reach denormal floats, which CPUs compute many times slower.
            opt = torch.optim.LBFGS(params, lr=settings.learning_rate,
                                    max_iter=settings.epochs, line_search_fn="strong_wolfe")
            opt.step(closure)
        else:
            opt = torch.optim.Adam(params, lr=settings.learning_rate)
            for _ in range(settings.epochs):
                opt.step(closure)
        return skip.weight.detach().numpy()[0].copy(), [
            _Layer(lin.weight.detach().numpy().copy(), lin.bias.detach().numpy().copy())
            for lin in linears]
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
