"""SB3Regressor: settings validation, the env's command and reward rules, warm start, tiny
fits of each algorithm, save/load, interrupt and resume. Real particle-backend envs on small,
quick objects."""

from __future__ import annotations

import csv
import json
import math
import tempfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from softgrasp.agents.sb3 import warm_start as sb3_warm_start
from softgrasp.agents.sb3.regressor import (
    META_FILE,
    MODEL_FILE,
    PROGRESS_COLUMNS,
    PROGRESS_FILE,
    VECNORMALIZE_FILE,
    SB3Regressor,
    SB3Settings,
)
from softgrasp.agents.sb3.training_envs import ActionMap, ResidualAction, TrainingInfo, log_features
from softgrasp.agents.sb3.warm_start import prefill_transitions, relative_loss
from softgrasp.envs.actions import action_to_command, command_to_action
from softgrasp.envs.labels.oracle_labels import OracleLabel, label_objects
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.reward import RewardWeights, grasp_reward
from softgrasp.envs.rig.oracle import OracleSettings, coulomb_force_n
from softgrasp.envs.rig.setup import SimulationDiverged
from softgrasp.envs.rig.trial import GraspOutcome, TrialSettings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

# Heavy-ish, soft-ish small boxes: few lattice nodes and a large stable time step.
SPECS = [
    ObjectSpec("box", (0.04, 0.04, 0.04), m, k, 0.05, friction=0.6)
    for m, k in [(0.08, 400.0), (0.12, 600.0), (0.16, 500.0), (0.2, 800.0), (0.25, 600.0),
                 (0.3, 900.0)]
]
QUICK_TRIAL = TrialSettings(squeeze_settle_s=0.1, lift_duration_s=0.3, hold_s=0.1)
ENV_KWARGS = {"backend": "particles", "object_family": SPECS, "probe_forces_n": (0.5, 1.0, 1.5),
              "trial_settings": QUICK_TRIAL, "max_force_n": 10.0}
# Tiny budgets: the default run must stay well under a minute on two cores.
TINY = {"total_timesteps": 12, "pretrain_epochs": 150, "n_envs": 1, "batch_size": 16,
        "critic_pretrain_steps": 50, "progress_interval": 4, "prefill": "labels"}


@pytest.fixture(scope="module")
def labels() -> list[OracleLabel]:
    """Real probe observations and real particle-oracle F* for the six specs."""
    # A coarser bisection than the default 2%: labels for tests, not for scoring.
    return label_objects(SPECS, ENV_KWARGS, workers=1, progress=False,
                         oracle=OracleSettings(tol=0.05))


def _observations(labels: list[OracleLabel]) -> np.ndarray:
    return np.stack([lab.observation for lab in labels])


@pytest.mark.parametrize(
    ("field", "value"),
    [("algorithm", "ddpg"), ("total_timesteps", -1), ("total_timesteps", 2.5),
     ("action_noise_std", 2.0), ("learning_rate", 0.0), ("batch_size", 0),
     ("net_arch", ()), ("net_arch", (64, 0)), ("force_margin", -0.1), ("n_envs", 0),
     ("seed", -3), ("prefill", "bogus"), ("warm_start", "yes"),
     ("prefill_force_factors", (1.0, -1.0)), ("action_mode", "log"),
     ("residual_scale", 0.0), ("gamma", 1.5), ("bc_alpha", -1.0),
     ("train_weight_margin", -0.1)],
)
def test_bad_settings_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"SB3Settings\.{field}="):
        SB3Settings(**{field: value})


def test_the_weight_margin_reaches_training_only():
    agent = SB3Regressor(SB3Settings(train_weight_margin=0.05), ENV_KWARGS)
    assert agent.env_kwargs == ENV_KWARGS  # what is saved, and what scoring rebuilds
    assert agent._train_env_kwargs["trial_settings"].lift_weight_scale == pytest.approx(1.05)
    assert agent._train_rig.trial.lift_weight_scale == pytest.approx(1.05)


def test_settings_round_trip_through_dict():
    s = SB3Settings(net_arch=[32, 16], algorithm="sac")
    assert s.net_arch == (32, 16)
    assert SB3Settings.from_dict(s.to_dict()) == s
    with pytest.raises(ValueError, match="unknown SB3Settings field"):
        SB3Settings.from_dict({"nope": 1})


