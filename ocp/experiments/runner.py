"""Running an experiment spec: its cases, locally or on Dask, resumable; failing cases are
recorded with their status and message, and the sweep carries on."""

from __future__ import annotations

import os
import sys
from datetime import datetime, timezone
from pathlib import Path

from models.errors import InputError
from ocp.experiments.executors import (
    DEFAULT_SCHEDULER_TIMEOUT,
    _available_cores,
    _iter_dask,
    _iter_local,
    check_scheduler,
)
from ocp.experiments.report import ExperimentResult, _finish, _write_summary_csv
from ocp.experiments.store import (
    STATUS_OK,
    CaseTask,
    FolderLock,
    RunError,
    _as_written,
    _done,
    _remove_stale,
    _write_case,
    _write_error,
    case_id,
    check_scratch,
)
from ocp.experiments.validation import Spec, default_spec, load_spec, validate


def run_experiment(
    spec: Spec | dict | str | os.PathLike | None = None,
    out_dir: str | os.PathLike | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = DEFAULT_SCHEDULER_TIMEOUT,
    resume: bool = True,
    retry_failed: bool = False,
    progress: bool | None = None,
    wait: bool = True,
) -> ExperimentResult:
    """Run every case of ``spec`` (a Spec, a spec dict, a TOML path, or None for the default).

    Results go to ``out_dir`` (default ``out/<spec name>``): ``cases/<id>/``, ``summary.csv``
    and ``manifest.json``. ``workers`` local processes (default: the cores this process may
    use), or a Dask cluster at ``scheduler`` (``tcp://host:port``; connecting, the handshake
    and the first worker each get ``scheduler_timeout`` seconds). With ``resume`` a case
    already recorded is skipped, unless it failed and ``retry_failed`` is set. On Ctrl-C,
    ``summary.csv`` and ``manifest.json`` are written for the cases finished so far before
    the KeyboardInterrupt propagates.

    The output folder is locked while the run lasts: a second run on it waits (a message on
    stderr says so), or with ``wait=False`` raises :class:`~ocp.experiments.store.RunError`.
    """
    if spec is None:
        spec = default_spec()
    elif isinstance(spec, dict):
        spec = validate(spec)
    elif not isinstance(spec, Spec):
        spec = load_spec(spec)
    if workers is None:
        workers = _available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError.broken("workers", workers, "must be a positive integer")
    if scheduler is not None:
        check_scheduler(scheduler, scheduler_timeout)
    out = _output_folder(out_dir, spec, "cases")
    lock = FolderLock(out, wait=wait)  # one run at a time per output folder
    try:
        return _run_locked(
            spec, out, workers, (scheduler, scheduler_timeout), resume, retry_failed, progress
        )
    finally:
        lock.release()


def _output_folder(out_dir, spec: Spec, inner: str = "") -> Path:
    """``out_dir`` (default ``out/<spec name>``), created with its ``inner`` folder; an
    InputError naming ``out_dir`` when it cannot be."""
    out = Path(out_dir) if out_dir is not None else Path("out") / spec.name
    try:
        (out / inner).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        msg = f"out_dir '{out}': cannot create the output folder ({e.strerror or e})"
        rule = "must be a folder that can be created"
        raise InputError(msg, field="out_dir", value=str(out), rule=rule) from None
    return out


def _run_locked(spec, out, workers, dask, resume, retry_failed, progress):
    scheduler, scheduler_timeout = dask
    cases_dir = out / "cases"
    _remove_stale(cases_dir)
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

    if not scheduler:  # Dask workers use their own scratch space
        check_scratch()
    if progress is None:
        progress = sys.stderr.isatty()
    from tqdm import tqdm

    bar = tqdm(
        total=len(all_cases), initial=n_skipped, disable=not progress, unit="case", desc=spec.name
    )
    n_done_ok = n_done_failed = 0
    iterator = (
        _iter_dask(todo, scheduler, scheduler_timeout) if scheduler else _iter_local(todo, workers)
    )
    interrupted = False
    stopped_by: BaseException | None = None  # the first error wins over the summary's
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
    except KeyboardInterrupt as e:
        interrupted, stopped_by = True, e
        raise
    except RunError as e:  # a case that cannot be written, the scheduler lost
        stopped_by = e
        raise
    finally:
        iterator.close()
        bar.close()
        # Also on Ctrl-C: the summary and manifest describe the cases finished so far.
        try:
            result = _finish(
                out, spec, all_cases, started, n_skipped, workers, scheduler, interrupted
            )
        except RunError as e:
            if stopped_by is None:
                raise
            stopped_by.add_note(f"also: {e}")
    return result


def run_single(
    spec: Spec | dict | str | os.PathLike, out_dir: str | os.PathLike | None = None
) -> ExperimentResult:
    """Run a spec of one case (no sweep) in this process and write its files into
    ``out_dir`` itself (default ``out/<spec name>``), as the one-off commands ``ocp solve``,
    ``ocp feedforward`` and ``ocp simulate`` do.

    Each file is written atomically; a rerun overwrites them, and removes the files an
    earlier run wrote there that this one does not (listed in its ``summary.json``). There
    is no case store and no resume: ``summary.json`` is the result (and ``summary.csv``
    its one row). The
    folder is locked while the case runs, as a sweep's is."""
    from ocp.experiments.cases import run_case
    from ocp.experiments.executors import STOPS
    from ocp.files import atomic_write_bytes

    if isinstance(spec, dict):
        spec = validate(spec)
    elif not isinstance(spec, Spec):
        spec = load_spec(spec)
    cases = list(spec.cases())
    if len(cases) != 1:
        raise InputError.broken(
            "run_single: spec", f"{len(cases)} cases", "must have exactly one case (no sweep)"
        )
    (overrides, resolved) = cases[0]
    out = _output_folder(out_dir, spec)
    lock = FolderLock(out, wait=True)
    try:
        check_scratch()
        outcome = run_case(CaseTask(case_id(resolved), _as_written(overrides), resolved))
        if STOPS:  # a signal that native code swallowed: this is no result
            raise STOPS[0]()
        earlier = _earlier_files(out / "summary.json")
        for name, data in sorted(outcome.files.items(), key=lambda kv: kv[0] == "summary.json"):
            try:
                atomic_write_bytes(out / name, data)  # summary.json last: it lists the rest
            except OSError as e:
                raise _write_error(e, out / name) from None
        for name in earlier - set(outcome.files) - {"summary.csv"}:
            (out / name).unlink(missing_ok=True)
        row = dict(outcome.summary)
        try:  # the same one-row table a sweep writes, for a spreadsheet
            _write_summary_csv(out / "summary.csv", [row], spec)
        except OSError as e:
            raise _write_error(e, out / "summary.csv") from None
    finally:
        lock.release()
    ok = row.get("status") == STATUS_OK
    return ExperimentResult(out, [row], int(ok), int(not ok), 0)


def _earlier_files(summary: Path) -> set[str]:
    """The file names an earlier one-off run listed in ``summary`` (plain names only)."""
    from ocp.experiments.store import _is_file_name, _read_json

    files = (_read_json(summary) or {}).get("files")
    names = {f for f in files if _is_file_name(f)} if isinstance(files, list) else set()
    return names | ({"summary.json"} if summary.exists() else set())
