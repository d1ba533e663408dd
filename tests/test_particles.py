"""The particle backend against exact answers: linear statics, energy, the Kelvin element."""

from __future__ import annotations

import inspect
import math
import re

import numpy as np
import pytest

from softgrasp.envs.model.lattice import SPRING_SETS, Lattice, discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import plate_contact_sets, static_stiffness_n_per_m
from softgrasp.envs.physics.base import GraspBackend, SimulationDiverged, lift_peak_accel_m_s2
from softgrasp.envs.physics.particles import kernel as particle_kernel
from softgrasp.envs.physics.particles.backend import ParticleBackend, ParticleSettings
from softgrasp.envs.physics.render import render_side_view
from softgrasp.envs.rig.oracle import OracleSettings, min_grasp_force
from softgrasp.envs.rig.probes import measure_deformability
from softgrasp.envs.rig.trial import TrialSettings

K = 500.0
CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, spring_damping_n_s_per_m=0.05,
                  friction=2.0)
ALPHA = 0.01  # 5 x 5 x 5 particles


def free_floating(be: ParticleBackend, lift_m: float = 0.5) -> None:
    """Move the reset object off the ground, at rest, so no contact touches it."""
    pos = be.positions_m()
    pos[..., 2] += lift_m
    be.set_state(pos, np.zeros_like(pos))


# -- 1. static compression = the sparse linear solve --------------------------------------
def test_static_compression_matches_the_linear_solve():
    lat = discretize(CUBE, alpha_m=ALPHA)
    strains = np.array([0.002, 0.005])
    be = ParticleBackend(batch_size=len(strains), gravity_m_s2=0.0)
    be.reset(CUBE, lat)
    free_floating(be)
    width = float(np.ptp(lat.points[:, 0]))
    # A slow approach: a fast one makes face particles bounce and re-stick off their rest
    # positions, a prestress worth ~1 um of gap (-2% at 0.1% strain when closing at 20 mm/s).
    be.open_palms(width + 2e-4)
    be.squeeze_gap(width * (1.0 - strains), rate_m_s=0.002)
    s = be.advance(0.5)
    kc, kt = be.contact_stiffness_n_per_m
    expected = static_stiffness_n_per_m(lat, kc, kt)
    reduction = width - s.palm_gap_m
    measured = s.palm_force_n.mean(axis=1) / reduction
    np.testing.assert_allclose(measured, expected, rtol=0.01)
    # Both palms carry the same force, and the penalty plates stay close to rigid ones.
    np.testing.assert_allclose(s.palm_force_n[:, 0], s.palm_force_n[:, 1], rtol=1e-3)
    rigid = static_stiffness_n_per_m(lat)
    assert 0.97 * rigid < expected < rigid


def test_linear_solve_of_one_cell_and_of_one_spring():
    # One 2x2x2 cell, all DOFs of both faces held: every spring crossing x adds k n_x^2.
    cell = ObjectSpec("box", (0.01, 0.01, 0.01), 0.008, K)
    lat = discretize(cell, alpha_m=0.01)
    axial, face_diagonals, body_diagonals = 4, 8, 4
    expected = K * (axial + face_diagonals / 2 + body_diagonals / 3)
    assert static_stiffness_n_per_m(lat) == pytest.approx(expected, rel=1e-9)
    # One spring between penalty plates: k in series with two contact springs.
    pts = np.array([[-0.005, 0.0, 0.0], [0.005, 0.0, 0.0]])
    one = hand_lattice(pts, np.array([[0, 1]]), K, 0.0)
    kc = 10 * K
    series = 1.0 / (1.0 / K + 2.0 / kc)
    assert static_stiffness_n_per_m(one, kc, kc) == pytest.approx(series, rel=1e-9)


def test_contact_sets_are_the_flat_x_faces_of_a_box():
    lat = discretize(CUBE, alpha_m=ALPHA)
    minus, plus = plate_contact_sets(lat)
    assert len(minus) == len(plus) == 25
    assert np.all(lat.faces_minus_x[minus]) and np.all(lat.faces_plus_x[plus])


