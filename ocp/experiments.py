"""Running experiment specs: cases, local worker pools or Dask, resumable results.

Each case's results are written as soon as the case finishes, into ``DIR/cases/<case-id>/``
by staging a sibling folder and renaming it into place (atomic on POSIX), so a case folder
is either complete or absent. The case id is a hash of the case's resolved spec; a rerun
skips every case whose folder exists. Failing cases are recorded with their status and
message, and the sweep carries on.

Worker processes keep the models and NLPs they built (module-level caches), so a sweep
builds each NLP once per worker and re-solves it with new parameters.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import platform
import shutil
import signal
import sys
import time
import traceback
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ocp.spec import Spec, get_dotted, validate
from ocp.trajectory import _json_default, atomic_write_text

STATUS_OK = "ok"

DEFAULT_SPEC: dict = {
    "name": "default_2r",
    "description": "The lecture's planar 2R arm: a minimum-torque swing, its feedforward table and plots.",
    "model": {"builtin": "planar_2r"},
    "task": {
        "kind": "solve",
        "solve": {
            "T": 2.0,
            "q0": [-1.5707963267948966, 0.0],
            "qT": [0.5235987755982988, 1.0471975511965976],
            "method": "hermite_simpson",
            "N": 40,
            "verify": True,
            "feedforward": True,
            "rate": 1000.0,
        },
    },
    "outputs": {"plots": ["trajectory", "arm", "terms"], "formats": ["npz", "csv", "c_header"]},
}


def default_spec() -> Spec:
    """The built-in default experiment (needs no files)."""
    return validate(json.loads(json.dumps(DEFAULT_SPEC)), "<built-in default experiment>")


# ---------------------------------------------------------------------- case identity
def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default, separators=(",", ":"))


def _file_digest(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:  # reported when the case builds its model
        return f"unreadable:{path}"


def _model_identity(model: dict) -> dict:
    """The model section with a URDF path replaced by the file's content hash: editing
    the file changes the case, moving the project folder does not."""
    if "urdf" not in model:
        return model
    m = {k: v for k, v in model.items() if k != "urdf"}
    m["urdf_sha256"] = _file_digest(model["urdf"])
    return m


def case_id(resolved: dict) -> str:
    """Hash of a case's resolved spec (model, task, outputs); a URDF counts by content."""
    core = {k: resolved.get(k) for k in ("model", "task", "outputs", "seed")}
    if isinstance(core["model"], dict):
        core["model"] = _model_identity(core["model"])
    return hashlib.sha256(_canonical(core).encode()).hexdigest()[:12]


@dataclass
class CaseTask:
    """What a worker needs to run one case (picklable)."""

    case_id: str
    overrides: dict
    resolved: dict


@dataclass
class CaseOutcome:
    """A finished case: its summary and its files (name -> bytes), written by the driver."""

    case_id: str
    summary: dict
    files: dict = field(default_factory=dict)


# ---------------------------------------------------------------------- worker side
_DYNAMICS: dict[str, Any] = {}
_SOLUTIONS: dict[str, Any] = {}


def _model_key(model: dict) -> str:
    m = {k: v for k, v in _model_identity(model).items() if k != "payload_mass"}
    m["has_payload"] = "payload_mass" in model
    return _canonical(m)


def build_robot(model: dict):
    """A models.Robot from a (validated) model spec section."""
    import models
    from models.catalogue import CATALOGUE

    if "builtin" in model:
        params = dict(model.get("params", {}))
        fn = CATALOGUE[model["builtin"]]
        robot = fn(**params)
    else:
        robot = models.from_urdf(
            model["urdf"], base=model.get("base"), tip=model.get("tip"), locked=model.get("locked")
        )
    for key in ("viscous", "coulomb", "armature"):
        if key not in model:
            continue
        value = model[key]
        if isinstance(value, dict):
            for jname, v in value.items():
                robot = robot.replace_joint(jname, **{key: v})
        else:
            robot = robot.with_joint_values(**{key: value})
    return robot


