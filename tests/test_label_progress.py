"""The label bar tells the truth before the first label ends: it counts the jobs under way
and the grasp trials they run (from this process's threads and from the pool's workers),
keeps its remaining time back until it means something, prints nothing without progress,
and changes no label."""

from __future__ import annotations

import re
import time

import pytest

import softgrasp.envs.labels.oracle_labels as oracle_labels
from softgrasp.envs.labels import parallel
from softgrasp.envs.labels.parallel import JobBar, map_jobs, report_step
from tests.test_ray_executor import ENV, ORACLE, SPECS

FAST_TICK_S = 0.02
"""The bar's redraw period in these tests (its default is a second)."""
STEPS_PER_JOB = 3
HOLD_TICKS = 10
"""How long a fake job stays under way after its steps, in redraws: long enough that the
bar redraws while it runs, whatever the scheduler does."""


def _frames(err: str) -> list[str]:
    """The bar's successive drawings (tqdm rewrites its line after a carriage return)."""
    return [f.strip() for f in re.split(r"[\r\n]", err) if f.strip()]


def _count(frame: str, name: str) -> int:
    return int(re.search(rf"{name}=(\d+)", frame).group(1))


def _done(frame: str) -> int:
    return int(re.search(r"(\d+)/\d+ \[", frame).group(1))


def _stepping_job(k: int) -> int:
    """A job of no physics: its steps at once, then a while under way."""
    report_step(STEPS_PER_JOB)
    time.sleep(HOLD_TICKS * FAST_TICK_S)
    return k


@pytest.fixture
def fast_bar(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(parallel, "TICK_S", FAST_TICK_S)


def test_the_bar_shows_the_steps_of_a_job_before_it_ends(fast_bar, capsys):
    assert map_jobs(_stepping_job, [0, 1], progress=True, desc="jobs",
                    step_unit="trials") == [0, 1]
    frames = _frames(capsys.readouterr().err)
    first = [f for f in frames if _done(f) == 0]
    assert any(_count(f, "running") == 1 and _count(f, "trials") == STEPS_PER_JOB
               for f in first)
    # One job at a time: no remaining time until the first ends, then tqdm's.
    assert all("eta=after 1 obj" in f and "<" not in f for f in first)
    assert all("<" in f and "eta=" not in f for f in frames if _done(f) >= 1)
    assert _count(frames[-1], "trials") == 2 * STEPS_PER_JOB
    assert _count(frames[-1], "running") == 0


def test_the_remaining_time_waits_for_as_many_jobs_as_run_at_once(capsys):
    with JobBar(4, "jobs", concurrency=2) as bar:
        bar.update()
        bar.refresh()
        bar.update()
    frames = _frames(capsys.readouterr().err)
    assert all("eta=after 2 obj" in f and "<" not in f for f in frames if _done(f) < 2)
    assert all("eta=" not in f and "<" in f for f in frames if _done(f) >= 2)
    assert {_done(f) for f in frames} == {0, 1, 2}


def test_without_progress_nothing_is_printed_and_no_bar_listens(capsys):
    assert map_jobs(_stepping_job, [0, 1], progress=False) == [0, 1]
    assert not parallel.reporting()
    report_step()  # no bar: nothing to count, nothing raised
    assert capsys.readouterr().err == ""


def test_a_bar_listens_only_while_it_is_open():
    with JobBar(1, disable=False) as bar:
        assert parallel.reporting()
        bar.update()
    assert not parallel.reporting()


@pytest.mark.parametrize("workers", [1, 2], ids=["lockstep", "pool"])
def test_the_label_bar_counts_every_trial_and_changes_no_label(workers, fast_bar, capsys):
    quiet = oracle_labels.label_objects(SPECS, ENV, oracle=ORACLE, workers=workers,
                                        progress=False)
    assert capsys.readouterr().err == ""
    labels = oracle_labels.label_objects(SPECS, ENV, oracle=ORACLE, workers=workers)
    frames = _frames(capsys.readouterr().err)
    assert [lab.to_dict() for lab in labels] == [lab.to_dict() for lab in quiet]
    assert _count(frames[-1], "trials") == sum(lab.trials for lab in labels)
    assert _count(frames[-1], "running") == 0


def test_the_label_bar_shows_trials_while_the_first_label_runs(fast_bar, monkeypatch,
                                                               capsys):
    real = oracle_labels._label_spec

    def held(ctx, spec):
        result = real(ctx, spec)  # its trials are run and reported; it has not ended yet
        time.sleep(HOLD_TICKS * FAST_TICK_S)
        return result

    monkeypatch.setattr(oracle_labels, "_label_spec", held)
    labels = oracle_labels.label_objects(SPECS, ENV, oracle=ORACLE)
    frames = _frames(capsys.readouterr().err)
    before = [f for f in frames if _done(f) == 0]
    assert any(_count(f, "running") == len(SPECS)
               and _count(f, "trials") >= min(lab.trials for lab in labels) for f in before)
