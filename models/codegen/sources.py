"""C generation: the two C sources of one library (CasADi's code and the batch loops).

The C that is not CasADi's lives in ``templates/`` (package data, read with
:mod:`importlib.resources`), each file verbatim: ``batch_header.c`` (the threading and
non-finite scan shared by all loops; ``{vector_type}`` is replaced, it is not a format
string), the Python format strings ``batch_loop.c`` (one Function's loop), ``vector_type.h``,
``vector_decl.c``, ``vector_block.c`` and ``trig_types.h``, and the plain C
``trig_kernels.h`` (sin/cos) and ``trig_defines.h``. The generated code is a pure function
of the CasADi Functions and ``lanes``: it is hashed into the cache key.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from functools import cache
from importlib import resources

import casadi as cs

from models.errors import InputError

from .vectorise import _lane_helpers, _lane_macros, _vectorised

#: Samples evaluated together by the vectorised copy of a Function (0: no vector code): one
#: AVX2 register on x86-64 (the clone chosen at load time), two SSE or NEON registers else.
VECTOR_LANES = 4
_PREFIX = "rocp"


@cache
def _template(name: str) -> str:
    """The text of ``templates/<name>``, exactly as stored."""
    return (resources.files(__package__) / "templates" / name).read_text(encoding="utf-8")


_BATCH_HEADER = _template("batch_header.c")
_BATCH = _template("batch_loop.c")
_VECTOR_TYPE = _template("vector_type.h")
# spliced into a line of batch_loop.c: without the file's final newline
_VECTOR_DECL = _template("vector_decl.c").removesuffix("\n")
_VECTOR_BLOCK = _template("vector_block.c").removesuffix("\n")
# The fast (batch-loop) file, when vectorised: vector types, splat, and sin/cos of its own
# (the same IEEE operations for a scalar and for each lane, so every sample gets the same
# bits whichever path evaluates it). Inserted after CasADi's ``#include <math.h>``.
_TRIG_TYPES = _template("trig_types.h")
_TRIG_KERNELS = _template("trig_kernels.h")
_TRIG_DEFINES = _template("trig_defines.h")

# CasADi guards every input load and output store against NULL pointers
# ("a0=arg[0]? arg[0][1] : 0;", "if (res[0]!=0) res[0][0]=a1;"). Inside the batch loop the
# pointers are never NULL, and the guards cost more than their branches: each one splits a
# basic block, which stops the compiler from fusing sin(q) and cos(q) into one sincos call.
_GUARDED_LOAD = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_GUARDED_STORE = re.compile(r"if \(res\[(\d+)\]!=0\) res\[\1\]")


def _dense(f: cs.Function) -> cs.Function:
    """``f`` with dense outputs (structural zeros written as zeros), for plain C buffers."""
    if all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
        return f
    ins = [cs.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = [cs.densify(o) for o in f.call(ins)]
    return cs.Function(f.name(), ins, outs, f.name_in(), f.name_out(), {"cse": True})


def _renamed(f: cs.Function, name: str) -> cs.Function:
    """``f`` under another name (for the unguarded copy the batch loop calls)."""
    ins = [cs.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return cs.Function(name, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})


def _batch_loop(name: str, f: cs.Function, vectorised: bool) -> str:
    """The C batch loop ``rocp_batch_<name>`` of the dense Function ``f``
    (``templates/batch_loop.c``), calling its vector copy first when ``vectorised``."""
    vec = f"{_PREFIX}_vec_{name}"
    n_in_total = sum(f.nnz_in(i) for i in range(f.n_in()))
    n_out_total = sum(f.nnz_out(j) for j in range(f.n_out()))
    return _BATCH.format(
        vector_decl=_VECTOR_DECL.format(vec=vec) if vectorised else "",
        vector_block=(
            _VECTOR_BLOCK.format(vec=vec, prefix=_PREFIX, name=name) if vectorised else ""
        ),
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


def _with_trig(unguarded: str, lanes: int) -> str:
    """``unguarded`` with the vector types and the sin/cos kernels for ``lanes`` lanes
    inserted after CasADi's ``#include <math.h>``."""
    head = "#include <math.h>\n"
    at = unguarded.index(head) + len(head)
    trig = _TRIG_TYPES.format(lanes=lanes, nbytes=8 * lanes) + _TRIG_KERNELS + _TRIG_DEFINES
    return unguarded[:at] + trig + unguarded[at:]


def generate(functions: Mapping[str, cs.Function], *, lanes: int | None = None) -> tuple[str, str]:
    """Two C sources (one shared library) for ``functions``.

    Parameters
    ----------
    functions : name -> CasADi Function; each Function needs a C identifier as its name and
        at least one output. Sparse outputs are densified.
    lanes : samples per vector copy of a straight-line body (default :data:`VECTOR_LANES`;
        0 or 1: no vector code, plain C only).

    Returns
    -------
    code : str
        Every Function under its own name (CasADi's calling convention, for
        ``casadi.external``) and a batch loop ``rocp_batch_<name>`` per Function (see
        :class:`~models.codegen.BatchFunction`).
    unguarded : str
        The copies without NULL-pointer guards that the loops call and, with ``lanes`` > 1,
        vector copies of the straight-line ones. The batch-loop copies then compute sin and
        cos with the kernels of ``templates/trig_kernels.h`` (within 2 ulp of libm), the
        same in scalar and vector code; the ``casadi.external`` Functions keep libm.

    Raises
    ------
    InputError
        A Function whose name is not an identifier, or without outputs.
    """
    main = cs.CodeGenerator(_PREFIX, {"with_header": False})
    fast = cs.CodeGenerator(_PREFIX + "fast", {"with_header": False})
    dense = {}
    for f in functions.values():
        if not f.name().isidentifier() or f.n_out() < 1:
            raise InputError(
                f"compile: Function '{f.name()}' needs an identifier name and an output",
                field="compile: Function name",
                value=f.name(),
                rule="a C identifier, with at least one output",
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
        body = None
        if lanes:
            fast_name, vec = f"{_PREFIX}_fast_{name}", f"{_PREFIX}_vec_{name}"
            body = _vectorised(unguarded, fast_name, vec, used, f.n_in(), f.n_out(), lanes)
        if body is not None:
            vectors.append(body)
        code += _batch_loop(name, f, bool(body))
    if lanes:
        unguarded = _with_trig(unguarded, lanes)
    if vectors:
        unguarded += _lane_helpers(used) + _lane_macros(lanes) + "\n".join(vectors)
    return code, unguarded