def build_dynamics(model: dict):
    """Dynamics for a model spec, cached per process (payload mass stays a parameter)."""
    import models

    key = _model_key(model)
    dyn = _DYNAMICS.get(key)
    if dyn is None:
        robot = build_robot(model)
        params = {"payload_mass": float(model["payload_mass"])} if "payload_mass" in model else None
        dyn = models.derive(robot, parameters=params)
        if model.get("compile"):
            dyn.compile()
        _DYNAMICS[key] = dyn
    return dyn


def _p_of(dyn, model: dict):
    return (
        dyn.parameter_vector(payload_mass=model["payload_mass"])
        if "payload_mass" in model
        else None
    )


def _finite(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _free(v):
    if isinstance(v, list):
        return [np.nan if x is None else x for x in v]
    return np.nan if v is None else v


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


def _json_safe(obj):
    return json.loads(
        json.dumps(
            obj, default=lambda o: _json_default(o) if not hasattr(o, "__dict__") else vars(o)
        )
    )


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


def _held(reference, t: np.ndarray):
    """``reference`` on the grid ``t`` (n_t,), holding its final state once it has ended
    (a set-point after the motion), as a controller's reference does."""
    from ocp.trajectory import Trajectory

    inside = t <= reference.t[-1]
    s = reference.sample(t[inside]) if inside.any() else None
    n_hold = int((~inside).sum())

    def stack(name: str, zero: bool) -> np.ndarray:
        last = np.zeros((1, reference.n_dof)) if zero else reference.q[-1:]
        parts = ([getattr(s, name)] if s is not None else []) + [np.repeat(last, n_hold, 0)]
        return np.concatenate(parts)

    return Trajectory(
        t,
        q=stack("q", False),
        qd=stack("qd", True),
        qdd=stack("qdd", True),
        joint_names=reference.joint_names,
        joint_units=reference.joint_units,
        meta=dict(reference.meta),
    )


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


def _new_summary(task: CaseTask) -> dict:
    return {
        "case_id": task.case_id,
        "parameters": task.overrides,
        "task": task.resolved["task"]["kind"],
        "status": "failed",
        "message": "",
        "cost": None,
        "started": datetime.now(timezone.utc).isoformat(),
        "worker_pid": os.getpid(),
    }


def _outcome(task: CaseTask, summary: dict, files: dict, elapsed: float) -> CaseOutcome:
    summary["elapsed"] = elapsed
    summary["finished"] = datetime.now(timezone.utc).isoformat()
    summary["spec"] = task.resolved
    summary["files"] = sorted(files)  # what a complete case folder holds (resume checks)
    files["summary.json"] = json.dumps(
        _json_safe(summary), indent=2, default=_json_default
    ).encode()
    return CaseOutcome(task.case_id, _json_safe(summary), files)


def _error_outcome(task: CaseTask, message: str) -> CaseOutcome:
    """A case that ended without a result of its own (its worker died, say)."""
    summary = _new_summary(task)
    summary.update(status="error", message=message, worker_pid=None)
    return _outcome(task, summary, {}, 0.0)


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


# ---------------------------------------------------------------------- driver side
def _write_case(cases_dir: Path, outcome: CaseOutcome) -> None:
    final = cases_dir / outcome.case_id
    staging = cases_dir / f".staging-{outcome.case_id}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
    staging.mkdir(parents=True)
    for name, data in outcome.files.items():
        with open(staging / name, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    if final.exists():  # --no-resume: replace the old result
        trash = cases_dir / f".trash-{outcome.case_id}-{uuid.uuid4().hex[:6]}"
        os.rename(final, trash)
        os.rename(staging, final)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.rename(staging, final)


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


def _warm_plotting() -> None:
    """Load matplotlib's fonts once (forked workers then share them)."""
    from ocp.plotting import _new_figure, png_bytes

    fig = _new_figure(1, 1)
    fig.add_subplot(1, 1, 1).set_title("warm-up")
    png_bytes(fig)


# ---------------------------------------------------------------------- local workers
_MARKERS: Path | None = None  # in a pool worker: where it notes the case it is running


def _init_worker(markers: str | None, parent: int) -> None:
    """Start-up of a local worker process: it dies with the parent (Linux), leaves Ctrl-C
    to the parent, and (in a pool) notes each case before running it, so that the case
    of a worker that dies can be told apart."""
    global _MARKERS
    _MARKERS = Path(markers) if markers else None
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the `ocp` command's handler
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before that took effect
        os._exit(1)


def _run_marked(task: CaseTask) -> CaseOutcome:
    if _MARKERS is not None:
        tmp = _MARKERS / f"{os.getpid()}.tmp"
        tmp.write_text(task.case_id)
        os.replace(tmp, _MARKERS / str(os.getpid()))
    return run_case(task)


def _run_isolated_entry(task: CaseTask, conn, parent: int) -> None:
    _init_worker(None, parent)
    conn.send(run_case(task))
    conn.close()


def _run_isolated(task: CaseTask, ctx) -> CaseOutcome:
    """``task`` alone in a fresh process; a death there is the case's own."""
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_run_isolated_entry, args=(task, send, os.getpid()), daemon=True)
    proc.start()
    send.close()
    try:
        try:
            outcome = recv.recv()
        except EOFError:
            outcome = None
        proc.join()
    except BaseException:
        proc.kill()
        raise
    finally:
        recv.close()
    if outcome is not None:
        return outcome
    code = proc.exitcode
    how = f"signal {signal.Signals(-code).name}" if code and code < 0 else f"exit code {code}"
    return _error_outcome(
        task,
        f"the worker process died while running this case ({how}: killed, out of memory "
        "or a crash in native code)",
    )


def _kill_workers(pool) -> None:
    kill = getattr(pool, "kill_workers", None)  # Python >= 3.14
    if kill is not None:
        kill()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, ValueError):
            pass


