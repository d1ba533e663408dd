"""train.py interrupted during SB3 training (Ctrl-C) and resumed: the logs tell one run.

Failed before: the resumed run's ``sb3_logs/progress.csv`` (SB3's own log) began again and
lost every row from before the interrupt, and the episode count of ``sb3_progress.csv``
restarted where no row had been written before the interrupt.
"""

from __future__ import annotations

import csv
import io
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from softgrasp.agents.sb3.logs import SB3_PROGRESS_FILE
from softgrasp.agents.sb3.regressor import PROGRESS_FILE, SB3Regressor, SB3Settings
from tests.test_cli import ROOT

# The SB3 tests' six labelled boxes (a module fixture) and their tiny settings.
from tests.test_sb3_regressor import ENV_KWARGS, TINY, _InterruptAt, labels  # noqa: F401

# Enough trials that a Ctrl-C sent after SB3's second log row (8 trials) lands well before
# the end on a loaded machine (with 40, a fresh clone under load once finished first).
TOTAL = 120
# The quick config, made tiny: few objects, short trials, one training env (in-process, so
# that Ctrl-C reaches the training loop itself), a progress row every 4 trials.
TINY_QUICK = ("n_train_objects=3", f"sb3.total_timesteps={TOTAL}", "sb3.n_envs=1",
              "sb3.pretrain_epochs=20", "sb3.batch_size=8", "sb3.critic_pretrain_steps=20",
              "sb3.progress_interval=4", "trial.squeeze_settle_s=0.1",
              "trial.lift_duration_s=0.3", "trial.hold_s=0.1", "oracle.settings.tol=0.05",
              "env.probe_forces_n=[0.5,1.0,1.5]")


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


@pytest.mark.slow
def test_sb3_logs_continue_across_an_interrupt_and_resume(tmp_path):
    out = tmp_path / "runs" / "quick"
    train = [sys.executable, str(ROOT / "train.py"), "--out", str(out), "--agents", "sb3",
             "--workers", "1", "--no-progress"]
    sets = [a for s in TINY_QUICK for a in ("--set", s)]
    # A shell that starts a job in the background has it ignore SIGINT, and a Python started
    # ignoring SIGINT never raises KeyboardInterrupt: give the child the default handler.
    proc = subprocess.Popen([*train, "--config", "quick", *sets], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            preexec_fn=_default_sigint)
    sb3_log = out / "sb3_logs" / "progress.csv"
    deadline = time.monotonic() + 600
    # Ctrl-C once SB3 has logged two rows (8 of the 120 trials): well inside RL training.
    sent = False
    while proc.poll() is None and time.monotonic() < deadline:
        if sb3_log.is_file() and len(sb3_log.read_text().splitlines()) >= 3:
            proc.send_signal(signal.SIGINT)
            sent = True
            break
        time.sleep(0.1)
    output, _ = proc.communicate(timeout=300)
    if not sent:
        pytest.skip("the run ended before SB3 had logged two rows: nothing to interrupt")
    assert proc.returncode == 130, output[-3000:]
    before, ours_before = rows(sb3_log), rows(out / "sb3_logs" / "sb3_progress.csv")
    assert len(before) >= 2

    resumed = subprocess.run([*train, "--resume"], cwd=ROOT, capture_output=True, text=True,
                             timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    after = rows(sb3_log)
    assert len(after) > len(before)
    for old, new in zip(before, after, strict=False):  # the rows from before, as they were
        assert {k: new[k] for k in old} == old
    steps = [int(r["time/total_timesteps"]) for r in after]
    episodes = [int(r["time/episodes"]) for r in after]
    assert steps == sorted(set(steps)) and episodes == sorted(set(episodes))
    ours = rows(out / "sb3_logs" / "sb3_progress.csv")
    assert ours[: len(ours_before)] == ours_before
    # One grasp per episode on one env: the episode count is the trial count, throughout.
    assert [int(r["episodes"]) for r in ours] == [int(r["timesteps"]) for r in ours]
    assert int(ours[-1]["timesteps"]) == TOTAL


def test_sb3_logs_continue_across_a_resume(labels, tmp_path):  # noqa: F811 - the fixture
    """The same through the agent's own API: interrupted, saved, loaded and resumed."""
    settings = SB3Settings(**{**TINY, "progress_interval": 8})
    agent = SB3Regressor(settings, ENV_KWARGS)
    logs = tmp_path / "logs"
    with pytest.raises(KeyboardInterrupt):
        agent.fit(labels, log_dir=logs, progress=False, callback=_InterruptAt(6))
    before = (logs / SB3_PROGRESS_FILE).read_text()
    assert len(before.splitlines()) >= 2  # a header and a row (SB3 logs every 4 episodes)
    agent.save(tmp_path / "ckpt")
    resumed = SB3Regressor.load(tmp_path / "ckpt")
    assert resumed.episodes == agent.episodes == agent.num_timesteps  # one grasp, one episode
    resumed.fit([], log_dir=logs, progress=False, reset_num_timesteps=False)
    logged = rows(logs / SB3_PROGRESS_FILE)
    kept = list(csv.DictReader(io.StringIO(before)))
    assert len(logged) > len(kept)
    for old, new in zip(kept, logged, strict=False):  # the rows from before, as they were
        assert {k: new[k] for k in old} == old
    steps = [int(r["time/total_timesteps"]) for r in logged]
    episodes = [int(r["time/episodes"]) for r in logged]
    # SB3 counts an episode after its step's callbacks, so the interrupted step's episode
    # is not among its own: its count may trail ours by that one, never restart.
    assert steps == sorted(set(steps)) and episodes == sorted(set(episodes))
    assert all(0 <= s - e <= 1 for s, e in zip(steps, episodes, strict=True))
    ours = rows(logs / PROGRESS_FILE)
    assert [int(r["episodes"]) for r in ours] == [int(r["timesteps"]) for r in ours]
    assert int(ours[-1]["timesteps"]) == TINY["total_timesteps"]
