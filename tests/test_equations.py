"""Closed-form equations of motion (models.closed_form) against the lecture and the numbers."""

import re

import numpy as np
import pytest
import sympy as sp

import models
from models.closed_form import default_symbols, main

# The README's example: the lecture's planar 2R arm with symbolic m1, m2, L1, L2, g.
PLANAR_2R_TEXT = """\
planar_2r: closed-form equations of motion (Lagrange-Euler, 2 dof)
τ = M(θ) θ̈ + C(θ, θ̇) θ̇ + g(θ)
Notation: Si = sin(θi), Ci = cos(θi), S12 = sin(θ1 + θ2), C12 = cos(θ1 + θ2), ...; θ̇i, θ̈i: joint velocities and accelerations
Parameters: m1 = 1 kg, m2 = 1 kg, L1 = 1 m, L2 = 1 m, g = 9.81 m/s²

Joint torques τ [N·m]
  τ1 = (m1 L1² + m2 L1² + m2 L2² + 2 m2 L1 L2 C2) θ̈1 + (m2 L2² + m2 L1 L2 C2) θ̈2 - 2 m2 L1 L2 S2 θ̇1 θ̇2 - m2 L1 L2 S2 θ̇2² + g (m1 L1 + m2 L1) C1 + g m2 L2 C12
  τ2 = (m2 L2² + m2 L1 L2 C2) θ̈1 + m2 L2² θ̈2 + m2 L1 L2 S2 θ̇1² + g m2 L2 C12

Mass matrix M
  M[1,1] = m1 L1² + m2 L1² + m2 L2² + 2 m2 L1 L2 C2
  M[1,2] = M[2,1] = m2 L2² + m2 L1 L2 C2
  M[2,2] = m2 L2²

Coriolis and centrifugal matrix C (Christoffel symbols)
  C[1,1] = -m2 L1 L2 S2 θ̇2
  C[1,2] = -m2 L1 L2 S2 θ̇1 - m2 L1 L2 S2 θ̇2
  C[2,1] = m2 L1 L2 S2 θ̇1
  C[2,2] = 0

Gravity vector g
  g[1] = g (m1 L1 + m2 L1) C1 + g m2 L2 C12
  g[2] = g m2 L2 C12

Energies [J]: kinetic K, potential P, Lagrangian L
  K = ½ (m1 L1² + m2 L1² + m2 L2² + 2 m2 L1 L2 C2) θ̇1² + (m2 L2² + m2 L1 L2 C2) θ̇1 θ̇2 + ½ m2 L2² θ̇2²
  P = g (m1 L1 + m2 L1) S1 + g m2 L2 S12
  L = K - P = ½ (m1 L1² + m2 L1² + m2 L2² + 2 m2 L1 L2 C2) θ̇1² + (m2 L2² + m2 L1 L2 C2) θ̇1 θ̇2 + ½ m2 L2² θ̇2² - g (m1 L1 + m2 L1) S1 - g m2 L2 S12
"""


@pytest.fixture(scope="module")
def eq2r():
    return models.equations(models.planar_2r())


