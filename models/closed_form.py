"""Closed-form equations of motion: M(q), C(q, q̇), g(q), τ and the energies in SymPy.

The equations come from the same description and the same Lagrange-Euler derivation as the
numbers (:func:`models.lagrange.energies` and :func:`models.lagrange.motion_expressions`).
The only difference: chosen physical parameters (masses, lengths, inertias, g) enter the
forward pass as SX symbols instead of numbers. The resulting SX graph is then walked
(:func:`models.sx_to_sympy.walk`) in exact trigonometric-polynomial arithmetic
(:mod:`models.trig_poly`), which expands, cancels sin² + cos² and folds products into
sums of angles (C12 = cos(θ1 + θ2)); :mod:`models.eom_printing` groups and prints.

>>> eq = models.equations(models.planar_2r())
>>> print(eq.text())          # or eq.latex(); eq.tau, eq.M, ... are SymPy objects

Parameters are chosen with ``symbols``, a dict mapping a symbol name to the description
field(s) it stands for. A field is written ``"<link>.mass"``, ``"<link>.com[i]"``,
``"<link>.inertia[i,j]"`` (also sets [j,i]), ``"<joint>.origin_xyz[i]"``, ``"gravity"``
(its magnitude, direction kept) or ``"gravity[i]"``. A ``(field, factor)`` pair means
field = factor · symbol; a list ties several fields to one symbol. The robot's numbers must
agree with the mapping (they give :attr:`Equations.values`). Example, for the lecture arm::

    {"m1": "link1.mass", "m2": "link2.mass",
     "L1": ["joint2.origin_xyz[0]", "link1.com[0]"], "L2": "link2.com[0]", "g": "gravity"}

which is what :func:`default_symbols` returns for ``planar_2r``. Friction and armature stay
numeric; so do axes and origin_rpy.
"""

from __future__ import annotations

import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as cs
import numpy as np
import sympy as sp

from models.description import Robot
from models.eom_printing import LatexStyle, Layout, TextStyle, to_sympy
from models.errors import InputError
from models.lagrange import energies, joint_friction, motion_expressions
from models.sx_to_sympy import UnsupportedOperation, walk
from models.symbolic_parameters import (
    default_symbols,
    joint_symbols,
    normalise_symbols,
    symbolic_chain,
)
from models.trig_poly import TooLarge, TrigPolyAlgebra
from models.units import DESCRIPTION_UNITS, display_unit, joint_unit

#: Largest chain considered at all.
MAX_DOF = 8
#: Default cap on SX instructions of the combined model (a random 3-dof spatial chain with
#: symbolic masses, inertias and g has about 6 000, a 4-dof planar one about 1 300).
MAX_INSTRUCTIONS = 50_000
#: Default cap on term products while expanding (3e6 is about 5-10 s here).
MAX_WORK = 3_000_000
#: Default cap on the number of terms of the result (60 000 take about 10 s to build in
#: SymPy; the 2R arm has 53, a random 3-dof spatial chain with symbolic parameters 5 400).
MAX_TERMS = 60_000

_OUTPUTS = (
    "inverse_dynamics",
    "friction",
    "mass_matrix",
    "coriolis",
    "gravity",
    "kinetic_energy",
    "potential_energy",
    "lagrangian",
)
_POLY_OPS = {
    cs.OP_INPUT,
    cs.OP_OUTPUT,
    cs.OP_CONST,
    cs.OP_ADD,
    cs.OP_SUB,
    cs.OP_MUL,
    cs.OP_NEG,
    cs.OP_TWICE,
    cs.OP_SQ,
}


