"""Batch loops from numpy: :class:`BatchFunction` (one compiled loop) and the thread count."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

import casadi as cs
import numpy as np

from models.errors import InputError

from .sources import _PREFIX

#: Environment variable that sets the thread count of batch loops (1 = serial).
THREADS_ENV = "ROBOT_OCP_THREADS"
#: Least work per thread, in CasADi instructions (about 0.1-0.2 ns each compiled): below it
#: a thread costs more to start (tens of µs) than it saves. Read at call time as
#: ``models.codegen.MIN_THREAD_WORK``: set it there to tune.
MIN_THREAD_WORK = 1_500_000
_NONFINITE = 4  # ROCP_NONFINITE of the batch loops: some output entry is NaN or inf


def default_threads() -> int:
    """Threads used by :class:`BatchFunction` for large batches.

    Returns
    -------
    int
        ``$ROBOT_OCP_THREADS`` (:data:`THREADS_ENV`) if set (1 = serial), else the CPUs this
        process may run on (``os.cpu_count()`` where the affinity is unknown); always >= 1.

    Raises
    ------
    InputError
        ``$ROBOT_OCP_THREADS`` is set but not a positive integer.
    """
    env = os.environ.get(THREADS_ENV, "").strip()
    if env:
        message = f"{THREADS_ENV} must be a positive integer, got {env!r}"
        rule = "a positive integer"
        try:
            value = int(env)
        except ValueError:
            raise InputError(message, field=THREADS_ENV, value=env, rule=rule) from None
        if value < 1:
            raise InputError(message, field=THREADS_ENV, value=env, rule=rule)
        return value
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _strided_ok(a: np.ndarray) -> bool:
    """An aligned float64 array whose strides are non-negative whole elements."""
    return (
        a.dtype == np.float64
        and a.flags.aligned
        and all(st >= 0 and st % 8 == 0 for st in a.strides)
    )


class BatchFunction:
    """The compiled batch loop of one Function: numpy (N, size_i) inputs -> (N, nnz_j)
    outputs.

    Inputs of shape (size_i,) are broadcast to every sample (stride 0, no copy); (N, size_i)
    inputs are read in place in any layout (C or Fortran order, strided views). Each
    output is dense and column-major within each sample; a Function with one output
    returns one array, else a list. Calls go through :mod:`ctypes` (which releases the
    GIL); the loop over samples runs in C. Large batches of SX Functions (pure code, no
    shared state) run on ``threads`` threads (default :func:`default_threads`; the caller
    and detached POSIX threads claim chunks of samples from an atomic counter, each thread
    with its own work arrays): a thread is only started for at least
    :data:`MIN_THREAD_WORK` instructions of work, and the result is bit-identical to the
    serial loop, whatever the thread count. Straight-line bodies (no conditionals) also
    have a copy that evaluates :data:`VECTOR_LANES` samples at once in vector registers
    (the same IEEE operations and libm calls per lane, so the same bits).

    Parameters
    ----------
    so_path : the shared library holding ``rocp_batch_<name>`` (see
        :func:`~models.codegen.library_path`).
    f : the Function (its name, input sizes and output shapes are used).
    parallel : whether the loop may run on several threads (pure generated SX code only).
    cost : CasADi instructions per sample (default ``f.n_instructions()``).
    """

    def __init__(
        self,
        so_path: Path,
        f: cs.Function,
        *,
        parallel: bool = True,
        cost: int | None = None,
    ) -> None:
        import ctypes

        lib = ctypes.CDLL(str(so_path))
        self._fn = getattr(lib, f"{_PREFIX}_batch_{f.name()}")
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [
            ctypes.POINTER(ctypes.c_void_p),
            ctypes.POINTER(ctypes.c_longlong),
            ctypes.POINTER(ctypes.c_longlong),
            ctypes.POINTER(ctypes.c_void_p),
            ctypes.POINTER(ctypes.c_longlong),
            ctypes.POINTER(ctypes.c_longlong),
            ctypes.c_longlong,
            ctypes.c_int,
        ]
        self._lib = lib
        self._ctypes = ctypes
        self.name = f.name()
        self.sizes = [f.nnz_in(i) for i in range(f.n_in())]
        self.out_sizes = [f.size1_out(j) * f.size2_out(j) for j in range(f.n_out())]
        self.parallel = bool(parallel)
        #: instructions per sample (decides when a thread pays for itself)
        self.cost = max(1, int(cost if cost is not None else f.n_instructions()))

    def threads_for(self, N: int, threads: int | None = None) -> int:
        """Threads a batch of ``N`` samples would use.

        Parameters
        ----------
        N : number of samples.
        threads : the most threads wanted (default :func:`default_threads`).

        Returns
        -------
        int
            Between 1 and ``min(threads, N)``: one thread per :data:`MIN_THREAD_WORK`
            instructions of work; 1 for a loop that is not ``parallel``.
        """
        if not self.parallel:
            return 1
        want = default_threads() if threads is None else int(threads)
        if want < 1:
            raise InputError.broken(f"{self.name}: threads", threads, "must be >= 1", got=threads)
        # the package's value, so that setting models.codegen.MIN_THREAD_WORK takes effect
        min_work = sys.modules[__package__].MIN_THREAD_WORK
        return max(1, min(want, N, (N * self.cost) // min_work))

    def __call__(
        self, arrays: Sequence[np.ndarray], N: int, *, threads: int | None = None, order: str = "C"
    ) -> np.ndarray | list[np.ndarray]:
        """Outputs for ``N`` samples of ``arrays``.

        Parameters
        ----------
        arrays : one array per input, each (size_i,) (the same for every sample) or
            (N, size_i), float64 in any layout (others are converted).
        N : number of samples.
        threads : the most threads to use (default :func:`default_threads`).
        order : ``"C"`` or ``"F"``: the memory order of the (N, nnz_j) outputs (``"F"``:
            each output element contiguous over the samples).

        Returns
        -------
        numpy.ndarray or list of numpy.ndarray
            The (N, nnz_j) output for a Function with one output, else a list of them.
        """
        outs, _ = self.evaluate(arrays, N, threads=threads, order=order)
        return outs[0] if len(outs) == 1 else outs

    def evaluate(
        self, arrays: Sequence[np.ndarray], N: int, *, threads: int | None = None, order: str = "C"
    ) -> tuple[list[np.ndarray], bool]:
        """Outputs for ``N`` samples of ``arrays``, and whether every output entry is finite.

        The parameters are those of :meth:`__call__`. The C loop scans each chunk of outputs
        for NaN and inf while it is still in cache, so callers need not scan the arrays again.

        Returns
        -------
        outputs : list of numpy.ndarray
            One (N, nnz_j) array per output, in ``order``.
        finite : bool
            Whether no output entry is NaN or inf.

        Raises
        ------
        InputError
            The wrong number of inputs, an input of the wrong shape, or a bad ``order``.
        RuntimeError
            The compiled loop failed (out of memory, or the Function returned an error).
        """
        ct = self._ctypes
        if len(arrays) != len(self.sizes):
            raise InputError(
                f"{self.name}: expected {len(self.sizes)} inputs, got {len(arrays)}",
                field=f"{self.name}: inputs",
                value=len(arrays),
                rule=f"{len(self.sizes)} inputs",
            )
        keep, strides, steps = [], [], []
        for k, (a, size) in enumerate(zip(arrays, self.sizes)):
            a = np.asarray(a, dtype=float)
            if a.ndim == 1 and a.shape[0] == size:
                a = np.ascontiguousarray(a)
                strides.append(0)
                steps.append(1)
            elif a.shape == (N, size):
                if not _strided_ok(a):
                    a = np.ascontiguousarray(a)
                strides.append(a.strides[0] // 8)  # any layout: (N, n) Fortran order too
                steps.append(a.strides[1] // 8 if size > 1 else 1)
            else:
                raise InputError(
                    f"{self.name}: input {k} must be ({size},) or ({N}, {size})",
                    field=f"{self.name}: input {k}",
                    value=a.shape,
                    rule=f"shape ({size},) or ({N}, {size})",
                )
            keep.append(a)
        if order not in ("C", "F"):
            raise InputError(
                f"{self.name}: order must be 'C' or 'F', got {order!r}",
                field=f"{self.name}: order",
                value=order,
                rule="'C' or 'F'",
            )
        # one allocation for all outputs (fewer fresh pages to fault in), carved into views
        flat = np.empty(N * sum(self.out_sizes))
        outs, off = [], 0
        for size in self.out_sizes:
            part = flat[off : off + N * size]
            outs.append(part.reshape(N, size) if order == "C" else part.reshape(size, N).T)
            off += N * size
        ptrs = (ct.c_void_p * len(keep))(*[a.ctypes.data for a in keep])
        st = (ct.c_longlong * len(keep))(*strides)
        sp = (ct.c_longlong * len(keep))(*steps)
        res = (ct.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        ost = (ct.c_longlong * len(outs))(*[o.strides[0] // 8 for o in outs])
        osp = (ct.c_longlong * len(outs))(
            *[o.strides[1] // 8 if o.shape[1] > 1 else 1 for o in outs]
        )
        rc = self._fn(ptrs, st, sp, res, ost, osp, N, self.threads_for(N, threads))
        if rc & ~_NONFINITE:
            raise RuntimeError(f"{self.name}: compiled evaluation failed")
        return outs, not rc & _NONFINITE