# -- 2. energy of the free, undamped lattice ----------------------------------------------
def energy_trace(integrator: str, steps: int, every: int) -> np.ndarray:
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K)
    lat = discretize(spec, alpha_m=ALPHA)
    be = ParticleBackend(integrator=integrator, gravity_m_s2=0.0)
    be.reset(spec, lat)
    free_floating(be)
    rng = np.random.default_rng(0)
    vel = rng.normal(0.0, 0.01, (lat.num_particles, 3))
    vel -= vel.mean(axis=0)  # no drift of the whole body towards a palm
    be.set_state(be.positions_m()[0], vel)
    energy = []
    for _ in range(steps // every):
        be.step(every)
        energy.append(float(be.kinetic_energy_j()[0] + be.spring_energy_j()[0]))
    return np.array(energy)


def drift(energy: np.ndarray) -> float:
    """Relative change of the mean energy from the first to the last tenth of the run."""
    tenth = max(len(energy) // 10, 1)
    return float((energy[-tenth:].mean() - energy[:tenth].mean()) / energy[:tenth].mean())


def test_symplectic_energy_drift_is_below_0_1_percent():
    energy = energy_trace("symplectic", 10_000, 10)
    assert abs(drift(energy)) < 1e-3


def test_explicit_euler_blows_up_the_undamped_lattice():
    # The paper's update: each mode's amplitude grows by sqrt(1 + (omega dt)^2) per step,
    # 7% for the lattice's highest mode at T0/10 (measured: 5 m/s after ~90 steps).
    with pytest.raises(SimulationDiverged, match="speed"):
        energy_trace("explicit", 10_000, 10)


# -- 3. one Kelvin element ------------------------------------------------------------------
def hand_lattice(points: np.ndarray, springs: np.ndarray, k: float, mu: float,
                 particle_mass_kg: float = 0.001) -> Lattice:
    n = len(points)
    rest = np.linalg.norm(points[springs[:, 1]] - points[springs[:, 0]], axis=1)
    size = tuple(float(max(e, 1e-3)) for e in np.ptp(points, axis=0))
    spec = ObjectSpec("box", size, particle_mass_kg * n, k, spring_damping_n_s_per_m=mu)
    x = points[:, 0]
    return Lattice(
        points=points, grid_index=np.zeros((n, 3), dtype=np.int64), springs=springs,
        rest_lengths=rest, spring_set=np.full(len(springs), SPRING_SETS.index("structural"),
                                              dtype=np.int8),
        alpha_m=float(rest.min()), particle_mass_kg=particle_mass_kg,
        spring_stiffness_n_per_m=k, spring_damping_n_s_per_m=mu,
        faces_minus_x=x == x.min(), faces_plus_x=x == x.max(), spec=spec,
    )


def test_kelvin_element_matches_the_damped_oscillator():
    m, k, l0, zeta = 0.001, 100.0, 0.01, 0.05
    omega0 = math.sqrt(2.0 * k / m)  # relative coordinate: reduced mass m / 2
    mu = zeta * omega0 * m  # x_rel'' = -(2k/m) x_rel - (2 mu/m) x_rel'
    lat = hand_lattice(np.array([[-l0 / 2, 0.0, 0.0], [l0 / 2, 0.0, 0.0]]), np.array([[0, 1]]),
                       k, mu, m)
    be = ParticleBackend(gravity_m_s2=0.0)
    be.reset(lat.spec, lat)
    stretched = np.array([[-0.55 * l0, 0.0, 0.5], [0.55 * l0, 0.0, 0.5]])  # 10% stretch
    be.set_state(stretched, np.zeros((2, 3)))
    n = int(12 * 2 * math.pi / omega0 / be.dt_s)
    x = np.empty(n)
    for i in range(n):
        be.step(1)
        p = be.positions_m()[0]
        x[i] = p[1, 0] - p[0, 0] - l0
    t = (np.arange(n) + 1) * be.dt_s
    gamma = mu / m
    omega_d = math.sqrt(omega0**2 - gamma**2)
    # Frequency from the zero crossings (linear interpolation), decay from the peaks.
    sign = np.signbit(x)
    idx = np.flatnonzero(sign[1:] != sign[:-1])
    crossings = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    half_period = np.diff(crossings).mean()
    assert math.pi / half_period == pytest.approx(omega_d, rel=0.02)
    peaks = [i for i in range(1, n - 1) if abs(x[i]) >= abs(x[i - 1]) and abs(x[i]) > abs(x[i + 1])]
    slope = np.polyfit(t[peaks], np.log(np.abs(x[peaks])), 1)[0]
    assert -slope == pytest.approx(gamma, rel=0.02)


# -- the rig --------------------------------------------------------------------------------
def test_backend_satisfies_the_protocol():
    assert isinstance(ParticleBackend(), GraspBackend)
    assert ParticleBackend.supports_batching


def test_kernel_unpacks_each_named_tuple_in_field_order():
    # run_steps takes plain tuples (fast dispatch) and hands them to _run_steps (its body,
    # for a batch size), which unpacks them by position into locals named after the
    # fields: the unpack line of each argument must list its fields.
    source = inspect.getsource(particle_kernel._run_steps.py_func)
    params = list(inspect.signature(particle_kernel.run_steps.py_func).parameters)
    assert params == list(particle_kernel.RUN_STEPS_ARGS)
    body = list(inspect.signature(particle_kernel._run_steps.py_func).parameters)
    assert body == [*particle_kernel.RUN_STEPS_ARGS, "n_batch"]
    for arg, tuple_type in particle_kernel.RUN_STEPS_ARGS.items():
        m = re.search(rf"^\s+([\w\s,]+?) = \(?\s*{arg}\s*\)?$", source, flags=re.M)
        assert m, arg
        names = tuple(n.strip() for n in m.group(1).split(","))
        assert names == tuple_type._fields, arg


def test_render_rgb_is_the_side_view_of_copy_0():
    lat = discretize(CUBE, alpha_m=0.02)
    be = ParticleBackend(batch_size=2)
    be.reset(CUBE, lat)
    be.squeeze_gap(np.array([0.039, 0.045]), 0.2)
    be.advance(0.05)
    rgb = be.render_rgb(160, 120)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb, render_side_view(be.positions_m()[0], be.sensors(),
                                                        lat, None, 160, 120))
    assert be.render_rgb().shape == (240, 320, 3)


def test_rest_on_ground_reads_the_weight_and_force_mode_reaches_the_command():
    lat = discretize(CUBE, alpha_m=0.02)
    forces = np.array([0.5, 1.0, 2.0])
    be = ParticleBackend(batch_size=3)
    rest = be.reset(CUBE, lat)
    np.testing.assert_allclose(rest.ground_force_n, CUBE.mass_kg * 9.81, rtol=1e-3)
    assert rest.time_s == 0.0
    be.squeeze_gap(0.04, 0.2)
    be.advance(0.11)  # from the open gap (1.5 widths) to touch at 0.2 m/s
    be.squeeze_force(forces, ramp_s=0.05)
    s = be.advance(0.2)
    np.testing.assert_allclose(s.palm_force_n, np.stack([forces, forces], 1), rtol=0.01)
    assert np.all(np.diff(s.palm_gap_m) < 0)  # harder squeeze, smaller gap


def test_lift_carries_the_object_with_enough_force_and_not_with_too_little():
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, friction=0.5)
    lat = discretize(spec, alpha_m=0.02)
    h, dur = 0.03, 0.3
    coulomb = spec.mass_kg * (9.81 + lift_peak_accel_m_s2(h, dur)) / (2 * spec.friction)
    be = ParticleBackend(batch_size=2)
    be.reset(spec, lat)
    be.squeeze_gap(0.04, 0.2)
    be.advance(0.11)  # from the open gap (1.5 widths) to touch at 0.2 m/s
    be.squeeze_force(np.array([0.8, 1.2]) * coulomb, 0.05)
    before = be.advance(0.1)
    be.lift_to(h, dur)
    s = be.advance(dur + 0.05)
    risen = s.lowest_z_m - before.lowest_z_m
    assert risen[0] < 0.5 * h < h - 0.002 < risen[1]
    np.testing.assert_allclose(s.lift_z_m, h)


