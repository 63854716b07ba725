"""The ``ocp`` command's arguments: the parser, and the one-off commands' (solve,
feedforward, simulate, show) arguments as a spec dict, which then goes through the same
validation and adapter as a spec file."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from models.errors import InputError
from models.units import PARAMETER_UNITS, quantity_unit

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


#: Units of a per-joint option on a mix of revolute and prismatic joints ("N*m or N").
_BOTH = {q: quantity_unit(q, ["rad", "m"]) for q in ("effort", "velocity")}


class UsageError(InputError):
    """Bad arguments (exit code 2); ``field`` names the flag or argument where known."""


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, e.g. 0.5,-1.2, got {text!r}"
        ) from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    return vals


def _one_or_many(v: list[float]):
    return v[0] if len(v) == 1 else v


def _kv(text: str) -> tuple[str, object]:
    """NAME=VALUE; VALUE is read as a TOML value (1, 2.5, true, [1, 2], "text"), and a
    bare word that is no TOML value is a string."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    k, v = (x.strip() for x in text.split("=", 1))
    if not k:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r} (no NAME)")
    try:
        return k, tomllib.loads(f"v = {v}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return k, float(v)  # e.g. .5, which TOML does not read
    except ValueError:
        return k, v


#: What ``--objective`` takes, for its errors.
_OBJECTIVE_RULE = "a term name, or NAME=WEIGHT pairs separated by commas"


def _objective(text: str) -> str | dict[str, object]:
    """``--objective``: a term name (``torque``), or weights ``torque=1,acceleration=0.01``
    as a table, as a spec writes them. Only the syntax is checked here; the terms and the
    weights are checked by the spec's own check (which names ``--objective``).

    Raises
    ------
    UsageError
        for weights that are not NAME=WEIGHT pairs, or a term given twice.
    """
    if "=" not in text and "," not in text:
        return text.strip()
    out: dict[str, object] = {}
    for item in text.split(","):
        name, eq, weight = (x.strip() for x in item.partition("="))
        if not (name and eq and weight):
            raise UsageError(
                f"--objective: expected NAME=WEIGHT pairs separated by commas, e.g. "
                f"torque=1,acceleration=0.01, got {text!r} "
                + (f"(at {item.strip()!r})" if item.strip() else "(an empty entry)"),
                field="--objective",
                value=text,
                rule=_OBJECTIVE_RULE,
            )
        if name in out:
            raise UsageError(
                f"--objective: term {name!r} is given twice in {text!r}",
                field="--objective",
                value=text,
                rule="each term once",
            )
        try:
            out[name] = float(weight)
        except ValueError:
            out[name] = weight  # not a number: the spec check says what a weight must be
    return out


def _model_section(args) -> dict:
    from models.catalogue import CATALOGUE

    target = args.model
    model: dict = {}
    if target in CATALOGUE:
        model["builtin"] = target
        for flag in ("base", "tip", "lock"):
            if getattr(args, flag, None):
                raise UsageError(
                    f"--{flag} applies to URDF models, not to the built-in '{target}'",
                    field=f"--{flag}",
                    value=getattr(args, flag),
                    rule="applies to URDF models only",
                )
        if args.param:
            model["params"] = dict(args.param)
    elif target.endswith(".urdf") or Path(target).is_file():
        if args.param:
            raise UsageError(
                "--param sets built-in constructor arguments; for a URDF use --base, --tip, --lock",
                field="--param",
                value=args.param,
                rule="applies to built-in models only",
            )
        model["urdf"] = str(Path(target).resolve())
        for k in ("base", "tip"):
            if getattr(args, k, None):
                model[k] = getattr(args, k)
        if getattr(args, "lock", None):
            for k, v in args.lock:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise UsageError(
                        f"--lock {k}={v}: the value must be a number [rad or m]",
                        field=f"--lock {k}",
                        value=v,
                        rule="must be a number [rad or m]",
                    )
            model["locked"] = {k: float(v) for k, v in args.lock}
    else:
        raise UsageError(
            f"model: unknown model '{target}' (built-ins: {', '.join(sorted(CATALOGUE))}; "
            "or give a .urdf path)",
            field="model",
            value=target,
            rule="must be a built-in model name or a .urdf path",
        )
    if getattr(args, "payload", None) is not None:
        model["payload_mass"] = args.payload
    if getattr(args, "drive", None):  # [model.drives]: one value for every joint
        model["drives"] = dict(args.drive)
    return model


def _add_pairs(p: argparse.ArgumentParser, flag: str, metavar: str, help_text: str) -> None:
    """A repeatable ``flag KEY=VALUE``, collected as a list of (key, value) (empty if not given)."""
    p.add_argument(flag, type=_kv, action="append", default=[], metavar=metavar, help=help_text)


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="a built-in model name (see `ocp models`) or a URDF file")
    _add_pairs(
        p, "--param", "NAME=VALUE", "built-in constructor parameter, e.g. --param m1=2 (repeatable)"
    )
    p.add_argument("--base", help="URDF: base link of the chain")
    p.add_argument("--tip", help="URDF: tip link of the chain")
    _add_pairs(p, "--lock", "JOINT=VALUE", "URDF: freeze a joint at a value (repeatable)")
    _add_pairs(
        p,
        "--drive",
        "FIELD=VALUE",
        "a models.Drive field for every joint, as in [model.drives], e.g. --drive "
        "gear_ratio=50 --drive torque_constant=0.1 --drive resistance=0.4 (repeatable)",
    )


