"""Optimal control, simulation, references and feedforward built on :mod:`models`.

Public names are imported lazily from the module that holds them; the subpackages are
``collocation``, ``simulation``, ``references``, ``tables``, ``experiments`` and
``plotting``, with ``trajectory`` (the one time-series type) and ``limit_checks`` below them.
"""

from __future__ import annotations

from models.lazy import lazy_exports

_EXPORTS = {
    # the shared values
    "Limits": "models.description",
    "InputError": "models.errors",
    "RobotOcpError": "models.errors",
    "Trajectory": "ocp.trajectory",
    # simulation
    "simulate": "ocp.simulation.integrators",
    "SimulationError": "ocp.simulation.integrators",
    "PD": "ocp.simulation.controllers",
    "GravityCompensatedPD": "ocp.simulation.controllers",
    "ComputedTorque": "ocp.simulation.controllers",
    # optimal control
    "Problem": "ocp.collocation.problem",
    "Trapezoidal": "ocp.collocation.methods",
    "HermiteSimpson": "ocp.collocation.methods",
    "Radau": "ocp.collocation.methods",
    "solve": "ocp.collocation.solving",
    "Solution": "ocp.collocation.solving",
    "Verification": "ocp.collocation.solving",
    "Waypoint": "ocp.collocation.constraints",
    "ToolPosition": "ocp.collocation.constraints",
    "ToolBox": "ocp.collocation.constraints",
    # references and feedforward
    "reference": "ocp.references.ruckig_profiles",
    "reference_through": "ocp.references.ruckig_profiles",
    "feedforward": "ocp.tables.torque_table",
    "TorqueTable": "ocp.tables.torque_table",
    "track": "ocp.tables.torque_table",
    # experiments
    "run_experiment": "ocp.experiments.runner",
    "load_spec": "ocp.experiments.validation",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
