"""Frames of the rig (envs/physics/render.py, envs/physics/bullet/camera.py) and trial videos
(envs/rig/video.py) on both backends."""

from __future__ import annotations

import contextlib
import dataclasses

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.bullet.backend import BulletBackend
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.physics.render import (
    DEFAULT_LIFT_HEADROOM_M,
    PIXEL_CLASSES,
    STRAIN_ANCHORS,
    SceneView,
    node_strain,
    pixel_classes,
    strain_colours,
)
from softgrasp.envs.rig.oracle import coulomb_force_n
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial
from softgrasp.envs.rig.video import FrameRecorder, write_video
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)
ALPHA_M = 0.02  # 27 nodes: quick on both backends
W, H = 320, 240
LIFT_M = TrialSettings().lift_height_m
FORCE_N = 2.0 * coulomb_force_n(CUBE.friction, mass_kg=CUBE.mass_kg)
BACKENDS = {"particles": ParticleBackend, "bullet": BulletBackend}


def _classes(frame: np.ndarray) -> dict[str, np.ndarray]:
    c = pixel_classes(frame)
    return {name: c == i for i, name in enumerate(PIXEL_CLASSES)}


def _object_between_palms(frame: np.ndarray) -> np.ndarray:
    """Object pixels in the columns between the two palms (the legend lies outside)."""
    k = _classes(frame)
    palm_cols = np.nonzero(k["palm"].any(axis=0))[0]
    gaps = np.nonzero(np.diff(palm_cols) > 1)[0]
    assert len(gaps) == 1, "two separate palms"
    left_inner, right_inner = palm_cols[gaps[0]], palm_cols[gaps[0] + 1]
    inside = np.zeros_like(k["object"])
    inside[:, left_inner + 1:right_inner] = k["object"][:, left_inner + 1:right_inner]
    return inside


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_frame_shows_ground_palms_and_the_object_and_its_lift(name: str) -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    with contextlib.closing(BACKENDS[name]()) as be:
        be.reset(CUBE, lat)
        view = SceneView.around(be.positions_m()[0], LIFT_M, W, H)
        rest = be.render_rgb(W, H, view)
        be.open_palms(float(np.ptp(be.positions_m()[0][:, 0])))
        be.squeeze_force(FORCE_N, 0.1)
        be.advance(0.25)
        be.lift_to(LIFT_M, 0.4)
        be.advance(0.5)
        lifted = be.render_rgb(W, H, view)
    for frame in (rest, lifted):
        assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
        k = _classes(frame)
        for cls in ("background", "ground", "palm"):
            assert k[cls].sum() > 0.02 * W * H, cls
        assert _object_between_palms(frame).sum() > 0.01 * W * H
        # The ground is the bottom band; the object stands above it.
        ground_rows = np.nonzero(k["ground"].mean(axis=1) > 0.5)[0]
        assert ground_rows.max() == H - 1
    # Lifted by h: the object's lowest pixel rose by h at the view's scale (within 25%;
    # Bullet's camera looks down a little, the soft cube sags in the palms).
    px_per_m = H / (view.z_max_m - view.z_min_m)
    low = [np.nonzero(_object_between_palms(f).any(axis=1))[0].max() for f in (rest, lifted)]
    assert (low[0] - low[1]) == pytest.approx(LIFT_M * px_per_m, rel=0.25)


