"""setuptools' hook for the one file pyproject.toml cannot place: ``softgrasp-gymnasium.pth``
at the top of site-packages, which registers the envs when gymnasium is imported
(``softgrasp/_gymnasium_hook.py``), in a wheel and in an editable install alike.
Everything else is in pyproject.toml."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from setuptools import setup
from setuptools.command.build_py import build_py

PTH = "softgrasp-gymnasium.pth"
PTH_SOURCE = Path(__file__).resolve().parent / "softgrasp" / PTH


class BuildWithPth(build_py):
    """A regular build, plus the .pth at the top of the wheel."""

    def run(self) -> None:
        super().run()
        if not self.editable_mode:
            self.copy_file(str(PTH_SOURCE), str(Path(self.build_lib) / PTH))

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        return outputs if self.editable_mode else [*outputs, str(Path(self.build_lib) / PTH)]


cmdclass: dict[str, Any] = {"build_py": BuildWithPth}

try:  # setuptools >= 64 (PEP 660); the strategy writes the editable wheel's files
    from setuptools.command.editable_wheel import editable_wheel
except ImportError:  # pragma: no cover - an old setuptools has no editable wheels
    editable_wheel = None

if editable_wheel is not None and hasattr(editable_wheel, "_select_strategy"):

    class _WithPth:
        """Wraps setuptools' editable strategy: its files, then the .pth beside them."""

        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def __call__(self, wheel: Any, files: list[str], mapping: Any) -> object:
            result = self.inner(wheel, files, mapping)
            wheel.writestr(PTH, PTH_SOURCE.read_bytes())
            return result

        def __enter__(self) -> _WithPth:
            self.inner.__enter__()
            return self

        def __exit__(self, *exc: object) -> None:
            self.inner.__exit__(*exc)

    class EditableWithPth(editable_wheel):
        def _select_strategy(self, *args: Any, **kwargs: Any) -> Any:
            return _WithPth(super()._select_strategy(*args, **kwargs))

    cmdclass["editable_wheel"] = EditableWithPth

setup(cmdclass=cmdclass)
