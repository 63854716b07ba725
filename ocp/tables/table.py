"""The feedforward torque table: :func:`feedforward` makes a :class:`TorqueTable` (τ with
its per-term breakdown (:mod:`ocp.tables.terms`), peaks, margins, limit checks
(:mod:`ocp.tables.verdicts`), the time stretch that fits them (:mod:`ocp.tables.stretch`)
and exports (:mod:`ocp.tables.export`))."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from models.description import Limits
from models.drives import MOTOR_SERIES, Drive, cycle_rms, envelope_torque, motor_side, ratings
from models.dynamics import Dynamics
from models.errors import InputError
from models.validation import positive
from ocp.limit_checks import violations
from ocp.references.ruckig_profiles import RuckigProfiles
from ocp.tables.stretch import TimeStretching
from ocp.tables.terms import TERMS, UNITS, TableInterpolant, _evaluate
from ocp.tables.verdicts import JointVerdict, LimitCheck
from ocp.trajectory import (
    Trajectory,
    certify_finite,
    check_sample_count,
    freeze,
    provenance,
)


def feedforward(
    dyn: Dynamics,
    traj: Trajectory,
    *,
    rate: float | None = None,
    p: ArrayLike | dict | None = None,
    compile: bool | None = None,
    limits: Limits | None = None,
) -> TorqueTable:
    """Feedforward torque table of ``traj`` (a reference with q, q̇, q̈) for model ``dyn``.

    Parameters
    ----------
    dyn : the model, a :class:`models.Dynamics` with n joints.
    traj : the reference, a :class:`Trajectory` with q, qd, qdd (N, n) [rad, rad/s,
        rad/s² or m, m/s, m/s²].
    rate : resample ``traj`` at this rate [Hz] first (exact for ruckig references).
    p : model parameters (``dyn.parameter_names``), vector or dict; defaults otherwise.
    compile : evaluate generated C code (compiled once and cached per user; large tables
        on several threads); the default. ``False`` (or no C compiler, one warning) uses
        one batched ``Function.map`` call on the CasADi VM instead.
    limits : the :class:`models.Limits` the table is judged against (:meth:`TorqueTable.check`,
        the C header's limit arrays), with the model's joints. Default: the limits that
        travel with ``traj`` (``traj.meta["limits"]``: a solution's are its Problem's, a
        table's those it was judged against), else the robot's (``dyn.robot.limits``). A
        ruckig reference's kinematic limits (``traj.meta["reference_limits"]``) are not
        joint limits and never judge a table.

    Returns
    -------
    TorqueTable
        Its trajectory has tau (N, n) [N·m or N], the ``tau_*`` terms (N, n), ``power`` =
        τ·q̇ (N, n) [W] and the reference's jerk in ``extra`` and, when the robot has drives
        (:class:`models.Drive`), the motor side (N, n) ``motor_torque`` [N·m],
        ``motor_speed`` [rad/s], ``current`` [A] and ``electrical_power`` [W]
        (:func:`models.drives.motor_side`; a series undefined for some joint, one without a
        drive or a drive without k_t or R, is left out: :meth:`TorqueTable.motor` gives it
        with NaN there; ``meta["drives"]`` the drives), and meta with the model name
        and digest, limits (those it is judged against), the reference's
        ``reference_limits`` (None unless a ruckig reference), rate and package version.

    Raises
    ------
    models.errors.InputError
        (a ValueError) for a bad model, reference, rate, p or limits, naming the field.

    Examples
    --------
    >>> ref = ocp.reference([0.0, 0.0], [1.0, -0.5], v_max=1.0, a_max=2.0, j_max=10.0)
    >>> feedforward(models.derive(models.planar_2r()), ref).tau.shape
    (1701, 2)
    """
    _check_reference(dyn, traj)
    judged = _table_limits(dyn, traj, limits)
    traj, rate = _table_rate(traj, rate)
    pv = dyn.parameters_of("feedforward", p)
    outs, finite = _evaluate(dyn, traj.q, traj.qd, traj.qdd, pv, compile)
    for a in outs:  # ours alone: the Trajectory shares them, no copies
        freeze(a)
    if finite:  # scanned by the compiled loop: the Trajectory need not scan them again
        certify_finite(*outs)
    tau, *terms, power = outs
    robot = dyn.robot
    extra = {k: v for k, v in traj.extra.items() if k not in (*TERMS, "power")}
    extra.update(zip(TERMS, terms))
    extra["power"] = power
    drives = robot.drives if robot.has_drives else None
    if drives is not None:  # numpy on the table's own samples (models.drives.motor_side)
        # a series with NaN (a joint without a drive, a drive without k_t or R) stays out
        # of the trajectory and its exports; table.motor() gives it, NaN where undefined
        series = motor_side(drives, tau, traj.qd)
        extra.update({k: v for k, v in series.items() if np.isfinite(v).all()})
    meta = {
        **traj.meta,
        **provenance(
            "feedforward",
            robot,
            reference_source=traj.meta.get("source", ""),
            rate=rate,
            limits=judged.as_dict(),
            reference_limits=traj.meta.get("reference_limits"),
            actuated=robot.actuated.tolist(),
            units=UNITS if drives is None else {**UNITS, **MOTOR_SERIES},
        ),
    }
    if drives is not None:
        meta["drives"] = [None if d is None else d.as_dict() for d in drives]
    if dyn.n_p:
        meta["parameters"] = dict(zip(dyn.parameter_names, pv.tolist()))
    interp = _interpolant(traj, dyn, pv, compile)
    out = Trajectory(
        traj.t,
        traj.q,
        traj.qd,
        traj.qdd,
        tau,
        joint_names=traj.joint_names,
        joint_units=traj.joint_units,
        interpolation=interp,
        extra=extra,
        meta=meta,
    )
    return TorqueTable(out, dyn=dyn, p=pv, reference=traj, compile=compile)


def _check_reference(dyn, traj) -> None:
    """The checks of feedforward's model and reference."""
    if not isinstance(dyn, Dynamics):
        raise InputError.not_dynamics("feedforward: dyn", dyn, rule="a models.Dynamics")
    if not isinstance(traj, Trajectory):
        raise InputError.wrong_type(
            "feedforward: traj", traj, "an ocp.Trajectory", rule="an ocp.Trajectory"
        )
    if traj.n_dof != dyn.n_dof:
        raise InputError(
            f"feedforward: traj has {traj.n_dof} joints, model '{dyn.name}' has {dyn.n_dof}",
            field="feedforward: traj",
            value=traj.n_dof,
            rule=f"{dyn.n_dof} joints, as the model",
        )
    missing = [k for k in ("q", "qd", "qdd") if getattr(traj, k) is None]
    if missing:
        raise InputError(
            f"feedforward: traj lacks {missing} (a reference needs q, qd and qdd)",
            field="feedforward: traj",
            value=missing,
            rule="has q, qd and qdd",
        )


def _table_limits(dyn: Dynamics, traj: Trajectory, limits: Limits | None) -> Limits:
    """The limits a table of ``traj`` is judged against: ``limits`` (checked), else those
    that travel with ``traj`` (``meta["limits"]``), else the robot's; named by the
    trajectory's joints, as the table is."""
    names = traj.joint_names
    if limits is not None:
        if not isinstance(limits, Limits):
            raise InputError.wrong_type(
                "feedforward: limits",
                limits,
                "a models.Limits (e.g. dyn.robot.limits.replace(velocity=2.0))",
                rule="a models.Limits",
            )
        if limits.n_dof != dyn.n_dof:
            raise InputError(
                f"feedforward: limits has {limits.n_dof} joints, model '{dyn.name}' has "
                f"{dyn.n_dof}",
                field="feedforward: limits",
                value=limits.n_dof,
                rule=f"{dyn.n_dof} joints, as the model",
            )
        joints = tuple(dyn.robot.joint_names)
        if limits.joint_names not in (joints, tuple(names)):
            raise InputError(
                f"feedforward: limits are of joints {list(limits.joint_names)}, model "
                f"'{dyn.name}' has {list(joints)}",
                field="feedforward: limits",
                value=list(limits.joint_names),
                rule="the model's joints",
            )
        return Limits.from_dict(names, limits.as_dict())
    lim = traj.meta.get("limits")
    if lim is None:
        return Limits.from_dict(names, dyn.robot.limits.as_dict())
    why = "not a dict"
    if isinstance(lim, dict):
        try:
            return Limits.from_dict(names, lim)
        except InputError as e:
            why = str(e)
    raise InputError.at(
        "feedforward: traj.meta['limits']",
        f"not the limits of the trajectory's {len(names)} joints ({why})",
        lim,
        "models.Limits.as_dict() of the trajectory's joints",
    )


def _table_rate(traj: Trajectory, rate: float | None) -> tuple[Trajectory, float | None]:
    """The reference resampled at ``rate`` [Hz] if given, and the table's rate: the given
    one, the samples' own (the reference's if it agrees) or the reference's meta rate."""
    if rate is not None:
        rate = positive("feedforward: rate", rate)
        check_sample_count("feedforward: rate", rate, traj.duration)
        traj = traj.resample(rate)
    elif traj.n_samples > 1:  # the samples' own rate; the reference's if it agrees
        dt = np.diff(traj.t)
        r0 = traj.meta.get("rate")
        if (
            isinstance(r0, (int, float))
            and r0 > 0
            and 2 * np.count_nonzero(np.abs(dt * r0 - 1.0) <= 1e-7) > dt.size
        ):  # most intervals are 1/r0, so is their median
            rate = float(r0)
        else:
            rate = float(f"{1.0 / np.median(dt):.9g}")  # 250.0, not 249.99999999999977
            if isinstance(r0, (int, float)) and abs(r0 - rate) <= 1e-6 * rate:
                rate = float(r0)
    else:
        rate = traj.meta.get("rate")
    return traj, rate


def _interpolant(traj: Trajectory, dyn, pv, compile):
    """The table's interpolation: a :class:`TableInterpolant` (torques anew at any time)
    when the reference's is exact, else ``"hermite"``."""
    interp = traj.interpolation
    if isinstance(interp, RuckigProfiles):  # exact resampling: torques anew at any time
        interp = TableInterpolant(interp, dyn, pv, compile)
    elif callable(interp):  # exact when the reference's interpolant gives q, q̇, q̈
        try:
            probe = interp(traj.t[:1])
            exact = all(np.shape(probe.get(k)) == (1, traj.n_dof) for k in ("q", "qd", "qdd"))
        except Exception:
            exact = False
        interp = TableInterpolant(interp, dyn, pv, compile) if exact else "hermite"
    return interp


# ---------------------------------------------------------------------------- the table
class TorqueTable(TimeStretching):
    """A feedforward torque table: one :class:`Trajectory` (``table.trajectory``) with q, q̇,
    q̈, τ and the ``tau_*`` terms, plus peaks, margins, checks, time stretch and exports.

    Usually made by :func:`feedforward`.

    Parameters
    ----------
    trajectory : a Trajectory with q, qd, qdd, tau (N, n) and the :data:`TERMS` (N, n)
        [N·m or N] in ``extra``; ``meta["limits"]`` and ``meta["actuated"]`` give the
        limits and actuated joints it is judged against.
    dyn : the model that made it, needed for :meth:`fit_to_limits` and the exact
        resampling; a table loaded from ``.npz`` has none and can still be checked and
        exported.
    p : (n_p,) model parameters the table was made with (None: the model's defaults).
    reference : the reference the table was made from (default: ``trajectory`` itself).
    compile : as for :func:`feedforward`, used when the table is made again.

    Raises
    ------
    models.errors.InputError
        (a ValueError) when ``trajectory`` is not a Trajectory or lacks a field.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        *,
        dyn: Dynamics | None = None,
        p: np.ndarray | None = None,
        reference: Trajectory | None = None,
        compile: bool | None = None,
    ) -> None:
        if not isinstance(trajectory, Trajectory):
            raise InputError.wrong_type(
                "TorqueTable: trajectory", trajectory, "an ocp.Trajectory", rule="an ocp.Trajectory"
            )
        missing = [k for k in ("q", "qd", "qdd", "tau") if getattr(trajectory, k) is None]
        missing += [k for k in TERMS if k not in trajectory.extra]
        if missing:
            raise InputError(
                f"TorqueTable: trajectory lacks {missing}",
                field="TorqueTable: trajectory",
                value=missing,
                rule="has q, qd, qdd, tau and the terms",
            )
        self.trajectory = trajectory
        self.dyn = dyn
        self.p = p
        self.reference = reference
        self.compile = compile
        n = trajectory.n_dof
        lim = trajectory.meta.get("limits")
        #: The :class:`models.Limits` the table is judged against.
        self.limits = Limits.from_dict(trajectory.joint_names, lim if isinstance(lim, dict) else {})
        self.actuated = np.array(trajectory.meta.get("actuated", [True] * n), dtype=bool)
        drives = trajectory.meta.get("drives")
        #: Each joint's :class:`models.Drive` (None where none), or None: no drives.
        self.drives = (
            None
            if drives is None
            else [
                None if d is None else Drive(**d, joint=name)
                for d, name in zip(drives, trajectory.joint_names)
            ]
        )
        self._peaks = None

    # ---------------------------------------------------------------- basics
    @property
    def joint_names(self) -> list[str]:
        return self.trajectory.joint_names

    @property
    def n_dof(self) -> int:
        return self.trajectory.n_dof

    @property
    def rate(self) -> float | None:
        return self.trajectory.meta.get("rate")

    @property
    def tau(self) -> np.ndarray:
        return self.trajectory.tau

    @property
    def terms(self) -> dict[str, np.ndarray]:
        return {k: self.trajectory.extra[k] for k in TERMS}

    def __repr__(self) -> str:
        tr = self.trajectory
        return (
            f"TorqueTable('{tr.meta.get('model', '?')}', N={tr.n_samples}, n_dof={tr.n_dof}, "
            f"duration={tr.duration:.4g} s, rate={self.rate})"
        )

    # ---------------------------------------------------------------- peaks and margins
    # What the table computes is a method (peaks(), margins(), check(), binding()); what
    # it holds is a property (tau, terms, rate, metadata).
    def peaks(self) -> dict[str, np.ndarray]:
        """Per joint (n,): ``torque`` max |τ|, ``t_torque`` its time, ``power`` max |τ·q̇|,
        ``t_power``, ``velocity`` max |q̇|, ``t_velocity``."""
        if self._peaks is None:
            tr = self.trajectory
            power = tr.extra.get("power")
            out = {}
            cols = np.arange(tr.n_dof)
            for key, data in (
                ("torque", tr.tau),
                ("power", tr.tau * tr.qd if power is None else power),
                ("velocity", tr.qd),
            ):  # the largest and the smallest entry: two reads, no |x| array to write
                hi, lo = np.argmax(data, axis=0), np.argmin(data, axis=0)
                top, bottom = data[hi, cols], -data[lo, cols]
                i = np.where(bottom > top, lo, hi)
                i = np.where(bottom == top, np.minimum(lo, hi), i)  # a tie: the first sample
                out[key] = np.maximum(top, bottom)
                out[f"t_{key}"] = tr.t[i]
            self._peaks = out  # the trajectory's arrays are read-only: computed once
        return {k: v.copy() for k, v in self._peaks.items()}

    def margins(self) -> dict[str, np.ndarray]:
        """Per joint (n,): ``effort`` = limit − peak |τ| [N·m or N] (inf if unlimited),
        ``effort_ratio`` = 1 − peak/limit, and the same for ``velocity``."""
        pk = self.peaks()
        with np.errstate(invalid="ignore", divide="ignore"):
            return {
                "effort": self.limits.effort - pk["torque"],
                "effort_ratio": np.where(
                    np.isfinite(self.limits.effort), 1 - pk["torque"] / self.limits.effort, 1.0
                ),
                "velocity": self.limits.velocity - pk["velocity"],
                "velocity_ratio": np.where(
                    np.isfinite(self.limits.velocity),
                    1 - pk["velocity"] / self.limits.velocity,
                    1.0,
                ),
            }

    # ---------------------------------------------------------------- motor side
    def motor(self) -> dict[str, np.ndarray]:
        """The motor side (N, n): ``motor_torque`` τ_m [N·m], ``motor_speed`` ω_m [rad/s],
        ``current`` i [A], ``electrical_power`` P_el = i²R + τ_m·ω_m [W] (conventions:
        :mod:`models.drives`; NaN for joints without a drive)."""
        self._needs_drives("TorqueTable.motor")
        ex = self.trajectory.extra
        if all(k in ex for k in MOTOR_SERIES):
            return {k: ex[k] for k in MOTOR_SERIES}
        return motor_side(self.drives, self.tau, self.trajectory.qd)

    def _needs_drives(self, fn: str) -> None:
        if self.drives is None:
            raise InputError.of(
                fn,
                "drives",
                "needs drive data (give the robot's joints a models.Drive: "
                "robot.replace_joint(name, drive=models.Drive(...)))",
                None,
                "a robot with drives",
            )

    def _dwell(self, fn: str, dwell: float) -> float:
        return positive(f"{fn}: dwell", dwell, allow_zero=True)

    def rms(self, dwell: float = 0.0) -> np.ndarray:
        """(n,) RMS motor torque [N·m] over the cycle, followed by a dwell [s] holding the
        last sample (:func:`models.drives.cycle_rms`: trapezoidal ∫ τ_m² dt on the table's
        samples, over T + dwell); NaN for joints without a drive."""
        self._needs_drives("TorqueTable.rms")
        dwell = self._dwell("TorqueTable.rms", dwell)
        return cycle_rms(self.trajectory.t, self.motor()["motor_torque"], dwell)

    def electrical_energy(
        self, regenerative: bool = True, *, regen_efficiency: float = 1.0, dwell: float = 0.0
    ) -> np.ndarray:
        """(n,) electrical energy [J] each drive draws over the cycle (then ``dwell`` [s]
        holding the last sample).

        With ``regenerative``, negative electrical power returns to the bus at
        ``regen_efficiency`` in [0, 1]: E = ∫ max(P_el, 0) − η_reg·max(−P_el, 0) dt; without
        it, negative power is dissipated (a braking resistor): E = ∫ max(P_el, 0) dt. Per
        drive (no exchange between drives); the integral is trapezoidal on the samples.
        """
        self._needs_drives("TorqueTable.electrical_energy")
        if not isinstance(regenerative, (bool, np.bool_)):
            raise InputError.broken(
                "TorqueTable.electrical_energy: regenerative", regenerative, "must be True or False"
            )
        eta = positive(
            "TorqueTable.electrical_energy: regen_efficiency", regen_efficiency, allow_zero=True
        )
        if eta > 1:
            raise InputError.broken(
                "TorqueTable.electrical_energy: regen_efficiency", eta, "must be in [0, 1]"
            )
        dwell = self._dwell("TorqueTable.electrical_energy", dwell)
        P = self.motor()["electrical_power"]
        eff = np.maximum(P, 0.0) - (eta if regenerative else 0.0) * np.maximum(-P, 0.0)
        t = self.trajectory.t
        dt = np.diff(t)
        return np.einsum("k,kj->j", dt, 0.5 * (eff[1:] + eff[:-1])) + dwell * eff[-1]

    def _jerk(self) -> np.ndarray | None:
        """(N, n) jerk [rad/s³ or m/s³] of the samples when a jerk limit is set: the
        trajectory's own, else the central difference of its q̈ (exact where q̈ is
        piecewise linear in time, as a ruckig profile's is)."""
        tr = self.trajectory
        if not np.isfinite(self.limits.jerk).any() or tr.qdd is None or tr.n_samples < 3:
            return None
        if "jerk" in tr.extra:
            return tr.extra["jerk"]
        return np.gradient(tr.qdd, tr.t, axis=0)

    def check(self, dwell: float = 0.0) -> LimitCheck:
        """Verdict per joint: ok, or which limit is exceeded, by how much and when:
        position, velocity |q̇|, acceleration |q̈|, jerk and effort |τ| against
        :attr:`limits`, a passive joint that would need torque, and with drives the
        ratings (peak |τ_m|, RMS τ_m over the cycle and ``dwell`` [s], |ω_m|, the
        torque-speed envelope; :func:`ocp.limit_checks.drive_violations`). The check's
        ``binding`` names the quantity closest to (or furthest beyond) its limit and when."""
        tr = self.trajectory
        names = self.joint_names
        dwell = self._dwell("TorqueTable.check", dwell)
        found: dict[str, list] = {}
        for v in violations(
            self.limits,
            tr.t,
            q=tr.q,
            qd=tr.qd,
            qdd=tr.qdd,
            jerk=self._jerk(),
            tau=tr.tau,
            actuated=self.actuated,
            passive=True,
            drives=self.drives,
            dwell=dwell,
        ):
            found.setdefault(v.joint, []).append(v)
        pk = self.peaks()
        motor = self._motor_summary(dwell)
        joints = tuple(
            JointVerdict(
                joint=name,
                ok=name not in found,
                peak_torque=float(pk["torque"][j]),
                effort_limit=float(self.limits.effort[j]),
                peak_velocity=float(pk["velocity"][j]),
                velocity_limit=float(self.limits.velocity[j]),
                violations=tuple(found.get(name, ())),
                motor=None if motor is None else motor[j],
            )
            for j, name in enumerate(names)
        )
        return LimitCheck(ok=not found, joints=joints, binding=self.binding(dwell))

    def _motor_summary(self, dwell: float) -> list | None:
        """Per joint, the motor-side peaks and ratings of :class:`JointVerdict` (or None)."""
        if self.drives is None:
            return None
        m = self.motor()
        rms = self.rms(dwell)
        out = []
        for j, d in enumerate(self.drives):
            if d is None:
                out.append(None)
                continue
            out.append(
                {
                    "peak_torque": float(np.abs(m["motor_torque"][:, j]).max()),
                    "peak_torque_rating": d.peak_torque,
                    "rms_torque": float(rms[j]),
                    "continuous_torque": d.continuous_torque,
                    "peak_speed": float(np.abs(m["motor_speed"][:, j]).max()),
                    "max_speed": d.max_speed,
                }
            )
        return out

    def binding(self, dwell: float = 0.0) -> dict:
        """The joint and limit kind with the largest peak/limit ratio, with the peak, the
        limit, the ratio and ``t`` [s], the time of the peak: effort and velocity, and with
        drives ``motor_torque``, ``motor_speed``, ``motor_envelope`` (|τ_m| over the curve
        at its |ω_m|) and ``motor_rms`` (its t: the largest |τ_m|; over ``dwell`` [s] too)."""
        pk = self.peaks()
        t = self.trajectory.t
        rows = [
            (
                "effort",
                pk["torque"],
                np.where(self.actuated, self.limits.effort, np.inf),
                pk["t_torque"],
            ),
            ("velocity", pk["velocity"], self.limits.velocity, pk["t_velocity"]),
        ]
        cols = np.arange(self.n_dof)
        for kind, data, bound in (
            ("acceleration", self.trajectory.qdd, self.limits.acceleration),
            ("jerk", self._jerk(), self.limits.jerk),
        ):
            if data is not None and np.isfinite(bound).any():
                i = np.argmax(np.abs(data), axis=0)
                rows.append((kind, np.abs(data)[i, cols], bound, t[i]))
        for side, bound in (
            ("position_upper", self.limits.q_upper),
            ("position_lower", self.limits.q_lower),
        ):
            q = self.trajectory.q
            if q is None or not np.isfinite(bound).any():
                continue
            beyond = (q - bound) if side == "position_upper" else (bound - q)
            i = np.argmax(beyond, axis=0)
            worst = beyond[i, cols]
            # only when beyond it, as 1 + the excess over max(|bound|, 1): a position inside its
            # range is no use of a limit, and never binds
            scale = np.maximum(np.abs(bound), 1.0)
            ratio = np.where(worst > 0, 1.0 + worst / scale, -np.inf)
            rows.append((side, ratio, np.where(np.isfinite(bound), 1.0, np.inf), t[i]))
        if self.drives is not None:
            m = self.motor()
            tm = np.nan_to_num(np.abs(m["motor_torque"]))
            wm = np.nan_to_num(np.abs(m["motor_speed"]))
            it, iw = np.argmax(tm, axis=0), np.argmax(wm, axis=0)
            cols = np.arange(self.n_dof)
            d = self.drives
            rows.append(("motor_torque", tm[it, cols], ratings(d, "peak_torque"), t[it]))
            rows.append(("motor_speed", wm[iw, cols], ratings(d, "max_speed"), t[iw]))
            rms = np.nan_to_num(self.rms(dwell))
            rows.append(("motor_rms", rms, ratings(d, "continuous_torque"), t[it]))
            env_ratio = np.full(tm.shape, -np.inf)
            for j, dj in enumerate(d):
                if dj is not None and dj.torque_speed is not None:
                    env = envelope_torque(dj.torque_speed, wm[:, j])
                    with np.errstate(divide="ignore", invalid="ignore"):
                        env_ratio[:, j] = np.where(
                            env > 0, tm[:, j] / env, np.where(tm[:, j] > 0, np.inf, 0.0)
                        )
            ie = np.argmax(env_ratio, axis=0)
            r_env = env_ratio[ie, cols]  # |τ_m|/curve; +inf: torque where the curve is 0
            finite = np.isfinite(r_env)
            peak_env = np.where(finite, r_env, tm[ie, cols])
            limit_env = np.where(finite, 1.0, np.where(r_env > 0, 0.0, np.inf))
            rows.append(("motor_envelope", peak_env, limit_env, t[ie]))
        best = {"ratio": -np.inf}
        for kind, peak, lim, when in rows:
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(np.isfinite(lim), peak / lim, -np.inf)
            j = int(np.argmax(r))
            if r[j] > best["ratio"]:
                best = {
                    "joint": self.joint_names[j],
                    "kind": kind,
                    "peak": float(peak[j]),
                    "limit": float(lim[j]),
                    "ratio": float(r[j]),
                    "t": float(when[j]),
                }
        return best

    def _table_of(self, reference: Trajectory) -> TorqueTable:
        """The table of ``reference`` with this table's model, parameters, compile flag and
        limits (a stretched table is judged as this one)."""
        return feedforward(self.dyn, reference, p=self.p, compile=self.compile, limits=self.limits)

    # ---------------------------------------------------------------- exports
    @property
    def metadata(self) -> dict[str, Any]:
        """What travels with every export: model name and digest, limits, rate, version."""
        m = self.trajectory.meta
        keys = (
            "model",
            "model_digest",
            "limits",
            "rate",
            "package_version",
            "duration",
            "parameters",
        )
        return {k: m[k] for k in keys if k in m}

    def to_csv(self, path: str | os.PathLike) -> Path:
        """CSV: a ``#`` line of JSON metadata, a header of names with units, then columns t, q,
        qd, qdd, tau, jerk, the ``tau_*`` terms and power (written atomically)."""
        return self.trajectory.to_csv(path)

    def save(self, path: str | os.PathLike) -> Path:
        """Lossless ``.npz`` with the metadata (written atomically); see :meth:`load`."""
        return self.trajectory.save(path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TorqueTable:
        """A table saved by :meth:`save` (no model attached: check and export only)."""
        return cls(Trajectory.load(path))

    def to_c_header(
        self,
        path: str | os.PathLike,
        name: str = "feedforward",
        *,
        terms: bool = False,
        dtype: str = "double",
    ) -> Path:
        """C header with ``static const`` arrays (t, q, qd, qdd, tau; the terms if ``terms``)
        plus the rate, dof, sample count, joint names, limits and metadata; see
        :func:`ocp.tables.export.write_c_header`."""
        from ocp.tables.export import write_c_header

        return write_c_header(self, path, name, terms=terms, dtype=dtype)


__all__ = ["TorqueTable", "feedforward"]
