"""Exact trigonometric-polynomial arithmetic for rigid-body equations of motion.

The Lagrange-Euler expressions of a serial chain are polynomials in the joint velocities,
accelerations, prismatic positions and physical parameters, and in sin θ_j, cos θ_j of the
revolute angles. Writing z_j = exp(i θ_j), sin θ_j = (z_j − 1/z_j)/2i and
cos θ_j = (z_j + 1/z_j)/2, every such expression is a Laurent polynomial with complex
coefficients, and that form is canonical: sin² + cos² = 1, sum-of-angle identities and
every other trigonometric cancellation happen by themselves while multiplying. At the end,
conjugate pairs z^k, z^−k fold back into real terms a·cos(k·θ) + b·sin(k·θ), which is how
the lecture writes them (C12 = cos(θ1 + θ2), ...).

:class:`TrigPolyAlgebra` plugs into :func:`models.sx_to_sympy.walk`. A polynomial is a dict
packed-monomial -> complex coefficient; a monomial packs signed exponents of all generators
into one int (base 2**8), so multiplying monomials is adding ints. Operations outside this
algebra (tanh of a Coulomb friction term, a division by a non-constant, ...) become opaque
*atoms*: new generators that stand for a SymPy expression of their arguments.
"""

from __future__ import annotations

import cmath
from collections.abc import Sequence

import casadi as cs
import sympy as sp

from models.errors import InputError, RobotOcpError
from models.sx_to_sympy import SYMPY_OPS, sympy_number

_BITS = 8
_BASE = 1 << _BITS
_HALF = _BASE // 2


class TooLarge(RobotOcpError, ValueError):
    """The expansion exceeded the work budget (the model is too large to print)."""


def decode(m: int, n: int) -> tuple[int, ...]:
    """Signed exponents (n,) of a packed monomial."""
    out = []
    for _ in range(n):
        d = m & (_BASE - 1)
        if d >= _HALF:
            d -= _BASE
        out.append(d)
        m = (m - d) >> _BITS
    return tuple(out)


def _prune(r: dict) -> dict:
    return {m: c for m, c in r.items() if c != 0}