def _lecture(eq):
    """The lecture's 2R equations (11), (12), (13), (18), (23) in the symbols of ``eq``."""
    t1, t2 = eq.q
    d1, d2 = eq.qd
    a1, a2 = eq.qdd
    p = eq.parameters
    m1, m2, L1, L2, g = (p[k] for k in ("m1", "m2", "L1", "L2", "g"))
    S1, C1, S2, C2 = sp.sin(t1), sp.cos(t1), sp.sin(t2), sp.cos(t2)
    S12, C12 = sp.sin(t1 + t2), sp.cos(t1 + t2)
    half = sp.Rational(1, 2)
    eq18 = (
        (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * a1
        + (m2 * L2**2 + m2 * L1 * L2 * C2) * a2
        - 2 * m2 * L1 * L2 * S2 * d1 * d2
        - m2 * L1 * L2 * S2 * d2**2
        + g * (m1 * L1 + m2 * L1) * C1
        + g * m2 * L2 * C12  # the slide prints "+ m2 L2 C12": the g is missing
    )
    eq18_as_printed = eq18 - g * m2 * L2 * C12 + m2 * L2 * C12
    eq23 = (
        (m2 * L2**2 + m2 * L1 * L2 * C2) * a1
        + m2 * L2**2 * a2
        + m2 * L1 * L2 * S2 * d1**2
        + g * m2 * L2 * C12
    )
    eq11 = (
        half * m1 * L1**2 * d1**2
        + half * m2 * L1**2 * d1**2
        + half * m2 * L2**2 * d1**2
        + half * m2 * L2**2 * d2**2
        + m2 * L2**2 * d1 * d2  # the slide prints m2 L2 θ̇1θ̇2: L2 must be squared
        + m2 * L1 * L2 * C2 * d1**2
        + m2 * L1 * L2 * C2 * d1 * d2
    )
    eq11_as_printed = eq11 - m2 * L2**2 * d1 * d2 + m2 * L2 * d1 * d2
    eq12 = g * m1 * L1 * S1 + g * m2 * L1 * S1 + g * m2 * L2 * S12
    eq13 = (
        half * (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * d1**2
        + half * m2 * L2**2 * d2**2
        + (m2 * L2**2 + m2 * L1 * L2 * C2) * d1 * d2
        - g * (m1 * L1 + m2 * L1) * S1
        - g * m2 * L2 * S12
    )
    return {
        "eq18": eq18,
        "eq18_as_printed": eq18_as_printed,
        "eq23": eq23,
        "eq11": eq11,
        "eq11_as_printed": eq11_as_printed,
        "eq12": eq12,
        "eq13": eq13,
    }


def _same(a, b) -> bool:
    return sp.simplify(sp.expand(a - b)) == 0


def test_2r_torques_match_lecture_18_and_23(eq2r):
    lec = _lecture(eq2r)
    assert set(eq2r.parameters) == {"m1", "m2", "L1", "L2", "g"}
    assert _same(eq2r.tau[0], lec["eq18"])
    assert _same(eq2r.tau[1], lec["eq23"])
    assert not _same(eq2r.tau[0], lec["eq18_as_printed"])  # the slide's typo is caught


def test_2r_energies_match_lecture_11_12_13(eq2r):
    lec = _lecture(eq2r)
    assert _same(eq2r.kinetic_energy, lec["eq11"])
    assert not _same(eq2r.kinetic_energy, lec["eq11_as_printed"])
    assert _same(eq2r.potential_energy, lec["eq12"])
    assert _same(eq2r.lagrangian, lec["eq13"])


def _parse(rhs: str, eq) -> sp.Expr:
    """Read the printed notation back into SymPy (S12 -> sin(θ1 + θ2), θ̇1 -> qd1, ...)."""
    names = {}
    for k in range(eq.n_dof):
        names[f"q{k + 1}"], names[f"qd{k + 1}"], names[f"qdd{k + 1}"] = (
            eq.q[k],
            eq.qd[k],
            eq.qdd[k],
        )
    names.update(eq.parameters)
    s = rhs.replace("½", "(1/2)").replace("²", "**2").replace("³", "**3")
    s = re.sub("θ\u0308(\\d)", r"qdd\1", s)
    s = re.sub("θ\u0307(\\d)", r"qd\1", s)
    s = re.sub("θ(\\d)", r"q\1", s)
    s = re.sub(
        r"\b([SC])(\d+)\b",
        lambda m: (
            ("sin" if m.group(1) == "S" else "cos")
            + "("
            + "+".join(f"q{c}" for c in m.group(2))
            + ")"
        ),
        s,
    )
    s = s.replace(" + ", "+").replace(" - ", "-").replace(" ", "*")
    return sp.sympify(s, locals={**names, "sin": sp.sin, "cos": sp.cos})


def test_2r_printed_text_is_the_lecture(eq2r):
    text = eq2r.text()
    assert text == PLANAR_2R_TEXT
    lec = _lecture(eq2r)
    rows = dict(line.strip().split(" = ", 1) for line in text.splitlines() if line.startswith("  "))
    assert _same(_parse(rows["τ1"], eq2r), lec["eq18"])
    assert _same(_parse(rows["τ2"], eq2r), lec["eq23"])
    assert _same(_parse(rows["K"], eq2r), lec["eq11"])
    assert _same(_parse(rows["P"], eq2r), lec["eq12"])
    assert _same(_parse(rows["L"].split(" = ", 1)[1], eq2r), lec["eq13"])
    assert str(eq2r) == text


def test_2r_structure_M_C_g(eq2r):
    e = eq2r
    qdd, qd = sp.Matrix(e.qdd), sp.Matrix(e.qd)
    assert e.M == e.M.T
    assert sp.simplify(e.tau.jacobian(e.qdd) - e.M) == sp.zeros(2, 2)
    assert sp.expand(e.M * qdd + e.C * qd + e.g + e.friction - e.tau) == sp.zeros(2, 1)
    Mdot = sum((e.M.diff(q) * v for q, v in zip(e.q, e.qd)), sp.zeros(2, 2))
    N = sp.expand(Mdot - 2 * e.C)
    assert sp.simplify(N + N.T) == sp.zeros(2, 2)  # Ṁ - 2C is skew-symmetric
    assert e.friction == sp.zeros(2, 1)


def test_2r_latex(eq2r):
    tex = eq2r.latex()
    assert tex.count(r"\begin{align*}") == 1 and tex.rstrip().endswith(r"\end{align*}")
    assert tex.count("{") == tex.count("}")
    assert tex.count(r"\left(") == tex.count(r"\right)")
    line = next(x for x in tex.splitlines() if x.strip().startswith(r"\tau_{1}"))
    assert line.strip() == (
        r"\tau_{1} &= \left(m_{1} L_{1}^{2} + m_{2} L_{1}^{2} + m_{2} L_{2}^{2} + 2 m_{2} L_{1} "
        r"L_{2} C_{2}\right) \ddot{\theta}_{1} + \left(m_{2} L_{2}^{2} + m_{2} L_{1} L_{2} C_{2}"
        r"\right) \ddot{\theta}_{2} - 2 m_{2} L_{1} L_{2} S_{2} \dot{\theta}_{1} \dot{\theta}_{2}"
        r" - m_{2} L_{1} L_{2} S_{2} \dot{\theta}_{2}^{2} + g \left(m_{1} L_{1} + m_{2} L_{1}"
        r"\right) C_{1} + g m_{2} L_{2} C_{12} \\"
    )
    # matrix entries carry a comma: C_{12} on the right is cos(θ1 + θ2), not C[1,2]
    lhs_all = [x.split("&=")[0].strip() for x in tex.splitlines() if "&=" in x]
    assert "C_{12}" not in lhs_all and "C_{1,2}" in lhs_all
    for lhs in (
        r"M_{1,2} = M_{2,1} &=",
        r"C_{2,1} &=",
        r"g_{2} &=",
        r"K &=",
        r"P &=",
        r"L = K - P &=",
    ):
        assert lhs in tex


def _lambdify(eq, exprs):
    args = [*eq.q, *eq.qd, *eq.qdd, *eq.parameters.values()]
    return sp.lambdify(args, exprs, "numpy", dummify=True)


def _batch(f, N, *arrays):
    out = f(*[col for a in arrays for col in np.atleast_2d(a).T])
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (N,)) for v in out], axis=-1)


