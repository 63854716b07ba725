"""The spec format's reference, ``docs/spec.md``, generated from :data:`SCHEMA`.

Each schema leaf has one line of meaning here (:data:`FIELD_DOCS`); what it accepts and
its default come from the schema itself, so the document cannot drift from the checker.
``python -m ocp.experiments.spec_reference > docs/spec.md`` rewrites it, and a test fails
when the file is stale or a field has no meaning written.
"""

from __future__ import annotations

import sys
from typing import Any

from ocp.experiments.forms import toml_value
from ocp.experiments.schema import MAX_CASES, SCHEMA, _Check

#: One line per schema leaf (dotted path): what the field means, with its unit.
FIELD_DOCS: dict[str, str] = {
    "name": "The experiment's name; the output folder is `out/<name>/` unless `--out` says.",
    "description": "Free text, kept in manifest.json.",
    "seed": "Seed of the random parts (a random_chain model); part of each case id.",
    "model.builtin": "A built-in model (`ocp models` lists them with their parameters).",
    "model.params": "The built-in's constructor parameters, e.g. `{ m2 = 2.0 }` [SI units]; "
    "`ocp models` lists them.",
    "model.urdf": "A URDF file, relative to the spec file. Meshes are never read.",
    "model.base": "The URDF link the chain starts from (default: the root link).",
    "model.tip": "The URDF link the chain ends at, the tool frame (default: the child of the "
    "last moving joint, when the moving joints form one path).",
    "model.locked": "Joints held at a value, `{ joint = value }` [rad or m]; the chain loses "
    "those degrees of freedom.",
    "model.payload_mass": "A point mass at the tip [kg], a parameter of the model (a sweep over "
    "it re-solves without rebuilding).",
    "model.viscous": "Viscous friction b, τ = b·q̇ [N·m·s/rad or N·s/m], one for all joints or "
    "per joint.",
    "model.coulomb": "Coulomb friction f_c, τ = f_c·tanh(q̇/ε) [N·m or N].",
    "model.armature": "Rotor inertia on the joint's diagonal of M [kg·m² or kg].",
    "model.drives.gear_ratio": "Each joint's motor drive (models.Drive): gear ratio r = ω_m/q̇, "
    "one for all joints or `{ joint = r }`; a joint gets a drive when it has one. Its rotor's "
    "r²·J_m adds to the armature; tables gain the motor side (τ_m, ω_m, current, P_el).",
    "model.drives.efficiency": "Gearbox efficiency η when the motor drives: τ_m = τ/(r·η) "
    "(absent: 1).",
    "model.drives.back_efficiency": "Efficiency η_b when back-driven: τ_m = τ·η_b/r (absent: η).",
    "model.drives.rotor_inertia": "Rotor inertia J_m [kg·m²], reflected as r²·J_m.",
    "model.drives.torque_constant": "Motor torque constant k_t [N·m/A]: i = τ_m/k_t.",
    "model.drives.resistance": "Winding resistance R [Ω]: copper losses i²R.",
    "model.drives.peak_torque": "Peak motor torque rating, bound on |τ_m| [N·m].",
    "model.drives.continuous_torque": "Continuous (RMS) motor torque rating over the cycle [N·m].",
    "model.drives.max_speed": "Maximum motor speed, bound on |ω_m| [rad/s].",
    "model.drives.stall_torque": "Linear torque-speed envelope |τ_m| <= τ_s·(1 − |ω_m|/ω_0): "
    "τ_s [N·m] (with no_load_speed).",
    "model.drives.no_load_speed": "The linear envelope's no-load speed ω_0 [rad/s] (with "
    "stall_torque).",
    "model.compile": "Compile the model's Functions to C (cached per user) before the task.",
    "task.kind": "Which task runs: `solve` (an optimal-control problem), `feedforward` (a "
    "ruckig reference and its torque table), `simulate` (forward dynamics) or `identify` "
    "(dynamic parameters from measured data).",
    "task.identify.data": "Measured trajectories (`.npz` from `Trajectory.save`, relative to "
    "the spec) with q [rad or m] and tau [N·m or N]; q̇, q̈ are filtered from q when absent.",
    "task.identify.validation": "Further measured trajectories, only to report the identified "
    "model's torque RMS on them [N·m or N].",
    "task.identify.physically_consistent": "Keep every link physically realisable "
    "(positive-definite pseudo-inertia; friction, armature >= 0).",
    "task.identify.window": "Window [s] of the zero-phase Savitzky-Golay filter that "
    "differentiates q.",
    "task.solve.T": "Horizon [s]; `[T_min, T_max]` makes it free (with a time objective).",
    "task.solve.q0": 'Start configuration [rad or m], one per joint; `"free"` leaves an '
    "entry free.",
    "task.solve.qT": 'Goal configuration [rad or m], one per joint; `"free"` leaves an entry free.',
    "task.solve.qd0": "Start velocities [rad/s or m/s], one for all or per joint.",
    "task.solve.qdT": "Goal velocities [rad/s or m/s], one for all or per joint.",
    "task.solve.objective": "What is minimised: a name, or `{ torque = 1.0, acceleration = "
    "0.01 }` for a weighted sum (∫τᵀτ dt is `torque`).",
    "task.solve.method": "The collocation method.",
    "task.solve.N": "Mesh intervals of the first round (refinement adds more).",
    "task.solve.degree": "Radau's polynomial degree.",
    "task.solve.formulation": "`inverse`: τ = ID(q, q̇, q̈) as constraints; `forward`: "
    "q̈ = FD(q, q̇, τ).",
    "task.solve.solver": "The NLP solver.",
    "task.solve.max_iter": "Solver iterations per round.",
    "task.solve.tolerance": "Dynamics residual allowed between the nodes, relative to the "
    "effort limits (absent: 1e-3).",
    "task.solve.max_refinements": "Mesh refinement rounds allowed (absent: 8; 0 solves once).",
    "task.solve.drive_limits": "Impose the drives' ratings (ocp.DriveLimits): peak torque and "
    "speed as joint bounds, the torque-speed envelope, the RMS over the cycle and `dwell`.",
    "task.solve.dwell": "A dwell after the motion [s], holding the final pose: counted in the "
    "RMS rating (drive_limits) and in the table's RMS and energy (absent: 0).",
    "task.feedforward.dwell": "A dwell after the motion [s], holding the final pose: counted "
    "in the RMS rating, fit_to_limits/retime and the table's RMS and energy (absent: 0).",
    "task.solve.limits.q_lower": "Lower position limits [rad or m], replacing the model's.",
    "task.solve.limits.q_upper": "Upper position limits [rad or m], replacing the model's.",
    "task.solve.limits.velocity": "Velocity limits [rad/s or m/s], replacing the model's.",
    "task.solve.limits.effort": "Effort limits [N·m or N], replacing the model's.",
    "task.solve.verify": "Replay the solution open-loop and closed-loop (computed torque) and "
    "record the drift and the tracking error in summary.json.",
    "task.solve.feedforward": "Also make the solution's feedforward table (table.csv/.npz/.h).",
    "task.solve.rate": "Controller rate [Hz]: the samples of trajectory.csv/.npz and of the "
    "table, and of the dense limit checks.",
    "task.solve.targets": "Frame targets, `[[task.solve.targets]]` tables: `frame` (a link "
    'or `"tool"`), `position` [m] (world), `rotation` (3x3, rows) or `rpy` (roll-pitch-yaw '
    '[rad], URDF convention), `at` (`"start"`, `"end"` or a time [s]; default `"end"`). '
    "Sweepable by entry, e.g. `task.solve.targets.0.position.2`.",
    "task.solve.obstacles": "Obstacles the links avoid, `[[task.solve.obstacles]]` tables: "
    "`kind` (`sphere`, `box`, `half_space`), `center` [m]; `size`: a sphere's radius, a box's "
    "half extents [m]; a box's `rpy` [rad]; a half-space's outward `normal` (its plane goes "
    "through `center`). Sweepable by entry, e.g. `task.solve.obstacles.0.center.1` (the "
    "numbers are NLP parameters: one NLP per worker for the sweep).",
    "task.solve.collisions.margin": "Least signed distance [m] of every link sphere to the "
    "obstacles and to the other links, on the dense samples (absent: 0).",
    "task.solve.collisions.self_collision": "Keep the links apart too (pairs of non-adjacent "
    "links; absent: true).",
    "task.solve.collisions.geometry": "Link spheres `{ link = [[x, y, z, radius], ...] }` [m] "
    "in the link frame, replacing the URDF's collision primitives of that link (URDF meshes "
    "are not read).",
    "task.feedforward.q0": "Start configuration [rad or m] of the reference.",
    "task.feedforward.qT": "Goal configuration [rad or m] of the reference.",
    "task.feedforward.waypoints": "Instead of q0/qT: joint vectors the reference passes "
    "through, at rest at the first and the last.",
    "task.feedforward.v_max": "Reference velocity limit [rad/s or m/s], one or per joint.",
    "task.feedforward.a_max": "Reference acceleration limit [rad/s² or m/s²].",
    "task.feedforward.j_max": "Reference jerk limit [rad/s³ or m/s³].",
    "task.feedforward.rate": "Table rate [Hz].",
    "task.feedforward.fit_to_limits": "Stretch the reference in time until the table holds the "
    "effort and velocity limits.",
    "task.feedforward.retime": "Retime the reference to the fastest timing of its path that "
    "holds the velocity, acceleration, effort (and jerk) limits (`ocp.retime`), instead of "
    "the uniform stretch of `fit_to_limits`.",
    "task.feedforward.track.Kp": "Simulate computed-torque tracking of the table with these "
    "gains [1/s²]; the report goes to summary.json.",
    "task.feedforward.track.Kd": "Derivative gains of that tracking [1/s].",
    "task.feedforward.track.payload_error": "Extra mass at the tip of the simulated robot, "
    "unknown to the controller [kg].",
    "task.simulate.q0": "Initial configuration [rad or m].",
    "task.simulate.qd0": "Initial velocities [rad/s or m/s].",
    "task.simulate.duration": "Simulated time [s].",
    "task.simulate.rate": "Output samples per second [Hz].",
    "task.simulate.method": "The integrator (cvodes switches to BDF for stiff friction).",
    "task.simulate.torque": "A constant joint torque [N·m or N], when there is no controller.",
    "task.simulate.controller.type": "The feedback controller.",
    "task.simulate.controller.Kp": "Proportional gains (computed torque: [1/s²]; PD: [N·m/rad]).",
    "task.simulate.controller.Kd": "Derivative gains (computed torque: [1/s]; PD: [N·m·s/rad]).",
    "task.simulate.reference.qT": "The controller's goal, reached along a ruckig reference "
    "[rad or m].",
    "task.simulate.reference.v_max": "That reference's velocity limit [rad/s or m/s].",
    "task.simulate.reference.a_max": "That reference's acceleration limit [rad/s² or m/s²].",
    "task.simulate.reference.j_max": "That reference's jerk limit [rad/s³ or m/s³].",
    "sweep.grid": '`{ "dotted.path" = [values] }`: every combination of the values is a '
    f"case (at most {MAX_CASES:,}).",
    "sweep.cases": '`[{ "dotted.path" = value, ... }, ...]`: each table is one case.',
    "outputs.plots": "The figures each case draws (`sweep`: the sweep's cost plot).",
    "outputs.formats": "The data files each case writes (`c_header`: a table's C header).",
}

