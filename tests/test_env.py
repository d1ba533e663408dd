"""SoftGrasp/SqueezeLift-v0 and v1 against Gymnasium's and SB3's checkers, and their contract."""

from __future__ import annotations

import pickle
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import softgrasp.envs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.trial import OUTCOMES, TrialSettings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

# Small, quick objects: a few dozen lattice nodes each.
OBJECTS = [
    ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, 0.05, friction=0.6),
    ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.15, 1200.0, 0.05, friction=0.6),
]
QUICK_TRIAL = TrialSettings(squeeze_settle_s=0.1, lift_duration_s=0.3, hold_s=0.1)
BACKENDS = ["particles", "bullet"]
MODES = ["force", "displacement"]


def quick_env(backend: str = "particles", **kw) -> SqueezeLiftEnv:
    kw = {"object_family": OBJECTS, "probe_forces_n": (0.5, 1.0, 1.5),
          "trial_settings": QUICK_TRIAL, **kw}
    return SqueezeLiftEnv(backend=backend, **kw)


def test_registered_id_makes_the_env():
    env = gym.make(softgrasp.envs.ENV_ID, backend="particles", object_family=OBJECTS)
    assert env.spec.max_episode_steps == 1
    assert env.unwrapped.backend == "particles"
    assert env.unwrapped.max_force_n == 10.0
    env.close()


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("backend", BACKENDS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(backend, mode):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = quick_env(backend, control_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(env, skip_render_check=True)
        sb3_check(env, warn=True)
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_episode(backend):
    def episode():
        env = quick_env(backend, sensor_noise=0.02)
        obs, _ = env.reset(seed=3)
        out = env.step(np.array([0.1], dtype=np.float32))
        env.close()
        return obs, out

    (obs_a, (_, ra, *_, info_a)), (obs_b, (_, rb, *_, info_b)) = episode(), episode()
    np.testing.assert_array_equal(obs_a, obs_b)
    assert ra == rb and info_a == info_b


def test_observation_is_finite_and_in_bounds():
    env = quick_env()
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        assert np.all(np.isfinite(obs))
        assert obs[0] == pytest.approx(info["object"]["mass_kg"] * 9.81, rel=0.05)
    assert np.all(np.isfinite(env.observation_space.high))
    env.close()


def _documented_info_keys() -> set[str]:
    doc = SqueezeLiftEnv.__doc__
    section = doc.split("## Info (after ``step``)")[1].split("##")[0]
    return set(re.findall(r"^\s*\| ``(\w+)`` \|", section, flags=re.M))


def test_documented_info_keys_are_exactly_the_ones_set():
    env = quick_env()
    env.reset(seed=0)
    *_, info = env.step(np.array([0.0], dtype=np.float32))
    documented = _documented_info_keys()
    assert len(documented) >= 10
    assert documented == set(info)
    assert info["outcome"] in ("success", "slipped", "dropped", "crushed")
    env.close()


@pytest.mark.parametrize("action", [-1.0, -0.6, 0.5])
def test_reward_terms_sum_to_the_reward(action):
    env = quick_env()
    env.reset(seed=1)
    _, reward, terminated, truncated, info = env.step(np.array([action], dtype=np.float32))
    terms = sum(v for k, v in info.items() if k.startswith("reward_"))
    assert reward == pytest.approx(terms) and terminated and not truncated
    if info["outcome"] == "success":
        assert reward == pytest.approx(1.0 - 0.5 * info["steady_force_n"] / 10.0)
    else:
        assert reward == -1.0
    env.close()


def test_v1_prices_the_force_relative_to_the_objects_coulomb_force():
    env = gym.make(softgrasp.envs.ENV_ID_V1, backend="particles", object_family=OBJECTS,
                   probe_forces_n=(0.5, 1.0, 1.5), trial_settings=QUICK_TRIAL)
    raw = env.unwrapped
    assert (raw.force_reference, raw.force_cost) == ("coulomb", 1.0)
    obs, _ = env.reset(seed=1)
    _, reward, *_, info = env.step(np.array([0.5], dtype=np.float32))
    a = QUICK_TRIAL.lift_peak_accel_m_s2()
    want_ref = float(obs[0]) * (1 + a / 9.81) / (2 * 0.6)  # the family's friction: 0.6
    assert info["force_reference_n"] == pytest.approx(want_ref, rel=1e-3)
    assert info["outcome"] == "success"
    assert reward == pytest.approx(1.0 - info["steady_force_n"] / want_ref, rel=1e-3)
    env.close()


def test_v1_with_probed_friction_uses_the_estimate():
    env = quick_env(force_reference="coulomb", observe_friction=True)
    obs, _ = env.reset(seed=0)
    mu = float(obs[env.observation_names.index("friction")])
    w = env.reward_weights
    assert w.reference_n(obs) == pytest.approx(
        float(obs[0]) * (1 + w.lift_accel_m_s2 / 9.81) / (2 * mu))
    env.close()


def test_zero_force_drops_and_enough_force_lifts():
    env = quick_env(object_family=OBJECTS[:1])
    env.reset(seed=0)
    *_, low = env.step(np.array([-1.0], dtype=np.float32))
    env.reset(seed=0)
    *_, high = env.step(np.array([-0.4], dtype=np.float32))  # 3 N, ~2x the Coulomb force
    assert low["outcome"] == "dropped" and high["outcome"] == "success"
    env.close()


def test_out_of_range_actions_are_clipped():
    env = quick_env(object_family=OBJECTS[:1])
    env.reset(seed=0)
    *_, info = env.step(np.array([7.0], dtype=np.float32))
    assert info["command"] == pytest.approx(10.0)
    env.close()


def test_misuse_gets_a_sentence():
    env = quick_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([np.nan], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.array([0.0, 0.1], dtype=np.float32))
    env.step(np.array([0.0], dtype=np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="ObjectSpec"):
        env.reset(options={"object": "box"})
    with pytest.raises(ValueError, match=r"reset options \['objct'\] are unknown; allowed"):
        env.reset(options={"objct": OBJECTS[0]})
    env.reset(seed=0)
    for bad in ("0.5", np.array(["0.5"]), True, None):
        with pytest.raises(ValueError, match="must be a numeric array"):
            env.step(bad)
    env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"backend": "mujoco"}, "backend"),
        ({"control_mode": "torque"}, "control_mode"),
        ({"object_family": "no_such_family"}, "not found"),
        ({"object_family": []}, "object_family"),
        ({"max_force_n": -1.0}, "max_force_n"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"sensor_noise": 2.0}, "sensor_noise"),
        ({"force_cost": -5.0}, r"force_cost=-5.0 is outside the allowed range \[0, 1000\]"),
        ({"failure_penalty": 1.0}, r"failure_penalty=1.0 is outside the allowed range"),
        ({"success_reward": -1.0}, "success_reward"),
        ({"force_reference": "weight"}, "force_reference='weight' is unknown; allowed"),
    ],
)
def test_bad_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SqueezeLiftEnv(**kwargs)


