"""Running one case: solve, feedforward or simulate, its files and its figures.

Worker processes keep the NLPs they built (a module-level cache), so a sweep builds each
NLP once per worker and re-solves it with new parameters.
"""

from __future__ import annotations

import json
import shutil
import time
import traceback
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ocp.experiments.adapter import (
    _model_key,
    _p_of,
    build_constraints,
    build_controller,
    build_dynamics,
    build_feedforward_reference,
    build_method,
    build_problem,
    build_simulate_reference,
    build_tracking_controller,
    held,
    joint_types,
    simulate_times,
    solve_boundary,
    solve_horizon,
    solve_limits,
)
from ocp.experiments.store import (
    STATUS_OK,
    CaseOutcome,
    CaseTask,
    _canonical,
    _json_safe,
    _new_summary,
    _outcome,
    scratch_dir,
)

_SOLUTIONS: dict[str, Any] = {}


def _finite(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _written(write) -> dict:
    """{file name: bytes} of the files ``write(folder)`` writes into a private temporary
    folder (the exporters write files; the driver writes the case folder atomically)."""
    tmp = scratch_dir() / f".ocp-{uuid.uuid4().hex}"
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


def _plots(dyn, traj, plots, files: dict, *, subtitle=None, limits=None, collisions=None) -> None:
    """The case's figures (``plots`` names), named by ``subtitle`` (the case's sweep values);
    ``limits`` (the problem's own, if any) are drawn on the trajectory plot, the obstacles
    and link spheres of ``collisions`` (an ocp.AvoidCollisions) in the arm figure."""
    from ocp import plotting

    kw = {"subtitle": subtitle or None}
    if "trajectory" in plots:
        files["trajectory.png"] = plotting.png_bytes(
            plotting.plot_trajectory(traj, robot=dyn.robot, limits=limits, **kw)
        )
    if "arm" in plots and traj.q is not None:
        files["arm.png"] = plotting.png_bytes(
            plotting.plot_arm(dyn, traj, collisions=collisions, **kw)
        )
    if "terms" in plots and any(k in traj.extra for k in plotting.TERMS):
        files["terms.png"] = plotting.png_bytes(plotting.plot_torque_terms(traj, **kw))


def _subtitle(task: CaseTask, dyn) -> str | None:
    if not task.overrides:
        return None
    from ocp import plotting
    from ocp.trajectory import joint_units_of

    return plotting.case_title(
        task.overrides,
        joint_units=joint_units_of(dyn.robot),
        spec=task.resolved,
        joint_types=joint_types(task.resolved["model"]),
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


def _constraint_structure(o: dict) -> dict:
    """The NLP-shaping part of a section's targets, obstacles and collisions: a target's
    frame, whether it has a position and a rotation, and its time; the obstacles' kinds;
    the link geometry, the self-collision switch (the margin is a bound)."""
    col = dict(o.get("collisions") or {})
    col.pop("margin", None)
    return {
        "targets": [
            [t["frame"], "position" in t, "rotation" in t or "rpy" in t, t.get("at", "end")]
            for t in o.get("targets", [])
        ],
        "obstacles": [ob["kind"] for ob in o.get("obstacles", [])],
        "collisions": col if "collisions" in o else None,
    }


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
        "drive_limits": [o.get("drive_limits"), o.get("dwell")],
        # what of the targets and obstacles shapes the NLP (their numbers are parameters
        # and bounds: a re-solve passes the case's own constraints)
        "constraints": _constraint_structure(o),
        # a re-solve refines with the cached solution's settings: they are part of the key
        "refinement": _refinement(o),
    }
    return _canonical(s)


def _refinement(o: dict) -> dict:
    """The ``tolerance``, ``max_refinements`` and ``rate`` keywords of ``ocp.solve`` for a
    ``task.solve`` section: the spec's, else solve's defaults. Limits are checked at the
    rate of the feedforward table when the case writes one, else at solve's default."""
    out = {k: o[k] for k in ("tolerance", "max_refinements") if k in o}
    if o.get("feedforward"):
        out["rate"] = o["rate"]
    return out


#: Console reporting of a solve run in this process (the ``ocp`` command sets it for a
#: one-off solve; it does not change a case's result or id): ``progress`` is called with
#: each refinement round, ``print_level`` is IPOPT's (0, the default, prints nothing).
CONSOLE: dict = {"progress": None, "print_level": 0}


def _solved(dyn, model: dict, o: dict, summary: dict):
    """The case's Solution: a new NLP, or the worker's NLP of the same structure re-solved
    with this case's values."""
    import ocp

    key = _solve_structure_key(model, o)
    watched = CONSOLE["progress"] is not None or CONSOLE["print_level"]
    cached = None if watched else _SOLUTIONS.get(key)  # a watched solve runs afresh
    if cached is not None:
        # Same NLP, new parameters, and the same initial guess and starting mesh as a
        # fresh solve (the straight line, the spec's mesh): a case's result depends on
        # the case alone, not on which case its worker solved before.
        sol = cached.resolve(
            T=solve_horizon(o),
            p=_p_of(dyn, model),
            limits=solve_limits(o),
            constraints=build_constraints(o),
            initial_guess=None,
            mesh="initial",
            **solve_boundary(o),
        )
        summary["rebuilt"] = False
    else:
        sol = ocp.solve(
            build_problem(dyn, model, o),
            method=build_method(o),
            formulation=o["formulation"],
            solver=o["solver"],
            options={"max_iter": o["max_iter"]}
            | ({"print_level": CONSOLE["print_level"]} if CONSOLE["print_level"] else {}),
            progress=CONSOLE["progress"],
            **_refinement(o),
        )
        summary["rebuilt"] = True
    if not watched:
        _SOLUTIONS[key] = sol
    return sol


def _run_solve(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    t0 = time.perf_counter()
    sol = _solved(dyn, model, o, summary)
    summary["wall_time"] = time.perf_counter() - t0
    summary.update(
        status=_solve_status(sol),
        solver_status=str(sol.status),
        message=sol.verdict.message if sol.success and not sol.verdict.ok else sol.message,
        cost=_finite(sol.cost) if sol.success else None,  # a failed case has no cost
        cost_unit=_cost_unit(sol.problem, o["objective"]),
        iterations=int(sol.iterations) if sol.iterations is not None else None,
        build_time=float(sol.stats.get("build_time", 0.0)),
        solve_time=float(sol.stats.get("solve_time", 0.0)),
        T=float(sol.trajectory.duration) if sol.trajectory is not None else None,
        **_refinement_summary(sol),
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
    # What a controller runs: the solution sampled at the rate on its own interpolant; the
    # collocation nodes (reloadable, Hermite-interpolated) in their own files.
    files.update(_trajectory_files(traj.resample(o["rate"]), "trajectory", outputs["formats"]))
    files.update(
        _trajectory_files(traj.replace(interpolation="hermite"), "nodes", outputs["formats"])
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
        collisions=_collisions_of(sol.problem),
    )
    if o.get("feedforward"):
        table = _feedforward(dyn, model, traj.resample(o["rate"]))
        _table_files(table, outputs["formats"], files)
        if "terms" in outputs["plots"]:
            _plots(dyn, table.trajectory, ["terms"], files, subtitle=subtitle)
        summary["feedforward"] = _verdict(table, o.get("dwell", 0.0))


def _collisions_of(problem):
    """The problem's ocp.AvoidCollisions, if it has one (drawn in the arm figure)."""
    from ocp.collocation.collisions import AvoidCollisions

    return next((c for c in problem.constraints if isinstance(c, AvoidCollisions)), None)


def _solve_status(sol) -> str:
    """A solve case's status: "failed" when the solver did not converge (as before the
    verdict), else the verdict's: "ok" or the failed checks' names ("limits", ...)."""
    return "failed" if not sol.success else sol.verdict.status


def _cost_unit(problem, objective) -> str | None:
    """ASCII unit of a solve case's cost on its robot (:data:`models.units.OBJECTIVE_UNITS`;
    the torque term counts the actuated joints only): None for a weighted sum of several
    terms, whose weights carry the units, or a sum over revolute and prismatic joints."""
    from models.units import objective_unit
    from ocp.trajectory import joint_units_of

    terms = [objective] if isinstance(objective, str) else list(objective)
    if len(terms) != 1:
        return None
    units = joint_units_of(problem.robot)
    if terms[0] == "torque":
        units = [u for u, a in zip(units, problem.actuated) if a]
    return objective_unit(terms[0], units)


def _torque_integral_unit(dyn) -> str | None:
    """ASCII unit of ∫τᵀτ dt on ``dyn``'s robot, the cost a table or a simulation reports."""
    from models.units import objective_unit
    from ocp.trajectory import joint_units_of

    return objective_unit("torque", joint_units_of(dyn.robot))


def _table_peak_ratios(table) -> dict:
    """Peak |τ| / effort and peak |q̇| / velocity limit over the joints that have one (None
    when none has), on the table's samples."""
    peaks, limits = table.peaks(), table.limits
    out = {}
    for key, peak, limit in (
        ("peak_effort_ratio", peaks["torque"], limits.effort),
        ("peak_velocity_ratio", peaks["velocity"], limits.velocity),
    ):
        finite = np.isfinite(limit)
        out[key] = float(np.max(peak[finite] / limit[finite])) if finite.any() else None
    return out


def _refinement_summary(sol) -> dict:
    """The verdict and the refinement of a solve for its summary: residual, peak effort
    and velocity ratios (peak / limit on the dense samples), final intervals, refinement
    rounds, iterations and time over all rounds [s], the refinement settings, the verdict
    and the mesh history (NaN as None)."""
    ratios = sol.peak_ratios
    return {
        "residual": _finite(sol.residual),
        "peak_effort_ratio": _finite(ratios["effort"]),
        "peak_velocity_ratio": _finite(ratios["velocity"]),
        "intervals": int(sol.method.N),
        "refinements": int(sol.stats.get("refinements", 0)),
        "total_iterations": int(sum(r.iterations for r in sol.mesh_history)),
        "total_time": float(sol.stats.get("total_time", 0.0)),
        "refinement": dict(sol.refinement),  # tolerance, max_refinements, rate [Hz]
        "verdict": sol.verdict.as_dict(),
        "mesh_history": [
            {k: _finite(v) if isinstance(v, float) else v for k, v in r.as_dict().items()}
            for r in sol.mesh_history
        ],
    }


def _feedforward(dyn, model: dict, reference):
    import ocp

    p = _p_of(dyn, model)
    return (
        ocp.feedforward(dyn, reference, p=p) if p is not None else ocp.feedforward(dyn, reference)
    )


def _as_dict(v) -> dict:
    if isinstance(v, dict):
        return v
    if hasattr(v, "__dict__"):
        return {k: x for k, x in vars(v).items() if not k.startswith("_")}
    return {"result": v}


def _verdict(table, dwell: float = 0.0) -> dict:
    """The table's check (with ``dwell`` [s] for the RMS of drives) and, with drives, the
    motor side: RMS motor torque per joint and the energy with and without regeneration."""
    check = table.check(dwell) if getattr(table, "drives", None) is not None else table.check()
    ok = bool(getattr(check, "ok", check.get("ok") if isinstance(check, dict) else False))
    out = {"ok": ok, "check": _json_safe(_as_dict(check))}
    if getattr(table, "drives", None) is not None:  # the motor side of a robot with drives
        with np.errstate(invalid="ignore"):
            out["motor"] = {
                "rms_torque": [_finite(x) for x in table.rms(dwell)],  # N*m, per joint
                "electrical_energy": _finite(
                    np.nansum(table.electrical_energy(True, dwell=dwell))
                ),  # J
                "electrical_energy_no_regen": _finite(
                    np.nansum(table.electrical_energy(False, dwell=dwell))
                ),
            }
    return out


def _run_feedforward(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    t0 = time.perf_counter()
    ref = build_feedforward_reference(dyn, o).resample(o["rate"])
    table = _feedforward(dyn, model, ref)
    status, message = STATUS_OK, "the table holds its limits"
    if o.get("fit_to_limits") or o.get("retime"):
        # retime = true: the fastest timing of the path (ocp.retime); fit_to_limits alone:
        # the uniform time stretch
        fit = table.fit_to_limits(
            method="retime" if o.get("retime") else "uniform", dwell=o.get("dwell", 0.0)
        )
        if getattr(fit, "success", True) is False:
            status, message = "failed", fit.message
        else:
            ref, table = fit.reference, fit.table
            summary["stretch"] = float(fit.k)
            summary["fit"] = {"status": fit.status, "k": float(fit.k), "message": fit.message}
    verdict = _verdict(table, o.get("dwell", 0.0))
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
        cost_unit=_torque_integral_unit(dyn),
        T=tt.duration,
        wall_time=time.perf_counter() - t0,
        feedforward=verdict,
        **_table_peak_ratios(table),
    )
    _table_files(table, outputs["formats"], files)
    _plots(dyn, tt[:: max(1, tt.n_samples // 400)], outputs["plots"], files, subtitle=subtitle)


def _track(dyn, model: dict, o: dict, reference) -> dict:
    """Computed-torque tracking of the table's reference (``task.feedforward.track``): the
    controller's model carries the spec's payload, the simulated robot ``payload_error`` kg
    more. Returns the tracking-error report of :func:`ocp.simulate`."""
    import ocp

    err = float(o.get("payload_error", 0.0))
    ctrl = build_tracking_controller(dyn, model, o)
    sim = ocp.simulate(
        dyn,
        reference.q[0],
        reference.qd[0],
        reference.t,
        controller=ctrl,
        reference=reference,
        p=_p_of(dyn, model, extra_payload=err),
    )
    return {"controller": "computed_torque", "payload_error": err, **sim.meta["tracking_error"]}


def _run_simulate(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    import ocp

    p = _p_of(dyn, model)
    n = dyn.n_dof
    t = simulate_times(o)
    kw: dict = {"method": o["method"]}
    if p is not None:
        kw["p"] = p
    if "torque" in o:
        kw["torque"] = np.broadcast_to(np.asarray(o["torque"], dtype=float), (n,)).copy()
    if "controller" in o:
        kw["controller"] = build_controller(dyn, o["controller"])
        kw["reference"] = held(build_simulate_reference(dyn, o), t)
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
    summary["cost_unit"] = _torque_integral_unit(dyn)
    files.update(_trajectory_files(sim, "trajectory", outputs["formats"]))
    _plots(dyn, sim[:: max(1, sim.n_samples // 400)], outputs["plots"], files, subtitle=subtitle)


def _run_identify(
    dyn, model: dict, o: dict, outputs: dict, summary: dict, files: dict, subtitle=None
) -> None:
    """``task.identify``: :func:`ocp.identify` on the data files; ``identification.json``
    (base parameter names, values, standard errors, residual RMS, condition number, the
    full parameters) and ``robot.json`` (the identified Robot, when realisable)."""
    import ocp

    t0 = time.perf_counter()
    data = [ocp.Trajectory.load(path) for path in o["data"]]
    ident = ocp.identify(
        dyn,
        data,
        physically_consistent=o["physically_consistent"],
        window=o["window"],
    )
    report = {
        "names": list(ident.names),
        "values": ident.values.tolist(),
        "standard_errors": ident.standard_errors.tolist(),
        "least_squares": ident.least_squares.tolist(),
        "parameter_names": list(dyn.inertial_parameter_names),
        "parameters": ident.parameters.tolist(),
        "residual_rms": ident.residual_rms.tolist(),
        "condition_number": ident.condition_number,
        "realisable": ident.realisable,
        "n_samples": ident.n_samples,
        "solver": _json_safe(ident.solver),
    }
    if "validation" in o:
        val = [ocp.Trajectory.load(path) for path in o["validation"]]
        err = np.concatenate([_validation_error(ident, tr, o["window"]) for tr in val])
        report["validation_rms"] = np.sqrt(np.mean(err**2, axis=0)).tolist()
    summary.update(
        status=ident.verdict.status,  # ok only when realisable and converged
        message=f"{len(ident.names)} base parameters from {ident.n_samples} samples"
        + ("" if ident.verdict.ok else f"; {ident.verdict.message}"),
        verdict=ident.verdict.as_dict(),
        wall_time=time.perf_counter() - t0,
        identification=report,
    )
    files["identification.json"] = json.dumps(report, indent=1).encode()
    if ident.realisable:
        files["robot.json"] = json.dumps(ident.robot.to_dict(), indent=1).encode()


def _validation_error(ident, tr, window: float) -> np.ndarray:
    """Measured minus predicted τ (N, n) on one validation trajectory."""
    from ocp.identification.fitting import _samples

    q, qd, qdd, tau = _samples(tr, window, 4)
    return tau - ident.predict(q, qd, qdd)


_RUNNERS = {
    "solve": _run_solve,
    "feedforward": _run_feedforward,
    "simulate": _run_simulate,
    "identify": _run_identify,
}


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
