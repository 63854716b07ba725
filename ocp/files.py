"""Writing result files: atomically (a temporary file in the same folder, then a rename,
so that a reader or a rerun never sees half a file) with the permissions an ordinary
``open()`` gives, and the JSON encoding of numpy values."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_write_text", "strict_json"]


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # read once, at import (os.umask is process-wide)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename).
    The file gets the permissions a plain ``open(path, "w")`` would give it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes it private (0600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite_only(obj, path: str, found: dict):
    """``obj`` with each non-finite float replaced by None, its path noted in ``found``."""
    if isinstance(obj, float) and not math.isfinite(obj):
        found[path] = "NaN" if math.isnan(obj) else ("Infinity" if obj > 0 else "-Infinity")
        return None
    if isinstance(obj, dict):
        return {
            k: _finite_only(v, f"{path}.{k}" if path else str(k), found) for k, v in obj.items()
        }
    if isinstance(obj, list):
        return [_finite_only(v, f"{path}[{i}]", found) for i, v in enumerate(obj)]
    return obj


def strict_json(obj: dict, *, indent: int | None = 2) -> str:
    """``obj`` (a dict; numpy values allowed) as strict JSON (RFC 8259), which has no
    Infinity or NaN: each non-finite number is written as null, and the dict gains
    ``"non_finite"``, {path: "Infinity" | "-Infinity" | "NaN"} of what each null stood
    for (path as ``a.b[2]``), when there is any."""
    plain = json.loads(json.dumps(obj, default=_json_default))
    found: dict[str, str] = {}
    clean = _finite_only(plain, "", found)
    if found:
        clean["non_finite"] = found
    return json.dumps(clean, indent=indent, allow_nan=False)
