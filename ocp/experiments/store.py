"""Case identity and case folders: case ids, atomic case writing, the resume scan and the
per-case summaries.

Each case's results are written as soon as the case finishes, into ``DIR/cases/<case-id>/``
by staging a sibling folder and renaming it into place (atomic on POSIX), so a case folder
is either complete or absent. The case id is a hash of the case's resolved spec; a rerun
skips every case whose folder exists.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from models.errors import RobotOcpError
from ocp.files import _json_default, strict_json

STATUS_OK = "ok"


class RunError(RobotOcpError, RuntimeError):
    """A run that cannot go on for a reason outside its cases: a file it cannot write (a
    full disk), scratch space it cannot use, its Dask scheduler lost. The cases finished
    so far are kept; the rest stay not done, and a rerun runs them. Carries the ``field``
    it is about (``"--out"``, ``"TMPDIR"``, ``"--scheduler"``), the ``value`` and the
    ``rule``, like :class:`models.errors.InputError`."""

    def __init__(self, message: str, *, field: str, value, rule: str):
        super().__init__(message)
        self.field = field
        self.value = value
        self.rule = rule


def _write_error(e: OSError, path, what: str = "") -> RunError:
    """The RunError of an OSError writing ``path`` (e.g. a full disk): it names the path."""
    reason = e.strerror or str(e)
    return RunError(
        f"cannot write {path}: {reason}{what}",
        field="--out",
        value=str(path),
        rule="the output folder must be writable and have free space",
    )


def scratch_dir() -> Path:
    """Where cases write their files before the driver collects them: ``TMPDIR``, else the
    system's temporary folder."""
    return Path(os.environ.get("TMPDIR") or tempfile.gettempdir())


def check_scratch() -> None:
    """Raise RunError unless a file can be written in :func:`scratch_dir` (checked before
    the work starts, not after every case has solved)."""
    root = scratch_dir()
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".ocp-check-", dir=root) as d:
            with open(Path(d) / "probe", "wb") as fh:
                fh.write(b"\0" * 4096)
                fh.flush()
                os.fsync(fh.fileno())
    except OSError as e:
        raise RunError(
            f"scratch folder {root} (TMPDIR): cannot write a file there "
            f"({e.strerror or e}); set TMPDIR to a writable folder with free space",
            field="TMPDIR",
            value=str(root),
            rule="must be a writable folder with free space",
        ) from None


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


def _json_safe(obj):
    return json.loads(
        json.dumps(
            obj, default=lambda o: _json_default(o) if not hasattr(o, "__dict__") else vars(o)
        )
    )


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
    # What a complete case folder holds, each file's size and hash (resume checks them).
    summary["files"] = sorted(files)
    summary["file_sizes"] = {name: len(data) for name, data in sorted(files.items())}
    summary["file_sha256"] = {
        name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.items())
    }
    files["summary.json"] = strict_json(_json_safe(summary)).encode()
    return CaseOutcome(task.case_id, _json_safe(summary), files)


def _error_outcome(task: CaseTask, message: str) -> CaseOutcome:
    """A case that ended without a result of its own (its worker died, say)."""
    summary = _new_summary(task)
    summary.update(status="error", message=message, worker_pid=None)
    return _outcome(task, summary, {}, 0.0)


