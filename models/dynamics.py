"""The :class:`Dynamics` object: named CasADi Functions plus a batched numpy front.

Every numpy method accepts one state, shape (n,), or a batch, shape (N, n), and returns the
matching shape: (n,) -> (n,) or (n, n); (N, n) -> (N, n) or (N, n, n). Arguments of shape
(n,) broadcast against batch arguments. Batches go through ``Function.map`` (one CasADi
call per batch, never a Python loop over samples), fed and read through CasADi's buffer
interface: a C-ordered (N, n) numpy array already has the memory layout of the map's
(n, N) input, so nothing is converted element by element. After :meth:`Dynamics.compile`
batches run through a generated C loop over the samples instead (see :mod:`models.codegen`).
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Iterable
from typing import Any

import casadi as cs
import numpy as np
from numpy.typing import ArrayLike

from models.description import Robot
from models.errors import InputError, RobotOcpError
from models.kinematics import frame_jacobian
from models.regressor import inertial_parameter_names, inertial_parameters
from models.validation import check_parameter, first_nonfinite

# Output layout of each Function for the numpy front: "vector" (n,), "matrix" (r, c),
# "scalar" or "frames" (4, 4*k) -> (k, 4, 4).
_LAYOUT = {
    "inverse_dynamics": "vector",
    "mass_matrix": "matrix",
    "bias": "vector",
    "gravity": "vector",
    "coriolis": "matrix",
    "friction": "vector",
    "forward_dynamics": "vector",
    "kinetic_energy": "scalar",
    "potential_energy": "scalar",
    "tool_pose": "matrix",
    "tool_jacobian": "matrix",
    "link_poses": "frames",
    "link_coms": "columns",
    "regressor": "matrix",
}

_MAX_MAPS = 32

#: Name of the tool frame among :attr:`Dynamics.frame_names` (the other frames are the links').
TOOL_FRAME = "tool"
#: Kinds of per-frame Function: the world pose (4x4) and the world-axes Jacobian (6xn).
FRAME_KINDS = ("pose", "jacobian")

#: Functions compiled by :meth:`Dynamics.compile` when ``names`` is not given (the
#: Coriolis matrix and the regressor are left out: they are large, and rarely needed in
#: batches; ``compile(["regressor"])`` compiles the regressor).
DEFAULT_COMPILED = tuple(k for k in _LAYOUT if k not in ("coriolis", "regressor"))


class NonFiniteResult(RobotOcpError, ValueError):
    """A numpy-front result that is NaN or inf although the inputs were finite; ``sample``
    is the index of the first bad sample (0 for a single state)."""

    def __init__(self, message: str, sample: int):
        super().__init__(message)
        self.sample = sample


class _Batched:
    """``f.map(N)`` with a CasADi buffer: numpy in, numpy out, no per-element conversion."""

    def __init__(self, f: cs.Function, N: int):
        self.map = f.map(N)
        self.N = N
        self.buffer, self.trigger = self.map.buffer()
        self.sizes = [f.nnz_in(i) for i in range(f.n_in())]
        sp = f.sparsity_out(0)
        self.rows, self.cols = sp.size1(), sp.size2()
        self.dense = sp.is_dense()
        self.nnz = sp.nnz()
        self.index = None if self.dense else np.array(sp.find(), dtype=np.intp)
        self.lock = threading.Lock()

    def __call__(self, arrays: list[np.ndarray]) -> np.ndarray:
        """(N, rows*cols) output, column-major within each sample."""
        N = self.N
        ins = [
            np.ascontiguousarray(np.broadcast_to(a, (N, size)), dtype=float)
            for a, size in zip(arrays, self.sizes)
        ]
        raw = np.empty((N, self.nnz))
        with self.lock:
            for k, a in enumerate(ins):
                self.buffer.set_arg(k, memoryview(a))
            self.buffer.set_res(0, memoryview(raw))
            self.trigger()
        if self.dense:
            return raw
        out = np.zeros((N, self.rows * self.cols))
        out[:, self.index] = raw
        return out


class Dynamics:
    """Equations of motion of one :class:`~models.Robot` (built by :func:`models.derive`).

    ``functions[name]`` are CasADi SX Functions for use inside NLPs and integrators:
    ``inverse_dynamics(q, qd, qdd)``, ``mass_matrix(q)``, ``bias(q, qd)``, ``gravity(q)``,
    ``coriolis(q, qd)``, ``friction(qd)``, ``forward_dynamics(q, qd, tau)``,
    ``kinetic_energy(q, qd)``, ``potential_energy(q)``, ``tool_pose(q)`` (4x4),
    ``tool_jacobian(q)`` (6xn, linear rows first, world axes = Pinocchio's LOCAL_WORLD_ALIGNED), ``link_poses(q)`` (4x4n)
    and ``link_coms(q)`` (3xn). Every frame of :attr:`frame_names` (each link's and the
    tool's) has its pose and Jacobian Functions too (:meth:`frame_function`,
    :meth:`frame_pose`, :meth:`frame_jacobian`). When the model has symbolic parameters
    (``parameter_names``), each Function takes the parameter vector ``p`` as its last input.
    :meth:`compile` generates and loads C code for numeric evaluation.
    """

    def __init__(
        self,
        *,
        robot: Robot,
        functions: dict[str, cs.Function],
        symbols: dict[str, cs.SX],
        expressions: dict[str, cs.SX],
        parameter_names: tuple[str, ...],
        parameter_defaults: np.ndarray,
        coulomb_smoothing: float,
        build_time: float,
    ):
        self.robot = robot
        self.functions = functions
        self.symbols = symbols
        self.expressions = expressions
        self.parameter_names = tuple(parameter_names)
        self.parameter_defaults = np.asarray(parameter_defaults, dtype=float)
        self.coulomb_smoothing = coulomb_smoothing
        self.build_time = build_time
        # Functions used for numeric evaluation; compile() puts generated C code here.
        self._compiled: dict[str, cs.Function] = {}
        self._batch: dict[str, Any] = {}  # name -> models.codegen.BatchFunction
        self._maps: OrderedDict = OrderedDict()
        self._maps_lock = threading.Lock()
        self._frame_fns: dict[str, cs.Function] = {}  # "frame_pose:<frame>" -> Function

    # ------------------------------------------------------------------ basics
    @property
    def n_dof(self) -> int:
        return self.robot.n_dof

    @property
    def name(self) -> str:
        return self.robot.name

    @property
    def compiled(self) -> bool:
        return bool(self._compiled)

    @property
    def n_p(self) -> int:
        return len(self.parameter_names)

    @property
    def _values_of(self) -> str:
        """``"(values of [names])"``: what a parameter vector holds, for messages."""
        return f"(values of {list(self.parameter_names)})"

    def __repr__(self) -> str:
        extra = f", parameters={list(self.parameter_names)}" if self.n_p else ""
        return f"Dynamics('{self.name}', n_dof={self.n_dof}{extra}, compiled={self.compiled})"

    def n_instructions(self, name: str = "inverse_dynamics") -> int:
        """Number of CasADi VM instructions of ``functions[name]`` (a cost measure)."""
        return int(self._function(name).n_instructions())

    def _function(self, name: str) -> cs.Function:
        f = self._frame_fns.get(name)
        if f is not None:
            return f
        if name not in _LAYOUT:
            raise InputError(
                f"unknown dynamics function {name!r} (known: {sorted(_LAYOUT)})",
                field="dynamics function name",
                value=name,
                rule=f"must be one of {sorted(_LAYOUT)}",
            )
        return self.functions[name]

    def parameters_of(self, fn: str, p: Any) -> np.ndarray | None:
        """``p`` as this model's (n_p,) parameter vector for the entry point ``fn``: None
        for a model without parameters when ``p`` is None; InputError naming ``fn: p``
        when one is given to a model that has none."""
        if not self.n_p:
            if p is not None:
                raise InputError(
                    f"{fn}: model '{self.name}' has no parameters, but p was given",
                    field=f"{fn}: p",
                    value=p,
                    rule="only for a model with parameters",
                )
            return None
        return self.parameter_vector(p)

    def parameter_vector(self, p: Any = None, **named: float) -> np.ndarray:
        """(n_p,) parameter vector: defaults, overridden by ``p`` (array or dict) or names.

        Each value must be finite and physical (e.g. ``payload_mass`` >= 0 kg).
        """
        vec = self.parameter_defaults.copy()
        if isinstance(p, dict):
            named = {**p, **named}
            p = None
        if p is not None:
            try:
                arr = np.asarray(p, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise InputError.not_numeric(
                    "p", p, rule="must be numeric", note=f" {self._values_of}"
                ) from None
            if arr.shape != vec.shape:
                raise InputError.bad_shape(
                    "p",
                    p,
                    f"({self.n_p},) {self._values_of}",
                    arr.shape,
                    rule=f"must have shape ({self.n_p},)",
                )
            vec = arr.copy()
        for k, v in named.items():
            if k not in self.parameter_names:
                raise InputError(
                    f"unknown model parameter '{k}' (this model has {list(self.parameter_names)};"
                    " pass it to models.derive(..., parameters=...) to make it symbolic)",
                    field=f"p['{k}']",
                    value=k,
                    rule=f"must be one of the model parameters {list(self.parameter_names)}",
                )
            vec[self.parameter_names.index(k)] = check_parameter(f"p['{k}']", k, v)
        for k, v in zip(self.parameter_names, vec):
            check_parameter(f"p['{k}']", k, v)
        return vec

    def parameter_batch(self, p: np.ndarray) -> np.ndarray:
        """A checked (N, n_p) array of parameter vectors (one per sample)."""
        p = np.asarray(p, dtype=float)
        if p.ndim != 2 or p.shape[1] != self.n_p:
            shape = f"({self.n_p},) or (N, {self.n_p})"
            raise InputError.bad_shape(
                "p", p, f"{shape} {self._values_of}", p.shape, rule=f"must have shape {shape}"
            )
        for j, k in enumerate(self.parameter_names):
            col = p[:, j]
            if not col.size:
                break
            bad = ~np.isfinite(col)
            i = int(np.flatnonzero(bad)[0]) if bad.any() else int(np.argmin(col))
            try:
                check_parameter(f"p['{k}']", k, col[i])
            except ValueError as e:
                raise InputError(
                    f"{e} at sample {i}",
                    field=f"p['{k}'] at sample {i}",
                    value=col[i],
                    rule=getattr(e, "rule", None),
                ) from None
        return p

    def call(self, name: str, *args: Any, p: Any = None) -> Any:
        """Call ``functions[name]`` symbolically (SX/MX arguments), appending ``p`` if needed.

        ``p`` defaults to the numeric parameter defaults.
        """
        f = self._function(name)
        if self.n_p:
            args = (*args, self.parameter_defaults if p is None else p)
        return f(*args)

    # ------------------------------------------------------------------ frames
    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the frames with a pose and a Jacobian: every link's frame (``links[i]``,
        moved by joints 0..i; the URDF link of joint i's child) and ``"tool"`` (the tool
        frame, e.g. a URDF's ``tip``), base to tip."""
        return (*(lk.name for lk in self.robot.links), TOOL_FRAME)

    def check_frame(self, frame: Any, field: str = "frame") -> str:
        """``frame`` if it names one of :attr:`frame_names`; else an InputError about
        ``field`` listing the known frames."""
        names = self.frame_names
        if not isinstance(frame, str) or frame not in names:
            raise InputError.unknown(
                field, "frame", frame, list(names), field=field, listed=f"frames of '{self.name}'"
            )
        return frame

    def frame_function(self, frame: str, kind: str = "pose") -> cs.Function:
        """The CasADi SX Function of one frame (built once, then kept).

        Parameters
        ----------
        frame : str
            One of :attr:`frame_names`.
        kind : {"pose", "jacobian"}
            ``"pose"``: q -> T (4, 4), the frame's world pose (rotation [-], origin [m]);
            ``"jacobian"``: q -> J (6, n), the origin's linear velocity [m/s] (rows 0-2) and
            the angular velocity [rad/s] (rows 3-5) per unit q̇, world axes (Pinocchio's
            ``LOCAL_WORLD_ALIGNED``). With model parameters, ``p`` is the last input.
        """
        frame = self.check_frame(frame)
        if kind not in FRAME_KINDS:
            raise InputError.not_one_of("frame_function: kind", kind, list(FRAME_KINDS))
        key = f"frame_{kind}:{frame}"
        f = self._frame_fns.get(key)
        if f is None:
            frames, T_tool = self.expressions["_frames"]
            n = self.n_dof
            link = n - 1 if frame == TOOL_FRAME else self.frame_names.index(frame)
            T = T_tool if frame == TOOL_FRAME else frames[link]
            expr = T if kind == "pose" else frame_jacobian(self.robot, frames, T, link)
            ins, in_names = [self.symbols["q"]], ["q"]
            if self.n_p:
                ins, in_names = [*ins, self.symbols["p"]], [*in_names, "p"]
            index = n if frame == TOOL_FRAME else link  # CasADi names must be identifiers
            f = cs.Function(
                f"frame_{kind}_{index}", ins, [expr], in_names, ["T" if kind == "pose" else "J"]
            )
            self._frame_fns[key] = f
        return f

    def _frame_evaluate(self, kind: str, frame: str, q: Any, p: Any) -> Any:
        self.frame_function(frame, kind)
        key = f"frame_{kind}:{frame}"
        if isinstance(q, (cs.SX, cs.MX)):
            return self.call(key, q, p=p)
        return self.evaluate(key, q, p=p)

    def frame_pose(self, frame: str, q: ArrayLike, p: Any = None) -> np.ndarray:
        """World pose of ``frame`` (one of :attr:`frame_names`): (4, 4) or (N, 4, 4) for q
        of shape (n,) or (N, n) [rad or m]; rotation [-], origin [m]. Given CasADi symbols
        q (SX or MX, (n, 1)) it returns the 4x4 expression (for path constraints and
        objectives)."""
        return self._frame_evaluate("pose", frame, q, p)

    def frame_jacobian(self, frame: str, q: ArrayLike, p: Any = None) -> np.ndarray:
        """(6, n) or (N, 6, n) world-axes Jacobian of ``frame``: rows 0-2 map q̇ to its
        origin's linear velocity [m/s], rows 3-5 to its angular velocity [rad/s]
        (Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian); symbolic for symbolic q."""
        return self._frame_evaluate("jacobian", frame, q, p)

    # ------------------------------------------------------------------ numeric front
    def numeric(self, name: str) -> cs.Function:
        """The Function used for numeric evaluation: compiled C code if present, else the VM."""
        f = self._compiled.get(name)
        return f if f is not None else self._function(name)

    def _mapped(self, name: str, N: int) -> _Batched:
        base = self.numeric(name)
        key = (name, N, id(base))
        with self._maps_lock:
            f = self._maps.get(key)
            if f is None:
                f = _Batched(base, N)
                self._maps[key] = f
                if len(self._maps) > _MAX_MAPS:
                    self._maps.popitem(last=False)
            else:
                self._maps.move_to_end(key)
        return f

    def compile(
        self,
        names: Iterable[str] | None = None,
        *,
        cache_dir: str | os.PathLike | None = None,
        flags: Iterable[str] | None = None,
    ) -> Dynamics:
        """Generate C code for ``names`` (default :data:`DEFAULT_COMPILED`), compile, load.

        The library is cached per user (see :mod:`models.codegen`); numeric calls and
        :meth:`numeric` then use it. Without a C compiler this warns once and keeps the
        VM. Returns ``self``.
        """
        from models.codegen import compile_functions

        if isinstance(names, str):
            names = [names]
        names = list(DEFAULT_COMPILED if names is None else names)
        for name in names:
            if name not in _LAYOUT:
                raise InputError(
                    f"compile: unknown dynamics function {name!r} (known: {sorted(_LAYOUT)})",
                    field="compile: dynamics function name",
                    value=name,
                    rule=f"must be one of {sorted(_LAYOUT)}",
                )
        compiled = compile_functions(
            {name: self.functions[name] for name in names},
            cache_dir=cache_dir,
            flags=None if flags is None else list(flags),
        )
        if compiled is not None:
            externals, batches = compiled
            self._compiled.update(externals)
            self._batch.update(batches)
        return self

    def evaluate(self, name: str, *args: ArrayLike, p: Any = None) -> np.ndarray:
        """Evaluate ``functions[name]`` on numpy arguments, single or batched (see module doc).

        Raises ValueError for bad shapes, NaN/inf inputs (naming the sample and joint) and
        for a result that is not finite (e.g. a singular mass matrix in forward dynamics).
        """
        f = self.numeric(name)  # raises for an unknown name
        n_in = f.n_in() - (1 if self.n_p else 0)
        if len(args) != n_in:
            raise InputError(
                f"{name} takes {n_in} array arguments, got {len(args)}",
                field=f"{name}: arguments",
                value=len(args),
                rule=f"must be {n_in} arrays",
            )
        arrays = []
        N = None
        for k, a in enumerate(args):
            iname = f.name_in(k)
            size = f.size1_in(k)
            if type(a).__module__.startswith("casadi") and type(a).__name__ in ("SX", "MX"):
                raise InputError(
                    f"{name}: {iname} is a CasADi {type(a).__name__}: this front takes numbers;"
                    f" for symbols call the CasADi Function dyn.functions[{name!r}]"
                    f" ({f.name()}: {', '.join(f.name_in())} -> {', '.join(f.name_out())})",
                    field=f"{name}: {iname}",
                    value=type(a).__name__,
                    rule=f"must be numeric; symbols go to dyn.functions[{name!r}]",
                )
            try:
                a = np.asarray(a, dtype=float)
            except (TypeError, ValueError):
                raise InputError.not_numeric(
                    f"{name}: {iname}", a, rule="must be numeric", show=False
                ) from None
            if a.ndim == 2 and a.shape == (size, 1) and size > 1:  # a column vector: one sample
                a = a[:, 0]
            if a.ndim == 1 and a.shape[0] == size:
                pass
            elif a.ndim == 2 and a.shape[1] == size:
                if N is None:
                    N = a.shape[0]
                elif a.shape[0] != N:
                    raise InputError(
                        f"{name}: {iname} has {a.shape[0]} samples, expected {N} like the other arguments",
                        field=f"{name}: {iname}",
                        value=a.shape[0],
                        rule=f"must have {N} samples like the other arguments",
                    )
            else:
                raise InputError.broken(
                    f"{name}: {iname}",
                    a.shape,
                    f"must have shape ({size},) or (N, {size})",
                    got=a.shape,
                )
            names = self.robot.joint_names if size == self.n_dof else None
            first_nonfinite(f"{name}: {iname}", a, names)
            arrays.append(a)
        if self.n_p:
            pv = (
                self.parameter_batch(p)
                if isinstance(p, np.ndarray) and p.ndim == 2
                else self.parameter_vector(p)
            )
            if pv.ndim == 2:
                if N is None:
                    N = pv.shape[0]
                elif pv.shape[0] != N:
                    raise InputError(
                        f"{name}: p has {pv.shape[0]} samples, expected {N}",
                        field=f"{name}: p",
                        value=pv.shape[0],
                        rule=f"must have {N} samples",
                    )
            arrays.append(pv)
        elif p is not None:
            raise InputError(
                f"{name}: this model has no symbolic parameters, but p was given",
                field=f"{name}: p",
                value=p,
                rule="must be None (this model has no symbolic parameters)",
            )

        layout = _LAYOUT.get(name, "matrix")  # frame poses and Jacobians are matrices
        rows, cols = f.size1_out(0), f.size2_out(0)
        if N is None:
            out = np.asarray(f(*arrays)).reshape(rows, cols, order="F")
            self._check_result(name, out.reshape(1, -1))
            if layout == "scalar":
                return float(out[0, 0])
            if layout == "vector":
                return out.reshape(rows)
            if layout == "frames":
                return out.reshape(4, cols // 4, 4).transpose(1, 0, 2)
            if layout == "columns":
                return out.T.copy()
            return out
        if N == 0:
            raise InputError(
                f"{name}: empty batch", field=f"{name}: batch", value=N, rule="must not be empty"
            )
        batch = self._batch.get(name) if name in self._compiled else None
        if batch is not None:
            (out,), finite = batch.evaluate(arrays, N)  # (N, rows*cols), column-major per sample
            if not finite:  # the C loop scanned the outputs
                self._check_result(name, out)
        else:
            out = self._mapped(name, N)(arrays)
            self._check_result(name, out)
        if layout == "scalar":
            return out.reshape(N)
        if layout == "vector":
            return out
        # sample k holds the (rows, cols) output in column-major order
        mats = out.reshape(N, cols, rows).transpose(0, 2, 1)
        if layout == "frames":
            k = cols // 4
            return np.ascontiguousarray(mats.reshape(N, 4, k, 4).transpose(0, 2, 1, 3))
        if layout == "columns":
            return np.ascontiguousarray(mats.transpose(0, 2, 1))
        return np.ascontiguousarray(mats)

    def _check_result(self, name: str, out: np.ndarray) -> None:
        """Raise instead of returning NaN or inf computed from finite inputs."""
        if np.isfinite(out).all():
            return
        k = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        where = f" at sample {k}" if out.shape[0] > 1 else ""
        hint = (
            ": the mass matrix is singular there (a joint that moves no mass or inertia;"
            " give its link mass/inertia or armature) or the torque overflows"
            if name == "forward_dynamics"
            else ": the inputs are too large for float64"
        )
        raise NonFiniteResult(f"{name} of '{self.name}' is not finite{where}{hint}", k)

    def inverse_dynamics(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, p: Any = None
    ) -> np.ndarray:
        """τ [N·m or N], shape (n,) or (N, n)."""
        return self.evaluate("inverse_dynamics", q, qd, qdd, p=p)

    def mass_matrix(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """M(q) [kg·m²], shape (n, n) or (N, n, n); includes armature."""
        return self.evaluate("mass_matrix", q, p=p)

    def bias(self, q: ArrayLike, qd: ArrayLike, p: Any = None) -> np.ndarray:
        """n(q, q̇) = C q̇ + g + friction, shape (n,) or (N, n)."""
        return self.evaluate("bias", q, qd, p=p)

    def gravity(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """g(q) = ∂P/∂q, shape (n,) or (N, n)."""
        return self.evaluate("gravity", q, p=p)

    def coriolis(self, q: ArrayLike, qd: ArrayLike, p: Any = None) -> np.ndarray:
        """Christoffel-symbol matrix C(q, q̇) (Ṁ − 2C skew), shape (n, n) or (N, n, n)."""
        return self.evaluate("coriolis", q, qd, p=p)

    def friction(self, qd: ArrayLike, p: Any = None) -> np.ndarray:
        """Joint friction torque (viscous + smoothed Coulomb), shape (n,) or (N, n)."""
        return self.evaluate("friction", qd, p=p)

    def forward_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, p: Any = None
    ) -> np.ndarray:
        """q̈ solving M q̈ = τ − n by Cholesky, shape (n,) or (N, n)."""
        return self.evaluate("forward_dynamics", q, qd, tau, p=p)

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike, p: Any = None) -> float | np.ndarray:
        """K [J]: float or (N,)."""
        return self.evaluate("kinetic_energy", q, qd, p=p)

    def potential_energy(self, q: ArrayLike, p: Any = None) -> float | np.ndarray:
        """P [J]: float or (N,)."""
        return self.evaluate("potential_energy", q, p=p)

    def tool_pose(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """World pose of the tool frame, (4, 4) or (N, 4, 4)."""
        return self.evaluate("tool_pose", q, p=p)

    def forward_kinematics(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """World poses of every link frame, (n, 4, 4) or (N, n, 4, 4)."""
        return self.evaluate("link_poses", q, p=p)

    def tool_jacobian(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """(6, n) or (N, 6, n) tool Jacobian: rows 0-2 map q̇ to the tool origin's linear
        velocity [m/s], rows 3-5 to the angular velocity [rad/s], both in world axes
        (Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian; tested against it)."""
        return self.evaluate("tool_jacobian", q, p=p)

    def link_coms(self, q: ArrayLike, p: Any = None) -> np.ndarray:
        """World centres of mass of the links, (n, 3) or (N, n, 3)."""
        return self.evaluate("link_coms", q, p=p)

    def regressor(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, p: Any = None) -> np.ndarray:
        """Y(q, q̇, q̈) with τ = Y π (:meth:`inertial_parameters`): shape (n, 13·n), or
        (N, n, 13·n) for a batch. Columns follow :attr:`inertial_parameter_names`; the
        entries have the units of τ per unit of each parameter. ``functions["regressor"]``
        is the CasADi Function (q, qd, qdd) -> Y; it does not depend on ``p``."""
        return self.evaluate("regressor", q, qd, qdd, p=p)

    @property
    def inertial_parameter_names(self) -> tuple[str, ...]:
        """Names of the 13·n inertial parameters π: per link ``<link>.m``, ``.mcx``,
        ``.mcy``, ``.mcz``, ``.Ixx``, ``.Ixy``, ``.Iyy``, ``.Ixz``, ``.Iyz``, ``.Izz`` (about
        the link frame origin, Pinocchio's order), then per joint ``<joint>.viscous``,
        ``.coulomb``, ``.armature``. Not :attr:`parameter_names` (the symbolic model
        parameters such as ``payload_mass``)."""
        return inertial_parameter_names(self.robot)

    def inertial_parameters(self, p: Any = None) -> np.ndarray:
        """(13·n,) π of this model, so that ``regressor(q, qd, qdd) @ π`` is
        ``inverse_dynamics(q, qd, qdd, p)``: kg, kg·m, kg·m², N·m·s/rad, N·m, kg·m² (see
        :mod:`models.regressor`). A ``payload_mass`` model parameter (``p``, default its
        default) is folded into the last link's parameters."""
        payload = 0.0
        if self.n_p:
            vec = self.parameter_vector(p)
            if "payload_mass" in self.parameter_names:
                payload = float(vec[self.parameter_names.index("payload_mass")])
        elif p is not None:
            raise InputError(
                "inertial_parameters: this model has no symbolic parameters, but p was given",
                field="inertial_parameters: p",
                value=p,
                rule="must be None (this model has no symbolic parameters)",
            )
        return inertial_parameters(self.robot, payload_mass=payload)

    def energy(self, q: ArrayLike, qd: ArrayLike, p: Any = None) -> float | np.ndarray:
        """Total mechanical energy K + P [J]."""
        return self.kinetic_energy(q, qd, p=p) + self.potential_energy(q, p=p)