def _add_out_arg(p: argparse.ArgumentParser) -> None:
    """A one-off command's output folder (no case store: the files land in it)."""
    p.add_argument(
        "--out",
        help="output folder (default: out/<command>_<model>); a rerun overwrites its files",
    )


def _add_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", help="output folder (default: out/<spec name>)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: the cores this process may use)",
    )
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument(
        "--scheduler-timeout",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="with --scheduler: seconds to connect, handshake and find a worker (default 30)",
    )
    p.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="skip cases already done in the output folder (default: on)",
    )
    p.add_argument(
        "--wait",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="when another run holds the output folder, wait for it (default); "
        "--no-wait refuses instead",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="with --resume, rerun the cases recorded as failed (the ok ones are kept)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: only when stderr is a terminal)",
    )


def _version() -> str:
    """The installed distribution's version (robot-ocp), or "unknown" from a bare checkout."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("robot-ocp")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ocp`` command (sub-commands run, models, show, solve,
    feedforward, simulate, identify)."""
    parser = argparse.ArgumentParser(
        prog="ocp",
        description="Robot optimal control: minimum-torque motions, feedforward tables, experiments.",
        epilog="Exit codes: 0 success, 1 some case failed or the run could not go on "
        "(a full disk, the Dask scheduler lost), 2 bad spec or arguments, "
        "130 interrupted (Ctrl-C), 143 terminated (SIGTERM). Joint vectors are comma-separated: --q0 -1.57,0 (or --q0=-1.57,0).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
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

    vector = "comma-separated, one per joint"
    p = sub.add_parser("solve", help="one optimal-control solve")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help=f"start configuration ({vector})")
    p.add_argument("--qT", type=_floats, required=True, help="goal configuration")
    p.add_argument(
        "--T", type=_floats, required=True, help="horizon [s], or T_min,T_max for a free horizon"
    )
    p.add_argument("--qd0", type=_floats, help="start velocities, one or per joint (default 0)")
    p.add_argument("--qdT", type=_floats, help="goal velocities, one or per joint (default 0)")
    p.add_argument(
        "--objective",
        default="torque",
        metavar="TERM|TERM=WEIGHT,...",
        help="torque, time, power, abs_power, electrical_energy, acceleration or jerk, or a weighted sum of "
        "them, e.g. torque=1,acceleration=0.01 (default torque)",
    )
    p.add_argument(
        "--method", default="hermite_simpson", choices=["trapezoidal", "hermite_simpson", "radau"]
    )
    p.add_argument("--N", type=int, default=25, help="number of mesh intervals (default 25)")
    p.add_argument("--degree", type=int, default=3, help="Radau degree, 1-9 (default 3)")
    p.add_argument("--formulation", default="inverse", choices=["inverse", "forward"])
    p.add_argument("--solver", default="ipopt", choices=["ipopt", "fatrop"])
    p.add_argument("--max-iter", type=int, default=1000, help="solver iterations (default 1000)")
    p.add_argument(
        "--tolerance",
        type=float,
        help="max dynamics residual between the nodes, relative to the effort limits "
        "(default 1e-3)",
    )
    p.add_argument(
        "--max-refinements",
        type=int,
        help="mesh refinements allowed to reach the tolerance (default 8; 0: solve once)",
    )
    p.add_argument(
        "--effort", type=_floats, help=f"torque limits [{_BOTH['effort']}], one or per joint"
    )
    p.add_argument(
        "--velocity", type=_floats, help=f"velocity limits [{_BOTH['velocity']}], one or per joint"
    )
    p.add_argument("--q-lower", type=_floats, help="lower position limits, one or per joint")
    p.add_argument("--q-upper", type=_floats, help="upper position limits, one or per joint")
    p.add_argument(
        "--payload",
        type=float,
        help=f"payload mass [{PARAMETER_UNITS['payload_mass']}] at the tool",
    )
    p.add_argument("--feedforward", action="store_true", help="also write the feedforward table")
    p.add_argument(
        "--rate",
        type=float,
        default=1000.0,
        help="controller rate [Hz]: trajectory.csv, the table and the dense limit checks (default 1000)",
    )
    talk = p.add_mutually_exclusive_group()
    talk.add_argument(
        "--verbose",
        action="store_true",
        help="print IPOPT's iterations and a line per refinement round on stderr",
    )
    talk.add_argument(
        "--quiet", action="store_true", help="print only the result line (no progress)"
    )
    _add_out_arg(p)

    p = sub.add_parser("feedforward", help="a ruckig reference and its feedforward torque table")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help=f"start configuration ({vector})")
    p.add_argument("--qT", type=_floats, required=True, help="goal configuration")
    p.add_argument("--v-max", type=_floats, required=True, help="velocity limits, one or per joint")
    p.add_argument("--a-max", type=_floats, required=True, help="acceleration limits")
    p.add_argument("--j-max", type=_floats, required=True, help="jerk limits")
    p.add_argument("--rate", type=float, default=1000.0, help="table rate [Hz]")
    p.add_argument(
        "--fit",
        "--fit-to-limits",
        action="store_true",
        help="stretch time to fit the effort limits",
    )
    p.add_argument(
        "--retime",
        action="store_true",
        help="retime the reference along its path: the fastest timing within the limits",
    )
    p.add_argument(
        "--payload",
        type=float,
        help=f"payload mass [{PARAMETER_UNITS['payload_mass']}] at the tool",
    )
    _add_out_arg(p)

    p = sub.add_parser("simulate", help="simulate the robot under a constant torque")
    _add_model_args(p)
    p.add_argument("--q0", type=_floats, required=True, help=f"initial configuration ({vector})")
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
    p.add_argument(
        "--payload",
        type=float,
        help=f"payload mass [{PARAMETER_UNITS['payload_mass']}] at the tool",
    )
    _add_out_arg(p)

    p = sub.add_parser(
        "identify",
        help="identify the dynamic parameters from measured trajectories",
        description="Identify the base parameters (ocp.identify) from saved Trajectories "
        "(.npz from Trajectory.save) with measured q and tau; writes identification.json "
        "and, when realisable, robot.json.",
    )
    _add_model_args(p)
    p.add_argument("--data", nargs="+", required=True, help="measured trajectories (.npz)")
    p.add_argument("--validation", nargs="+", help="trajectories to report the torque RMS on")
    p.add_argument(
        "--no-consistent",
        dest="consistent",
        action="store_false",
        help="plain weighted least squares (no physical-consistency constraint)",
    )
    p.add_argument("--window", type=float, default=0.05, help="filter window [s]")
    _add_out_arg(p)
    return parser


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """The option strings (of every sub-command) that take a value."""
    out: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for p in action.choices.values():
                out |= _value_options(p)
        elif action.option_strings and action.nargs != 0:
            out.update(action.option_strings)
    return out


