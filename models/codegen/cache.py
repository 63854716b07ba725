"""The per-user library cache: its directory and safety checks, cached libraries, loading.

Libraries are named by a hash of the C sources, the compiler's identity, the flags, the
CasADi version and the machine type. Loading a library runs its code, so the directory is
created with mode 0700 and :class:`UnsafeCacheError` refuses a directory or library that is
not owned by the current user or that group/others can write. Each library carries a
record of its cache key, size and content hash (:mod:`~models.codegen.integrity`), checked
before it is loaded: a damaged or replaced library is recompiled with one warning, or, when
it cannot be, :class:`DamagedLibrary` sends the caller to the CasADi VM. A cache directory
that cannot be created (:class:`CacheUnavailable`) does the same.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import stat
import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as cs

from models.errors import InputError, RobotOcpError

from .batch import BatchFunction
from .compiler import DEFAULT_FLAGS, LINK_FLAGS, CompilerUnavailable, _compiler, _compiler_identity
from .integrity import damage
from .sources import _PREFIX, VECTOR_LANES, generate

if TYPE_CHECKING:
    import ctypes


class UnsafeCacheError(RobotOcpError, PermissionError):
    """The cache directory or a cached library could be modified by someone else."""


class CacheUnavailable(CompilerUnavailable):
    """The cache directory cannot be created (the caller falls back to the CasADi VM)."""


class DamagedLibrary(CompilerUnavailable):
    """A cached library failed its integrity check and could not be rebuilt (the caller
    falls back to the CasADi VM)."""


def cache_directory(cache_dir: str | os.PathLike | None = None) -> Path:
    """The compiled-code cache directory.

    Parameters
    ----------
    cache_dir : a directory to use instead of the default (``~`` is expanded).

    Returns
    -------
    pathlib.Path
        ``cache_dir``, else ``$XDG_CACHE_HOME/robot-ocp``, else ``~/.cache/robot-ocp``
        (not created; see :func:`prepare_cache`).
    """
    if cache_dir is not None:
        return Path(cache_dir).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "robot-ocp"


def _check_private(path: Path, kind: str) -> None:
    """Raise UnsafeCacheError unless ``path`` is ours and not writable by group/others."""
    st = os.stat(path) if kind == "directory" else os.lstat(path)
    if kind == "directory" and not stat.S_ISDIR(st.st_mode):
        raise UnsafeCacheError(f"compiled-code cache '{path}' is not a directory")
    if kind == "file" and not stat.S_ISREG(st.st_mode):
        raise UnsafeCacheError(f"compiled library '{path}' is not a regular file (symlink?)")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise UnsafeCacheError(
            f"refusing to use compiled-code cache {kind} '{path}': it is owned by uid "
            f"{st.st_uid}, not by the current user (uid {os.getuid()})"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise UnsafeCacheError(
            f"refusing to use compiled-code cache {kind} '{path}': it is writable by group or "
            f"others (mode {stat.S_IMODE(st.st_mode):o}); run 'chmod go-w {path}'"
        )


def prepare_cache(cache_dir: str | os.PathLike | None = None) -> Path:
    """Create (mode 0700) and check the cache directory.

    Parameters
    ----------
    cache_dir : as for :func:`cache_directory`.

    Returns
    -------
    pathlib.Path
        The directory, which exists and is private to the current user.

    Raises
    ------
    UnsafeCacheError
        The path is not a directory, is owned by another user, or group/others can write it.
    CacheUnavailable
        The directory cannot be created (e.g. ``$XDG_CACHE_HOME`` is a file).
    """
    path = cache_directory(cache_dir)
    if not path.exists():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.mkdir(path, 0o700)
            except FileExistsError:  # another process was faster
                pass
        except OSError as e:  # a file in the way, a read-only or missing file system
            raise CacheUnavailable(
                f"compiled-code cache '{path}' cannot be created: {e.strerror or e}"
                f" ('{e.filename or path.parent}')"
            ) from None
    _check_private(path, "directory")
    return path


def _cached_library(sources: Sequence[str], cache_dir, flags: tuple[str, ...]) -> Path:
    """The cached shared library built from C ``sources``, compiled if it is not there yet
    (keyed by the sources, CasADi version, machine, compiler and flags)."""
    directory = prepare_cache(cache_dir)
    cc = _compiler()
    key = "\n".join(
        [
            cs.__version__,
            platform.machine(),
            _compiler_identity(cc),
            shlex.join(flags),
            shlex.join(LINK_FLAGS),
            *sources,
        ]
    )
    key_hash = hashlib.sha256(key.encode()).digest()
    so_path = directory / f"{_PREFIX}-{key_hash.hex()[:32]}.so"
    # through the package, so that replacing models.codegen._compile takes effect
    compile_ = sys.modules[__package__]._compile
    if not so_path.exists():
        compile_(sources, so_path, cc, flags, key=key_hash)
    _check_private(so_path, "file")
    problem = damage(so_path, key_hash)
    if problem is None:
        return so_path
    try:
        compile_(sources, so_path, cc, flags, key=key_hash)
    except CompilerUnavailable as e:
        raise DamagedLibrary(
            f"cached library '{so_path}' {problem} and cannot be recompiled: {e}"
        ) from None
    _check_private(so_path, "file")
    again = damage(so_path, key_hash)
    if again is not None:
        raise DamagedLibrary(f"cached library '{so_path}' {problem}; recompiled, it {again}")
    warnings.warn(f"cached library '{so_path}' {problem}: recompiled", RuntimeWarning, 2)
    return so_path


def library_path(
    functions: Mapping[str, cs.Function],
    *,
    cache_dir: str | os.PathLike | None = None,
    flags: Sequence[str] | None = None,
) -> Path:
    """Path of the cached library for ``functions``, compiling it if it is not there yet.

    Parameters
    ----------
    functions : name -> CasADi Function (see :func:`~models.codegen.generate`).
    cache_dir : as for :func:`cache_directory`.
    flags : compiler flags (default :data:`DEFAULT_FLAGS`; :data:`LINK_FLAGS` are added).

    Returns
    -------
    pathlib.Path
        The shared library (vector code if the compiler takes it, else plain C).

    Raises
    ------
    CompilerUnavailable
        No working compiler; :class:`CacheUnavailable` for a cache directory that cannot be
        created, :class:`DamagedLibrary` for a damaged library that cannot be rebuilt.
    UnsafeCacheError
        An unsafe cache directory or library.
    InputError
        A flag that is not a string, or a Function that cannot be generated.
    """
    flags = tuple(DEFAULT_FLAGS if flags is None else flags)
    for fl in flags:
        if not isinstance(fl, str):
            raise InputError.of(
                "compile", "flags", f"flags must be strings, got {fl!r}", fl, "strings"
            )
    for lanes in dict.fromkeys((VECTOR_LANES, 0)):  # vector code needs GCC/Clang extensions
        try:
            return _cached_library(generate(functions, lanes=lanes), cache_dir, flags)
        except (CacheUnavailable, DamagedLibrary):
            raise  # not the compiler's fault: plain code would not help
        except CompilerUnavailable:
            if lanes == 0 or not VECTOR_LANES:
                raise  # else try again with plain scalar code
    raise AssertionError("unreachable")  # pragma: no cover


_SOURCES: dict[tuple[str, str], ctypes.CDLL | None] = {}


def load_source(code: str, *, cache_dir: str | os.PathLike | None = None) -> ctypes.CDLL | None:
    """A hand-written C kernel compiled once (cached per user like the generated code, with
    the same safety checks) and loaded with :mod:`ctypes`.

    Parameters
    ----------
    code : the complete C source (compiled with :data:`DEFAULT_FLAGS`).
    cache_dir : as for :func:`cache_directory`.

    Returns
    -------
    ctypes.CDLL or None
        The loaded library, or None without a working C compiler (the caller then uses its
        numpy path). Loaded libraries are remembered per process.

    Raises
    ------
    UnsafeCacheError
        An unsafe cache directory or library.
    """
    import ctypes

    key = (code, str(cache_dir))
    if key not in _SOURCES:
        try:
            path = _cached_library([code], cache_dir, tuple(DEFAULT_FLAGS))
            _SOURCES[key] = ctypes.CDLL(str(path))
        except CompilerUnavailable:
            _SOURCES[key] = None
    return _SOURCES[key]


def compile_functions(
    functions: Mapping[str, cs.Function],
    *,
    cache_dir: str | os.PathLike | None = None,
    flags: Sequence[str] | None = None,
) -> tuple[dict[str, cs.Function], dict[str, BatchFunction]] | None:
    """Compile ``functions`` to C and load them back.

    Parameters
    ----------
    functions : name -> CasADi Function (see :func:`~models.codegen.generate`).
    cache_dir : as for :func:`cache_directory`.
    flags : compiler flags (default :data:`DEFAULT_FLAGS`).

    Returns
    -------
    (externals, batches) or None
        name -> ``casadi.external`` Function with the same inputs and dense outputs, and
        name -> :class:`~models.codegen.BatchFunction`; ``({}, {})`` for no functions;
        ``None`` after one ``RuntimeWarning`` when no working C compiler is available, the
        cache directory cannot be created or a damaged cached library cannot be rebuilt.

    Raises
    ------
    UnsafeCacheError
        An unsafe cache directory or library.
    InputError
        A bad flag or Function name.
    """
    if not functions:
        return {}, {}
    try:
        so_path = library_path(functions, cache_dir=cache_dir, flags=flags)
    except CompilerUnavailable as e:
        warnings.warn(
            f"compiled evaluation unavailable, using the CasADi VM: {e}", RuntimeWarning, 3
        )
        return None
    externals = {name: cs.external(f.name(), str(so_path)) for name, f in functions.items()}
    batches = {
        name: BatchFunction(
            so_path,
            externals[name],
            parallel=f.is_a("SXFunction"),  # pure generated code: safe in several threads
            cost=f.n_instructions(),
        )
        for name, f in functions.items()
    }
    return externals, batches
