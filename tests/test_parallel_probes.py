"""``parallel_probes``: the damping probe on a second backend beside the deformability probe
gives the env's very observations, infos and rewards, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import softgrasp.envs
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from tests.test_vector import KW, run, same


def _episodes(env: SqueezeLiftEnv, seeds: range) -> list:
    out, rng = [], np.random.default_rng(0)
    for seed in seeds:
        out.append(env.reset(seed=seed))
        out.append(env.step(rng.uniform(-1, 1, (1,)).astype(np.float32)))
    env.close()
    return out


def test_parallel_probes_give_the_serial_episodes_bit_for_bit():
    kw = {**KW, "object_family": "train"}  # fresh objects: every reset probes
    serial = _episodes(SqueezeLiftEnv(**kw), range(4))
    env = SqueezeLiftEnv(**kw, parallel_probes=True)
    parallel = _episodes(env, range(4))
    assert same(parallel, serial)
    assert all(np.isfinite(obs).all() for obs, _ in parallel[::2])
    assert any(info["probe"]["damping_fit_ok"] for _, info in parallel[::2])
    assert len({float(obs[2]) for obs, _ in parallel[::2]}) > 1  # damping observed per object


def test_the_spare_backend_ran_the_damping_probe(monkeypatch):
    env = SqueezeLiftEnv(**KW, parallel_probes=True)
    used = []
    real = env._probes_in_parallel

    def spy(rig, spare, spec):
        used.append(spec)
        return real(rig, spare, spec)

    monkeypatch.setattr(env, "_probes_in_parallel", spy)
    env.reset(seed=3)
    rigs = env._rigs
    assert len(used) == 1 and rigs._spare is not None and rigs._spare is not rigs._trial
    env.close()
    assert rigs._spare is None and rigs._trial is None


def test_in_the_native_vector_env_the_probes_stay_serial_and_equal():
    kw = {**KW, "parallel_probes": True}
    native = gym.make_vec(softgrasp.envs.ENV_ID, num_envs=2,
                          vectorization_mode="vector_entry_point", **kw)
    single = gym.vector.SyncVectorEnv([lambda: gym.make(softgrasp.envs.ENV_ID, **KW)] * 2,
                                      autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    assert same(run(native, 2), run(single, 2))


def test_parallel_probes_need_the_particle_backend():
    with pytest.raises(ValueError, match="parallel_probes=True .* backend='particles'"):
        SqueezeLiftEnv(backend="bullet", parallel_probes=True)
