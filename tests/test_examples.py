"""The examples run and print what they claim: examples/lecture_2r.py as a script (the
lecture's torques, eqs. 18 and 23, corrected), the others through their ``main(out)``, each
checked against a law it shows. (cart_pole_swingup and ur5_feedforward have their own test
files.)"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.lecture import lecture_terms

ROOT = Path(__file__).resolve().parents[1]


def _vector(label: str, text: str) -> np.ndarray:
    m = re.search(rf"^{label}\s*=\s*\[([^\]]*)\]", text, flags=re.M)
    assert m, f"no '{label} = [...]' line in the output:\n{text}"
    return np.array([float(v) for v in m.group(1).split()])


def test_lecture_2r_example_prints_the_lecture_torques():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "lecture_2r.py")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        check=True,
    ).stdout
    q, qd, qdd, tau = (_vector(k, out) for k in ("q", "qd", "qdd", "tau"))
    np.testing.assert_allclose(q, [np.pi / 6, np.pi / 4], rtol=1e-7)
    # the lecture's closed form with m1 = m2 = 1 kg, L1 = L2 = 1 m, g = 9.81 m/s²
    terms1, terms2 = lecture_terms(1.0, 1.0, 1.0, 1.0, 9.81, q[None], qd[None], qdd[None])
    tau1, tau2 = terms1.sum(axis=1)[0], terms2.sum(axis=1)[0]
    np.testing.assert_allclose(tau, [tau1, tau2], rtol=1e-7)  # numpy prints 8 digits
    assert "N*m" in out


def _example(name: str):
    """examples/<name>.py imported as a module (examples/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_waypoints_and_tool_box_example(tmp_path, capsys):
    res = _example("waypoints_and_tool_box").main(tmp_path)
    free, via, tool = res["free"], res["waypoint"], res["waypoint + tool"]
    assert [r["status"] for r in res.values()] == ["ok", "ok", "ok"]
    assert via["waypoint_error"] < 1e-8 and tool["waypoint_error"] < 1e-8  # q(T/2) = q_w
    assert tool["tool_error"] < 1e-8  # the tool at its target at 0.75 T
    assert tool["min_tool_x"] >= -1e-8  # the box x >= 0 holds on the 1 kHz samples
    # unconstrained, the arm goes elsewhere (the box binds), and every constraint costs
    assert free["waypoint_error"] > 0.1 and free["tool_error"] > 0.1 and free["min_tool_x"] < -0.05
    assert free["cost"] < via["cost"] < tool["cost"]
    assert (tmp_path / "arm.png").stat().st_size > 1000
    assert "waypoint + tool  ok: J = " in capsys.readouterr().out


def test_minimum_time_example(tmp_path, capsys):
    res = _example("minimum_time").main(tmp_path)
    assert res["status"] == "ok" and res["fixed_status"] == "ok"
    assert res["T"] < res["fixed_T"]  # faster than the 1.5 s minimum-torque swing
    # the torque limits hold on the 1 kHz samples and bind (bang-bang-like)
    assert 0.98 * res["effort"] < res["peak_torque"] <= res["effort"] * (1 + 1e-6)
    assert not res["shorter_success"]  # 5 % shorter than the minimum time: infeasible
    assert (tmp_path / "minimum_time.png").stat().st_size > 1000
    assert f"minimum time: ok, T = {res['T']:.4f} s" in capsys.readouterr().out


def test_objectives_compared_example(tmp_path, capsys):
    rows = _example("objectives_compared").main(tmp_path)
    assert {k: r["status"] for k, r in rows.items()} == dict.fromkeys(rows, "ok")
    base = rows["torque"]
    # the method's quadrature of ∫τ² dt and the trapezoid on the 1 kHz samples agree
    assert base["cost"] == pytest.approx(base["tau2"], rel=1e-3)
    # optimality: minimum torque has the least ∫τ²; each added term lowers its own measure
    assert all(base["tau2"] <= r["tau2"] * (1 + 1e-4) for r in rows.values())
    assert rows["power"]["power2"] < base["power2"]
    assert rows["abs_power"]["work"] < base["work"]
    assert rows["jerk"]["jerk2"] < 0.5 * base["jerk2"]
    csv = (tmp_path / "objectives.csv").read_text().splitlines()
    assert csv[0] == "objective,status,cost,tau2,power2,work,jerk2" and len(csv) == 5
    assert "abs_power" in capsys.readouterr().out


def test_methods_and_solvers_example(tmp_path):
    rows = _example("methods_and_solvers").main(tmp_path)
    assert len(rows) == 16 and all(r["status"] == "ok" for r in rows.values())
    for (method, solver, formulation), r in rows.items():
        ipopt = rows[method, "ipopt", formulation]["cost"]
        assert r["cost"] == pytest.approx(ipopt, rel=1e-4), (method, solver, formulation)
        inverse = rows[method, solver, "inverse"]["cost"]
        assert r["cost"] == pytest.approx(inverse, rel=1e-4), (method, solver, formulation)
    hs = rows["hermite_simpson", "ipopt", "inverse"]["cost"]
    assert all(r["cost"] == pytest.approx(hs, rel=2e-3) for r in rows.values())  # one optimum
    assert len((tmp_path / "methods.csv").read_text().splitlines()) == 17


def test_dh_robot_example(tmp_path):
    res = _example("dh_robot").main(tmp_path)
    np.testing.assert_allclose(res["tau"], res["tau_catalogue"], rtol=1e-12)
    # horizontal at rest: the static moments g((m1 + m2) l1 + m2 l2), g m2 l2 by hand
    np.testing.assert_allclose(res["static"], [9.81 * 2.9, 9.81 * 0.5], rtol=1e-12)
    assert res["status"] == "ok" and res["cost"] > 0
    latex = res["latex"]
    assert r"\begin{align*}" in latex and r"\ddot{\theta}_{2}" in latex
    assert r"\tau_{1} &=" in latex and "m_{2} L_{1} L_{2}" in latex
    assert (tmp_path / "equations.tex").read_text().strip() == latex.strip()


def test_dask_sweep_example(tmp_path):
    pytest.importorskip("distributed")
    res = _example("dask_sweep").main(tmp_path)
    assert res["n_ok"] == 4
    dask, local = res["dask"], res["local"]
    assert sorted(dask) == sorted(local) == [1.0, 1.2, 1.4, 1.6]
    for T, (status, cost, pid) in dask.items():
        assert status == "ok" and local[T][0] == "ok"
        assert cost == pytest.approx(local[T][1], rel=1e-9)  # where a case ran changes nothing
        assert pid != os.getpid()  # it ran on a Dask worker
    costs = [dask[T][1] for T in sorted(dask)]
    assert all(a > b for a, b in zip(costs, costs[1:]))  # more time, less torque
    assert (tmp_path / "dask" / "summary.csv").is_file()
