"""The lecture's planar 2R arm (../shared/seeds/000_fd048817d83e6de1.txt, Lecture 23,
"Introduction to Robot Dynamics and Lagrange-Euler Method") reproduced by ``models``.

Model: point masses m1, m2 at the ends of links L1, L2 (I_z1 = I_z2 = 0), θ1 from +x,
θ2 relative to link 1, gravity along −y, so the heights are y1, y2 of eq. (8). Shorthand
Ci = cos θi, Si = sin θi, C12 = cos(θ1 + θ2), S12 = sin(θ1 + θ2).

Transcription errors in the printed equations
---------------------------------------------
Every printed equation of the example, eqs. (8)-(23), is transcribed below as a SymPy
expression (``PRINTED``) and compared by ``test_printed_equations_against_first_principles``
with a derivation from first principles: the positions (8), exact time derivatives, K from
(9), P = m g y, and the Euler-Lagrange operator (14)/(19). Two independent kinds of evidence
flag an error: (a) the printed expression differs from the derived one, and (b) a dimension
check in the lecture's own spirit (its slide after eq. 18: every term of a torque must be
kg·m²/s²): with m → μm, L → λL, t → s·t (so θ̇ → θ̇/s, θ̈ → θ̈/s², g → λg/s²), every term of
an energy or torque must scale by exactly μλ²/s². The test asserts that the equations below,
and only these, fail (a), and that (b) catches every error that is not a pure mix-up of
angles (which dimensions cannot see).

1. Eq. (11), term ``m2 L2 θ̇1 θ̇2`` must be ``m2 L2² θ̇1 θ̇2``. Expanding eq. (9) with eq. (10),
   ½ m2 L2² (θ̇1 + θ̇2)² contributes m2 L2² θ̇1θ̇2. Dimension: kg·m/s² is not an energy
   (kg·m²/s²); the term scales by μλ/s², not μλ²/s². Eq. (13) (first printing) carries the
   correct (m2 L2² + m2 L1 L2 C2) θ̇1θ̇2, so the error is in the printing of (11) only.
2. Eq. (13), second printing (the slide that introduces eq. 14): the last term reads
   ``g m2 L2 S2``; it must be ``g m2 L2 S12``, as in its first printing and in eq. (12):
   the height of m2 is y2 = L1 S1 + L2 S12 (eq. 8). Dimensions cannot catch this one (S2 and
   S12 are both dimensionless); the comparison with eq. (12) and the first-principles P does.
   With S2, ∂L/∂θ1 would lose its g m2 L2 C12 term, contradicting the printed eq. (17).
3. Eq. (18), last term ``m2 L2 C12`` must be ``g m2 L2 C12``: τ1 = (16) − (17), and (17)
   contains −g m2 L2 C12. Dimension: kg·m is not a torque (kg·m²/s²); the term scales by μλ,
   not μλ²/s². (At g = 9.81 the printed τ1 is wrong by 8.81·m2 L2 C12 N·m.)

Everything else in (8)-(23) as printed is correct: (8), (9), (10), (12), (13, first
printing), (15), (16), (17), (20), (21), (22) and (23) agree exactly with the derivation,
so "eqs. 18 and 23, physically corrected" means eq. (18) with the factor g restored and eq.
(23) as printed. Two notation slips in the general part (no effect on the example):
eq. (6) writes Σ ωᵀ I_ci ω where ω_i (the angular velocity of link i, in the frame of I_ci)
is meant; eq. (7) P = Σ m_i gᵀ p_ci holds with g pointing *up* (magnitude g); with g the
gravitational acceleration vector, as in ``Robot.gravity``, it is P = −Σ m_i gᵀ p_ci (eq. 12,
P = m g y, uses the first reading).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import models
from tests.lecture import lecture_terms

# ---------------------------------------------------------------- closed forms (numpy)


def lecture_kinetic_energy_terms(m1, m2, L1, L2, q, qd):
    """The additive terms of K (eq. 11, corrected), (N, 7)."""
    C2 = np.cos(q[:, 1])
    w1, w2 = qd[:, 0], qd[:, 1]
    return np.stack(
        [
            0.5 * m1 * L1**2 * w1**2,
            0.5 * m2 * L1**2 * w1**2,
            0.5 * m2 * L2**2 * w1**2,
            0.5 * m2 * L2**2 * w2**2,
            m2 * L2**2 * w1 * w2,  # printed as m2 L2 θ̇1θ̇2 (transcription error 1)
            m2 * L1 * L2 * C2 * w1**2,
            m2 * L1 * L2 * C2 * w1 * w2,
        ],
        axis=1,
    )


PARAMS = [
    dict(m1=1.0, m2=1.0, l1=1.0, l2=1.0, g=9.81),
    dict(m1=2.3, m2=0.7, l1=0.45, l2=1.3, g=9.81),
    dict(m1=0.2, m2=5.0, l1=2.0, l2=0.3, g=1.62),
]


def _states(rng, N):
    q = rng.uniform(-np.pi, np.pi, (N, 2))
    qd = rng.uniform(-3.0, 3.0, (N, 2))
    qdd = rng.uniform(-10.0, 10.0, (N, 2))
    return q, qd, qdd


def _assert_relative(value, terms, rtol):
    """|value − Σ terms| <= rtol · Σ|terms| per sample: relative to the size of the terms,
    which is the floating-point scale of the sum even where it nearly cancels."""
    ref = terms.sum(axis=1)
    scale = np.abs(terms).sum(axis=1)
    err = np.abs(value - ref) / scale
    assert err.max() <= rtol, f"max relative error {err.max():.3e} at sample {err.argmax()}"


@pytest.mark.parametrize(
    "par", PARAMS, ids=lambda p: "m1={m1},m2={m2},l1={l1},l2={l2},g={g}".format(**p)
)
def test_torques_match_eq18_and_eq23(par):
    rng = np.random.default_rng(18)
    dyn = models.derive(models.planar_2r(**par))
    q, qd, qdd = _states(rng, 200)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    assert tau.shape == (200, 2)
    t1, t2 = lecture_terms(par["m1"], par["m2"], par["l1"], par["l2"], par["g"], q, qd, qdd)
    _assert_relative(tau[:, 0], t1, 1e-12)
    _assert_relative(tau[:, 1], t2, 1e-12)


@pytest.mark.parametrize("par", PARAMS[:2], ids=["unit", "mixed"])
def test_kinetic_energy_matches_eq11(par):
    rng = np.random.default_rng(11)
    dyn = models.derive(models.planar_2r(**par))
    q, qd, _ = _states(rng, 200)
    K = dyn.kinetic_energy(q, qd)
    terms = lecture_kinetic_energy_terms(par["m1"], par["m2"], par["l1"], par["l2"], q, qd)
    _assert_relative(K, terms, 1e-12)
    # potential energy, eq. (12): P = g m1 L1 S1 + g m2 L1 S1 + g m2 L2 S12
    m1, m2, L1, L2, g = (par[k] for k in ("m1", "m2", "l1", "l2", "g"))
    Pt = np.stack(
        [
            g * m1 * L1 * np.sin(q[:, 0]),
            g * m2 * L1 * np.sin(q[:, 0]),
            g * m2 * L2 * np.sin(q[:, 0] + q[:, 1]),
        ],
        axis=1,
    )
    _assert_relative(dyn.potential_energy(q), Pt, 1e-12)


def test_printed_eq18_is_wrong_by_the_missing_g():
    """The printed τ1 (without g on its last term) is not what the model gives, by exactly
    (g − 1)·m2 L2 C12: the correction is needed, and the test above can fail."""
    par = PARAMS[1]
    rng = np.random.default_rng(3)
    q, qd, qdd = _states(rng, 50)
    tau = models.derive(models.planar_2r(**par)).inverse_dynamics(q, qd, qdd)
    t1, _ = lecture_terms(par["m1"], par["m2"], par["l1"], par["l2"], par["g"], q, qd, qdd)
    printed = t1[:, :5].sum(axis=1) + par["m2"] * par["l2"] * np.cos(q[:, 0] + q[:, 1])
    gap = (par["g"] - 1) * par["m2"] * par["l2"] * np.cos(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(tau[:, 0] - printed, gap, rtol=1e-9, atol=1e-9)
    assert np.abs(gap).max() > 1.0


# ---------------------------------------------------------------- printed equations (SymPy)

m1, m2, L1, L2, g = sp.symbols("m1 m2 L1 L2 g", positive=True)
th1, th2, w1, w2, a1, a2 = sp.symbols("theta1 theta2 thetadot1 thetadot2 thetaddot1 thetaddot2")
C1, S1, C2, S2 = sp.cos(th1), sp.sin(th1), sp.cos(th2), sp.sin(th2)
C12, S12 = sp.cos(th1 + th2), sp.sin(th1 + th2)
half = sp.Rational(1, 2)


def ddt(e):
    """Total time derivative along (θ̇, θ̈)."""
    return sum(sp.diff(e, x) * dx for x, dx in ((th1, w1), (th2, w2), (w1, a1), (w2, a2)))


# Transcribed exactly as printed (left: equation label).
PRINTED = {
    "10 xdot1": -L1 * S1 * w1,
    "10 ydot1": L1 * C1 * w1,
    "10 xdot2": -L1 * S1 * w1 - L2 * S12 * (w1 + w2),
    "10 ydot2": L1 * C1 * w1 + L2 * C12 * (w1 + w2),
    "11": half * m1 * L1**2 * w1**2
    + half * m2 * L1**2 * w1**2
    + half * m2 * L2**2 * w1**2
    + half * m2 * L2**2 * w2**2
    + m2 * L2 * w1 * w2
    + m2 * L1 * L2 * C2 * w1**2
    + m2 * L1 * L2 * C2 * w1 * w2,
    "12": g * m1 * L1 * S1 + g * m2 * L1 * S1 + g * m2 * L2 * S12,
    "13": half * (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * w1**2
    + half * m2 * L2**2 * w2**2
    + (m2 * L2**2 + m2 * L1 * L2 * C2) * w1 * w2
    - g * (m1 * L1 + m2 * L1) * S1
    - g * m2 * L2 * S12,
    "13 (second printing)": half
    * (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2)
    * w1**2
    + half * m2 * L2**2 * w2**2
    + (m2 * L2**2 + m2 * L1 * L2 * C2) * w1 * w2
    - g * (m1 * L1 + m2 * L1) * S1
    - g * m2 * L2 * S2,
    "15": (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * w1
    + (m2 * L2**2 + m2 * L1 * L2 * C2) * w2,
    "16": (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * a1
    + (m2 * L2**2 + m2 * L1 * L2 * C2) * a2
    - 2 * m2 * L1 * L2 * S2 * w1 * w2
    - m2 * L1 * L2 * S2 * w2**2,
    "17": -g * (m1 * L1 + m2 * L1) * C1 - g * m2 * L2 * C12,
    "18": (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * a1
    + (m2 * L2**2 + m2 * L1 * L2 * C2) * a2
    - 2 * m2 * L1 * L2 * S2 * w1 * w2
    - m2 * L1 * L2 * S2 * w2**2
    + g * (m1 * L1 + m2 * L1) * C1
    + m2 * L2 * C12,
    "20": m2 * L2**2 * w2 + (m2 * L2**2 + m2 * L1 * L2 * C2) * w1,
    "21": -m2 * L1 * L2 * S2 * w1**2 - m2 * L1 * L2 * S2 * w1 * w2 - g * m2 * L2 * C12,
    "22": m2 * L2**2 * a2 + (m2 * L2**2 + m2 * L1 * L2 * C2) * a1 - m2 * L1 * L2 * S2 * w1 * w2,
    "23": (m2 * L2**2 + m2 * L1 * L2 * C2) * a1
    + m2 * L2**2 * a2
    + m2 * L1 * L2 * S2 * w1**2
    + g * m2 * L2 * C12,
}

#: the equations that the module docstring lists as misprinted
MISPRINTED = {"11", "13 (second printing)", "18"}


def first_principles():
    """The same quantities derived from the positions (8), K = ½Σm v² (9), P = Σ m g y and
    τ = d/dt ∂L/∂θ̇ − ∂L/∂θ (14), (19)."""
    x1, y1 = L1 * C1, L1 * S1
    x2, y2 = L1 * C1 + L2 * C12, L1 * S1 + L2 * S12
    xd1, yd1, xd2, yd2 = ddt(x1), ddt(y1), ddt(x2), ddt(y2)
    K = half * m1 * (xd1**2 + yd1**2) + half * m2 * (xd2**2 + yd2**2)
    P = m1 * g * y1 + m2 * g * y2
    L = K - P
    dL_dw1, dL_dw2 = sp.diff(L, w1), sp.diff(L, w2)
    return {
        "10 xdot1": xd1,
        "10 ydot1": yd1,
        "10 xdot2": xd2,
        "10 ydot2": yd2,
        "11": K,
        "12": P,
        "13": L,
        "13 (second printing)": L,
        "15": dL_dw1,
        "16": ddt(dL_dw1),
        "17": sp.diff(L, th1),
        "18": ddt(dL_dw1) - sp.diff(L, th1),
        "20": dL_dw2,
        "21": sp.diff(L, th2),
        "22": ddt(dL_dw2),
        "23": ddt(dL_dw2) - sp.diff(L, th2),
    }


_c1, _s1, _c2, _s2 = sp.symbols("c1 s1 c2 s2")
_TRIG = {sp.cos(th1): _c1, sp.sin(th1): _s1, sp.cos(th2): _c2, sp.sin(th2): _s2}


def _is_zero(e) -> bool:
    """Exact zero test: expand sin/cos of sums, then reduce the polynomial in (c1, s1, c2, s2)
    modulo c² + s² = 1."""
    poly = sp.expand(sp.expand_trig(sp.expand(e)).subs(_TRIG))
    _, rem = sp.reduced(poly, [_s1**2 + _c1**2 - 1, _s2**2 + _c2**2 - 1], _s1, _s2, _c1, _c2)
    return sp.expand(rem) == 0


# dimension of each quantity as its scale factor under m→μm, L→λL, t→s·t
mu, lam, s = sp.symbols("mu lambda s", positive=True)
SCALING = {m1: mu * m1, m2: mu * m2, L1: lam * L1, L2: lam * L2, g: lam * g / s**2}
SCALING.update({w1: w1 / s, w2: w2 / s, a1: a1 / s**2, a2: a2 / s**2})
EXPECTED_SCALE = {"10": lam / s, "11": mu * lam**2 / s**2, "12": mu * lam**2 / s**2}
EXPECTED_SCALE.update({k: mu * lam**2 / s**2 for k in ("13", "16", "17", "18", "21", "22", "23")})
EXPECTED_SCALE.update({k: mu * lam**2 / s for k in ("15", "20")})  # momenta kg·m²/s


def inhomogeneous_terms(label: str, expr) -> list:
    """Terms of ``expr`` whose dimension is not that of the quantity ``label``."""
    want = EXPECTED_SCALE[label.split()[0]]
    bad = []
    for term in sp.Add.make_args(sp.expand(expr)):
        ratio = sp.cancel(term.subs(SCALING, simultaneous=True) / term)
        if sp.cancel(ratio - want) != 0:
            bad.append(term)
    return bad


def test_printed_equations_against_first_principles():
    truth = first_principles()
    wrong = {k for k in PRINTED if not _is_zero(PRINTED[k] - truth[k])}
    assert wrong == MISPRINTED
    # the first-principles results are dimensionally homogeneous ...
    for k, e in truth.items():
        assert inhomogeneous_terms(k, e) == [], k
    # ... and the dimension check alone catches errors 1 and 3, at exactly the listed terms
    dim_bad = {k: inhomogeneous_terms(k, e) for k, e in PRINTED.items()}
    assert {k for k, v in dim_bad.items() if v} == {"11", "18"}
    assert dim_bad["11"] == [m2 * L2 * w1 * w2]
    assert dim_bad["18"] == [m2 * L2 * C12]
    # the corrections named in the docstring are exactly the differences
    assert _is_zero(truth["11"] - PRINTED["11"] - (m2 * L2**2 - m2 * L2) * w1 * w2)
    assert _is_zero(truth["13"] - PRINTED["13 (second printing)"] - g * m2 * L2 * (S2 - S12))
    assert _is_zero(truth["18"] - PRINTED["18"] - (g - 1) * m2 * L2 * C12)


def test_numpy_closed_forms_are_the_corrected_equations():
    """The numpy transcriptions used above equal the corrected SymPy equations."""
    truth = first_principles()
    f = sp.lambdify(
        (m1, m2, L1, L2, g, th1, th2, w1, w2, a1, a2), [truth["18"], truth["23"], truth["11"]]
    )
    rng = np.random.default_rng(1)
    q, qd, qdd = _states(rng, 20)
    par = (2.3, 0.7, 0.45, 1.3, 9.81)
    t1, t2 = lecture_terms(*par, q, qd, qdd)
    K = lecture_kinetic_energy_terms(*par[:4], q, qd)
    ref = np.array(f(*par, q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], qdd[:, 0], qdd[:, 1]))
    np.testing.assert_allclose(t1.sum(1), ref[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t2.sum(1), ref[1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(K.sum(1), ref[2], rtol=1e-12, atol=1e-12)
