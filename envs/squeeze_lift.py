"""SoftGrasp/SqueezeLift-v2 (and v0, v1): squeeze a soft object between two flat palms and lift
it (v1 and v2 price the force relative to the object's own Coulomb force, see the Rewards
table; v2 ends its own episodes, see Episode End)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from softgrasp.envs.actions import action_to_command
from softgrasp.envs.model.families import family_friction, family_sampler
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.object_family import ObjectFamily
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.observation import observation_layout, probe_observation
from softgrasp.envs.physics import BACKENDS, GraspBackend, SimulationDiverged
from softgrasp.envs.physics.ragged import beside
from softgrasp.envs.physics.render import SceneView
from softgrasp.envs.reward import RewardWeights, grasp_reward
from softgrasp.envs.rig.damping_probe import measure_damping
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability, measure_friction
from softgrasp.envs.rig.setup import DEFAULT_BACKEND, RigSetup
from softgrasp.envs.rig.trial import CONTROL_MODES, TrialSettings, grasp_trial
from softgrasp.envs.rig.video import FrameRecorder
from softgrasp.envs.rig_backends import RigBackends
from softgrasp.envs.schedule import apply_schedule

# Finite observation bounds: far beyond any object the shipped families draw.
# Probes remembered per env (a few hundred bytes each): a training set fits many times over.
_PROBE_MEMO_SIZE = 10_000
_MAX_GRASPS_PER_EPISODE = 10**6


RESET_OPTIONS = ("object",)


class SqueezeLiftEnv(gym.Env):
    """
    ## Description
    One grasp per episode, the run-time phase II of *Recursive Learning for Deformable
    Object Manipulation*. ``reset`` draws a soft object, places it on the ground between two
    open flat palms and runs the probe a robot would: the scale gives the weight, the
    bounding box the dimensions, pressing with known forces the deformability D (fit
    f = D·x) and reaching known displacements at known rates the damping. ``step`` takes a
    grasp command, squeezes, lifts the object by h, holds it, and pays for a lift that holds
    with as little force as possible. The episode then ends.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``, mapped linearly to the physical command; finite values
    outside [-1, 1] are clipped.

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | squeeze command: force mode → [0, ``max_force_n``]; displacement mode → palm travel [0, ``max_travel_m``] | -1 | 1 | N or m |

    ## Observation Space
    ``Box(low, high, (n,), float32)`` with finite bounds, n = 7 + len(probe_forces_n)
    (+1 with ``observe_friction``, +2 with ``probe_curve_strain``); the default probe has 4
    forces, so n = 11.

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0 | weight from the scale, object at rest | 0 | 100 | N |
    | 1 | deformability D, least-squares slope of force over compression | 0 | 1e6 | N/m |
    | 2 | damping c, the force's slope over the closing speed at equal compression (0 when the fit is refused: ``info["probe"]["damping_fit_ok"]``) | 0 | 1e3 | N·s/m |
    | 3 | object extent along x (squeeze axis) | 0 | 1 | m |
    | 4 | object extent along y | 0 | 1 | m |
    | 5 | object extent along z (lift axis) | 0 | 1 | m |
    | 6 … 5+P | palm force sensed at each of the P probe forces | 0 | 100 | N |
    | 6+P | compression at the largest probe force | 0 | 0.1 | m |
    | 7+P | friction estimate from the slip probe (only with ``observe_friction``) | 0 | 2 | – |
    | next | D_s, the slope below the knee of the probe's two-slope fit (only with ``probe_curve_strain``; ``envs/model/generic/force_curve.py``) | 0 | 1e6 | N/m |
    | next | D_l, the slope above that knee (only with ``probe_curve_strain``) | 0 | 1e6 | N/m |

    ## Rewards
    | Term | When | Value |
    |------|------|-------|
    | ``reward_success`` | the lift holds | ``success_reward`` (default 1.0) |
    | ``reward_force`` | the lift holds | −``force_cost`` · steady force / F_ref (default cost 0.5; v1 and v2: 1.0) |
    | ``reward_failure`` | slipped, dropped, crushed or diverged | ``failure_penalty`` (default −1.0) |

    The terms are in ``info`` and sum to the reward. F_ref (``info["force_reference_n"]``)
    is ``max_force_n`` in v0 (``force_reference="max_force"``). In v1 and v2
    (``force_reference="coulomb"``) it is the object's own rigid Coulomb force
    W(1 + a/g) / (2 mu) from the observed weight W, the family's documented friction mu (the
    probed one with ``observe_friction``) and the lift's peak acceleration a.

    Why v1: in v0 a percent of excess costs in proportion to the object's weight (with
    ``force_cost`` 5 a success above 4 N paid less than a failure); in v1 it costs
    ``force_cost``/100 on every object, and for an agent that knows F* to ±2% the expected
    reward is largest about 4.8% above F* (docs/sb3.md).

    ## Starting State
    An object drawn from ``object_family`` with ``self.np_random`` (or ``options["object"]``),
    at rest on the ground, centred between the open palms, lift at 0. With
    ``sensor_noise`` > 0 every observation entry is multiplied by (1 + N(0, sensor_noise)),
    drawn from ``self.np_random``. The backends are deterministic, so the env remembers the
    noise-free probe of every object it has probed and reuses it when the object returns.

    ## Episode End
    With ``grasps_per_episode`` 1 (the default) ``terminated`` is True after the one grasp
    and the env returns ``truncated=False``. v2 is registered without a ``TimeLimit``, so
    that is what ``gym.make`` returns; v0 and v1 are registered with
    ``max_episode_steps=1``, whose wrapper also reports ``truncated=True`` on that step (SB3
    bootstraps only on a truncation without termination, so never here).

    With ``grasps_per_episode`` N > 1 (v2 only: v0's and v1's ``TimeLimit`` ends the episode
    after one step) each step grasps the current object, then draws and probes the next and
    returns its observation (its reset info in ``info["next"]``); the episode is truncated
    after the N-th grasp. Gymnasium's default NEXT_STEP autoreset then wastes 1 step in N + 1
    instead of every other step: a client that builds its own ``SyncVectorEnv`` (CleanRL)
    should use N = 16 or more. ``gym.make_vec`` of the id needs none (SAME_STEP).

    If the simulation diverges, or the trial runs past ``trial_settings.time_budget_s`` of
    wall time, the outcome is "diverged" (a failure: it pays ``failure_penalty``) and
    ``info["error"]`` holds the message.

    ## Info (after ``step``)
    | Key | Meaning |
    |-----|---------|
    | ``outcome`` | "success", "slipped", "dropped", "crushed" (strain above the limit while held) or "diverged" (see ``envs/rig/trial.py``) |
    | ``command`` | the command applied, N (force mode) or m (displacement mode) |
    | ``steady_force_n`` | mean palm force before lifting, N |
    | ``palm_travel_m`` | each palm's travel from touch, m |
    | ``lift_height_m`` | how far the object rose, m |
    | ``max_strain`` | largest squeeze strain of the object at any reading |
    | ``held_strain`` | largest squeeze strain while the object was held (what "crushed" judges) |
    | ``permanent_strain`` | an object that yields: its largest permanent spring strain (after the release, if released); else None |
    | ``error`` | the divergence message when the outcome is "diverged", else None |
    | ``reward_success`` | reward term, see Rewards |
    | ``reward_force`` | reward term, see Rewards |
    | ``reward_failure`` | reward term, see Rewards |
    | ``force_reference_n`` | F_ref of the force term, N (see Rewards) |
    | ``object`` | the true ``ObjectSpec`` as a dict — for analysis only, never observed |

    A step that released a yielding object (``TrialSettings.release_settle_s``) also has
    ``residual_strain``, the squeeze strain it keeps, which "crushed" judges.

    ``reset`` returns ``info`` with ``object`` and ``probe``: D's fit (R², points,
    ``deformability_fit_ok`` with ``deformability_reason``, lifted or not, attempts; a refused
    fit still observes its best attempt's D, flagged here) and the damping fit
    (``damping_fit_ok``, ``damping_reason``, R², standard error, speeds).

    ## Arguments
    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``backend`` | str | "bullet" | "bullet" (PyBullet soft body) or "particles" (the paper's particle system) |
    | ``control_mode`` | str | "force" | "force" or "displacement" |
    | ``object_family`` | str, path, ObjectFamily or list of ObjectSpec | "train_paper" | a YAML name in ``configs/objects/``, a path, a family or specs to draw from; the default is the paper-mode family every version has drawn, "train" its material twin (docs/materials.md) |
    | ``max_force_n`` | float | 10.0 | force at action +1, N |
    | ``max_travel_m`` | float | 0.006 | palm travel at action +1 (displacement mode), m |
    | ``success_reward`` | float | 1.0 | paid when the lift holds, in [0, 1000] |
    | ``force_cost`` | float | 0.5 | weight of the force term, in [0, 1000] (v1 and v2 register 1.0) |
    | ``failure_penalty`` | float | -1.0 | paid on slip, drop, crush or divergence, in [-1000, 0] |
    | ``force_reference`` | str | "max_force" | the force term's F_ref: "max_force" (v0) or "coulomb" (v1, v2) |
    | ``probe_forces_n`` | tuple of float | (0.5, 0.6, 0.7, 0.8) | the deformability probe's force ladder, N: its shape and length (the forces are scaled to each object's weight and first estimate) |
    | ``sensor_noise`` | float | 0.0 | relative std of Gaussian observation noise |
    | ``observe_friction`` | bool | False | add the slip probe's friction estimate |
    | ``probe_curve_strain`` | float | 0.0 | above 0 (at most 0.3), the probe presses on towards this share of the width and adds its two slopes (``ProbeSettings.curve_strain``) |
    | ``render_mode`` | str or None | None | "rgb_array" or "human" (PyBullet GUI) |
    | ``record_trial`` | bool | False | with "rgb_array": ``step`` returns the trial's frames as ``info["frames"]``, (T, H, W, 3) uint8 (``envs/rig/video.py``; ``write_video`` makes an mp4 or gif) |
    | ``backend_kwargs`` | dict or None | None | passed to the backend's constructor |
    | ``trial_settings`` | TrialSettings or None | None | lift height, timing and tolerances of the grasp trial |
    | ``grasps_per_episode`` | int | 1 | grasps in one episode, each on a new object probed at the previous step's end (see Episode End) |
    | ``parallel_probes`` | bool | False | particles only: the damping probe runs on a second backend beside the deformability probe, on another core (the same observation, bit for bit; pays where a core is free) |
    | ``schedule`` | str | "exact" | particles only for "fast": the step and the probes' holds (``envs/schedule.py``); "exact" is every version's schedule, "fast" takes fewer steps within the accuracy budget |

    Each is readable afterwards as an attribute of the same name; ``observation_names``
    names the observation's entries in order.

    ## Version History
    * v0: initial version.
    * v0, revised (reward and observation unchanged): "diverged" is an outcome of its own
      (it was counted as "crushed"), and "crushed" needs the strain limit exceeded while
      the object is held (a drop that let the palms close on it was "crushed"); info gains
      ``held_strain`` and always carries ``error``.
    * v0, revised (reward, observation and outcomes unchanged): ``render`` frames a fixed
      window (ground, both palms, the whole object, the lift's headroom), the object
      coloured by strain; ``record_trial`` returns the trial's frames in ``info``.
    * v1: the force cost is relative to the object's Coulomb force
      (``force_reference="coulomb"``, ``force_cost`` 1.0); observation, action and episode
      unchanged; info gains ``force_reference_n``.
    * v2: v1's reward and observation; registered without ``TimeLimit``: the env ends its
      own episodes (``truncated`` is no longer True beside ``terminated``), and
      ``grasps_per_episode`` runs N grasps in one episode. ``SoftGrasp/SqueezeLiftParticles-v2``
      is v2 on the particle backend.

    * v2, option (the defaults unchanged): ``probe_curve_strain`` adds the probe's two
      slopes to the observation and its curve to ``info["probe"]``.
    * v2, option (the defaults unchanged): ``TrialSettings.release_settle_s`` releases an
      object that yields after the hold and judges the strain it keeps; the info of such
      a step gains ``residual_strain``.

    Earlier versions were revised in place before this table followed Gymnasium's rule
    (the two "v0, revised" lines above changed outcomes and info without a new id); from v2
    on, every change to reward, outcomes, observation or info is a new version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(
        self,
        backend: str = DEFAULT_BACKEND,
        control_mode: str = "force",
        object_family: str | ObjectFamily | Sequence[ObjectSpec] = "train_paper",
        max_force_n: float = 10.0,
        max_travel_m: float = 0.006,
        success_reward: float = 1.0,
        force_cost: float = 0.5,
        failure_penalty: float = -1.0,
        force_reference: str = "max_force",
        probe_forces_n: Sequence[float] = ProbeSettings().forces_n,
        sensor_noise: float = 0.0,
        observe_friction: bool = False,
        probe_curve_strain: float = 0.0,
        render_mode: str | None = None,
        backend_kwargs: dict[str, Any] | None = None,
        trial_settings: TrialSettings | None = None,
        record_trial: bool = False,
        parallel_probes: bool = False,
        grasps_per_episode: int = 1,
        schedule: str = "exact",
    ) -> None:
        self._init_kwargs = dict(locals())
        self._init_kwargs.pop("self")
        self._init_kwargs.pop("__class__", None)
        if backend not in BACKENDS:
            raise ValueError(f"backend={backend!r} is unknown; allowed: {BACKENDS}")
        if control_mode not in CONTROL_MODES:
            raise ValueError(f"control_mode={control_mode!r} is unknown; allowed: {CONTROL_MODES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r} is unknown; allowed: {self.metadata['render_modes']}"
            )
        if record_trial and render_mode != "rgb_array":
            raise ValueError("record_trial=True renders the trial's frames: it needs"
                             f" render_mode='rgb_array', not {render_mode!r}")
        if render_mode == "human" and backend != "bullet":
            raise ValueError("render_mode='human' opens PyBullet's GUI: use backend='bullet'")
        if parallel_probes and backend != "particles":
            raise ValueError("parallel_probes=True runs the damping probe on a second backend"
                             f" in a thread: it needs backend='particles', not {backend!r}")
        for name, value in (("max_force_n", max_force_n), ("max_travel_m", max_travel_m)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} must be positive and finite")
        if isinstance(grasps_per_episode, bool) or not isinstance(grasps_per_episode, int) or (
                not 1 <= grasps_per_episode <= _MAX_GRASPS_PER_EPISODE):
            raise ValueError(f"grasps_per_episode={grasps_per_episode!r} must be an integer in"
                             f" [1, {_MAX_GRASPS_PER_EPISODE}]")
        if not (math.isfinite(sensor_noise) and 0 <= sensor_noise < 1):
            raise ValueError(f"sensor_noise={sensor_noise!r} is outside the range [0, 1)")
        self.backend = backend
        self.control_mode = control_mode
        self.object_family = object_family
        self.max_force_n = float(max_force_n)
        self.max_travel_m = float(max_travel_m)
        self.success_reward = float(success_reward)
        self.force_cost = float(force_cost)
        self.failure_penalty = float(failure_penalty)
        self.force_reference = str(force_reference)
        self.probe_forces_n = tuple(float(f) for f in probe_forces_n)
        self.sensor_noise = float(sensor_noise)
        self.observe_friction = bool(observe_friction)
        self.probe_curve_strain = float(probe_curve_strain)
        self.render_mode = render_mode
        self.record_trial = bool(record_trial)
        self.parallel_probes = bool(parallel_probes)
        self.grasps_per_episode = grasps_per_episode
        self.backend_kwargs = dict(backend_kwargs or {})
        self.trial_settings = trial_settings or TrialSettings()
        self.schedule = schedule
        rig = apply_schedule(schedule, self.backend, self.backend_kwargs, ProbeSettings(
            forces_n=self.probe_forces_n, curve_strain=self.probe_curve_strain))
        self._probe, self.damping_settings = rig.probe, rig.damping
        self.rig_setup = RigSetup(self.backend, rig.backend_kwargs, self.trial_settings,
                                  self._probe, rig.probe_backend_kwargs)
        self._sampler = family_sampler(object_family)
        self.observation_names, high = observation_layout(
            len(self.probe_forces_n), self.observe_friction, self.probe_curve_strain > 0.0)
        coulomb = self.force_reference == "coulomb"
        self.reward_weights = RewardWeights(
            self.success_reward, self.force_cost, self.failure_penalty, self.max_force_n,
            self.force_reference, family_friction(object_family) if coulomb else 1.0,
            self.trial_settings.lift_peak_accel_m_s2(),
            self.observation_names.index("friction") if self.observe_friction else None)
        self.observation_space = spaces.Box(0.0, np.array(high, dtype=np.float32),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._rigs = RigBackends(self.rig_setup, self.parallel_probes,
                                 **({"gui": True} if render_mode == "human" else {}))
        self._probe_memo: dict[str, tuple[np.ndarray, dict[str, Any]]] = {}
        self._spec: ObjectSpec | None = None
        self._ready = False
        self._grasps = 0

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"reset options {unknown} are unknown; allowed: {RESET_OPTIONS}")
        spec = options.get("object")
        if spec is not None and not isinstance(spec, ObjectSpec):
            raise ValueError(f"options['object'] must be an ObjectSpec, got {type(spec).__name__}")
        self._grasps = 0
        return self._draw_and_probe(spec)

    def _draw_and_probe(self, spec: ObjectSpec | None) -> tuple[np.ndarray, dict[str, Any]]:
        """Place ``spec`` (or one drawn from ``self.np_random``) between the palms and probe
        it: the observation and the reset info."""
        if spec is None:
            spec = self._sampler(self.np_random)
        self._spec = spec
        obs_arr, probe_info = self._run_probe(spec)
        if self.sensor_noise > 0:
            obs_arr = obs_arr * (1.0 + self.np_random.normal(0.0, self.sensor_noise, obs_arr.shape))
        if not np.all(np.isfinite(obs_arr)):
            raise RuntimeError(f"the probe of {spec} gave a non-finite observation {obs_arr}")
        self._obs = np.clip(obs_arr, self.observation_space.low,
                            self.observation_space.high).astype(np.float32)
        self._ready = True
        return self._obs.copy(), {"object": spec.to_dict(), "probe": dict(probe_info)}

    def _run_probe(self, spec: ObjectSpec) -> tuple[np.ndarray, dict[str, Any]]:
        """The noise-free probe of ``spec``; memoized, as the backends are deterministic
        (same spec, same probe), so training on a fixed set of objects probes each once."""
        key = spec.content_hash()
        if key in self._probe_memo:
            obs, info = self._probe_memo[key]
            return obs.copy(), info
        rig = self._rigs.probe()
        try:
            spare = self._rigs.spare()
            if spare is None:
                lattice = self._rigs.lattice_of(spec)
                (probe,) = measure_deformability(rig, spec, self._probe, lattice)
                (damping,) = measure_damping(rig, spec, self._probe, lattice,
                                             damping=self.damping_settings)
            else:
                probe, damping = self._probes_in_parallel(rig, spare, spec)
            friction = measure_friction(rig, spec)[0] if self.observe_friction else None
        except SimulationDiverged as exc:
            raise RuntimeError(f"the probe of {spec} diverged: {exc}") from exc
        obs_arr, info = probe_observation(probe, damping, friction,
                                          self.probe_curve_strain > 0.0)
        if len(self._probe_memo) < _PROBE_MEMO_SIZE:
            self._probe_memo[key] = (obs_arr.copy(), info)
        return obs_arr, info

    def step(self, action):
        if not self._ready:
            raise RuntimeError("step() was called before reset() (or after the episode ended):"
                               " call env.reset() first")
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            raise ValueError(f"action={action!r} must be a numeric array of shape (1,) in"
                             f" [-1, 1], not {raw.dtype.kind!r}-typed {type(action).__name__}")
        a = raw.astype(np.float64)
        if a.shape != (1,):
            a = a.reshape(-1) if a.size == 1 else a
            if a.shape != (1,):
                raise ValueError(f"action must have shape (1,), got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action={action!r} is not finite")
        command = float(action_to_command(float(a[0]), self.command_max))
        rig = self._backend()
        recorder = FrameRecorder(rig, self.trial_settings.lift_height_m) if (
            self.record_trial) else None
        (res,) = grasp_trial(recorder or rig, self._spec, command, self.control_mode,
                             self.trial_settings, self._rigs.lattice_of(self._spec))
        outcome, steady = res.outcome, res.steady_force_n
        info: dict[str, Any] = {
            "palm_travel_m": res.palm_travel_m, "lift_height_m": res.lift_height_m,
            "max_strain": res.max_strain, "held_strain": res.held_strain,
            "permanent_strain": res.permanent_strain, "error": res.error}
        if res.residual_strain is not None:  # a released trial's only: the defaults unchanged
            info["residual_strain"] = res.residual_strain
        reward, terms = grasp_reward(outcome, steady, self.reward_weights, self._obs)
        info.update(outcome=outcome, command=command, steady_force_n=steady,
                    force_reference_n=self.reward_weights.reference_n(self._obs),
                    object=self._spec.to_dict(), **terms)
        if recorder is not None:
            info["frames"] = recorder.video()
        self._grasps += 1
        if self._grasps < self.grasps_per_episode:  # the next object, probed now
            obs, info["next"] = self._draw_and_probe(None)
            return obs, reward, False, False, info
        self._ready = False
        last = self.grasps_per_episode > 1  # a run of grasps ends by its length
        return self._obs.copy(), reward, not last, last, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        rig = self._backend()
        if self._spec is None:
            raise RuntimeError("render() needs an object: call env.reset() first")
        # The window of a trial's frames: around the rest shape, with the lift's headroom.
        view = SceneView.around(discretize(self._spec).points, self.trial_settings.lift_height_m)
        return rig.render_rgb(view=view)

    @property
    def command_max(self) -> float:
        """The command at action +1: ``max_force_n`` (N) or ``max_travel_m`` (m)."""
        return self.max_force_n if self.control_mode == "force" else self.max_travel_m

    def close(self) -> None:
        self._rigs.close()

    # -- helpers ----------------------------------------------------------------------------
    def _probes_in_parallel(self, rig: GraspBackend, spare: GraspBackend,
                            spec: ObjectSpec) -> tuple[Any, Any]:
        """Both probes at once, each from its own reset on its own backend: each starts from
        the same rest state (the probes are deterministic), so each gives what it gives
        after the other on one backend."""
        lattice = self._rigs.lattice_of(spec)  # one lattice for both backends
        (probe,), (damping,) = beside(
            lambda: measure_deformability(rig, spec, self._probe, lattice),
            lambda: measure_damping(spare, spec, self._probe, lattice,
                                    damping=self.damping_settings))
        return probe, damping

    def _backend(self) -> GraspBackend:
        """The trials' backend (the renderer's too)."""
        return self._rigs.trial()

    def __getstate__(self) -> dict[str, Any]:
        # The physics client cannot be pickled; rebuild it on first use after loading.
        return {"kwargs": self._init_kwargs, "rng": self.np_random.bit_generator.state
                if self._np_random is not None else None,
                "spec": self._spec, "obs": getattr(self, "_obs", None), "ready": self._ready,
                "grasps": self._grasps}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])
        if state["rng"] is not None:
            self.np_random = np.random.Generator(np.random.PCG64())
            self.np_random.bit_generator.state = state["rng"]
        self._spec, self._ready = state["spec"], state["ready"]
        self._grasps = state.get("grasps", 0)
        if state["obs"] is not None:
            self._obs = state["obs"]
