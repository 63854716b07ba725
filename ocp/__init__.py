"""Optimal control, simulation, references and feedforward built on :mod:`models`.

Public names are imported lazily from the module that holds them; the subpackages are
``collocation``, ``simulation``, ``references``, ``tables``, ``experiments`` and
``plotting``, with ``trajectory`` (the one time-series type) and ``limit_checks`` below them.
"""

from __future__ import annotations

from models.lazy import by_module, lazy_exports

_EXPORTS = by_module(
    {
        # the shared values
        "models.description": ("Limits",),
        "models.errors": ("InputError", "RobotOcpError"),
        "ocp.trajectory": ("Trajectory",),
        "ocp.verdict": ("Verdict",),
        # simulation
        "ocp.simulation.integrators": ("simulate", "SimulationError"),
        "ocp.simulation.controllers": ("PD", "GravityCompensatedPD", "ComputedTorque"),
        # optimal control
        "ocp.collocation.problem": ("Problem",),
        "ocp.collocation.methods": ("Trapezoidal", "HermiteSimpson", "Radau"),
        "ocp.collocation.solving": ("solve", "Solution", "Verification"),
        "ocp.collocation.constraints": ("Waypoint", "ToolPosition", "ToolBox"),
        "ocp.collocation.targets": ("FramePose", "FramePosition"),
        "ocp.collocation.custom_terms": ("PathConstraint", "Objective"),
        "ocp.collocation.drive_limits": ("DriveLimits",),
        "ocp.collocation.collisions": ("AvoidCollisions",),
        "ocp.collocation.obstacles": ("Box", "HalfSpace", "Sphere"),
        # references and feedforward
        "ocp.references.ruckig_profiles": ("reference", "reference_through"),
        "ocp.references.retiming": ("retime", "RetimeInfeasible"),
        "ocp.tables.torque_table": ("feedforward", "TorqueTable", "track"),
        # identification
        "ocp.identification.fitting": ("identify", "Identification"),
        "ocp.identification.excitation_design": ("excitation",),
        # figures
        "ocp.plot": ("plot",),
        # experiments
        "ocp.experiments.runner": ("run_experiment",),
        "ocp.experiments.validation": ("load_spec",),
    }
)

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
