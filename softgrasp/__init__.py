"""softgrasp: a Gymnasium environment and learners for lifting soft 3D objects between two
flat palms with the least squeeze force that holds them.

The rooms, in the order the data flows: ``softgrasp.envs`` (object model, physics, the
rig's procedures, the registered envs, oracle labels), ``softgrasp.agents`` (learning table,
regressors, SB3) and ``softgrasp.experiments`` (settings, command line, scoring, reports).
Importing this package is cheap: the rooms load on first use.
"""

from __future__ import annotations

from types import ModuleType

__version__ = "0.2.0"

_ROOMS = ("envs", "agents", "experiments")

__all__ = ["__version__", *_ROOMS]


def __getattr__(name: str) -> ModuleType:
    # ``softgrasp.envs`` without an explicit import, yet no import cost for the hook that
    # loads this package at interpreter start (softgrasp._gymnasium_hook).
    if name in _ROOMS:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