def test_log_features_are_finite_at_zero():
    x = np.array([[0.0, 1.0, 1e4]], dtype=np.float32)
    y = log_features(x)
    assert y.dtype == np.float32 and np.all(np.isfinite(y))
    assert y[0, 2] == pytest.approx(math.log(1e4), rel=1e-6)


class _DivergesOnce(gym.Env):
    """Its first reset fails as SqueezeLiftEnv does when the probe diverges."""

    observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    resets = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets += 1
        if self.resets == 1:
            raise RuntimeError("the probe diverged") from SimulationDiverged(0.001, "blew up")
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 1.0, True, False, {"outcome": "success"}


def test_training_env_redraws_an_object_whose_probe_diverges():
    env = TrainingInfo(_DivergesOnce())
    _, info = env.reset(seed=0)
    assert info["redraws"] == 1
    assert env.step(np.zeros(1))[4]["is_success"] is True


def test_predict_before_fit_says_what_to_do():
    agent = SB3Regressor(SB3Settings(), ENV_KWARGS)
    with pytest.raises(RuntimeError, match="call fit"):
        agent.predict(np.ones(len(agent.observation_names), dtype=np.float32))


def test_predict_maps_actions_with_the_envs_rule(labels, monkeypatch):
    """predict_batch turns the policy's action into a command exactly as the env does."""
    agent = SB3Regressor(SB3Settings(**{**TINY, "total_timesteps": 0, "pretrain_epochs": 1,
                                        "prefill": "none", "action_mode": "absolute"}),
                         ENV_KWARGS)
    agent.fit(labels, progress=False)
    actions = np.array([[-2.0], [-1.0], [-0.3], [0.0], [0.7], [1.0]], dtype=np.float32)
    monkeypatch.setattr(agent.model, "predict", lambda obs, deterministic: (actions, None))
    got = agent.predict_batch(_observations(labels))
    want = action_to_command(actions[:, 0].astype(np.float64), agent.command_max)
    np.testing.assert_array_equal(got, want)
    assert agent.command_max == ENV_KWARGS["max_force_n"]
    assert got[0] == 0.0 and got[-1] == ENV_KWARGS["max_force_n"]


def _residual_map(scale: float = 0.5) -> ActionMap:
    accel = QUICK_TRIAL.lift_peak_accel_m_s2()
    return ActionMap(10.0, scale, friction=0.6, accel_m_s2=accel, weight_index=0)


def test_residual_action_zero_is_the_coulomb_prior_and_inverts():
    amap = _residual_map()
    weights = np.array([0.5, 1.0, 2.0, 2.9])
    prior = np.array([coulomb_force_n(0.6, weight_n=w, accel_m_s2=amap.accel_m_s2)
                      for w in weights])
    np.testing.assert_allclose(amap.command(np.zeros(4), weights), prior, rtol=1e-12)
    np.testing.assert_allclose(amap.command(np.ones(4), weights),
                               np.minimum(prior * math.exp(0.5), 10.0), rtol=1e-12)
    np.testing.assert_allclose(amap.command(np.full(4, -3.0), weights), prior * math.exp(-0.5),
                               rtol=1e-12)  # clipped to [-1, 1]
    actions = np.array([-0.9, -0.2, 0.0, 0.6])
    np.testing.assert_allclose(amap.action(amap.command(actions, weights), weights), actions,
                               atol=1e-12)
    # The torch form (the warm start's loss) is the same map.
    got = amap.command(th.tensor(actions), th.tensor(weights)).numpy()
    np.testing.assert_allclose(got, amap.command(actions, weights), rtol=1e-6)
    assert ActionMap(10.0).command(0.0, 1.0) == action_to_command(0.0, 10.0)


def test_residual_wrapper_sends_the_prior_to_the_env(labels):
    """The wrapper leaves the env unchanged: action 0 commands exactly the prior."""
    amap = _residual_map()
    env = ResidualAction(TrainingInfo(SqueezeLiftEnv(**ENV_KWARGS)), amap)
    try:
        obs, _ = env.reset(seed=0, options={"object": SPECS[2]})
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
    finally:
        env.close()
    assert terminated and not truncated
    np.testing.assert_allclose(info["command"], amap.prior_n(float(obs[0])), rtol=1e-6)


