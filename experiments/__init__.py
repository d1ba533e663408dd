"""Experiments around the learners: settings, the command line, scoring, baselines, reports
and publishing; ``train`` and ``evaluate`` are the installed commands' bodies.

They need the ``[experiments]`` extra (the learners' torch and SB3, the reports' matplotlib);
the envs alone do not.
"""

import importlib.util

# module -> the extra that installs it
_NEEDS = {"torch": "train", "stable_baselines3": "train", "matplotlib": "report",
          "rich": "report"}
_missing = sorted({extra for module, extra in _NEEDS.items()
                   if importlib.util.find_spec(module) is None})
if _missing:
    raise ImportError(f"softgrasp's experiments need the extra(s) {_missing}: pip install"
                      " 'softgrasp[experiments]' (the envs alone need none)")