def _fork_context(tasks):
    import multiprocessing as mp

    if not sys.platform.startswith("linux"):
        return mp.get_context("spawn")
    # Forked workers inherit what the parent imported: import the heavy modules once here.
    import importlib

    for mod in (
        "ocp.collocation.solving",
        "ocp.collocation.transcription",
        "ocp.tables.torque_table",
        "ocp.simulation.integrators",
        "ocp.plotting",
    ):
        importlib.import_module(mod)
    _warm_plotting()
    for t in tasks:  # models are cheap to derive; the children inherit them
        try:
            build_dynamics(t.resolved["model"])
        except Exception:  # reported by the case itself
            pass
    return mp.get_context("fork")


def _iter_local(tasks, workers: int):
    """Outcomes of ``tasks`` on ``workers`` local processes, as they finish.

    A worker that dies (killed, out of memory, a crash in native code) breaks the pool:
    the cases it and its peers were running are then re-run one by one in fresh
    processes, a case that dies again is recorded as an error, and the rest go on in a
    new pool."""
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_case(t)
        return
    import tempfile
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = _fork_context(tasks)
    pending = {t.case_id: t for t in tasks}
    fruitless = 0
    while pending:
        markers = Path(tempfile.mkdtemp(prefix="ocp-workers-"))
        broken = False
        try:
            pool = ProcessPoolExecutor(
                max_workers=min(workers, len(pending)),
                mp_context=ctx,
                initializer=_init_worker,
                initargs=(str(markers), os.getpid()),
            )
            try:
                futures = {pool.submit(_run_marked, t): t for t in pending.values()}
                for f in as_completed(futures):
                    try:
                        outcome = f.result()
                    except BrokenProcessPool:
                        broken = True
                        break
                    except Exception as e:  # e.g. an outcome that cannot be pickled
                        outcome = _error_outcome(futures[f], f"{type(e).__name__}: {e}")
                    del pending[futures[f].case_id]
                    yield outcome
            except BaseException:  # Ctrl-C, or the consumer stopped: stop the workers
                _kill_workers(pool)
                raise
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
            if not broken:
                continue
            for f, t in futures.items():  # finished before the break was noticed
                if t.case_id in pending and f.done() and not f.cancelled():
                    if f.exception() is None:
                        del pending[t.case_id]
                        yield f.result()
            running = {m.read_text() for m in markers.iterdir() if m.name.isdigit()}
        finally:
            shutil.rmtree(markers, ignore_errors=True)
        suspects = [pending[c] for c in sorted(running) if c in pending]
        if not suspects:
            fruitless += 1
            if fruitless >= 3:
                raise RuntimeError("local worker processes keep dying before they start a case")
            continue
        fruitless = 0
        for t in suspects:
            outcome = _run_isolated(t, ctx)
            del pending[t.case_id]
            yield outcome