_NEGATIVE = re.compile(r"-(\d|\.\d|inf\b|nan\b)", re.IGNORECASE)


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    for action in parser._subparsers._group_actions:  # argparse keeps them here
        if command in getattr(action, "choices", {}):
            return action.choices[command]
    return parser


def _option_names(p: argparse.ArgumentParser) -> set[str]:
    return {o for a in p._actions for o in a.option_strings}


def refuse_unrecognized(
    parser: argparse.ArgumentParser, command: str, argv: list[str], extra: list[str]
) -> None:
    """Exit 2 with the sub-command's usage and what each unrecognized argument may have
    meant: the closest option (``--metod``: did you mean ``--method``?) or, for a bare value
    after a vector option (``--q0 0 0``), that vectors are comma-separated."""
    import difflib

    sub = _subparser(parser, command)
    options = [o for a in sub._actions for o in a.option_strings if o.startswith("--")]
    vector_options = {o for a in sub._actions if a.type is _floats for o in a.option_strings}
    unplaced = list(extra)  # each unrecognized token, once explained
    hints = []
    for i, a in enumerate(argv):  # bare values after a vector option's one value
        name = a.split("=", 1)[0]
        if name not in vector_options:
            continue
        j = i + 1 if "=" in a else i + 2
        values = [a.split("=", 1)[1]] if "=" in a else argv[i + 1 : i + 2]
        while j < len(argv) and argv[j] in unplaced and not argv[j].startswith("--"):
            values.append(argv[j])
            unplaced.remove(argv[j])
            j += 1
        if len(values) > 1:
            hints.append(
                f"{name} {' '.join(values)}: vectors are comma-separated, one argument: "
                f"{name} {','.join(values)}"
            )
    for k, token in enumerate(extra):
        if token not in unplaced or not token.startswith("-"):
            continue
        unplaced.remove(token)
        name = token.split("=", 1)[0]
        close = difflib.get_close_matches(name.lstrip("-"), [o[2:] for o in options], n=1)
        sweep_only = command != "run" and name in _option_names(_subparser(parser, "run"))
        if sweep_only:
            hint = f"{name}: an option of ocp run (sweeps); {sub.prog} runs one case here"
        else:
            hint = f"{name}: did you mean --{close[0]}?" if close else f"{name}: no such option"
        hints.append(hint)
        nxt = extra[k + 1] if k + 1 < len(extra) else None
        if "=" not in token and nxt in unplaced and not nxt.startswith("-"):
            unplaced.remove(nxt)  # the mistyped option's value
    hints += [f"{token}: {sub.prog} takes no such argument" for token in unplaced]
    sub.error("unrecognized arguments: " + " ".join(extra) + " (" + "; ".join(hints) + ")")


