"""The rig's schedules: the exact one untouched, the fast one's levers as documented, and
the accuracy budget's bookkeeping (the budget itself: tests/test_accuracy_budget.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.envs import accuracy_budget as budget
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.physics.particles.settings import MEASURED_STABLE_RATIO, ParticleSettings
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability
from softgrasp.envs.schedule import LEVERS, apply_schedule, fast_settings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

CUBE = ObjectSpec("box", (0.05, 0.05, 0.05), 0.1, youngs_modulus_pa=2e5,
                  retardation_time_s=1e-3, friction=0.6)
PAPER_CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.135, spring_stiffness_n_per_m=500.0,
                        spring_damping_n_s_per_m=0.05, friction=0.6)


def test_exact_schedule_changes_no_setting():
    env = SqueezeLiftEnv(backend="particles", schedule="exact")
    plain = SqueezeLiftEnv(backend="particles")
    assert env.rig_setup == plain.rig_setup and env.rig_setup.probe_backend_kwargs is None
    assert env.damping_settings == plain.damping_settings


def test_fast_schedule_is_refused_off_the_particle_backend_and_names_are_checked():
    with pytest.raises(ValueError, match="particle backend only"):
        SqueezeLiftEnv(backend="bullet", schedule="fast")
    with pytest.raises(ValueError, match="schedule='quick' is unknown"):
        SqueezeLiftEnv(backend="particles", schedule="quick")
    with pytest.raises(ValueError, match="lever='faster' is unknown"):
        fast_settings(("faster",))


def test_fast_schedule_keeps_a_caller_s_particle_settings():
    mine = ParticleSettings(contact_layer_m=0.002)
    rig = apply_schedule("fast", "particles", {"settings": mine}, ProbeSettings())
    for kwargs in (rig.backend_kwargs, rig.probe_backend_kwargs):
        assert kwargs["settings"].contact_layer_m == 0.002
        assert kwargs["settings"].step_rule == "stability"
    assert rig.backend_kwargs["settings"].step_ratio == LEVERS["step"]["trial_particles"][
        "step_ratio"]
    assert rig.probe.steady_tolerance > 0 and not rig.damping.palindrome


def _dt(settings: ParticleSettings, spec: ObjectSpec = CUBE) -> tuple[float, ParticleBackend]:
    be = ParticleBackend(settings=settings)
    be.reset(spec)
    return be.dt_s, be


def test_stability_rule_steps_at_the_integrator_bound_never_below_the_paper_step():
    t0, be = _dt(ParticleSettings())
    d = be._derived
    assert t0 == pytest.approx(min(d.dt_ref, d.step_bound(1.8)))
    fast, be = _dt(ParticleSettings(step_rule="stability"))
    assert fast == pytest.approx(d.step_bound(1.8)) and fast > 1.5 * t0  # a material's T0/10
    assert be.stability_ratio() == pytest.approx(1.8)
    slow, _ = _dt(ParticleSettings(step_rule="stability", step_ratio=0.1))
    assert slow == pytest.approx(t0)  # below the paper rule's step: that one is taken
    capped, _ = _dt(ParticleSettings(step_rule="stability", max_step_s=0.8 * fast))
    assert capped == pytest.approx(0.8 * fast)
    quarter, _ = _dt(ParticleSettings(dt_fraction=0.25))
    assert quarter == pytest.approx(0.25 * t0)


def test_stability_rule_refuses_a_step_past_the_measured_bound_and_says_it():
    _, be = _dt(ParticleSettings(step_rule="stability"))
    bound = be._derived.step_bound(MEASURED_STABLE_RATIO)
    ParticleBackend(dt_s=0.99 * bound, settings=ParticleSettings(step_rule="stability")).reset(
        CUBE)
    with pytest.raises(ValueError, match=r"exceeds the stable bound .*contact bound"):
        ParticleBackend(dt_s=1.01 * bound,
                        settings=ParticleSettings(step_rule="stability")).reset(CUBE)
    with pytest.raises(ValueError, match=r"ParticleSettings.step_ratio=2.5 is outside"):
        ParticleSettings(step_ratio=2.5)
    with pytest.raises(ValueError, match=r"ParticleSettings.step_rule='t0'"):
        ParticleSettings(step_rule="t0")


def test_settle_ends_once_every_particle_is_slow():
    fixed = ParticleBackend()
    fixed.reset(CUBE)
    early = ParticleBackend(settings=ParticleSettings(settle_speed_m_s=1e-3))
    early.reset(CUBE)
    assert np.abs(early.velocities_m_s()).max() < 1e-3
    np.testing.assert_allclose(early.positions_m(), fixed.positions_m(), atol=1e-5)


@pytest.mark.parametrize("spec", [CUBE, PAPER_CUBE], ids=["material", "paper"])
def test_steady_ladder_holds_read_the_fixed_holds_d_in_fewer_steps(spec):
    readings = {}
    for tol in (0.0, 0.002):
        be = ParticleBackend()
        (res,) = measure_deformability(be, spec, ProbeSettings(
            steady_tolerance=tol, steady_interval_s=0.02, min_steady_s=0.04))
        readings[tol] = (res.deformability_n_per_m, be.time_s, res.fit_ok)
    (d_fixed, t_fixed, ok_fixed), (d_fast, t_fast, ok_fast) = readings[0.0], readings[0.002]
    assert ok_fixed and ok_fast
    assert d_fast == pytest.approx(d_fixed, rel=0.01)
    assert t_fast < 0.85 * t_fixed


def test_relative_error_counts_what_cannot_be_compared_as_over_budget():
    assert budget.relative_error(math.inf, math.inf) == 0.0
    assert budget.relative_error(0.0, 0.0) == 0.0
    assert budget.relative_error(1.02, 1.0) == pytest.approx(0.02)
    assert budget.relative_error(math.nan, 1.0) == math.inf
    assert budget.relative_error(1.0, math.inf) == math.inf


def _reading(f: float, d: float, c: float, ok: bool, outcomes: tuple[str, ...],
             error: str | None = None) -> budget.Reading:
    return budget.Reading("train", "x", d, c, f, outcomes, 100, 1.0, ok, error)


def test_compare_counts_every_object_and_reads_damping_as_observed():
    outcomes = ("dropped",) * 3 + ("success",) * 4
    ref = [_reading(1.0, 1000.0, 0.5, True, outcomes), _reading(2.0, 500.0, 0.3, False, outcomes)]
    # The second's damping fits are refused in both: both observe 0, which agrees.
    fast = [_reading(1.005, 1004.0, 0.51, True, outcomes),
            _reading(2.0, 500.0, 0.9, False, outcomes)]
    out = budget.compare(fast, ref)
    assert out["summary"]["ok"] and out["summary"]["outcomes"]["share"] == 1.0
    assert out["summary"]["damping"]["max"] == pytest.approx(0.02)
    flipped = ("dropped",) * 4 + ("success",) * 3
    bad = [_reading(1.02, 1000.0, 0.5, True, flipped),
           _reading(math.nan, math.nan, math.nan, False, (), "SimulationDiverged: boom")]
    out = budget.compare(bad, ref)
    s = out["summary"]
    assert not s["ok"] and s["errors"] == 1 and s["f_star"]["over"] == 2
    assert s["outcomes"]["same"] == 6 and s["outcomes"]["trials"] == 14


def test_golden_set_draws_every_family_reproducibly():
    objects = budget.golden_set(7)
    assert len(objects) == 7 * len(budget.GOLDEN_FAMILIES) >= 40
    assert {f for f, _ in objects} == set(budget.GOLDEN_FAMILIES)
    assert [s.content_hash() for _, s in objects] == [
        s.content_hash() for _, s in budget.golden_set(7)]
    assert {s.stiffness_mode for _, s in objects} >= {"paper", "material", "target"}
