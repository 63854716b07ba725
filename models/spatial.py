"""Rotations and rigid transforms (numpy, plus CasADi where the derivation needs them).

Conventions follow URDF: ``rpy`` is roll-pitch-yaw about fixed x, y, z, so
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``. Transforms are 4x4 homogeneous matrices.
"""

from __future__ import annotations

import casadi as cs
import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy) -> np.ndarray:
    """(3,) roll, pitch, yaw [rad] -> (3, 3) rotation matrix."""
    r, p, y = (float(v) for v in rpy)
    R = rot_z(y) @ rot_y(p) @ rot_x(r)
    # Snap round-off so that exact quarter turns give exact zeros (sparser SX graphs).
    R[np.abs(R) < 1e-15] = 0.0
    return R


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> (3,) roll, pitch, yaw [rad] (inverse of :func:`rpy_to_matrix`)."""
    R = np.asarray(R, dtype=float)
    sy = -R[2, 0]
    sy = min(1.0, max(-1.0, sy))
    pitch = np.arcsin(sy)
    if abs(sy) < 1.0 - 1e-12:
        roll = np.arctan2(R[2, 1], R[2, 2])
        yaw = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = np.arctan2(-R[0, 1], R[1, 1])
    return np.array([roll, pitch, yaw])


def homogeneous(R=None, p=None) -> np.ndarray:
    """(4, 4) transform of rotation ``R`` (3, 3) (identity if None) and translation ``p``
    (3,) [m] (zero if None)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def transform(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """xyz [m] and rpy [rad] -> (4, 4) homogeneous transform."""
    return homogeneous(rpy_to_matrix(rpy), np.asarray(xyz, dtype=float))


def axis_angle(axis, angle):
    """Rodrigues rotation about a unit ``axis`` (numpy (3,)) by ``angle`` (numeric or CasADi).

    Returns a 3x3 CasADi SX when ``angle`` is symbolic. Components of ``axis`` that are
    exactly zero produce no symbolic operations.
    """
    a = np.asarray(axis, dtype=float)
    if isinstance(angle, (cs.SX, cs.MX)):
        c, s = cs.cos(angle), cs.sin(angle)
        R = cs.SX(3, 3) if isinstance(angle, cs.SX) else cs.MX(3, 3)
        t = 1 - c
        for i in range(3):
            for j in range(3):
                e = 0
                if a[i] * a[j] != 0.0:
                    e = t * (a[i] * a[j]) if (i != j) else (a[i] * a[i]) * t
                if i == j:
                    e = e + c
                else:
                    k = 3 - i - j
                    sign = 1.0 if (i, j) in ((2, 1), (0, 2), (1, 0)) else -1.0
                    if a[k] != 0.0:
                        e = e + sign * a[k] * s
                R[i, j] = e
        return R
    c, s = np.cos(angle), np.sin(angle)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
