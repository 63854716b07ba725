"""Running one case: solve, feedforward or simulate, its files and its figures.

Worker processes keep the NLPs they built (a module-level cache), so a sweep builds each
NLP once per worker and re-solves it with new parameters.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import traceback
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ocp.experiments.adapter import _free, _held, _model_key, _p_of, build_dynamics
from ocp.experiments.store import (
    STATUS_OK,
    CaseOutcome,
    CaseTask,
    _canonical,
    _json_safe,
    _new_summary,
    _outcome,
)

_SOLUTIONS: dict[str, Any] = {}


def _finite(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _written(write) -> dict:
    """{file name: bytes} of the files ``write(folder)`` writes into a private temporary
    folder (the exporters write files; the driver writes the case folder atomically)."""
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f".ocp-{uuid.uuid4().hex}"
    tmp.mkdir(parents=True, mode=0o700)
    try:
        write(tmp)
        return {f.name: f.read_bytes() for f in tmp.iterdir()}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _trajectory_files(traj, name: str, formats) -> dict:
    def write(folder: Path) -> None:
        if "npz" in formats:
            traj.save(folder / f"{name}.npz")
        if "csv" in formats:
            traj.to_csv(folder / f"{name}.csv")

    return _written(write)


def _plots(dyn, traj, plots, files: dict, *, subtitle=None, limits=None) -> None:
    """The case's figures (``plots`` names), named by ``subtitle`` (the case's sweep values);
    ``limits`` (the problem's own, if any) are drawn on the trajectory plot."""
    from ocp import plotting

    kw = {"subtitle": subtitle or None}
    if "trajectory" in plots:
        files["trajectory.png"] = plotting.png_bytes(
            plotting.plot_trajectory(traj, robot=dyn.robot, limits=limits, **kw)
        )
    if "arm" in plots and traj.q is not None:
        files["arm.png"] = plotting.png_bytes(plotting.plot_arm(dyn, traj, **kw))
    if "terms" in plots and any(k in traj.extra for k in plotting.TERMS):
        files["terms.png"] = plotting.png_bytes(plotting.plot_torque_terms(traj, **kw))


def _subtitle(task: CaseTask, dyn) -> str | None:
    if not task.overrides:
        return None
    from ocp import plotting
    from ocp.trajectory import joint_units_of

    return plotting.case_title(
        task.overrides, joint_units=joint_units_of(dyn.robot), spec=task.resolved
    )


def _table_files(table, formats, files: dict) -> None:
    def write(folder: Path) -> None:
        if "csv" in formats:
            table.to_csv(folder / "table.csv")
        if "npz" in formats:
            table.save(folder / "table.npz")
        if "c_header" in formats:
            table.to_c_header(folder / "table.h", "feedforward_table")

    files.update(_written(write))


def _solve_structure_key(model: dict, o: dict) -> str:
    s = {
        "model": _model_key(model),
        "free_T": isinstance(o["T"], list),
        "objective": sorted(o["objective"]) if isinstance(o["objective"], dict) else o["objective"],
        "free": {
            k: [x is None for x in o[k]] if isinstance(o[k], list) else o[k] is None
            for k in ("q0", "qT", "qd0", "qdT")
        },
        **{k: o[k] for k in ("method", "N", "degree", "formulation", "solver", "max_iter")},
        "limits": sorted(o.get("limits", {})),
    }
    return _canonical(s)


def _run_solve(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    import ocp

    methods = {
        "trapezoidal": ocp.Trapezoidal,
        "hermite_simpson": ocp.HermiteSimpson,
        "radau": ocp.Radau,
    }
    p = _p_of(dyn, model)
    T = tuple(o["T"]) if isinstance(o["T"], list) else o["T"]
    limits = {k: np.asarray(v, dtype=float) for k, v in o.get("limits", {}).items()} or None
    boundary = dict(q0=_free(o["q0"]), qT=_free(o["qT"]), qd0=_free(o["qd0"]), qdT=_free(o["qdT"]))
    key = _solve_structure_key(model, o)
    t0 = time.perf_counter()
    cached = _SOLUTIONS.get(key)
    if cached is not None:
        # Same NLP, new parameters, and the same initial guess as a fresh solve (the
        # straight line): a case's result depends on the case alone, not on which case
        # its worker solved before.
        sol = cached.resolve(T=T, p=p, limits=limits, initial_guess=None, **boundary)
        summary["rebuilt"] = False
    else:
        problem = ocp.Problem(dyn, T=T, objective=o["objective"], limits=limits, p=p, **boundary)
        method = (
            methods[o["method"]](N=o["N"], degree=o["degree"])
            if o["method"] == "radau"
            else methods[o["method"]](N=o["N"])
        )
        sol = ocp.solve(
            problem,
            method=method,
            formulation=o["formulation"],
            solver=o["solver"],
            options={"max_iter": o["max_iter"]},
        )
        summary["rebuilt"] = True
    _SOLUTIONS[key] = sol
    summary["wall_time"] = time.perf_counter() - t0
    summary.update(
        status=STATUS_OK if sol.success else "failed",
        solver_status=str(sol.status),
        message=sol.message,
        cost=_finite(sol.cost) if sol.success else None,  # a failed case has no cost
        iterations=int(sol.iterations) if sol.iterations is not None else None,
        build_time=float(sol.stats.get("build_time", 0.0)),
        solve_time=float(sol.stats.get("solve_time", 0.0)),
        T=float(sol.trajectory.duration) if sol.trajectory is not None else None,
    )
    if not sol.success:
        summary["last_iterate_cost"] = _finite(sol.cost)
    if not sol.success or sol.trajectory is None:
        return
    traj = sol.trajectory
    if o.get("verify"):
        v = sol.verify()
        summary["verify"] = {
            k: (float(x) if isinstance(x, (int, float, np.floating)) else x)
            for k, x in _as_dict(v).items()
        }
    files.update(
        _trajectory_files(traj.replace(interpolation="hermite"), "trajectory", outputs["formats"])
    )
    # At most 200 Hz and 2000 samples: enough for a figure, whatever the horizon.
    plot_rate = min(o["rate"], 200.0, 2000.0 / traj.duration) if traj.duration > 0 else 0
    plot_traj = traj.resample(plot_rate) if traj.duration > 0 else traj
    _plots(
        dyn,
        plot_traj,
        [p for p in outputs["plots"] if p != "terms"],
        files,
        subtitle=subtitle,
        limits=sol.problem.limits if o.get("limits") else None,
    )
    if o.get("feedforward"):
        table = (
            ocp.feedforward(dyn, traj.resample(o["rate"]), p=p)
            if p is not None
            else ocp.feedforward(dyn, traj.resample(o["rate"]))
        )
        _table_files(table, outputs["formats"], files)
        if "terms" in outputs["plots"]:
            _plots(dyn, table.trajectory, ["terms"], files, subtitle=subtitle)
        summary["feedforward"] = _verdict(table)


def _as_dict(v) -> dict:
    if isinstance(v, dict):
        return v
    if hasattr(v, "__dict__"):
        return {k: x for k, x in vars(v).items() if not k.startswith("_")}
    return {"result": v}


def _verdict(table) -> dict:
    check = table.check()
    ok = bool(getattr(check, "ok", check.get("ok") if isinstance(check, dict) else False))
    return {"ok": ok, "check": _json_safe(_as_dict(check))}


def _run_feedforward(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    import ocp

    p = _p_of(dyn, model)
    kw = dict(v_max=o["v_max"], a_max=o["a_max"], j_max=o["j_max"], dyn=dyn)
    t0 = time.perf_counter()
    if "waypoints" in o:
        ref = ocp.reference_through(np.asarray(o["waypoints"], dtype=float), **kw)
    else:
        ref = ocp.reference(
            np.asarray(o["q0"], dtype=float), np.asarray(o["qT"], dtype=float), **kw
        )
    ref = ref.resample(o["rate"])
    table = ocp.feedforward(dyn, ref, p=p) if p is not None else ocp.feedforward(dyn, ref)
    status, message = STATUS_OK, "feasible"
    if o.get("fit_to_limits"):
        fit = table.fit_to_limits()
        if getattr(fit, "success", True) is False:
            status, message = "failed", fit.message
        else:
            ref, table = fit.reference, fit.table
            summary["stretch"] = float(fit.k)
    verdict = _verdict(table)
    if status == STATUS_OK and not verdict["ok"]:
        status, message = (
            "failed",
            "feedforward table exceeds limits: " + json.dumps(verdict["check"])[:500],
        )
    tt = table.trajectory
    if "track" in o:
        summary["tracking"] = _track(dyn, model, o["track"], tt)
    summary.update(
        status=status,
        message=message,
        cost=float(np.trapezoid(np.sum(tt.tau**2, axis=1), tt.t)),
        T=tt.duration,
        wall_time=time.perf_counter() - t0,
        feedforward=verdict,
    )
    _table_files(table, outputs["formats"], files)
    _plots(dyn, tt[:: max(1, tt.n_samples // 400)], outputs["plots"], files, subtitle=subtitle)


def _track(dyn, model: dict, o: dict, reference) -> dict:
    """Computed-torque tracking of the table's reference (``task.feedforward.track``): the
    controller's model carries the spec's payload, the simulated robot ``payload_error`` kg
    more. Returns the tracking-error report of :func:`ocp.simulate`."""
    import ocp

    err = float(o.get("payload_error", 0.0))
    p_model = _p_of(dyn, model)
    p_true = (
        dyn.parameter_vector(payload_mass=model["payload_mass"] + err)
        if "payload_mass" in model
        else None
    )
    ctrl = ocp.ComputedTorque(o.get("Kp", 100.0), o.get("Kd", 20.0), model=dyn, p=p_model)
    sim = ocp.simulate(
        dyn,
        reference.q[0],
        reference.qd[0],
        reference.t,
        controller=ctrl,
        reference=reference,
        p=p_true,
    )
    return {"controller": "computed_torque", "payload_error": err, **sim.meta["tracking_error"]}


def _run_simulate(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    import ocp

    p = _p_of(dyn, model)
    n = dyn.n_dof
    dt = 1.0 / o["rate"]
    t = np.arange(int(round(o["duration"] / dt)) + 1) * dt
    kw: dict = {"method": o["method"]}
    if p is not None:
        kw["p"] = p
    if "torque" in o:
        kw["torque"] = np.broadcast_to(np.asarray(o["torque"], dtype=float), (n,)).copy()
    reference = None
    if "controller" in o:
        c = o["controller"]
        Kp, Kd = c.get("Kp", 100.0), c.get("Kd", 20.0)
        cls = {
            "pd": ocp.PD,
            "gravity_pd": ocp.GravityCompensatedPD,
            "computed_torque": ocp.ComputedTorque,
        }[c["type"]]
        kw["controller"] = cls(Kp, Kd) if c["type"] == "pd" else cls(Kp, Kd, model=dyn)
        r = o.get("reference", {})
        qT = np.asarray(r.get("qT", o["q0"]), dtype=float)
        reference = ocp.reference(
            np.asarray(o["q0"], dtype=float),
            qT,
            v_max=r.get("v_max", 1.0),
            a_max=r.get("a_max", 2.0),
            j_max=r.get("j_max", 10.0),
            dyn=dyn,
        )
        reference = _held(reference, t)
        kw["reference"] = reference
    t0 = time.perf_counter()
    sim = ocp.simulate(
        dyn,
        np.asarray(o["q0"], dtype=float),
        np.broadcast_to(np.asarray(o["qd0"], dtype=float), (n,)).copy(),
        t,
        **kw,
    )
    summary.update(
        status=STATUS_OK, message="simulated", wall_time=time.perf_counter() - t0, T=sim.duration
    )
    if "tracking_error" in sim.meta:
        summary["tracking_error"] = sim.meta["tracking_error"]
    if sim.meta.get("limit_violations"):
        summary["limit_violations"] = sim.meta["limit_violations"]
    summary["cost"] = (
        float(np.trapezoid(np.sum(sim.tau**2, axis=1), sim.t)) if sim.tau is not None else None
    )
    files.update(_trajectory_files(sim, "trajectory", outputs["formats"]))
    _plots(dyn, sim[:: max(1, sim.n_samples // 400)], outputs["plots"], files, subtitle=subtitle)


_RUNNERS = {"solve": _run_solve, "feedforward": _run_feedforward, "simulate": _run_simulate}


def run_case(task: CaseTask) -> CaseOutcome:
    """Run one case in this process. Never raises: errors become a failed outcome."""
    resolved = task.resolved
    kind = resolved["task"]["kind"]
    summary = _new_summary(task)
    files: dict = {}
    t0 = time.perf_counter()
    try:
        dyn = build_dynamics(resolved["model"])
        _RUNNERS[kind](
            dyn,
            resolved["model"],
            resolved["task"][kind],
            resolved["outputs"],
            summary,
            files,
            subtitle=_subtitle(task, dyn),
        )
    except Exception as e:  # recorded, the sweep carries on
        summary["status"] = "error"
        summary["message"] = f"{type(e).__name__}: {e}"
        summary["traceback"] = traceback.format_exc(limit=8)
        files = {}
    return _outcome(task, summary, files, time.perf_counter() - t0)
