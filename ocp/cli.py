"""The ``ocp`` command.

    ocp run [SPEC.toml] [--out DIR] [--workers N] [--scheduler ADDRESS] [--resume/--no-resume]
    ocp models
    ocp show MODEL_OR_URDF [--equations] [--latex]
    ocp solve | feedforward | simulate MODEL ...   (one-off runs; see --help of each)

Exit codes: 0 when everything succeeded, 1 when some case failed (a summary is printed),
2 for a bad spec or bad arguments.
"""

from __future__ import annotations

import argparse
import gc
import inspect
import json
import sys
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    return vals


def _one_or_many(v: list[float]):
    return v[0] if len(v) == 1 else v


def _kv(text: str) -> tuple[str, int | float | str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    for conv in (int, float):
        try:
            return k.strip(), conv(v)
        except ValueError:
            pass
    return k.strip(), v.strip()


def _model_section(args) -> dict:
    from models.catalogue import CATALOGUE

    target = args.model
    model: dict = {}
    if target in CATALOGUE:
        model["builtin"] = target
        for flag in ("base", "tip", "lock"):
            if getattr(args, flag, None):
                raise ValueError(f"--{flag} applies to URDF models, not to the built-in '{target}'")
        if args.param:
            model["params"] = dict(args.param)
    elif target.endswith(".urdf") or Path(target).is_file():
        if args.param:
            raise ValueError(
                "--param sets built-in constructor arguments; for a URDF use --base, --tip, --lock"
            )
        model["urdf"] = str(Path(target).resolve())
        for k in ("base", "tip"):
            if getattr(args, k, None):
                model[k] = getattr(args, k)
        if getattr(args, "lock", None):
            for k, v in args.lock:
                if isinstance(v, str):
                    raise ValueError(f"--lock {k}={v}: the value must be a number [rad or m]")
            model["locked"] = {k: float(v) for k, v in args.lock}
    else:
        raise ValueError(
            f"model: unknown model '{target}' (built-ins: {', '.join(sorted(CATALOGUE))}; or give a .urdf path)"
        )
    if getattr(args, "payload", None) is not None:
        model["payload_mass"] = args.payload
    return model


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="a built-in model name (see `ocp models`) or a URDF file")
    p.add_argument(
        "--param",
        type=_kv,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="built-in constructor parameter, e.g. --param m1=2 (repeatable)",
    )
    p.add_argument("--base", help="URDF: base link of the chain")
    p.add_argument("--tip", help="URDF: tip link of the chain")
    p.add_argument(
        "--lock",
        type=_kv,
        action="append",
        default=[],
        metavar="JOINT=VALUE",
        help="URDF: freeze a joint at a value (repeatable)",
    )


