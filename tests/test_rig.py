"""The rig setup, the env's public rules and the one oracle label cache."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from softgrasp.envs.actions import action_to_command, command_to_action
from softgrasp.envs.labels.oracle_labels import LabelJob, label_cache_key, label_one
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.reward import RewardWeights, grasp_reward
from softgrasp.envs.rig.oracle import OracleSettings
from softgrasp.envs.rig.probes import ProbeSettings
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

SPEC = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, friction=0.6)
ENV = {"backend": "particles", "object_family": "train", "max_force_n": 10.0}
ORACLE = OracleSettings(max_force_n=30.0)


# -- the env's rules -------------------------------------------------------------------------
def test_action_and_command_map_onto_each_other():
    a = np.linspace(-1.0, 1.0, 11)
    cmd = action_to_command(a, 8.0)
    assert cmd[0] == 0.0 and cmd[-1] == 8.0 and cmd[5] == pytest.approx(4.0)
    np.testing.assert_allclose(command_to_action(cmd, 8.0), a, atol=1e-12)
    assert action_to_command(3.0, 8.0) == 8.0 and action_to_command(-7.0, 8.0) == 0.0


def test_action_to_command_works_on_torch_tensors():
    th = pytest.importorskip("torch")
    t = th.tensor([-2.0, 0.0, 0.5], requires_grad=True)
    out = action_to_command(t, 10.0)
    out.sum().backward()
    np.testing.assert_allclose(out.detach().numpy(), [0.0, 5.0, 7.5])
    assert t.grad is not None


@pytest.mark.parametrize("outcome", ["success", "slipped", "dropped", "crushed"])
def test_reward_terms_sum_to_the_reward(outcome):
    w = RewardWeights(success_reward=1.0, force_cost=0.5, failure_penalty=-2.0,
                      max_force_n=10.0)
    reward, terms = grasp_reward(outcome, 4.0, w)
    assert reward == sum(terms.values())
    assert reward == (1.0 - 0.5 * 4.0 / 10.0 if outcome == "success" else -2.0)


def test_env_uses_its_rig_setup_and_rules():
    env = SqueezeLiftEnv(**ENV, force_cost=2.0, trial_settings=TrialSettings(hold_s=0.1))
    assert env.rig_setup.backend == "particles" and env.rig_setup.supports_batching
    assert env.rig_setup.trial.hold_s == 0.1
    assert env.reward_weights.force_cost == 2.0 and env.command_max == 10.0
    assert SqueezeLiftEnv(**ENV, control_mode="displacement").command_max == 0.006


# -- the rig setup ---------------------------------------------------------------------------
def test_rig_setup_batches_only_where_the_backend_does():
    rig = RigSetup("particles").make_backend(batch_size=4)
    assert rig.batch_size == 4
    rig.close()
    assert not RigSetup("bullet").supports_batching
    with pytest.raises(ValueError, match="batch_size"):
        RigSetup("particles", {"batch_size": 2})
    with pytest.raises(ValueError, match="backend='mujoco' is unknown"):
        RigSetup("mujoco")


def test_grasp_trials_judge_each_command():
    outs = RigSetup("particles").grasp_trials(SPEC, [0.2, 3.0])
    assert [o.command for o in outs] == [0.2, 3.0]
    assert not outs[0].success and outs[1].success


# -- the oracle label cache ------------------------------------------------------------------
def _key(spec=SPEC, env=None, rig=None, oracle=ORACLE, batch=1) -> str:
    return label_cache_key(spec, env or ENV, rig or RigSetup("particles"), oracle, batch)


def test_label_cache_key_covers_every_input_that_changes_a_label():
    base = _key()
    changed = {
        "spec": _key(spec=replace(SPEC, mass_kg=0.2)),
        "backend settings": _key(rig=RigSetup("particles", {"dt_s": 1e-4})),
        "trial": _key(rig=RigSetup("particles", trial=TrialSettings(hold_s=0.1))),
        "probe": _key(rig=RigSetup("particles", probe=ProbeSettings(forces_n=(0.5, 1.0)))),
        "oracle": _key(oracle=replace(ORACLE, tol=0.05)),
        "batch size": _key(batch=8),
        "sensor noise": _key(env={**ENV, "sensor_noise": 0.02}),
    }
    for what, key in changed.items():
        assert key != base, what
    assert _key(env={**ENV, "object_family": "unseen"}) == base  # the object is given


def test_label_cache_key_is_the_same_in_another_process():
    code = ("from tests.test_rig import _key; print(_key())")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert other == _key()


def test_a_cached_label_is_read_back_without_physics(tmp_path, monkeypatch):
    job = LabelJob(SPEC, dict(ENV), 1, ORACLE, str(tmp_path))
    first = label_one(job)
    assert first.feasible and len(list(tmp_path.glob("label-*.json"))) == 1

    def refuse(*args, **kwargs):
        raise AssertionError("the cached label should have been used")

    monkeypatch.setattr(RigSetup, "min_grasp_force", refuse)
    again = label_one(job)
    assert again.force_n == first.force_n
    np.testing.assert_array_equal(again.observation, first.observation)