def test_residual_agent_predicts_through_the_prior_and_keeps_it(labels, tmp_path,
                                                                 monkeypatch):
    agent = SB3Regressor(SB3Settings(**{**TINY, "total_timesteps": 0, "pretrain_epochs": 1,
                                        "prefill": "none"}), ENV_KWARGS)
    assert agent.action_map.residual and agent.action_map.friction == 0.6
    assert agent.action_map.accel_m_s2 == QUICK_TRIAL.lift_peak_accel_m_s2()
    agent.fit(labels, progress=False)
    assert agent.model.gamma == 0.0
    obs = _observations(labels)
    actions = np.linspace(-1.0, 1.0, len(obs), dtype=np.float32)[:, None]
    monkeypatch.setattr(agent.model, "predict", lambda o, deterministic: (actions, None))
    want = agent.action_map.command(actions[:, 0].astype(np.float64), obs[:, 0])
    np.testing.assert_array_equal(agent.predict_batch(obs), want)
    monkeypatch.undo()
    before = agent.predict_batch(obs)
    agent.save(tmp_path)
    meta = json.loads((tmp_path / META_FILE).read_text())
    assert meta["action_map"]["residual_scale"] == 0.5
    loaded = SB3Regressor.load(tmp_path)
    assert loaded.action_map == agent.action_map
    np.testing.assert_array_equal(loaded.predict_batch(obs), before)


def test_pretraining_loss_uses_the_envs_action_rule():
    action = th.tensor([-1.5, -0.5, 0.0, 0.4, 1.2])
    target = th.tensor([1.0, 2.0, 3.0, 4.0, 5.0])
    command = action_to_command(action, 10.0)
    expected = th.mean(((command - target) / target) ** 2)
    assert th.equal(relative_loss(action, target, 10.0), expected)


def _label(spec: ObjectSpec, force_n: float) -> OracleLabel:
    return OracleLabel(spec, np.ones(4, np.float32), force_n, 0.001, True, True, 7)


def test_label_prefill_rewards_are_the_envs_reward():
    weights = RewardWeights(success_reward=1.0, force_cost=0.7, failure_penalty=-2.0,
                            max_force_n=10.0)
    settings = SB3Settings(prefill="labels")
    labels = [_label(SPECS[0], 2.0), _label(SPECS[1], 8.0)]  # 8 N x 1.3 clips at 10 N
    feats = np.arange(8, dtype=np.float32).reshape(2, 4)
    obs, actions, rewards = prefill_transitions(labels, feats, settings, None, weights, 10.0)
    factors = np.asarray(settings.prefill_force_factors)
    forces = np.concatenate([np.clip(lab.force_n * factors, 0.0, 10.0) for lab in labels])
    outcomes = ["success" if f >= lab.force_n else "slipped"
                for lab in labels for f in np.clip(lab.force_n * factors, 0.0, 10.0)]
    assert {"success", "slipped"} <= set(outcomes)
    want = np.array([grasp_reward(o, f, weights)[0] for o, f in zip(outcomes, forces,
                                                                    strict=True)])
    np.testing.assert_array_equal(rewards, want.astype(np.float32))
    np.testing.assert_array_equal(actions[:, 0],
                                  command_to_action(forces, 10.0).astype(np.float32))
    np.testing.assert_array_equal(obs, np.repeat(feats, len(factors), axis=0))


class _FakeBackend:
    batch_size = 3
    closed = False

    def close(self) -> None:
        self.closed = True


class _FakeRig:
    """Duck-typed RigSetup: records the batch size asked for, hands out one backend."""

    trial = TrialSettings()

    def __init__(self) -> None:
        self.backend = _FakeBackend()
        self.asked: list[int] = []

    def make_backend(self, batch_size: int = 1) -> _FakeBackend:
        self.asked.append(batch_size)
        return self.backend


