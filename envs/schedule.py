"""Numerical schedules of the rig: how many steps the probes and the grasp take.

A schedule changes how the rig gets its numbers, never what they mean: the step, when a
hold has settled, how long the damping probe runs. Two are defined:

* ``"exact"``: the paper's step T0/10 (or the stability bound, the smaller), ladder holds
  and settles of a fixed time, the damping probe's speeds as a palindrome. Every version of
  the env by default, and the paper-mode tracks, bit for bit.
* ``"fast"``: the integrator's stability bound, holds and settles that end when steady, each
  damping speed once (:data:`LEVERS`). The material tracks.

``"fast"`` answers to the accuracy budget (``softgrasp.envs.accuracy_budget``,
docs/fast_schedule.md): against ``"exact"`` at a quarter of its step, F* and D within 1%, the
damping within 5% and the same outcome on at least 99% of trials, over a golden set of
objects from every family. It is defined for the particle backend only (Bullet's step is
its own solver's, ``softgrasp.envs.physics.bullet``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from softgrasp.envs.rig.damping_probe import DampingProbeSettings
from softgrasp.envs.rig.probes import ProbeSettings
from softgrasp.envs.util.validation import check_choice

SCHEDULES = ("exact", "fast")

LEVERS: dict[str, dict[str, dict[str, Any]]] = {
    "step": {
        "trial_particles": {"step_rule": "stability", "step_ratio": 0.7},
        "probe_particles": {"step_rule": "stability", "max_step_s": 0.0003},
    },
    "steady_ends": {
        "trial_particles": {"settle_speed_m_s": 0.001},
        "probe_particles": {"settle_speed_m_s": 0.001},
        "probe": {"steady_tolerance": 0.002, "steady_interval_s": 0.02, "min_steady_s": 0.04},
    },
    "damping_runs": {"damping": {"palindrome": False}},
}
"""What the fast schedule changes, by lever (chosen on the golden set,
docs/fast_schedule.md). **step**: trials at the integrator's bound at r = 0.7 (F* converges
in dt only to first order: r = 0.85 put a train-family sphere 1.15% off), probes at r = 1.8
(D and c settle to the same values) with the step at most 0.3 ms (within the paper mode's
0.23-0.43 ms on train_paper draws: at 0.4 ms a small household item's damping fit had too
few samples); never a shorter step than the exact schedule's. **steady_ends**: the reset's
settle ends once every particle is slower than 1 mm/s, each ladder hold once x and force
move less than 0.2% per 20 ms. **damping_runs**: the speeds once each, not as a palindrome."""


def fast_settings(levers: tuple[str, ...] | None = None) -> dict[str, dict[str, Any]]:
    """The fast schedule's overrides of ``levers`` (None: all of :data:`LEVERS`), by the
    settings they replace."""
    out: dict[str, dict[str, Any]] = {
        "trial_particles": {}, "probe_particles": {}, "probe": {}, "damping": {}}
    for lever in LEVERS if levers is None else levers:
        check_choice("lever", lever, tuple(LEVERS))
        for part, values in LEVERS[lever].items():
            out[part].update(values)
    return out


@dataclass(frozen=True)
class RigSchedule:
    """The settings one schedule gives the particle backend and the two probes."""

    backend_kwargs: dict[str, Any]
    probe: ProbeSettings
    damping: DampingProbeSettings
    probe_backend_kwargs: dict[str, Any] | None = None


def apply_schedule(name: str, backend: str, backend_kwargs: dict[str, Any],
                   probe: ProbeSettings, damping: DampingProbeSettings | None = None,
                   levers: tuple[str, ...] | None = None) -> RigSchedule:
    """``backend_kwargs``, ``probe`` and ``damping`` under schedule ``name``: unchanged for
    "exact"; for "fast", the fields of :data:`LEVERS` (or of ``levers`` alone) replaced (a
    ``ParticleSettings`` passed in ``backend_kwargs["settings"]`` keeps its other fields)."""
    check_choice("schedule", name, SCHEDULES)
    damping = damping or DampingProbeSettings()
    if name == "exact":
        return RigSchedule(dict(backend_kwargs), probe, damping)
    if backend != "particles":
        raise ValueError(f"schedule={name!r} is checked against the accuracy budget on the"
                         f" particle backend only: use backend='particles' (not {backend!r})"
                         " or schedule='exact'")
    from softgrasp.envs.physics.particles.settings import ParticleSettings

    fast = fast_settings(levers)
    settings = backend_kwargs.get("settings") or ParticleSettings()
    trial = {**backend_kwargs, "settings": replace(settings, **fast["trial_particles"])}
    probes = {**backend_kwargs, "settings": replace(settings, **fast["probe_particles"])}
    return RigSchedule(trial, replace(probe, **fast["probe"]),
                       replace(damping, **fast["damping"]), probes)
