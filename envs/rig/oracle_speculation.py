"""The oracle's search on two cores: the current trial on one backend, a guess of the next
on a spare one, and only the trials the serial search asks for kept.

Why the result is the serial one, trial for trial:

- A grasp trial starts from ``reset`` and is deterministic, so its outcome depends only on
  the object, the settings and its command, not on which backend ran it or what that
  backend ran before (the prefix memo restores exactly what it would simulate:
  ``softgrasp.envs.physics.particles.prefix_memo``).
- The search is replayed from its start on the outcomes known so far, by the very
  ``softgrasp.envs.rig.oracle.iterative_lifting`` the serial oracle runs; it stops at the first
  command it asks
  for that no trial has answered yet. That is the trial the serial search runs next.
- The guess is the command the replay asks for after a *hypothetical* outcome of that
  trial: the outcome of the trial before it (a failure for the first). It runs beside the
  real trial. If the real outcome agrees with the hypothesis, the next replay finds the
  guess answered; if not, the guess is never asked for and is dropped.
- The result is a last replay on the real outcomes only, so it holds exactly the trials
  the serial search ran, in its order.

The guess is right throughout the geometric phases (failures follow failures, and the scan
above F* asks the same next force after any outcome but a crush) and about half the time in
the bisection. Python's parts of two trials take turns on the GIL; the kernel releases it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.base import GraspBackend
from softgrasp.envs.rig.iterative_lifting import OracleResult, RunTrials
from softgrasp.envs.rig.trial import GraspOutcome

FIRST_GUESS = "dropped"
"""The hypothetical outcome of the first trial: it starts below the Coulomb estimate."""


class _Unanswered(Exception):
    """The replay asked for a command no trial has answered."""

    def __init__(self, command: float) -> None:
        super().__init__(command)
        self.command = command


def _answered(known: dict[float, GraspOutcome]) -> RunTrials:
    def run(commands: list[float]) -> list[GraspOutcome]:
        for c in commands:
            if c not in known:
                raise _Unanswered(c)
        return [known[c] for c in commands]

    return run


def next_command(search: Callable[[RunTrials], OracleResult],
                 known: dict[float, GraspOutcome]) -> float | None:
    """The first command the search asks for that ``known`` does not answer (None: the
    search ends on the known outcomes)."""
    try:
        search(_answered(known))
    except _Unanswered as missing:
        return missing.command
    return None


def _hypothesis(outcome: str, command: float) -> GraspOutcome:
    """An outcome the search may branch on; the measured fields are unknown (NaN)."""
    nan = math.nan
    return GraspOutcome(outcome, command, "hypothesis", nan, nan, nan, nan, 0.0, nan)


def speculative_search(search: Callable[[RunTrials], OracleResult],
                       run_on: Callable[[GraspBackend, list[float]], list[GraspOutcome]],
                       backend: GraspBackend, spare: GraspBackend) -> OracleResult:
    """``search`` with its trials on ``backend``, and a guess of the next trial on
    ``spare`` beside each (module docstring). Both backends hold one copy."""
    for name, be in (("backend", backend), ("spare", spare)):
        if be.batch_size != 1:
            raise ValueError(f"speculation runs one trial per backend: {name} has"
                             f" batch_size={be.batch_size}")
    if spare is backend:
        raise ValueError("spare must be another backend than backend: the two trials run"
                         " at the same time")
    if ragged.in_lockstep():
        raise RuntimeError("speculation inside lockstep_map: the procedures there already"
                           " share the cores, and a spare trial would step outside the pass")
    known: dict[float, GraspOutcome] = {}
    guess_outcome = FIRST_GUESS
    while (command := next_command(search, known)) is not None:
        guess = next_command(search, {**known, command: _hypothesis(guess_outcome, command)})
        useful = guess is not None and guess != command and guess not in known
        (known[command],), guessed = ragged.beside(
            partial(run_on, backend, [command]), partial(run_on, spare, [guess]) if useful
            else None)
        if guessed is not None:
            (known[guess],) = guessed
        guess_outcome = known[command].outcome
    return search(_answered(known))
