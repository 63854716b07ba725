"""The system C compiler: finding it, its identity (part of the cache key), flags, compiling.

The compiler is ``$CC`` (default ``cc``, looked up on ``PATH``); :class:`CompilerUnavailable`
says it is missing, does not run or fails, and callers then fall back to the CasADi VM.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

from models.errors import RobotOcpError

from .integrity import seal

#: Compiler flags used unless ``flags=`` is given (:data:`LINK_FLAGS` are always added).
DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)
#: Flags always added when building a library (part of the cache key). No fused
#: multiply-add contraction: scalar and vector copies then round alike on every target.
LINK_FLAGS: tuple[str, ...] = ("-fPIC", "-shared", "-pthread", "-ffp-contract=off")


class CompilerUnavailable(RobotOcpError, RuntimeError):
    """No working C compiler (the caller falls back to the CasADi VM)."""


def _compiler() -> str:
    """The C compiler command (``$CC`` or ``cc``, its executable resolved on ``PATH``)."""
    cc = os.environ.get("CC", "cc")
    parts = shlex.split(cc) or ["cc"]
    exe = shutil.which(parts[0])
    if exe is None:
        raise CompilerUnavailable(f"no C compiler found (tried '{parts[0]}'; set CC to choose one)")
    return shlex.join([exe, *parts[1:]])


@lru_cache(maxsize=8)
def _compiler_identity(cc: str) -> str:
    """The first line of ``cc --version`` (part of the cache key)."""
    try:
        out = subprocess.run(
            [*shlex.split(cc), "--version"], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError) as e:
        raise CompilerUnavailable(f"C compiler '{cc}' does not run: {e}") from None
    return (out.stdout or out.stderr).splitlines()[0] if (out.stdout or out.stderr) else cc


def _compile(
    sources: Sequence[str], so_path: Path, cc: str, flags: Sequence[str], *, key: bytes
) -> None:
    """Compile C ``sources`` into the shared library ``so_path`` (mode 0700).

    The sources and the library are written under temporary names in the library's
    directory; the library is sealed with its record for cache ``key`` (32 bytes, see
    :mod:`~models.codegen.integrity`) and renamed into place atomically: concurrent
    processes see the old file or the new one, never a half-written one.
    """
    directory = so_path.parent
    c_files = []
    so_fd, so_tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".so", dir=directory)
    os.close(so_fd)
    try:
        for code in sources:
            fd, c_tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".c", dir=directory)
            c_files.append(c_tmp)
            with os.fdopen(fd, "w") as fh:
                fh.write(code)
        cmd = [*shlex.split(cc), *flags, *LINK_FLAGS, *c_files, "-o", so_tmp, "-lm"]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.SubprocessError) as e:
            raise CompilerUnavailable(f"C compiler '{cc}' failed to run: {e}") from None
        if res.returncode != 0:
            tail = "\n".join(res.stderr.strip().splitlines()[-8:])
            raise CompilerUnavailable(
                f"C compiler failed (exit {res.returncode}): {shlex.join(cmd)}\n{tail}"
            )
        seal(Path(so_tmp), key)
        os.chmod(so_tmp, 0o700)
        os.replace(so_tmp, so_path)  # atomic: readers see the old file or the new one
    finally:
        for tmp in (*c_files, so_tmp):
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
