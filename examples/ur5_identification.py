"""UR5 identification: excite, measure, identify, and feed forward with the result.

1. The "real" UR5 carries a 1.5 kg payload at ``tool0`` and has viscous and Coulomb
   friction; its model (the URDF) knows neither.
2. An excitation trajectory (``ocp.excitation``: a 10 s Fourier series within velocity and
   acceleration limits, minimising the base regressor's condition number) is "measured"
   at 1 kHz: q exactly (encoder grade), τ from the real robot's inverse dynamics plus
   white noise of σ = 0.5 N·m. q̇ and q̈ are not given: ``ocp.identify`` differentiates q
   with its zero-phase filter.
3. ``ocp.identify`` (physically consistent) gives the base parameters, their standard
   errors and a new Robot; the payload mass they imply is printed with its standard error.
4. On a fresh validation trajectory, the feedforward torque of the nominal and of the
   identified model is compared with the real robot's torque, and a computed-torque
   controller built on each model tracks it on the real robot (``ocp.track``).

Run:  python examples/ur5_identification.py [--urdf PATH] [--duration SECONDS]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import models
import ocp
from models.regressor import link_parameters

HERE = Path(__file__).resolve().parent
DEFAULT_URDF = HERE / "robots" / "ur5_robot.urdf"
PAYLOAD = 1.5  # kg, unknown to the model
SIGMA = 0.5  # N·m, torque measurement noise
VISCOUS = np.array([3.0, 3.0, 2.0, 1.0, 1.0, 1.0])  # N·m·s/rad
COULOMB = np.array([4.0, 4.0, 3.0, 1.5, 1.5, 1.5])  # N·m
GAINS = {"Kp": 100.0, "Kd": 20.0}  # 1/s², 1/s: soft, so the feedforward matters


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", type=Path, default=DEFAULT_URDF)
    ap.add_argument("--duration", type=float, default=10.0, help="excitation length [s]")
    args = ap.parse_args(argv)
    T = args.duration

    nominal = models.from_urdf(args.urdf, tip="tool0", friction=False)
    real = nominal
    for j, b, fc in zip(nominal.joint_names, VISCOUS, COULOMB):
        real = real.replace_joint(j, viscous=float(b), coulomb=float(fc))
    dyn_real = models.derive(real, parameters={"payload_mass": PAYLOAD})
    dyn = models.derive(nominal)
    limits = nominal.limits.replace(velocity=2.0, acceleration=4.0)

    t0 = time.perf_counter()
    excite = ocp.excitation(dyn, T=T, limits=limits, harmonics=5)
    print(
        f"excitation: {T:g} s, condition number {excite.meta['condition_number']:.1f} "
        f"(best random start {excite.meta['start_condition_number']:.1f}), "
        f"{time.perf_counter() - t0:.1f} s"
    )
    rng = np.random.default_rng(0)
    tau = dyn_real.inverse_dynamics(excite.q, excite.qd, excite.qdd)
    measured = ocp.Trajectory(
        excite.t,
        excite.q,
        tau=tau + rng.normal(0.0, SIGMA, tau.shape),
        joint_names=nominal.joint_names,
    )

    t0 = time.perf_counter()
    ident = ocp.identify(dyn, measured)
    print(
        f"identify: {ident.n_samples} samples, {len(ident.names)} base parameters, "
        f"residual RMS {np.round(ident.residual_rms, 3)} N·m, "
        f"{time.perf_counter() - t0:.2f} s, realisable: {ident.realisable}"
    )
    n = dyn.n_dof
    D = np.zeros((13 * n, 1 + 2 * n))  # the payload, and each friction coefficient
    D[10 * (n - 1) : 10 * n, 0] = link_parameters(1.0, nominal.tool_xyz, np.zeros((3, 3)))
    for k in range(n):
        D[10 * n + 3 * k, 1 + 2 * k] = D[10 * n + 3 * k + 1, 2 + 2 * k] = 1.0
    a, se = ident.change_along(D)
    print(f"payload mass: {a[0]:.4f} ± {se[0]:.4f} kg (true {PAYLOAD} kg)")
    print(f"viscous: {np.round(a[1::2], 3)} (true {VISCOUS})")
    print(f"Coulomb: {np.round(a[2::2], 3)} (true {COULOMB})")

    dyn_id = models.derive(ident.robot)
    waypoints = [[0.0, -1.57, 1.57, 0.0, 0.0, 0.0], [1.2, -0.8, 1.0, -0.6, 0.8, 1.0]]
    val = ocp.reference_through(
        [*waypoints, waypoints[0]], v_max=2.0, a_max=4.0, j_max=40.0, dyn=dyn
    )
    tau_real = dyn_real.inverse_dynamics(val.q, val.qd, val.qdd)
    out = {"payload": float(a[0]), "payload_se": float(se[0])}
    for label, model in (("nominal", dyn), ("identified", dyn_id)):
        table = ocp.feedforward(model, val)
        err = np.sqrt(np.mean((table.trajectory.tau - tau_real) ** 2, axis=0))
        res = ocp.track(dyn_real, table, GAINS, controller="computed_torque", model=model)
        print(f"{label:>10}: feedforward τ error RMS {np.round(err, 3)} N·m")
        print(
            f"{'':>10}  tracking error RMS {np.round(res.rms, 6)} rad, max {res.max.max():.2e} rad"
        )
        out[label] = {"tau_rms": err, "track_rms": res.rms, "track_max": res.max}
    return out


if __name__ == "__main__":
    main()
