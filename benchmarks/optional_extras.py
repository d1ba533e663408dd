"""What a benchmark says when an optional extra it needs is not installed: one line, before
it measures anything (pyproject.toml's ``[project.optional-dependencies]`` names the extras)."""

from __future__ import annotations

import importlib.util


def missing_extra(module: str, extra: str, needed_for: str) -> str | None:
    """One line naming ``module``, what needs it and how to install it; None when installed.

    ``needed_for`` completes "<module> is not installed (needed for <needed_for>)"."""
    try:
        found = importlib.util.find_spec(module) is not None
    except ValueError:  # a module whose import was undone leaves no spec behind
        found = False
    if found:
        return None
    return (f"{module} is not installed (needed for {needed_for}): pip install -e"
            f" '.[{extra}]', the optional extra of that name")
