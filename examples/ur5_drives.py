"""UR5-class arm with motor drives: a cycle that holds the joint torque limits but not the
motors' continuous (RMS) rating, and the retimed cycle that holds both.

1. The UR5 (``examples/robots/ur5_robot.urdf``) gets a :class:`models.Drive` per joint:
   a 101:1 strain-wave gear on every joint, a larger motor on the base, shoulder and
   elbow and a smaller one on the wrists. Their reflected rotor inertia r²·J_m enters the
   dynamics as armature.
2. A jerk-limited ruckig cycle through four waypoints, repeated with a dwell at the end:
   its feedforward table holds the URDF's joint torque limits (150 and 28 N·m) and the
   motors' peak torque, speed and torque-speed curve, but its RMS motor torque over the
   cycle is above the continuous rating of the shoulder.
3. ``fit_to_limits`` retimes the path with the motor ratings (peak and speed as joint
   bounds in the retiming, then the smallest further stretch that holds the RMS): the
   table that passes, with its electrical energy with and without regeneration.

Drive data. The form follows manufacturers' datasheets (gear unit: ratio, efficiency;
frameless motor: k_t, R, J_m, peak and continuous torque, speed, torque-speed curve), and
the set is "datasheet-like", not UR's own (UR does not publish its motor data): the
101:1 ratio of every joint and the two motor sizes are those of the UR5 e-series model
identified by E. Clochiatti, L. Scalera, P. Boscariol and A. Gasparetto,
"Electro-mechanical modeling and identification of the UR5 e-series robot", Robotica
42 (2024), doi:10.1017/S0263574724000869, built from the gear and motor manufacturers'
datasheets; the values below are representative of harmonic gear units of sizes 20-25
(η ≈ 0.8 driving, lower back-driven) and of frameless BLDC motors of matching size.
Treat them as an example, not as the UR5's identified parameters.

Run:  python examples/ur5_drives.py [--out DIR] [--urdf PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import models
import ocp

HERE = Path(__file__).resolve().parent
DEFAULT_URDF = HERE / "robots" / "ur5_robot.urdf"
#: Size-3 joints (base, shoulder, elbow): 101:1 gear and the larger motor.
LARGE = dict(
    gear_ratio=101.0,
    efficiency=0.80,
    back_efficiency=0.70,
    rotor_inertia=4.0e-5,  # kg·m²
    torque_constant=0.125,  # N·m/A
    resistance=0.50,  # Ω (phase-equivalent)
    peak_torque=2.0,  # N·m: 2.0·101·0.8 = 162 N·m at the joint, above the URDF's 150
    continuous_torque=0.38,  # N·m RMS
    max_speed=340.0,  # rad/s (3250 rpm; the joint's 3.14 rad/s is 317 rad/s here)
    torque_speed=[[0.0, 2.0], [250.0, 2.0], [400.0, 1.0]],  # N·m over rad/s
)
#: Size-1 joints (the wrists): 101:1 gear and the smaller motor.
SMALL = dict(
    LARGE,
    rotor_inertia=1.5e-5,
    torque_constant=0.07,
    resistance=1.8,
    peak_torque=0.40,  # 32 N·m at the joint, above the URDF's 28
    continuous_torque=0.15,
    torque_speed=[[0.0, 0.40], [250.0, 0.40], [400.0, 0.20]],
)
WAYPOINTS = np.array(
    [
        [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
        [1.2, -0.6, 0.4, -1.0, -1.2, 0.8],
        [2.2, -1.2, 1.0, -2.0, -1.8, -0.5],
        [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
    ]
)
A_MAX, J_MAX, RATE = 8.0, 60.0, 1000.0  # rad/s², rad/s³, Hz
DWELL = 0.5  # s at the end of each cycle, holding the pose


def ur5_with_drives(urdf: Path = DEFAULT_URDF) -> models.Robot:
    """The UR5 with the drives above (base, shoulder, elbow LARGE; wrists SMALL)."""
    robot = models.from_urdf(urdf, tip="tool0")
    for i, name in enumerate(robot.joint_names):
        robot = robot.replace_joint(name, drive=models.Drive(**(LARGE if i < 3 else SMALL)))
    return robot


def _row(name: str, table) -> str:
    c = table.check(DWELL)
    rms = table.rms(DWELL)
    cont = np.array([d.continuous_torque for d in table.drives])
    peak = np.abs(table.tau).max(axis=0) / table.limits.effort
    e_regen = table.electrical_energy(True, dwell=DWELL).sum()
    e_loss = table.electrical_energy(False, dwell=DWELL).sum()
    return (
        f"  {name:10s} {table.trajectory.duration:8.3f} {peak.max():10.3f} "
        f"{(rms / cont).max():10.3f} {e_regen:10.1f} {e_loss:10.1f}  "
        f"{'ok' if c.ok else 'FAILS'}"
    )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/ur5_drives"), help="output folder")
    ap.add_argument("--urdf", type=Path, default=DEFAULT_URDF, help="UR5 URDF file")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    robot = ur5_with_drives(args.urdf)
    dyn = models.derive(robot)
    ref = ocp.reference_through(
        WAYPOINTS, a_max=A_MAX, j_max=J_MAX, robot=robot, mode="pass", rate=RATE, discrete=True
    )
    table = ocp.feedforward(dyn, ref)
    print(f"cycle {ref.duration:.3f} s + dwell {DWELL} s; joint torque limits:")
    print(
        f"  {np.round(table.limits.effort, 1)} N·m, peak |τ| {np.round(table.peaks()['torque'], 1)}"
    )
    print(table.check(DWELL))
    fit = table.fit_to_limits(method="retime", dwell=DWELL)
    print(f"fit_to_limits: {fit.status}: {fit.message}")
    if not fit.ok:
        raise SystemExit("no timing holds the drives")
    print(
        f"  {'':10s} {'T [s]':>8s} {'|τ|/limit':>10s} {'RMS/rated':>10s} "
        f"{'E regen':>10s} {'E no regen':>10s}   [J, per cycle with the dwell]"
    )
    print(_row("reference", table))
    print(_row("fitted", fit.table))
    print(fit.table.check(DWELL))
    files = {
        "csv": fit.table.to_csv(args.out / "ur5_drives.csv"),
        "header": fit.table.to_c_header(args.out / "ur5_drives.h", "ur5_drives"),
    }
    for key, path in files.items():
        print(f"wrote {key}: {path}")
    return {"table": table, "fit": fit, "files": files}


if __name__ == "__main__":
    main()
