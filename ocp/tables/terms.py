"""The feedforward torque terms: τ_ff = ID(q_r, q̇_r, q̈_r) and its per-term breakdown,
evaluated batched over all samples.

The model is evaluated in one call of generated C code looping over the samples (compiled
once and cached per user by :mod:`models.codegen`; large tables on several threads), or
one ``Function.map`` call on the CasADi VM without a C compiler. The breakdown, per joint
(each (N, n), N·m or N):

* ``tau_inertial``  M(q) q̈ without the armature (rigid-body inertia),
* ``tau_coriolis``  C(q, q̇) q̇ (Coriolis and centrifugal),
* ``tau_gravity``   g(q),
* ``tau_friction``  viscous b q̇ plus smoothed Coulomb f_c tanh(q̇/ε),
* ``tau_armature``  I_a q̈ (reflected rotor inertia),

and they sum to τ_ff (to round-off). One CasADi Function (:func:`terms_function`) gives
τ = ID(q, q̇, q̈), M q̈ = (∂τ/∂q̈)·q̈ by forward-mode AD, the gravity ID(q, 0, 0), the friction,
the armature term and the power τ·q̇; Coriolis is τ − M q̈ − g − friction. The kinematics
is shared, so the whole table costs about 1.5 inverse dynamics.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict

import casadi as cs
import numpy as np

from models.dynamics import Dynamics

TERMS = ("tau_inertial", "tau_coriolis", "tau_gravity", "tau_friction", "tau_armature")
UNITS = {"power": "W"}

_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_MAPS: OrderedDict = OrderedDict()


# ---------------------------------------------------------------------------- evaluation
def terms_function(dyn: Dynamics) -> cs.Function:
    """CasADi Function (q, q̇, q̈[, p]) -> (τ, inertial, coriolis, gravity, friction,
    armature, power), each (n,): the table of one sample, with common subexpressions merged.

    τ = ID(q, q̇, q̈) from the model; M q̈ = (∂τ/∂q̈)·q̈ is one forward-mode derivative of τ
    (exact: τ is linear in q̈) and gravity = ID(q, 0, 0), so the kinematics, the sines and
    cosines and most of the sweeps are shared with τ (about 1.5 inverse dynamics in all).
    inertial = M q̈ − I_a q̈, coriolis = τ − M q̈ − gravity − friction, power = τ·q̇.
    """
    f = _FUNCTIONS.get(dyn)
    if f is not None:
        return f
    n = dyn.n_dof
    q, qd, qdd = (cs.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    p = cs.SX.sym("p", dyn.n_p)
    pk = p if dyn.n_p else None
    zero = cs.SX.zeros(n)
    tau = dyn.call("inverse_dynamics", q, qd, qdd, p=pk)
    m_qdd = cs.jtimes(tau, qdd, qdd)
    gravity = dyn.call("inverse_dynamics", q, zero, zero, p=pk)
    friction = dyn.call("friction", qd, p=pk)
    armature = cs.SX(np.array([j.total_armature for j in dyn.robot.joints], dtype=float)) * qdd
    outs = [
        tau,
        m_qdd - armature,
        tau - m_qdd - gravity - friction,
        gravity,
        friction,
        armature,
        tau * qd,
    ]
    ins, names = [q, qd, qdd], ["q", "qd", "qdd"]
    if dyn.n_p:
        ins, names = [*ins, p], [*names, "p"]
    f = cs.Function("feedforward_terms", ins, outs, names, ["tau", *TERMS, "power"], {"cse": True})
    _FUNCTIONS[dyn] = f
    return f


def _batch(dyn: Dynamics):
    """The compiled batch loop of :func:`terms_function` (generated C code, compiled once
    and cached per user by :mod:`models.codegen`), or None without a C compiler (then
    :mod:`models.codegen` has warned once for this model)."""
    if dyn in _COMPILED:
        return _COMPILED[dyn]
    try:
        from models.codegen import compile_functions
    except ImportError:  # pragma: no cover - a models package without code generation
        _COMPILED[dyn] = None
        return None
    res = compile_functions({"feedforward_terms": terms_function(dyn)})  # None: no compiler
    batch = res[1]["feedforward_terms"] if res else None
    _COMPILED[dyn] = batch
    return batch


def _evaluate(dyn: Dynamics, q, qd, qdd, pv, compile: bool | None) -> tuple[list[np.ndarray], bool]:
    """([τ, *TERMS, power], each (N, n), for (N, n) float arrays; whether they are known to
    be finite): the compiled loop scans its outputs for NaN and inf as it goes; the VM's
    are not scanned (False). See :func:`evaluate_terms`."""
    N = q.shape[0]
    pv = [pv] if dyn.n_p else []
    batch = _batch(dyn) if (compile is None or compile) else None
    if batch is not None:
        return batch.evaluate([q, qd, qdd, *pv], N, order="F")  # like the reference's arrays
    f = terms_function(dyn)
    key = (id(f), N)
    fm = _MAPS.get(key)
    if fm is None or fm[0] is not f:
        fm = (f, f.map(N))
        _MAPS[key] = fm
        if len(_MAPS) > 16:
            _MAPS.popitem(last=False)
    return [np.asarray(o).T for o in fm[1](q.T, qd.T, qdd.T, *pv)], False


def evaluate_terms(
    dyn: Dynamics, q, qd, qdd, p=None, *, compile: bool | None = None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """τ_ff (N, n) and the breakdown {term: (N, n)} for (N, n) arrays q, q̇, q̈, batched.

    compile : evaluate one call of generated C code looping over the samples (compiled
        once and cached per user; large batches on several threads, see
        :mod:`models.codegen`); this is the default. ``False``, or no C compiler (one
        warning), evaluates one ``Function.map`` call on the CasADi VM.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    pv = dyn.parameter_vector(p) if dyn.n_p else None
    tau, *terms, _ = _evaluate(dyn, q, qd, qdd, pv, compile)[0]
    return tau, dict(zip(TERMS, terms))


class TableInterpolant:
    """Interpolation of a table trajectory: the reference's exact interpolant, then the
    torques evaluated anew at the requested times (so ``sample`` is exact, not linear)."""

    def __init__(self, source, dyn: Dynamics, p=None, compile: bool | None = None):
        self.source = source
        self.dyn = dyn
        self.p = p
        self.compile = compile

    def __call__(self, t) -> dict[str, np.ndarray]:
        vals = dict(self.source(t))
        q, qd, qdd = (np.atleast_2d(np.asarray(vals[k], dtype=float)) for k in ("q", "qd", "qdd"))
        tau, *terms, power = _evaluate(self.dyn, q, qd, qdd, self.p, self.compile)[0]
        return {**vals, "tau": tau, **dict(zip(TERMS, terms)), "power": power}


__all__ = ["TERMS", "TableInterpolant", "evaluate_terms", "terms_function"]
