# ruff: noqa: E501 - the docstring tables keep one row per line, as Gymnasium writes them
"""Grip-force controllers for SoftGrasp/GripForce-v0 (absolute action mode).

| controller | force commanded |
|---|---|
| :class:`TableForce` | the learning table's force for the probed object, held constant (open loop) |
| :class:`SlipReflex` | the table's force as feed-forward until the load is sensed; then a grip/load ratio on the sensed shear, plus a Johansson–Westling reflex: each slip event adds ``gain`` x the reference force, which decays back with ``decay_s`` |
| :class:`MaxForce` | ``max_force_n`` throughout |
| :class:`PolicyController` | an SB3 policy's deterministic action (``agents/grip/sb3.py``) |

Every controller reads only the observation (``observation_names`` of the env): the probe
entries and the per-step sensors. ``reset(obs)`` starts an episode; ``act(obs)`` returns
the env's action, a (1,) float32 array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.actions import command_to_action
from softgrasp.envs.util.validation import (
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    check_bool,
    validate_fields,
)


class GripController(Protocol):
    name: str

    def reset(self, obs: np.ndarray) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class _Names:
    """Index lookup of the env's observation names."""

    def __init__(self, observation_names: tuple[str, ...]) -> None:
        self.names = tuple(observation_names)
        self._idx = {n: i for i, n in enumerate(self.names)}

    def __call__(self, obs: np.ndarray, name: str) -> float:
        return float(obs[self._idx[name]])

    def probe(self, obs: np.ndarray, probe_size: int) -> np.ndarray:
        return np.asarray(obs[:probe_size], dtype=float)


def _action(force_n: float, max_force_n: float) -> np.ndarray:
    clipped = min(max(force_n, 0.0), max_force_n)
    return np.array([command_to_action(clipped, max_force_n)], dtype=np.float32)


class TableForce:
    """The learning table's force (``retrieve`` on the probe entries), held constant."""

    name = "table_open_loop"

    def __init__(self, table: LearningTable, observation_names: tuple[str, ...],
                 max_force_n: float) -> None:
        self.table = table
        self.max_force_n = float(max_force_n)
        self._names = _Names(observation_names)
        self._probe_size = len(table.observation_names)
        if tuple(observation_names[:self._probe_size]) != table.observation_names:
            raise ValueError("the table's observation names must be the env's probe entries")
        self.force_n = math.nan

    def feed_forward_n(self, obs: np.ndarray) -> float:
        return float(self.table.retrieve(self._names.probe(obs, self._probe_size)).force_n)

    def reset(self, obs: np.ndarray) -> None:
        self.force_n = self.feed_forward_n(obs)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return _action(self.force_n, self.max_force_n)


@dataclass(frozen=True)
class ReflexSettings:
    """The slip reflex's gains (see :class:`SlipReflex`)."""

    grip_load_ratio: float = 1.3
    """Force commanded per unit of the sensed shear over mu: 1 + the safety margin (humans:
    about 10–40 % above the slip ratio)."""
    friction: float = 0.6
    """mu the ratio assumes: the families' documented (nominal) friction."""
    gain: float = 0.3
    """Force added on each slip event, as a fraction of the reference W / (2 mu)."""
    decay_s: float = 0.2
    """Time constant of the reflex boost's decay, s."""
    slip_speed_m_s: float = 0.01
    """Slip speed that triggers the reflex, m/s."""
    load_sensed_n: float = 0.5
    """Feed-forward until the sensed shear carries this fraction of the weight."""
    feed_forward_scale: float = 1.0
    """The feed-forward force through squeeze and lift, as a multiple of the table's."""
    refractory_s: float = 0.0
    """After a boost, slip events add no further boost for this long (rounded to whole
    control steps): slip read on consecutive steps is one event, not a stack of boosts.
    0 (the first version) boosts on every step that slips."""
    boost_in_squeeze: bool = True
    """Whether slip events in the squeeze add a boost. The palms closing on the object on
    the ground read as slip; false ignores them (nothing is lifted yet)."""

    def __post_init__(self) -> None:
        check_bool("ReflexSettings.boost_in_squeeze", self.boost_in_squeeze)
        validate_fields(self, {"grip_load_ratio": Bounds(1.0, 10.0),
                               "friction": Bounds(0.0, 10.0, low_inclusive=False),
                               "gain": NON_NEGATIVE, "decay_s": POSITIVE,
                               "slip_speed_m_s": POSITIVE, "load_sensed_n": Bounds(0.0, 1.0),
                               "feed_forward_scale": Bounds(0.0, 10.0),
                               "refractory_s": Bounds(0.0, 10.0)})


