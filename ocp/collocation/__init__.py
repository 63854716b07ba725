"""Direct collocation: the :class:`Problem`, its constraints, the methods, the transcription
into one NLP and :func:`solve` with its :class:`Solution`.

Examples
--------
>>> problem = ocp.Problem(dyn, T=2.0, q0=[0, 0], qT=[1, 0.5])
>>> sol = ocp.solve(problem, method=ocp.HermiteSimpson(N=40))
>>> sol.success, sol.cost
"""

from ocp.collocation.collisions import AvoidCollisions
from ocp.collocation.constraints import ToolBox, ToolPosition, Waypoint
from ocp.collocation.custom_terms import Objective, PathConstraint
from ocp.collocation.drive_limits import DriveLimits
from ocp.collocation.methods import HermiteSimpson, Radau, Trapezoidal
from ocp.collocation.obstacles import Box, HalfSpace, Sphere
from ocp.collocation.problem import OBJECTIVE_TERMS, Problem
from ocp.collocation.solving import Solution, Verification, solve
from ocp.collocation.targets import FramePose, FramePosition

__all__ = [
    "OBJECTIVE_TERMS",
    "DriveLimits",
    "AvoidCollisions",
    "Box",
    "HalfSpace",
    "Sphere",
    "FramePose",
    "FramePosition",
    "HermiteSimpson",
    "Objective",
    "PathConstraint",
    "Problem",
    "Radau",
    "Solution",
    "ToolBox",
    "ToolPosition",
    "Trapezoidal",
    "Verification",
    "Waypoint",
    "solve",
]
