"""The optimal-control problem: what to move, from where to where, in what time, at what cost.

    problem = ocp.Problem(dyn, T=2.0, q0=[0, 0], qT=[1, 0.5], objective="torque")
    solution = ocp.solve(problem)

Everything is checked when the Problem is made, before any NLP is built, and an
:class:`~models.errors.InputError` (a ValueError) names the field, the value and the rule it
breaks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as cs
import numpy as np

from models.description import Limits, Robot
from models.dynamics import Dynamics
from models.errors import InputError
from models.validation import positive, within_limits
from ocp.collocation.collisions import AvoidCollisions
from ocp.collocation.constraints import CONSTRAINTS, ToolBox, Waypoint
from ocp.collocation.custom_terms import Objective, PathConstraint, Traced, bounded, trace
from ocp.collocation.drive_limits import DriveLimits, drive_bounds, envelope_function, rms_rows
from ocp.collocation.targets import FRAME_TARGETS

#: Objective terms (name -> meaning). Weights: a number, or one per joint where noted.
OBJECTIVE_TERMS = {
    "torque": "∫ τᵀ W τ dt with W = diag(weight) (a number or one per joint) — the default",
    "time": "weight · T, the final time (needs a free horizon T=(T_min, T_max))",
    "power": "∫ (τᵀ q̇)² dt, the squared mechanical power (degenerate alone: a transcription"
    " can chatter to τᵀq̇ ≈ 0 with huge torques; add torque, or use electrical_energy)",
    "abs_power": "∫ Σ_i √((τ_i q̇_i)² + ε²) − ε dt, a smoothed |power| per joint (ε = ABS_POWER_EPS)",
    "electrical_energy": (
        "∫ Σ_i P_el,i dt, the drives' electrical energy with regeneration: copper and "
        "gearbox losses (smoothed with ELECTRICAL_EPS) plus η_b times the net mechanical "
        "work, exact (transcription.electrical_losses); needs every actuated joint's drive "
        "with torque_constant and resistance > 0"
    ),
    "acceleration": "∫ q̈ᵀ W q̈ dt (a number or one per joint)",
    "jerk": "Σ over consecutive collocation points of |Δq̈|²/Δt ≈ ∫ |d q̈/dt|² dt (W as above)",
}
PER_JOINT_TERMS = ("torque", "acceleration", "jerk")
#: Smoothing of |τ_i q̇_i| in the "abs_power" term [W]. Sharper values make the NLP nearly
#: non-smooth and IPOPT slow to converge; pair the term with a small "torque" weight.
ABS_POWER_EPS = 1.0
#: Smoothing [W] of the switch between driving (τ_m = τ_j/(rη)) and back-driving
#: (τ_m = τ_j η_b/r) in the "electrical_energy" term: |p| ≈ √(p² + ε²) − ε, p = τ_j q̇.
#: As for ABS_POWER_EPS, sharper values make IPOPT struggle (0.1 W failed on the 2R).
ELECTRICAL_EPS = 1.0
#: The keyword fields of :class:`Problem`, in order (what :meth:`Problem.replace` changes).
_FIELDS = ("T", "q0", "qT", "qd0", "qdT", "objective", "limits", "constraints", "p")


def frame_axes(dyn: Dynamics, frame: str = "tool") -> tuple[np.ndarray, np.ndarray]:
    """World axes of a frame's origin that move with q, and the values of those that don't.

    Parameters
    ----------
    dyn : models.Dynamics
        The model.
    frame : str
        One of ``dyn.frame_names`` (default the tool frame).

    Returns
    -------
    moving : ndarray of int, shape (k,)
        Indices (0 = x, 1 = y, 2 = z) of the origin's coordinates that depend on q.
    constant : ndarray, shape (3,)
        The value [m] of each coordinate that never changes (e.g. z of a planar arm), NaN
        for the moving ones.
    """
    sp = dyn.frame_function(frame).jac_sparsity(0, 0)
    nnz = np.array(cs.DM(sp, 1)).sum(axis=1)[12:15]
    moving = np.flatnonzero(nnz > 0)
    pkw = {"p": dyn.parameter_defaults} if dyn.n_p else {}
    values = dyn.frame_pose(frame, np.zeros(dyn.n_dof), **pkw)[:3, 3]
    return moving, np.where(nnz == 0, values, np.nan)


def tool_axes(dyn: Dynamics) -> tuple[np.ndarray, np.ndarray]:
    """:func:`frame_axes` of the tool frame."""
    return frame_axes(dyn, "tool")


def turning_axes(dyn: Dynamics, frame: str) -> np.ndarray:
    """(k,) indices of the world axes a frame turns about: the rows of its angular
    Jacobian that are non-zero at some of 16 seeded random configurations (z alone for a
    planar arm in the x-y plane)."""
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(16, dyn.n_dof))
    pkw = {"p": dyn.parameter_defaults} if dyn.n_p else {}
    J = dyn.frame_jacobian(frame, q, **pkw)[:, 3:, :]
    return np.flatnonzero(np.max(np.abs(J), axis=(0, 2)) > 1e-12)


@dataclass(frozen=True)
class FrameRows:
    """What a frame target constrains (part of the problem's structure).

    Attributes
    ----------
    frame : str
        The frame.
    axes : tuple of int
        World axes of the position rows (those the origin moves along; () for none).
    turning : tuple of int or None
        World axes of the rotation-error rows (those the frame turns about; None when the
        target has no rotation).
    pointing : bool
        Whether the target has an axis/direction pair (two rows and a cone row).
    """

    frame: str
    axes: tuple = ()
    turning: tuple | None = None
    pointing: bool = False


def _boundary(field: str, value: Any, n: int, names: list[str]) -> np.ndarray:
    """(n,) float array; None or NaN entries mean free (returned as NaN)."""
    if value is None:
        return np.full(n, np.nan)
    if np.ndim(value) == 0:
        value = [value] * n
    try:
        a = np.array([np.nan if v is None else v for v in value], dtype=float)
    except (TypeError, ValueError):
        raise InputError.broken(
            f"Problem: {field}", value, "must be numeric (None or NaN for free entries)"
        ) from None
    if a.shape != (n,):
        raise InputError.bad_shape(
            f"Problem: {field}",
            value,
            f"({n},) (one entry per joint)",
            a.shape,
            rule=f"must have shape ({n},)",
        )
    if np.isinf(a).any():
        i = int(np.flatnonzero(np.isinf(a))[0])
        raise InputError.broken(
            f"Problem: {field}",
            float(a[i]),
            "must be finite or free (None/NaN)",
            got=f"{a[i]} at joint '{names[i]}'",
        )
    a.setflags(write=False)
    return a


def _weight(term: str, w: Any, n: int) -> float | np.ndarray:
    """The checked weight of an objective term: a float, or (n,) for the per-joint terms."""
    per_joint = term in PER_JOINT_TERMS
    field = f"Problem: objective weight of '{term}'"
    try:
        a = np.array(w, dtype=float)
    except (TypeError, ValueError):
        raise InputError.broken(field, w, "must be a number") from None
    if a.ndim == 0 and per_joint:
        a = np.full(n, float(a))
    want = (n,) if per_joint else ()
    if a.shape != want:
        rule = f"a number or shape ({n},)" if per_joint else "a number"
        raise InputError.broken(field, w, f"must be {rule}", got=f"shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputError.broken(field, w, "must be finite and >= 0", got=a.tolist())
    return a if per_joint else float(a)


class Problem:
    """A point-to-point motion problem for the robot of ``dyn``.

    Parameters
    ----------
    dyn : models.Dynamics
        The robot's equations of motion (from :func:`models.derive`); n = ``dyn.n_dof``.
    T : float or (float, float)
        Horizon [s]: a number > 0 (fixed) or ``(T_min, T_max)`` (free within bounds; with
        the ``"time"`` objective term this is a minimum-time problem).
    q0, qT : array_like, shape (n,), or None
        Initial and final joint positions [rad or m]. Entries that are ``None`` or NaN are
        free (only the joint limits apply); ``None`` frees the whole vector.
    qd0, qdT : array_like, shape (n,), float or None
        Initial and final joint velocities [rad/s or m/s], default 0 (rest to rest); a
        number broadcasts; None/NaN entries are free.
    objective : str, dict, ocp.Objective or a list of those
        A term name or a dict ``{term: weight}`` of weighted terms, see
        :data:`OBJECTIVE_TERMS` (torque, time, power, abs_power, electrical_energy, acceleration, jerk). A
        weight is a number >= 0, or (n,) for the per-joint terms torque, acceleration, jerk.
        :class:`ocp.Objective` terms of your own add to them, e.g.
        ``["torque", ocp.Objective(f, weight=10.0, kind="terminal")]``.
    limits : models.Limits, dict or None
        A :class:`models.Limits` (e.g. ``dyn.robot.limits.replace(velocity=2.0)``), or a dict
        of its fields overriding the robot's limits, keys ``q_lower``, ``q_upper`` [rad or m],
        ``velocity`` [rad/s or m/s] and ``effort`` [N·m or N], each a number or (n,) (inf for
        none). Position and velocity limits hold at every collocation point; effort limits
        bound the actuated torques. Passive joints (``Joint.actuated=False``) always have
        τ = 0.
    constraints : sequence of Waypoint, FramePose, FramePosition, ToolPosition, ToolBox,
        PathConstraint or AvoidCollisions
        Path constraints and targets (:class:`ocp.Waypoint`, :class:`ocp.FramePose`,
        :class:`ocp.FramePosition`, :class:`ocp.ToolPosition`, :class:`ocp.ToolBox`,
        :class:`ocp.PathConstraint`, :class:`ocp.AvoidCollisions`); a single one needs no
        list.
    p : array_like, shape (n_p,), dict or None
        Model parameters (``dyn.parameter_names``, e.g. payload mass [kg]) as a vector or
        dict; the model's defaults otherwise.

    Raises
    ------
    models.errors.InputError
        When an input cannot form a problem; the message names the field, the value and
        the rule it breaks.

    Examples
    --------
    >>> dyn = models.derive(models.planar_2r())
    >>> problem = ocp.Problem(dyn, T=2.0, q0=[0, 0], qT=[1, 0.5], objective="torque")
    >>> problem.replace(T=(1.0, 3.0), objective={"time": 1.0, "torque": 0.01}).free_T
    True
    """

    def __init__(
        self,
        dyn: Dynamics,
        *,
        T: float | tuple[float, float],
        q0: Any,
        qT: Any,
        qd0: Any = 0.0,
        qdT: Any = 0.0,
        objective: str | dict = "torque",
        limits: Limits | dict | None = None,
        constraints: Any = (),
        p: Any = None,
    ):
        if not isinstance(dyn, Dynamics):
            raise InputError.not_dynamics("Problem: dyn", dyn, rule="must be a models.Dynamics")
        self.dyn = dyn
        robot = dyn.robot
        self.n = robot.n_dof
        given = (T, q0, qT, qd0, qdT, objective, limits, constraints, p)
        self._args = dict(zip(_FIELDS, given))
        self._horizon(T)
        self.limits = (
            robot.limits if limits is None else robot.limits._replaced("Problem: limits", limits)
        )
        self._boundary_states(q0, qT, qd0, qdT)
        self.objective, self.custom_objectives = self._objectives(objective)
        self.p = self._model_parameters(p)
        self.constraints, self._resolved = self._path_constraints(constraints)
        self._drive_limits()

    def _drive_limits(self) -> None:
        """A DriveLimits constraint: its peak and speed ratings into ``limits``, its
        continuous ratings as ``rms_limit`` (:class:`~ocp.collocation.drive_limits.RMSRows`
        or None)."""
        self.rms_limit = None
        found = [c for c in self.constraints if isinstance(c, DriveLimits)]
        if not found:
            return
        if len(found) > 1:
            raise InputError(
                "Problem: constraints has more than one ocp.DriveLimits",
                field="Problem: constraints",
                value=len(found),
                rule="at most one DriveLimits",
            )
        c = found[0]
        tighter = drive_bounds(self.dyn.robot, c)
        self.limits = self.limits.replace(
            **{k: np.minimum(getattr(self.limits, k), v) for k, v in tighter.items()}
        )
        self.rms_limit = rms_rows(self.dyn.robot, c)

    # ------------------------------------------------------------------ checks of __init__
    def _horizon(self, T: Any) -> None:
        """Set free_T, T [s] (None when free) and T_bounds (T_min, T_max) [s]."""
        if isinstance(T, (tuple, list)) or (isinstance(T, np.ndarray) and T.ndim > 0):
            if len(T) != 2:
                raise InputError(
                    f"Problem: a free horizon T must be (T_min, T_max), got {T!r}",
                    field="Problem: T",
                    value=T,
                    rule="must be a number > 0 or (T_min, T_max)",
                )
            lo = positive("Problem: T_min", T[0])
            hi = positive("Problem: T_max", T[1])
            if lo > hi:
                raise InputError(
                    f"Problem: T_min = {lo} exceeds T_max = {hi}",
                    field="Problem: T",
                    value=T,
                    rule="T_min must not exceed T_max",
                )
            self.free_T = True
            self.T_bounds = (lo, hi)
            self.T = None
        else:
            self.free_T = False
            self.T = positive("Problem: T", T)
            self.T_bounds = (self.T, self.T)

    def _boundary_states(self, q0: Any, qT: Any, qd0: Any, qdT: Any) -> None:
        """Set the (n,) boundary states q0, qT, qd0, qdT (NaN = free), within the limits."""
        n, names, lim = self.n, self.dyn.robot.joint_names, self.limits
        self.q0 = _boundary("q0", q0, n, names)
        self.qT = _boundary("qT", qT, n, names)
        self.qd0 = _boundary("qd0", qd0, n, names)
        self.qdT = _boundary("qdT", qdT, n, names)
        for field in ("q0", "qT"):  # free (NaN) entries are skipped
            within_limits(
                f"Problem: {field}", getattr(self, field), lim.q_lower, lim.q_upper, names
            )
        for field in ("qd0", "qdT"):
            within_limits(
                f"Problem: {field}", getattr(self, field), -lim.velocity, lim.velocity, names
            )

    def _objectives(self, objective: Any) -> tuple[dict, tuple]:
        """({term: weight} of the named terms, ((Objective, Traced), ...) of the custom
        ones): ``objective`` is a term name, a dict, an ocp.Objective or a list of those."""
        items = list(objective) if isinstance(objective, (list, tuple)) else [objective]
        named: dict = {}
        custom = []
        for i, item in enumerate(items):
            if isinstance(item, Objective):
                label = f"Problem: objective[{i}] (Objective '{item.name}')"
                custom.append((item, trace(label, item.function, self.n, scalar=True)))
            elif len(items) == 1:
                named = item  # checked by _objective
            elif isinstance(item, (str, dict)):
                for k, w in ({item: 1.0} if isinstance(item, str) else item).items():
                    named[k] = w
            else:
                raise InputError.broken(
                    f"Problem: objective[{i}]",
                    item,
                    "must be a term name, a dict of weights or an ocp.Objective",
                    got=type(item).__name__,
                )
        if custom and isinstance(named, dict) and not named:
            return {}, tuple(custom)
        return self._objective(named), tuple(custom)

    def _objective(self, objective: Any) -> dict:
        """{term: weight} in the order of OBJECTIVE_TERMS, weights checked."""
        if isinstance(objective, str):
            objective = {objective: 1.0}
        if not isinstance(objective, dict) or not objective:
            raise InputError(
                f"Problem: objective must be a term name or a non-empty dict of weights "
                f"(terms: {list(OBJECTIVE_TERMS)}), got {objective!r}",
                field="Problem: objective",
                value=objective,
                rule="must be a term name or a non-empty dict of weights",
            )
        obj = {}
        for k, w in objective.items():
            if k not in OBJECTIVE_TERMS:
                raise InputError.unknown(
                    "Problem",
                    "objective term",
                    k,
                    list(OBJECTIVE_TERMS),
                    field="Problem: objective",
                )
            obj[k] = _weight(k, w, self.n)
        if "electrical_energy" in obj:
            self._check_drives_for_energy()
        if "time" in obj and not self.free_T:
            raise InputError(
                "Problem: the 'time' objective needs a free horizon, give T=(T_min, T_max)",
                field="Problem: objective",
                value="time",
                rule="needs a free horizon T=(T_min, T_max)",
            )
        return {k: obj[k] for k in OBJECTIVE_TERMS if k in obj}

    def _check_drives_for_energy(self) -> None:
        """Every actuated joint needs a drive with k_t and R > 0 (the copper losses i²R
        make the electrical energy strictly convex in τ; without them it is degenerate)."""
        for j in self.dyn.robot.joints:
            if not j.actuated:
                continue
            d = j.drive
            why = (
                "has no drive"
                if d is None
                else "has no torque_constant"
                if d.torque_constant is None
                else "has resistance 0"
                if d.resistance == 0.0
                else None
            )
            if why is not None:
                raise InputError(
                    f"Problem: objective 'electrical_energy' needs a drive with torque_constant "
                    f"and resistance > 0 on every actuated joint; joint '{j.name}' {why} (give "
                    "it a models.Drive: Robot.replace_joint(name, drive=...) in Python, "
                    "[model.drives] in a spec, --drive FIELD=VALUE on the command line)",
                    field="Problem: objective",
                    value="electrical_energy",
                    rule="every actuated joint has a drive with torque_constant and resistance > 0",
                )

    def _model_parameters(self, p: Any) -> np.ndarray:
        """(n_p,) read-only model parameter vector (empty for a model without parameters)."""
        dyn = self.dyn
        if dyn.n_p:
            out = dyn.parameter_vector(p)
        elif p is not None and not (isinstance(p, dict) and not p) and np.size(p) != 0:
            raise InputError.no_parameters(
                "Problem",
                dyn.name,
                p,
                hint=" (derive it with parameters=...)",
                rule="must be None for a model without parameters",
            )
        else:
            out = np.zeros(0)
        out.setflags(write=False)
        return out

    def _path_constraints(self, constraints: Any) -> tuple[tuple, tuple]:
        """(constraints, resolved): resolved holds (constraint, fraction or None, what it
        constrains: joint indices of a waypoint, FrameRows of a frame target, the frame
        of a box)."""
        kinds = (*CONSTRAINTS, *FRAME_TARGETS, PathConstraint, DriveLimits, AvoidCollisions)
        if isinstance(constraints, kinds):
            constraints = (constraints,)
        try:
            constraints = tuple(constraints or ())
        except TypeError:
            raise InputError.broken(
                "Problem: constraints",
                constraints,
                "must be a list",
                got=type(constraints).__name__,
            ) from None
        names = [f"ocp.{k.__name__}" for k in kinds]
        names = ", ".join(names[:-1]) + f" or {names[-1]}"
        self._frame_axes: dict[str, tuple] = {}  # per frame, once: (moving, constant)
        resolved = []
        for i, c in enumerate(constraints):
            if not isinstance(c, kinds):
                raise InputError.broken(
                    f"Problem: constraints[{i}]", c, f"must be {names}", got=type(c).__name__
                )
            resolved.append(self._resolve(i, c))
        return tuple(constraints), tuple(resolved)

    def _axes_of(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        if frame not in self._frame_axes:
            self._frame_axes[frame] = frame_axes(self.dyn, frame)
        return self._frame_axes[frame]

    def _resolve(self, i: int, c: Any) -> tuple:
        """(c, fraction of the horizon or None for a whole-path box, what it constrains)."""
        what = f"constraints[{i}] ({type(c).__name__})"
        if isinstance(c, PathConstraint):
            label = f"Problem: constraints[{i}] (PathConstraint '{c.name}')"
            return (c, None, bounded(trace(label, c.function, self.n), c))
        if isinstance(c, DriveLimits):  # its envelope rows; the rest in _drive_limits
            env = envelope_function(self.dyn.robot, c)
            if env is None:
                return (c, None, None)
            pc = PathConstraint(env[0], upper=env[1], name="drive envelope")
            label = f"Problem: constraints[{i}] (DriveLimits)"
            return (c, None, bounded(trace(label, pc.function, self.n), pc))
        if isinstance(c, AvoidCollisions):
            return (c, None, c.traced(f"Problem: constraints[{i}] (AvoidCollisions)", self.dyn))
        if c.t is not None:
            if self.free_T:
                raise InputError(
                    f"Problem: {what}: with a free horizon give fraction, not t",
                    field=f"Problem: {what}: t",
                    value=c.t,
                    rule="with a free horizon give fraction, not t",
                )
            if c.t > self.T + 1e-12:
                raise InputError(
                    f"Problem: {what}: t = {c.t} s is beyond the horizon T = {self.T} s",
                    field=f"Problem: {what}: t",
                    value=c.t,
                    rule=f"must be <= T = {self.T} s",
                )
            fraction = min(c.t / self.T, 1.0)
        else:
            fraction = c.fraction
        if isinstance(c, Waypoint):
            joints = self._waypoint_joints(what, c)
            names = self.dyn.robot.joint_names
            sel = list(joints)
            within_limits(
                f"Problem: {what}",
                c.q,
                self.limits.q_lower[sel],
                self.limits.q_upper[sel],
                [names[j] for j in sel],
            )
            return (c, fraction, joints)
        frame = self.dyn.check_frame(c.frame, f"Problem: {what}: frame")
        if isinstance(c, ToolBox):
            self._check_reachable(what, frame, c.lower, c.upper)
            return (c, fraction, frame)
        return (c, fraction, self._frame_rows(what, frame, c))

    def _frame_rows(self, what: str, frame: str, c: Any) -> FrameRows:
        """The FrameRows of a frame target, after checking that it can be reached."""
        axes: tuple = ()
        if c.position is not None:
            self._check_reachable(what, frame, c.position, c.position)
            axes = tuple(int(a) for a in self._axes_of(frame)[0])
        turning = None
        if c.rotation is not None or c.axis is not None:
            turns = tuple(int(a) for a in turning_axes(self.dyn, frame))
            if c.rotation is not None:
                self._check_turnable(what, frame, c.rotation, turns)
                turning = turns
            elif len(turns) < 3:
                raise InputError(
                    f"Problem: {what}: frame '{frame}' turns about the world axes "
                    f"{['xyz'[a] for a in turns]} only; an axis target needs a frame that "
                    "turns about all three (give rotation= instead)",
                    field=f"Problem: {what}: axis",
                    value=c.axis.tolist(),
                    rule="needs a frame that turns about all three world axes",
                )
        return FrameRows(frame, axes, turning, c.axis is not None)

    def _check_turnable(self, what: str, frame: str, R_t: np.ndarray, turns: tuple) -> None:
        """Raise when a frame that turns about fewer than 2 world axes cannot reach R_t."""
        if len(turns) >= 2:
            return
        pkw = {"p": self.dyn.parameter_defaults} if self.dyn.n_p else {}
        R0 = self.dyn.frame_pose(frame, np.zeros(self.n), **pkw)[:3, :3]
        D = R_t @ R0.T  # must be a rotation about the turning axis (or I)
        gap = float(
            np.max(np.abs(D[:, turns[0]] - np.eye(3)[turns[0]]))
            if turns
            else np.max(np.abs(D - np.eye(3)))
        )
        if gap > 1e-9:
            about = f"about the world {'xyz'[turns[0]]} axis only" if turns else "never"
            raise InputError(
                f"Problem: {what}: frame '{frame}' of robot '{self.robot.name}' turns {about}, "
                f"so this rotation cannot be reached (off by {gap:.3g})",
                field=f"Problem: {what}: rotation",
                value=R_t.tolist(),
                rule=f"must be reachable by a frame that turns {about}",
            )

    def _waypoint_joints(self, what: str, c: Waypoint) -> tuple[int, ...]:
        """Indices of the joints a waypoint constrains (all of them when it names none)."""
        names = self.dyn.robot.joint_names
        if c.joints is None:
            if c.q.size != self.n:
                raise InputError.broken(
                    f"Problem: {what}: q",
                    c.q,
                    f"must have {self.n} entries (or give joints)",
                    got=c.q.size,
                )
            return tuple(range(self.n))
        idx = []
        for j in c.joints:
            if isinstance(j, str):
                if j not in names:
                    raise InputError.unknown(
                        f"Problem: {what}",
                        "joint",
                        j,
                        names,
                        listed="joints",
                        field=f"Problem: {what}: joints",
                    )
                idx.append(names.index(j))
            else:
                if not 0 <= int(j) < self.n:
                    raise InputError(
                        f"Problem: {what}: joint index {j} out of range 0..{self.n - 1}",
                        field=f"Problem: {what}: joints",
                        value=j,
                        rule=f"must be an index in 0..{self.n - 1}",
                    )
                idx.append(int(j))
        if len(set(idx)) != len(idx):
            raise InputError(
                f"Problem: {what}: joints name the same joint twice",
                field=f"Problem: {what}: joints",
                value=c.joints,
                rule="must name each joint once",
            )
        return tuple(idx)

    def _check_reachable(self, what: str, frame: str, lower: Any, upper: Any) -> None:
        """Raise when a target or box asks for a value on an axis the frame's origin never
        moves along."""
        fixed_axes = self._axes_of(frame)[1]
        name = "tool" if frame == "tool" else f"'{frame}' frame"
        for axis in np.flatnonzero(~np.isnan(fixed_axes)):
            v = fixed_axes[axis]
            lo, up = lower[axis], upper[axis]
            if v < lo - 1e-9 or v > up + 1e-9:
                raise InputError(
                    f"Problem: {what}: the {name}'s {'xyz'[axis]} is always {v:.6g} m for robot "
                    f"'{self.robot.name}', so {'xyz'[axis]} in [{lo:.6g}, {up:.6g}] cannot be reached",
                    field=f"Problem: {what}",
                    value=(float(lo), float(up)),
                    rule=f"must contain the {name}'s constant {'xyz'[axis]} = {v:.6g} m",
                )

    # ------------------------------------------------------------------ public
    @property
    def robot(self) -> Robot:
        """The :class:`models.Robot` of ``dyn``."""
        return self.dyn.robot

    @property
    def path_terms(self) -> tuple:
        """The traced path constraints (:class:`~ocp.collocation.custom_terms.Traced`,
        bounds set), in the order of ``constraints``."""
        return tuple(w for _, _, w in self._resolved if isinstance(w, Traced))

    @property
    def T_guess(self) -> float:
        """The horizon used for the default initial guess [s] (T, or the middle of the bounds)."""
        lo, hi = self.T_bounds
        return self.T if not self.free_T else 0.5 * (lo + hi)

    @property
    def actuated(self) -> np.ndarray:
        """(n,) bool: which joints have a motor (passive joints have τ = 0)."""
        return self.dyn.robot.actuated

    def replace(self, **changes: Any) -> Problem:
        """A copy with some of T, q0, qT, qd0, qdT, objective, limits, constraints, p changed.

        The changes are checked as in :class:`Problem`; other fields keep their given values.
        """
        args = dict(self._args)
        for k, v in changes.items():
            if k not in args:
                raise InputError.at(
                    "Problem.replace",
                    f"unknown field '{k}' (fields: {list(args)})",
                    k,
                    f"must be one of {list(args)}",
                )
            args[k] = v
        return Problem(self.dyn, **args)

    def structure(self) -> tuple:
        """What fixes the NLP's shape (values such as q0, T, limits and weights do not).

        Returns
        -------
        tuple
            Hashable: the robot's digest, the parameter names, the Coulomb smoothing, whether
            T is free, the objective terms and the constraints' kinds, times and joints.
        """
        dyn = self.dyn
        cons = []
        for c, fraction, what in self._resolved:
            what = (what.size, what.digest) if isinstance(what, Traced) else what
            cons.append((type(c).__name__, None if fraction is None else round(fraction, 12), what))
        return (
            dyn.robot.digest(),
            dyn.parameter_names,
            dyn.coulomb_smoothing,
            self.free_T,
            tuple(self.objective),
            tuple(cons),
            tuple((o.kind, tr.digest) for o, tr in self.custom_objectives),
            self.rms_limit,
        )

    def __repr__(self) -> str:
        T = f"({self.T_bounds[0]:g}, {self.T_bounds[1]:g})" if self.free_T else f"{self.T:g}"
        return (
            f"Problem('{self.dyn.name}', T={T}, objective={list(self.objective)}, "
            f"constraints={len(self.constraints)})"
        )


__all__ = [
    "ABS_POWER_EPS",
    "ELECTRICAL_EPS",
    "OBJECTIVE_TERMS",
    "FrameRows",
    "Problem",
    "frame_axes",
    "tool_axes",
    "turning_axes",
]
