"""Compiled evaluation: C code generation with CasADi, a per-user cache and loading.

:func:`compile_functions` generates one C file for a set of CasADi Functions, compiles it
with the system C compiler into a shared library and loads each Function back with
``casadi.external``. For numpy batches the same library holds a plain C loop per Function
(:class:`BatchFunction`): ``Function.map`` over an external Function costs about 140 ns of
bookkeeping per sample, as much as a 6-dof inverse dynamics itself.

The cache
    Libraries live in :func:`cache_directory` (``$XDG_CACHE_HOME/robot-ocp`` or
    ``~/.cache/robot-ocp``), named by a hash of the generated code, the compiler's identity,
    the flags, the CasADi version and the machine type, so a second process (or a second
    ``derive`` of the same robot) loads instead of compiling. A library is compiled under a
    temporary name and renamed into place atomically, so concurrent processes never see a
    half-written file. Loading a library runs its code: the directory is created with mode
    0700, and :class:`UnsafeCacheError` refuses a directory or file that is not owned by the
    current user or that group/others can write. Each library is sealed with a record of
    its cache key, size and SHA-256 (:mod:`~models.codegen.integrity`), checked before it is
    loaded: a truncated, empty or replaced library is recompiled with one warning, or the
    Functions stay on the CasADi VM (also when the cache directory cannot be created).

The default flags are ``-O2`` and no ``-march=native``: a cache in a shared home directory
may be read by machines with different CPUs (the flags are part of the key anyway).
Without a working compiler the Functions stay on the CasADi VM, with one warning.

Batch loops
    Large batches run on several threads (:func:`default_threads`, ``$ROBOT_OCP_THREADS``)
    and straight-line bodies on two samples at a time in vector registers; inputs and
    outputs may be C- or Fortran-ordered. Every sample is evaluated by the same IEEE
    operations, so the results are bit-identical whatever the threads and the layout.
    With vector code on (:data:`VECTOR_LANES`), the loops compute sin and cos with inlined
    fdlibm kernels (within 2 ulp of libm; libm itself beyond |x| = 1e5): batch results may
    then differ from the CasADi VM and from the ``casadi.external`` Functions in the last
    bits.

Modules
    :mod:`~models.codegen.cache` (the cache, :func:`compile_functions`, :func:`load_source`),
    :mod:`~models.codegen.compiler` (finding and running the C compiler),
    :mod:`~models.codegen.integrity` (the record sealed into each library),
    :mod:`~models.codegen.sources` (:func:`generate`; the C templates in ``templates/``),
    :mod:`~models.codegen.vectorise` (vector copies of straight-line bodies) and
    :mod:`~models.codegen.batch` (:class:`BatchFunction`, :func:`default_threads`). Every
    name is imported from here (``from models.codegen import ...``); the tunables
    :data:`MIN_THREAD_WORK` and ``_compile`` are read from this package at call time, so
    setting ``models.codegen.MIN_THREAD_WORK`` takes effect.
"""

from __future__ import annotations

from .batch import MIN_THREAD_WORK, THREADS_ENV, BatchFunction, default_threads
from .cache import (
    CacheUnavailable,
    DamagedLibrary,
    UnsafeCacheError,
    cache_directory,
    compile_functions,
    library_path,
    load_source,
    prepare_cache,
)
from .compiler import DEFAULT_FLAGS, LINK_FLAGS, CompilerUnavailable
from .compiler import _compile as _compile  # looked up here by the cache (replaceable)
from .sources import VECTOR_LANES as VECTOR_LANES
from .sources import generate

__all__ = [
    "DEFAULT_FLAGS",
    "LINK_FLAGS",
    "MIN_THREAD_WORK",
    "THREADS_ENV",
    "BatchFunction",
    "CacheUnavailable",
    "CompilerUnavailable",
    "DamagedLibrary",
    "UnsafeCacheError",
    "cache_directory",
    "compile_functions",
    "default_threads",
    "generate",
    "library_path",
    "load_source",
    "prepare_cache",
]