@pytest.mark.parametrize(
    "robot",
    [
        models.random_chain(3, seed=11),
        models.random_chain(3, seed=5, prismatic_fraction=0.34, friction=True, armature=True),
    ],
    ids=["random_3", "random_3_prismatic_friction"],
)
def test_random_3dof_chain_matches_numeric_dynamics(robot):
    eq = models.equations(robot)
    dyn = models.derive(robot)
    assert eq.parameters  # masses, inertias and g are symbolic by default
    n, N = 3, 50
    rng = np.random.default_rng(7)
    Q = rng.uniform(-np.pi, np.pi, (N, n))
    QD = rng.uniform(-2, 2, (N, n))
    QDD = rng.uniform(-5, 5, (N, n))
    P = np.tile([eq.values[k] for k in eq.parameters], (N, 1))
    tau = _batch(_lambdify(eq, list(eq.tau)), N, Q, QD, QDD, P)
    np.testing.assert_allclose(tau, dyn.inverse_dynamics(Q, QD, QDD), rtol=0, atol=1e-10)
    M = _batch(_lambdify(eq, list(eq.M)), N, Q, QD, QDD, P).reshape(N, n, n)
    np.testing.assert_allclose(M, dyn.mass_matrix(Q), rtol=0, atol=1e-10)
    C = _batch(_lambdify(eq, list(eq.C)), N, Q, QD, QDD, P).reshape(N, n, n)
    np.testing.assert_allclose(C, dyn.coriolis(Q, QD), rtol=0, atol=1e-10)
    g = _batch(_lambdify(eq, list(eq.g)), N, Q, QD, QDD, P)
    np.testing.assert_allclose(g, dyn.gravity(Q), rtol=0, atol=1e-10)
    E = _batch(_lambdify(eq, [eq.kinetic_energy, eq.potential_energy]), N, Q, QD, QDD, P)
    np.testing.assert_allclose(E[:, 0], dyn.kinetic_energy(Q, QD), rtol=0, atol=1e-10)
    np.testing.assert_allclose(E[:, 1], dyn.potential_energy(Q), rtol=0, atol=1e-10)