_SECTIONS = (
    ("Top level", ""),
    ("`[model]`", "model"),
    ("`[task]`", "task"),
    ("`[task.solve]`", "task.solve"),
    ("`[task.feedforward]`", "task.feedforward"),
    ("`[task.simulate]`", "task.simulate"),
    ("`[sweep]`", "sweep"),
    ("`[outputs]`", "outputs"),
)

_INTRO = """# The spec format

<!-- Generated by `python -m ocp.experiments.spec_reference > docs/spec.md` from the
schema in ocp/experiments/schema.py; tests/test_experiments_schema.py fails when stale. -->

A spec is a TOML file that `ocp run SPEC` runs. It names a model, one task and, optionally,
a sweep over any of its fields. Units are SI and radians; "rad or m" means radians for a
revolute joint and metres for a prismatic one. A per-joint list has one entry per joint
of the chain (locked joints excluded); where "a number" is allowed too, it applies to
every joint. Every case of a sweep is checked as a whole spec before any work starts, and
an error names the file, the key path, what was expected and what was given.

```toml
name = "ur5_reach"
[model]
urdf = "robots/ur5_robot.urdf"
tip = "tool0"
[task]
kind = "solve"
[task.solve]
T = 2.0
q0 = [0.0, -1.57, 1.57, 0.0, 0.0, 0.0]
qT = [1.2, -0.8, 0.9, 0.6, -0.5, 1.0]
[sweep]
grid = { "task.solve.T" = [1.5, 2.0, 2.5] }
```

A sweep path is a dotted path to any field, list entries and table entries included:
`"task.solve.qT.1"`, `"model.params.m2"`, `"model.viscous.shoulder_pan_joint"`. Fields
that cannot vary: `task.kind`, `name` and `description`.
"""