def _add_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", help="output folder (default: out/<spec name>)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: number of cores)",
    )
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="skip cases already done in the output folder (default: on)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: only when stderr is a terminal)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ocp`` command (sub-commands run, models, show, solve,
    feedforward, simulate)."""
    parser = argparse.ArgumentParser(
        prog="ocp",
        description="Robot optimal control: minimum-torque motions, feedforward tables, experiments.",
        epilog="Exit codes: 0 success, 1 some case failed, 2 bad spec or arguments.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser(
        "run",
        help="run an experiment spec (no SPEC: the built-in default experiment)",
        description="Run a TOML experiment spec. Without SPEC, runs the built-in default: "
        "the lecture's 2R arm, a minimum-torque swing, its feedforward table and plots.",
    )
    p.add_argument("spec", nargs="?", help="experiment spec (TOML)")
    _add_run_args(p)

    sub.add_parser("models", help="list the built-in models and their parameters")

    p = sub.add_parser("show", help="print a model's joints, limits and inertial parameters")
    _add_model_args(p)
    p.add_argument(
        "--equations", action="store_true", help="print the closed-form equations of motion"
    )
    p.add_argument("--latex", action="store_true", help="print the equations as LaTeX")

    p = sub.add_parser("solve", help="one optimal-control solve")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help="start configuration, e.g. 0,0")
    p.add_argument("--qT", type=_floats, required=True, help="goal configuration")
    p.add_argument(
        "--T", type=_floats, required=True, help="horizon [s], or T_min,T_max for a free horizon"
    )
    p.add_argument(
        "--objective", default="torque", help="torque, time, power, abs_power, acceleration or jerk"
    )
    p.add_argument(
        "--method", default="hermite_simpson", choices=["trapezoidal", "hermite_simpson", "radau"]
    )
    p.add_argument("--N", type=int, default=25, help="number of mesh intervals (default 25)")
    p.add_argument("--degree", type=int, default=3, help="Radau degree, 1-9 (default 3)")
    p.add_argument("--formulation", default="inverse", choices=["inverse", "forward"])
    p.add_argument("--effort", type=_floats, help="torque limits [N*m or N], one or per joint")
    p.add_argument("--payload", type=float, help="payload mass [kg] at the tool")
    p.add_argument("--feedforward", action="store_true", help="also write the feedforward table")
    _add_run_args(p)

    p = sub.add_parser("feedforward", help="a ruckig reference and its feedforward torque table")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help="start configuration, e.g. 0,0")
    p.add_argument("--qT", type=_floats, required=True, help="goal configuration")
    p.add_argument("--v-max", type=_floats, required=True, help="velocity limits, one or per joint")
    p.add_argument("--a-max", type=_floats, required=True, help="acceleration limits")
    p.add_argument("--j-max", type=_floats, required=True, help="jerk limits")
    p.add_argument("--rate", type=float, default=1000.0, help="table rate [Hz]")
    p.add_argument("--fit", action="store_true", help="stretch time to fit the effort limits")
    p.add_argument("--payload", type=float, help="payload mass [kg] at the tool")
    _add_run_args(p)

    p = sub.add_parser("simulate", help="simulate the robot under a constant torque")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help="initial configuration, e.g. 0,0")
    p.add_argument(
        "--qd0",
        type=_floats,
        default=[0.0],
        help="initial velocities, one or per joint (default 0)",
    )
    p.add_argument("--duration", type=float, required=True, help="[s]")
    p.add_argument("--rate", type=float, default=1000.0, help="output rate [Hz]")
    p.add_argument(
        "--torque", type=_floats, help="constant torque, one or per joint (default: passive)"
    )
    p.add_argument(
        "--method", default="cvodes", choices=["cvodes", "idas", "rk", "collocation", "rk4"]
    )
    p.add_argument("--payload", type=float, help="payload mass [kg] at the tool")
    _add_run_args(p)
    return parser


def _print_models() -> None:
    from models.catalogue import CATALOGUE

    for name, fn in sorted(CATALOGUE.items()):
        sig = inspect.signature(fn)
        params = ", ".join(
            f"{k}={v.default!r}" if v.default is not inspect.Parameter.empty else k
            for k, v in sig.parameters.items()
        )
        doc = (fn.__doc__ or "").strip().splitlines()[0] if fn.__doc__ else ""
        print(f"{name}({params})\n    {doc}")


def _show(args) -> None:
    from ocp.experiments import build_robot

    robot = build_robot(_model_section(args))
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
        unit, force = ("m", "N") if j.type == "prismatic" else ("rad", "N*m")
        lim = j.limits

        def bound(v, default: str) -> str:
            return default if v is None else f"{v:g}"

        print(
            f"  {j.name:<20} {j.type:<9} axis {np.round(j.axis, 6).tolist()}  origin xyz {(np.round(j.origin_xyz, 6) + 0.0).tolist()}"
            f" rpy {(np.round(j.origin_rpy, 6) + 0.0).tolist()}\n"
            f"  {'':<20} limits: q [{bound(lim.lower, '-inf')}, {bound(lim.upper, 'inf')}] {unit},"
            f" |qd| <= {bound(lim.velocity, 'inf')} {unit}/s, |tau| <= {bound(lim.effort, 'inf')} {force};"
            f" viscous {j.viscous:g}, coulomb {j.coulomb:g} {force}, armature {j.armature:g}"
            f"{'' if j.actuated else '  (passive)'}"
        )
    print("links:")
    for lk in robot.links:
        I = lk.inertia
        print(
            f"  {lk.name:<20} mass {lk.mass:.6g} kg  com {np.round(lk.com, 6).tolist()} m  inertia"
            f" [Ixx Iyy Izz Ixy Ixz Iyz] = {np.round([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]], 8).tolist()} kg*m^2"
        )


def _shortcut_spec(args) -> dict:
    model = _model_section(args)
    cmd = args.command
    if cmd == "solve":
        o = {
            "T": _one_or_many(args.T),
            "q0": args.q0,
            "qT": args.qT,
            "objective": args.objective,
            "method": args.method,
            "N": args.N,
            "degree": args.degree,
            "formulation": args.formulation,
            "feedforward": bool(args.feedforward),
            "verify": True,
        }
        if args.effort:
            o["limits"] = {"effort": _one_or_many(args.effort)}
    elif cmd == "feedforward":
        o = {
            "q0": args.q0,
            "qT": args.qT,
            "v_max": _one_or_many(args.v_max),
            "a_max": _one_or_many(args.a_max),
            "j_max": _one_or_many(args.j_max),
            "rate": args.rate,
            "fit_to_limits": bool(args.fit),
        }
    else:
        o = {
            "q0": args.q0,
            "qd0": _one_or_many(args.qd0),
            "duration": args.duration,
            "rate": args.rate,
            "method": args.method,
        }
        if args.torque:
            o["torque"] = _one_or_many(args.torque)
    name = f"{cmd}_{Path(args.model).stem}"
    plots = ["trajectory", "arm"] + (
        ["terms"] if cmd == "feedforward" or getattr(args, "feedforward", False) else []
    )
    formats = ["npz", "csv"] + (["c_header"] if cmd == "feedforward" else [])
    return {
        "name": name,
        "model": model,
        "task": {"kind": cmd, cmd: o},
        "outputs": {"plots": plots, "formats": formats},
    }


def _report(result) -> int:
    print(
        f"{len(result.rows)} case(s): {result.n_ok} ok, {result.n_failed} failed, "
        f"{result.n_skipped} skipped (already done)  ->  {result.out_dir}"
    )
    for r in result.rows:
        cost = r.get("cost")  # a failed solve's last iterate has a cost that means nothing
        ok = r.get("status") == "ok"
        cost_s = f"{cost:.6g}" if ok and isinstance(cost, (int, float)) else "-"
        params = json.dumps(r.get("parameters") or {})
        print(
            f"  {r.get('case_id')}  {r.get('status'):<7} cost {cost_s:<12} {params}  {r.get('message', '')[:160]}"
        )
    if result.n_failed:
        print(
            f"error: {result.n_failed} case(s) failed (see {result.out_dir / 'summary.csv'})",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Run the ``ocp`` command with ``argv`` (default ``sys.argv[1:]``); returns the exit
    code (0 ok, 1 some case failed, 2 bad spec or arguments)."""
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 on bad arguments
    from ocp.spec import SpecError, load_spec, validate

    try:
        if args.command == "models":
            _print_models()
            return EXIT_OK
        if args.command == "show":
            _show(args)
            return EXIT_OK
        if args.command == "run":
            spec = load_spec(args.spec) if args.spec else None
        else:
            spec = validate(_shortcut_spec(args), f"ocp {args.command}")
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
    except (SpecError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE

    from ocp.experiments import run_experiment

    try:
        result = run_experiment(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            progress=args.progress,
        )
    except (SpecError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    return _report(result)


def _entry() -> int:
    try:
        code = main()
        # Everything is written and closed. Exempt the live objects from the collections
        # at interpreter shutdown, which would otherwise take ~0.13 s walking CasADi and
        # matplotlib objects that the OS reclaims anyway.
        gc.freeze()
        return code
    except BrokenPipeError:  # e.g. `ocp show ... | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(_entry())
