"""One home for the real robots used by tests and benchmarks (test/bench-only).

The URDFs come from the ``example-robot-data`` package (its files live under the ``cmeel``
prefix, there is no Python loader). Pinocchio is the oracle; it is imported lazily here.

* :func:`panda` — Franka Panda, fingers locked at 0 (7 dof), tool frame ``panda_hand_tcp``.
* :func:`ur5` — Universal Robots UR5 (6 dof), tool frame ``tool0``.
* :func:`pin_model` — the matching Pinocchio model (fingers locked the same way).
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np

import models

PANDA_LOCKED = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
_FILES = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
}
TOOL_FRAME = {"panda": "panda_hand_tcp", "ur5": "tool0"}
#: Collision spheres of the UR5's links, (centre in the link frame [m], radius [m]): its
#: URDF has collision meshes only, which are not read (``models.geometry``).
UR5_SPHERES = {
    "shoulder_link": [([0.0, 0.0, 0.0], 0.075)],
    "upper_arm_link": [([0.0, 0.0, 0.14], 0.06), ([0.0, 0.0, 0.28], 0.06)],
    "forearm_link": [([0.0, 0.0, 0.13], 0.05), ([0.0, 0.0, 0.26], 0.05)],
    "wrist_1_link": [([0.0, 0.0, 0.0], 0.045)],
    "wrist_2_link": [([0.0, 0.0, 0.0], 0.045)],
    "wrist_3_link": [([0.0, 0.05, 0.0], 0.045)],
}


def urdf_path(name: str) -> Path:
    """Path of an example-robot-data URDF ('panda', 'ur5' or 'xarm7')."""
    dist = importlib.metadata.distribution("example-robot-data")
    root = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    path = root / _FILES[name]
    if not path.is_file():
        raise FileNotFoundError(f"example-robot-data URDF not found: {path}")
    return path


def panda(*, friction: bool = True) -> tuple[models.Robot, Path]:
    """(Robot, urdf path) of the Panda with locked fingers; ``friction=False`` zeroes it."""
    path = urdf_path("panda")
    return models.from_urdf(
        path, tip=TOOL_FRAME["panda"], locked=PANDA_LOCKED, friction=friction
    ), path


def ur5(*, friction: bool = True) -> tuple[models.Robot, Path]:
    """(Robot, urdf path) of the UR5 with tool frame ``tool0``."""
    path = urdf_path("ur5")
    return models.from_urdf(path, tip=TOOL_FRAME["ur5"], friction=friction), path


def robot(name: str, **kw) -> tuple[models.Robot, Path]:
    return {"panda": panda, "ur5": ur5}[name](**kw)


def pin_model(name: str, armature=None):
    """(pin.Model, pin.Data) from the same URDF; Panda fingers locked at 0."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf_path(name)))
    if name == "panda":
        ids = [model.getJointId(j) for j in PANDA_LOCKED]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    if armature is not None:
        model.armature = np.broadcast_to(np.asarray(armature, dtype=float), (model.nv,)).copy()
    return model, model.createData()


def random_states(robot: models.Robot, n: int, seed: int = 0):
    """(q, qd, qdd) each (n, n_dof): q within limits (±π where unlimited), qd, qdd ~ U(-2, 2)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.limits.q_lower, -np.pi)
    up = np.minimum(robot.limits.q_upper, np.pi)
    q = rng.uniform(lo, up, size=(n, robot.n_dof))
    qd = rng.uniform(-2, 2, size=(n, robot.n_dof))
    qdd = rng.uniform(-2, 2, size=(n, robot.n_dof))
    return q, qd, qdd
