"""Collocation methods: tableaus, exactness on the block move, trapezoidal convergence."""

import numpy as np
import pytest

import models
import ocp
from ocp.collocation.methods import CollocationPolynomial, integrate


@pytest.fixture(scope="module")
def slider():
    return models.derive(models.slider(1.0))


def block_move(dyn, method, formulation="inverse"):
    problem = ocp.Problem(dyn, T=1.0, q0=[0.0], qT=[1.0])
    # the oracles are those of the given mesh: no refinement
    return ocp.solve(problem, method, formulation=formulation, max_refinements=0)


def test_tableaus_are_the_textbook_ones():
    np.testing.assert_allclose(ocp.Trapezoidal(3).A, [[0, 0], [0.5, 0.5]])
    np.testing.assert_allclose(ocp.Trapezoidal(3).b, [0.5, 0.5])
    hs = ocp.HermiteSimpson(3)
    np.testing.assert_allclose(hs.A, [[0, 0, 0], [5 / 24, 1 / 3, -1 / 24], [1 / 6, 2 / 3, 1 / 6]])
    np.testing.assert_allclose(hs.b, [1 / 6, 2 / 3, 1 / 6])
    # Radau IIA, 2 stages: c = (1/3, 1), A = [[5/12, -1/12], [3/4, 1/4]]
    r2 = ocp.Radau(3, degree=2)
    np.testing.assert_allclose(r2.points, [1 / 3, 1])
    np.testing.assert_allclose(r2.A, [[5 / 12, -1 / 12], [3 / 4, 1 / 4]], atol=1e-12)
    np.testing.assert_allclose(ocp.Radau(2, degree=1).A, [[1.0]])


@pytest.mark.parametrize("degree", range(1, 10))
def test_radau_quadrature_exact_to_degree_2d_minus_2(degree):
    m = ocp.Radau(1, degree=degree)
    for k in range(2 * degree - 1):
        assert m.b @ m.points**k == pytest.approx(1.0 / (k + 1), abs=1e-11)
    assert m.points[-1] == 1.0 and m.b.sum() == pytest.approx(1.0)


def test_integrate_matches_tableau_on_numbers():
    hs = ocp.HermiteSimpson(1)
    vals = [np.array([1.0]), np.array([2.0]), np.array([4.0])]
    out = integrate(hs.b, 0.5, np.array([1.0]), vals)
    assert out[0] == pytest.approx(1.0 + 0.5 * (1 / 6 + 4 / 3 + 4 / 6))


@pytest.mark.parametrize("N", [2, 3, 7])
@pytest.mark.parametrize(
    "make", [ocp.HermiteSimpson, lambda N: ocp.Radau(N, degree=3), lambda N: ocp.Radau(N, degree=5)]
)
def test_block_move_exact_for_hermite_simpson_and_radau(slider, make, N):
    sol = block_move(slider, make(N))
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(12.0, abs=1e-6)
    # the collocation polynomials reproduce the analytic optimum between the nodes
    t = np.linspace(0, 1, 37)
    s = sol.trajectory.sample(t)
    np.testing.assert_allclose(s.q[:, 0], 3 * t**2 - 2 * t**3, atol=1e-8)
    np.testing.assert_allclose(s.qd[:, 0], 6 * t - 6 * t**2, atol=1e-8)
    np.testing.assert_allclose(s.tau[:, 0], 6 - 12 * t, atol=1e-7)


def test_block_move_forward_formulation_same_optimum(slider):
    assert block_move(slider, ocp.HermiteSimpson(2), "forward").cost == pytest.approx(
        12.0, abs=1e-6
    )


def test_trapezoidal_reference_value_and_convergence(slider):
    J10 = block_move(slider, ocp.Trapezoidal(10)).cost
    assert J10 == pytest.approx(12.46106, abs=1e-4)
    costs = [block_move(slider, ocp.Trapezoidal(N)).cost for N in (10, 20, 40, 80)]
    assert all(a > b > 12.0 for a, b in zip(costs, costs[1:]))
    # second order: the error shrinks ~4x per halving of h
    err = np.array(costs) - 12.0
    assert np.all(err[:-1] / err[1:] > 3.5)


def test_collocation_polynomial_interpolates_the_points(slider):
    sol = block_move(slider, ocp.Radau(4, degree=3))
    traj = sol.trajectory
    poly = traj.interpolation
    assert isinstance(poly, CollocationPolynomial)
    vals = poly(traj.t)
    for k in ("q", "qd", "qdd", "tau"):
        np.testing.assert_allclose(vals[k], getattr(traj, k), atol=1e-9)
    assert traj.meta["source"] == "ocp" and traj.meta["method"] == "radau"
    assert traj.meta["cost"] == pytest.approx(sol.cost)


@pytest.mark.parametrize(
    "make, msg",
    [
        (lambda: ocp.Trapezoidal(0), "N"),
        (lambda: ocp.HermiteSimpson(2.5), "N"),
        (lambda: ocp.HermiteSimpson(True), "N"),
        (lambda: ocp.Radau(5, degree=0), "degree"),
        (lambda: ocp.Radau(5, degree=10), "degree"),
        (lambda: ocp.Radau(5, degree=2.0), "degree"),
    ],
)
def test_method_bad_inputs(make, msg):
    with pytest.raises(ValueError, match=msg):
        make()
