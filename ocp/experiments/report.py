"""What a run reports: summary.csv, manifest.json, the sweep plot and the run result."""

from __future__ import annotations

import csv
import io
import json
import platform
import sys
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from models.units import PARAMETER_UNITS, display_unit, joint_unit
from ocp.experiments.adapter import build_robot, joint_types
from ocp.experiments.schema import get_dotted
from ocp.experiments.store import STATUS_OK, RunError, _case_summary, _read_json, _write_error
from ocp.experiments.validation import Spec
from ocp.files import atomic_write_text, strict_json


def _versions() -> dict:
    from importlib import metadata

    out = {}
    for pkg in ("robot-ocp", "casadi", "numpy", "ruckig", "matplotlib", "sympy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


@dataclass
class ExperimentResult:
    """What :func:`run_experiment` did: rows (one per case), counts and the output folder."""

    out_dir: Path
    rows: list
    n_ok: int
    n_failed: int
    n_skipped: int

    @property
    def success(self) -> bool:
        return self.n_failed == 0


def _finish(
    out: Path,
    spec: Spec,
    all_cases: list,
    started: str,
    n_skipped: int,
    workers,
    scheduler,
    interrupted,
) -> ExperimentResult:
    cases_dir = out / "cases"
    rows = []
    for c in all_cases:
        row = _case_summary(cases_dir / c.case_id)
        if row is not None:
            # Label the case by this spec's sweep: another spec sharing the folder may
            # have recorded the same case under its own parameters.
            row["parameters"] = c.overrides
            rows.append(row)
    errors: list[RunError] = []  # a full disk: write what can be written, raise the first

    def attempt(path: Path, write) -> None:
        try:
            write()
        except OSError as e:
            errors.append(_write_error(e, path))

    attempt(out / "summary.csv", lambda: _write_summary_csv(out / "summary.csv", rows, spec))
    n_ok = sum(r.get("status") == STATUS_OK for r in rows)
    n_failed = len(rows) - n_ok
    sweep_keys = _sweep_keys(spec)
    if sweep_keys and "sweep" in spec.data.get("outputs", {}).get("plots", []) and len(rows) > 1:
        attempt(out / "sweep.png", lambda: _sweep_plot(out, rows, sweep_keys, spec))
    else:  # an earlier run's plot would now mislead
        attempt(out / "sweep.png", lambda: (out / "sweep.png").unlink(missing_ok=True))
    first_started = (_read_json(out / "manifest.json") or {}).get("first_started", started)
    manifest = {
        "spec": spec.data,
        "source": spec.source,
        "versions": _versions(),
        "python": sys.version,
        "platform": platform.platform(),
        "first_started": first_started,
        "started": started,
        "finished": datetime.now(timezone.utc).isoformat(),
        "interrupted": interrupted,
        "n_cases": len(all_cases),
        "n_ok": n_ok,
        "n_failed": n_failed,
        "n_skipped": n_skipped,
        "workers": workers if not scheduler else None,
        "scheduler": scheduler,
    }
    text = strict_json(manifest)
    attempt(out / "manifest.json", lambda: atomic_write_text(out / "manifest.json", text))
    if errors:
        raise errors[0]
    return ExperimentResult(out, rows, n_ok, n_failed, n_skipped)


def _sweep_keys(spec: Spec) -> list[str]:
    sweep = spec.data.get("sweep") or {}
    if "grid" in sweep:
        return list(sweep["grid"])
    keys: list[str] = []
    for c in sweep.get("cases", []):
        keys += [k for k in c if k not in keys]
    return keys


def _scalar(v):
    return v if isinstance(v, (int, float, str)) or v is None else json.dumps(v)


def _write_summary_csv(path: Path, rows: list, spec: Spec) -> None:
    """One row per case: the swept values, the status, the cost and its unit, the
    iterations (of the final round, and over all rounds), the refinement rounds and final
    intervals, the dynamics residual and the peak effort and velocity ratios (peak / limit,
    on the dense samples) of a solve, the timings [s] and the message."""
    keys = _sweep_keys(spec)
    cols = [
        "case_id",
        *keys,
        "status",
        "cost",
        "cost_unit",
        "iterations",
        "total_iterations",
        "refinements",
        "intervals",
        "residual",
        "peak_effort_ratio",
        "peak_velocity_ratio",
        "T",
        "build_time",
        "solve_time",
        "wall_time",
        "elapsed",
        "rebuilt",
        "worker_pid",
        "message",
    ]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in rows:
        params = r.get("parameters", {})
        w.writerow(
            [
                _scalar(params.get(c, get_dotted(r.get("spec", {}), c)))
                if c in keys
                else _scalar(r.get(c))
                for c in cols
            ]
        )
    atomic_write_text(path, buf.getvalue())


def _unit(quantity: str) -> str:
    """A revolute joint's unit of ``quantity`` as figures show it (from models.units)."""
    return display_unit(joint_unit(quantity, "rad"))


def _cost_labels() -> dict:
    tau, qdd, jerk = _unit("tau"), _unit("qdd"), _unit("jerk")
    power, T = _unit("power"), PARAMETER_UNITS["T"]
    return {
        "torque": f"cost ∫ τᵀτ dt [({tau})²·{T}]",
        "time": f"cost: final time T [{T}]",
        "acceleration": f"cost ∫ q̈ᵀq̈ dt [({qdd})²·{T}]",
        "jerk": f"cost ∫ |d q̈/dt|² dt [({jerk})²·{T}]",
        "power": f"cost ∫ (τᵀq̇)² dt [{power}²·{T}]",
        "abs_power": "cost ∫ Σ|τᵢq̇ᵢ| dt [J]",
        "electrical_energy": "cost ∫ Σ P_el,i dt [J] (i²R + τ_m ω_m, regenerative)",
    }


def _cost_label(task: dict) -> str:
    """What the ``cost`` column means for a task section (a spec's or a case's), with units."""
    kind = task["kind"]
    objective = task.get(kind, {}).get("objective", "torque")
    if kind != "solve":  # feedforward and simulate cases report ∫ τᵀτ dt
        return f"cost ∫ τᵀτ dt [({_unit('tau')})²·{PARAMETER_UNITS['T']}]"
    if isinstance(objective, str):  # one term of weight 1: W = I
        return _cost_labels().get(objective, f"cost ({objective})")
    terms = ", ".join(
        f"{w:g}·{k}" if isinstance(w, (int, float)) else k for k, w in objective.items()
    )
    return f"cost (weighted sum: {terms})"


def _sweep_plot(out: Path, rows: list, keys: list[str], spec: Spec) -> None:
    """Draw ``sweep.png``: the cost against the swept keys."""
    from ocp import plotting
    from ocp.trajectory import joint_units_of

    flat = []
    for r in rows:
        case_spec = r.get("spec") or {}
        d = {k: r.get("parameters", {}).get(k, get_dotted(case_spec, k)) for k in keys}
        d.update(
            status=r.get("status"),
            cost=r.get("cost"),
            value_label=_cost_label(case_spec.get("task") or spec.data["task"]),
        )
        flat.append(d)
    model = (rows[0].get("spec") or {}).get("model")
    try:
        units = joint_units_of(build_robot(model))
    except Exception:  # a model that no longer builds (an error case): units unknown
        units = None
    plotting.plot_sweep(
        flat,
        keys,
        out / "sweep.png",
        value_label=_cost_label(spec.data["task"]),
        joint_units=units,
        spec=rows[0].get("spec"),
        joint_types=joint_types(model),
        model=spec.data.get("name") if model is None else _model_name(model),
    )


def _model_name(model: dict) -> str:
    """The model's name for a title: the built-in's, or the URDF file's stem."""
    if "builtin" in model:
        return str(model["builtin"])
    return Path(str(model.get("urdf", "model"))).stem
