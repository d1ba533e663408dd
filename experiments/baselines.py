"""The baselines a learner has to beat, each at its best honest setting.

Every baseline sees what the learners see (the probe observation) plus what a robot is told
about the family (its documented nominal friction, ``ObjectFamily.documented_friction``);
none sees the object's true parameters.

| baseline | squeeze force per palm |
|---|---|
| ``coulomb_baseline`` | the rigid two-palm estimate W (1 + a_max/g) / (2 mu_nominal) |
| ``weight_ratio`` | the median training F*/W times the measured weight, times (1 + margin) |
| ``fos_baseline`` | DefGraspSim's total squeeze FOS·W/mu, FOS = 1 + log10(E)/10, half per palm |
| ``max_force`` | the largest command the action space allows |

For ``fos_baseline`` Young's modulus is estimated from the measured D and the extents as a
bar compressed along the squeeze axis: E ≈ D·L/A with L the x-extent and A = y-extent ×
z-extent (the palm-contact face). DefGraspSim squeezes to a total force and does not add
the lift's acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible
from softgrasp.envs.rig.oracle import coulomb_force_n
from softgrasp.envs.rig.trial import TrialSettings

# Below this E (Pa) log10(E) would make the factor of safety shrink below 1.
_MIN_MODULUS_PA = 1.0


def coulomb_command_n(weight_n: float, trial: TrialSettings, nominal_friction: float) -> float:
    """The Coulomb baseline: the rigid two-palm estimate from the measured weight and the
    family's documented friction, W (1 + a_max / g) / (2 mu_nominal)."""
    return coulomb_force_n(nominal_friction, weight_n=weight_n,
                           accel_m_s2=trial.lift_peak_accel_m_s2())


def training_force_ratio(labels: Sequence[OracleLabel], weight_index: int) -> float:
    """The median F*/W over the feasible training labels (W: the measured weight)."""
    good = feasible(labels)
    if not good:
        raise ValueError("no feasible training label: the weight_ratio baseline needs one")
    return float(np.median([lab.force_n / float(lab.observation[weight_index])
                            for lab in good]))


def weight_ratio_command_n(weight_n: float, ratio: float, safety_margin: float) -> float:
    """``weight_ratio``: one number times the weight, with the table's own safety margin."""
    return ratio * weight_n * (1.0 + safety_margin)


def estimated_modulus_pa(deformability_n_per_m: float, extent_m: Sequence[float]) -> float:
    """E ≈ D·L/A: the measured D read as a bar of length L (x) and section A (y × z)."""
    lx, ly, lz = (float(v) for v in extent_m)
    return deformability_n_per_m * lx / (ly * lz)


def fos_command_n(weight_n: float, deformability_n_per_m: float, extent_m: Sequence[float],
                  nominal_friction: float) -> float:
    """``fos_baseline``: DefGraspSim's total squeeze FOS·W/mu, half of it on each palm."""
    modulus = max(estimated_modulus_pa(deformability_n_per_m, extent_m), _MIN_MODULUS_PA)
    fos = 1.0 + math.log10(modulus) / 10.0
    return fos * weight_n / nominal_friction / 2.0
