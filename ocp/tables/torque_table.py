"""Feedforward torque tables: τ_ff = ID(q_r, q̇_r, q̈_r) along a reference, with the per-term
breakdown, limit checks, the time stretch that fits them, exports and a closed-loop check.

:func:`feedforward` evaluates the model batched over all samples: one call of generated C
code looping over them (compiled once and cached per user by :mod:`models.codegen`; large
tables on several threads), or one ``Function.map`` call on the CasADi VM without a C
compiler. The breakdown, per joint, in ``table.trajectory.extra`` (each (N, n), N·m or N):

* ``tau_inertial``  M(q) q̈ without the armature (rigid-body inertia),
* ``tau_coriolis``  C(q, q̇) q̇ (Coriolis and centrifugal),
* ``tau_gravity``   g(q),
* ``tau_friction``  viscous b q̇ plus smoothed Coulomb f_c tanh(q̇/ε),
* ``tau_armature``  I_a q̈ (reflected rotor inertia),

and they sum to τ_ff (to round-off). One CasADi Function (:func:`terms_function`) gives
τ = ID(q, q̇, q̈), M q̈ = (∂τ/∂q̈)·q̈ by forward-mode AD, the gravity ID(q, 0, 0), the friction,
the armature term and the power τ·q̇; Coriolis is τ − M q̈ − g − friction. The kinematics
is shared, so the whole table costs about 1.5 inverse dynamics.

Time stretch (:meth:`TorqueTable.fit_to_limits`): under t → k·t a reference keeps its path
and q̇ → q̇/k, q̈ → q̈/k², so with u = 1/k, at every sample and joint

    τ(u) = g + (M q̈ + I_a q̈ + C q̇)·u² + b q̇·u + f_c tanh(q̇ u / ε).

The smallest k is solved for directly, per sample and joint, vectorised (see
:meth:`TorqueTable.stretch_factor`); then the reference is re-made with ruckig at limits
v/k, a/k², j/k³ and its table computed anew.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from models.description import Limits
from models.dynamics import Dynamics
from models.validation import positive
from ocp.limit_checks import violations
from ocp.references.ruckig_profiles import RuckigProfiles, stretched
from ocp.trajectory import Trajectory, certify_finite, freeze, provenance

TERMS = ("tau_inertial", "tau_coriolis", "tau_gravity", "tau_friction", "tau_armature")
UNITS = {"power": "W"}
CONTROLLERS = ("computed_torque", "pd", "gravity_pd")

_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_MAPS: OrderedDict = OrderedDict()


# ---------------------------------------------------------------------------- evaluation
def terms_function(dyn: Dynamics) -> cs.Function:
    """CasADi Function (q, q̇, q̈[, p]) -> (τ, inertial, coriolis, gravity, friction,
    armature, power), each (n,): the table of one sample, with common subexpressions merged.

    τ = ID(q, q̇, q̈) from the model; M q̈ = (∂τ/∂q̈)·q̈ is one forward-mode derivative of τ
    (exact: τ is linear in q̈) and gravity = ID(q, 0, 0), so the kinematics, the sines and
    cosines and most of the sweeps are shared with τ (about 1.5 inverse dynamics in all).
    inertial = M q̈ − I_a q̈, coriolis = τ − M q̈ − gravity − friction, power = τ·q̇.
    """
    f = _FUNCTIONS.get(dyn)
    if f is not None:
        return f
    n = dyn.n_dof
    q, qd, qdd = (cs.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    p = cs.SX.sym("p", dyn.n_p)
    pk = p if dyn.n_p else None
    zero = cs.SX.zeros(n)
    tau = dyn.call("inverse_dynamics", q, qd, qdd, p=pk)
    m_qdd = cs.jtimes(tau, qdd, qdd)
    gravity = dyn.call("inverse_dynamics", q, zero, zero, p=pk)
    friction = dyn.call("friction", qd, p=pk)
    armature = cs.SX(np.array([j.armature for j in dyn.robot.joints], dtype=float)) * qdd
    outs = [
        tau,
        m_qdd - armature,
        tau - m_qdd - gravity - friction,
        gravity,
        friction,
        armature,
        tau * qd,
    ]
    ins, names = [q, qd, qdd], ["q", "qd", "qdd"]
    if dyn.n_p:
        ins, names = [*ins, p], [*names, "p"]
    f = cs.Function("feedforward_terms", ins, outs, names, ["tau", *TERMS, "power"], {"cse": True})
    _FUNCTIONS[dyn] = f
    return f


def _batch(dyn: Dynamics):
    """The compiled batch loop of :func:`terms_function` (generated C code, compiled once
    and cached per user by :mod:`models.codegen`), or None without a C compiler (then
    :mod:`models.codegen` has warned once for this model)."""
    if dyn in _COMPILED:
        return _COMPILED[dyn]
    try:
        from models.codegen import compile_functions
    except ImportError:  # pragma: no cover - a models package without code generation
        _COMPILED[dyn] = None
        return None
    res = compile_functions({"feedforward_terms": terms_function(dyn)})  # None: no compiler
    batch = res[1]["feedforward_terms"] if res else None
    _COMPILED[dyn] = batch
    return batch


def _evaluate(dyn: Dynamics, q, qd, qdd, pv, compile: bool | None) -> tuple[list[np.ndarray], bool]:
    """([τ, *TERMS, power], each (N, n), for (N, n) float arrays; whether they are known to
    be finite): the compiled loop scans its outputs for NaN and inf as it goes; the VM's
    are not scanned (False). See :func:`evaluate_terms`."""
    N = q.shape[0]
    pv = [pv] if dyn.n_p else []
    batch = _batch(dyn) if (compile is None or compile) else None
    if batch is not None:
        return batch.evaluate([q, qd, qdd, *pv], N, order="F")  # like the reference's arrays
    f = terms_function(dyn)
    key = (id(f), N)
    fm = _MAPS.get(key)
    if fm is None or fm[0] is not f:
        fm = (f, f.map(N))
        _MAPS[key] = fm
        if len(_MAPS) > 16:
            _MAPS.popitem(last=False)
    return [np.asarray(o).T for o in fm[1](q.T, qd.T, qdd.T, *pv)], False


def evaluate_terms(
    dyn: Dynamics, q, qd, qdd, p=None, *, compile: bool | None = None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """τ_ff (N, n) and the breakdown {term: (N, n)} for (N, n) arrays q, q̇, q̈, batched.

    compile : evaluate one call of generated C code looping over the samples (compiled
        once and cached per user; large batches on several threads, see
        :mod:`models.codegen`); this is the default. ``False``, or no C compiler (one
        warning), evaluates one ``Function.map`` call on the CasADi VM.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    pv = dyn.parameter_vector(p) if dyn.n_p else None
    tau, *terms, _ = _evaluate(dyn, q, qd, qdd, pv, compile)[0]
    return tau, dict(zip(TERMS, terms))