def test_symbols_are_real_parameters():
    """Substituting other values gives the dynamics of the robot with those values."""
    eq = models.equations(models.planar_nr(4, inertia="rod"))
    masses, lengths = (1.5, 0.7, 2.0, 0.4), (0.9, 0.6, 0.5, 0.3)
    other = models.planar_nr(4, masses=masses, lengths=lengths, g=3.7, inertia="rod")
    vals = {"g": 3.7}
    for k in range(4):
        vals[f"m{k + 1}"], vals[f"L{k + 1}"] = masses[k], lengths[k]
        vals[f"Iyy{k + 1}"] = vals[f"Izz{k + 1}"] = masses[k] * lengths[k] ** 2 / 12
    assert set(eq.parameters) == set(vals)
    N = 20
    rng = np.random.default_rng(3)
    Q, QD, QDD = rng.uniform(-2, 2, (3, N, 4))
    P = np.tile([vals[k] for k in eq.parameters], (N, 1))
    tau = _batch(_lambdify(eq, list(eq.tau)), N, Q, QD, QDD, P)
    np.testing.assert_allclose(
        tau, models.derive(other).inverse_dynamics(Q, QD, QDD), rtol=0, atol=1e-10
    )


def test_no_symbols_keeps_numbers():
    robot = models.planar_2r(m1=2.0, m2=0.5, l1=0.8, l2=0.6)
    eq = models.equations(robot, symbols={})
    assert eq.parameters == {} and "Parameters: none" in eq.text()
    assert eq.tau.free_symbols <= set(eq.q + eq.qd + eq.qdd)
    dyn = models.derive(robot)
    q, qd, qdd = np.array([0.3, -0.7]), np.array([1.1, 0.4]), np.array([-0.2, 0.9])
    sub = dict(zip(eq.q + eq.qd + eq.qdd, [*q, *qd, *qdd]))
    got = np.array([float(v.subs(sub)) for v in eq.tau])
    np.testing.assert_allclose(got, dyn.inverse_dynamics(q, qd, qdd), atol=1e-12)


def test_custom_symbols_and_factor():
    robot = models.pendulum(m=2.0, l=0.5, damping=0.3)
    eq = models.equations(robot, symbols={"M": "bob.mass", "ell": ("bob.com[1]", -1.0)})
    th, thd, thdd = eq.q[0], eq.qd[0], eq.qdd[0]
    M, ell = eq.parameters["M"], eq.parameters["ell"]
    assert eq.values == {"M": 2.0, "ell": 0.5}
    want = M * ell**2 * thdd + 9.81 * M * ell * sp.sin(th) + 0.3 * thd
    assert sp.expand(eq.tau[0] - want).free_symbols == set()
    assert abs(float(sp.expand(eq.tau[0] - want))) < 1e-12
    assert "τ1 = M ell² θ̈1 + 9.81 M ell S1 + 0.3 θ̇1" in eq.text()


def test_cart_pole_closed_form():
    eq = models.equations(models.cart_pole())
    x, th = eq.q
    xd, thd = eq.qd
    xdd, thdd = eq.qdd
    mc, mp, l, g = (eq.parameters[k] for k in ("m1", "m2", "L2", "g"))
    tau1 = (mc + mp) * xdd + mp * l * sp.cos(th) * thdd - mp * l * sp.sin(th) * thd**2
    tau2 = mp * l * sp.cos(th) * xdd + mp * l**2 * thdd + mp * g * l * sp.sin(th)
    assert _same(eq.tau[0], tau1) and _same(eq.tau[1], tau2)
    assert str(x) == "d1" and str(th) == "θ2"
    assert "τ = M(q) q̈ + C(q, q̇) q̇ + g(q)" in eq.text()


