"""What train.py and evaluate.py share on the command line: checked numbers and one-line
errors.

A user's mistake (a bad flag, a bad config value, a wrong path) is reported as one line
naming the field and what is allowed, before any work starts; ``--debug`` shows the
traceback instead. Errors after the start are bugs and keep their traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from softgrasp.envs.labels.executors import (
    DEFAULT_EXECUTOR,
    DEFAULT_RAY_ADDRESS,
    EXECUTORS,
    ExecutorSettings,
)

T = TypeVar("T")


class UsageError(Exception):
    """A mistake in what the user asked for (printed as one line)."""


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"{value} is below the allowed minimum {low}")
    return value


def backend_name(text: str) -> str:
    """argparse type: one of the physics backends (``softgrasp.envs.physics.BACKENDS``)."""
    from softgrasp.envs.physics import BACKENDS

    if text not in BACKENDS:
        raise argparse.ArgumentTypeError(f"{text!r} is unknown; allowed: {BACKENDS}")
    return text


def executor_kind(text: str) -> str:
    """argparse type: one of ``EXECUTORS``."""
    if text not in EXECUTORS:
        raise argparse.ArgumentTypeError(f"{text!r} is unknown; allowed: {EXECUTORS}")
    return text


def add_executor_flags(parser: argparse.ArgumentParser) -> None:
    """``--executor`` and ``--ray-address`` (docs/ray.md)."""
    parser.add_argument("--executor", type=executor_kind, default=DEFAULT_EXECUTOR,
                        help=f"where the parallel jobs run: {' or '.join(EXECUTORS)} (default"
                             f" {DEFAULT_EXECUTOR}: --workers processes here; ray: Ray tasks, and"
                             " SB3's training envs in Ray actors; pip install -e '.[ray]')")
    parser.add_argument("--ray-address", default=DEFAULT_RAY_ADDRESS,
                        help="with --executor ray: auto (a running cluster), local (a new"
                             " instance of --workers CPUs), HOST:PORT or ray://HOST:PORT"
                             f" (default {DEFAULT_RAY_ADDRESS})")


def executor_settings(args: argparse.Namespace) -> ExecutorSettings:
    """The checked executor of ``add_executor_flags``'s flags (ValueError names a bad one);
    for Ray, also that Ray is installed."""
    settings = ExecutorSettings(args.executor, args.ray_address)
    if settings.kind == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise UsageError("--executor ray needs Ray: pip install -e '.[ray]'")
    return settings


def check_writable(path: Path, what: str) -> None:
    """Raise :class:`UsageError` unless this process can create ``path`` as a directory, or
    write in it where it exists (``what`` names it, e.g. "--out"). Nothing is created."""
    path = Path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{what} {path}: {existing} is a file, not a directory")
    # os.access also answers EROFS (a read-only file system), which root meets too.
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "it is" if existing == path else f"{existing} is"
        raise UsageError(f"{what} {path} cannot be written: {where} not writable for this"
                         f" user; choose a directory you can write to")


# Libraries whose INFO chatter (matplotlib's font cache, ...) is no news to a user.
_QUIET_LOGGERS = ("matplotlib", "PIL", "numba")


def setup_logging() -> None:
    """INFO lines of our own, warnings only from libraries."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in _QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)


def add_debug_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of a user error instead of one line")


def checked(prog: str, debug: bool, prepare: Callable[[], T]) -> T:
    """``prepare()``, with a user error (UsageError, ValueError, OSError) turned into one
    line on stderr and exit status 2, unless ``debug``."""
    try:
        return prepare()
    except (UsageError, ValueError, OSError) as exc:
        if debug:
            raise
        message = " ".join(str(exc).split())  # YAML errors span lines: one line here
        print(f"{prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2) from None