def test_trial_prefill_rewards_are_the_envs_reward(monkeypatch):
    """Real-trial pre-fill: one backend for all labels, chunks of its batch size, the env's
    reward for every outcome; a label whose trials diverge is skipped."""
    weights = RewardWeights(force_cost=0.5, failure_penalty=-1.0, max_force_n=10.0)
    cycle = ["success", "crushed", "slipped", "dropped"]
    calls = []

    def fake_trial(backend, spec, commands, control_mode, trial):
        calls.append((spec, np.array(commands), control_mode, trial))
        if spec is SPECS[1]:  # grasp_trial reports a divergence as an outcome
            return [GraspOutcome("diverged", float(c), control_mode, math.nan, math.nan, 0.0,
                                 math.nan, 0.0, 0.01, error="blew up") for c in commands]
        return [GraspOutcome(cycle[(len(calls) + i) % 4], float(c), control_mode, 0.9 * c,
                             0.001, 0.05, 0.1, 0.0, 1.0) for i, c in enumerate(commands)]

    monkeypatch.setattr(sb3_warm_start, "grasp_trial", fake_trial)
    rig = _FakeRig()
    settings = SB3Settings()
    labels = [_label(SPECS[0], 2.0), _label(SPECS[1], 3.0), _label(SPECS[2], 4.0)]
    feats = np.zeros((3, 4), np.float32)
    _, actions, rewards = prefill_transitions(labels, feats, settings, rig, weights, 10.0)
    n = len(settings.prefill_force_factors)
    assert rig.asked == [n] and rig.backend.closed
    assert [c[0] for c in calls] == [SPECS[0]] * 3 + [SPECS[1]] * 3 + [SPECS[2]] * 3
    assert all(c[2] == "force" and c[3] is rig.trial for c in calls)
    assert len(rewards) == 2 * n  # the diverged label is skipped
    want = []
    for k, (spec, commands, *_rest) in enumerate(calls):
        if spec is SPECS[1]:
            continue
        want += [grasp_reward(cycle[(k + 1 + i) % 4], 0.9 * c, weights)[0]
                 for i, c in enumerate(commands)]
    np.testing.assert_array_equal(rewards, np.array(want).astype(np.float32))
    assert (rewards > 0).any() and (rewards == -1.0).any()


def test_warm_start_alone_fits_the_labels(labels):
    agent = SB3Regressor(SB3Settings(**{**TINY, "total_timesteps": 0, "pretrain_epochs": 400}),
                         ENV_KWARGS)
    summary = agent.fit(labels, progress=False)
    assert summary["warm_start"] and summary["timesteps"] == 0
    target = np.array([lab.force_n for lab in labels]) * 1.05
    pred = agent.predict_batch(_observations(labels))
    assert np.median(np.abs(pred / target - 1.0)) < 0.2
    assert np.corrcoef(pred, target)[0, 1] > 0.8
    assert summary["pretrain_median_rel_error"] < 0.2
    assert summary["prefill_transitions"] == len(labels) * len(SB3Settings().prefill_force_factors)


def test_td3_fit_save_load_round_trip(labels, tmp_path):
    agent = SB3Regressor(SB3Settings(**{**TINY, "prefill": "trials"}), ENV_KWARGS)
    summary = agent.fit(labels, log_dir=tmp_path / "logs", progress=False)
    assert summary["timesteps"] == TINY["total_timesteps"]
    assert summary["backend"] == "particles"
    assert 0.0 <= summary["final_success_rate"] <= 1.0
    assert math.isfinite(summary["critic_pretrain_loss"])
    with (tmp_path / "logs" / PROGRESS_FILE).open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == PROGRESS_COLUMNS and len(rows) >= 2
    assert int(rows[-1][0]) == TINY["total_timesteps"]

    one = agent.predict(labels[0].observation)
    assert isinstance(one, float) and 0.0 <= one <= ENV_KWARGS["max_force_n"]
    before = agent.predict_batch(_observations(labels))
    agent.save(tmp_path / "model")
    for name in (MODEL_FILE, VECNORMALIZE_FILE, META_FILE):
        assert (tmp_path / "model" / name).is_file()
    assert not list((tmp_path / "model").glob(".*tmp*"))
    meta = json.loads((tmp_path / "model" / META_FILE).read_text())
    assert meta["backend"] == "particles" and meta["env_kwargs_dropped"] == []
    assert meta["observation_names"] == list(agent.observation_names)
    assert meta["settings"]["algorithm"] == "td3"
    loaded = SB3Regressor.load(tmp_path / "model")
    np.testing.assert_array_equal(loaded.predict_batch(_observations(labels)), before)
    assert loaded.backend == "particles" and loaded.observation_names == agent.observation_names
    assert loaded.settings == agent.settings
    loaded.save(tmp_path / "again")  # a loaded agent saves too
    np.testing.assert_array_equal(
        SB3Regressor.load(tmp_path / "again").predict_batch(_observations(labels)), before)