class TableInterpolant:
    """Interpolation of a table trajectory: the reference's exact interpolant, then the
    torques evaluated anew at the requested times (so ``sample`` is exact, not linear)."""

    def __init__(self, source, dyn: Dynamics, p=None, compile: bool | None = None):
        self.source = source
        self.dyn = dyn
        self.p = p
        self.compile = compile

    def __call__(self, t) -> dict[str, np.ndarray]:
        vals = dict(self.source(t))
        q, qd, qdd = (np.atleast_2d(np.asarray(vals[k], dtype=float)) for k in ("q", "qd", "qdd"))
        tau, *terms, power = _evaluate(self.dyn, q, qd, qdd, self.p, self.compile)[0]
        return {**vals, "tau": tau, **dict(zip(TERMS, terms)), "power": power}


def feedforward(
    dyn: Dynamics,
    traj: Trajectory,
    *,
    rate: float | None = None,
    p=None,
    compile: bool | None = None,
) -> TorqueTable:
    """Feedforward torque table of ``traj`` (a reference with q, q̇, q̈) for model ``dyn``.

    rate : resample ``traj`` at this rate [Hz] first (exact for ruckig references).
    p : model parameters (``dyn.parameter_names``), vector or dict; defaults otherwise.
    compile : evaluate generated C code (compiled once and cached per user; large tables
        on several threads); the default. ``False`` (or no C compiler, one warning) uses
        one batched ``Function.map`` call on the CasADi VM instead.

    Returns a :class:`TorqueTable`; its trajectory has tau, the ``tau_*`` terms,
    ``power`` = τ·q̇ (W) and the reference's jerk in ``extra``, and meta with the model name
    and digest, limits, rate and package version.
    """
    if not isinstance(dyn, Dynamics):
        raise ValueError(
            f"feedforward: dyn must be a models.Dynamics (from models.derive), got {type(dyn).__name__}"
        )
    if not isinstance(traj, Trajectory):
        raise ValueError(f"feedforward: traj must be an ocp.Trajectory, got {type(traj).__name__}")
    if traj.n_dof != dyn.n_dof:
        raise ValueError(
            f"feedforward: traj has {traj.n_dof} joints, model '{dyn.name}' has {dyn.n_dof}"
        )
    missing = [k for k in ("q", "qd", "qdd") if getattr(traj, k) is None]
    if missing:
        raise ValueError(f"feedforward: traj lacks {missing} (a reference needs q, qd and qdd)")
    if rate is not None:
        rate = positive("feedforward: rate", rate)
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
    pv = dyn.parameter_vector(p) if dyn.n_p else None
    if p is not None and not dyn.n_p:
        raise ValueError(f"feedforward: model '{dyn.name}' has no parameters, but p was given")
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
    meta = {
        **traj.meta,
        **provenance(
            "feedforward",
            robot,
            reference_source=traj.meta.get("source", ""),
            rate=rate,
            limits=robot.limits.as_dict(),
            reference_limits=traj.meta.get("limits"),
            actuated=robot.actuated.tolist(),
            units=UNITS,
        ),
    }
    if dyn.n_p:
        meta["parameters"] = dict(zip(dyn.parameter_names, pv.tolist()))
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