def _iter_dask(tasks, scheduler: str):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError(
            "--scheduler needs dask and distributed: pip install 'robot-ocp[dask]'"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise ValueError(
            f"scheduler {scheduler}: cannot connect to a Dask scheduler ({e})"
        ) from None
    with client:
        futures = {
            client.submit(
                run_case, t, pure=False, key=f"case-{t.case_id}-{uuid.uuid4().hex[:6]}"
            ): t
            for t in tasks
        }
        for f in as_completed(futures):
            try:
                outcome = f.result()
            except Exception as e:  # e.g. KilledWorker: the case kept killing its workers
                outcome = _error_outcome(futures[f], f"{type(e).__name__}: {e}")
            yield outcome


def run_experiment(
    spec: Spec | dict | str | os.PathLike | None = None,
    out_dir: str | os.PathLike | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = True,
    retry_failed: bool = False,
    progress: bool | None = None,
) -> ExperimentResult:
    """Run every case of ``spec`` (a Spec, a spec dict, a TOML path, or None for the default).

    Results go to ``out_dir`` (default ``out/<spec name>``): ``cases/<id>/``, ``summary.csv``
    and ``manifest.json``. ``workers`` local processes (default: the cores this process may
    use), or a Dask cluster at ``scheduler`` (``tcp://host:port``). With ``resume`` a case
    already recorded is skipped, unless it failed and ``retry_failed`` is set. On Ctrl-C,
    ``summary.csv`` and ``manifest.json`` are written for the cases finished so far before
    the KeyboardInterrupt propagates.
    """
    from ocp.spec import load_spec

    if spec is None:
        spec = default_spec()
    elif isinstance(spec, dict):
        spec = validate(spec)
    elif not isinstance(spec, Spec):
        spec = load_spec(spec)
    if workers is None:
        workers = _available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    out = Path(out_dir) if out_dir is not None else Path("out") / spec.name
    cases_dir = out / "cases"
    try:
        cases_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(
            f"out_dir '{out}': cannot create the output folder ({e.strerror or e})"
        ) from None
    for stale in cases_dir.glob(".staging-*"):
        shutil.rmtree(stale, ignore_errors=True)
    for stale in cases_dir.glob(".trash-*"):
        shutil.rmtree(stale, ignore_errors=True)
    started = datetime.now(timezone.utc).isoformat()

    all_cases = []
    seen = set()
    for overrides, resolved in spec.cases():
        cid = case_id(resolved)
        if cid in seen:
            continue
        seen.add(cid)
        all_cases.append(CaseTask(cid, _as_written(overrides), resolved))
    todo = [c for c in all_cases if not (resume and _done(cases_dir, c.case_id, retry_failed))]
    n_skipped = len(all_cases) - len(todo)

    if progress is None:
        progress = sys.stderr.isatty()
    from tqdm import tqdm

    bar = tqdm(
        total=len(all_cases), initial=n_skipped, disable=not progress, unit="case", desc=spec.name
    )
    n_done_ok = n_done_failed = 0
    iterator = _iter_dask(todo, scheduler) if scheduler else _iter_local(todo, workers)
    interrupted = False
    try:
        for outcome in iterator:
            _write_case(cases_dir, outcome)
            if outcome.summary.get("status") == STATUS_OK:
                n_done_ok += 1
            else:
                n_done_failed += 1
            bar.update(1)
            bar.set_postfix(
                done=n_done_ok,
                failed=n_done_failed,
                remaining=len(todo) - n_done_ok - n_done_failed,
            )
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        iterator.close()
        bar.close()
        # Also on Ctrl-C: the summary and manifest describe the cases finished so far.
        result = _finish(out, spec, all_cases, started, n_skipped, workers, scheduler, interrupted)
    return result


def _as_written(v):
    """Sweep values as a spec writes them, for labels: a free value is "free", not null."""
    if isinstance(v, dict):
        return {k: _as_written(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_as_written(x) for x in v]
    return "free" if v is None else v


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _read_json(path: Path) -> dict | None:
    """The JSON object in ``path``, or None if it is missing or damaged."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _done(cases_dir: Path, cid: str, retry_failed: bool) -> bool:
    """Is case ``cid`` recorded, whole (a readable summary and every file it lists), and,
    with ``retry_failed``, recorded as ok? A damaged case folder is run again."""
    folder = cases_dir / cid
    summary = _read_json(folder / "summary.json")
    if summary is None or not all((folder / f).is_file() for f in summary.get("files", [])):
        return False
    return summary.get("status") == STATUS_OK or not retry_failed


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
        row = _read_json(cases_dir / c.case_id / "summary.json")
        if row is not None:
            # Label the case by this spec's sweep: another spec sharing the folder may
            # have recorded the same case under its own parameters.
            row["parameters"] = c.overrides
            rows.append(row)
    _write_summary_csv(out / "summary.csv", rows, spec)
    n_ok = sum(r.get("status") == STATUS_OK for r in rows)
    n_failed = len(rows) - n_ok
    sweep_keys = _sweep_keys(spec)
    if sweep_keys and "sweep" in spec.data.get("outputs", {}).get("plots", []) and len(rows) > 1:
        _sweep_plot(out, rows, sweep_keys, spec)
    else:  # an earlier run's plot would now mislead
        (out / "sweep.png").unlink(missing_ok=True)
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
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=2, default=_json_default))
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
    keys = _sweep_keys(spec)
    cols = [
        "case_id",
        *keys,
        "status",
        "cost",
        "iterations",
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


def _cost_label(task: dict) -> str:
    """What the ``cost`` column means for a task section (a spec's or a case's), with units."""
    kind = task["kind"]
    objective = task.get(kind, {}).get("objective", "torque")
    if kind != "solve":  # feedforward and simulate cases report ∫ τᵀτ dt
        return "cost ∫ τᵀτ dt [(N·m)²·s]"
    labels = {
        "torque": "cost ∫ τᵀWτ dt [(N·m)²·s]",
        "time": "cost: final time T [s]",
        "acceleration": "cost ∫ q̈ᵀWq̈ dt [(rad/s²)²·s]",
        "jerk": "cost ∫ |d q̈/dt|² dt [(rad/s³)²·s]",
        "power": "cost ∫ (τᵀq̇)² dt [W²·s]",
        "abs_power": "cost ∫ Σ|τᵢq̇ᵢ| dt [J]",
    }
    if isinstance(objective, str):
        return labels.get(objective, f"cost ({objective})")
    return f"cost (weighted sum of {', '.join(objective)})"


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
    try:
        units = joint_units_of(build_robot(rows[0]["spec"]["model"]))
    except Exception:  # a model that no longer builds (an error case): units unknown
        units = None
    plotting.plot_sweep(
        flat,
        keys,
        out / "sweep.png",
        value_label=_cost_label(spec.data["task"]),
        joint_units=units,
        spec=rows[0].get("spec"),
    )