def _write_case(cases_dir: Path, outcome: CaseOutcome) -> None:
    """Write ``outcome``'s folder atomically; RunError (naming the file) if it cannot be
    written, leaving no staging folder behind."""
    final = cases_dir / outcome.case_id
    staging = cases_dir / f".staging-{outcome.case_id}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
    target = staging
    try:
        staging.mkdir(parents=True)
        for name, data in outcome.files.items():
            target = staging / name
            with open(target, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        target = final
        if final.exists():  # --no-resume: replace the old result
            trash = cases_dir / f".trash-{outcome.case_id}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
            os.rename(final, trash)
            os.rename(staging, final)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(staging, final)
    except OSError as e:
        shutil.rmtree(staging, ignore_errors=True)
        raise _write_error(
            e, target, f" (case {outcome.case_id} is not recorded; a rerun runs it)"
        ) from None


class FolderLock:
    """The advisory lock (``flock``) of an output folder, on its ``.lock`` file, which
    holds the owner's pid. Released by :meth:`release` or when the owner dies."""

    def __init__(self, folder: Path, *, wait: bool = True):
        self._fh = None
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        fh = open(folder / ".lock", "a+")
        try:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                fh.seek(0)
                owner = fh.read().strip() or "unknown"
                what = f"--out {folder}: the folder is in use by another run (pid {owner})"
                if not wait:
                    raise RunError(
                        f"{what}; not waiting (--no-wait)",
                        field="--out",
                        value=str(folder),
                        rule="one run at a time per output folder",
                    ) from None
                print(
                    f"{what}; waiting for it to finish (--no-wait refuses instead)",
                    file=sys.stderr,
                    flush=True,
                )
                fcntl.flock(fh, fcntl.LOCK_EX)
            fh.seek(0)
            fh.truncate()
            fh.write(f"{os.getpid()}\n")
            fh.flush()
        except BaseException:
            fh.close()
            raise
        self._fh = fh

    def release(self) -> None:
        if self._fh is not None:
            self._fh.close()  # closing the file releases the lock
            self._fh = None


def _owner_alive(name: str) -> bool:
    """Is the process that made the staging or trash folder ``name`` (``.staging-<case
    id>-<pid>-<tag>``) still running? A name without a pid has no live owner."""
    parts = name.split("-")
    if len(parts) != 4 or not parts[2].isdigit():
        return False
    pid = int(parts[2])
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True


def _remove_stale(cases_dir: Path) -> None:
    """Remove the staging and trash folders whose owner is gone."""
    for pattern in (".staging-*", ".trash-*"):
        for stale in cases_dir.glob(pattern):
            if not _owner_alive(stale.name):
                shutil.rmtree(stale, ignore_errors=True)


def _read_json(path: Path) -> dict | None:
    """The JSON object in ``path``, or None if it is missing or damaged."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _is_file_name(name) -> bool:
    return isinstance(name, str) and name not in ("", ".", "..") and "/" not in name


def _intact(folder: Path, summary: dict) -> bool:
    """Does ``folder`` hold every file ``summary`` lists, each of the size and hash it
    records (a folder written before sizes and hashes were recorded: each file present)?"""
    names = summary.get("files", [])
    if not isinstance(names, list) or not all(_is_file_name(n) for n in names):
        return False
    sizes, hashes = summary.get("file_sizes"), summary.get("file_sha256")
    if sizes is None and hashes is None:
        return all((folder / n).is_file() for n in names)
    if not isinstance(sizes, dict) or not isinstance(hashes, dict):
        return False
    for name in names:
        try:
            data = (folder / name).read_bytes()
        except OSError:
            return False
        if sizes.get(name) != len(data) or hashes.get(name) != hashlib.sha256(data).hexdigest():
            return False
    return True


def _case_summary(folder: Path) -> dict | None:
    """The summary of the case folder ``folder`` if the case is whole: a readable summary
    with a string status, and every file it lists intact; else None (the case is run
    again)."""
    summary = _read_json(folder / "summary.json")
    if summary is None or not isinstance(summary.get("status"), str):
        return None
    return summary if _intact(folder, summary) else None


def _done(cases_dir: Path, cid: str, retry_failed: bool) -> bool:
    """Is case ``cid`` recorded, whole (see :func:`_case_summary`), and, with
    ``retry_failed``, recorded as ok? A damaged case folder is run again."""
    summary = _case_summary(cases_dir / cid)
    if summary is None:
        return False
    return summary["status"] == STATUS_OK or not retry_failed


def _as_written(v):
    """Sweep values as a spec writes them, for labels: a free value is "free", not null."""
    if isinstance(v, dict):
        return {k: _as_written(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_as_written(x) for x in v]
    return "free" if v is None else v