# ---------------------------------------------------------------------------- verdicts
@dataclass(frozen=True)
class JointVerdict:
    """Limit verdict of one joint. ``violations``: :class:`ocp.limit_checks.Violation`
    records of kind "effort", "velocity" or "passive"."""

    joint: str
    ok: bool
    peak_torque: float
    effort_limit: float
    peak_velocity: float
    velocity_limit: float
    violations: tuple = ()

    def message(self) -> str:
        if self.ok:
            return (
                f"{self.joint}: ok (peak |τ| {self.peak_torque:.4g} of {self.effort_limit:.4g}, "
                f"peak |q̇| {self.peak_velocity:.4g} of {self.velocity_limit:.4g})"
            )
        parts = []
        for v in self.violations:
            if v.kind == "passive":
                parts.append(
                    f"passive joint needs |τ| up to {abs(v.worst):.4g} at t = {v.t_worst:.4g} s"
                )
                continue
            parts.append(
                f"{v.kind} limit {v.limit:.4g} exceeded by {v.excess:.4g} "
                f"({100 * v.excess_ratio:.2f} %) at t = {v.t_worst:.4g} s "
                f"(beyond it from {v.t_first:.4g} to {v.t_last:.4g} s, {v.n_samples} samples)"
            )
        return f"{self.joint}: " + "; ".join(parts)


@dataclass(frozen=True)
class LimitCheck:
    """Verdicts of :meth:`TorqueTable.check`: ``ok`` and one :class:`JointVerdict` per joint."""

    ok: bool
    joints: tuple

    @property
    def violations(self) -> list[dict]:
        return [v.as_dict() for j in self.joints for v in j.violations]

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        head = "all joints within their limits" if self.ok else "limits exceeded"
        return head + "\n" + "\n".join("  " + j.message() for j in self.joints)


@dataclass
class TimeStretch:
    """Result of :meth:`TorqueTable.fit_to_limits`; unpacks as ``reference, table``.

    status: ``"feasible"`` (already within limits, k = 1), ``"stretched"``,
    ``"gravity_infeasible"`` (no stretch helps; ``where`` says joint, time, torque, limit),
    ``"passive_infeasible"``, ``"not_converged"``. ``binding``: the joint and limit kind
    whose peak is closest to its limit, with peak, limit and ratio = peak/limit.
    """

    status: str
    k: float
    reference: Trajectory | None
    table: TorqueTable | None
    message: str
    iterations: int = 0
    binding: dict = field(default_factory=dict)
    where: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status in ("feasible", "stretched")

    @property
    def success(self) -> bool:
        """Same as :attr:`ok`."""
        return self.ok

    def __iter__(self):
        return iter((self.reference, self.table))


