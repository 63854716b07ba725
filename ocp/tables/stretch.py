"""Time stretch of a torque table (:meth:`~ocp.tables.table.TorqueTable.fit_to_limits`).

Under t → k·t a reference keeps its path and q̇ → q̇/k, q̈ → q̈/k², so with u = 1/k, at
every sample and joint

    τ(u) = g + (M q̈ + I_a q̈ + C q̇)·u² + b q̇·u + f_c tanh(q̇ u / ε).

The smallest k is solved for directly, per sample and joint, vectorised (see
:meth:`TimeStretching.stretch_factor`); then the reference is re-made with ruckig at limits
v/k, a/k², j/k³ and its table computed anew.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.description import Limits
from models.drives import joint_side_bounds
from models.errors import InputError
from models.validation import positive
from ocp.references.retiming import RetimeInfeasible, retime
from ocp.references.ruckig_profiles import RuckigProfiles, stretched
from ocp.trajectory import Trajectory


@dataclass
class TimeStretch:
    """Result of :meth:`TorqueTable.fit_to_limits`; unpacks as ``reference, table``.

    status: ``"retimed"`` (the fastest timing of the path, :func:`ocp.retime`; k = new
    duration / old), ``"feasible"`` (already within limits, k = 1), ``"stretched"``,
    ``"gravity_infeasible"`` (no stretch helps; ``where`` says joint, time, torque, limit),
    ``"drive_infeasible"`` (no stretch holds a drive's envelope or RMS rating),
    ``"passive_infeasible"``, ``"not_converged"``. ``binding``: the joint and limit kind
    whose peak is closest to its limit, with peak, limit and ratio = peak/limit.
    """

    status: str
    k: float
    reference: Trajectory | None
    table: Any  # the ocp.tables.table.TorqueTable of the reference, or None
    message: str
    iterations: int = 0
    binding: dict = field(default_factory=dict)
    where: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status in ("feasible", "stretched", "retimed")

    @property
    def success(self) -> bool:
        """Same as :attr:`ok`."""
        return self.ok

    def __iter__(self):
        return iter((self.reference, self.table))


class TimeStretching:
    """The time-stretch methods of :class:`~ocp.tables.table.TorqueTable` (a mixin: it uses
    the table's ``trajectory``, ``dyn``, ``p``, ``reference``, ``limits``, ``actuated``,
    ``rate``, :meth:`check`, :meth:`binding` and :meth:`_table_of`)."""

    def _needs_model(self, fn: str, table: str) -> None:
        """Raise unless the table has its model (a table made by ocp.feedforward does);
        ``table`` is how the message names such a table."""
        if self.dyn is None:
            raise InputError.of(
                fn,
                "dyn",
                f"needs the model ({table} made by ocp.feedforward)",
                None,
                "a table made by ocp.feedforward",
            )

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

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(effort, velocity) (n,) the table must keep: its limits, within the drives'
        peak torque and speed seen from the joint (:func:`models.drives.joint_side_bounds`)."""
        eff, vel = self.limits.effort, self.limits.velocity
        if getattr(self, "drives", None) is not None:
            d_eff, d_vel = joint_side_bounds(self.drives)
            eff, vel = np.minimum(eff, d_eff), np.minimum(vel, d_vel)
        return eff, vel

    def gravity_check(self, effort: np.ndarray | None = None) -> dict | None:
        """Where gravity alone needs more than the effort limit (the worst sample), else None."""
        tr = self.trajectory
        lim = np.where(self.actuated, self._bounds()[0] if effort is None else effort, np.inf)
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
            "limit": float(lim[j]),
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
        self._needs_model("TorqueTable.stretch_factor", "table")
        tr = self.trajectory
        interp = tr.interpolation
        switches = getattr(getattr(interp, "source", None), "switch_times", None)
        if dense and switches is not None:
            # add the reference's phase switches, where q̈ has its corners and sharp peaks
            t = np.union1d(tr.t, switches())
            tr = tr.sample(t[(t >= tr.t[0]) & (t <= tr.t[-1])])
        u_star = u_max
        eff_lim, vel_lim = self._bounds()
        vel_lim = vel_lim * (1 - margin)
        peak_v = np.abs(tr.qd).max(axis=0)
        with np.errstate(divide="ignore"):
            uv = np.where(peak_v > 0, vel_lim / peak_v, np.inf)
        u_star = min(u_star, float(uv.min()))
        L = np.where(self.actuated, eff_lim, np.inf) * (1 - margin)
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
        return new, self._table_of(new)

    def fit_to_limits(
        self,
        *,
        method: str = "retime",
        margin: float = 1e-3,
        tolerance: float = 5e-3,
        max_iter: int = 6,
        dwell: float = 0.0,
    ) -> TimeStretch:
        """The timing of the table's path that fits its limits; returns a
        :class:`TimeStretch` that unpacks as (reference, table).

        ``method="retime"`` (the default) is the fastest timing of the same path
        (:func:`ocp.retime`): every limit of the table (effort through the full dynamics,
        velocity) and the reference's own velocity, acceleration and jerk bounds (a ruckig
        reference's ``reference_limits``) held on the samples at the table's rate, on its
        uniform grid if the table is on one; status
        ``"retimed"``, ``k`` = new duration / old duration (< 1 when the reference was
        slower than it had to be). When no such timing exists or it fails its dense
        check, the uniform stretch below is returned instead (its message says why).

        ``method="uniform"``: the smallest uniform time stretch k >= 1 that brings the
        table within its effort and velocity limits.

        k comes from :meth:`stretch_factor` with the limits reduced by ``margin``; the
        reference is re-made with ruckig at v/k, a/k², j/k³ (:func:`ocp.references.ruckig_profiles.stretched`;
        a non-ruckig trajectory is scaled in time and resampled). The re-made table is
        sampled at other phases than the original, so it is checked and, while it exceeds a
        limit or its binding peak lies more than ``tolerance`` below the limit, k is refined
        by the stretch factor of the new table (which may also be < 1), up to ``max_iter``
        times. If gravity alone exceeds a limit no stretch helps: status
        ``"gravity_infeasible"`` with the joint, time and gravity torque in ``where``.

        With drives (:class:`models.Drive`) the motors' ratings are limits too: peak torque
        and maximum speed as joint-side bounds (in the retiming and in the stretch factor),
        and the torque-speed envelope and the RMS over the cycle and ``dwell`` [s], which
        depend on the whole timing: where the retimed or stretched table still breaks one
        of them, it is stretched further, uniformly, by a factor that holds them with the
        rating binding (growth by 1.25, then bisection to ``tolerance``; the smallest when
        the RMS falls with the stretch, as it usually does); status ``"drive_infeasible"``
        when no stretch up to 100 does (the RMS of the gravity torque alone is above the
        rating, say).
        """
        self._needs_model("fit_to_limits", "a table")
        if method not in ("retime", "uniform"):
            raise InputError.not_one_of("fit_to_limits: method", method, ["retime", "uniform"])
        margin = positive("fit_to_limits: margin", margin, allow_zero=True)
        tolerance = positive("fit_to_limits: tolerance", tolerance)
        if margin >= tolerance:
            raise InputError(
                f"fit_to_limits: margin ({margin}) must be below tolerance ({tolerance})",
                field="fit_to_limits: margin",
                value=margin,
                rule="< tolerance",
            )
        dwell = positive("fit_to_limits: dwell", dwell, allow_zero=True)
        ref = self.reference if self.reference is not None else self.trajectory
        c = self.check(dwell)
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
        if method == "retime":
            fit, why = self._retimed(ref, dwell, tolerance)
            if fit is not None:
                return fit
        if c.ok:
            return TimeStretch(
                "feasible",
                1.0,
                ref,
                self,
                "already within the limits" + (f" (retime: {why})" if method == "retime" else ""),
                binding=self.binding(dwell),
            )
        k = self.stretch_factor(margin=margin)
        if not np.isfinite(k):
            g = self.gravity_check(self._bounds()[0] * (1 - margin))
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
            c = table.check(dwell)
            b = table.binding(dwell)
            if c.ok and b["ratio"] >= 1 - tolerance:
                status = "stretched"
                break
            if not c.ok and _drive_only(c):  # the envelope or the RMS: stretch further
                more = table._drive_fit(dwell, tolerance)
                if more is None:
                    return _drive_infeasible(c)
                k, new_ref, table = k * more[0], more[1], more[2]
                c, b = table.check(dwell), table.binding(dwell)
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
        if method == "retime":
            msg += f" (uniform: retime {why})"
        return TimeStretch(status, k, new_ref, table, msg, iterations=it, binding=b)

    def _retime_limits(self, ref: Trajectory) -> Limits:
        """The table's limits, within the reference's own kinematic bounds (a ruckig
        reference's velocity, acceleration and jerk, ``meta["reference_limits"]``)."""
        lim = self.limits
        kin = ref.meta.get("reference_limits")
        if not isinstance(kin, dict):
            return lim
        changes = {}
        for key in ("velocity", "acceleration", "jerk"):
            own = getattr(lim, key)
            theirs = np.array([np.inf if x is None else x for x in kin.get(key) or []], float)
            if theirs.shape == own.shape:
                changes[key] = np.minimum(own, theirs)
        return lim.replace(**changes) if changes else lim

    def _on_grid(self) -> bool:
        """True when every sample of the table is on its uniform grid (1/rate apart, no
        off-grid end): then a retimed table is made so too."""
        t = self.trajectory.t
        rate = self.rate
        if not rate or t.size < 2:
            return False
        return bool(np.allclose(np.diff(t) * rate, 1.0, rtol=0.0, atol=1e-6))

    def _drive_fit(self, dwell: float, tolerance: float, k_max: float = 100.0):
        """(k, reference, table): a uniform stretch k > 1 of this table at which its
        table holds every limit and drive rating and k/(1 + ``tolerance``) does not, or
        None when none up to ``k_max`` does: k grows by 1.25 until one holds, then is
        bisected. The smallest such k when the ratings fall with k (the envelope does;
        the RMS need not: the dynamic torque may partly cancel gravity)."""
        lo, hi, best = 1.0, None, None
        while hi is None or hi - lo > tolerance * hi:
            k = lo * 1.25 if hi is None else 0.5 * (lo + hi)
            if k > k_max:
                return None
            ref, table = self._remade(k)
            if table.check(dwell).ok:
                hi, best = k, (k, ref, table)
            else:
                lo = k
        return best

    def _retimed(
        self, ref: Trajectory, dwell: float = 0.0, tolerance: float = 5e-3
    ) -> tuple[TimeStretch | None, str]:
        """(the retimed fit, "") or (None, why not)."""
        try:
            new = retime(
                self.dyn,
                ref,
                limits=self._retime_limits(ref),
                rate=self.rate or 1000.0,
                p=self.p,
                discrete=self._on_grid(),
            )
        except (RetimeInfeasible, InputError) as e:
            return None, f"not possible: {e}"
        v = new.meta["verdict"]
        if not v["checks"][0]["passed"]:
            return None, "failed its dense check: " + v["checks"][0]["message"]
        if new.duration >= ref.duration and self.check(dwell).ok:
            return None, (
                f"no faster ({new.duration:.6g} s) than the reference, which is within the limits"
            )
        table = self._table_of(new)
        c = table.check(dwell)
        extra = ""
        if not c.ok and _drive_only(c):  # the envelope or the RMS: stretch the retimed law
            more = table._drive_fit(dwell, tolerance)
            if more is None:
                return None, "no stretch of the retimed law holds the drives:\n" + str(c)
            new, table = more[1], more[2]
            c = table.check(dwell)
            extra = f", stretched by {more[0]:.4g} for the drives' envelope or RMS rating"
        if not c.ok:
            return None, "failed the table's check:\n" + str(c)
        b = table.binding(dwell)
        k = new.duration / ref.duration
        msg = (
            f"retimed along the path: {new.duration:.6g} s instead of {ref.duration:.6g} s "
            f"(k = {k:.4g}{extra}); binding {b['kind']} limit of joint '{b['joint']}' at "
            f"{100 * b['ratio']:.3f} % ({b['peak']:.5g} of {b['limit']:.5g})"
        )
        return TimeStretch("retimed", k, new, table, msg, binding=b), ""


#: Violation kinds that a further uniform stretch can fix after the retiming or the
#: stretch factor (which hold the joint-side bounds): they depend on the whole timing.
_DRIVE_KINDS = {"motor_rms", "motor_envelope"}


def _drive_only(check) -> bool:
    """Whether every violation of a LimitCheck is of a drive rating of :data:`_DRIVE_KINDS`."""
    kinds = {v["kind"] for v in check.violations}
    return bool(kinds) and kinds <= _DRIVE_KINDS


def _drive_infeasible(check) -> TimeStretch:
    return TimeStretch(
        "drive_infeasible",
        np.inf,
        None,
        None,
        "no time stretch up to 100 holds the drives' ratings (the gravity torque alone may "
        "be above the continuous rating or the torque-speed curve):\n" + str(check),
        where={"violations": check.violations},
    )


__all__ = ["TimeStretch", "TimeStretching"]
