"""Springs that stiffen and yield (envs/model/generic/spring_laws.py): the static law's two
slopes, the simulated probe on that law, a yielded object keeping its squeeze after release,
and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import secant_stiffness_n_per_m, static_stiffness_n_per_m
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability

SIDE = 0.04
CUBE = {"shape": "box", "size_m": (SIDE,) * 3, "mass_kg": 0.064, "youngs_modulus_pa": 2e5,
        "lattice_spacing_m": SIDE / 4}
KNEE, RATIO = 0.02, 4.0


def _force_n(lattice, gap_m: float) -> float:
    return secant_stiffness_n_per_m(lattice, gap_m) * gap_m


def test_a_bilinear_spring_gives_both_slopes():
    """Below the knee the stiffened cube is the linear one, slope D; past it (5-10% of
    compression) its tangent is r times the linear cube's tangent at the same compression,
    less what the diagonal springs, compressed less than the axis ones, leave below it."""
    linear = discretize(ObjectSpec(**CUBE))
    stiff = discretize(ObjectSpec(**CUBE, stiffening_strain=KNEE, stiffening_ratio=RATIO))
    small = 0.5 * KNEE * SIDE / 3  # below every spring's knee (body diagonals' is ~3x)
    assert _force_n(stiff, small) == pytest.approx(_force_n(linear, small), rel=1e-9)
    assert _force_n(linear, small) / small == pytest.approx(static_stiffness_n_per_m(linear),
                                                            rel=0.01)
    a, b = 0.05 * SIDE, 0.1 * SIDE

    def tangent(lattice) -> float:
        return (_force_n(lattice, b) - _force_n(lattice, a)) / (b - a)

    assert 0.8 * RATIO < tangent(stiff) / tangent(linear) <= RATIO


def test_the_simulated_probe_follows_the_static_law_on_both_sides_of_the_knee():
    """The particle kernel's stiffening against the static solve of the same law: at each of
    the probe's points, the static force at the probe's own compression is its force
    (the probe's ladder spans the knee at 0.8 mm of compression)."""
    spec = ObjectSpec(**CUBE, stiffening_strain=KNEE, stiffening_ratio=RATIO)
    lattice = discretize(spec)
    ladder = ProbeSettings(forces_n=(2.0, 5.0, 12.0, 20.0))
    probe = measure_deformability(ParticleBackend(), spec, ladder, lattice)[0]
    x = probe.displacements_m
    assert x[0] < KNEE * SIDE < x[-1]
    static = np.array([_force_n(lattice, float(g)) for g in x])
    np.testing.assert_allclose(static, probe.forces_n, rtol=0.06)
    # The probe sees the bend (its halves' slopes) and, fitting one line, refuses the fit.
    assert probe.curvature > 0.5 and "curved" in probe.reason


def _squeeze_and_release(spec: ObjectSpec, threads: int = 1, batch: int = 1):
    backend = ParticleBackend(batch_size=batch, threads=threads)
    backend.reset(spec)
    width = float(np.ptp(backend.positions_m()[0][:, 0]))
    backend.squeeze_gap(width - 0.15 * SIDE, 0.05)
    backend.advance(1.0)
    backend.open_palms(1.5 * width)
    backend.advance(1.0)
    after = np.ptp(backend.positions_m()[:, :, 0], axis=1)
    return width, after, backend.permanent_strain()


def test_a_yielded_object_keeps_its_squeeze_after_release():
    """15% of squeeze at a 1% yield strain: the released cube stays narrower, its springs'
    rest lengths moved; without yield it springs back and nothing moved."""
    width, after, permanent = _squeeze_and_release(ObjectSpec(**CUBE, yield_strain=0.01))
    assert after[0] < width - 0.08 * SIDE
    assert permanent[0] > 0.1
    width, after, permanent = _squeeze_and_release(ObjectSpec(**CUBE))
    assert after[0] == pytest.approx(width, rel=0.02)
    assert permanent[0] == 0.0


@pytest.mark.slow
def test_yield_is_the_same_in_every_batch_layout():
    """Eight copies in one kernel call and split over two threads: the same permanent strain,
    bit for bit (the plastic state travels with each copy); one copy alone, to the batch
    loop's rounding."""
    spec = ObjectSpec(**CUBE, yield_strain=0.01)
    one = _squeeze_and_release(spec)[2]
    eight = _squeeze_and_release(spec, batch=8)[2]
    threaded = _squeeze_and_release(spec, threads=2, batch=8)[2]
    np.testing.assert_array_equal(eight, threaded)
    np.testing.assert_allclose(eight, one[0], rtol=1e-4)  # the batch loop rounds otherwise


@pytest.mark.parametrize("fields, message", [
    ({"stiffening_strain": 0.02}, "give both"),
    ({"stiffening_strain": 0.02, "stiffening_ratio": 0.5}, "stiffening_ratio=0.5"),
    ({"stiffening_strain": 0.7, "stiffening_ratio": 2.0}, "stiffening_strain=0.7"),
    ({"yield_strain": 0.0}, "yield_strain=0.0"),
])
def test_a_bad_law_fails_with_its_field(fields, message):
    with pytest.raises(ValueError, match=message):
        ObjectSpec(**CUBE, **fields)


def test_laws_change_no_linear_object():
    spec = ObjectSpec(**CUBE)
    assert not {"stiffening_strain", "stiffening_ratio", "yield_strain"} & set(spec.to_dict())
    stiff = ObjectSpec(**CUBE, stiffening_strain=KNEE, stiffening_ratio=RATIO)
    assert ObjectSpec.from_dict(stiff.to_dict()) == stiff


def test_a_yielding_object_is_crushed_by_its_damage_not_its_strain():
    """Yield at 2%, a damage limit of 2.5%: at 8 N the cube is strained 3% while held but
    keeps under 2% for good (success); at 20 N it yields through (crushed, its damage
    reported). The strain threshold stays the rule of an object that does not yield."""
    from softgrasp.envs.rig.trial import grasp_trial

    spec = ObjectSpec(**CUBE, friction=0.6, yield_strain=0.02, strain_limit=0.025)
    gentle, hard = (grasp_trial(ParticleBackend(), spec, f)[0] for f in (8.0, 20.0))
    assert gentle.outcome == "success"
    assert gentle.held_strain > spec.strain_limit > gentle.permanent_strain > 0.0
    assert hard.outcome == "crushed" and hard.permanent_strain > spec.strain_limit
    elastic = grasp_trial(ParticleBackend(), ObjectSpec(**CUBE, friction=0.6), 20.0)[0]
    assert elastic.permanent_strain is None


def test_a_released_object_is_judged_by_the_squeeze_it_keeps():
    """Yield at 2%, a limit of 1%, 8 N: a spring's rest length moves by 1.9% (the local
    bruise) but the released cube keeps 0.6% of flattening, so the released trial succeeds
    where the trial read at the end of the hold is crushed. The release puts the object back
    on the ground between open palms; its residual is settled (0.3 s and 1 s of settling agree
    to 5%)."""
    from softgrasp.envs.rig.trial import TrialSettings, grasp_trial

    spec = ObjectSpec(**CUBE, friction=0.6, yield_strain=0.02, strain_limit=0.01)
    backend = ParticleBackend()
    rest = backend.reset(spec)
    released = grasp_trial(backend, spec, 8.0, settings=TrialSettings(release_settle_s=0.3))[0]
    after = backend.sensors()
    held = grasp_trial(ParticleBackend(), spec, 8.0)[0]
    assert held.outcome == "crushed" and held.residual_strain is None
    assert released.outcome == "success"
    assert released.permanent_strain > spec.strain_limit > released.residual_strain > 0.001
    assert after.palm_gap_m[0] == pytest.approx(rest.palm_gap_m[0], rel=1e-3)
    assert after.lowest_z_m[0] == pytest.approx(rest.lowest_z_m[0], abs=2e-4)
    longer = grasp_trial(ParticleBackend(), spec, 8.0,
                         settings=TrialSettings(release_settle_s=1.0))[0]
    assert longer.residual_strain == pytest.approx(released.residual_strain, rel=0.05)


def test_an_elastic_squeeze_of_a_yielding_object_leaves_nothing_after_release():
    """Yield at 30%, far beyond the 3% of this squeeze: no spring yields and the released
    cube springs back, its residual strain under 0.1%."""
    from softgrasp.envs.rig.trial import TrialSettings, grasp_trial

    spec = ObjectSpec(**CUBE, friction=0.6, yield_strain=0.3, strain_limit=0.01)
    out = grasp_trial(ParticleBackend(), spec, 8.0, settings=TrialSettings(release_settle_s=0.3))[0]
    assert out.outcome == "success" and out.permanent_strain == 0.0
    assert abs(out.residual_strain) < 1e-3


def test_a_released_object_is_grasped_again_for_its_shake():
    """The shake test shakes a grasp left held: a released yielding object is grasped again,
    and holds the same accelerations as when its trial is not released."""
    from softgrasp.envs.rig.shake import shake_after_trial
    from softgrasp.envs.rig.trial import TrialSettings

    spec = ObjectSpec(**CUBE, friction=0.6, yield_strain=0.02, strain_limit=0.03)
    (o,), (released,) = shake_after_trial(ParticleBackend(), spec, 8.0,
                                          trial=TrialSettings(release_settle_s=0.3))
    _, (held,) = shake_after_trial(ParticleBackend(), spec, 8.0)
    assert o.success and released.accel_held_m_s2 > 0
    assert released.accel_held_m_s2 == held.accel_held_m_s2
    assert released.lateral_accel_held_m_s2 == held.lateral_accel_held_m_s2


def test_the_env_reports_the_residual_of_a_released_trial_only():
    """A released trial's info carries the residual strain it was judged by; the env's
    defaults release nothing and their info has no such key."""
    from softgrasp.envs.rig.trial import TrialSettings
    from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

    spec = ObjectSpec(**CUBE, friction=0.6, yield_strain=0.02, strain_limit=0.01)
    infos = []
    for trial in (TrialSettings(release_settle_s=0.3), None):
        env = SqueezeLiftEnv(backend="particles", object_family=[spec], trial_settings=trial)
        env.reset(seed=0)
        infos.append(env.step(np.zeros(env.action_space.shape, dtype=np.float32))[4])
        env.close()
    released, held = infos
    assert isinstance(released["residual_strain"], float)
    assert abs(released["residual_strain"]) < 1e-3  # this squeeze does not yield the cube
    assert "residual_strain" not in held and held["permanent_strain"] == 0.0


def test_a_family_draws_its_laws_last_and_a_family_without_them_draws_as_before():
    from softgrasp.envs.model.object_family import ObjectFamily

    base = {"name": "f", "shapes": ["box", "sphere"], "size_m": {"low": 0.04, "high": 0.06},
            "mass_kg": {"low": 0.05, "high": 0.1}, "youngs_modulus_pa": {"low": 1e5, "high": 2e5}}
    laws = {"stiffening_strain": {"low": 0.01, "high": 0.03}, "stiffening_ratio": 3.0,
            "yield_strain": {"low": 0.05, "high": 0.1}}
    plain, lawful = ObjectFamily.from_dict(base), ObjectFamily.from_dict({**base, **laws})
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    for _ in range(5):
        p, q = plain.sample(a), lawful.sample(b)
        assert (p.shape, p.size_m, p.mass_kg, p.youngs_modulus_pa) == (
            q.shape, q.size_m, q.mass_kg, q.youngs_modulus_pa)
        assert 0.01 <= q.stiffening_strain <= 0.03 and q.stiffening_ratio == 3.0
        assert 0.05 <= q.yield_strain <= 0.1 and p.yield_strain is None
        a.random(3)  # the three laws drawn (a fixed one too): the streams meet again
    with pytest.raises(ValueError, match="come together"):
        ObjectFamily.from_dict({**base, "stiffening_strain": 0.02})
