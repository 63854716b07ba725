"""Vectorised lanes: a straight-line CasADi body rewritten to evaluate L samples at once.

:func:`_vectorised` turns the C body of one generated Function into a function over GCC/Clang
vector types (``rocp_v``, L = ``lanes`` doubles): literals are splat, whitelisted calls are
applied lane by lane (the same scalar calls as the scalar code, so the same bits) and sin/cos
go to the vector kernels of ``templates/trig_kernels.h``. A body with anything else
(conditionals, work-vector access, ...) is left to the scalar loop.
"""

from __future__ import annotations

import re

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
            elif fn in ("sin", "cos"):  # the vector kernels (templates/trig_kernels.h)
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


# a lane took a sin/cos argument beyond the fast kernels: redo these samples on scalar code
_REDO_CHECK = "{ int l; for (l = 0; l < ROCP_LANES; ++l) if (rocp_big[l]) return ROCP_REDO; }"


def _vectorised(
    code: str, fast_name: str, vec_name: str, used: set, n_in: int, n_out: int, lanes: int
) -> str | None:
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