def test_same_inputs_give_identical_results():
    def run() -> np.ndarray:
        lat = discretize(CUBE, alpha_m=0.02)
        be = ParticleBackend(batch_size=2)
        be.reset(CUBE, lat)
        be.squeeze_gap(0.04, 0.2)
        be.advance(0.02)
        be.squeeze_force(np.array([1.0, 2.0]), 0.02)
        be.lift_to(0.01, 0.05)
        be.advance(0.08)
        return be.positions_m()

    assert np.array_equal(run(), run())


def test_copies_are_independent():
    lat = discretize(CUBE, alpha_m=0.02)
    out = []
    for forces in (np.array([1.0, 3.0]), np.array([1.0, 0.5])):
        be = ParticleBackend(batch_size=2)
        be.reset(CUBE, lat)
        be.squeeze_gap(0.04, 0.2)
        be.advance(0.02)
        be.squeeze_force(forces, 0.02)
        be.advance(0.05)
        out.append(be.positions_m()[0])
    np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-12)


def test_too_large_a_step_is_refused_with_the_bound():
    lat = discretize(CUBE, alpha_m=0.02)
    be = ParticleBackend(dt_s=1.5 * lat.max_stable_dt_s())
    with pytest.raises(ValueError, match=r"dt_s=.* exceeds the stable bound .* T0/10"):
        be.reset(CUBE, lat)
    ok = ParticleBackend(dt_s=lat.max_stable_dt_s() * 0.5)
    ok.reset(CUBE, lat)
    assert ok.dt_s == pytest.approx(lat.max_stable_dt_s() * 0.5)


