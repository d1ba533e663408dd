"""Tests of the PyBullet backend: force control, sensing, stability guards, determinism."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import backend_supports_batching, make_backend
from softgrasp.envs.physics.base import GRAVITY_M_S2, GraspBackend, SimulationDiverged, lift_profile
from softgrasp.envs.physics.bullet.backend import (
    BulletBackend,
    BulletSettings,
    damping_ratio,
    max_stable_dt_s,
    max_stable_ratio,
)

REPO = Path(__file__).resolve().parents[1]
# A light, stiff-ish 4 cm cube on a 3x3x3 lattice: fast, and lightly damped so it settles.
CUBE = ObjectSpec(
    shape="box",
    size_m=(0.04, 0.04, 0.04),
    mass_kg=0.05,
    spring_stiffness_n_per_m=1000.0,
    spring_damping_n_s_per_m=0.1,
    friction=0.5,
)
ALPHA_M = 0.02
SQUEEZE_N = 2.0
RAMP_S = 0.1


@pytest.fixture
def backend():
    b = BulletBackend(record=True)
    yield b
    b.close()


def _mean_last(values: np.ndarray, times: np.ndarray, window_s: float) -> np.ndarray:
    return values[times >= times[-1] - window_s].mean(axis=0)


def test_implements_protocol(backend: BulletBackend) -> None:
    assert isinstance(backend, GraspBackend)
    assert backend.batch_size == 1
    assert not BulletBackend.supports_batching and not backend_supports_batching("bullet")


def test_batch_size_other_than_one_is_refused() -> None:
    with pytest.raises(ValueError, match="batch_size=8.*one copy"):
        make_backend("bullet", batch_size=8)
    with make_backend("bullet", batch_size=1) as b:
        assert b.batch_size == 1


def test_positions_have_one_batch_row(backend: BulletBackend) -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    s = backend.reset(CUBE, lat)
    pos = backend.positions_m()
    assert pos.shape == (1, lat.num_particles, 3)
    np.testing.assert_allclose(pos.min(axis=1), s.bbox_min_m)


def test_force_mode_holds_commanded_force(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    backend.open_palms(0.045)
    backend.squeeze_force(SQUEEZE_N, RAMP_S)
    backend.advance(0.4)
    # Lift slightly: the ground no longer carries any weight, so nothing but the palms
    # can balance each other and the steady contact force must equal the command.
    backend.lift_to(0.01, 0.2)
    backend.advance(0.4)
    rec = backend.records
    steady = _mean_last(rec["palm_force_n"], rec["time_s"], 0.1)
    np.testing.assert_allclose(steady, SQUEEZE_N, rtol=0.05)
    assert backend.sensors().lowest_z_m[0] > 0.005


def test_resting_weight_from_ground_force(backend: BulletBackend) -> None:
    s = backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    weight = CUBE.mass_kg * GRAVITY_M_S2
    assert s.ground_force_n[0] == pytest.approx(weight, rel=0.03)
    assert s.palm_force_n[0].tolist() == [0.0, 0.0]
    assert 0.0 < s.lowest_z_m[0] < 0.003  # resting on the ground, collision margin 1 mm
    assert s.palm_gap_m[0] > CUBE.size_m[0]


def test_explicit_dt_above_bound_is_refused_before_stepping() -> None:
    stiff = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 2000.0)
    lat = discretize(stiff, alpha_m=ALPHA_M)
    with BulletBackend(dt_s=1.0 / 240.0) as b:
        with pytest.raises(ValueError, match=r"dt_s=.* exceeds the stable bound .* r_max=") as info:
            b.reset(stiff, lat)
        assert b.time_s == 0.0
        bound = float(str(info.value).split("stable bound ", 1)[1].split()[0])
        r = bound * math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
        assert r == pytest.approx(max_stable_ratio(damping_ratio(lat)), rel=1e-3)


def test_default_dt_is_a_margin_below_the_bound(backend: BulletBackend) -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    backend.reset(CUBE, lat)
    expected = min(
        backend.settings.max_dt_s, backend.settings.stability_margin * max_stable_dt_s(lat)
    )
    assert backend.dt_s == pytest.approx(expected)
    assert max_stable_ratio(0.0) == 0.5 and max_stable_ratio(1.0) == max_stable_ratio(0.2)


def test_injected_blow_up_is_caught_within_50_ms() -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    omega = math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
    with BulletBackend() as b:
        # Forcing r = 3 (docs/measurements.md, 'Design notes': r >= 1.4 blew up) past the refusal.
        b._unchecked_dt_s = 3.0 / omega
        with pytest.raises(SimulationDiverged) as info:
            b.reset(CUBE, lat)
        assert info.value.time_s <= 0.05
        assert info.value.cause


@pytest.mark.parametrize(
    ("shift", "cause"),
    [
        (np.nan, "non-finite"),
        (0.5, "node speed"),
    ],
)
def test_divergence_detectors(backend: BulletBackend, shift: float, cause: str) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    pts = backend.positions_m()[0]
    pts[0] += shift
    with pytest.raises(SimulationDiverged, match=cause):
        backend._check_divergence(pts)


def test_bbox_growth_detector(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    backend._last_check_step -= 10**6  # a long interval, so the speed check stays quiet
    pts = backend.positions_m()[0] * 2.0
    with pytest.raises(SimulationDiverged, match="bounding sphere"):
        backend._check_divergence(pts)


def test_palm_range_detector(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    backend.client.resetJointState(backend.rig_id, 1, 0.05)  # palm 0 past the middle
    with pytest.raises(SimulationDiverged, match="palms"):
        backend._check_divergence(backend.positions_m()[0])


def test_friction_product_is_spec_friction() -> None:
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 1000.0, friction=0.7)
    for palm_friction in (1.0, 2.0):
        settings = BulletSettings(palm_lateral_friction=palm_friction)
        with BulletBackend(settings) as b:
            b.reset(spec, discretize(spec, alpha_m=ALPHA_M))
            palm = b.client.getDynamicsInfo(b.rig_id, 1)[1]
            assert palm == pytest.approx(palm_friction)
            assert b.effective_friction() == pytest.approx(spec.friction)


def test_render_shows_object(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    rgb = backend.render_rgb(160, 120)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 0
    seg = backend.segmentation(160, 120)
    assert seg.shape == (120, 160)
    assert int(np.count_nonzero(seg == backend.object_id)) > 0


def test_close_twice_and_no_nodes_spam(capfd: pytest.CaptureFixture[str]) -> None:
    b = BulletBackend()
    b.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    b.close()
    b.close()
    out, _ = capfd.readouterr()
    assert "Nodes:" not in out
    with pytest.raises(RuntimeError, match="closed"):
        b.sensors()


def test_displacement_mode_reaches_gap(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    backend.open_palms(0.045)
    target = 0.037  # 1.5 mm into the object on each side (effective faces, base.py)
    t_start = backend.time_s
    backend.squeeze_gap(target, rate_m_s=0.05)
    s = backend.advance(0.3)
    assert s.palm_gap_m[0] == pytest.approx(target, abs=2e-4)
    assert np.all(s.palm_force_n > 0.1)
    # Moving at the commanded rate: halfway through the travel after half the time.
    rec = backend.records
    gap = rec["palm_x_m"][:, 1] - rec["palm_x_m"][:, 0]
    t_half = t_start + (0.045 - target) / 2.0 / 0.05
    i = int(np.searchsorted(rec["time_s"], t_half))
    assert gap[i] == pytest.approx((0.045 + target) / 2.0, abs=1e-3)


def test_effective_gap_at_light_touch_is_object_width(backend: BulletBackend) -> None:
    rest = backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    width = rest.bbox_max_m[0, 0] - rest.bbox_min_m[0, 0]
    backend.open_palms(width + 0.001)
    backend.squeeze_force(0.2, RAMP_S)  # closes at F / c = 5 mm/s until touch
    s = backend.advance(0.4)
    assert s.palm_force_n[0] == pytest.approx([0.2, 0.2], rel=0.05)
    assert s.palm_gap_m[0] == pytest.approx(width, abs=2e-4)


def test_lift_follows_profile(backend: BulletBackend) -> None:
    backend.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
    t0 = backend.time_s
    backend.lift_to(0.03, 0.2)
    backend.advance(0.25)
    rec = backend.records
    moving = rec["time_s"] > t0
    expected = lift_profile(rec["time_s"][moving] - t0, 0.03, 0.2)
    np.testing.assert_allclose(rec["lift_z_m"][moving], expected, atol=5e-4)


def test_records_off_by_default() -> None:
    with BulletBackend() as b:
        b.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
        assert b.records == {}


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError, match="palm_mass_kg=-1"):
        BulletSettings(palm_mass_kg=-1.0)
    with pytest.raises(ValueError, match="check_interval_s"):
        BulletSettings(check_interval_s=0.1)
    with pytest.raises(ValueError, match="stability_margin"):
        BulletSettings(stability_margin=1.5)
    with pytest.raises(ValueError, match="max_node_speed_m_s"):
        BulletSettings(max_node_speed_m_s=0.0)
    with pytest.raises(ValueError, match="force_filter_tau_s"):
        BulletSettings(force_filter_tau_s=-0.01)


@pytest.mark.parametrize("tau_s", [0.0, BulletSettings().force_filter_tau_s])
def test_force_filter_tau_zero_reads_the_raw_contact_force(tau_s: float) -> None:
    # 0 is allowed and means no filter: the sensed force is the contact sum of each step.
    with BulletBackend(BulletSettings(force_filter_tau_s=tau_s), record=True) as b:
        b.reset(CUBE, discretize(CUBE, alpha_m=ALPHA_M))
        b.open_palms(0.045)
        b.squeeze_force(SQUEEZE_N, RAMP_S)
        b.advance(0.2)
        rec = b.records
    raw, sensed = rec["palm_force_raw_n"], rec["palm_force_n"]
    assert raw.max() > 0.5 * SQUEEZE_N  # the palms touched and pressed
    if tau_s == 0.0:  # the filter's gain is 1: f + 1 (raw - f) is raw to the last ulp
        np.testing.assert_allclose(sensed, raw, rtol=1e-14, atol=0.0)
    else:  # the default filter lags the raw sum: the same test sees the difference
        assert np.abs(sensed - raw).max() > 0.01 * SQUEEZE_N


def test_commands_need_reset() -> None:
    with BulletBackend() as b, pytest.raises(RuntimeError, match="reset"):
        b.squeeze_force(1.0, 0.1)


_TRIAL_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from softgrasp.envs.model.lattice import discretize
    from softgrasp.envs.model.objects import ObjectSpec
    from softgrasp.envs.physics.bullet.backend import BulletBackend

    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 1000.0, 0.1, 0.5)
    with BulletBackend(record=True) as b:
        b.reset(spec, discretize(spec, alpha_m=0.02))
        b.open_palms(0.045)
        b.squeeze_force(2.0, 0.1)
        b.advance(0.2)
        b.lift_to(0.02, 0.1)
        b.advance(0.15)
        arrays = dict(b.records, nodes=b.positions_m())
    np.savez(sys.argv[1], **arrays)
    """
)


