"""The slip signal of GripForce-v0: what a tactile sensor on each palm would report.

Each palm's sensor watches the object's surface layer on its side: the particles (nodes)
within ``tolerance`` of the object's outermost x on that side at the start of the step.
Their mean tangential displacement (y, z) over the step, less the palm's own rise, over
the step's duration is the slip speed; the accumulated slip adds its magnitude, averaged
over the palms in contact. It is computed from positions only, so both backends give it.

The same layers, fixed when the lift starts, tell whether the object trails the palms
(:func:`grip_height_m`): the grip itself, not the lowest point, which on a soft object sags
and rings under the carry's accelerations without any slip at the palms.
"""

from __future__ import annotations

import numpy as np

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec

# The surface layer: nodes within this fraction of the lattice spacing of the outermost x.
LAYER_FRACTION_OF_SPACING = 0.5
# A palm senses slip only while it presses with at least this force.
CONTACT_FORCE_N = 1e-3


def rest_layer_tolerance_m(spec: ObjectSpec) -> float:
    """Half the lattice spacing of ``spec``: picks one layer of nodes at each palm."""
    return LAYER_FRACTION_OF_SPACING * float(discretize(spec).alpha_m)


class StrainGauge:
    """:func:`softgrasp.envs.rig.trial.squeeze_strain` of one copy against a fixed rest shape, with
    the
    rest frame's work done once: the env reads it every control step."""

    def __init__(self, rest_m: np.ndarray) -> None:
        self._rest = rest_m - rest_m.mean(axis=0)
        self._rest_width = float(np.ptp(self._rest[:, 0]))

    def strain(self, points_m: np.ndarray) -> float:
        p = points_m - points_m.mean(axis=0)
        u, _, vt = np.linalg.svd(self._rest.T @ p)
        if np.linalg.det(u @ vt) < 0:  # a reflection is no rotation: flip the last axis
            vt[2] = -vt[2]
        # The rest frame's x axis in the present frame: column 0 of R^T = V U^T.
        x_axis = vt.T @ u[0]
        return 1.0 - float(np.ptp(p @ x_axis)) / self._rest_width


def surface_layers(points_m: np.ndarray, tolerance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the (N, 3) nodes within ``tolerance_m`` of the outermost x on the -x side
    (palm 0's) and on the +x side (palm 1's)."""
    x = points_m[:, 0]
    return x <= x.min() + tolerance_m, x >= x.max() - tolerance_m


def grip_height_m(points_m: np.ndarray, layers: tuple[np.ndarray, np.ndarray]) -> float:
    """Mean height of the gripped layers' nodes: what trails the palms when it slips."""
    return float(points_m[layers[0] | layers[1], 2].mean())


class SlipSensor:
    """Slip speed per palm and accumulated slip, updated once per control step."""

    def __init__(self, tolerance_m: float, event_speed_m_s: float) -> None:
        self.tolerance_m = float(tolerance_m)
        self.event_speed_m_s = float(event_speed_m_s)
        self.total_m = 0.0
        self.events = 0

    def update(self, before_m: np.ndarray, after_m: np.ndarray, lift_rise_m: float,
               palm_force_n: np.ndarray, dt_s: float) -> tuple[np.ndarray, bool]:
        """(N, 3) node positions before and after a step of ``dt_s`` in which the palms rose
        ``lift_rise_m``; returns each palm's slip speed (m/s) and whether it is an event."""
        layers = surface_layers(before_m, self.tolerance_m)
        palm_motion = np.array([0.0, lift_rise_m])
        speeds = np.zeros(2)
        slips = []
        for p, layer in enumerate(layers):
            if palm_force_n[p] < CONTACT_FORCE_N:
                continue
            moved = (after_m[layer, 1:] - before_m[layer, 1:]).sum(axis=0) / layer.sum()
            shift = moved - palm_motion
            slip = float(np.hypot(*shift))
            speeds[p] = slip / dt_s
            slips.append(slip)
        if slips:
            self.total_m += float(np.mean(slips))
        event = bool(np.any(speeds > self.event_speed_m_s))
        self.events += int(event)
        return speeds, event
