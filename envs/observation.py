"""SqueezeLift's observation of a probe: what the scale, the bounding box, the
deformability probe, the damping probe and (optionally) the slip probe measured, in the
order of the env's Observation Space table, with the probes' details for ``info``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from softgrasp.envs.rig.damping_probe import DampingResult
from softgrasp.envs.rig.probes import DeformabilityResult


def probe_observation(probe: DeformabilityResult, damping: DampingResult,
                      friction: float | None) -> tuple[np.ndarray, dict[str, Any]]:
    """The observation (float64; the env adds noise, clips and casts) and ``info["probe"]``."""
    # A refused damping fit is observed as 0 and flagged in info["probe"], with why.
    damping_obs = damping.damping_n_s_per_m if damping.fit_ok and math.isfinite(
        damping.damping_n_s_per_m) else 0.0
    obs = [probe.weight_n, probe.deformability_n_per_m, damping_obs,
           *probe.extent_m, *probe.sensed_forces_n, probe.displacements_m[-1]]
    if friction is not None:
        obs.append(friction)
    info = {
        "deformability_r_squared": probe.r_squared,
        "forces_n": probe.forces_n.tolist(),
        "displacements_m": probe.displacements_m.tolist(),
        "deformability_fit_ok": probe.fit_ok, "deformability_reason": probe.reason,
        "deformability_lifted": probe.lifted, "deformability_attempts": probe.attempts,
        "deformability_curvature": probe.curvature,
        **damping.info(),
    }
    return np.asarray(obs, dtype=np.float64), info
