"""A video of one grasp trial: frames taken while the trial runs, written as mp4 or gif.

One call, from Python or the shell::

    from softgrasp.envs.rig.video import record_grasp
    record_grasp("grasp.mp4", backend="bullet")          # a 4 cm cube, twice its Coulomb force

    python -m softgrasp.envs.rig.video --backend particles --force 1.5 --out grasp.gif

or, in the env, ``SqueezeLiftEnv(render_mode="rgb_array", record_trial=True)``: ``step``
returns the trial's frames as ``info["frames"]`` ((T, H, W, 3) uint8), and
:func:`write_video` writes them.

:class:`FrameRecorder` wraps a backend: its ``advance`` runs the same whole steps in
pieces of one frame interval of simulated time and renders after each. On Bullet, which
steps one step at a time, a recorded trial is the unrecorded one bit for bit. The particle
kernel's clock is t0 + i dt from the start of each call, which rounds differently in
pieces: its states agree to rounding (about 1e-16 m), and the outcome is the same. Frames come
``FRAMES_PER_SIM_S`` per simulated second, from the reset's settled state to the end of
the trial; a trial that ends early (``envs/rig/trial.py``, 'Early exit') ends its video there.
Played at ``PLAYBACK_FPS``, one second of simulation lasts two seconds of video.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GraspBackend, Sensors, step_count
from softgrasp.envs.physics.render import SceneView
from softgrasp.envs.rig.trial import GraspOutcome, TrialSettings, grasp_trial

FRAMES_PER_SIM_S = 60.0
PLAYBACK_FPS = 30
VIDEO_SUFFIXES = (".mp4", ".gif")


class FrameRecorder:
    """A ``GraspBackend`` that renders a frame every ``1 / frames_per_sim_s`` simulated s.

    Everything but ``reset`` and ``advance`` is the wrapped backend's. ``view`` is fixed
    at each reset (:meth:`SceneView.around` the rest shape, with ``lift_height_m`` of
    headroom), so the frames of one trial share one window."""

    def __init__(self, backend: GraspBackend, lift_height_m: float = TrialSettings().lift_height_m,
                 width: int = 320, height: int = 240,
                 frames_per_sim_s: float = FRAMES_PER_SIM_S) -> None:
        if not frames_per_sim_s > 0:
            raise ValueError(f"frames_per_sim_s={frames_per_sim_s!r} must be > 0")
        self.backend = backend
        self.lift_height_m = float(lift_height_m)
        self.width, self.height = int(width), int(height)
        self.frames_per_sim_s = float(frames_per_sim_s)
        self.frames: list[np.ndarray] = []
        self.view: SceneView | None = None
        self._next_frame_step = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.backend, name)

    def reset(self, spec: ObjectSpec, lattice: Lattice | None = None) -> Sensors:
        rest = self.backend.reset(spec, lattice)
        pts = self.backend.positions_m()[0]
        self.view = SceneView.around(pts, self.lift_height_m, self.width, self.height)
        self.frames = []
        self._next_frame_step = round(self.backend.time_s / self.backend.dt_s)
        self._snap()
        return rest

    def _interval_steps(self) -> int:
        return max(1, round(1.0 / (self.frames_per_sim_s * self.backend.dt_s)))

    def _snap(self) -> None:
        self.frames.append(self.backend.render_rgb(self.width, self.height, self.view))
        self._next_frame_step += self._interval_steps()

    def advance(self, duration_s: float) -> Sensors:
        b = self.backend
        dt = b.dt_s
        left = step_count(duration_s, dt)
        if left == 0:
            return b.advance(0.0)
        now = round(b.time_s / dt)
        sensors = None
        while left > 0:
            n = min(left, max(self._next_frame_step - now, 1))
            # n whole steps: step_count(n dt, dt) is n (base.STEP_ROUNDING).
            sensors = b.advance(n * dt)
            now, left = now + n, left - n
            if now >= self._next_frame_step:
                self._snap()
        assert sensors is not None
        return sensors

    def video(self) -> np.ndarray:
        """(T, H, W, 3) uint8: the frames since the last reset."""
        return np.stack(self.frames)


def write_video(path: str | Path, frames: Sequence[np.ndarray] | np.ndarray,
                fps: int = PLAYBACK_FPS) -> Path:
    """Write ``frames`` ((T, H, W, 3) uint8) as an mp4 (ffmpeg, from imageio-ffmpeg) or a
    gif, by ``path``'s suffix; returns the path. A gif merges a frame equal to the one
    before it into that one (Pillow), so it may hold fewer frames; it plays as long."""
    import imageio.v3 as iio  # late: only videos need it

    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"path={str(path)!r}: the suffix must be one of {VIDEO_SUFFIXES}")
    arr = np.asarray(frames, dtype=np.uint8)
    if arr.ndim != 4 or arr.shape[-1] != 3 or len(arr) == 0:
        raise ValueError(f"frames have shape {arr.shape}; expected (T, H, W, 3), T >= 1")
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        iio.imwrite(out, arr, duration=1000.0 / fps, loop=0)
    else:
        # Even sides: the yuv420p encoding that players expect halves the chroma planes.
        h, w = arr.shape[1] - arr.shape[1] % 2, arr.shape[2] - arr.shape[2] % 2
        iio.imwrite(out, arr[:, :h, :w], plugin="FFMPEG", fps=fps, codec="libx264",
                    macro_block_size=1)
    return out


DEMO_OBJECT = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)
"""The benchmarks' 4 cm, 0.1 kg cube (k = 500 N/m)."""
# Twice the rigid Coulomb force: a success with margin.
DEMO_FORCE_FACTOR = 2.0


def record_grasp(path: str | Path, backend: str = "particles", spec: ObjectSpec | None = None,
                 force_n: float | None = None, control_mode: str = "force",
                 trial: TrialSettings | None = None, width: int = 320, height: int = 240,
                 backend_kwargs: dict[str, Any] | None = None) -> GraspOutcome:
    """Run one grasp trial of ``spec`` (default :data:`DEMO_OBJECT`) with ``force_n`` (N,
    or m of travel in displacement mode; default twice the Coulomb force) on ``backend``
    ("particles" or "bullet"), write its video to ``path`` (.mp4 or .gif) and return the
    trial's outcome."""
    from softgrasp.envs.physics import make_backend
    from softgrasp.envs.rig.oracle import coulomb_force_n

    spec = spec or DEMO_OBJECT
    trial = trial or TrialSettings()
    if force_n is None:
        force_n = DEMO_FORCE_FACTOR * coulomb_force_n(spec.friction, mass_kg=spec.mass_kg)
    rig = make_backend(backend, **(backend_kwargs or {}))
    try:
        rec = FrameRecorder(rig, trial.lift_height_m, width, height)
        (outcome,) = grasp_trial(rec, spec, force_n, control_mode, trial)
        write_video(path, rec.video())
    finally:
        rig.close()
    return outcome


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Record one grasp trial as a video.")
    parser.add_argument("--backend", default="particles", choices=("particles", "bullet"))
    parser.add_argument("--force", type=float, default=None,
                        help="squeeze force, N (default: twice the Coulomb force)")
    parser.add_argument("--out", type=Path, default=Path("grasp.mp4"), help=".mp4 or .gif")
    args = parser.parse_args(argv)
    res = record_grasp(args.out, args.backend, force_n=args.force)
    print(f"{args.out}: {res.outcome} at {res.command:.3g} N, lifted {res.lift_height_m:.4f} m")


if __name__ == "__main__":
    main()