# ---------------------------------------------------------------------------- the table
class TorqueTable:
    """A feedforward torque table: one :class:`Trajectory` (``table.trajectory``) with q, q̇,
    q̈, τ and the ``tau_*`` terms, plus peaks, margins, checks, time stretch and exports.

    ``dyn`` (the model that made it) is needed for :meth:`fit_to_limits` and the exact
    resampling; a table loaded from ``.npz`` has none and can still be checked and exported.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        *,
        dyn: Dynamics | None = None,
        p=None,
        reference=None,
        compile: bool | None = None,
    ):
        if not isinstance(trajectory, Trajectory):
            raise ValueError(
                f"TorqueTable: trajectory must be an ocp.Trajectory, got {type(trajectory).__name__}"
            )
        missing = [k for k in ("q", "qd", "qdd", "tau") if getattr(trajectory, k) is None]
        missing += [k for k in TERMS if k not in trajectory.extra]
        if missing:
            raise ValueError(f"TorqueTable: trajectory lacks {missing}")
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
    @property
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

    @property
    def margins(self) -> dict[str, np.ndarray]:
        """Per joint (n,): ``effort`` = limit − peak |τ| [N·m or N] (inf if unlimited),
        ``effort_ratio`` = 1 − peak/limit, and the same for ``velocity``."""
        pk = self.peaks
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

    def check(self) -> LimitCheck:
        """Verdict per joint: ok, or which limit (effort |τ|, velocity |q̇|, a passive joint
        that would need torque) is exceeded, by how much and when."""
        tr = self.trajectory
        names = self.joint_names
        found: dict[str, list] = {}
        for v in violations(
            self.limits, tr.t, qd=tr.qd, tau=tr.tau, actuated=self.actuated, passive=True
        ):
            found.setdefault(v.joint, []).append(v)
        pk = self.peaks
        joints = tuple(
            JointVerdict(
                joint=name,
                ok=name not in found,
                peak_torque=float(pk["torque"][j]),
                effort_limit=float(self.limits.effort[j]),
                peak_velocity=float(pk["velocity"][j]),
                velocity_limit=float(self.limits.velocity[j]),
                violations=tuple(found.get(name, ())),
            )
            for j, name in enumerate(names)
        )
        return LimitCheck(ok=not found, joints=joints)

    def binding(self) -> dict:
        """The joint and limit kind with the largest peak/limit ratio."""
        pk = self.peaks
        best = {"ratio": -np.inf}
        for kind, peak, lim in (
            ("effort", pk["torque"], np.where(self.actuated, self.limits.effort, np.inf)),
            ("velocity", pk["velocity"], self.limits.velocity),
        ):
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
                }
        return best

    # ---------------------------------------------------------------- time stretch
    def _friction_split(self, tr: Trajectory):
        """(viscous part, Coulomb amplitude, ε) per sample and joint, checked against the
        table's friction term; None if the model's friction law is not b q̇ + f_c tanh(q̇/ε)."""
        dyn = self.dyn
        b = np.array([j.viscous for j in dyn.robot.joints])
        fc = np.array([j.coulomb for j in dyn.robot.joints])
        eps = dyn.coulomb_smoothing
        law = b * tr.qd + fc * np.tanh(tr.qd / eps)
        scale = max(1.0, float(np.abs(tr.extra["tau_friction"]).max()))
        if np.abs(law - tr.extra["tau_friction"]).max() > 1e-9 * scale:
            return None
        return b, fc, eps

    def gravity_check(self, effort: np.ndarray | None = None) -> dict | None:
        """Where gravity alone needs more than the effort limit (the worst sample), else None."""
        tr = self.trajectory
        lim = np.where(self.actuated, self.limits.effort if effort is None else effort, np.inf)
        over = np.abs(tr.extra["tau_gravity"]) - lim
        if not np.any(over > 0):
            return None
        i, j = np.unravel_index(int(np.argmax(over)), over.shape)
        bad = np.flatnonzero(over[:, j] > 0)
        return {
            "joint": self.joint_names[j],
            "t": float(tr.t[i]),
            "t_first": float(tr.t[bad[0]]),
            "t_last": float(tr.t[bad[-1]]),
            "gravity_torque": float(tr.extra["tau_gravity"][i, j]),
            "limit": float(self.limits.effort[j]),
            "q": tr.q[i].tolist(),
        }

    def stretch_factor(
        self, *, margin: float = 0.0, u_max: float = 1.0, grid: int = 64, dense: bool = True
    ) -> float:
        """Smallest k >= 1/u_max such that this table stretched by k (t → k t) keeps
        |τ| <= (1 − margin)·effort limit and |q̇| <= (1 − margin)·velocity limit everywhere.

        Per sample and joint, with u = 1/k, τ(u) = g + A u² + B u + f_c tanh(q̇ u/ε)
        (A = inertial + armature + Coriolis, B = b q̇). Since |τ(0)| = |g| is below the
        limit, the admissible u are those below the first root of |τ(u)| = limit: it is
        bracketed on a grid of ``grid`` points in (0, u_max] and refined by bisection, all
        vectorised over the samples whose bound |g| + |A| u_max² + |B| u_max + |f_c| can
        reach the limit. k = max over samples and joints of 1/u (so every slower stretch
        is feasible too). With ``dense`` the samples of a ruckig reference are joined by its
        phase-switch times (exact evaluation there), so sharp torque peaks between samples
        are not missed. Returns inf when gravity alone uses the (reduced) limit.
        """
        if self.dyn is None:
            raise ValueError(
                "TorqueTable.stretch_factor: needs the model (table made by ocp.feedforward)"
            )
        tr = self.trajectory
        interp = tr.interpolation
        switches = getattr(getattr(interp, "source", None), "switch_times", None)
        if dense and switches is not None:
            # add the reference's phase switches, where q̈ has its corners and sharp peaks
            t = np.union1d(tr.t, switches())
            tr = tr.sample(t[(t >= tr.t[0]) & (t <= tr.t[-1])])
        u_star = u_max
        vel_lim = self.limits.velocity * (1 - margin)
        peak_v = np.abs(tr.qd).max(axis=0)
        with np.errstate(divide="ignore"):
            uv = np.where(peak_v > 0, vel_lim / peak_v, np.inf)
        u_star = min(u_star, float(uv.min()))
        L = np.where(self.actuated, self.limits.effort, np.inf) * (1 - margin)
        G = tr.extra["tau_gravity"]
        if np.any(np.abs(G) >= L):
            return np.inf
        A = tr.extra["tau_inertial"] + tr.extra["tau_armature"] + tr.extra["tau_coriolis"]
        split = self._friction_split(tr)
        if split is None:  # unknown friction law: treat it as viscous (∝ u)
            Bv, Fc, c = tr.extra["tau_friction"], np.zeros_like(G), np.zeros_like(G)
        else:
            b, fc, eps = split
            Bv = b * tr.qd
            Fc = np.broadcast_to(fc, G.shape)
            c = tr.qd / eps
        bound = np.abs(G) + np.abs(A) * u_max**2 + np.abs(Bv) * u_max + np.abs(Fc)
        Lb = np.broadcast_to(L, G.shape)
        cand = bound > Lb
        if not cand.any():
            return 1.0 / u_star
        g, a, bv, fcc, cc, lim = (x[cand] for x in (G, A, Bv, Fc, c, Lb))

        us = u_max * np.arange(1, grid + 1) / grid
        lo_all = np.empty(g.size)
        chunk = max(1, 2_000_000 // grid)
        for s in range(0, g.size, chunk):
            sl = slice(s, s + chunk)
            E = (
                np.abs(
                    g[sl, None]
                    + a[sl, None] * us**2
                    + bv[sl, None] * us
                    + fcc[sl, None] * np.tanh(cc[sl, None] * us)
                )
                - lim[sl, None]
            )
            over = E > 0
            first = np.where(over.any(1), np.argmax(over, axis=1), grid)
            lo_all[sl] = np.where(first > 0, us[np.maximum(first - 1, 0)], 0.0)
            lo_all[sl] = np.where(first == grid, u_max, lo_all[sl])
        hit = lo_all < u_max
        if hit.any():
            lo = lo_all[hit]
            hi = np.minimum(lo + u_max / grid, u_max)
            sub = [x[hit] for x in (g, a, bv, fcc, cc, lim)]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                e = (
                    np.abs(sub[0] + sub[1] * mid**2 + sub[2] * mid + sub[3] * np.tanh(sub[4] * mid))
                    - sub[5]
                )
                bad = e > 0
                hi = np.where(bad, mid, hi)
                lo = np.where(bad, lo, mid)
            u_star = min(u_star, float(lo.min()))
        return 1.0 / u_star

    def _remade(self, k: float):
        ref = self.reference if self.reference is not None else self.trajectory
        if isinstance(ref.interpolation, RuckigProfiles) and ref.interpolation.recipe:
            new = stretched(ref, k, robot=self.dyn.robot, rate=self.rate)
        else:  # not a ruckig reference: scale time itself, then resample at the same rate
            jerk = ref.extra.get("jerk")
            new = Trajectory(
                ref.t[0] + (ref.t - ref.t[0]) * k,
                ref.q,
                ref.qd / k,
                ref.qdd / k**2,
                joint_names=ref.joint_names,
                joint_units=ref.joint_units,
                interpolation=ref.interpolation
                if isinstance(ref.interpolation, str)
                else "hermite",
                extra={} if jerk is None else {"jerk": jerk / k**3},
                meta={**ref.meta, "time_stretch": k},
            )
            if self.rate:
                new = new.resample(self.rate)
        return new, feedforward(self.dyn, new, p=self.p, compile=self.compile)

    def fit_to_limits(
        self, *, margin: float = 1e-3, tolerance: float = 5e-3, max_iter: int = 6
    ) -> TimeStretch:
        """Smallest uniform time stretch k >= 1 that brings the table within its effort and
        velocity limits; returns a :class:`TimeStretch` that unpacks as (reference, table).

        k comes from :meth:`stretch_factor` with the limits reduced by ``margin``; the
        reference is re-made with ruckig at v/k, a/k², j/k³ (:func:`ocp.references.ruckig_profiles.stretched`;
        a non-ruckig trajectory is scaled in time and resampled). The re-made table is
        sampled at other phases than the original, so it is checked and, while it exceeds a
        limit or its binding peak lies more than ``tolerance`` below the limit, k is refined
        by the stretch factor of the new table (which may also be < 1), up to ``max_iter``
        times. If gravity alone exceeds a limit no stretch helps: status
        ``"gravity_infeasible"`` with the joint, time and gravity torque in ``where``.
        """
        if self.dyn is None:
            raise ValueError("fit_to_limits: needs the model (a table made by ocp.feedforward)")
        margin = positive("fit_to_limits: margin", margin, allow_zero=True)
        tolerance = positive("fit_to_limits: tolerance", tolerance)
        if margin >= tolerance:
            raise ValueError(
                f"fit_to_limits: margin ({margin}) must be below tolerance ({tolerance})"
            )
        ref = self.reference if self.reference is not None else self.trajectory
        c = self.check()
        if any(v["kind"] == "passive" for v in c.violations):
            v = next(v for v in c.violations if v["kind"] == "passive")
            return TimeStretch(
                "passive_infeasible",
                np.inf,
                None,
                None,
                f"passive joint '{v['joint']}' would need torque {v['worst']:.4g} at t = {v['t_worst']:.4g} s; "
                "no time stretch can help (the reference is not dynamically feasible)",
                where=v,
            )
        g = self.gravity_check()
        if g is not None:
            return TimeStretch(
                "gravity_infeasible",
                np.inf,
                None,
                None,
                f"no time stretch can help: gravity alone needs {g['gravity_torque']:.4g} at joint "
                f"'{g['joint']}' (effort limit {g['limit']:.4g}) at t = {g['t']:.4g} s "
                f"(beyond the limit from {g['t_first']:.4g} to {g['t_last']:.4g} s)",
                where=g,
            )
        if c.ok:
            return TimeStretch(
                "feasible", 1.0, ref, self, "already within the limits", binding=self.binding()
            )
        k = self.stretch_factor(margin=margin)
        if not np.isfinite(k):
            g = self.gravity_check(self.limits.effort * (1 - margin))
            return TimeStretch(
                "gravity_infeasible",
                np.inf,
                None,
                None,
                f"no finite time stretch: gravity alone needs {g['gravity_torque']:.4g} at joint "
                f"'{g['joint']}', within {100 * margin:.2g} % of its limit {g['limit']:.4g}, at t = {g['t']:.4g} s",
                where=g,
            )
        k = max(k, 1.0)
        new_ref, table = self._remade(k)
        it = 1
        while True:
            c = table.check()
            b = table.binding()
            if c.ok and b["ratio"] >= 1 - tolerance:
                status = "stretched"
                break
            if it >= max_iter:
                status = "not_converged"
                break
            k_rel = table.stretch_factor(margin=margin, u_max=2.0)
            if not np.isfinite(k_rel):
                status = "not_converged"
                break
            k_new = max(1.0, k * k_rel)
            if k_new == k and c.ok:
                status = "stretched"
                break
            k = k_new
            new_ref, table = self._remade(k)
            it += 1
        msg = (
            f"stretched by k = {k:.6g}: binding {b['kind']} limit of joint '{b['joint']}' "
            f"at {100 * b['ratio']:.3f} % ({b['peak']:.5g} of {b['limit']:.5g})"
        )
        if status != "stretched":
            msg = f"not converged after {it} re-made references: " + msg + "\n" + str(c)
        return TimeStretch(status, k, new_ref, table, msg, iterations=it, binding=b)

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

    def to_csv(self, path):
        """CSV: a ``#`` line of JSON metadata, a header of names with units, then columns t, q,
        qd, qdd, tau, jerk, the ``tau_*`` terms and power (written atomically)."""
        return self.trajectory.to_csv(path)

    def save(self, path):
        """Lossless ``.npz`` with the metadata (written atomically); see :meth:`load`."""
        return self.trajectory.save(path)

    @classmethod
    def load(cls, path) -> TorqueTable:
        """A table saved by :meth:`save` (no model attached: check and export only)."""
        return cls(Trajectory.load(path))

    def to_c_header(
        self, path, name: str = "feedforward", *, terms: bool = False, dtype: str = "double"
    ):
        """C header with ``static const`` arrays (t, q, qd, qdd, tau; the terms if ``terms``)
        plus the rate, dof, sample count, joint names, limits and metadata; see
        :func:`ocp.tables.export.write_c_header`."""
        from ocp.tables.export import write_c_header

        return write_c_header(self, path, name, terms=terms, dtype=dtype)


# ---------------------------------------------------------------------------- tracking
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
            raise ValueError(
                f"track: gains must have keys 'Kp' and 'Kd', got {sorted(gains)}"
            ) from None
    try:
        Kp, Kd = gains
    except (TypeError, ValueError):
        raise ValueError(
            f"track: gains must be (Kp, Kd) or {{'Kp': ..., 'Kd': ...}}, got {gains!r}"
        ) from None
    return Kp, Kd


def track(
    dyn_true: Dynamics,
    table: TorqueTable,
    gains,
    controller: str = "computed_torque",
    model: Dynamics | None = None,
    *,
    q0=None,
    qd0=None,
    method: str = "cvodes",
    p=None,
    **simulate_options,
) -> Tracking:
    """Simulate ``dyn_true`` under a feedback law following ``table``'s reference.

    gains : (Kp, Kd) or {"Kp": ..., "Kd": ...}, scalars or (n,) (see :mod:`ocp.controllers`).
    controller : ``"computed_torque"`` (τ = M̂(q̈_r + Kd ė + Kp e) + n̂ with ``model``),
        ``"pd"`` or ``"gravity_pd"``.
    model : the controller's (nominal) model; default the table's model.
    q0, qd0 : initial state; default the reference's first sample.
    method, p, simulate_options : passed to :func:`ocp.simulate` (p: plant parameters).

    Returns a :class:`Tracking` with RMS and max tracking error per joint.
    """
    from ocp.simulation.controllers import PD, ComputedTorque, GravityCompensatedPD
    from ocp.simulation.integrators import simulate

    if not isinstance(table, TorqueTable):
        raise ValueError(f"track: table must be an ocp.TorqueTable, got {type(table).__name__}")
    if not isinstance(dyn_true, Dynamics):
        raise ValueError(
            f"track: dyn_true must be a models.Dynamics, got {type(dyn_true).__name__}"
        )
    if controller not in CONTROLLERS:
        raise ValueError(f"track: controller must be one of {CONTROLLERS}, got {controller!r}")
    Kp, Kd = _gains(gains)
    model = model if model is not None else table.dyn
    ref = table.trajectory
    if ref.n_samples < 2:
        raise ValueError("track: the table needs at least 2 samples")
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


__all__ = [
    "TERMS",
    "JointVerdict",
    "LimitCheck",
    "TimeStretch",
    "TorqueTable",
    "Tracking",
    "evaluate_terms",
    "feedforward",
    "terms_function",
    "track",
]
