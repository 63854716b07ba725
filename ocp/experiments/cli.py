"""The ``ocp`` command (also ``python -m ocp``).

    ocp run [SPEC.toml] [--out DIR] [--workers N] [--scheduler ADDRESS] [--resume/--no-resume]
            [--retry-failed] [--no-wait]
    ocp models
    ocp show MODEL_OR_URDF [--equations] [--latex]
    ocp solve | feedforward | simulate | identify MODEL ...   (one-off runs; see --help)

Exit codes: 0 when everything succeeded, 1 when some case failed (a summary is printed;
a solve case fails when its verdict does, its status naming the failed checks) or the run
could not go on (a full disk, unwritable scratch space, the Dask scheduler lost),
2 for a bad spec or bad arguments, 130 when interrupted (Ctrl-C) and 143 when terminated
(SIGTERM); a rerun resumes.
"""

from __future__ import annotations

import gc
import inspect
import os
import re
import sys
import textwrap
from pathlib import Path

import numpy as np

from models.units import POSITION_UNIT, display_unit, joint_unit
from ocp.experiments.arguments import (  # noqa: F401 (UsageError: part of the command's API)
    UsageError,
    _flag_of,
    _join_negative_values,
    _model_section,
    _shortcut_spec,
    build_parser,
    refuse_unrecognized,
)

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


