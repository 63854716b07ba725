"""UR5 feedforward table: ruckig reference → computed-torque feedforward → limits → exports.

1. A jerk-limited ruckig reference through four waypoints (passing through the interior
   ones), sampled at 1 kHz on a uniform grid.
2. Its feedforward torque table τ_ff = ID(q_r, q̇_r, q̈_r) with the per-term breakdown
   (inertial, Coriolis, gravity, friction, armature), checked against the UR5's velocity
   limits and its drives' continuous rating (40 % of the URDF's effort limits), with the
   reference's acceleration and jerk bounds, and fitted to them
   two ways, side by side: a uniform time stretch by one factor k, and the time-optimal
   retiming of the same path (``ocp.retime``: the fastest timing that meets every limit
   everywhere). The retimed table is the one exported, and the path velocity ṡ(s) is
   plotted against its limit curves.
3. Exports: CSV, .npz and a C header for an embedded controller, a plot of the per-term
   breakdown and one of the path velocity.
4. A closed-loop check: computed torque with the nominal model on a UR5 that carries an
   unmodelled 2 kg payload, reporting RMS and max tracking error per joint.

The URDF is the copy bundled in ``examples/robots/ur5_robot.urdf`` (from example-robot-data,
see its README), so nothing beyond this package is needed; ``--urdf`` takes another path.

Run:  python examples/ur5_feedforward.py [--out DIR] [--urdf PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import models
import ocp
from ocp.plotting import plot_path_velocity, plot_torque_terms

HERE = Path(__file__).resolve().parent
DEFAULT_URDF = HERE / "robots" / "ur5_robot.urdf"
WAYPOINTS = np.array(
    [
        [0.0, -1.5708, 1.5708, 0.0, 0.0, 0.0],
        [0.8, -1.0, 1.2, -0.4, 0.6, 0.5],
        [1.6, -0.6, 0.6, 0.3, -0.4, 1.2],
        [0.4, -1.2, 1.8, 0.0, 0.3, -0.5],
    ]
)
A_MAX = 6.0  # rad/s² (URDF has no acceleration limit)
J_MAX = 40.0  # rad/s³
RATE = 1000.0  # Hz
PAYLOAD = 2.0  # kg, unknown to the controller
GAINS = {"Kp": 400.0, "Kd": 40.0}  # 1/s², 1/s: critically damped error dynamics
#: The drives' continuous rating as a fraction of the URDF's (peak) effort limits: the
#: table is judged, stretched and retimed against these.
EFFORT_RATING = 0.4


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("out/ur5_feedforward"),
        help="output folder (default out/ur5_feedforward)",
    )
    ap.add_argument("--urdf", type=Path, default=DEFAULT_URDF, help="UR5 URDF file")
    args = ap.parse_args(argv)
    if not args.urdf.is_file():
        ap.error(f"no URDF at {args.urdf}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    robot = models.from_urdf(args.urdf, tip="tool0")
    dyn = models.derive(robot)
    ref = ocp.reference_through(
        WAYPOINTS, a_max=A_MAX, j_max=J_MAX, robot=robot, mode="pass", rate=RATE, discrete=True
    )
    print(
        f"reference: {ref.meta['duration']:.3f} s, segments {np.round(ref.meta['segment_durations'], 3)}"
    )
    rated = robot.limits.replace(effort=EFFORT_RATING * robot.limits.effort)
    table = ocp.feedforward(dyn, ref, compile=True, limits=rated)
    check = table.check()
    print(check)
    uniform = table.fit_to_limits(method="uniform")
    retimed = table.fit_to_limits(method="retime")
    print(f"uniform: {uniform.message}\nretimed: {retimed.message}")
    print(f"  {'':10s} {'duration [s]':>12s} {'peak |τ|/limit':>15s} {'peak |q̇|/limit':>15s}")
    for name, fit in (("reference", None), ("uniform", uniform), ("retimed", retimed)):
        t = table if fit is None else fit.table
        m = t.margins()
        print(
            f"  {name:10s} {t.trajectory.duration:12.4f} {1 - m['effort_ratio'].min():15.4f} "
            f"{1 - m['velocity_ratio'].min():15.4f}"
        )
    fit = retimed if retimed.ok else uniform
    if not fit.ok:
        raise SystemExit(f"cannot fit the limits: {fit.message}")
    ref, table, k = fit.reference, fit.table, fit.k
    print(table.check())
    pk = table.peaks()
    for name, tau, power in zip(table.joint_names, pk["torque"], pk["power"]):
        print(f"  {name:20s} peak |τ| {tau:8.3f} N·m   peak |τ·q̇| {power:8.2f} W")

    files = {
        "csv": table.to_csv(out / "ur5_feedforward.csv"),
        "npz": table.save(out / "ur5_feedforward.npz"),
        "header": table.to_c_header(out / "ur5_feedforward.h", "ur5_ff"),
        "plot": out / "ur5_torque_terms.png",
        "path_velocity": out / "ur5_path_velocity.png",
    }
    plot_torque_terms(table.trajectory, files["plot"], title="UR5 feedforward: torque terms")
    if fit.status == "retimed":
        plot_path_velocity(
            ref,
            files["path_velocity"],
            others={"reference": 1.0, f"uniform stretch (k = {uniform.k:.3g})": 1 / uniform.k},
            title=f"UR5: retimed in {ref.duration:.3f} s, uniform {uniform.reference.duration:.3f} s",
        )
    else:
        del files["path_velocity"]

    heavy = models.derive(robot, parameters={"payload_mass": PAYLOAD})
    res = ocp.track(heavy, table, GAINS, controller="computed_torque", model=dyn)
    print(f"with an unmodelled {PAYLOAD:g} kg payload, {res}")
    for key, path in files.items():
        print(f"wrote {key}: {path}")
    return {
        "table": table,
        "k": k,
        "uniform": uniform,
        "retimed": retimed,
        "tracking": res,
        "files": files,
    }


if __name__ == "__main__":
    main()