_FILES = """## Where the files land

`ocp run SPEC --out DIR` (default `out/<name>/`) writes:

| file | what it is |
|---|---|
| `DIR/cases/<case-id>/` | one folder per case, written atomically when the case ends; the id hashes the case's resolved spec (a URDF by its content) |
| `…/summary.json` | the case's status, message, verdict (its checks and why one failed), cost and unit, mesh history, peaks, timings, the resolved spec and each file's size and SHA-256; strict JSON (`null` for a non-finite number, noted under `non_finite`) |
| `…/trajectory.csv`, `…/trajectory.npz` | a solve's or a simulation's trajectory at `rate` (a solve's sampled on its collocation interpolant): time [s], q, q̇, q̈, τ per joint (npz: with its header) |
| `…/nodes.csv`, `…/nodes.npz` | a solve's values at its collocation nodes (the npz reloads with Hermite interpolation) |
| `…/table.csv`, `…/table.npz`, `…/table.h` | a feedforward table: time, q, q̇, q̈, τ and its terms (inertia, Coriolis, gravity, friction, armature) per joint; the C header has the samples as arrays with the limits and rate |
| `…/trajectory.png`, `…/arm.png`, `…/terms.png` | the case's figures (`outputs.plots`) |
| `DIR/summary.csv` | one row per case: the swept values, status, cost and unit, residual, peak ratios, iterations, refinements, intervals, times |
| `DIR/manifest.json` | the spec, the package versions, Python, the platform, start and end times and the counts |
| `DIR/sweep.png` | the cost against the swept fields |

The one-off commands (`ocp solve`, `ocp feedforward`, `ocp simulate`) write the same
files of their one case directly into their `--out` folder (default
`out/<command>_<model>/`), with a one-row `summary.csv`; a rerun overwrites them.

Compiled model code is cached per user in `$XDG_CACHE_HOME/robot-ocp` (else
`~/.cache/robot-ocp`): the first use of a robot compiles it, later runs load it after
checking its size and hash. Deleting that folder is always safe (`rm -rf
~/.cache/robot-ocp`); the next run compiles again.
"""


