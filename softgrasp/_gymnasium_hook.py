"""Registers softgrasp's envs as soon as gymnasium is imported, so that
``gym.make("SoftGrasp/SqueezeLift-v1")`` works with no import of softgrasp.

Gymnasium 1.x reads no plugin entry points (its 0.x ``gymnasium.envs`` group is gone), so an
installed softgrasp ships ``softgrasp-gymnasium.pth``, which calls :func:`install` when
the interpreter starts. Until gymnasium is imported that costs one finder on
``sys.meta_path`` and imports nothing; afterwards the finder is gone.
"""

from __future__ import annotations

import sys
from importlib.machinery import ModuleSpec
from types import ModuleType

_TARGET = "gymnasium"


def _register() -> None:
    try:
        from softgrasp.registration import register_envs

        register_envs()
    except Exception as exc:  # a broken plugin must not break gymnasium's import
        import warnings

        warnings.warn(f"softgrasp could not register its envs with gymnasium: {exc!r}; "
                      "import softgrasp.envs to register them", stacklevel=2)


class _AfterGymnasium:
    """A meta path finder (only ``find_spec``: importing ``importlib.abc`` at every
    interpreter start is not free) that finds gymnasium with the other finders and
    registers once its module has run."""

    def find_spec(self, fullname: str, path: object = None, target: object = None
                  ) -> ModuleSpec | None:
        if fullname != _TARGET:
            return None
        sys.meta_path.remove(self)  # one shot; the real finders answer from here on
        import importlib.util

        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run_module = spec.loader.exec_module

        def exec_then_register(module: ModuleType) -> None:
            run_module(module)
            _register()

        spec.loader.exec_module = exec_then_register  # type: ignore[method-assign]
        return spec


def install() -> None:
    """Register now if gymnasium is loaded, else when it is."""
    if _TARGET in sys.modules:
        _register()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