@pytest.mark.parametrize("algorithm", ["sac", "ppo"])
def test_other_algorithms_are_selectable(labels, algorithm):
    settings = SB3Settings(**{**TINY, "algorithm": algorithm, "pretrain_epochs": 200})
    agent = SB3Regressor(settings, ENV_KWARGS)
    summary = agent.fit(labels, progress=False)
    assert summary["algorithm"] == algorithm and summary["timesteps"] >= TINY["total_timesteps"]
    assert summary["pretrain_median_rel_error"] < 0.3
    pred = agent.predict_batch(_observations(labels))
    assert np.all((pred >= 0.0) & (pred <= ENV_KWARGS["max_force_n"]))


def test_no_warm_start_trains_from_scratch(labels):
    agent = SB3Regressor(SB3Settings(**{**TINY, "warm_start": False}), ENV_KWARGS)
    summary = agent.fit(labels, progress=False)
    assert not summary["warm_start"] and summary["timesteps"] == TINY["total_timesteps"]
    assert math.isnan(summary["pretrain_loss"])


class _InterruptAt(BaseCallback):
    """Raises KeyboardInterrupt once training reaches ``at`` timesteps (a Ctrl-C)."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_interrupt_save_and_resume(labels, tmp_path):
    settings = SB3Settings(**{**TINY, "progress_interval": 2})
    agent = SB3Regressor(settings, ENV_KWARGS)
    logs = tmp_path / "logs"
    with pytest.raises(KeyboardInterrupt):
        agent.fit(labels, log_dir=logs, progress=False, callback=_InterruptAt(5))
    assert 5 <= agent.num_timesteps < TINY["total_timesteps"]
    agent.save(tmp_path / "ckpt")
    resumed = SB3Regressor.load(tmp_path / "ckpt")
    assert resumed.num_timesteps == agent.num_timesteps
    summary = resumed.fit([], log_dir=logs, progress=False, reset_num_timesteps=False)
    assert summary["timesteps"] == TINY["total_timesteps"]
    # The records tell the whole run: the warm start happened before the interruption.
    assert summary["warm_start"] and summary["pretrain_labels"] == len(labels)
    with (logs / PROGRESS_FILE).open() as fh:
        rows = list(csv.DictReader(fh))
    steps = [int(r["timesteps"]) for r in rows]
    episodes = [int(r["episodes"]) for r in rows]
    assert steps == sorted(set(steps)), steps  # no row repeated, none out of order
    assert episodes == sorted(episodes) and episodes[-1] >= TINY["total_timesteps"] - 1
    # The interrupted agent itself can also go on in memory.
    assert agent.fit([], progress=False, reset_num_timesteps=False)["timesteps"] == (
        TINY["total_timesteps"])


def test_same_seed_same_model(labels):
    def run() -> np.ndarray:
        agent = SB3Regressor(SB3Settings(**{**TINY, "total_timesteps": 4}), ENV_KWARGS)
        agent.fit(labels, progress=False)
        return agent.predict_batch(_observations(labels))

    np.testing.assert_array_equal(run(), run())


def test_a_fit_without_a_log_folder_writes_no_folder(labels, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    agent = SB3Regressor(SB3Settings(**{**TINY, "total_timesteps": 2}), ENV_KWARGS)
    assert agent.fit(labels, progress=False)["timesteps"] == 2
    assert list(tmp_path.glob("SB3-*")) == []


@pytest.mark.slow  # spawning two workers that import torch and numba costs ~15 s
def test_subprocess_envs(labels):
    """The default n_envs=2 path: the env factory and its kwargs pickle into spawned
    workers."""
    agent = SB3Regressor(SB3Settings(**{**TINY, "n_envs": 2, "total_timesteps": 4}),
                         ENV_KWARGS)
    assert agent.fit(labels, progress=False)["timesteps"] >= 4


def test_td3_bc_trains_and_keeps_its_targets(labels, tmp_path):
    agent = SB3Regressor(SB3Settings(**{**TINY, "bc_alpha": 2.5}), ENV_KWARGS)
    summary = agent.fit(labels, progress=False)
    assert summary["bc_alpha"] == 2.5 and summary["timesteps"] == TINY["total_timesteps"]
    model = agent.model
    assert model.bc_feats is not None and len(model.bc_actions) == len(labels)
    agent.save(tmp_path)
    loaded = SB3Regressor.load(tmp_path)
    np.testing.assert_array_equal(loaded.model.bc_feats, model.bc_feats)
    assert loaded.model.bc_alpha == 2.5
    assert loaded.fit([], progress=False, reset_num_timesteps=False)["timesteps"] == (
        TINY["total_timesteps"])
