"""The carry extension of the backends (set_inertial_load, palm_shear_n) and the episode
schedule of GripForce-v0, against analytic truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import make_backend
from softgrasp.envs.physics.base import GRAVITY_M_S2, CarryBackend
from softgrasp.envs.physics.particles.backend import LATERAL_KICK_S
from softgrasp.envs.rig.grip_schedule import (
    GripSchedule,
    draw_plan,
    lift_accel_m_s2,
    load_n,
    quasi_static_min_force_n,
)
from softgrasp.envs.rig.grip_sensing import SlipSensor
from softgrasp.envs.rig.trial import close_to_touch

BOX = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.1, friction=0.6)


def held_box(backend: str = "particles", force_n: float = 3.0):
    rig = make_backend(backend)
    rest = rig.reset(BOX)
    close_to_touch(rig, rest, 0.2)
    rig.squeeze_force(force_n, 0.1)
    rig.advance(0.3)
    rig.lift_to(0.05, 0.4)
    rig.advance(0.8)
    return rig


@pytest.mark.parametrize("backend", ["particles", "bullet"])
def test_both_backends_are_carry_backends(backend):
    rig = make_backend(backend)
    assert isinstance(rig, CarryBackend)
    rig.reset(BOX)
    with pytest.raises(ValueError, match="gravity_scale"):
        rig.set_inertial_load(0.0, -1.0)
    rig.close()


def test_particle_shear_of_a_held_box_at_rest_carries_its_weight():
    rig = held_box()
    assert rig.palm_shear_n().sum() == pytest.approx(BOX.mass_kg * GRAVITY_M_S2, rel=1e-4)
    rig.set_inertial_load(0.0, 1.5)
    rig.advance(0.8)
    assert rig.palm_shear_n().sum() == pytest.approx(1.5 * BOX.mass_kg * GRAVITY_M_S2, rel=1e-3)


def test_particle_gravity_scale_reads_on_the_scale():
    rig = make_backend("particles")
    rig.reset(BOX)
    rig.set_inertial_load(0.0, 2.0)
    s = rig.advance(0.5)
    assert s.ground_force_n[0] == pytest.approx(2.0 * BOX.mass_kg * GRAVITY_M_S2, rel=1e-3)
    rig.reset(BOX)  # reset restores the plain rig
    assert rig.advance(0.5).ground_force_n[0] == pytest.approx(BOX.mass_kg * GRAVITY_M_S2,
                                                                rel=1e-3)


def test_particle_lateral_load_accelerates_a_free_object_exactly():
    rig = make_backend("particles", gravity_m_s2=0.0)
    rig.reset(BOX)
    pts = rig.positions_m()[0]
    rig.set_state(pts + np.array([0.0, 0.0, 0.1]), np.zeros_like(pts))  # in the air, at rest
    rig.open_palms(1.0)
    chunk = math.ceil(LATERAL_KICK_S / rig.dt_s - 1e-9)
    rig.set_inertial_load(3.0, 1.0)
    rig.step(5 * chunk)
    v = rig.velocities_m_s()[0]
    np.testing.assert_allclose(v[:, 1], -3.0 * 5 * chunk * rig.dt_s, rtol=1e-12)
    np.testing.assert_allclose(v[:, [0, 2]], 0.0, atol=1e-12)


def test_a_plain_inertial_load_changes_nothing():
    def run(touch: bool):
        rig = make_backend("particles")
        rig.reset(BOX)
        if touch:
            rig.set_inertial_load(0.0, 1.0)
        rig.advance(0.2)
        return rig.positions_m()

    np.testing.assert_array_equal(run(False), run(True))


def test_bullet_shear_estimate_shares_the_load_by_normal_force():
    rig = held_box("bullet")
    shear = rig.palm_shear_n()[0]
    s = rig.sensors()
    expected = BOX.mass_kg * GRAVITY_M_S2 - s.ground_force_n[0]
    assert shear.sum() == pytest.approx(expected, rel=1e-9)
    assert shear[0] / shear[1] == pytest.approx(s.palm_force_n[0, 0] / s.palm_force_n[0, 1])
    rig.close()


def test_schedule_lift_accelerations_integrate_to_rest_and_rise():
    sc = GripSchedule(control_hz=500.0)  # fine steps: the midpoint sums are accurate
    plan = draw_plan(sc, 0.05, np.random.default_rng(0))
    acc = lift_accel_m_s2(plan, sc)
    velocity = np.cumsum(acc) * sc.dt_s
    assert velocity[-1] == pytest.approx(0.0, abs=1e-6)
    rise = sum(seg.rise_m for seg in plan.segments)
    assert np.sum(velocity) * sc.dt_s == pytest.approx(rise, abs=1e-4)
    peak = np.max(np.abs(acc[sc.phase_starts[2]:]))
    assert peak == pytest.approx(max(abs(plan.vertical_accel_m_s2),
                                     abs(plan.jerk_accel_m_s2)), rel=2e-3)


def test_schedule_lateral_swing_and_load_are_as_drawn():
    sc = GripSchedule()
    plan = draw_plan(sc, 0.05, np.random.default_rng(3))
    assert np.max(np.abs(plan.lateral_m_s2)) <= abs(plan.lateral_accel_m_s2)
    assert np.sum(plan.lateral_m_s2) == pytest.approx(0.0, abs=1e-9)  # one full period
    assert plan.gravity_scale[0] == 1.0
    assert plan.gravity_scale[-1] == pytest.approx(1.0 + plan.added_load_fraction)
    quiet = np.flatnonzero((plan.lateral_m_s2 == 0) & (lift_accel_m_s2(plan, sc) == 0)
                           & (plan.gravity_scale == 1.0))
    assert len(quiet) > 0
    k = quiet[0]
    assert load_n(plan, sc, 0.2)[k] == pytest.approx(0.2 * GRAVITY_M_S2)
    assert quasi_static_min_force_n(plan, sc, 0.2, 0.5)[k] == pytest.approx(0.2 * GRAVITY_M_S2)


def test_schedule_is_a_function_of_the_seed():
    a = draw_plan(GripSchedule(), 0.05, np.random.default_rng(7))
    b = draw_plan(GripSchedule(), 0.05, np.random.default_rng(7))
    assert a.segments == b.segments
    np.testing.assert_array_equal(a.lateral_m_s2, b.lateral_m_s2)


def test_slip_sensor_reads_a_rigid_shift_relative_to_the_palms():
    pts = np.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.0, 0.0]])
    sensor = SlipSensor(0.005, event_speed_m_s=0.01)
    moved = pts + np.array([0.0, 0.003, 0.001])  # rose 1 mm, lift rose 2 mm: 1 mm down
    speeds, event = sensor.update(pts, moved, 0.002, np.array([1.0, 1.0]), 0.02)
    np.testing.assert_allclose(speeds, math.hypot(0.003, 0.001) / 0.02)
    assert event and sensor.events == 1
    assert sensor.total_m == pytest.approx(math.hypot(0.003, 0.001))
    speeds, event = sensor.update(moved, moved, 0.0, np.array([0.0, 0.0]), 0.02)
    assert not event and np.all(speeds == 0.0)


def test_strain_gauge_is_the_trials_squeeze_strain():
    from softgrasp.envs.rig.grip_sensing import StrainGauge
    from softgrasp.envs.rig.trial import squeeze_strain

    rng = np.random.default_rng(0)
    rest = rng.normal(size=(30, 3)) * [0.02, 0.03, 0.025]
    gauge = StrainGauge(rest)
    for _ in range(5):
        angle = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(angle), 0, -np.sin(angle)], [0, 1, 0],
                        [np.sin(angle), 0, np.cos(angle)]])
        squeezed = rest * [1 - rng.uniform(0, 0.3), 1.0, 1.0]
        present = squeezed @ rot.T + rng.normal(size=3)
        expected = squeeze_strain(rest[None], present[None])[0]
        assert gauge.strain(present) == pytest.approx(expected, abs=1e-12)
