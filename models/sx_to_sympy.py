"""Translate CasADi SX expressions into SymPy by walking the SX algorithm.

An SX Function is a straight-line program: ``f.n_instructions()`` instructions, each with an
operation code (``casadi.OP_*``), input work-vector slots and an output slot. :func:`walk`
runs that program on any "algebra" (a mapping from operation code to a Python callable), so
the same walk serves the plain SymPy translation (:data:`SYMPY_OPS`, :func:`sx_to_sympy`)
and the trigonometric-polynomial arithmetic of :mod:`models.trig_poly`.

Shared subexpressions of the SX graph stay shared: every work value is computed once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction

import casadi as cs
import sympy as sp

from models.errors import InputError, RobotOcpError

#: Operation code -> name ("OP_ADD", ...), for error messages.
OP_NAMES = {getattr(cs, k): k for k in dir(cs) if k.startswith("OP_")}


class UnsupportedOperation(RobotOcpError, ValueError):
    """The SX graph holds an operation the translation does not know."""

    def __init__(self, op: int, where: str, supported: Sequence[int]):
        name = OP_NAMES.get(op, f"operation code {op}")
        known = ", ".join(sorted(OP_NAMES.get(o, str(o)) for o in supported))
        super().__init__(
            f"{where}: CasADi operation {name} has no translation (supported: {known})"
        )
        self.op = op
        self.op_name = name


def sympy_number(v: float) -> sp.Expr:
    """A float as a SymPy number: Integer if integral, Rational if it is exactly p/q with a
    small denominator (q <= 12), else Float (17 significant digits)."""
    v = float(v)
    if v.is_integer() and abs(v) < 2**53:
        return sp.Integer(int(v))
    fr = Fraction(v).limit_denominator(12)
    if float(fr) == v:
        return sp.Rational(fr.numerator, fr.denominator)
    return sp.Float(v, 17)


def _hypot(x, y):
    return sp.sqrt(x**2 + y**2)


#: SymPy translation of every supported SX operation (unary ops take one argument).
SYMPY_OPS: dict[int, Callable] = {
    cs.OP_ADD: lambda x, y: x + y,
    cs.OP_SUB: lambda x, y: x - y,
    cs.OP_MUL: lambda x, y: x * y,
    cs.OP_DIV: lambda x, y: x / y,
    cs.OP_NEG: lambda x: -x,
    cs.OP_TWICE: lambda x: 2 * x,
    cs.OP_SQ: lambda x: x**2,
    cs.OP_INV: lambda x: 1 / x,
    cs.OP_POW: lambda x, y: x**y,
    cs.OP_CONSTPOW: lambda x, y: x**y,
    cs.OP_SQRT: sp.sqrt,
    cs.OP_EXP: sp.exp,
    cs.OP_LOG: sp.log,
    cs.OP_SIN: sp.sin,
    cs.OP_COS: sp.cos,
    cs.OP_TAN: sp.tan,
    cs.OP_ASIN: sp.asin,
    cs.OP_ACOS: sp.acos,
    cs.OP_ATAN: sp.atan,
    cs.OP_ATAN2: sp.atan2,
    cs.OP_SINH: sp.sinh,
    cs.OP_COSH: sp.cosh,
    cs.OP_TANH: sp.tanh,
    cs.OP_ASINH: sp.asinh,
    cs.OP_ACOSH: sp.acosh,
    cs.OP_ATANH: sp.atanh,
    cs.OP_FABS: sp.Abs,
    cs.OP_SIGN: sp.sign,
    cs.OP_FMIN: sp.Min,
    cs.OP_FMAX: sp.Max,
    cs.OP_HYPOT: _hypot,
    cs.OP_ERF: sp.erf,
    cs.OP_FLOOR: sp.floor,
    cs.OP_CEIL: sp.ceiling,
    cs.OP_LOG1P: lambda x: sp.log(1 + x),
    cs.OP_EXPM1: lambda x: sp.exp(x) - 1,
}


def walk(
    f: cs.Function,
    inputs: Sequence[Sequence],
    ops: Mapping[int, Callable],
    constant: Callable[[float], object],
    *,
    where: str = "sx_to_sympy",
) -> list[dict[int, object]]:
    """Run the SX algorithm of ``f`` on values of some algebra.

    ``inputs[i][nz]`` is the value of nonzero ``nz`` of input ``i``; ``ops[op](*args)``
    applies operation ``op``; ``constant(v)`` makes a value from a float. Returns, for each
    output, a dict nonzero index -> value. Raises :class:`UnsupportedOperation` naming the
    first operation ``ops`` lacks (checked before any arithmetic).
    """
    if not isinstance(f, cs.Function) or not f.is_a("SXFunction"):
        raise InputError(
            f"{where}: expected a CasADi SX Function, got {f!r}",
            field=f"{where}: f",
            value=f,
            rule="must be a CasADi SX Function",
        )
    n = f.n_instructions()
    ids = [f.instruction_id(k) for k in range(n)]
    structural = (cs.OP_INPUT, cs.OP_OUTPUT, cs.OP_CONST)
    for op in ids:
        if op not in structural and op not in ops:
            raise UnsupportedOperation(op, where, list(ops))
    w: dict[int, object] = {}
    outs: list[dict[int, object]] = [{} for _ in range(f.n_out())]
    for k, op in enumerate(ids):
        o = f.instruction_output(k)
        if op == cs.OP_CONST:
            w[o[0]] = constant(f.instruction_constant(k))
        elif op == cs.OP_INPUT:
            i = f.instruction_input(k)
            w[o[0]] = inputs[i[0]][i[1]]
        elif op == cs.OP_OUTPUT:
            outs[o[0]][o[1]] = w[f.instruction_input(k)[0]]
        else:
            w[o[0]] = ops[op](*(w[a] for a in f.instruction_input(k)))
    return outs


def sx_to_sympy(
    expressions: cs.SX | Sequence[cs.SX],
    variables: Sequence[tuple[cs.SX, Sequence[sp.Symbol]]],
) -> sp.Matrix | list[sp.Matrix]:
    """Translate SX expression(s) into SymPy matrices of the same shape.

    ``variables`` pairs each purely symbolic SX vector with the SymPy symbols that replace
    its entries, e.g. ``[(q, sympy.symbols("q1:3"))]``. Every free SX symbol of the
    expressions must belong to one of them. Several expressions share one walk, so common
    subexpressions are translated once. Returns one Matrix or, for a list, a list.
    """
    single = isinstance(expressions, (cs.SX, int, float))
    exprs = [cs.SX(expressions)] if single else [cs.SX(e) for e in expressions]
    ins, syms = [], []
    for k, pair in enumerate(variables):
        try:
            v, s = pair
        except (TypeError, ValueError):
            raise InputError(
                f"sx_to_sympy: variables[{k}] must be a pair (SX vector, symbols)",
                field=f"sx_to_sympy: variables[{k}]",
                value=pair,
                rule="must be a pair (SX vector, symbols)",
            ) from None
        v = cs.SX(v)
        if not v.is_valid_input():
            raise InputError(
                f"sx_to_sympy: variables[{k}] must be purely symbolic SX",
                field=f"sx_to_sympy: variables[{k}]",
                value=v,
                rule="must be purely symbolic SX",
            )
        s = list(s)
        if len(s) != v.nnz():
            raise InputError(
                f"sx_to_sympy: variables[{k}] has {v.nnz()} entries but {len(s)} symbols",
                field=f"sx_to_sympy: variables[{k}]",
                value=len(s),
                rule="must give one symbol per entry",
            )
        ins.append(v)
        syms.append([sp.sympify(x) for x in s])
    try:
        f = cs.Function("sx_to_sympy", ins, exprs)
    except RuntimeError as e:
        msg = (
            str(e).splitlines()[-1]
            if "free" not in str(e)
            else "expressions have free SX symbols not listed in variables"
        )
        raise InputError(
            f"sx_to_sympy: {msg}",
            field="sx_to_sympy: expressions",
            value=expressions,
            rule="may use only the SX symbols listed in variables",
        ) from None
    outs = walk(f, syms, SYMPY_OPS, sympy_number)
    result = []
    for e, vals in zip(exprs, outs):
        M = sp.zeros(*e.shape)
        rows, cols = e.sparsity().get_triplet()
        for nz, (r, c) in enumerate(zip(rows, cols)):
            M[r, c] = vals[nz]
        result.append(M)
    return result[0] if single else result


__all__ = ["OP_NAMES", "SYMPY_OPS", "UnsupportedOperation", "sx_to_sympy", "sympy_number", "walk"]
