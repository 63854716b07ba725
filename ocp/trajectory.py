"""The one time-series type of the toolkit: :class:`Trajectory`.

OCP solutions, ruckig references, simulations and torque tables are all Trajectories.
Arrays are (N, n): N samples, n joints. Time is in seconds; q in rad (revolute) or m
(prismatic), q̇ in rad/s or m/s, q̈ in rad/s² or m/s², τ in N·m or N.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import os
import weakref
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from models.errors import InputError
from models.units import JOINT_UNITS, joint_units_of_types
from models.validation import first_nonfinite, positive
from ocp.files import _json_default, atomic_write_bytes, atomic_write_text

if TYPE_CHECKING:
    from models.description import Robot

FIELDS = ("q", "qd", "qdd", "tau")
INTERPOLATIONS = ("linear", "hermite", "zoh")


def _frozen(value) -> bool:
    """True for a float64 ndarray that no one can write through: read-only, and so is every
    array it is a view of. A Trajectory shares such arrays instead of copying them (its
    own arrays, or a producer's that were made read-only for it)."""
    if not isinstance(value, np.ndarray) or value.dtype != np.float64 or value.flags.writeable:
        return False
    base = value.base
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return False
        base = base.base
    return base is None  # a view of another buffer (bytes, mmap) is copied


def freeze(a: np.ndarray) -> np.ndarray:
    """Make ``a`` and every array it is a view of read-only (see :func:`_frozen`: a
    Trajectory then shares it instead of copying it); returns ``a``."""
    chain = []
    while isinstance(a, np.ndarray):
        chain.append(a)
        a = a.base
    for x in reversed(chain):
        x.setflags(write=False)
    return chain[0]


# Frozen arrays (see _frozen) already found finite: a Trajectory that shares another's
# arrays does not scan them again. Keyed by id, holding the array weakly.
_CHECKED: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def _check_finite(field: str, a: np.ndarray, names=None) -> None:
    """first_nonfinite of ``a`` (N, ...) as (N, -1), skipped for a frozen array that passed
    before (and is still frozen: an array made writable again is scanned again)."""
    if _CHECKED.get(id(a)) is a and _frozen(a):
        return
    first_nonfinite(field, a.reshape(a.shape[0], -1), names)
    if _frozen(a):
        _CHECKED[id(a)] = a


def certify_finite(*arrays: np.ndarray) -> None:
    """Record that ``arrays`` are known to be finite (their producer proved it, e.g. the
    compiled batch loops scan their outputs), so that a Trajectory holding them does not
    scan them again. Only frozen arrays (read-only, and every array they view) are
    recorded; others are scanned as usual."""
    for a in arrays:
        if _frozen(a):
            _CHECKED[id(a)] = a


def _float_array(value) -> np.ndarray:
    return value if _frozen(value) else np.array(value, dtype=float)


def _as_series(name: str, value, N: int, n: int | None) -> np.ndarray | None:
    if value is None:
        return None
    try:
        a = _float_array(value)
    except (TypeError, ValueError):
        raise InputError.not_numeric(f"Trajectory: {name}", value, show=False) from None
    if a.ndim == 1 and n in (None, 1) and a.shape[0] == N:
        a = a.reshape(N, 1)
    if a.ndim != 2 or a.shape[0] != N or (n is not None and a.shape[1] != n):
        want = f"({N}, {n if n is not None else 'n'})"
        raise InputError.bad_shape(
            f"Trajectory: {name}", a.shape, want, a.shape, rule=f"shape {want}"
        )
    a.setflags(write=False)
    return a


def _joint_labels(joint_names, joint_units, n: int) -> tuple[list, list]:
    """Checked joint names and units of an n-joint Trajectory (defaults joint0.., rad)."""
    names = list(joint_names) if joint_names is not None else [f"joint{i}" for i in range(n)]
    if len(names) != n:
        raise InputError(
            f"Trajectory: joint_names must have {n} entries, got {len(names)}",
            field="Trajectory: joint_names",
            value=names,
            rule=f"{n} entries",
        )
    if len(set(map(str, names))) != n:
        dup = next(x for x in names if list(map(str, names)).count(str(x)) > 1)
        raise InputError(
            f"Trajectory: joint_names must be unique, '{dup}' appears twice",
            field="Trajectory: joint_names",
            value=dup,
            rule="unique",
        )
    units = list(joint_units) if joint_units is not None else ["rad"] * n
    if len(units) != n or any(u not in JOINT_UNITS for u in units):
        raise InputError(
            f"Trajectory: joint_units must be {n} entries of 'rad' or 'm', got {units}",
            field="Trajectory: joint_units",
            value=units,
            rule=f"{n} entries of 'rad' or 'm'",
        )
    return names, units


def _extra_series(extra: dict | None, N: int) -> dict[str, np.ndarray]:
    """The checked, read-only (N, ...) ``extra`` series of a Trajectory."""
    out = {}
    for k, v in (extra or {}).items():
        try:
            a = _float_array(v)
        except (TypeError, ValueError):
            raise InputError.not_numeric(f"Trajectory: extra '{k}'", v, show=False) from None
        if a.shape[:1] != (N,):
            raise InputError(
                f"Trajectory: extra '{k}' must have {N} samples, got shape {a.shape}",
                field=f"Trajectory: extra '{k}'",
                value=a.shape,
                rule=f"{N} samples",
            )
        a.setflags(write=False)
        _check_finite(f"Trajectory: extra '{k}'", a)
        out[k] = a
    return out


def _strictly_increasing(what: str, name: str, t: np.ndarray, fmt: str) -> None:
    """Raise an InputError naming the first pair of times that does not increase."""
    if t.size > 1 and not np.all(np.diff(t) > 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(
            f"{what}: {name} must be strictly increasing ({name}[{i}]={t[i]:{fmt}}, "
            f"{name}[{i + 1}]={t[i + 1]:{fmt}})",
            field=f"{what}: {name}",
            value=i,
            rule="strictly increasing",
        )


class Trajectory:
    """Samples of a joint-space motion.

    Parameters
    ----------
    t : (N,) strictly increasing times [s].
    q, qd, qdd, tau : (N, n) arrays or None where unknown.
    joint_names : n names (default ``joint0..``).
    joint_units : n position units, ``"rad"`` or ``"m"`` (default all ``"rad"``).
    interpolation : how :meth:`sample` fills in between samples: ``"hermite"`` (cubic
        Hermite of q from q and q̇, and of q̇ from q̇ and q̈), ``"linear"``, ``"zoh"``
        (zero-order hold), or a callable ``f(t_new) -> dict`` of arrays supplied by the
        producer (e.g. collocation polynomials, ruckig profiles).
    extra : further (N, ...) series, e.g. ``jerk`` or torque terms.
    meta : free-form JSON-serialisable metadata (model name, source, ...).

    Units are SI: t [s]; q [rad or m], q̇ [rad/s or m/s], q̈ [rad/s² or m/s²] per
    ``joint_units``; tau [N·m or N]. Arrays are stored read-only.

    Raises
    ------
    models.errors.InputError
        (a ValueError) for a bad shape, non-finite value, non-increasing t, unknown
        interpolation or bad names/units, naming the field.
    """

    def __init__(
        self,
        t: ArrayLike,
        q: ArrayLike | None = None,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        tau: ArrayLike | None = None,
        *,
        joint_names: Sequence[str] | None = None,
        joint_units: Sequence[str] | None = None,
        interpolation: str | Callable = "hermite",
        extra: dict[str, Any] | None = None,
        meta: dict[str, Any] | None = None,
    ):
        try:
            t = _float_array(t).reshape(-1)
        except (TypeError, ValueError):
            raise InputError.not_numeric("Trajectory: t", t, show=False) from None
        if t.size == 0:
            raise InputError(
                "Trajectory: t must not be empty", field="Trajectory: t", value=t, rule="not empty"
            )
        if not np.all(np.isfinite(t)):
            raise InputError.of("Trajectory", "t", "t contains NaN or inf", None, "finite")
        _strictly_increasing("Trajectory", "t", t, "")
        t.setflags(write=False)
        N = t.size
        n = None
        arrays = {}
        for name, value in zip(FIELDS, (q, qd, qdd, tau)):
            arrays[name] = _as_series(name, value, N, n)
            if arrays[name] is not None:
                n = arrays[name].shape[1]
        if n is None:
            raise InputError(
                "Trajectory: at least one of q, qd, qdd, tau must be given",
                field="Trajectory: q, qd, qdd, tau",
                value=None,
                rule="at least one given",
            )
        self.t = t
        self.q, self.qd, self.qdd, self.tau = (arrays[k] for k in FIELDS)
        names, units = _joint_labels(joint_names, joint_units, n)
        self.joint_names = [str(s) for s in names]
        self.joint_units = units
        for k in FIELDS:  # after the names, so that the error can name the joint
            if arrays[k] is not None:
                _check_finite(f"Trajectory: {k}", arrays[k], self.joint_names)
        if not (callable(interpolation) or interpolation in INTERPOLATIONS):
            raise InputError(
                f"Trajectory: interpolation must be one of {INTERPOLATIONS} or a callable, got {interpolation!r}",
                field="Trajectory: interpolation",
                value=interpolation,
                rule=f"one of {INTERPOLATIONS} or a callable",
            )
        self.interpolation = interpolation
        if extra is not None and not isinstance(extra, dict):
            raise InputError.wrong_type(
                "Trajectory: extra",
                extra,
                "a dict of (N, ...) series",
                rule="a dict of (N, ...) series",
            )
        self.extra = _extra_series(extra, N)
        self.meta = dict(meta or {})

    # ------------------------------------------------------------------ basics
    @property
    def n_dof(self) -> int:
        for a in (self.q, self.qd, self.qdd, self.tau):
            if a is not None:
                return a.shape[1]
        raise AssertionError

    @property
    def n_samples(self) -> int:
        return self.t.size

    def __len__(self) -> int:
        return self.t.size

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __repr__(self) -> str:
        have = [k for k in FIELDS if getattr(self, k) is not None]
        src = self.meta.get("source", "")
        return (
            f"Trajectory(N={self.n_samples}, n_dof={self.n_dof}, t=[{self.t[0]:g}, {self.t[-1]:g}] s, "
            f"fields={have}{', source=' + repr(src) if src else ''})"
        )

    def _like(self, t, arrays: dict, extra: dict, interpolation=None) -> Trajectory:
        return Trajectory(
            t,
            *(arrays.get(k) for k in FIELDS),
            joint_names=self.joint_names,
            joint_units=self.joint_units,
            interpolation=self.interpolation if interpolation is None else interpolation,
            extra=extra,
            meta=self.meta,
        )

    def replace(self, **changes: Any) -> Trajectory:
        """Copy with some of t, q, qd, qdd, tau, extra, meta, interpolation replaced."""
        args = {k: getattr(self, k) for k in ("t", *FIELDS)}
        kw = dict(
            joint_names=self.joint_names,
            joint_units=self.joint_units,
            interpolation=self.interpolation,
            extra=self.extra,
            meta=self.meta,
        )
        for k, v in changes.items():
            if k in args:
                args[k] = v
            elif k in kw:
                kw[k] = v
            else:
                raise InputError.at(
                    "Trajectory.replace", f"unknown field '{k}'", k, "a Trajectory field"
                )
        return Trajectory(args["t"], *(args[k] for k in FIELDS), **kw)

    def __getitem__(self, index) -> Trajectory:
        """Slice by sample index (``traj[10:20]``, ``traj[::10]``, ``traj[k]``: one sample);
        returns a Trajectory."""
        if isinstance(index, (int, np.integer)):
            N = self.t.size
            if not -N <= index < N:
                raise IndexError(f"Trajectory index {index} is out of range for {N} samples")
            k = int(index) % N
            index = slice(k, k + 1)
        t = self.t[index]
        arrays = {
            k: (getattr(self, k)[index] if getattr(self, k) is not None else None) for k in FIELDS
        }
        extra = {k: v[index] for k, v in self.extra.items()}
        return self._like(t, arrays, extra)

    def between(self, t0: float, t1: float) -> Trajectory:
        """Samples with t0 <= t <= t1 [s]."""
        m = (self.t >= t0) & (self.t <= t1)
        if not m.any():
            raise InputError(
                f"Trajectory.between: no samples in [{t0:g}, {t1:g}] s (the trajectory spans "
                f"[{self.t[0]:g}, {self.t[-1]:g}] s)",
                field="Trajectory.between: t0, t1",
                value=(t0, t1),
                rule="contains samples",
            )
        return self[np.flatnonzero(m)]

    # ------------------------------------------------------------------ sampling
    def sample(self, t_new: ArrayLike, *, hold: bool = False) -> Trajectory:
        """Values at times ``t_new`` (M,) [s] using the declared interpolation.

        Times must be strictly increasing and lie in [t[0], t[-1]] (to 1e-9 s). With
        ``hold=True`` times after the end are allowed: there the motion has ended and its
        final position is held at rest (q = q[-1], q̇ = q̈ = 0), as a controller's set-point
        after a reference; the result then has q, q̇ and q̈ only.

        Examples
        --------
        >>> ref = ocp.reference([0.0], [1.0], v_max=1, a_max=2, j_max=10)
        >>> ref.sample(uniform_times(5.0, 100.0), hold=True).q[-1]  # 1.0, at rest
        """
        t_new = self._times(t_new)
        if hold:
            return self._held(t_new)
        tol = 1e-9 * max(1.0, abs(self.t[-1]))
        if t_new.min() < self.t[0] - tol or t_new.max() > self.t[-1] + tol:
            raise InputError(
                f"Trajectory.sample: t_new spans [{t_new.min():g}, {t_new.max():g}] s, outside "
                f"the trajectory's [{self.t[0]:g}, {self.t[-1]:g}] s",
                field="Trajectory.sample: t_new",
                value=(float(t_new.min()), float(t_new.max())),
                rule="within the trajectory's time span",
            )
        t_new = np.clip(t_new, self.t[0], self.t[-1])
        if callable(self.interpolation):
            vals = dict(self.interpolation(t_new))
            arrays = {k: vals.get(k) for k in FIELDS}
            extra = {k: v for k, v in vals.items() if k not in FIELDS}
            return self._like(t_new, arrays, extra)
        return self._like(t_new, *self._interp(t_new))

    def _held(self, t_new: np.ndarray) -> Trajectory:
        """:meth:`sample` with the final position held at rest after the end."""
        inside = t_new <= self.t[-1] + 1e-9 * max(1.0, abs(self.t[-1]))
        s = self.sample(t_new[inside]) if inside.any() else None
        n_hold = int((~inside).sum())
        rest = np.zeros((n_hold, self.n_dof))

        def stack(name: str) -> np.ndarray | None:
            end = np.repeat(self.q[-1:], n_hold, 0) if name == "q" else rest
            if s is None:
                return end
            part = getattr(s, name)
            return None if part is None else np.concatenate([part, end])

        return Trajectory(
            t_new,
            q=stack("q"),
            qd=stack("qd"),
            qdd=stack("qdd"),
            joint_names=self.joint_names,
            joint_units=self.joint_units,
            meta=dict(self.meta),
        )

    def _times(self, t_new: ArrayLike) -> np.ndarray:
        """``t_new`` as a checked (M,) float array: numeric, finite, strictly increasing."""
        try:
            t_new = np.asarray(t_new, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError.not_numeric(
                "Trajectory.sample: t_new", t_new, note=" times [s]"
            ) from None
        if t_new.size == 0 or not np.all(np.isfinite(t_new)):
            raise InputError.of(
                "Trajectory.sample",
                "t_new",
                "t_new must be non-empty and finite",
                None,
                "non-empty and finite",
            )
        _strictly_increasing("Trajectory.sample", "t_new", t_new, "g")
        return t_new

    def _interp(self, t_new: np.ndarray):
        t = self.t
        if t.size == 1:
            arrays = {
                k: (
                    np.repeat(getattr(self, k), t_new.size, 0)
                    if getattr(self, k) is not None
                    else None
                )
                for k in FIELDS
            }
            return arrays, {k: np.repeat(v, t_new.size, 0) for k, v in self.extra.items()}
        i = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 2)
        h = t[i + 1] - t[i]
        s = ((t_new - t[i]) / h)[:, None]
        mode = self.interpolation

        def lin(a):
            if mode == "zoh":
                j = np.where(t_new >= t[-1], t.size - 1, i)
                return a[j]
            sh = s.reshape((-1,) + (1,) * (a.ndim - 1))
            return a[i] * (1 - sh) + a[i + 1] * sh

        def herm(y, dy):
            h00 = 2 * s**3 - 3 * s**2 + 1
            h10 = s**3 - 2 * s**2 + s
            h01 = -2 * s**3 + 3 * s**2
            h11 = s**3 - s**2
            hh = h[:, None]
            return h00 * y[i] + h10 * hh * dy[i] + h01 * y[i + 1] + h11 * hh * dy[i + 1]

        def herm_d(y, dy):
            d00 = (6 * s**2 - 6 * s) / h[:, None]
            d10 = 3 * s**2 - 4 * s + 1
            d01 = (-6 * s**2 + 6 * s) / h[:, None]
            d11 = 3 * s**2 - 2 * s
            return d00 * y[i] + d10 * dy[i] + d01 * y[i + 1] + d11 * dy[i + 1]

        out = {}
        for k in FIELDS:
            a = getattr(self, k)
            out[k] = None if a is None else lin(a)
        if mode == "hermite":
            if self.q is not None and self.qd is not None:
                out["q"] = herm(self.q, self.qd)
                out["qd"] = (
                    herm(self.qd, self.qdd) if self.qdd is not None else herm_d(self.q, self.qd)
                )
        extra = {k: lin(v) for k, v in self.extra.items()}
        return out, extra

    def resample(self, rate: float) -> Trajectory:
        """Uniform samples at ``rate`` [Hz] from t[0] to t[-1] (the end point included);
        InputError when they would be more than :data:`MAX_SAMPLES`."""
        rate = positive("Trajectory.resample: rate", rate)
        check_sample_count("Trajectory.resample: rate", rate, self.duration)
        t_new = uniform_times(self.duration, rate, start=float(self.t[0]))
        return self.sample(np.minimum(t_new, self.t[-1]))  # t0 + duration may round past

    # ------------------------------------------------------------------ I/O
    def save(self, path: str | os.PathLike) -> Path:
        """Lossless ``.npz`` (written atomically). An interpolant that can save itself
        (``to_saved()``, as a solution's collocation polynomial can) is stored with the
        samples, so the loaded copy samples exactly as this one; another callable is not,
        and the loaded copy uses Hermite interpolation when q and q̇ exist, else linear."""
        import io

        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        interp = (
            self.interpolation
            if isinstance(self.interpolation, str)
            else ("hermite" if self.q is not None and self.qd is not None else "linear")
        )
        header = {
            "joint_names": self.joint_names,
            "joint_units": self.joint_units,
            "interpolation": interp,
            "meta": self.meta,
            "extra": list(self.extra),
        }
        arrays = {"t": self.t}
        for k in FIELDS:
            if getattr(self, k) is not None:
                arrays[k] = getattr(self, k)
        for k, v in self.extra.items():
            arrays[f"extra__{k}"] = v
        to_saved = getattr(self.interpolation, "to_saved", None)
        if callable(to_saved):
            provider, saved, saved_meta = to_saved()
            header["interpolant"] = {
                "provider": provider,
                "meta": saved_meta,
                "arrays": sorted(saved),
            }
            arrays.update({f"interp__{k}": np.asarray(v) for k, v in saved.items()})
        buf = io.BytesIO()
        np.savez(buf, __header__=np.array(json.dumps(header, default=_json_default)), **arrays)
        atomic_write_bytes(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """The Trajectory saved at ``path`` by :meth:`save`. A file that is not one, or
        whose header is damaged, raises InputError naming the file and the key."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"Trajectory.load: no such file '{path}'")
        try:
            with np.load(path, allow_pickle=False) as z:
                if "__header__" not in z or "t" not in z:
                    raise KeyError("__header__")
                header = json.loads(str(z["__header__"]))
                header = _checked_header(path, header)
                arrays = {k: (z[k] if k in z else None) for k in FIELDS}
                extra = {}
                for k in header["extra"]:
                    if f"extra__{k}" not in z:
                        raise _bad_header(
                            path,
                            f"extra__{k}",
                            None,
                            "must be in the file (listed in extra)",
                            got="nothing",
                        )
                    extra[k] = z[f"extra__{k}"]
                t = z["t"]
                interpolation = _saved_interpolant(path, header, z)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
            if isinstance(e, InputError):
                raise
            raise InputError.of(
                "Trajectory.load",
                "path",
                f"'{path}' is not a saved Trajectory (.npz from Trajectory.save)",
                str(path),
                "a .npz from Trajectory.save",
            ) from None
        try:
            return cls(
                t,
                *(arrays[k] for k in FIELDS),
                joint_names=header["joint_names"],
                joint_units=header["joint_units"],
                interpolation=interpolation,
                extra=extra,
                meta=header["meta"],
            )
        except InputError as e:  # the stored values break a Trajectory rule: name the file
            raise InputError(
                f"Trajectory.load: '{path}': {e}",
                field=f"Trajectory.load: '{path}': {e.field}",
                value=e.value,
                rule=e.rule,
            ) from None

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Column names (with units) and the (N, k) table used by :meth:`to_csv`."""
        names = ["t [s]"]
        cols = [self.t[:, None]]
        for k in FIELDS:
            a = getattr(self, k)
            if a is None:
                continue
            names += [
                f"{k}[{j}] [{JOINT_UNITS[u][k]}]"
                for j, u in zip(self.joint_names, self.joint_units)
            ]
            cols.append(a)
        meta_units = self.meta.get("units") if isinstance(self.meta.get("units"), dict) else {}
        for k, v in self.extra.items():
            v2 = v.reshape(v.shape[0], -1)
            if v.ndim == 2 and v.shape[1] == self.n_dof:
                # per joint: tau_gravity of a prismatic joint is in N, of a revolute one N*m
                kind = k.split("_")[0]
                for j, u in zip(self.joint_names, self.joint_units):
                    unit = JOINT_UNITS[u].get(kind, meta_units.get(k, ""))
                    names.append(f"{k}[{j}]" + (f" [{unit}]" if unit else ""))
            else:
                names += [f"{k}[{c}]" for c in range(v2.shape[1])]
            cols.append(v2)
        return names, np.hstack(cols)

    def to_csv(self, path: str | os.PathLike, *, comment_meta: bool = True) -> Path:
        """CSV with a header row of names and units; metadata as leading ``#`` lines."""
        import io

        names, table = self.columns()
        buf = io.StringIO()
        if comment_meta and self.meta:
            buf.write("# " + json.dumps(self.meta, default=_json_default) + "\n")
        buf.write(",".join(names) + "\n")
        np.savetxt(buf, table, delimiter=",", fmt="%.17g")
        path = Path(path)
        atomic_write_text(path, buf.getvalue())
        return path


def _bad_header(path: Path, key: str, value: Any, rule: str, **got: Any) -> InputError:
    """The InputError of a saved Trajectory's header entry ``key`` that breaks ``rule``."""
    return InputError.broken(f"Trajectory.load: '{path}': key '{key}'", value, rule, **got)


def _saved_interpolant(path: Path, header: dict, z) -> Any:
    """The interpolant a saved header names (an ``ocp`` class with ``from_saved``, e.g. a
    solution's collocation polynomial, rebuilt from its arrays), else the header's
    interpolation name. Only classes of this package are looked up."""
    spec = header.get("interpolant")
    if spec is None:
        return header["interpolation"]
    provider = spec.get("provider") if isinstance(spec, dict) else None
    module, _, name = provider.partition(":") if isinstance(provider, str) else ("", "", "")
    if not (module == "ocp" or module.startswith("ocp.")) or not name:
        raise _bad_header(path, "interpolant", spec, "must name an ocp class (module:class)")
    import importlib

    try:
        cls = getattr(importlib.import_module(module), name)
        arrays = {k: z[f"interp__{k}"] for k in spec.get("arrays", [])}
        return cls.from_saved(arrays, spec.get("meta") or {})
    except (ImportError, AttributeError, KeyError, TypeError, ValueError) as e:
        raise _bad_header(
            path, "interpolant", provider, f"must be restorable ({type(e).__name__}: {e})"
        ) from None


def _checked_header(path: Path, header: Any) -> dict:
    """The header of a saved Trajectory, its keys and their types checked (values are
    checked by the Trajectory itself); ``meta`` and ``extra`` default to empty."""
    if not isinstance(header, dict):
        raise _bad_header(path, "__header__", header, "must be a JSON object")
    out = {"meta": {}, "extra": [], **header}
    for key in ("joint_names", "joint_units", "interpolation"):
        if key not in out:
            field = f"Trajectory.load: '{path}': key '{key}'"
            raise InputError(
                f"{field} is missing from the header", field=field, value=None, rule="required"
            )
    for key in ("joint_names", "joint_units", "extra"):
        v = out[key]
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise _bad_header(path, key, v, "must be a list of strings")
    if not isinstance(out["interpolation"], str):
        raise _bad_header(path, "interpolation", out["interpolation"], "must be a string")
    if not isinstance(out["meta"], dict):
        raise _bad_header(path, "meta", out["meta"], "must be a JSON object")
    return out


#: Two grid times closer than this [s] are one (the end of a uniform grid is not repeated).
GRID_TOLERANCE = 1e-9

#: The most samples of one trajectory or table (rate × duration): the spec's bound
#: (``ocp.experiments.schema``) and the Python API's (``ocp.feedforward(rate=...)``,
#: ``Trajectory.resample(rate)``, ``ocp.simulate(t=...)``).
MAX_SAMPLES = 1_000_000


def check_sample_count(field: str, rate: float, duration: float) -> int:
    """The number of samples :func:`uniform_times` gives at ``rate`` [Hz] over ``duration``
    [s] (the end not counted twice); InputError about ``field`` (the rate) when it exceeds
    :data:`MAX_SAMPLES`, before any are made."""
    n = int(np.floor(duration * rate + GRID_TOLERANCE)) + 1
    if n > MAX_SAMPLES:
        raise InputError(
            f"{field} {rate:g} Hz over {duration:g} s gives {n} samples; at most "
            f"{MAX_SAMPLES} (lower the rate or shorten the motion)",
            field=field,
            value=rate,
            rule=f"at most {MAX_SAMPLES} samples (rate × duration)",
        )
    return n


def uniform_times(duration: float, rate: float, *, start: float = 0.0) -> np.ndarray:
    """The one uniform grid rule: t_k = start + k/rate while t_k < start + duration (to
    :data:`GRID_TOLERANCE`), then the end itself, so the last sample is the final state.

    Parameters
    ----------
    duration : span [s], >= 0.
    rate : samples per second [Hz], > 0.
    start : first time [s].

    Returns
    -------
    (K,) float array [s], K = floor(duration · rate) + 1, plus 1 when the end is off-grid.

    Examples
    --------
    >>> uniform_times(0.0025, 1000.0)
    array([0.    , 0.001 , 0.002 , 0.0025])
    """
    K = int(np.floor(duration * rate + GRID_TOLERANCE))
    t = start + np.arange(K + 1) / rate
    if start + duration - t[-1] > GRID_TOLERANCE:
        t = np.append(t, start + duration)
    return t


#: What made a trajectory: ``meta["source"]``, one spelling each (see :func:`provenance`).
SOURCES = {
    "ocp": "a collocation solution (ocp.solve)",
    "ruckig": "a jerk-limited reference (ocp.reference, ocp.reference_through)",
    "feedforward": "a feedforward torque table (ocp.feedforward)",
    "simulate": "a simulation (ocp.simulate)",
    "retime": "a time-optimal retiming along a path (ocp.retime)",
    "excitation": "an identification excitation (ocp.excitation)",
}


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    """Version of the installed ``robot-ocp`` distribution ("unknown" if not installed)."""
    try:
        return importlib.metadata.version("robot-ocp")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - always installed
        return "unknown"


_DIGESTS: dict[int, tuple[Any, str]] = {}


def model_digest(robot: Robot) -> str:
    """``robot.digest()``, remembered per (immutable) Robot object."""
    hit = _DIGESTS.get(id(robot))
    if hit is not None and hit[0]() is robot:
        return hit[1]
    digest = robot.digest()
    if len(_DIGESTS) > 64:
        _DIGESTS.clear()
    try:
        _DIGESTS[id(robot)] = (weakref.ref(robot), digest)
    except TypeError:  # pragma: no cover - not weak-referenceable
        pass
    return digest


def provenance(source: str, robot: Robot | None = None, **details: Any) -> dict:
    """The meta a producer stamps on a new trajectory: ``source`` (a key of
    :data:`SOURCES`), the model's ``model`` name and ``model_digest`` when ``robot`` is
    given, the ``package_version``, then ``details``.

    Examples
    --------
    >>> provenance("simulate", robot, method="rk4")["source"]
    'simulate'
    """
    if source not in SOURCES:
        raise InputError.not_one_of("provenance: source", source, list(SOURCES))
    meta: dict[str, Any] = {"source": source}
    if robot is not None:
        meta["model"] = robot.name
        meta["model_digest"] = model_digest(robot)
    meta["package_version"] = package_version()
    meta.update(details)
    return meta


def joint_units_of(robot: Robot) -> list[str]:
    """Position units ('rad' or 'm') of a models.Robot's joints."""
    return joint_units_of_types([j.type for j in robot.joints])
