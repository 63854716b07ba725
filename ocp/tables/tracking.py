"""Closed-loop replay of a torque table's reference: :func:`track` and its :class:`Tracking`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from models.dynamics import Dynamics
from models.errors import InputError
from ocp.tables.table import TorqueTable
from ocp.trajectory import Trajectory

CONTROLLERS = ("computed_torque", "pd", "gravity_pd")


@dataclass
class Tracking:
    """Closed-loop result of :func:`track`: the simulated ``trajectory`` and, per joint,
    ``rms`` and ``max`` |q_r − q| (rad or m) and ``t_max`` [s]."""

    trajectory: Trajectory
    joint_names: list
    rms: np.ndarray
    max: np.ndarray
    t_max: np.ndarray
    controller: str

    def __str__(self) -> str:
        rows = [
            f"  {n}: rms {r:.3e}, max {m:.3e} at t = {t:.4g} s"
            for n, r, m, t in zip(self.joint_names, self.rms, self.max, self.t_max)
        ]
        return f"tracking error ({self.controller}):\n" + "\n".join(rows)


def _gains(gains):
    if isinstance(gains, dict):
        try:
            return gains["Kp"], gains["Kd"]
        except KeyError:
            raise InputError(
                f"track: gains must have keys 'Kp' and 'Kd', got {sorted(gains)}",
                field="track: gains",
                value=sorted(gains),
                rule="keys 'Kp' and 'Kd'",
            ) from None
    try:
        Kp, Kd = gains
    except (TypeError, ValueError):
        raise InputError(
            f"track: gains must be (Kp, Kd) or {{'Kp': ..., 'Kd': ...}}, got {gains!r}",
            field="track: gains",
            value=gains,
            rule="(Kp, Kd) or {'Kp': ..., 'Kd': ...}",
        ) from None
    return Kp, Kd


def track(
    dyn_true: Dynamics,
    table: TorqueTable,
    gains: tuple | dict,
    controller: str = "computed_torque",
    model: Dynamics | None = None,
    *,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    method: str = "cvodes",
    p: ArrayLike | dict | None = None,
    **simulate_options: Any,
) -> Tracking:
    """Simulate ``dyn_true`` under a feedback law following ``table``'s reference.

    Parameters
    ----------
    dyn_true : the plant, a :class:`models.Dynamics` with the table's n joints.
    table : the :class:`TorqueTable` whose trajectory (N >= 2 samples) is the reference.
    gains : (Kp, Kd) or {"Kp": ..., "Kd": ...}, scalars or (n,) [1/s², 1/s for computed
        torque; N·m/rad, N·m·s/rad for the PD laws] (see :mod:`ocp.simulation.controllers`).
    controller : ``"computed_torque"`` (τ = M̂(q̈_r + Kd ė + Kp e) + n̂ with ``model``),
        ``"pd"`` or ``"gravity_pd"``.
    model : the controller's (nominal) model; default the table's model.
    q0, qd0 : (n,) initial state [rad, rad/s or m, m/s]; default the reference's first sample.
    method, p, simulate_options : passed to :func:`ocp.simulate` (p: plant parameters).

    Returns
    -------
    Tracking
        The simulated trajectory (N, n) and, per joint (n,), RMS and max |q_r − q|
        [rad or m] and the time of the max [s].

    Raises
    ------
    models.errors.InputError
        (a ValueError) for a bad table, plant, controller or gains, naming the field.
    """
    from ocp.simulation.controllers import PD, ComputedTorque, GravityCompensatedPD
    from ocp.simulation.integrators import simulate

    if not isinstance(table, TorqueTable):
        raise InputError.wrong_type(
            "track: table", table, "an ocp.TorqueTable", rule="an ocp.TorqueTable"
        )
    if not isinstance(dyn_true, Dynamics):
        raise InputError.wrong_type(
            "track: dyn_true", dyn_true, "a models.Dynamics", rule="a models.Dynamics"
        )
    if controller not in CONTROLLERS:
        raise InputError.not_one_of("track: controller", controller, CONTROLLERS)
    Kp, Kd = _gains(gains)
    model = model if model is not None else table.dyn
    ref = table.trajectory
    if ref.n_samples < 2:
        raise InputError(
            "track: the table needs at least 2 samples",
            field="track: table",
            value=ref.n_samples,
            rule="at least 2 samples",
        )
    cls = {"computed_torque": ComputedTorque, "pd": PD, "gravity_pd": GravityCompensatedPD}[
        controller
    ]
    # the controller believes the table's parameters when it uses the table's model
    model_p = table.p if (model is table.dyn and table.p is not None) else None
    law = cls(Kp, Kd) if cls is PD else cls(Kp, Kd, model=model, p=model_p)
    q0 = ref.q[0] if q0 is None else q0
    qd0 = ref.qd[0] if qd0 is None else qd0
    sim = simulate(
        dyn_true,
        q0,
        qd0,
        ref.t,
        controller=law,
        reference=ref,
        method=method,
        p=p,
        **simulate_options,
    )
    err = ref.q - sim.q
    a = np.abs(err)
    i = np.argmax(a, axis=0)
    return Tracking(
        trajectory=sim,
        joint_names=ref.joint_names,
        rms=np.sqrt(np.mean(err**2, axis=0)),
        max=a[i, np.arange(a.shape[1])],
        t_max=ref.t[i],
        controller=controller,
    )


__all__ = ["CONTROLLERS", "Tracking", "track"]
