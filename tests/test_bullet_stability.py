"""Bullet's blow-up check and palm stop: what a grasp does is never read as a divergence."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.bullet.backend import BulletBackend, BulletSettings
from softgrasp.envs.physics.bullet.world import bounding_radius_m
from softgrasp.envs.rig.trial import grasp_trial

# A flat ellipsoid (thin along y) and a very soft cube: the two ways a grasp used to read
# as a blow-up (toppling, and palms closing through a flattened object).
FLAT = ObjectSpec("ellipsoid", (0.07, 0.03, 0.07), 0.1, 300.0, 0.05, friction=0.6)
SOFT = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 60.0, 0.02, friction=0.6)

LIMIT_GIVE_M = 5e-4


@pytest.fixture
def backend():
    b = BulletBackend()
    yield b
    b.close()


def test_a_turned_object_is_no_blow_up(backend: BulletBackend) -> None:
    backend.reset(FLAT, discretize(FLAT))
    backend._last_check_step -= 10**6  # a long interval, so the speed check stays quiet
    pts = backend.positions_m()[0]
    c = pts.mean(axis=0)
    turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # 90 deg about x
    turned = (pts - c) @ turn.T + c
    # Its axis-aligned box grew 2.3x along z: the old check called that a blow-up.
    assert np.ptp(turned[:, 1]) / np.ptp(pts[:, 1]) > 2.0
    assert bounding_radius_m(turned) == pytest.approx(bounding_radius_m(pts), rel=1e-12)
    backend._check_divergence(turned)  # no raise


def test_palms_stop_at_the_minimum_gap(backend: BulletBackend) -> None:
    # 30 N on k = 60 N/m flattens the cube (strain far past any limit): crushed, not
    # diverged, and the palms never come closer than palm_min_gap_m.
    (out,) = grasp_trial(backend, SOFT, 30.0)
    assert out.outcome == "crushed", out.error
    gap = backend.sensors().palm_gap_m[0]
    # Bullet's joint limit is a stiff penalty, not a wall: 0.23 mm past it at 30 N.
    assert gap >= BulletSettings().palm_min_gap_m - LIMIT_GIVE_M


def test_palm_stop_is_in_the_joint_limits() -> None:
    s = BulletSettings(palm_min_gap_m=0.01)
    with BulletBackend(s) as b:
        b.reset(SOFT, discretize(SOFT))
        lo0, hi0 = b.client.getJointInfo(b.rig_id, 1)[8:10]
        lo1, hi1 = b.client.getJointInfo(b.rig_id, 2)[8:10]
    stop = s.palm_min_gap_m / 2 + s.collision_margin_m
    assert (lo0, hi0, lo1, hi1) == pytest.approx((-s.palm_travel_m, -stop, stop, s.palm_travel_m))