# ---------------------------------------------------------------------- result
@dataclass(frozen=True)
class Equations:
    """Closed-form equations of motion τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (+ friction).

    ``q``, ``qd``, ``qdd``: SymPy symbols (θk, θ̇k, θ̈k for revolute joints, dk, ḋk, d̈k for
    prismatic); ``parameters``: name -> SymPy symbol; ``values``: name -> the robot's value
    (SI units in ``units``). ``tau`` (n×1), ``M`` (n×n), ``C`` (n×n, Christoffel form),
    ``g`` (n×1), ``friction`` (n×1) are SymPy matrices; ``kinetic_energy``,
    ``potential_energy`` and ``lagrangian`` SymPy expressions. The short names have long
    aliases and the long ones short: ``torque``, ``mass_matrix``, ``coriolis``,
    ``gravity``; ``K``, ``P``, ``L``. :meth:`text` and :meth:`latex` print all of them in
    the lecture's notation.
    """

    robot_name: str
    q: tuple
    qd: tuple
    qdd: tuple
    parameters: dict
    values: dict
    units: dict
    tau: sp.Matrix
    M: sp.Matrix
    C: sp.Matrix
    g: sp.Matrix
    friction: sp.Matrix
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    lagrangian: sp.Expr
    build_time: float
    layout: Layout = field(repr=False)
    terms: dict = field(repr=False)

    @property
    def n_dof(self) -> int:
        return len(self.q)

    # The lecture's short names beside the long ones (and the long beside the short).
    @property
    def K(self) -> sp.Expr:
        """The kinetic energy K (same as ``kinetic_energy``)."""
        return self.kinetic_energy

    @property
    def P(self) -> sp.Expr:
        """The potential energy P (same as ``potential_energy``)."""
        return self.potential_energy

    @property
    def L(self) -> sp.Expr:
        """The Lagrangian L = K − P (same as ``lagrangian``)."""
        return self.lagrangian

    @property
    def torque(self) -> sp.Matrix:
        """τ (same as ``tau``)."""
        return self.tau

    @property
    def mass_matrix(self) -> sp.Matrix:
        """M(q) (same as ``M``)."""
        return self.M

    @property
    def coriolis(self) -> sp.Matrix:
        """C(q, q̇), Christoffel form (same as ``C``)."""
        return self.C

    @property
    def gravity(self) -> sp.Matrix:
        """g(q) (same as ``g``)."""
        return self.g

    def substitutions(self) -> dict:
        """{parameter symbol: the robot's value}, for ``expr.subs(...)``."""
        return {self.parameters[k]: v for k, v in self.values.items()}

    def __str__(self) -> str:
        return self.text()

    # ------------------------------------------------------------------ printing
    def _used_params(self) -> list[str]:
        """Names of the parameters that occur in the equations, in ``parameters`` order."""
        used = set()
        for name in ("tau", "kinetic_energy", "potential_energy"):
            for table in self.terms[name]:
                for rest, _, _ in table:
                    par = self.layout.split(rest)[3]
                    used.update(self.layout.params[i] for i, e in enumerate(par) if e)
        return [name for name in self.parameters if name in used]

    def _render(self, style) -> list[tuple[str, str, str]]:
        """[(section, left-hand side, right-hand side)] in print order."""
        n = self.n_dof
        T = self.terms
        is_text = isinstance(style, TextStyle)

        def sub(*idx):
            # with a comma in LaTeX too: C_{12} is the notation's cos(θ1 + θ2)
            s = ",".join(str(i + 1) for i in idx)
            return f"[{s}]" if is_text else f"_{{{s}}}"

        tau_name = "τ" if is_text else r"\tau"
        rows = []
        for i in range(n):
            lhs = f"{tau_name}{i + 1}" if is_text else rf"\tau_{{{i + 1}}}"
            rows.append(("tau", lhs, style.expression(T["tau"][i])))
        for i in range(n):
            for j in range(i, n):
                rhs = style.expression(T["M"][i * n + j])
                lhs = f"M{sub(i, j)}" + (f" = M{sub(j, i)}" if j != i else "")
                rows.append(("M", lhs, rhs))
        for i in range(n):
            for j in range(n):
                rows.append(("C", f"C{sub(i, j)}", style.expression(T["C"][i * n + j])))
        for i in range(n):
            rows.append(("g", f"g{sub(i)}", style.expression(T["g"][i])))
        rows.append(("E", "K", style.expression(T["kinetic_energy"][0], halve_squares=True)))
        rows.append(("E", "P", style.expression(T["potential_energy"][0])))
        rows.append(("E", "L = K - P", style.expression(T["lagrangian"][0], halve_squares=True)))
        return rows

    def _header(self) -> tuple[str, str, str]:
        """(equation, notation, parameters) lines of the printed header."""
        L = self.layout
        n = self.n_dof
        rev = [j for j in range(n) if not L.prismatic[j]]
        pri = [j for j in range(n) if L.prismatic[j]]
        notation = []
        if rev:
            s = "Si = sin(θi), Ci = cos(θi)"
            if len(rev) > 1:
                a, b = rev[0] + 1, rev[1] + 1
                s += f", S{a}{b} = sin(θ{a} + θ{b}), C{a}{b} = cos(θ{a} + θ{b}), ..."
            notation.append(s)
        if pri:
            notation.append("di: prismatic joint positions [m]")
        if pri and rev:
            names = ", ".join(("d" if L.prismatic[j] else "θ") + str(j + 1) for j in range(n))
            notation.append(f"q = ({names})")
        v = "θ" if rev else "d"
        notation.append(f"{v}\u0307i, {v}\u0308i: joint velocities and accelerations")
        q = "θ" if not pri else ("d" if not rev else "q")
        eq = f"τ = M({q}) {q}\u0308 + C({q}, {q}\u0307) {q}\u0307 + g({q})"
        if self._has_friction():
            eq += " + friction"
        params = ", ".join(
            f"{name} = {self.values[name]:.6g} {self.units[name]}" for name in self._used_params()
        )
        return eq, "; ".join(notation), params or "none (all numeric)"

    def text(self, digits: int = 6) -> str:
        """All equations as multi-line Unicode text (numbers to ``digits`` significant digits)."""
        style = TextStyle(self.layout, digits)
        eq, notation, params = self._header()
        pri = self.layout.prismatic
        rad, m = (display_unit(joint_unit("tau", u)) for u in ("rad", "m"))
        unit = m if all(pri) else (rad if not any(pri) else f"{rad}; {m} for prismatic joints")
        lines = [
            f"{self.robot_name}: closed-form equations of motion (Lagrange-Euler, {self.n_dof} dof)",
            eq,
            f"Notation: {notation}",
            f"Parameters: {params}",
        ]
        titles = {
            "tau": f"Joint torques τ [{unit}]",
            "M": "Mass matrix M",
            "C": "Coriolis and centrifugal matrix C (Christoffel symbols)",
            "g": "Gravity vector g",
            "E": f"Energies [{DESCRIPTION_UNITS['energy']}]: kinetic K, potential P, Lagrangian L",
        }
        section = None
        for sec, lhs, rhs in self._render(style):
            if sec != section:
                lines += ["", titles[sec]]
                section = sec
            lines.append(f"  {lhs} = {rhs}")
        return "\n".join(lines) + "\n"

    def latex(self, digits: int = 6) -> str:
        r"""All equations as a LaTeX ``align*`` block (with a commented header)."""
        style = LatexStyle(self.layout, digits)
        eq, notation, params = self._header()
        lines = [
            f"% {self.robot_name}: closed-form equations of motion (Lagrange-Euler, {self.n_dof} dof)",
            f"% {eq}",
            f"% Notation: {notation}",
            f"% Parameters: {params}",
            r"\begin{align*}",
        ]
        rows = self._render(style)
        for k, (sec, lhs, rhs) in enumerate(rows):
            if k + 1 == len(rows):
                gap = ""
            else:
                gap = r" \\[1ex]" if rows[k + 1][0] != sec else r" \\"
            lines.append(f"  {lhs} &= {rhs}{gap}")
        lines.append(r"\end{align*}")
        return "\n".join(lines) + "\n"

    def _has_friction(self) -> bool:
        return any(e != 0 for e in self.friction)