def test_strong_damping_lowers_the_bound_below_t0_over_10():
    # mu large enough that (omega dt)^2 + 2 gamma dt passes the measured bound at T0/10.
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, spring_damping_n_s_per_m=2.0)
    lat = discretize(spec, alpha_m=0.02)
    be = ParticleBackend(dt_s=0.99 * lat.max_stable_dt_s())
    with pytest.raises(ValueError, match="contact bound"):
        be.reset(spec, lat)
    auto = ParticleBackend()
    auto.reset(spec, lat)
    assert auto.dt_s < auto.max_dt_s < lat.max_stable_dt_s()


def test_default_step_is_t0_over_10_for_an_undamped_object():
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K)
    lat = discretize(spec, alpha_m=0.02)
    be = ParticleBackend()
    be.reset(spec, lat)
    assert be.dt_s == pytest.approx(lat.max_stable_dt_s())
    assert be.stability_ratio() == pytest.approx(ParticleSettings().stability_ratio)
    kc, kt = be.contact_stiffness_n_per_m
    assert kc > 100 * K and kt == pytest.approx(0.25 * kc)


def test_divergence_is_caught_within_50_ms():
    lat = discretize(CUBE, alpha_m=0.02)
    be = ParticleBackend()
    be.reset(CUBE, lat)
    vel = np.zeros((lat.num_particles, 3))
    vel[0, 0] = 2.5 * ParticleSettings().max_node_speed_m_s
    be.set_state(be.positions_m()[0], vel)
    with pytest.raises(SimulationDiverged, match="speed") as info:
        be.advance(1.0)
    assert info.value.time_s <= 0.05


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"stability_ratio": 1.96}, "stability_ratio"),
        ({"contact_damping_ratio": -0.1}, "contact_damping_ratio"),
        ({"force_filter_tau_s": math.nan}, "force_filter_tau_s"),
        ({"max_bbox_growth": 1.0}, "max_bbox_growth"),
        ({"ground_friction": 3.0}, "ground_friction"),
    ],
)
def test_settings_name_the_bad_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ParticleSettings(**kwargs)


def test_bad_constructor_arguments_are_refused():
    with pytest.raises(ValueError, match="integrator"):
        ParticleBackend(integrator="rk4")
    with pytest.raises(ValueError, match="batch_size"):
        ParticleBackend(batch_size=0)
    with pytest.raises(RuntimeError, match="reset"):
        ParticleBackend().advance(0.1)


# -- 4, 5. the procedures on this backend ------------------------------------------------------
def test_rigid_limit_oracle_is_the_coulomb_force():
    # Stiff and light: the object moves as a rigid body, so iterative lifting must find
    # m (g + a_max) / (2 mu). A slip tolerance of 20 um (the elastic hang is ~3 um) keeps the
    # partial slip of a force just below it from counting as a lift.
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.02, 5000.0, friction=0.5)
    trial = TrialSettings(slip_tolerance_m=2e-5, lift_height_m=0.02, lift_duration_s=0.2,
                          hold_s=0.1)
    a_max = lift_peak_accel_m_s2(trial.lift_height_m, trial.lift_duration_s)
    coulomb = spec.mass_kg * (9.81 + a_max) / (2 * spec.friction)
    # No scan above F* for the crush: at 16 N and more this 20 g object trails the palms
    # by more than the 20 um tolerance (its elastic hang grows), beside the point here.
    res = min_grasp_force(ParticleBackend(batch_size=8), spec, tol=0.02, trial=trial,
                          settings=OracleSettings(window_growth=0))
    assert res.feasible and res.monotone
    assert res.force_n == pytest.approx(coulomb, rel=0.03)


@pytest.mark.parametrize("alpha_m", [None, ALPHA])
def test_measured_deformability_recovers_the_linear_solve(alpha_m):
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, friction=0.5)
    lat = discretize(spec, alpha_m=alpha_m)
    (res,) = measure_deformability(ParticleBackend(), spec, lattice=lat)
    assert res.deformability_n_per_m == pytest.approx(static_stiffness_n_per_m(lat), rel=0.03)
    assert res.r_squared > 0.999
