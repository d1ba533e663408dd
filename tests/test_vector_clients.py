"""Every registered id under Gymnasium's own vector envs, as another agent's code meets it:
SyncVectorEnv and AsyncVectorEnv, NEXT_STEP and SAME_STEP autoreset, 2 and 3 envs, at least
3 episodes each. Nothing may raise, and every info key keeps one type on every step and reset
(Gymnasium stacks info per key: a key that is a dict on one step and None on another crashes
it, and one that is an int before it is a float is truncated)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

import softgrasp.envs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.grip_schedule import GripSchedule
from softgrasp.envs.rig.trial import TrialSettings

OBJECTS = [
    ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.05, friction=0.6),
    ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.15, 1200.0, 0.05, friction=0.6),
]
QUICK = TrialSettings(squeeze_settle_s=0.05, lift_duration_s=0.1, hold_s=0.05, samples=2)
SHORT = GripSchedule(squeeze_s=0.06, lift_s=0.14, carry_s=0.2, hold_s=0.1, vertical_move_s=0.06,
                     lateral_period_s=0.12, jerk_s=0.04, pour_s=0.04)
FAST = {"object_family": OBJECTS, "probe_forces_n": (0.5, 1.0, 1.5)}
SQUEEZE_FAST = {**FAST, "trial_settings": QUICK}
GRIP_FAST = {**FAST, "schedule": SHORT}
# Every id, with settings that keep a particle run short; the PyBullet ids run on particles
# here (what is checked is the API, which the backends share) and on PyBullet in the slow
# test below.
IDS = {
    softgrasp.envs.ENV_ID: SQUEEZE_FAST, softgrasp.envs.ENV_ID_V1: SQUEEZE_FAST,
    softgrasp.envs.ENV_ID_V2: SQUEEZE_FAST, softgrasp.envs.PARTICLES_ID: SQUEEZE_FAST,
    softgrasp.envs.GRIP_ENV_ID: GRIP_FAST, softgrasp.envs.GRIP_PARTICLES_ID: GRIP_FAST,
}
MODES = [(cls, mode, n) for cls in (SyncVectorEnv, AsyncVectorEnv)
         for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP) for n in (2, 3)]


def kind(value: object) -> str:
    """How Gymnasium's vector env stacks a value: a dict recursively, bools, ints and floats
    in arrays of their own dtype, anything else (str, None, lists) in an object array."""
    if isinstance(value, dict):
        return "dict"
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    if isinstance(value, np.ndarray):
        return f"array[{value.dtype.kind}]"
    return "object"


class InfoTypes(gym.Wrapper):
    """Records the kind of every info key path the env returns (reset and step)."""

    def __init__(self, env: gym.Env, seen: dict[str, set[str]]) -> None:
        super().__init__(env)
        self.seen = seen

    def _record(self, info: dict, prefix: str = "") -> None:
        for key, value in info.items():
            path = f"{prefix}{key}"
            self.seen.setdefault(path, set()).add(kind(value))
            if isinstance(value, dict):
                self._record(value, path + ".")

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._record(info)
        return obs, info

    def step(self, action):
        out = self.env.step(action)
        self._record(out[-1])
        return out


def run_vector(env_id: str, kwargs: dict, cls: type, mode: AutoresetMode, n: int,
               episodes: int = 3, backend: str = "particles") -> dict[str, set[str]]:
    seen: dict[str, set[str]] = {}

    def make() -> gym.Env:
        return InfoTypes(gym.make(env_id, **{"backend": backend, **kwargs}), seen)

    vec = cls([make] * n, autoreset_mode=mode)
    vec.action_space.seed(0)
    finished = np.zeros(n, dtype=int)
    try:
        vec.reset(seed=0)
        for _ in range(10_000):
            _, _, terminated, truncated, _ = vec.step(vec.action_space.sample())
            finished += terminated | truncated
            if finished.min() >= episodes:
                break
        assert finished.min() >= episodes
    finally:
        vec.close()
    return seen


def assert_one_type_per_key(seen: dict[str, set[str]]) -> None:
    assert seen, "no info was recorded"
    changing = {path: kinds for path, kinds in seen.items() if len(kinds) > 1}
    assert not changing, changing


@pytest.mark.parametrize("env_id", list(IDS))
def test_every_id_runs_in_gymnasiums_vector_envs_with_one_type_per_info_key(env_id):
    for cls, mode, n in MODES:
        seen = run_vector(env_id, IDS[env_id], cls, mode, n)
        if cls is SyncVectorEnv:  # the recorder lives in this process only when in sync
            assert_one_type_per_key(seen)


def _300_random_steps(env_id: str, **kwargs) -> None:
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync", **kwargs)
    vec.action_space.seed(0)
    vec.reset(seed=0)
    for _ in range(300):
        vec.step(vec.action_space.sample())
    vec.close()


def test_gripforce_make_vec_sync_runs_300_random_steps():
    _300_random_steps(softgrasp.envs.GRIP_PARTICLES_ID)


@pytest.mark.slow
def test_gripforce_v0_on_pybullet_make_vec_sync_runs_300_random_steps():
    _300_random_steps(softgrasp.envs.GRIP_ENV_ID)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [softgrasp.envs.ENV_ID_V2, softgrasp.envs.GRIP_ENV_ID])
def test_the_pybullet_ids_keep_one_type_per_info_key(env_id):
    seen = run_vector(env_id, IDS[env_id], SyncVectorEnv, AutoresetMode.NEXT_STEP, 2,
                      backend="bullet")
    assert_one_type_per_key(seen)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("grasps", [1, 4])
def test_grasps_per_episode_wastes_one_step_in_n_plus_one_under_next_step(mode, grasps):
    kwargs = {**SQUEEZE_FAST, "grasps_per_episode": grasps}
    vec = SyncVectorEnv([lambda: gym.make(softgrasp.envs.PARTICLES_ID, **kwargs)] * 2,
                        autoreset_mode=mode)
    vec.action_space.seed(1)
    vec.reset(seed=1)
    steps = 3 * (grasps + 1)  # three whole episodes under NEXT_STEP
    with_outcome = ends = 0
    for _ in range(steps):
        _, _, terminated, truncated, info = vec.step(vec.action_space.sample())
        # SAME_STEP returns the finished episode's last info as final_info, beside the reset's
        done_info = info.get("final_info", {})
        has = np.zeros(2, dtype=bool)
        for part in (info, done_info):
            has |= part.get("_outcome", np.zeros(2, dtype=bool))
        with_outcome += int(has.sum())
        ends += int((terminated | truncated).sum())
        if grasps > 1:  # a run of grasps ends by truncation, never by termination
            assert not terminated.any()
    vec.close()
    share = with_outcome / (2 * steps)
    assert share == (grasps / (grasps + 1) if mode == AutoresetMode.NEXT_STEP else 1.0)
    assert ends == 2 * (steps // (grasps + 1 if mode == AutoresetMode.NEXT_STEP else grasps))


def test_grasps_per_episode_is_checked_and_kept_out_of_the_native_vector_env():
    with pytest.raises(ValueError, match="grasps_per_episode=0"):
        gym.make(softgrasp.envs.PARTICLES_ID, grasps_per_episode=0)
    with pytest.raises(ValueError, match="NEXT_STEP"):
        gym.make_vec(softgrasp.envs.PARTICLES_ID, num_envs=2, grasps_per_episode=4)


def test_gripforce_renders_and_recordvideo_writes_a_file(tmp_path):
    env = gym.make(softgrasp.envs.GRIP_PARTICLES_ID, render_mode="rgb_array", **GRIP_FAST)
    assert env.spec.max_episode_steps == softgrasp.envs.GRIP_MAX_EPISODE_STEPS
    assert env.metadata["render_fps"] == SHORT.control_hz
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda _: True,
                                   disable_logger=True)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0
