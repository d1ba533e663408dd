"""The start every procedure shares on one object, simulated once and then restored.

Every procedure starts the same way on the same object: ``reset`` (the static sag, then
``settle_s`` simulated) and, for most, closing the palms to touch at the same speed (one
``squeeze_gap`` and one ``advance``). An env episode resets three times on its object (the
two probes and the grasp), an oracle label once per trial (14 on the 125-particle cube),
and each time the kernel recomputes the same states. The kernel is deterministic, so the
same commands from the same state give the same state, bit for bit: :class:`PrefixMemo`
keeps the state after the reset and after each of the first ``max_advances`` advances
that follow only ``squeeze_gap`` commands, keyed by those commands (their exact values),
and restores a copy instead of simulating again. Any other command ends the prefix until
the next reset. One object's entries are kept at a time (a new lattice clears them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.physics.particles.settings import same_lattice

# ParticleBackend's attributes that change as it runs: the kernel's groups (named tuples of
# arrays and scalars) and the scalars beside them. Every one is saved and restored.
_GROUPS = ("_state", "_springs", "_env", "_anchors", "_palms", "_lift", "_sensing", "_limits")
_SCALARS = ("_steps", "_lateral", "_extent")
# Displacement-mode trials close to a gap of their own: one entry each, so cap the count.
MAX_ENTRIES = 64


def _copied(group: tuple) -> tuple:
    return type(group)(*(v.copy() if isinstance(v, np.ndarray) else v for v in group))


class PrefixMemo:
    """The states after a reset and after its first advances (module docstring)."""

    def __init__(self, enabled: bool = True, max_advances: int = 2) -> None:
        self.enabled = enabled
        self.max_advances = max_advances
        self._lattice: Lattice | None = None
        self._key: tuple = ()
        self._entries: dict[tuple, dict[str, Any]] = {}
        self._log: tuple | None = None

    def reset(self, backend: Any, lattice: Lattice, key: tuple) -> bool:
        """At ``backend.reset``, once its time step is chosen: restore the settled state of
        this lattice if one is kept (True), else forget other objects' states (False; call
        :meth:`settled` after the settle). ``key``: what besides the lattice sets it."""
        self._log = None
        if not self.enabled:
            return False
        if (self._lattice is None or key != self._key
                or not (lattice is self._lattice or same_lattice(lattice, self._lattice))):
            self._lattice, self._key, self._entries = lattice, key, {}
        if ("reset",) in self._entries:
            self._log = ("reset",)
            self._restore(backend)
            return True
        return False

    def settled(self, backend: Any) -> None:
        if self.enabled:
            self._log = ("reset",)
            self._store(backend)

    def command(self, item: tuple) -> None:
        """A ``squeeze_gap`` (its exact arguments): part of the prefix."""
        if self._log is not None:
            self._log += (item,)

    def end(self) -> None:
        """Any other command: the prefix ends here."""
        self._log = None

    def replay(self, backend: Any, n_steps: int) -> bool:
        """Before an advance by ``n_steps``: True when its end state was restored."""
        if self._log is None:
            return False
        self._log += (("advance", n_steps),)
        if sum(item[0] == "advance" for item in self._log) > self.max_advances:
            self._log = None
            return False
        if self._log in self._entries:
            self._restore(backend)
            return True
        return False

    def advanced(self, backend: Any) -> None:
        """After that advance ran: keep its state."""
        if self._log is not None and len(self._entries) < MAX_ENTRIES:
            self._store(backend)

    def _store(self, backend: Any) -> None:
        self._entries[self._log] = {
            **{name: _copied(getattr(backend, name)) for name in _GROUPS},
            **{name: getattr(backend, name) for name in _SCALARS}}

    def _restore(self, backend: Any) -> None:
        entry = self._entries[self._log]
        for name in _GROUPS:
            setattr(backend, name, _copied(entry[name]))
        for name in _SCALARS:
            setattr(backend, name, entry[name])
