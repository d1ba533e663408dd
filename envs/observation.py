"""SqueezeLift's observation of a probe: what the scale, the bounding box, the
deformability probe, the damping probe and (optionally) the slip probe and the probe's
two-slope curve measured, in the order of the env's Observation Space table, with the
probes' details for ``info``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from softgrasp.envs.model.generic.force_curve import curve_observation
from softgrasp.envs.rig.damping_probe import DampingResult
from softgrasp.envs.rig.probes import DeformabilityResult

# The observation space's upper bounds (its lower bound is 0).
WEIGHT_MAX_N = 100.0
D_MAX_N_PER_M = 1e6
DAMPING_MAX_N_S_PER_M = 1e3
EXTENT_MAX_M = 1.0
DISPLACEMENT_MAX_M = 0.1
FRICTION_MAX = 2.0


def observation_layout(n_forces: int, friction: bool, curve: bool
                       ) -> tuple[tuple[str, ...], list[float]]:
    """The observation's names and upper bounds, in order, for a probe of ``n_forces``
    forces, with the slip probe's friction and the two-slope curve where asked."""
    names = ("weight_n", "deformability_n_per_m", "damping_n_s_per_m",
             "extent_x_m", "extent_y_m", "extent_z_m",
             *[f"probe_force_{i}_n" for i in range(n_forces)], "probe_compression_m")
    high = [WEIGHT_MAX_N, D_MAX_N_PER_M, DAMPING_MAX_N_S_PER_M, *[EXTENT_MAX_M] * 3,
            *[WEIGHT_MAX_N] * n_forces, DISPLACEMENT_MAX_M]
    if friction:
        names, high = (*names, "friction"), [*high, FRICTION_MAX]
    if curve:
        names = (*names, "small_strain_deformability_n_per_m",
                 "large_strain_deformability_n_per_m")
        high = [*high, D_MAX_N_PER_M, D_MAX_N_PER_M]
    return names, high


def probe_observation(probe: DeformabilityResult, damping: DampingResult,
                      friction: float | None, curve: bool = False
                      ) -> tuple[np.ndarray, dict[str, Any]]:
    """The observation (float64; the env adds noise, clips and casts) and ``info["probe"]``;
    ``curve``: the layout has the two slopes (0, 0 where the probe could not fit them)."""
    # A refused damping fit is observed as 0 and flagged in info["probe"], with why.
    damping_obs = damping.damping_n_s_per_m if damping.fit_ok and math.isfinite(
        damping.damping_n_s_per_m) else 0.0
    obs = [probe.weight_n, probe.deformability_n_per_m, damping_obs,
           *probe.extent_m, *probe.sensed_forces_n, probe.displacements_m[-1]]
    if friction is not None:
        obs.append(friction)
    if curve:
        obs.extend(curve_observation(probe.curve))
    info = {
        "deformability_r_squared": probe.r_squared,
        "forces_n": probe.forces_n.tolist(),
        "displacements_m": probe.displacements_m.tolist(),
        "deformability_fit_ok": probe.fit_ok, "deformability_reason": probe.reason,
        "deformability_lifted": probe.lifted, "deformability_attempts": probe.attempts,
        "deformability_curvature": probe.curvature,
        **damping.info(),
        **(probe.curve.to_dict() if probe.curve is not None else {}),
    }
    return np.asarray(obs, dtype=np.float64), info
