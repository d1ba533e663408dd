"""SqueezeLift's reward: its weights, its force reference (v0: ``max_force_n``; v1: the
object's own Coulomb force) and the reward of one grasp. Public, so that learners (the SB3
warm start's pre-fill) pay exactly what the env pays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from softgrasp.envs.rig.oracle import MIN_FRICTION, coulomb_force_n
from softgrasp.envs.util.validation import Bounds, check_range

FORCE_REFERENCES = ("max_force", "coulomb")
"""What the force cost divides the steady force by: v0's ``max_force_n``, or v1's Coulomb
force of the object itself, so a percent of excess costs the same on every object."""


@dataclass(frozen=True)
class RewardWeights:
    """The reward's weights and its force reference (see the Rewards table of
    :class:`SqueezeLiftEnv`)."""

    success_reward: float = 1.0
    force_cost: float = 0.5
    failure_penalty: float = -1.0
    max_force_n: float = 10.0
    """v0: the force cost is the steady force as a fraction of this."""
    force_reference: str = "max_force"
    """"max_force" (v0) or "coulomb" (v1): the force cost's denominator."""
    told_friction: float = 1.0
    """v1: the friction the robot is told (the family's documented one)."""
    lift_accel_m_s2: float = 0.0
    """v1: the lift's peak acceleration, in the Coulomb force's load W(1 + a/g)."""
    friction_index: int | None = None
    """v1: the observation entry of the probed friction (it replaces ``told_friction``)."""

    def __post_init__(self) -> None:
        for name, bounds in REWARD_WEIGHT_RANGES.items():
            check_range(name, getattr(self, name), bounds)
        if self.force_reference not in FORCE_REFERENCES:
            raise ValueError(f"force_reference={self.force_reference!r} is unknown; allowed:"
                             f" {FORCE_REFERENCES}")

    def reference_n(self, observation: Any = None) -> float:
        """F_ref of the Rewards table: ``max_force_n`` (v0), or (v1) the rigid two-palm
        Coulomb force W(1 + a/g) / (2 mu) of the observed weight W (entry 0) and the told
        or probed friction mu."""
        if self.force_reference == "max_force":
            return self.max_force_n
        if observation is None:
            raise ValueError("force_reference='coulomb' needs the observation (its weight)")
        obs = np.asarray(observation, dtype=np.float64)
        mu = self.told_friction if self.friction_index is None else obs[self.friction_index]
        weight = max(float(obs[0]), 0.0)
        return max(coulomb_force_n(max(float(mu), MIN_FRICTION), weight_n=weight,
                                   accel_m_s2=self.lift_accel_m_s2), _MIN_REFERENCE_N)


REWARD_WEIGHT_RANGES = {
    "success_reward": Bounds(0.0, 1e3),
    "force_cost": Bounds(0.0, 1e3),
    "failure_penalty": Bounds(-1e3, 0.0),
    "max_force_n": Bounds(0.0, 1e4, low_inclusive=False),
    "told_friction": Bounds(0.0, 10.0, low_inclusive=False),
    "lift_accel_m_s2": Bounds(0.0, 1e3),
}
"""A success pays, a force costs and a failure penalizes: signs the reward relies on."""
_MIN_REFERENCE_N = 1e-6
"""A Coulomb reference below this (a zero weight reading) is read as this."""


def grasp_reward(outcome: str, steady_force_n: float, weights: RewardWeights,
                 observation: Any = None) -> tuple[float, dict[str, float]]:
    """The reward of one grasp and its terms (``reward_*``, which sum to it); v1 needs the
    grasp's observation (its force reference is the object's Coulomb force)."""
    success = outcome == "success"
    ref = weights.reference_n(observation) if success else 1.0
    terms = {
        "reward_success": weights.success_reward if success else 0.0,
        "reward_force": -weights.force_cost * steady_force_n / ref if success else 0.0,
        "reward_failure": 0.0 if success else weights.failure_penalty,
    }
    return float(sum(terms.values())), terms


__all__ = ["FORCE_REFERENCES", "REWARD_WEIGHT_RANGES", "RewardWeights", "grasp_reward"]
