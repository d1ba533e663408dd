"""The helpers both physics backends share (envs/physics/base.py, envs/physics/__init__.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from softgrasp.envs.physics import BACKENDS, backend_class, backend_supports_batching, make_backend
from softgrasp.envs.physics.base import (
    SHARED_SETTING_BOUNDS,
    STEP_ROUNDING,
    DivergenceLimits,
    GraspBackend,
    choose_dt_s,
    filter_coefficient,
    lift_profile,
    lift_velocity,
    lift_velocity_at_phase,
    step_count,
)
from softgrasp.envs.physics.bullet.settings import BulletSettings
from softgrasp.envs.physics.particles.settings import ParticleSettings


# -- step count ----------------------------------------------------------------------------
def test_step_count_rounds_up_but_not_for_whole_steps():
    dt = 1e-3
    assert step_count(0.0, dt) == 0
    assert step_count(1e-4, dt) == 1
    assert step_count(1.0001e-3, dt) == 2
    # 0.3 / 0.1 is 2.9999999999999996 and 0.7 / 0.1 is 6.999999999999999 in floating point:
    # still whole steps, neither rounded down nor up.
    assert step_count(0.3, 0.1) == 3 and step_count(0.7, 0.1) == 7
    # 0.07 / 0.01 = 7.000000000000001: noise above a whole number is not an 8th step.
    assert 0.07 / 0.01 > 7 and step_count(0.07, 0.01) == 7
    # A genuine fraction of a step beyond the rounding tolerance counts.
    assert step_count((7 + 1e3 * STEP_ROUNDING) * 0.01, 0.01) == 8


def test_step_count_of_many_whole_step_durations():
    dt = 1.0 / 240.0
    for n in range(1, 500):
        assert step_count(n * dt, dt) == n


# -- force filter --------------------------------------------------------------------------
def test_filter_coefficient():
    assert filter_coefficient(1e-3, 0.0) == 1.0  # tau = 0: the raw reading
    assert filter_coefficient(1e-3, 0.02) == pytest.approx(0.05)
    assert filter_coefficient(0.05, 0.02) == 1.0  # never above one (no overshoot)
    # A step input reaches 1 - exp(-1) after about one time constant.
    dt, tau = 1e-4, 0.01
    a = filter_coefficient(dt, tau)
    y = 0.0
    for _ in range(step_count(tau, dt)):
        y += a * (1.0 - y)
    assert y == pytest.approx(1.0 - math.exp(-1.0), rel=0.01)


# -- timestep choice -----------------------------------------------------------------------
def test_choose_dt_default_and_request():
    assert choose_dt_s(None, 2e-3, 1e-3) == 1e-3
    assert choose_dt_s(1.5e-3, 2e-3, 1e-3) == 1.5e-3
    assert choose_dt_s(2e-3, 2e-3, 1e-3) == 2e-3  # the bound itself is allowed


def test_choose_dt_refusal_names_request_and_bound():
    with pytest.raises(ValueError, match=r"dt_s=0\.003 exceeds the stable bound 0\.00212345 s"):
        choose_dt_s(3e-3, 2.12345e-3, 1e-3)
    with pytest.raises(ValueError, match=r"bound 0\.002 s \(r too large\); use a smaller dt_s"):
        choose_dt_s(3e-3, 2e-3, 1e-3, "r too large")


# -- lift ----------------------------------------------------------------------------------
def test_lift_velocity_is_the_derivative_of_lift_profile():
    h, dur = 0.05, 0.4
    t = np.linspace(-0.05, 0.45, 2001)
    dt = 1e-7
    numerical = (lift_profile(t + dt, h, dur) - lift_profile(t - dt, h, dur)) / (2 * dt)
    np.testing.assert_allclose(lift_velocity(t, h, dur), numerical, rtol=0, atol=1e-7)
    # Zero at both ends, peak 15 h / (8 T) at the middle.
    assert lift_velocity(0.0, h, dur) == 0.0 and lift_velocity(dur, h, dur) == 0.0
    assert lift_velocity(dur / 2, h, dur) == pytest.approx(15 * h / (8 * dur))


def test_lift_velocity_at_phase_takes_floats_and_arrays():
    s = np.array([0.0, 0.25, 0.5, 1.0])
    v = lift_velocity_at_phase(s, 0.02, 0.2)
    assert [lift_velocity_at_phase(float(x), 0.02, 0.2) for x in s] == v.tolist()


# -- shared settings -----------------------------------------------------------------------
@pytest.mark.parametrize("settings_class", [ParticleSettings, BulletSettings])
def test_both_settings_classes_carry_the_shared_names(settings_class):
    names = {f.name for f in dataclasses.fields(settings_class)}
    assert set(SHARED_SETTING_BOUNDS) <= names
    s = settings_class()
    assert s.divergence == DivergenceLimits(s.max_node_speed_m_s, s.max_bbox_growth)
    for name, bounds in SHARED_SETTING_BOUNDS.items():
        bad = bounds.low if not bounds.low_inclusive else bounds.low - 1.0
        with pytest.raises(ValueError, match=f"{settings_class.__name__}.{name}="):
            settings_class(**{name: bad})


def test_divergence_limits_are_validated():
    with pytest.raises(ValueError, match="max_bbox_growth"):
        DivergenceLimits(5.0, 0.9)
    with pytest.raises(ValueError, match="max_node_speed_m_s"):
        DivergenceLimits(-1.0, 1.5)


# -- backends by name ----------------------------------------------------------------------
def test_batching_is_a_class_attribute_read_by_name():
    assert backend_supports_batching("particles")
    assert not backend_supports_batching("bullet")
    for name in BACKENDS:
        assert backend_class(name).supports_batching == backend_supports_batching(name)
    with pytest.raises(ValueError, match="unknown"):
        backend_supports_batching("mujoco")


def test_protocol_names_positions_render_and_cache_key():
    for member in ("positions_m", "render_rgb", "cache_key", "supports_batching"):
        assert hasattr(GraspBackend, member) or member in GraspBackend.__annotations__
    be = make_backend("particles", batch_size=3)
    assert isinstance(be, GraspBackend)
    assert be.batch_size == 3 and "ParticleBackend" in be.cache_key()