def _leaves(node: dict, prefix: str) -> list[tuple[str, Any]]:
    out = []
    for k, v in node.items():
        path = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and path != "sweep":
            out += _leaves(v, path)
        elif path == "sweep":
            out += [(f"sweep.{s}", c) for s, c in v.items()]
        else:
            out.append((path, v))
    return out


def fields() -> list[tuple[str, str, str, str]]:
    """(dotted path, what it accepts, default, meaning) of every schema leaf, in order."""
    rows = []
    for path, chk in _leaves(SCHEMA, ""):
        if isinstance(chk, _Check):
            accepts = chk.expected
            default = "" if chk.default is None else toml_value(chk.default)
            if chk.required:
                default = "(required)"
        else:  # the sweep's own tables
            accepts = "a table of lists" if path == "sweep.grid" else "a list of tables"
            default = ""
        rows.append((path, accepts, default, FIELD_DOCS.get(path, "")))
    return rows


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def spec_markdown() -> str:
    """The text of ``docs/spec.md``."""
    sections = [sec for _, sec in _SECTIONS if sec]

    def section_of(path: str) -> str:
        prefixes = [sec for sec in sections if path.startswith(sec + ".")]
        return max(prefixes, key=len) if prefixes else ""

    rows = fields()
    parts = [_INTRO]
    for title, section in _SECTIONS:
        mine = [r for r in rows if section_of(r[0]) == section]
        if not mine:
            continue
        parts.append(f"## {title}\n\n| key | accepts | default | meaning |\n|---|---|---|---|")
        for path, accepts, default, doc in mine:
            key = path[len(section) + 1 :] if section else path
            parts.append(f"| `{key}` | {_cell(accepts)} | {_cell(default)} | {_cell(doc)} |")
        parts.append("")
    parts.append(_FILES)
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    sys.stdout.write(spec_markdown())