class TrigPolyAlgebra:
    """Operations on trigonometric polynomials, keyed by ``casadi.OP_*`` codes.

    Generators, in order: ``n_angles`` z_j = exp(i θ_j); ``len(variables)`` polynomial
    variables (SymPy symbols, among them the angles θ_j themselves at ``angle_vars[j]``);
    then up to ``n_atoms`` atoms. ``budget`` caps the number of term products (a
    :class:`TooLarge` error when exceeded).
    """

    def __init__(
        self,
        angles: Sequence[sp.Symbol],
        variables: Sequence[sp.Symbol],
        angle_vars: Sequence[int],
        n_atoms: int,
        budget: int = 50_000_000,
    ):
        self.angles = list(angles)
        self.variables = list(variables)
        self.n_angles = len(self.angles)
        self.n_gen = self.n_angles + len(self.variables) + int(n_atoms)
        if self.n_gen * _BITS > 1 << 20:
            raise InputError(
                "TrigPolyAlgebra: too many generators",
                field="TrigPolyAlgebra: generators",
                value=self.n_gen,
                rule=f"at most {(1 << 20) // _BITS} generators",
            )
        # packed monomial of variable index -> angle index (for sin/cos of an angle)
        self._angle_of = {self.var(v): j for j, v in enumerate(angle_vars) if v is not None}
        self.atoms: list[sp.Expr] = []
        self._atom_index: dict[sp.Expr, int] = {}
        self.budget = int(budget)
        self.work = 0
        self.ops = {
            cs.OP_ADD: self.add,
            cs.OP_SUB: self.sub,
            cs.OP_MUL: self.mul,
            cs.OP_NEG: self.neg,
            cs.OP_TWICE: lambda x: self.scale(x, 2.0),
            cs.OP_SQ: lambda x: self.mul(x, x),
            cs.OP_DIV: self.div,
            cs.OP_INV: lambda x: self.div({0: 1.0}, x),
            cs.OP_CONSTPOW: lambda x, y: self.pow(x, y, cs.OP_CONSTPOW),
            cs.OP_POW: lambda x, y: self.pow(x, y, cs.OP_POW),
            cs.OP_SIN: lambda x: self.trig(x, cs.OP_SIN),
            cs.OP_COS: lambda x: self.trig(x, cs.OP_COS),
        }
        for op, fn in SYMPY_OPS.items():
            self.ops.setdefault(op, lambda *a, _op=op, _fn=fn: self.atom(_op, _fn, a))

    # ------------------------------------------------------------------ generators
    def z(self, j: int) -> int:
        return 1 << (_BITS * j)

    def var(self, k: int) -> int:
        return 1 << (_BITS * (self.n_angles + k))

    def variable(self, k: int) -> dict:
        """The polynomial of variable ``k``."""
        return {self.var(k): 1.0}

    def constant(self, v: float) -> dict:
        return {0: complex(v)} if v != 0 else {}

    # ------------------------------------------------------------------ arithmetic
    def add(self, a: dict, b: dict) -> dict:
        if len(a) < len(b):
            a, b = b, a
        r = dict(a)
        for m, c in b.items():
            r[m] = r.get(m, 0) + c
        return _prune(r)

    def neg(self, a: dict) -> dict:
        return {m: -c for m, c in a.items()}

    def sub(self, a: dict, b: dict) -> dict:
        return self.add(a, self.neg(b))

    def scale(self, a: dict, s) -> dict:
        return {m: c * s for m, c in a.items()} if s != 0 else {}

    def mul(self, a: dict, b: dict) -> dict:
        if not a or not b:
            return {}
        if len(a) == 1 and 0 in a:
            return self.scale(b, a[0])
        if len(b) == 1 and 0 in b:
            return self.scale(a, b[0])
        self.work += len(a) * len(b)
        if self.work > self.budget:
            raise TooLarge(f"expansion exceeded {self.budget} term products")
        r: dict = {}
        get = r.get
        for ma, ca in a.items():
            for mb, cb in b.items():
                m = ma + mb
                r[m] = get(m, 0) + ca * cb
        return _prune(r)

    @staticmethod
    def _const(a: dict):
        """The value of a constant polynomial, else None."""
        if not a:
            return 0.0
        if len(a) == 1 and 0 in a:
            return a[0]
        return None

    def div(self, a: dict, b: dict) -> dict:
        c = self._const(b)
        if c is not None and c != 0:
            return self.scale(a, 1.0 / c)
        return self.mul(a, self.atom(cs.OP_INV, SYMPY_OPS[cs.OP_INV], (b,)))

    def pow(self, x: dict, y: dict, op: int) -> dict:
        e = self._const(y)
        if e is not None and e.imag == 0 and float(e.real).is_integer() and 0 <= e.real <= 16:
            r = {0: 1.0}
            for _ in range(int(e.real)):
                r = self.mul(r, x)
            return r
        return self.atom(op, SYMPY_OPS[op], (x, y))

    def trig(self, x: dict, op: int) -> dict:
        """sin/cos of k·θ + c (integer k) as exponentials; anything else becomes an atom."""
        k = 0  # packed z-monomial
        offset = 0.0
        for m, c in x.items():
            if m == 0 and c.imag == 0:
                offset = c.real
                continue
            j = self._angle_of.get(m)
            if j is None or c.imag != 0 or not float(c.real).is_integer():
                return self.atom(op, SYMPY_OPS[op], (x,))
            k += int(c.real) * self.z(j)
        e = cmath.exp(1j * offset)
        if op == cs.OP_COS:
            return self.add({k: 0.5 * e}, {-k: 0.5 / e})
        return self.add({k: -0.5j * e}, {-k: 0.5j / e})

    def atom(self, op: int, fn, args: Sequence[dict]) -> dict:
        """A new generator standing for ``fn(*args)`` in SymPy (or a constant)."""
        consts = [self._const(a) for a in args]
        expr = fn(*[self.to_sympy(a) for a in args])
        if all(c is not None for c in consts) and expr.is_number:
            return self.constant(complex(expr))
        k = self._atom_index.get(expr)
        if k is None:
            k = len(self.atoms)
            if self.n_angles + len(self.variables) + k >= self.n_gen:
                raise RuntimeError("TrigPolyAlgebra: atom capacity exhausted")
            self.atoms.append(expr)
            self._atom_index[expr] = k
        return self.variable(len(self.variables) + k)

    # ------------------------------------------------------------------ results
    def real_terms(self, a: dict, rtol: float = 1e-13) -> dict:
        """Fold conjugate pairs into real terms.

        Returns {(exponents of variables and atoms, kind, k): coefficient} where ``kind`` is
        "c" (cos(k·θ)) or "s" (sin(k·θ)), ``k`` a tuple of integer angle multiples whose first
        nonzero entry is positive (k = 0 with kind "c" is the constant 1). Coefficients
        below ``rtol`` times the largest one (floating-point residue) are dropped.
        """
        na = self.n_angles
        out: dict = {}
        for m, c in a.items():
            e = decode(m, self.n_gen)
            k, rest = e[:na], e[na:]
            sign = 1
            for kj in k:
                if kj != 0:
                    sign = 1 if kj > 0 else -1
                    break
            kc = tuple(sign * kj for kj in k)
            key_c = (rest, "c", kc)
            out[key_c] = out.get(key_c, 0.0) + c.real
            if any(kc):
                key_s = (rest, "s", kc)
                out[key_s] = out.get(key_s, 0.0) - sign * c.imag
        if not out:
            return {}
        big = max(abs(v) for v in out.values())
        return {key: v for key, v in out.items() if abs(v) > rtol * big}

    def generator_symbols(self) -> list[sp.Expr]:
        """SymPy expressions of the non-angle generators (variables, then atoms)."""
        return [*self.variables, *self.atoms]

    def term_to_sympy(self, key, coef) -> sp.Expr:
        rest, kind, k = key
        gens = self.generator_symbols()
        expr = sympy_number(coef)
        for g, e in zip(gens, rest):
            if e:
                expr = expr * g**e
        if any(k):
            arg = sum((kj * th for kj, th in zip(k, self.angles) if kj), sp.Integer(0))
            expr = expr * (sp.cos(arg) if kind == "c" else sp.sin(arg))
        return expr

    def to_sympy(self, a: dict) -> sp.Expr:
        """A SymPy expression equal to ``a`` (real form)."""
        return sp.Add(*[self.term_to_sympy(key, c) for key, c in self.real_terms(a, 0.0).items()])


__all__ = ["TooLarge", "TrigPolyAlgebra", "decode"]