def test_strain_map_and_node_strain_are_exact() -> None:
    np.testing.assert_array_equal(strain_colours(np.array([0.0, 0.1, 0.2, 0.9, -0.3]), 0.2),
                                  STRAIN_ANCHORS[[0, 1, 2, 2, 0]])
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    # Every spring shortened by 3%: every node's strain is 0.03.
    np.testing.assert_allclose(node_strain(lat, 0.97 * lat.points), 0.03, rtol=1e-12)
    np.testing.assert_allclose(node_strain(lat, lat.points), 0.0, atol=1e-15)
    assert DEFAULT_LIFT_HEADROOM_M == TrialSettings().lift_height_m


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_a_hard_squeeze_reddens_the_object(name: str) -> None:
    soft = dataclasses.replace(CUBE, spring_stiffness_n_per_m=150.0)
    lat = discretize(soft, alpha_m=ALPHA_M)
    greens = []
    with contextlib.closing(BACKENDS[name]()) as be:
        be.reset(soft, lat)
        view = SceneView.around(be.positions_m()[0], LIFT_M, W, H)
        for force in (0.0, 6.0):
            be.reset(soft, lat)
            if force:
                be.open_palms(float(np.ptp(be.positions_m()[0][:, 0])))
                be.squeeze_force(force, 0.1)
                be.advance(0.3)
            frame = be.render_rgb(W, H, view)
            greens.append(frame[_object_between_palms(frame)][:, 1].astype(float).mean())
    # The map runs from yellow (G 228) to red (G 20): squeezed, the object's green drops.
    assert greens[1] < greens[0] - 15.0


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_a_recorded_trial_steps_as_an_unrecorded_one(name: str) -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    with contextlib.closing(BACKENDS[name]()) as be:
        plain = grasp_trial(be, CUBE, FORCE_N, lattice=lat)[0]
        pos, dt_s = be.positions_m(), be.dt_s
        rec = FrameRecorder(be, LIFT_M, 80, 60, frames_per_sim_s=20.0)
        recorded = grasp_trial(rec, CUBE, FORCE_N, lattice=lat)[0]
        pos_recorded = be.positions_m()
    fields = ("outcome", "steady_force_n", "palm_travel_m", "lift_height_m", "max_strain",
              "sim_time_s", "held_strain")
    got = [getattr(recorded, f) for f in fields]
    want = [getattr(plain, f) for f in fields]
    if name == "bullet":  # Bullet steps one step at a time: bit for bit
        np.testing.assert_array_equal(pos_recorded, pos)
        assert got == want
    else:  # the kernel's clock t0 + i dt rounds differently in pieces (envs/rig/video.py)
        np.testing.assert_allclose(pos_recorded, pos, rtol=0, atol=1e-12)
        assert got[0] == want[0]
        np.testing.assert_allclose(got[1:], want[1:], rtol=1e-9, atol=1e-12)
    video = rec.video()
    # One frame at the reset, then one per whole frame interval of the trial's steps.
    assert video.shape[1:] == (60, 80, 3)
    interval = max(1, round(1.0 / (20.0 * dt_s)))
    assert len(video) == 1 + round(plain.sim_time_s / dt_s) // interval


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_env_records_the_trial_and_write_video_reads_back(tmp_path, suffix: str) -> None:
    import imageio.v3 as iio

    env = SqueezeLiftEnv(backend="particles", object_family=[CUBE], render_mode="rgb_array",
                         record_trial=True)
    env.reset(seed=0)
    *_, info = env.step(np.array([0.0], dtype=np.float32))
    frames = info["frames"]
    assert frames.ndim == 4 and frames.shape[1:] == (H, W, 3) and len(frames) > 30
    assert env.render().shape == (H, W, 3)
    env.close()
    out = write_video(tmp_path / f"grasp{suffix}", frames)
    back = iio.imread(out, index=None)
    if suffix == ".gif":  # lossless, but a frame equal to the one before is merged into it
        assert back.shape[1:] == frames.shape[1:] and len(back) <= len(frames)
        keep = np.r_[True, np.any(frames[1:] != frames[:-1], axis=(1, 2, 3))]
        np.testing.assert_array_equal(back, frames[keep])
    else:
        assert back.shape == frames.shape


def test_record_trial_needs_rgb_array() -> None:
    with pytest.raises(ValueError, match="record_trial"):
        SqueezeLiftEnv(backend="particles", record_trial=True)
    with pytest.raises(ValueError, match="suffix"):
        write_video("grasp.avi", np.zeros((1, 4, 4, 3), np.uint8))
