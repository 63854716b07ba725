"""Closed-loop simulation: our rk4 against scipy's solve_ivp with Pinocchio in the RHS.

Franka Panda (7 dof, from its URDF), 10 s under computed-torque control (Kp = 100/s²,
Kd = 20/s, perfect model) tracking smooth sinusoids, output at 1 kHz (issue 3, acceptance 6):

* ours:   ``ocp.simulate(..., method="rk4")``: 1 ms steps, the controller and forward
  dynamics inside one generated C step function, all steps in a few CasADi calls (compiled
  via ``dyn.compile()``/models.codegen; warm = second run in the process);
* scipy:  ``solve_ivp(RK45)`` with ``pin.crba``/``pin.rnea`` for the controller and
  ``pin.aba`` for the dynamics in a Python right-hand side, ``t_eval`` at 1 kHz, run
  (a) like for like: the same 10 s at 1 kHz, steps of at most 1 ms (``max_step=1e-3``);
      this is the comparison of the goal (issue 3: ours <= 0.1 x scipy+Pinocchio);
  (b) for context, adaptive steps at rtol = 1e-8, atol = 1e-10: about 1,000 steps
      instead of 10,000, so 5,936 right-hand sides instead of our 40,000, and 100-300x
      less accurate than ours (see the tracking errors and the final-state difference).
      Its ratio is the price of our extra accuracy, not of our speed per evaluation,
      which the line "per right-hand side" compares directly.

Prints the wall times, their ratios, the max difference of the final state, and each
side's max tracking error. Timings are the best of a few repeats (the machine may be
shared).

Run:  python benchmarks/simulate_vs_scipy.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pinocchio as pin  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import models  # noqa: E402
import ocp  # noqa: E402
from tests import robots  # noqa: E402

T, RATE = 10.0, 1000
KP, KD = 100.0, 20.0
GOAL = 0.1
Q_NOM = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
AMP = np.array([0.6, 0.4, 0.5, 0.4, 0.8, 0.5, 0.9])
OMEGA = np.linspace(0.6, 1.5, 7)  # rad/s


def reference(t):
    """Analytic q_r, q̇_r, q̈_r at times t (N,) -> three (N, 7) arrays."""
    s, c = np.sin(OMEGA * t[:, None]), np.cos(OMEGA * t[:, None])
    return Q_NOM + AMP * s, AMP * OMEGA * c, -AMP * OMEGA**2 * s


def best(fn, repeats):
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    robot, urdf = robots.panda(friction=False)  # pin.aba models no joint friction
    dyn = models.derive(robot).compile()
    model, data = robots.pin_model("panda")
    t = np.arange(int(round(T * RATE)) + 1) / RATE
    qr, qdr, qddr = reference(t)
    ref = ocp.Trajectory(t, qr, qdr, qddr)
    x0 = np.concatenate([qr[0], qdr[0]])
    n = robot.n_dof

    # the two models agree (forward dynamics at random states)
    q, qd, tau = robots.random_states(robot, 200, seed=1)
    aba = np.array([pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(200)])
    fd_diff = np.abs(dyn.forward_dynamics(q, qd, tau) - aba).max()

    # ---- ours
    ctrl = ocp.ComputedTorque(KP, KD)

    def ours():
        return ocp.simulate(dyn, qr[0], qdr[0], t, controller=ctrl, reference=ref, method="rk4")

    t0 = time.perf_counter()
    sim = ours()
    cold = time.perf_counter() - t0
    warm, sim = best(ours, 5)
    x_ours = np.concatenate([sim.q[-1], sim.qd[-1]])

    # ---- scipy + Pinocchio
    calls = [0]

    def rhs(tt, x):
        calls[0] += 1
        q, qd = x[:n], x[n:]
        s, c = np.sin(OMEGA * tt), np.cos(OMEGA * tt)
        e = Q_NOM + AMP * s - q
        ed = AMP * OMEGA * c - qd
        v = -AMP * OMEGA**2 * s + KD * ed + KP * e
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = M @ v + pin.rnea(model, data, q, qd, np.zeros(n))
        return np.concatenate([qd, pin.aba(model, data, q, qd, tau)])

    results = {}
    for label, kw in (
        ("(a) RK45, max_step=1e-3", dict(max_step=1e-3, rtol=1e-8, atol=1e-10)),
        ("(b) RK45, rtol=1e-8, adaptive", dict(rtol=1e-8, atol=1e-10)),
    ):
        calls[0] = 0

        def run(kw=kw):
            calls[0] = 0
            return solve_ivp(rhs, (0.0, T), x0, method="RK45", t_eval=t, **kw)

        wall, sol = best(run, 2)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        xs = sol.y.T
        results[label] = (wall, calls[0], xs)

    print(f"Panda ({n} dof) from {urdf.name}: computed torque, {T:g} s at {RATE} Hz")
    print(f"  forward dynamics vs pin.aba (200 random states): max |diff| = {fd_diff:.2e} rad/s^2")
    print(
        f"  ours  rk4 (1 ms steps, compiled={sim.meta['compiled']}): warm {warm * 1e3:8.1f} ms"
        f"   cold (first call: build + load) {cold * 1e3:8.1f} ms"
        f"   max tracking error {sim.meta['tracking_error']['max']:.2e} rad"
    )
    for label, (wall, ncalls, xs) in results.items():
        diff = np.abs(xs[-1] - x_ours).max()
        track = np.abs(xs[:, :n] - qr).max()
        print(
            f"  scipy {label:<31}: {wall * 1e3:8.1f} ms ({ncalls} RHS calls)   max tracking error"
            f" {track:.2e} rad   final-state max |ours - scipy| = {diff:.2e}"
        )
    ours_rhs = 4 * (t.size - 1)  # rk4: four right-hand sides per step
    for label, (wall, _, _) in results.items():
        ratio = warm / wall
        if label.startswith("(a)"):
            verdict = f"goal <= {GOAL}: {'met' if ratio <= GOAL else 'NOT met'}"
        else:
            verdict = "context, not the goal: fewer, less accurate steps"
        print(
            f"  ratio ours/scipy {label:<31}: {ratio:.3f} warm, {cold / wall:.3f} cold  ({verdict})"
        )
    for label, (wall, ncalls, _) in results.items():
        per_ours, per_scipy = warm / ours_rhs, wall / ncalls
        print(
            f"  per right-hand side, ours {per_ours * 1e6:.2f} µs vs scipy {label[:3]} "
            f"{per_scipy * 1e6:.1f} µs: ratio {per_ours / per_scipy:.3f}"
        )


if __name__ == "__main__":
    main()
