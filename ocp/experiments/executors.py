"""Where cases run: a local process pool (a case that kills its worker is rerun alone in a
fresh process), or a Dask cluster."""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import shutil
import signal
import sys
import uuid
from concurrent.futures import CancelledError
from pathlib import Path

from models.errors import InputError
from ocp.experiments.adapter import build_dynamics
from ocp.experiments.cases import run_case
from ocp.experiments.store import CaseOutcome, CaseTask, RunError, _error_outcome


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


#: The interrupts (KeyboardInterrupt or a subclass) that the ``ocp`` command's signal
#: handlers raised, in order. Native code may swallow one: CasADi's IPOPT callback turns
#: it into "stopped on request" and returns, so a case run in this process checks here.
STOPS: list[type[BaseException]] = []


def note_stop(kind: type[BaseException]) -> None:
    """Record that a signal handler is raising ``kind`` to stop the run."""
    STOPS.append(kind)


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
            outcome = run_case(t)
            if STOPS:  # the signal came in native code, which went on: the case is no result
                raise STOPS[0]()
            yield outcome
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


DEFAULT_SCHEDULER_TIMEOUT = 30.0  # [s] to connect, handshake and find a worker

_ADDRESS = re.compile(r"(?:([A-Za-z][A-Za-z0-9+.-]*)://)?(\[[^\]]*\]|[^:/\[\]\s]+)(?::(.*))?")
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def _bad_scheduler(scheduler: str, detail: str, rule: str) -> InputError:
    return InputError(
        f"--scheduler {scheduler}: {detail}", field="--scheduler", value=scheduler, rule=rule
    )


def check_scheduler(scheduler, timeout) -> None:
    """Raise InputError unless ``scheduler`` reads as a Dask address (``tcp://host:port``)
    and ``timeout`` is a number of seconds > 0."""
    rule = "must be a Dask scheduler address, tcp://host:port"
    if not isinstance(scheduler, str):
        raise _bad_scheduler(
            repr(scheduler), f"must be a string, got {type(scheduler).__name__}", rule
        )
    m = _ADDRESS.fullmatch(scheduler)
    if m is None:
        raise _bad_scheduler(scheduler, "not an address like tcp://host:port", rule)
    scheme, _, port = m.groups()
    if scheme is not None and scheme not in _SCHEMES:
        raise _bad_scheduler(
            scheduler, f"unknown protocol {scheme!r} (one of {', '.join(_SCHEMES)})", rule
        )
    if port is not None and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise _bad_scheduler(
            scheduler,
            f"the port must be an integer from 1 to 65535, got {port!r}",
            "port must be an integer from 1 to 65535",
        )
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise InputError.broken("--scheduler-timeout", timeout, "must be a number of seconds > 0")


def _handshake(scheduler: str, timeout: float) -> None:
    """Connect to ``scheduler`` and complete Dask's handshake within ``timeout`` seconds
    (distributed's own connect waits for the handshake reply without a time limit, so a
    service that accepts TCP connections but is not Dask would hang it)."""
    import asyncio
    import threading

    from distributed.comm import connect

    failure: list[BaseException] = []

    async def shake() -> None:
        # connect's own time limit reports a refused connection first; this one, the
        # handshake that never comes
        comm = await asyncio.wait_for(connect(scheduler, timeout=timeout), timeout + 1.0)
        await comm.close()

    def run() -> None:
        try:
            asyncio.run(shake())
        except BaseException as e:  # reported by the caller, in the main thread
            failure.append(e)

    thread = threading.Thread(target=run, name="ocp-scheduler-handshake", daemon=True)
    thread.start()
    thread.join(timeout + 6.0)
    if thread.is_alive() or (failure and isinstance(failure[0], asyncio.TimeoutError)):
        raise _no_scheduler(
            scheduler,
            f"no Dask handshake within {timeout:g} s (is it a Dask scheduler? "
            "--scheduler-timeout sets the limit)",
        )
    if failure:
        e = failure[0]
        raise _no_scheduler(scheduler, f"cannot connect to a Dask scheduler ({e})") from None


def _no_scheduler(scheduler: str, detail: str) -> InputError:
    return _bad_scheduler(scheduler, detail, "must be the address of a running Dask scheduler")


def _iter_dask(tasks, scheduler: str, timeout: float = DEFAULT_SCHEDULER_TIMEOUT):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise _bad_scheduler(
            scheduler,
            "needs dask and distributed: pip install 'robot-ocp[dask]'",
            "needs dask and distributed installed",
        ) from None
    _handshake(scheduler, timeout)
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as e:
        raise _no_scheduler(scheduler, f"cannot connect to a Dask scheduler ({e})") from None
    with _quiet_client_log(), client:  # a lost scheduler is reported once, below
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError):
            raise _no_scheduler(
                scheduler,
                f"no Dask worker joined within {timeout:g} s (--scheduler-timeout sets the limit)",
            ) from None
        futures = {
            client.submit(
                run_case, t, pure=False, key=f"case-{t.case_id}-{uuid.uuid4().hex[:6]}"
            ): t
            for t in tasks
        }
        left = len(futures)
        for f in as_completed(futures):
            try:
                outcome = f.result()
            except (CancelledError, OSError, TimeoutError) as e:
                # the scheduler or a worker lost, the future cancelled: not the case's
                # result; this case and the rest stay not done
                raise _lost(scheduler, e, left) from None
            except Exception as e:  # KilledWorker: the case kept killing its workers
                outcome = _error_outcome(futures[f], f"{type(e).__name__}: {e}")
            left -= 1
            yield outcome


def _lost(scheduler: str, e: BaseException, left: int) -> RunError:
    reason = " ".join(str(e).split()) or type(e).__name__
    return RunError(
        f"--scheduler {scheduler}: the Dask cluster was lost ({type(e).__name__}: {reason}); "
        f"{left} case(s) not finished stay not done",
        field="--scheduler",
        value=scheduler,
        rule="the Dask scheduler and its workers must stay up for the run",
    )


@contextlib.contextmanager
def _quiet_client_log():
    """distributed's client logs a traceback when it loses its scheduler; the run
    reports that itself (a RunError)."""
    log = logging.getLogger("distributed.client")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)