def test_default_symbols_of_the_lecture_arm():
    spec = default_symbols(models.planar_2r())
    assert spec == {
        "m1": [("link1.mass", 1.0)],
        "m2": [("link2.mass", 1.0)],
        "L1": [("joint2.origin_xyz[0]", 1.0), ("link1.com[0]", 1.0)],
        "L2": [("link2.com[0]", 1.0)],
        "g": [("gravity", 1.0)],
    }


@pytest.mark.parametrize(
    "symbols, match",
    [
        ({"m1": "link9.mass"}, "unknown link 'link9'"),
        ({"m1": "joint9.origin_xyz[0]"}, "unknown joint 'joint9'"),
        ({"m1": "link1.weight"}, "cannot read field"),
        ({"m1": "link1.com"}, "needs 1 index"),
        ({"m1": "link1.com[3]"}, "index out of range"),
        ({"m1": 5}, "must be a string"),
        ({"L": ["link1.com[0]", ("link2.mass", 2.0)]}, "values disagree"),
        ({"a": "link1.mass", "b": "link1.mass"}, "given to both 'a' and 'b'"),
        ({"a": "gravity", "b": "gravity[1]"}, "given to both"),
        ({"a": ("link1.mass", 0.0)}, "factor must be finite and nonzero"),
        ({"a": ("link1.mass", "x")}, "factor must be a number"),
        ({"1m": "link1.mass"}, "Python identifier"),
        ({"θ1": "link1.mass"}, "taken by a joint variable"),
        ({"a": []}, "lists no field"),
        ("m1", "must be a dict"),
    ],
)
def test_symbol_errors(symbols, match):
    with pytest.raises(ValueError, match=match):
        models.equations(models.planar_2r(), symbols=symbols)


def test_two_gravity_components_are_fine():
    eq = models.equations(models.planar_2r(), symbols={"gx": "gravity[0]", "gy": "gravity[1]"})
    assert eq.values == {"gx": 0.0, "gy": -9.81}
    with pytest.raises(ValueError, match="gravity is zero"):
        models.equations(models.planar_nr(2, g=0.0), symbols={"g": "gravity"})
    # slider's gravity is along -z, orthogonal to its rail: no gravity term, and g unused
    eq = models.equations(models.slider())
    assert eq.g == sp.zeros(1, 1) and "g =" not in eq.text().split("Parameters:")[1]


def test_refuses_large_models_with_clear_errors():
    with pytest.raises(ValueError, match="9 dof"):
        models.equations(models.random_chain(9, seed=0))
    robot = models.random_chain(3, seed=1)
    with pytest.raises(ValueError, match="random_3.*max_instructions=100"):
        models.equations(robot, max_instructions=100)
    with pytest.raises(ValueError, match="random_3.*max_work=1000"):
        models.equations(robot, max_work=1000)
    with pytest.raises(ValueError, match="random_3.*max_terms=10"):
        models.equations(robot, max_terms=10)
    with pytest.raises(ValueError, match="robot must be a models.Robot"):
        models.equations("planar_2r")
    with pytest.raises(ValueError, match="coulomb_smoothing"):
        models.equations(models.planar_2r(), coulomb_smoothing=0.0)


@pytest.mark.slow
def test_default_limits_refuse_a_5dof_spatial_chain():
    with pytest.raises(ValueError, match="too large"):
        models.equations(models.random_chain(5, seed=1))


def test_main_prints_text_and_latex(capsys):
    assert main(["planar_2r"]) == 0
    assert capsys.readouterr().out == PLANAR_2R_TEXT
    assert main(["planar_2r", "--latex"]) == 0
    assert r"\tau_{2} &=" in capsys.readouterr().out
    assert main(["planar_3r", "--numeric"]) == 0
    assert "Parameters: none" in capsys.readouterr().out


def test_short_and_long_names_are_the_same_objects(eq2r):
    assert eq2r.K is eq2r.kinetic_energy and eq2r.P is eq2r.potential_energy
    assert eq2r.L is eq2r.lagrangian
    assert eq2r.torque is eq2r.tau and eq2r.mass_matrix is eq2r.M
    assert eq2r.coriolis is eq2r.C and eq2r.gravity is eq2r.g
    import sympy as sp

    assert sp.simplify(eq2r.L - (eq2r.K - eq2r.P)) == 0