# ---------------------------------------------------------------------- entry point
def _check_request(robot: Robot, coulomb_smoothing: float) -> None:
    """The guards that need no derivation: a Robot, ε > 0 and at most :data:`MAX_DOF` joints."""
    if not isinstance(robot, Robot):
        raise InputError.broken(
            "equations: robot", robot, "must be a models.Robot", got=type(robot).__name__
        )
    if not (np.isfinite(coulomb_smoothing) and coulomb_smoothing > 0):
        raise InputError.broken(
            "equations: coulomb_smoothing", coulomb_smoothing, "must be > 0", got=coulomb_smoothing
        )
    n = robot.n_dof
    if n > MAX_DOF:
        raise InputError(
            f"equations: robot '{robot.name}' has {n} dof; closed-form equations are printed for "
            f"at most {MAX_DOF} (in practice ~3-dof spatial or ~4-dof planar chains)",
            field="equations: robot",
            value=n,
            rule=f"at most {MAX_DOF} dof",
        )


def _lagrange_euler_sx(robot: Robot, chain, p: cs.SX, coulomb_smoothing: float, max_instructions):
    """The CasADi Function (q, q̇, q̈, p) -> :data:`_OUTPUTS` of the symbolic chain and its
    SX expressions, refused when it has more than ``max_instructions`` instructions."""
    n = robot.n_dof
    q = cs.SX.sym("q", n)
    qd = cs.SX.sym("qd", n)
    qdd = cs.SX.sym("qdd", n)
    K, P = energies(chain, q, qd)
    ex = motion_expressions(K, P, joint_friction(robot, qd, coulomb_smoothing), q, qd, qdd)
    f = cs.Function("equations", [q, qd, qdd, p], [ex[k] for k in _OUTPUTS], {"cse": True})
    n_instr = f.n_instructions()
    if n_instr > max_instructions:
        raise InputError(
            f"equations: robot '{robot.name}' ({n} dof) is too large for closed-form equations: "
            f"{n_instr} SX instructions > max_instructions={max_instructions} (fewer symbolic "
            "parameters, e.g. symbols={}, make it smaller; raise max_instructions to try anyway)",
            field="equations: robot",
            value=n_instr,
            rule=f"at most max_instructions={max_instructions} SX instructions",
        )
    return f, ex