class SlipReflex:
    """Table feed-forward, then grip = ratio x shear / mu plus a decaying slip reflex.

    Before the palms carry the object (summed shear below ``load_sensed_n`` x W) the
    command is ``feed_forward_scale`` x the table's force. Once carried, each palm needs at least its shear / mu
    to stick; the command is ``grip_load_ratio`` x the larger palm's need, never below
    the feed-forward during the lift (it covers the lift's acceleration).
    A slip event (either palm's slip speed above ``slip_speed_m_s``) adds ``gain`` x W / (2
    mu) to a boost that decays exponentially with ``decay_s``, unless it comes within
    ``refractory_s`` of the last boost, or in the squeeze when ``boost_in_squeeze`` is false.
    """

    name = "slip_reflex"

    def __init__(self, table: TableForce, settings: ReflexSettings, control_dt_s: float) -> None:
        self.table = table
        self.settings = settings
        self.dt_s = float(control_dt_s)
        self._names = table._names
        self._decay = math.exp(-self.dt_s / settings.decay_s)
        self._refractory_steps = round(settings.refractory_s / self.dt_s)
        self.boost_n = 0.0
        self._steps_since_boost = self._refractory_steps
        self.force_n = math.nan

    def reset(self, obs: np.ndarray) -> None:
        self.table.reset(obs)
        self.boost_n = 0.0
        self._steps_since_boost = self._refractory_steps  # the first event boosts
        self.weight_n = self._names(obs, "weight_n")

    def force_for(self, obs: np.ndarray) -> float:
        s, n = self.settings, self._names
        reference = self.weight_n / (2.0 * s.friction)
        slip = max(n(obs, "slip_speed_0_m_s"), n(obs, "slip_speed_1_m_s"))
        self.boost_n *= self._decay
        self._steps_since_boost += 1
        event = slip > s.slip_speed_m_s and (s.boost_in_squeeze
                                             or n(obs, "phase_squeeze") <= 0)
        if event and self._steps_since_boost >= self._refractory_steps:
            self.boost_n += s.gain * reference
            self._steps_since_boost = 0
        shear = max(n(obs, "shear_0_n"), n(obs, "shear_1_n"))
        carried = n(obs, "shear_0_n") + n(obs, "shear_1_n") >= s.load_sensed_n * self.weight_n
        feed_forward = s.feed_forward_scale * self.table.force_n
        if not carried or n(obs, "phase_lift") > 0 or n(obs, "phase_squeeze") > 0:
            base = max(feed_forward, s.grip_load_ratio * shear / s.friction)
        else:
            base = s.grip_load_ratio * shear / s.friction
        return base + self.boost_n

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.force_n = self.force_for(obs)
        return _action(self.force_n, self.table.max_force_n)


class MaxForce:
    """The largest force the env allows, throughout."""

    name = "max_force"

    def reset(self, obs: np.ndarray) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.ones(1, dtype=np.float32)


class PolicyController:
    """An SB3 model's deterministic action on (optionally) transformed observations."""

    def __init__(self, name: str, model: Any, transform: Any = None) -> None:
        self.name = name
        self.model = model
        self.transform = transform

    def reset(self, obs: np.ndarray) -> None:
        if self.transform is not None and hasattr(self.transform, "reset"):
            self.transform.reset(obs)

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = obs if self.transform is None else self.transform.features(obs)
        action, _ = self.model.predict(x, deterministic=True)
        if self.transform is not None:
            return self.transform.to_env_action(action, obs)
        return np.asarray(action, dtype=np.float32).reshape(1)