INTERRUPTED = "interrupted: rerun the same command to resume; finished cases are kept"
STOPPED = "stopped: finished cases are kept; rerun the same command to run the rest"


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, a batch scheduler, ``kill``): stops a run the way Ctrl-C does."""


def _on_sigterm(signum, frame):
    # The first SIGTERM stops the run; later ones (a supervisor that repeats it) must not
    # interrupt the clean-up it starts, nor kill the process while it exits with 143.
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _note_stop(Terminated)
    raise Terminated


def _on_sigint(signum, frame):
    # Python's own behaviour (raise KeyboardInterrupt), noted for a case run in this
    # process: native code (IPOPT) may swallow the exception and go on.
    _note_stop(KeyboardInterrupt)
    raise KeyboardInterrupt


def _note_stop(kind: type[BaseException]) -> None:
    executors = sys.modules.get("ocp.experiments.executors")  # no case ran if not imported
    if executors is not None:
        executors.note_stop(kind)


def _interrupted(e: KeyboardInterrupt) -> int:
    return EXIT_TERMINATED if isinstance(e, Terminated) else EXIT_INTERRUPTED


_SENTENCE_END = re.compile(
    r"(?<!\b[A-Z])(?<!\bpp)(?<!\bProc)(?<!\bvs)(?<!e\.g)(?<!i\.e)[.!?](?=\s|$)"
)


def first_sentence(doc: str) -> str:
    """The first sentence of a docstring (paragraphs joined until one ends)."""
    text = ""
    for para in re.split(r"\n\s*\n", inspect.cleandoc(doc or "")):
        text = f"{text} {' '.join(para.split())}".strip()
        m = _SENTENCE_END.search(text)
        if m:
            text = text[: m.end()]
            break
    return text.replace("``", "")


def _print_models() -> None:
    from models.catalogue import CATALOGUE
    from ocp.experiments.model_params import builtin_parameters

    print(
        "Built-in models: a spec's model.builtin, with params = { NAME = VALUE, ... }"
        " (on the command line: --param NAME=VALUE)"
    )
    for name, fn in sorted(CATALOGUE.items()):
        params = builtin_parameters(name)
        print(name)
        for line in textwrap.wrap(first_sentence(fn.__doc__), 88):
            print(f"    {line}")
        line = "    params:"
        for i, item in enumerate(params or ["none"]):  # wrap between parameters only
            item += "," if i < len(params) - 1 else ""
            if len(line) + 1 + len(item) > 92 and line.strip() != "params:":
                print(line)
                line = "     "
            line += " " + item
        print(line)


def _show(args) -> None:
    from ocp.experiments.validation import check_model

    _, robot = check_model(_model_section(args), "ocp show")
    if args.equations or args.latex:
        import models

        eq = models.equations(robot)
        print(eq.latex() if args.latex else eq.text())
        return
    print(f"robot: {robot.name}   dof: {robot.n_dof}   total mass: {robot.total_mass:.6g} kg")
    print(
        f"gravity: {robot.gravity.tolist()} m/s^2   tool: xyz {(np.round(robot.tool_xyz, 6) + 0.0).tolist()} rpy {(np.round(robot.tool_rpy, 6) + 0.0).tolist()}"
    )
    print("joints:")
    for j in robot.joints:
        unit = POSITION_UNIT[j.type]
        speed, force = joint_unit("qd", unit), joint_unit("tau", unit)
        lim = j.limits

        def bound(v, default: str) -> str:
            return default if v is None else f"{v:g}"

        print(
            f"  {j.name:<20} {j.type:<9} axis {np.round(j.axis, 6).tolist()}  origin xyz {(np.round(j.origin_xyz, 6) + 0.0).tolist()}"
            f" rpy {(np.round(j.origin_rpy, 6) + 0.0).tolist()}\n"
            f"  {'':<20} limits: q [{bound(lim.lower, '-inf')}, {bound(lim.upper, 'inf')}] {unit},"
            f" |qd| <= {bound(lim.velocity, 'inf')} {speed}, |tau| <= {bound(lim.effort, 'inf')} {force};"
            f" viscous {j.viscous:g}, coulomb {j.coulomb:g} {force}, armature {j.armature:g}"
            f"{'' if j.actuated else '  (passive)'}"
        )
        if j.drive is not None:
            d = j.drive
            rated = ", ".join(
                f"{k} {getattr(d, k):g}"
                for k in ("torque_constant", "peak_torque", "continuous_torque", "max_speed")
                if getattr(d, k) is not None
            )
            print(
                f"  {'':<20} drive: r {d.gear_ratio:g}, eta {d.efficiency:g}/{d.eta_back:g},"
                f" J_m {d.rotor_inertia:g} kg*m^2 (r^2 J_m {d.reflected_inertia:g}),"
                f" R {d.resistance:g} ohm{', ' + rated if rated else ''}"
                f"{', envelope' if d.torque_speed is not None else ''}"
            )
    print("links:")
    for lk in robot.links:
        I = lk.inertia
        print(
            f"  {lk.name:<20} mass {lk.mass:.6g} kg  com {np.round(lk.com, 6).tolist()} m  inertia"
            f" [Ixx Iyy Izz Ixy Ixz Iyz] = {np.round([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]], 8).tolist()} kg*m^2"
        )
    _show_collision_geometry(robot, _model_section(args))


def _show_collision_geometry(robot, model: dict) -> None:
    """The collision bodies a URDF model's <collision> primitives give (meshes are not
    read): one line per link, and which links need geometry of their own."""
    if "urdf" not in model:
        return
    import models

    geo = models.collision_geometry(robot, model["urdf"], locked=model.get("locked"))
    print("collision bodies (URDF primitives; meshes are not read):")
    for lk in robot.links:
        bodies = geo.of(lk.name)
        if not bodies:
            print(f"  {lk.name:<20} none: give task.solve.collisions.geometry for it")
        for b in bodies:
            if isinstance(b, models.LinkSphere):
                where = f"sphere center {np.round(b.center, 6).tolist()}"
            else:
                where = f"capsule {np.round(b.a, 6).tolist()} to {np.round(b.b, 6).tolist()}"
            print(f"  {lk.name:<20} {where} m, radius {b.radius:.6g} m")
    for note in geo.notes:
        print(f"  note: {note}")


def _round_line(i: int, r) -> str:
    """A refinement round as one progress line."""
    residual = "" if r.residual != r.residual else f"  residual {r.residual:.2e}"
    return (
        f"  round {i}: {r.intervals} intervals, {r.iterations} iterations, {r.time:.2g} s"
        f"{residual}  {r.violations} limit violation(s) on the dense samples"
        f"{'' if r.success else '  (did not converge)'}"
    )


def _console(args) -> None:
    """What a one-off ``ocp solve`` prints while it runs, on stderr: a line per refinement
    round on a terminal or with --verbose (plus IPOPT's iterations), nothing with --quiet."""
    from ocp.experiments import cases

    cases.CONSOLE.update(progress=None, print_level=0)
    if args.quiet or not (args.verbose or sys.stderr.isatty()):
        return
    count = iter(range(10**6))

    def progress(r) -> None:
        print(_round_line(next(count), r), file=sys.stderr, flush=True)

    cases.CONSOLE.update(progress=progress, print_level=5 if args.verbose else 0)


def _usage_message(e: Exception, shortcut: bool) -> str:
    from ocp.experiments.schema import SpecError

    msg = str(e)
    if shortcut and isinstance(e, SpecError):
        msg = re.sub(
            r"locked = \{ ((?:\S+ = VALUE(?:, )?)+) \}",
            lambda m: " ".join(f"--lock {n}=VALUE" for n in re.findall(r"(\S+) = VALUE", m[1])),
            msg,
        )
        flag = _flag_of(e.key)
        if flag and not e.detail.startswith("unknown"):
            msg += f" (set with {flag})"
    return msg


def _out_dir(args, spec) -> Path:
    """The output folder, created now so that a bad one is an argument error (exit 2)."""
    out = Path(args.out) if args.out else Path("out") / spec.name
    what = f"--out {args.out}" if args.out else f"output folder {out} (choose one with --out)"
    bad = {"field": "--out", "value": str(out)}  # --out chooses the folder, given or not
    if out.exists() and not out.is_dir():
        raise UsageError(f"{what}: exists and is not a folder", **bad, rule="must be a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(
            f"{what}: cannot create the folder ({e.strerror or e})",
            **bad,
            rule="must be a folder that can be created",
        ) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise UsageError(f"{what}: the folder is not writable", **bad, rule="must be writable")
    return out


def _wrap(text: str, indent: str) -> list[str]:
    lines = []
    for para in str(text).splitlines() or [""]:
        lines += textwrap.wrap(para, 100, initial_indent=indent, subsequent_indent=indent) or []
    return lines


def _cost_text(row: dict) -> str:
    """'cost 722.38 N²·m²·s' for a solve case's row (its unit from the summary; a weighted
    sum of several terms, or a sum over revolute and prismatic joints, has none)."""
    cost = row.get("cost")
    if not isinstance(cost, (int, float)):
        return "no cost" + (" (not converged)" if row.get("status") == "failed" else "")
    text = f"cost {cost:.6g}"
    unit = row.get("cost_unit")
    if unit:
        return f"{text} {display_unit(unit)}"
    solve = ((row.get("spec") or {}).get("task") or {}).get("solve") or {}
    objective = solve.get("objective", "torque")
    if isinstance(objective, dict) and len(objective) > 1:
        return f"{text} (weighted sum of {', '.join(objective)}: no single unit)"
    return f"{text} (no single unit: revolute and prismatic joints)"


def _ratio(r: float) -> str:
    """``r`` to 2 decimals, with more when that would hide that it exceeds 1."""
    text = f"{r:.2f}"
    return text if r <= 1 or float(text) > 1 else f"{r:.10g}"


def _peak_text(row: dict) -> str:
    """'peak effort 0.48, velocity 1.00 of limits' (peak / limit on the dense samples)."""
    if "verdict" not in row or row.get("residual") is None:  # nothing was measured
        return ""
    peaks = [
        f"{name} {_ratio(row[key])}"
        for name, key in (("effort", "peak_effort_ratio"), ("velocity", "peak_velocity_ratio"))
        if isinstance(row.get(key), (int, float))
    ]
    return f"peak {', '.join(peaks)} of limits" if peaks else "no effort or velocity limits"


def _solve_line(row: dict, folder: Path) -> str:
    """The one-line result of ``ocp solve``: status, cost with its unit, iterations and time
    over all refinement rounds, the peak limit ratios and the case's folder."""
    parts = [str(row.get("status", "?")), _cost_text(row)]
    iterations = row.get("total_iterations", row.get("iterations"))
    if isinstance(iterations, int):
        parts.append(f"{iterations} iteration{'' if iterations == 1 else 's'}")
    seconds = row.get("total_time", row.get("wall_time"))
    if isinstance(seconds, (int, float)):
        parts.append(f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s")
    parts.append(_peak_text(row))
    return "  ".join(p for p in parts if p) + f"  → {folder}/"


def _task_line(row: dict, folder: Path) -> str:
    """The one-line result of ``ocp feedforward``, ``simulate`` and ``identify``: status, duration,
    ∫τᵀτ dt with its unit, the table's peak limit ratios or the tracking error, the folder."""
    parts = [str(row.get("status", "?"))]
    if isinstance(row.get("T"), (int, float)):
        parts.append(f"T {row['T']:.4g} s")
    cost, unit = row.get("cost"), row.get("cost_unit")
    if isinstance(cost, (int, float)):
        parts.append(f"∫τᵀτ dt {cost:.6g}" + (f" {display_unit(unit)}" if unit else ""))
    peaks = [
        f"{name} {_ratio(row[key])}"
        for name, key in (("effort", "peak_effort_ratio"), ("velocity", "peak_velocity_ratio"))
        if isinstance(row.get(key), (int, float))
    ]
    if peaks:
        parts.append(f"peak {', '.join(peaks)} of limits")
    elif row.get("task") == "feedforward":
        parts.append("no effort or velocity limits")
    ident = row.get("identification")
    if isinstance(ident, dict) and ident.get("names"):
        rms = max(ident.get("residual_rms") or [float("nan")])
        parts.append(
            f"{len(ident['names'])} base parameters, residual RMS ≤ {rms:.3g} (N·m or N), "
            f"condition number {ident.get('condition_number', float('nan')):.3g}"
        )
    tracking = row.get("tracking_error") or (row.get("tracking") or {})
    if isinstance(tracking, dict) and isinstance(tracking.get("max"), (int, float)):
        parts.append(f"tracking error max {tracking['max']:.3g} (rad or m, by joint)")
    return "  ".join(parts) + f"  → {folder}/"


def _report(
    result, retry_failed: bool = False, command: str | None = None, quiet: bool = False
) -> int:
    """Print what a run did (for ``ocp solve``: its one-line result) and return the exit
    code: 1 when some case failed, else 0."""
    from ocp.experiments.forms import case_label

    rows = result.rows
    if command in ("solve", "feedforward", "simulate", "identify") and len(rows) == 1:
        row = rows[0]
        line = _solve_line if command == "solve" else _task_line
        print(line(row, result.out_dir))
        if not quiet:
            files = sorted({*row.get("files", ()), "summary.json", "summary.csv"})
            print(f"  files: {', '.join(files)}")
        message = str(row.get("message") or "")
        if row.get("status") != "ok" and message:
            for text in _wrap(message, "  "):
                print(text)
        if result.n_failed:
            print(
                f"error: 1 case(s) failed (see {result.out_dir / 'summary.json'})",
                file=sys.stderr,
            )
            return EXIT_FAILED
        return EXIT_OK
    n_new = len(rows) - result.n_skipped
    head = f"{len(rows)} case(s): {result.n_ok} ok, {result.n_failed} failed"
    if result.n_skipped:
        head += f" ({n_new} run now, {result.n_skipped} skipped: already done in an earlier run)"
    print(f"{head}  ->  {result.out_dir}")
    for r in rows:
        cost = r.get("cost")  # a failed solve's last iterate has a cost that means nothing
        ok = r.get("status") == "ok"
        cost_s = f"{cost:.6g}" if ok and isinstance(cost, (int, float)) else "-"
        params = case_label(r.get("parameters") or {})
        line = f"  {r.get('case_id')}  {r.get('status', '?'):<7} cost {cost_s:<12} {params}"
        message = str(r.get("message") or "")
        if message and len(line) + 2 + len(message) <= 100 and "\n" not in message:
            print(f"{line}  {message}")
        else:
            print(line.rstrip())
            for text in _wrap(message, "      ") if message else []:
                print(text)
    return _failed(result, retry_failed)


def _failed(result, retry_failed: bool) -> int:
    """EXIT_FAILED, and a line on stderr, when some case failed; else EXIT_OK."""
    if result.n_failed:
        # with --retry-failed nothing failed was skipped; else some failures may be old ones
        hint = "; --retry-failed reruns them" if result.n_skipped and not retry_failed else ""
        print(
            f"error: {result.n_failed} case(s) failed (see {result.out_dir / 'summary.csv'}){hint}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Run the ``ocp`` command with ``argv`` (default ``sys.argv[1:]``); returns the exit
    code (0 ok, 1 some case failed, 2 bad spec or arguments, 130 interrupted)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    argv = _join_negative_values(parser, argv)
    args, extra = parser.parse_known_args(argv)  # exits 2 on bad arguments
    if extra:
        refuse_unrecognized(parser, args.command, argv, extra)
    from ocp.experiments.schema import SpecError
    from ocp.experiments.validation import load_spec, validate

    shortcut = args.command in ("show", "solve", "feedforward", "simulate", "identify")
    try:
        if args.command == "models":
            _print_models()
            return EXIT_OK
        if args.command == "show":
            _show(args)
            return EXIT_OK
        if args.command == "run" and args.workers is not None and args.workers < 1:
            raise UsageError.broken("--workers", args.workers, "must be >= 1", got=args.workers)
        if args.command == "run" and args.retry_failed and not args.resume:
            raise UsageError(
                "--retry-failed needs --resume (--no-resume reruns every case)",
                field="--retry-failed",
                value=True,
                rule="needs --resume",
            )
        if args.command == "run":
            if args.spec:
                spec = load_spec(args.spec)
            else:
                from ocp.experiments.validation import default_spec

                spec = default_spec()
        else:
            spec = validate(_shortcut_spec(args), f"ocp {args.command}")
        out = _out_dir(args, spec)
    except (SpecError, ValueError, FileNotFoundError) as e:
        print(f"error: {_usage_message(e, shortcut)}", file=sys.stderr)
        return EXIT_USAGE

    from ocp.experiments import runner
    from ocp.experiments.executors import _available_cores
    from ocp.experiments.store import RunError

    retry_failed = bool(getattr(args, "retry_failed", False))
    kw = {"retry_failed": True} if retry_failed else {}
    if args.command == "solve":
        _console(args)
    try:
        if shortcut:  # one case, in this process, its files in the folder itself
            result = runner.run_single(spec, out)
        else:
            result = runner.run_experiment(
                spec,
                out,
                workers=args.workers if args.workers is not None else _available_cores(),
                scheduler=args.scheduler,
                scheduler_timeout=args.scheduler_timeout,
                resume=args.resume,
                progress=args.progress,
                wait=args.wait,
                **kw,
            )
    except KeyboardInterrupt as e:
        print(INTERRUPTED, file=sys.stderr)
        return _interrupted(e)
    except RunError as e:  # a full disk, the scheduler lost: not bad input
        for line in [str(e), *getattr(e, "__notes__", ())]:
            print(f"error: {line}", file=sys.stderr)
        print(STOPPED, file=sys.stderr)
        return EXIT_FAILED
    except (SpecError, ValueError, OSError) as e:
        print(f"error: {_usage_message(e, shortcut)}", file=sys.stderr)
        return EXIT_USAGE
    return _report(result, retry_failed, args.command, bool(getattr(args, "quiet", False)))


def _entry() -> int:
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        code = main()
        # Everything is written and closed. Exempt the live objects from the collections
        # at interpreter shutdown, which would otherwise take ~0.13 s walking CasADi and
        # matplotlib objects that the OS reclaims anyway.
        gc.freeze()
        return code
    except KeyboardInterrupt as e:  # outside a run (e.g. while importing or validating)
        print("interrupted", file=sys.stderr)
        return _interrupted(e)
    except BrokenPipeError:  # e.g. `ocp show ... | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(_entry())