def _expand(robot: Robot, f: cs.Function, variables, n_params: int, max_work: int):
    """Walk ``f`` in trigonometric-polynomial arithmetic over the SymPy ``variables``
    (q, q̇, q̈, parameters): the algebra and the per-output nonzero -> polynomial tables."""
    n = robot.n_dof
    Q = variables[:n]
    angle_vars = [None if j.type == "prismatic" else k for k, j in enumerate(robot.joints)]
    n_instr = f.n_instructions()
    n_atoms = sum(1 for k in range(n_instr) if f.instruction_id(k) not in _POLY_OPS)
    alg = TrigPolyAlgebra(Q, variables, angle_vars, n_atoms, budget=max_work)
    inputs = [
        [alg.variable(k + off) for k in range(size)]
        for off, size in ((0, n), (n, n), (2 * n, n), (3 * n, n_params))
    ]
    try:
        outs = walk(f, inputs, alg.ops, alg.constant, where="equations")
    except TooLarge:
        raise InputError(
            f"equations: robot '{robot.name}' ({n} dof) is too large for closed-form equations: "
            f"expanding it needs more than max_work={max_work} term products (fewer symbolic "
            "parameters make it smaller; raise max_work to try anyway)",
            field="equations: robot",
            value=max_work,
            rule=f"at most max_work={max_work} term products to expand",
        ) from None
    except UnsupportedOperation as e:
        raise InputError(
            str(e),
            field="equations: robot",
            value=e.op_name,
            rule="every CasADi operation must have a SymPy translation",
        ) from None
    return alg, outs


def _dense_terms(ex, alg: TrigPolyAlgebra, outs, width: int) -> dict[str, list[dict]]:
    """Each output as a dense, row-major list of real term tables (one per matrix entry);
    exponent tuples are trimmed to ``width`` (generators beyond the atoms are unused)."""

    def table(k: int, nz: int):
        vals = outs[k].get(nz, {})
        return {(rest[:width], kind, kk): c for (rest, kind, kk), c in alg.real_terms(vals).items()}

    def dense(k: int, name: str):
        r, c = ex[name].shape
        cells = [{} for _ in range(r * c)]
        rows, cols = ex[name].sparsity().get_triplet()
        for nz, (i, j) in enumerate(zip(rows, cols)):
            cells[i * c + j] = table(k, nz)
        return cells

    keys = ("tau", "friction", "M", "C", "g", "kinetic_energy", "potential_energy", "lagrangian")
    return {key: dense(k, name) for k, (key, name) in enumerate(zip(keys, _OUTPUTS))}


