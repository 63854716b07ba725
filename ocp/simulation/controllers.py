"""Joint-space feedback laws evaluated inside :func:`ocp.simulate`.

Each controller maps the state (q, q̇) and the reference (q_r, q̇_r, q̈_r) at the same time
to a joint torque τ [N·m or N]. With e = q_r − q and ė = q̇_r − q̇:

* :class:`PD`:                    τ = Kp e + Kd ė
* :class:`GravityCompensatedPD`:  τ = Kp e + Kd ė + ĝ(q)
* :class:`ComputedTorque`:        τ = M̂(q) (q̈_r + Kd ė + Kp e) + n̂(q, q̇)

ĝ, M̂ and n̂ = Ĉ q̇ + ĝ + friction come from ``model``, a :class:`models.Dynamics` that may
differ from the simulated plant (e.g. a wrong payload); ``model=None`` uses the plant itself
(a perfect model). Gains are scalars (all joints) or (n,) vectors, each >= 0, in SI units:
Kp in N·m/rad for PD, 1/s² for computed torque; Kd in N·m·s/rad or 1/s. The law is built
symbolically once and integrated with the plant (no Python call per step). Torques on
passive joints (``Joint.actuated=False``) are zeroed by :func:`ocp.simulate`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as cs
import numpy as np
from numpy.typing import ArrayLike

from models.errors import InputError
from models.validation import joint_batch, joint_vector

if TYPE_CHECKING:
    from models.dynamics import Dynamics


def _gain(cls: str, field: str, value: Any) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        detail = f"{field} must be a number or an (n,) vector, got {value!r}"
        raise InputError.of(cls, field, detail, value, "a number or an (n,) vector") from None
    if a.ndim > 1 or a.size == 0:
        raise InputError(
            f"{cls}: {field} must be a scalar or an (n,) vector, got shape {a.shape}",
            field=f"{cls}: {field}",
            value=a,
            rule="a scalar or an (n,) vector",
        )
    if not np.all(np.isfinite(a)):
        raise InputError(
            f"{cls}: {field} must be finite, got {a.tolist()}",
            field=f"{cls}: {field}",
            value=a.tolist(),
            rule="finite",
        )
    if np.any(a < 0):
        raise InputError(
            f"{cls}: {field} must be >= 0, got {a.tolist()}",
            field=f"{cls}: {field}",
            value=a.tolist(),
            rule=">= 0",
        )
    a.setflags(write=False)
    return a


class Controller:
    """Base class: a feedback law τ(q, q̇, q_r, q̇_r, q̈_r) with gains Kp, Kd.

    ``needs`` lists the reference fields the law reads (a subset of q, qd, qdd).
    """

    needs: tuple[str, ...] = ("q", "qd")
    uses_model: bool = False

    def __init__(
        self, Kp: ArrayLike, Kd: ArrayLike, *, model: Dynamics | None = None, p: Any = None
    ) -> None:
        name = type(self).__name__
        self.Kp = _gain(name, "Kp", Kp)
        self.Kd = _gain(name, "Kd", Kd)
        if model is not None:
            from models.dynamics import Dynamics

            if not isinstance(model, Dynamics):
                raise InputError.not_dynamics(f"{name}: model", model, rule="a models.Dynamics")
            if not self.uses_model:
                raise InputError(
                    f"{name}: takes no model",
                    field=f"{name}: model",
                    value=model,
                    rule="none (the law uses no model)",
                )
        self.model = model
        self.p = None
        if p is not None:
            if model is None:
                raise InputError(
                    f"{name}: p (model parameters) given without a model",
                    field=f"{name}: p",
                    value=p,
                    rule="only with a model",
                )
            self.p = model.parameters_of(name, p)

    def __repr__(self) -> str:
        m = f", model='{self.model.name}'" if self.model is not None else ""
        return f"{type(self).__name__}(Kp={self.Kp.tolist()}, Kd={self.Kd.tolist()}{m})"

    # ------------------------------------------------------------------ binding
    def bind(self, plant: Dynamics, p_plant: np.ndarray) -> None:
        """Resolve gains and model for ``plant``: returns (model, w) where ``w`` is the constant
        numeric vector [Kp (n), Kd (n), p_model] read by :meth:`law`."""
        n = plant.n_dof
        name = type(self).__name__
        Kp = joint_vector(f"{name}: Kp", self.Kp, n)
        Kd = joint_vector(f"{name}: Kd", self.Kd, n)
        model = self.model if self.model is not None else plant
        if model.n_dof != n:
            raise InputError(
                f"{name}: model '{model.name}' has {model.n_dof} joints, the plant '{plant.name}' has {n}",
                field=f"{name}: model",
                value=model.n_dof,
                rule=f"{n} joints, as the plant",
            )
        if self.p is not None:
            pm = np.asarray(self.p, dtype=float)
        elif model is plant:
            pm = np.asarray(p_plant, dtype=float)
        else:
            pm = model.parameter_defaults
        return model, np.concatenate([Kp, Kd, pm.reshape(-1)])

    def n_w(self, model: Dynamics | None) -> int:
        return 2 * model.n_dof + model.n_p

    def law(self, model, q, qd, qr, qdr, qddr, w):
        """Symbolic τ (CasADi SX/MX) for state (q, qd), reference (qr, qdr, qddr) and the
        constant vector ``w`` from :meth:`bind`."""
        raise NotImplementedError

    @staticmethod
    def _split(model, w):
        n = model.n_dof
        return w[:n], w[n : 2 * n], w[2 * n :]

    def describe(self) -> dict:
        """JSON-serialisable summary for Trajectory.meta."""
        d = {"type": type(self).__name__, "Kp": self.Kp.tolist(), "Kd": self.Kd.tolist()}
        if self.model is not None:
            d["model"] = self.model.name
            d["model_digest"] = self.model.robot.digest()
        if self.p is not None:
            d["p_model"] = np.asarray(self.p, dtype=float).tolist()
        return d

    def evaluate(
        self,
        plant: Dynamics,
        q: ArrayLike,
        qd: ArrayLike,
        qr: ArrayLike,
        qdr: ArrayLike,
        qddr: ArrayLike | None = None,
        *,
        p: Any = None,
    ) -> np.ndarray:
        """Numeric τ for batches: every argument (N, n) or (n,); returns the same leading shape.

        ``plant`` supplies n (and the model when the controller has none); ``p`` its parameters.
        """
        pp = plant.parameter_vector(p) if plant.n_p else np.zeros(0)
        model, w = self.bind(plant, pp)
        n = plant.n_dof
        f = self._function(model)
        args = []
        single = np.asarray(q).ndim == 1
        for field, v in (("q", q), ("qd", qd), ("qr", qr), ("qdr", qdr), ("qddr", qddr)):
            v = np.zeros(n) if v is None else v
            who = f"{type(self).__name__}.evaluate: {field}"
            args.append(joint_batch(who, v, n, plant.robot.joint_names))
        N = max(a.shape[0] for a in args)
        for field, a in zip(("q", "qd", "qr", "qdr", "qddr"), args):
            if a.shape[0] not in (1, N):
                raise InputError(
                    f"{type(self).__name__}.evaluate: {field} has {a.shape[0]} samples, "
                    f"the others {N}",
                    field=f"{type(self).__name__}.evaluate: {field}",
                    value=a.shape[0],
                    rule=f"1 or {N} samples",
                )
        args = [np.broadcast_to(a, (N, n)).T for a in args]
        out = np.asarray(f.map(N)(*args, w)).T
        return out[0] if single else out

    def _function(self, model) -> cs.Function:
        n = model.n_dof
        syms = [cs.SX.sym(k, n) for k in ("q", "qd", "qr", "qdr", "qddr")]
        w = cs.SX.sym("w", self.n_w(model))
        return cs.Function("controller", [*syms, w], [self.law(model, *syms, w)])


class PD(Controller):
    """τ = Kp (q_r − q) + Kd (q̇_r − q̇). Kp [N·m/rad], Kd [N·m·s/rad] (N/m, N·s/m prismatic)."""

    needs = ("q", "qd")

    def __init__(self, Kp: ArrayLike, Kd: ArrayLike) -> None:
        super().__init__(Kp, Kd)

    def law(self, model, q, qd, qr, qdr, qddr, w):
        Kp, Kd, _ = self._split(model, w)
        return Kp * (qr - q) + Kd * (qdr - qd)


class GravityCompensatedPD(Controller):
    """τ = Kp (q_r − q) + Kd (q̇_r − q̇) + ĝ(q), ĝ from ``model`` (default: the plant)."""

    needs = ("q", "qd")
    uses_model = True

    def law(self, model, q, qd, qr, qdr, qddr, w):
        Kp, Kd, pm = self._split(model, w)
        return Kp * (qr - q) + Kd * (qdr - qd) + model.call("gravity", q, p=pm)


class ComputedTorque(Controller):
    """τ = M̂(q) (q̈_r + Kd ė + Kp e) + n̂(q, q̇), e = q_r − q; M̂, n̂ from ``model``.

    With a perfect model the closed loop is ë + Kd ė + Kp e = 0 per joint (Kp [1/s²],
    Kd [1/s]); critical damping is Kd = 2√Kp.
    """

    needs = ("q", "qd", "qdd")
    uses_model = True

    def law(self, model, q, qd, qr, qdr, qddr, w):
        Kp, Kd, pm = self._split(model, w)
        v = qddr + Kd * (qdr - qd) + Kp * (qr - q)
        M = model.call("mass_matrix", q, p=pm)
        return cs.mtimes(M, v) + model.call("bias", q, qd, p=pm)


__all__ = ["ComputedTorque", "Controller", "GravityCompensatedPD", "PD"]