def test_bad_family_files(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with pytest.raises(ValueError, match="does not parse"):
        SqueezeLiftEnv(object_family=str(broken))
    with pytest.raises(ValueError, match="not found"):
        SqueezeLiftEnv(object_family=str(tmp_path / "missing.yaml"))


def test_pickle_and_double_close():
    env = quick_env()
    env.reset(seed=5)
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.2], dtype=np.float32))
    b = clone.step(np.array([0.2], dtype=np.float32))
    assert a[1] == b[1] and a[4] == b[4]
    np.testing.assert_array_equal(clone.reset(seed=9)[0], env.reset(seed=9)[0])
    for e in (env, clone):
        e.close()
        e.close()


def test_friction_probe_adds_an_observation():
    env = quick_env(observe_friction=True, object_family=OBJECTS[:1])
    obs, info = env.reset(seed=0)
    assert obs.shape == (11,) and env.observation_space.shape == (11,)
    assert obs[-1] == pytest.approx(info["object"]["friction"], rel=0.25)
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_rgb_array_shows_palms_and_object(backend):
    env = quick_env(backend, render_mode="rgb_array", object_family=OBJECTS[:1])
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) >= 3  # background, palms, object
    env.close()


def test_async_vector_env_runs_20_episodes():
    # Gymnasium 1.x's default NEXT_STEP autoreset spends every other step resetting a
    # one-step episode: 20 steps of 2 envs end exactly 20 episodes, each with an outcome.
    vec = gym.make_vec(softgrasp.envs.ENV_ID, num_envs=2, vectorization_mode="async",
                       backend="particles", object_family=OBJECTS, trial_settings=QUICK_TRIAL)
    vec.reset(seed=0)
    episodes, outcomes = 0, []
    for _ in range(20):
        _, reward, term, _, info = vec.step(np.zeros((2, 1), dtype=np.float32))
        episodes += int(np.sum(term))
        outcomes += list(info["outcome"][term]) if np.any(term) else []
        assert np.all(np.isfinite(reward))
    vec.close()
    assert episodes == 20
    assert len(outcomes) == 20 and set(outcomes) <= set(OUTCOMES)


def test_make_vec_defaults_to_same_step_autoreset_and_grasps_every_step():
    vec = gym.make_vec(softgrasp.envs.ENV_ID, num_envs=2, backend="particles",
                       object_family=OBJECTS, trial_settings=QUICK_TRIAL)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    vec.reset(seed=0)
    for _ in range(5):
        _, reward, term, _, info = vec.step(np.full((2, 1), 0.2, dtype=np.float32))
        assert term.all() and np.all(reward != 0.0)
        assert set(info["final_info"]["outcome"]) <= set(OUTCOMES)
    vec.close()


def test_sb3_subproc_vec_env_runs_20_episodes():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([lambda: quick_env() for _ in range(2)])
    vec.seed(0)
    vec.reset()
    outcomes = []
    for _ in range(10):  # SB3 resets in the same step: every step ends both episodes
        *_, dones, infos = vec.step(np.zeros((2, 1), dtype=np.float32))
        assert dones.all()
        outcomes += [info["outcome"] for info in infos]
    vec.close()
    assert len(outcomes) == 20 and set(outcomes) <= set(OUTCOMES)
