"""Where cases run: a local process pool (a case that kills its worker is rerun alone in a
fresh process), or a Dask cluster."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import uuid
from pathlib import Path

from models.errors import InputError
from ocp.experiments.adapter import build_dynamics
from ocp.experiments.cases import run_case
from ocp.experiments.store import CaseOutcome, CaseTask, _error_outcome


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _warm_plotting() -> None:
    """Load matplotlib's fonts once (forked workers then share them)."""
    from ocp.plotting import _new_figure, png_bytes

    fig = _new_figure(1, 1)
    fig.add_subplot(1, 1, 1).set_title("warm-up")
    png_bytes(fig)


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
        raise InputError(
            "--scheduler needs dask and distributed: pip install 'robot-ocp[dask]'",
            field="scheduler",
            value=scheduler,
            rule="needs dask and distributed installed",
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise InputError(
            f"scheduler {scheduler}: cannot connect to a Dask scheduler ({e})",
            field="scheduler",
            value=scheduler,
            rule="must be the address of a running Dask scheduler",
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