def equations(
    robot: Robot,
    *,
    symbols: Mapping | None = None,
    coulomb_smoothing: float = 0.01,
    max_instructions: int = MAX_INSTRUCTIONS,
    max_work: int = MAX_WORK,
    max_terms: int = MAX_TERMS,
) -> Equations:
    """Closed-form equations of motion of ``robot`` (see the module docstring).

    Parameters
    ----------
    robot : Robot
        An open chain of at most :data:`MAX_DOF` joints.
    symbols : mapping, optional
        Symbol name -> description field(s), the symbolic parameters (default
        :func:`default_symbols`; ``{}`` keeps every number).
    coulomb_smoothing : float
        ε [rad/s or m/s] of the f_c·tanh(q̇/ε) friction model, as in :func:`models.derive`.
    max_instructions, max_work, max_terms : int
        Size guards, each a ValueError naming the robot, the measured size and the limit:
        more than ``max_instructions`` SX instructions; more than ``max_work`` term
        products while expanding; more than ``max_terms`` terms in the result.

    Returns
    -------
    Equations
        τ (n×1), M (n×n), C (n×n), g (n×1), friction (n×1) as SymPy matrices and the
        energies, with :meth:`Equations.text` / :meth:`Equations.latex` to print them.

    Notes
    -----
    A 3-dof spatial chain takes about a second, a 4-dof planar one a tenth; every further
    spatial joint multiplies the size (and time) by about ten.

    Examples
    --------
    >>> eq = models.equations(models.planar_2r())
    >>> eq.M.shape, sorted(eq.parameters)
    ((2, 2), ['L1', 'L2', 'g', 'm1', 'm2'])
    """
    t0 = time.perf_counter()
    _check_request(robot, coulomb_smoothing)
    n = robot.n_dof
    mapping = normalise_symbols(robot, symbols)
    order = [name for name, _ in mapping]
    # the gravity magnitude prints first, as in the lecture: g (m1 L1 + m2 L1) C1
    mapping.sort(key=lambda m: not (m[1][0][0].kind == "gravity" and not m[1][0][0].entry))
    names = [name for name, _ in mapping]
    p = cs.SX.sym("p", len(mapping))
    chain, values, units = symbolic_chain(robot, mapping, p)
    f, ex = _lagrange_euler_sx(robot, chain, p, coulomb_smoothing, max_instructions)

    Q, QD, QDD = joint_symbols(robot)
    psyms = tuple(sp.Symbol(name, real=True) for name in names)
    alg, outs = _expand(robot, f, [*Q, *QD, *QDD, *psyms], len(names), max_work)

    grav = next(
        (nm for nm, refs in mapping if refs[0][0].kind == "gravity" and not refs[0][0].entry), None
    )
    layout = Layout(
        prismatic=tuple(j.type == "prismatic" for j in robot.joints),
        params=tuple(names),
        gravity=grav,
        q=Q,
        qd=QD,
        qdd=QDD,
        param_symbols=psyms,
        atoms=tuple(alg.atoms),
    )
    terms = _dense_terms(ex, alg, outs, width=3 * n + len(names) + len(alg.atoms))
    n_terms = sum(len(t) for cells in terms.values() for t in cells)
    if n_terms > max_terms:
        raise InputError(
            f"equations: robot '{robot.name}' ({n} dof) is too large for closed-form equations: "
            f"the result has {n_terms} terms > max_terms={max_terms} (fewer symbolic parameters "
            "make it smaller; raise max_terms to try anyway)",
            field="equations: robot",
            value=n_terms,
            rule=f"at most max_terms={max_terms} terms",
        )

    def matrix(key, r, c):
        return sp.Matrix(r, c, [to_sympy(t, layout) for t in terms[key]])

    return Equations(
        robot_name=robot.name,
        q=Q,
        qd=QD,
        qdd=QDD,
        parameters={name: dict(zip(names, psyms))[name] for name in order},
        values=values,
        units=units,
        tau=matrix("tau", n, 1),
        M=matrix("M", n, n),
        C=matrix("C", n, n),
        g=matrix("g", n, 1),
        friction=matrix("friction", n, 1),
        kinetic_energy=to_sympy(terms["kinetic_energy"][0], layout),
        potential_energy=to_sympy(terms["potential_energy"][0], layout),
        lagrangian=to_sympy(terms["lagrangian"][0], layout),
        build_time=time.perf_counter() - t0,
        layout=layout,
        terms=terms,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m models.closed_form planar_2r [--latex] [--numeric]``: print the equations of
    a catalogue robot (planar_2r, planar_<n>r, pendulum, cart_pole, slider)."""
    import argparse

    from models import catalogue

    ap = argparse.ArgumentParser(prog="python -m models.closed_form", description=main.__doc__)
    ap.add_argument(
        "robot", help="catalogue name: planar_2r, planar_<n>r, pendulum, cart_pole, slider"
    )
    ap.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    ap.add_argument("--numeric", action="store_true", help="keep every parameter numeric")
    args = ap.parse_args(argv)
    makers = {
        "planar_2r": catalogue.planar_2r,
        "pendulum": catalogue.pendulum,
        "cart_pole": catalogue.cart_pole,
        "slider": catalogue.slider,
    }
    m = re.fullmatch(r"planar_(\d)r", args.robot)
    if args.robot in makers:
        robot = makers[args.robot]()
    elif m:
        robot = catalogue.planar_nr(int(m.group(1)))
    else:
        ap.error(f"unknown robot {args.robot!r}")
    try:
        eq = equations(robot, symbols={} if args.numeric else None)
    except ValueError as e:
        print(e)
        return 2
    print(eq.latex() if args.latex else eq.text(), end="")
    return 0


__all__ = [
    "MAX_DOF",
    "MAX_INSTRUCTIONS",
    "MAX_TERMS",
    "MAX_WORK",
    "Equations",
    "default_symbols",
    "equations",
]


if __name__ == "__main__":
    raise SystemExit(main())
