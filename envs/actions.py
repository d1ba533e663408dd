"""The action <-> command rule of the envs, public so that learners and evaluation apply
exactly the same one: an action in [-1, 1] is a physical command in [0, command_max]."""

from __future__ import annotations

from typing import Any

import numpy as np


def action_to_command(action: Any, command_max: float) -> Any:
    """Action in [-1, 1] (clipped) → physical command in [0, command_max], N or m.

    Takes a scalar, a NumPy array or a torch tensor (the SB3 agent's pre-training loss
    differentiates through it).
    """
    clipped = action.clamp(-1.0, 1.0) if hasattr(action, "clamp") else np.clip(action, -1.0, 1.0)
    return (clipped + 1.0) / 2.0 * command_max


def command_to_action(command: Any, command_max: float) -> Any:
    """The inverse of :func:`action_to_command` on [0, command_max]."""
    return 2.0 * command / command_max - 1.0