def test_deterministic_across_processes(tmp_path: Path) -> None:
    script = tmp_path / "trial.py"
    script.write_text(_TRIAL_SCRIPT)
    runs = []
    for i in range(2):
        out = tmp_path / f"run{i}.npz"
        subprocess.run([sys.executable, str(script), str(out)], cwd=REPO, check=True)
        with np.load(out) as data:
            runs.append({k: data[k] for k in data.files})
    assert runs[0].keys() == runs[1].keys()
    for key in runs[0]:
        assert runs[0][key].tobytes() == runs[1][key].tobytes(), key


def test_cache_key_names_settings() -> None:
    with BulletBackend(BulletSettings(palm_mass_kg=0.4)) as a, BulletBackend() as b:
        assert a.cache_key() != b.cache_key()
        assert "palm_mass_kg=0.4" in a.cache_key()


@pytest.mark.slow
@pytest.mark.parametrize("alpha_m", [0.04 / 3.0, 0.01])
@pytest.mark.parametrize("damping", [0.0, 0.1])
def test_default_dt_is_stable_through_squeeze_and_lift(alpha_m: float, damping: float) -> None:
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 2000.0, damping, 0.5)
    with BulletBackend() as b:
        rest = b.reset(spec, discretize(spec, alpha_m=alpha_m))
        b.open_palms(rest.bbox_max_m[0, 0] - rest.bbox_min_m[0, 0])
        b.squeeze_force(6.0, RAMP_S)
        b.advance(0.3)
        b.lift_to(0.05, 0.3)
        s = b.advance(0.4)
    assert s.lowest_z_m[0] > 0.045
    np.testing.assert_allclose(s.palm_force_n[0], 6.0, rtol=0.05)
