"""Atomic file writing: a temporary file in the same folder, then a rename.

A reader (or a run resumed after Ctrl-C) never sees a half-written file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def _file_mode() -> int:
    """The mode ``open()`` would give a new file (0o666 less the umask), e.g. 0o644."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; create the parent folder if needed. The file
    gets the usual permissions (mkstemp's temporary files are private, 0o600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    return atomic_write_bytes(path, text.encode())


def strict_json(data: Any) -> Any:
    """``data`` with NumPy scalars and arrays made plain and every non-finite float (NaN,
    inf) made ``None``: what strict JSON can hold (readers map ``None`` back)."""
    if isinstance(data, dict):
        return {str(k): strict_json(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [strict_json(v) for v in data]
    if isinstance(data, np.ndarray):
        return strict_json(data.tolist())
    if isinstance(data, (bool, np.bool_)):
        return bool(data)
    if isinstance(data, (int, np.integer)):
        return int(data)
    if isinstance(data, (float, np.floating)):
        return float(data) if math.isfinite(data) else None
    return data


def atomic_write_json(path: str | Path, data: Any, indent: int | None = 1) -> Path:
    """:func:`strict_json` of ``data`` as JSON (no NaN, no Infinity), written atomically."""
    return atomic_write_text(path, json.dumps(strict_json(data), indent=indent,
                                              allow_nan=False))


def read_json(path: str | Path, what: str) -> Any:
    """The JSON in ``path``; ``ValueError`` naming ``what`` and the file when it cannot be
    read or does not parse (a truncated or corrupt save)."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{what} {path} cannot be read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {path} is not valid JSON (corrupt?): {exc}") from exc
