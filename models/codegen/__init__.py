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
    current user or that group/others can write.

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
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shlex
import shutil
import stat
import subprocess
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

#: Compiler flags used unless ``flags=`` is given (:data:`LINK_FLAGS` are always added).
DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)
#: Flags always added when building a library (part of the cache key). No fused
#: multiply-add contraction: scalar and vector copies then round alike on every target.
LINK_FLAGS: tuple[str, ...] = ("-fPIC", "-shared", "-pthread", "-ffp-contract=off")
#: Environment variable that sets the thread count of batch loops (1 = serial).
THREADS_ENV = "ROBOT_OCP_THREADS"
#: Least work per thread, in CasADi instructions (about 0.1-0.2 ns each compiled): below it
#: a thread costs more to start (tens of µs) than it saves.
MIN_THREAD_WORK = 1_500_000
_PREFIX = "rocp"


class UnsafeCacheError(PermissionError):
    """The cache directory or a cached library could be modified by someone else."""


class CompilerUnavailable(RuntimeError):
    """No working C compiler (the caller falls back to the CasADi VM)."""


def cache_directory(cache_dir: str | os.PathLike | None = None) -> Path:
    """The compiled-code cache directory: ``cache_dir`` or the per-user default."""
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
    """Create (mode 0700) and check the cache directory; return its path."""
    path = cache_directory(cache_dir)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:  # another process was faster
            pass
    _check_private(path, "directory")
    return path


def _compiler() -> str:
    cc = os.environ.get("CC", "cc")
    parts = shlex.split(cc) or ["cc"]
    exe = shutil.which(parts[0])
    if exe is None:
        raise CompilerUnavailable(f"no C compiler found (tried '{parts[0]}'; set CC to choose one)")
    return shlex.join([exe, *parts[1:]])


@lru_cache(maxsize=8)
def _compiler_identity(cc: str) -> str:
    try:
        out = subprocess.run(
            [*shlex.split(cc), "--version"], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError) as e:
        raise CompilerUnavailable(f"C compiler '{cc}' does not run: {e}") from None
    return (out.stdout or out.stderr).splitlines()[0] if (out.stdout or out.stderr) else cc