def _join_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--q0 -1.57,0`` -> ``--q0=-1.57,0``: argparse would take a value that starts with
    '-' (and is not one plain number) for an option."""
    takes_value = _value_options(parser)
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--":
            out += argv[i:]
            break
        if a in takes_value and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _shortcut_spec(args) -> dict:
    model = _model_section(args)
    cmd = args.command
    if cmd == "solve":
        o = {
            "T": _one_or_many(args.T),
            "q0": args.q0,
            "qT": args.qT,
            "objective": _objective(args.objective),
            "method": args.method,
            "N": args.N,
            "degree": args.degree,
            "formulation": args.formulation,
            "solver": args.solver,
            "max_iter": args.max_iter,
            "feedforward": bool(args.feedforward),
            "rate": args.rate,
            "verify": True,
        }
        for k in ("qd0", "qdT"):
            if getattr(args, k) is not None:
                o[k] = _one_or_many(getattr(args, k))
        for k in ("tolerance", "max_refinements"):  # absent: ocp.solve's defaults
            if getattr(args, k) is not None:
                o[k] = getattr(args, k)
        limits = {
            k: _one_or_many(getattr(args, k))
            for k in ("effort", "velocity", "q_lower", "q_upper")
            if getattr(args, k) is not None
        }
        if limits:
            o["limits"] = limits
    elif cmd == "feedforward":
        o = {
            "q0": args.q0,
            "qT": args.qT,
            "v_max": _one_or_many(args.v_max),
            "a_max": _one_or_many(args.a_max),
            "j_max": _one_or_many(args.j_max),
            "rate": args.rate,
            "fit_to_limits": bool(args.fit),
            "retime": bool(args.retime),
        }
    elif cmd == "identify":
        o = {
            "data": list(args.data),
            "physically_consistent": bool(args.consistent),
            "window": args.window,
        }
        if args.validation:
            o["validation"] = list(args.validation)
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
    name = re.sub(r"[^\w.+-]", "_", f"{cmd}_{Path(args.model).stem}")
    plots = ["trajectory", "arm"] + (
        ["terms"] if cmd == "feedforward" or getattr(args, "feedforward", False) else []
    )
    if cmd == "identify":
        plots = []
    formats = ["npz", "csv"] + (["c_header"] if cmd == "feedforward" else [])
    return {
        "name": name,
        "model": model,
        "task": {"kind": cmd, cmd: o},
        "outputs": {"plots": plots, "formats": formats},
    }


def _flag_of(key: str) -> str | None:
    """The command-line flag that sets spec field ``key`` in the one-off commands."""
    parts = key.split(".")
    if parts[:2] == ["model", "params"] and len(parts) > 2:
        return f"--param {parts[2]}=VALUE"
    if parts[:2] == ["model", "locked"] and len(parts) > 2:
        return f"--lock {parts[2]}=VALUE"
    if parts[:2] == ["model", "drives"] and len(parts) > 2:
        return f"--drive {parts[2]}=VALUE"
    if key in ("model.base", "model.tip"):
        return "--" + parts[1]
    if key == "model.payload_mass":
        return "--payload"
    if key.startswith("model"):
        return "MODEL"
    if parts[0] == "task" and len(parts) >= 4 and parts[2] == "objective":
        return "--objective"  # a weight: task.solve.objective.torque
    if parts[0] == "task" and len(parts) >= 3:
        names = [p for p in parts[2:] if not p.isdigit()]  # task.identify.data.0: --data
        return "--" + names[-1].replace("_", "-") if names else None
    return None
