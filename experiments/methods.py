"""Every scored method as one function: probe observation -> grasp command.

In force control a command is the squeeze force (N); in displacement control it is each
palm's travel (m), and a baseline that predicts a force turns it into a travel with the
measured deformability, x = c F / D (:func:`travel_factor`). Methods that cannot act in a
track are returned with why (``skipped``), never silently dropped.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.rig.oracle import MIN_D_N_PER_M, MIN_FRICTION
from softgrasp.experiments.baselines import (
    coulomb_command_n,
    fos_command_n,
    training_force_ratio,
    weight_ratio_command_n,
)
from softgrasp.experiments.config import TrainConfig

Decider = Callable[[np.ndarray], float]
SUPERVISED_FILE = "supervised.json"
"""The supervised regressor's file in a run directory (train.py writes it)."""


@dataclass(frozen=True)
class Methods:
    """The deciders, the methods skipped with why, and what the baselines assumed."""

    deciders: dict[str, Decider]
    skipped: dict[str, str]
    baselines: dict[str, Any]


def build_methods(cfg: TrainConfig, table: LearningTable, train_labels: Sequence[OracleLabel],
                  nominal_friction: float, command_max: float, sb3: Any = None,
                  supervised: Any = None, sb3_warm_start: Any = None) -> Methods:
    """Each method's decider for ``cfg``'s control mode (module docstring)."""
    names = table.observation_names
    w_i = names.index("weight_n")
    d_i = names.index("deformability_n_per_m")
    ext_i = [names.index(f"extent_{a}_m") for a in "xyz"]
    mu_i = names.index("friction") if "friction" in names else None
    travel = cfg.env.control_mode == "displacement"
    margin = table.settings.safety_margin

    # A force becomes a travel as x = c F / D. Each palm travels half the compression F / D,
    # and the contacts add their own give: c is fitted on the training labels (the median
    # x* D / F_c of the Coulomb force F_c), with the table's margin, as weight_ratio is.
    factor = 1.0
    if travel:
        def coulomb_n(o: np.ndarray) -> float:
            return coulomb_command_n(float(o[w_i]), cfg.trial, nominal_friction)

        factor = travel_factor(train_labels, d_i, coulomb_n) * (1.0 + margin)

    def as_command(force_n: float, o: np.ndarray) -> float:
        return factor * force_n / max(float(o[d_i]), MIN_D_N_PER_M) if travel else force_n

    nearest, interpolated = (_with_mode(table, m) for m in ("nearest", "interpolate"))
    pick = (lambda r: r.palm_travel_m) if travel else (lambda r: r.force_n)
    if travel:  # one number times the weight: the median x*/W over training labels
        ratio = training_force_ratio([replace(lab, force_n=lab.palm_travel_m)
                                      for lab in train_labels], w_i)
    else:
        ratio = training_force_ratio(train_labels, w_i)
    deciders: dict[str, Decider] = {
        "table_nearest": lambda o: pick(nearest.retrieve(o)),
        "table_interpolated": lambda o: pick(interpolated.retrieve(o)),
        "coulomb_baseline": lambda o: as_command(
            coulomb_command_n(float(o[w_i]), cfg.trial, nominal_friction), o),
        "weight_ratio": lambda o: weight_ratio_command_n(float(o[w_i]), ratio, margin),
        "fos_baseline": lambda o: as_command(fos_command_n(
            float(o[w_i]), float(o[d_i]), [o[k] for k in ext_i], nominal_friction), o),
        "max_force": lambda o: command_max,
    }
    skipped: dict[str, str] = {}
    if mu_i is not None:
        deciders["coulomb_probed"] = lambda o: as_command(coulomb_command_n(
            float(o[w_i]), cfg.trial, max(float(o[mu_i]), MIN_FRICTION)), o)
    else:
        skipped["coulomb_probed"] = "the track does not probe friction (observe_friction off)"
    if supervised is not None:
        deciders["supervised"] = supervised.predict
    else:
        skipped["supervised"] = "the run holds no supervised regressor (supervised.json)"
    if sb3 is not None:
        deciders["sb3"] = sb3.predict
    if sb3_warm_start is not None:  # the same agent before its first RL trial
        deciders["sb3_warm_start"] = sb3_warm_start.predict
    else:
        skipped["sb3_warm_start"] = ("the run holds no sb3_warm_start/ (no SB3 agent, or one"
                                     " trained without a warm start)")
    baselines: dict[str, Any] = {"nominal_friction": nominal_friction}
    if travel:
        baselines.update(weight_ratio_x_over_w=ratio, travel_factor=factor)
    else:
        baselines["weight_ratio_f_over_w"] = ratio
    return Methods(deciders, skipped, baselines)


def travel_factor(labels: Sequence[OracleLabel], d_index: int,
                  force_n: Callable[[np.ndarray], float]) -> float:
    """The median x* D / F over the feasible training labels, F the rule's own force from
    the label's observation (1/2 for rigid contacts and F = F*)."""
    good = [lab for lab in labels if lab.feasible and lab.palm_travel_m > 0]
    if not good:
        raise ValueError("no feasible training label: the travel baselines need one")
    return float(np.median([lab.palm_travel_m * float(lab.observation[d_index])
                            / max(force_n(lab.observation), 1e-12) for lab in good]))


def _with_mode(table: LearningTable, mode: str) -> LearningTable:
    out = copy.deepcopy(table)
    out.settings = replace(table.settings, mode=mode)
    return out