def _dense(f: cs.Function) -> cs.Function:
    """``f`` with dense outputs (structural zeros written as zeros), for plain C buffers."""
    if all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
        return f
    ins = [cs.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = [cs.densify(o) for o in f.call(ins)]
    return cs.Function(f.name(), ins, outs, f.name_in(), f.name_out(), {"cse": True})


_BATCH_HEADER = """
/* robot-ocp batch loops: N samples; element e of input i of sample k at
   in[i][k*in_stride[i] + e*in_step[i]], of output j at out[j][k*out_stride[j] + e*out_step[j]].
   With n_threads > 1 the samples are cut into chunks that the calling thread and
   n_threads - 1 POSIX threads claim one at a time (an atomic counter), each thread with
   its own work arrays. The caller waits only for chunks that another thread has claimed,
   so a thread that the system is slow to start costs nothing; every sample is computed
   by the same code, so the result does not depend on the thread count. */
#include <stdlib.h>
#include <string.h>
#if !defined(_WIN32) || defined(__MINGW32__)
#include <pthread.h>
#include <sched.h>
#define ROCP_THREADS 1
#endif
#define ROCP_MAX_THREADS 64
#define ROCP_MIN_CHUNK 64
#define ROCP_REDO 3 /* a vector body's "evaluate these samples on the scalar code" */
#define ROCP_NONFINITE 4 /* some output entry is NaN or inf: reported, not an error */
{vector_type}
typedef struct {
  const casadi_real* const* in;
  const long long* in_stride;
  const long long* in_step;
  casadi_real* const* out;
  const long long* out_stride;
  const long long* out_step;
  long long N, chunk, n_chunks;
  long long next, done; /* atomic */
  int flag, refs;       /* atomic */
} rocp_job;

static int rocp_claim(rocp_job* job, long long* k0, long long* k1) {
  long long c = __atomic_fetch_add(&job->next, 1, __ATOMIC_ACQ_REL);
  if (c >= job->n_chunks) return 0;
  *k0 = c * job->chunk;
  *k1 = *k0 + job->chunk < job->N ? *k0 + job->chunk : job->N;
  return 1;
}

static void rocp_done(rocp_job* job, int flag) {
  if (flag) __atomic_fetch_or(&job->flag, flag, __ATOMIC_RELAXED);
  __atomic_fetch_add(&job->done, 1, __ATOMIC_RELEASE);
}

/* ROCP_NONFINITE if an entry of outputs 0 .. n_out-1 of samples k0 .. k1-1 is NaN or inf
   (exponent bits all ones: adding one to the exponent field then carries into the sign
   bit). Integer operations only, run on each chunk while it is still in cache. */
static int rocp_scan(const rocp_job* job, const long long* out_size, int n_out, long long k0,
                     long long k1) {
  const unsigned long long exp_mask = 0x7ff0000000000000ULL, exp_one = 0x0010000000000000ULL;
  unsigned long long acc = 0, b;
  long long e, k;
  int i;
  for (i = 0; i < n_out; ++i) {
    const long long st = job->out_stride[i], sp = job->out_step[i];
    for (e = 0; e < out_size[i]; ++e) {
      const casadi_real* y = job->out[i] + e * sp;
      if (st == 1) {
        for (k = k0; k < k1; ++k) {
          memcpy(&b, y + k, sizeof b);
          acc |= (b & exp_mask) + exp_one;
        }
      } else {
        for (k = k0; k < k1; ++k) {
          memcpy(&b, y + k * st, sizeof b);
          acc |= (b & exp_mask) + exp_one;
        }
      }
    }
  }
  return (acc >> 63) ? ROCP_NONFINITE : 0;
}

static void rocp_release(rocp_job* job) {
  if (__atomic_sub_fetch(&job->refs, 1, __ATOMIC_ACQ_REL) == 0) free(job);
}

static int rocp_parallel(void* (*work)(void*), void* (*thread)(void*),
    const casadi_real* const* in, const long long* in_stride, const long long* in_step,
    casadi_real* const* out, const long long* out_stride, const long long* out_step,
    long long N, int n_threads) {
  int t, flag;
  rocp_job* job;
  if (N <= 0) return 0;
  job = (rocp_job*) malloc(sizeof(rocp_job));
  if (!job) return 2;
  if (n_threads > ROCP_MAX_THREADS) n_threads = ROCP_MAX_THREADS;
  if (n_threads < 1) n_threads = 1;
#ifndef ROCP_THREADS
  n_threads = 1;
#endif
  job->in = in;
  job->in_stride = in_stride;
  job->in_step = in_step;
  job->out = out;
  job->out_stride = out_stride;
  job->out_step = out_step;
  job->N = N;
  job->chunk = N / (8 * (long long) n_threads); /* serial too: each chunk scanned in cache */
  if (job->chunk < ROCP_MIN_CHUNK) job->chunk = ROCP_MIN_CHUNK;
  job->n_chunks = (N + job->chunk - 1) / job->chunk;
  job->next = job->done = 0;
  job->flag = 0;
  job->refs = 1;
#ifdef ROCP_THREADS
  if (job->n_chunks > 1) {
    pthread_attr_t attr;
    pthread_t th;
    pthread_attr_init(&attr);
    pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
    for (t = 1; t < n_threads; ++t) {
      __atomic_add_fetch(&job->refs, 1, __ATOMIC_ACQ_REL);
      if (pthread_create(&th, &attr, thread, job) != 0) rocp_release(job);
    }
    pthread_attr_destroy(&attr);
  }
#else
  (void) thread;
#endif
  work(job);
  while (__atomic_load_n(&job->done, __ATOMIC_ACQUIRE) < job->n_chunks) {
#ifdef ROCP_THREADS
    sched_yield();
#endif
  }
  flag = __atomic_load_n(&job->flag, __ATOMIC_ACQUIRE);
  rocp_release(job);
  return flag;
}
"""

_BATCH = """
int {fast}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);{vector_decl}

typedef struct {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int* iw;
  casadi_real* w;
  casadi_real* gathered;
  casadi_real* scattered;
}} {prefix}_ws_{name};

static const long long {prefix}_in_size_{name}[{n_in}] = {{{in_sizes}}};
static const long long {prefix}_out_size_{name}[{n_out}] = {{{out_sizes}}};

/* sample k on the scalar code; 0 on success */
static int {prefix}_one_{name}(rocp_job* job, {prefix}_ws_{name}* ws, long long k) {{
  const long long* in_size = {prefix}_in_size_{name};
  const long long* out_size = {prefix}_out_size_{name};
  casadi_real* g = ws->gathered;
  long long e;
  int i, flag;
  for (i = 0; i < {n_in}; ++i) {{
    const casadi_real* x = job->in[i] + k * job->in_stride[i];
    if (job->in_step[i] == 1) {{
      ws->arg[i] = x;
    }} else {{
      for (e = 0; e < in_size[i]; ++e) g[e] = x[e * job->in_step[i]];
      ws->arg[i] = g;
    }}
    g += in_size[i];
  }}
  g = ws->scattered;
  for (i = 0; i < {n_out}; ++i) {{
    ws->res[i] = job->out_step[i] == 1 ? job->out[i] + k * job->out_stride[i] : g;
    g += out_size[i];
  }}
  flag = {fast}(ws->arg, ws->res, ws->iw, ws->w, 0) ? 1 : 0;
  for (i = 0; i < {n_out}; ++i) {{
    if (job->out_step[i] != 1) {{
      casadi_real* y = job->out[i] + k * job->out_stride[i];
      for (e = 0; e < out_size[i]; ++e) y[e * job->out_step[i]] = ws->res[i][e];
    }}
  }}
  return flag;
}}

static void* {prefix}_work_{name}(void* p) {{
  rocp_job* job = (rocp_job*) p;
  {prefix}_ws_{name} ws;
  long long k, k0, k1;
  int i, flag = 0;
  ws.iw = (casadi_int*) malloc(sizeof(casadi_int) * {sz_iw});
  ws.w = (casadi_real*) malloc(sizeof(casadi_real) * {sz_w});
  ws.gathered = (casadi_real*) malloc(sizeof(casadi_real) * {n_in_total});
  ws.scattered = (casadi_real*) malloc(sizeof(casadi_real) * {n_out_total});
  if (!ws.iw || !ws.w || !ws.gathered || !ws.scattered) flag = 2;
  for (i = 0; i < {sz_arg}; ++i) ws.arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) ws.res[i] = 0;
  while (rocp_claim(job, &k0, &k1)) {{
    k = k0;{vector_block}
    for (; k < k1 && !flag; ++k) flag = {prefix}_one_{name}(job, &ws, k);
    rocp_done(job, flag ? flag : rocp_scan(job, {prefix}_out_size_{name}, {n_out}, k0, k1));
  }}
  free(ws.iw);
  free(ws.w);
  free(ws.gathered);
  free(ws.scattered);
  return 0;
}}

static void* {prefix}_thread_{name}(void* p) {{
  {prefix}_work_{name}(p);
  rocp_release((rocp_job*) p);
  return 0;
}}

CASADI_SYMBOL_EXPORT int {prefix}_batch_{name}(const casadi_real* const* in,
    const long long* in_stride, const long long* in_step, casadi_real* const* out,
    const long long* out_stride, const long long* out_step, long long N, int n_threads) {{
  return rocp_parallel({prefix}_work_{name}, {prefix}_thread_{name}, in, in_stride, in_step,
                       out, out_stride, out_step, N, n_threads);
}}
"""

_TRIG_BODY = r"""
#define ROCP_INLINE static inline __attribute__((always_inline))
#define ROCP_RND 6755399441055744.0 /* 1.5 * 2^52: (x + RND) - RND rounds x to an integer */
#define ROCP_TRIG_MAX 1e5
#define ROCP_TRIG_TINY 7.450580596923828125e-9 /* 2^-27: sin x = x, cos x = 1 */
#define ROCP_SINCOS_BODY                                                                   \
  n = (x * 6.36619772367581382433e-01 + ROCP_RND) - ROCP_RND;                              \
  r = ((x - n * 1.57079632673412561417e+00) - n * 6.07710050630396597660e-11)              \
      - n * 2.02226624879595063154e-21;                                                    \
  z = r * r;                                                                               \
  v = z * r;                                                                               \
  s = r + v * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03 + z *        \
      (-1.98412698298579493134e-04 + z * (2.75573137070700676789e-06 + z *                 \
      (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))));                  \
  g = z * (4.16666666666666019037e-02 + z * (-1.38888888888741095749e-03 + z *            \
      (2.48015872894767294178e-05 + z * (-2.75573143513906633035e-07 + z *                 \
      (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))));                  \
  h = 0.5 * z;                                                                             \
  w = 1.0 - h;                                                                             \
  c = w + (((1.0 - w) - h) + z * g);                                                       \
  hn = n * 0.5;                                                                            \
  odd = hn != (hn + ROCP_RND) - ROCP_RND;                             /* n odd */          \
  f = ((hn - 0.25) + ROCP_RND) - ROCP_RND;                            /* floor(n/2) */     \
  f = f * 0.5;                                                                             \
  negs = f != (f + ROCP_RND) - ROCP_RND;                              /* n mod 4 >= 2 */   \
  f = ((((n + 1.0) * 0.5) - 0.25) + ROCP_RND) - ROCP_RND;             /* floor((n+1)/2) */ \
  f = f * 0.5;                                                                             \
  negc = f != (f + ROCP_RND) - ROCP_RND;                              /* n mod 4 in 1,2 */

/* sin and cos: Cody-Waite reduction modulo pi/2 and the fdlibm kernels (within 2 ulp of
   libm for |x| <= 1e5; libm itself beyond, and for NaN and inf). The scalar and vector
   versions perform the same IEEE operations in the same order: the same bits. */
ROCP_INLINE void rocp_ssincos(double x, double* ps, double* pc) {
  double n, r, z, v, s, c, g, h, w, hn, f, a, b;
  int odd, negs, negc;
  ROCP_SINCOS_BODY
  a = odd ? c : s;
  b = odd ? s : c;
  a = negs ? -a : a;
  b = negc ? -b : b;
  a = fabs(x) < ROCP_TRIG_TINY ? x : a;
  b = fabs(x) < ROCP_TRIG_TINY ? 1.0 : b;
  if (!(fabs(x) <= ROCP_TRIG_MAX)) {
    a = sin(x);
    b = cos(x);
  }
  *ps = a;
  *pc = b;
}
ROCP_INLINE double rocp_ssin(double x) { double s, c; rocp_ssincos(x, &s, &c); return s; }
ROCP_INLINE double rocp_scos(double x) { double s, c; rocp_ssincos(x, &s, &c); return c; }

ROCP_INLINE rocp_v rocp_vsel(rocp_vi m, rocp_v a, rocp_v b) {
  return (rocp_v) ((m & (rocp_vi) a) | (~m & (rocp_vi) b));
}
/* Lanes beyond ROCP_TRIG_MAX (or NaN, inf) are flagged in *big, with no branch: the vector
   body then returns ROCP_REDO, and the batch loop evaluates those samples again with the
   scalar code (which takes libm there). */
ROCP_INLINE void rocp_vsincos(rocp_v x, rocp_v* ps, rocp_v* pc, rocp_vi* big) {
  const rocp_vi sign = ((rocp_vi) {0}) + (-0x7fffffffffffffffLL - 1);
  rocp_v n, r, z, v, s, c, g, h, w, hn, f, a, b, ax;
  rocp_vi odd, negs, negc, tiny;
  ROCP_SINCOS_BODY
  a = rocp_vsel(odd, c, s);
  b = rocp_vsel(odd, s, c);
  a = (rocp_v) ((rocp_vi) a ^ (negs & sign));
  b = (rocp_v) ((rocp_vi) b ^ (negc & sign));
  ax = (rocp_v) ((rocp_vi) x & ~sign);
  tiny = ax < ROCP_TRIG_TINY;
  *ps = rocp_vsel(tiny, x, a);
  *pc = rocp_vsel(tiny, ROCP_SPLAT(1.0), b);
  *big |= ~(ax <= ROCP_TRIG_MAX);
}
ROCP_INLINE rocp_v rocp_vsin_(rocp_v x, rocp_vi* big) {
  rocp_v s, c;
  rocp_vsincos(x, &s, &c, big);
  return s;
}
ROCP_INLINE rocp_v rocp_vcos_(rocp_v x, rocp_vi* big) {
  rocp_v s, c;
  rocp_vsincos(x, &s, &c, big);
  return c;
}
#define rocp_vsin(x) rocp_vsin_(x, &rocp_big)
#define rocp_vcos(x) rocp_vcos_(x, &rocp_big)
#define ROCP_REDO 3
"""

#: Samples evaluated together by the vectorised copy of a Function (0: no vector code): one
#: AVX2 register on x86-64 (the clone chosen at load time), two SSE or NEON registers else.
VECTOR_LANES = 4

_VECTOR_TYPE = """
#define ROCP_LANES {lanes}
typedef double rocp_v __attribute__((vector_size({nbytes})));
"""

# The fast (batch-loop) file, when vectorised: vector types, splat, and sin/cos of its own
# (the same IEEE operations for a scalar and for each lane, so every sample gets the same
# bits whichever path evaluates it). Inserted after CasADi's ``#include <math.h>``.
_TRIG = (
    """
#define ROCP_LANES {lanes}
typedef double rocp_v __attribute__((vector_size({nbytes})));
typedef long long rocp_vi __attribute__((vector_size({nbytes})));
#define ROCP_SPLAT(c) ((c) - ((rocp_v) {{0}})) /* keeps the sign of -0.0 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__)
#define ROCP_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define ROCP_CLONES
#endif
"""
    + _TRIG_BODY.replace("{", "{{").replace("}", "}}")
    + """
#define sin(x) rocp_ssin(x)
#define cos(x) rocp_scos(x)
"""
)

_VECTOR_DECL = """
int {vec}(const casadi_real* const* in, const long long* in_stride, const long long* in_step,
    casadi_real* const* out, const long long* out_stride, const long long* out_step, long long k);"""

# samples k .. k+L-1 in the lanes of one vector
_VECTOR_BLOCK = """
    for (; k + ROCP_LANES <= k1 && !flag; k += ROCP_LANES) {{
      int rc = {vec}(job->in, job->in_stride, job->in_step, job->out, job->out_stride,
                     job->out_step, k);
      if (rc == ROCP_REDO) {{ /* a lane beyond the fast sin/cos: these samples on scalar code */
        long long j;
        for (j = k; j < k + ROCP_LANES && !flag; ++j) flag = {prefix}_one_{name}(job, &ws, j);
      }} else if (rc) {{
        flag = 1;
      }}
    }}"""

# Functions a vectorised body may call, applied lane by lane (the same scalar calls as the
# scalar code, so the results are the same to the bit); casadi_sq is x*x on the vector.
_LANE_UNARY = {
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "sinh",
    "cosh",
    "tanh",
    "asinh",
    "acosh",
    "atanh",
    "exp",
    "log",
    "log10",
    "log1p",
    "expm1",
    "sqrt",
    "cbrt",
    "floor",
    "ceil",
    "round",
    "trunc",
    "erf",
    "fabs",
    "casadi_fabs",
    "casadi_sign",
}
_LANE_BINARY = {"atan2", "pow", "fmod", "fmin", "fmax", "copysign", "casadi_fmin", "casadi_fmax"}
_TOKEN = re.compile(
    r"\s*(?:(?P<arg>arg\[\d+\]\[\d+\])|(?P<var>a\d+)\b(?!\()"
    r"|(?P<num>\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)(?![\w.])|(?P<fn>[A-Za-z_]\w*)\(|(?P<op>[-+*/(),]))"
)
_ASSIGN = re.compile(r"^\s*(a\d+)=(.*);$")
_STORE = re.compile(r"^\s*res\[(\d+)\]\[(\d+)\]=(a\d+);$")
_DECL = re.compile(r"^\s*casadi_real a\d+(?:, a\d+)*;$")


def _vector_rhs(expr: str, used: set) -> str | None:
    """``expr`` with literals splat to vectors and calls made lane-wise, or None if it holds
    anything else (comparisons, conditionals, work-vector access, ...)."""
    out, pos = [], 0
    while pos < len(expr):
        m = _TOKEN.match(expr, pos)
        if m is None:
            return None
        pos = m.end()
        if m.group("arg") is not None:
            i, j = re.findall(r"\d+", m.group("arg"))
            out.append(f"ROCP_LD({i}, {j})")
        elif m.group("num") is not None:
            out.append(f"ROCP_SPLAT({m.group('num')})")
        elif m.group("fn") is not None:
            fn = m.group("fn")
            if fn == "casadi_sq":
                out.append("rocp_sq(")
            elif fn in ("sin", "cos"):  # the vector kernels (see _TRIG)
                out.append(f"rocp_v{fn}(")
            elif fn in _LANE_UNARY or fn in _LANE_BINARY:
                used.add(fn)
                out.append(f"rocp_l_{fn}(")
            else:
                return None
        else:
            out.append(m.group(0).strip())
    return "".join(out)


def _lane_helpers(used: set) -> str:
    """Splat, square and the lane-wise calls used by the vectorised bodies (once per file)."""
    helpers = ["static inline rocp_v rocp_sq(rocp_v x) { return x * x; }"]
    for fn in sorted(used):
        if fn in _LANE_UNARY:
            helpers.append(
                f"static inline rocp_v rocp_l_{fn}(rocp_v x) {{ rocp_v r; int l; "
                f"for (l = 0; l < ROCP_LANES; ++l) r[l] = {fn}(x[l]); return r; }}"
            )
        else:
            helpers.append(
                f"static inline rocp_v rocp_l_{fn}(rocp_v x, rocp_v y) {{ rocp_v r; int l; "
                f"for (l = 0; l < ROCP_LANES; ++l) r[l] = {fn}(x[l], y[l]); return r; }}"
            )
    return "\n".join(helpers) + "\n"


def _vectorised(
    code: str, fast_name: str, vec_name: str, used: set, n_in: int, n_out: int, lanes: int
):
    """C source of ``vec_name(in, in_stride, in_step, out, out_stride, out_step, k)``: the
    body of ``fast_name`` (in ``code``) on samples k .. k+L-1 at once, L = ``lanes``
    (GCC/Clang vector extensions), each lane loading its inputs and storing its outputs in
    place; or None when the body holds anything but straight-line arithmetic and
    whitelisted calls. On x86-64 with GCC and glibc the function is cloned for AVX2 and
    chosen when the library loads (``target_clones``; the same IEEE operations, so the
    same bits, on any CPU)."""
    m = re.search(rf"int {fast_name}\(.*?\)\s*\{{\s*return (casadi_f\d+)\(", code)
    if m is None:
        return None
    start = code.find(f"static int {m.group(1)}(")
    if start < 0:
        return None
    open_ = code.index("{", start)
    close = code.find("\n}\n", open_)
    if close < 0:
        return None
    calls: set = set()
    lines = []
    for line in code[open_ + 1 : close].strip().splitlines():
        line = line.strip()
        st = _STORE.match(line)
        if _DECL.match(line):
            lines.append("  " + line.replace("casadi_real", "rocp_v", 1))
        elif st:
            lines.append(f"  ROCP_ST({st.group(1)}, {st.group(2)}, {st.group(3)});")
        elif line == "return 0;":
            lines.append("  " + _REDO_CHECK)
            lines.append("  " + line)
        else:
            a = _ASSIGN.match(line)
            rhs = _vector_rhs(a.group(2), calls) if a else None
            if rhs is None:
                return None
            lines.append(f"  {a.group(1)}={rhs};")
    used |= calls
    pro = []
    for i in range(n_in):
        pro += [
            f"  const casadi_real* rocp_in{i}_{lane} = in[{i}] + (k + {lane}) * in_stride[{i}];"
            for lane in range(lanes)
        ]
        pro.append(f"  const long long rocp_sin{i} = in_step[{i}];")
    for j in range(n_out):
        pro += [
            f"  casadi_real* rocp_out{j}_{lane} = out[{j}] + (k + {lane}) * out_stride[{j}];"
            for lane in range(lanes)
        ]
        pro.append(f"  const long long rocp_sout{j} = out_step[{j}];")
    pro.append("  rocp_vi rocp_big = {0};")
    body = "\n".join(pro + lines)
    return (
        f"ROCP_CLONES CASADI_SYMBOL_EXPORT int {vec_name}(const casadi_real* const* in, "
        "const long long* in_stride, const long long* in_step, casadi_real* const* out, "
        f"const long long* out_stride, const long long* out_step, long long k) {{\n"
        f"{body}\n}}\n"
    )


_NONFINITE = 4  # ROCP_NONFINITE of the batch loops: some output entry is NaN or inf

_REDO_CHECK = "{ int l; for (l = 0; l < ROCP_LANES; ++l) if (rocp_big[l]) return ROCP_REDO; }"


def _lane_macros(lanes: int) -> str:
    """ROCP_LD(i, j): element j of input i for each lane; ROCP_ST(j, e, v): store them."""
    ld = ", ".join(f"rocp_in##i##_{lane}[(j) * rocp_sin##i]" for lane in range(lanes))
    st = " ".join(
        f"rocp_out##j##_{lane}[(e) * rocp_sout##j] = (v)[{lane}];" for lane in range(lanes)
    )
    return (
        f"#define ROCP_LD(i, j) ((rocp_v) {{{ld}}})\n"
        f"#define ROCP_ST(j, e, v) do {{ {st} }} while (0)\n"
    )


# CasADi guards every input load and output store against NULL pointers
# ("a0=arg[0]? arg[0][1] : 0;", "if (res[0]!=0) res[0][0]=a1;"). Inside the batch loop the
# pointers are never NULL, and the guards cost more than their branches: each one splits a
# basic block, which stops the compiler from fusing sin(q) and cos(q) into one sincos call.
_GUARDED_LOAD = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_GUARDED_STORE = re.compile(r"if \(res\[(\d+)\]!=0\) res\[\1\]")


def generate(functions: Mapping[str, cs.Function], *, lanes: int | None = None) -> tuple[str, str]:
    """Two C sources (one shared library) for ``functions``.

    The first defines every Function under its own name (CasADi's calling convention, for
    ``casadi.external``) and a batch loop ``rocp_batch_<name>`` per Function (see
    :class:`BatchFunction`); the second holds the unguarded copies the loops call and,
    with ``lanes`` > 1 (default :data:`VECTOR_LANES`), vector copies of the straight-line
    ones. The batch-loop copies then compute sin and cos with the kernels of ``_TRIG``
    (within 2 ulp of libm), the same in scalar and vector code; the ``casadi.external``
    Functions keep libm.
    """
    main = cs.CodeGenerator(_PREFIX, {"with_header": False})
    fast = cs.CodeGenerator(_PREFIX + "fast", {"with_header": False})
    dense = {}
    for f in functions.values():
        if not f.name().isidentifier() or f.n_out() < 1:
            raise ValueError(
                f"compile: Function '{f.name()}' needs an identifier name and an output"
            )
        d = _dense(f)
        dense[f.name()] = d
        main.add(d)
        fast.add(_renamed(d, f"{_PREFIX}_fast_{f.name()}"))
    unguarded = _GUARDED_STORE.sub(r"res[\1]", _GUARDED_LOAD.sub(r"arg[\1][\2]", fast.dump()))
    lanes = VECTOR_LANES if lanes is None else lanes
    lanes = lanes if lanes and lanes > 1 else 0
    vtype = _VECTOR_TYPE.format(lanes=lanes, nbytes=8 * lanes) if lanes else ""
    code = main.dump() + _BATCH_HEADER.replace("{vector_type}", vtype)
    vectors, used = [], set()
    for name, f in dense.items():
        vec = f"{_PREFIX}_vec_{name}"
        body = (
            _vectorised(unguarded, f"{_PREFIX}_fast_{name}", vec, used, f.n_in(), f.n_out(), lanes)
            if lanes
            else None
        )
        n_in_total = sum(f.nnz_in(i) for i in range(f.n_in()))
        n_out_total = sum(f.nnz_out(j) for j in range(f.n_out()))
        if body is not None:
            vectors.append(body)
        code += _BATCH.format(
            vector_decl=_VECTOR_DECL.format(vec=vec) if body else "",
            vector_block=_VECTOR_BLOCK.format(vec=vec, prefix=_PREFIX, name=name) if body else "",
            in_sizes=", ".join(str(f.nnz_in(i)) for i in range(f.n_in())),
            n_in_total=max(1, n_in_total),
            n_out_total=max(1, n_out_total),
            prefix=_PREFIX,
            fast=f"{_PREFIX}_fast_{name}",
            name=name,
            n_in=f.n_in(),
            n_out=f.n_out(),
            out_sizes=", ".join(str(f.nnz_out(j)) for j in range(f.n_out())),
            sz_arg=max(1, f.sz_arg()),
            sz_res=max(1, f.sz_res()),
            sz_iw=max(1, f.sz_iw()),
            sz_w=max(1, f.sz_w()),
        )
    if lanes:
        head = "#include <math.h>\n"
        at = unguarded.index(head) + len(head)
        trig = _TRIG.format(lanes=lanes, nbytes=8 * lanes)
        unguarded = unguarded[:at] + trig + unguarded[at:]
    if vectors:
        unguarded += _lane_helpers(used) + _lane_macros(lanes) + "\n".join(vectors)
    return code, unguarded


def _renamed(f: cs.Function, name: str) -> cs.Function:
    ins = [cs.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return cs.Function(name, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})


def default_threads() -> int:
    """Threads used by :class:`BatchFunction` for large batches: ``$ROBOT_OCP_THREADS`` if
    set (1 = serial), else the CPUs this process may run on (``os.cpu_count()`` where the
    affinity is unknown)."""
    env = os.environ.get(THREADS_ENV, "").strip()
    if env:
        try:
            value = int(env)
        except ValueError:
            raise ValueError(f"{THREADS_ENV} must be a positive integer, got {env!r}") from None
        if value < 1:
            raise ValueError(f"{THREADS_ENV} must be a positive integer, got {env!r}")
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
    """

    def __init__(self, so_path: Path, f: cs.Function, *, parallel: bool = True, cost=None):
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
        """Threads a batch of ``N`` samples would use."""
        if not self.parallel:
            return 1
        want = default_threads() if threads is None else int(threads)
        if want < 1:
            raise ValueError(f"{self.name}: threads must be >= 1, got {threads}")
        return max(1, min(want, N, (N * self.cost) // MIN_THREAD_WORK))

    def __call__(
        self,
        arrays: Sequence[np.ndarray],
        N: int,
        *,
        threads: int | None = None,
        order: str = "C",
    ):
        """Outputs for N samples of ``arrays``; ``order="F"`` returns the (N, nnz_j) outputs
        in Fortran order (each output element contiguous over the samples)."""
        outs, _ = self.evaluate(arrays, N, threads=threads, order=order)
        return outs[0] if len(outs) == 1 else outs

    def evaluate(
        self,
        arrays: Sequence[np.ndarray],
        N: int,
        *,
        threads: int | None = None,
        order: str = "C",
    ) -> tuple[list[np.ndarray], bool]:
        """(outputs as a list, all finite): like ``__call__``, and whether every output entry
        is finite. The C loop scans each chunk of outputs for NaN and inf while it is still
        in cache, so callers need not scan the arrays again."""
        ct = self._ctypes
        if len(arrays) != len(self.sizes):
            raise ValueError(f"{self.name}: expected {len(self.sizes)} inputs, got {len(arrays)}")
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
                raise ValueError(f"{self.name}: input {k} must be ({size},) or ({N}, {size})")
            keep.append(a)
        if order not in ("C", "F"):
            raise ValueError(f"{self.name}: order must be 'C' or 'F', got {order!r}")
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


def _compile(sources: Sequence[str], so_path: Path, cc: str, flags: Sequence[str]) -> None:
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
        os.chmod(so_tmp, 0o700)
        os.replace(so_tmp, so_path)  # atomic: readers see the old file or the new one
    finally:
        for tmp in (*c_files, so_tmp):
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


def library_path(
    functions: Mapping[str, cs.Function],
    *,
    cache_dir: str | os.PathLike | None = None,
    flags: Sequence[str] | None = None,
) -> Path:
    """Path of the cached library for ``functions``, compiling it if it is not there yet.

    Raises :class:`CompilerUnavailable` without a working compiler and
    :class:`UnsafeCacheError` for an unsafe cache.
    """
    flags = tuple(DEFAULT_FLAGS if flags is None else flags)
    for fl in flags:
        if not isinstance(fl, str):
            raise ValueError(f"compile: flags must be strings, got {fl!r}")
    for lanes in dict.fromkeys((VECTOR_LANES, 0)):  # vector code needs GCC/Clang extensions
        try:
            return _cached_library(generate(functions, lanes=lanes), cache_dir, flags)
        except CompilerUnavailable:
            if lanes == 0 or not VECTOR_LANES:
                raise  # else try again with plain scalar code
    raise AssertionError("unreachable")  # pragma: no cover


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
    digest = hashlib.sha256(key.encode()).hexdigest()[:32]
    so_path = directory / f"{_PREFIX}-{digest}.so"
    if not so_path.exists():
        _compile(sources, so_path, cc, flags)
    _check_private(so_path, "file")
    return so_path


_SOURCES: dict[str, Any] = {}


def load_source(code: str, *, cache_dir: str | os.PathLike | None = None):
    """A hand-written C kernel ``code`` compiled once (cached per user like the generated
    code, with the same safety checks) and loaded with :mod:`ctypes`; the ``ctypes.CDLL``,
    or None without a working C compiler (the caller then uses its numpy path). Loaded
    libraries are remembered per process."""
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
    """Compile ``functions`` (name -> Function) to C and load them back.

    Returns (name -> external Function with the same inputs and dense outputs,
    name -> :class:`BatchFunction`), or ``None`` after one warning when no working C
    compiler is available.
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


__all__ = [
    "DEFAULT_FLAGS",
    "LINK_FLAGS",
    "MIN_THREAD_WORK",
    "THREADS_ENV",
    "BatchFunction",
    "CompilerUnavailable",
    "UnsafeCacheError",
    "cache_directory",
    "compile_functions",
    "default_threads",
    "generate",
    "library_path",
    "load_source",
    "prepare_cache",
]
