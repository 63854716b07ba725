"""Plain words about a problem and a solve: why a problem may be infeasible (cheap checks,
no solve) and what the solver's status means."""

from __future__ import annotations

import numpy as np

from models.units import POSITION_UNIT, display_unit, joint_unit
from ocp.collocation.problem import Problem

_IPOPT_WORDS = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "solved to the acceptable tolerance",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "infeasible",
    "Search_Direction_Becomes_Too_Small": "stalled: the search direction became too small",
    "Diverging_Iterates": "diverged: the iterates grew without bound",
    "User_Requested_Stop": "stopped on request",
    "Feasible_Point_Found": "stopped at a feasible point",
    "Maximum_Iterations_Exceeded": "not converged within the iteration limit (options={'max_iter': ...})",
    "Maximum_CpuTime_Exceeded": "not converged within the time limit",
    "Maximum_WallTime_Exceeded": "not converged within the time limit",
    "Error_In_Step_Computation": "numerical failure in the step computation",
    "Not_Enough_Degrees_Of_Freedom": "over-constrained: fewer free variables than equality constraints",
    "Invalid_Number_Detected": "a NaN or inf appeared while evaluating the model",
}


def diagnose(problem: Problem) -> list[str]:
    """Plain-words reasons a problem may be infeasible (cheap checks, no solve).

    Parameters
    ----------
    problem : Problem
        The problem to look at.

    Returns
    -------
    list of str
        The definite reasons first (a joint that must move faster than its velocity limit
        allows), then observations that make a problem hard without making it infeasible
        (a torque limit below the gravity torque at a boundary pose, where the arm can pass
        at rest but not stay). Empty when nothing was found.
    """
    definite, notes = _diagnose(problem)
    return definite + notes


def _diagnose(problem: Problem) -> tuple[list[str], list[str]]:
    """(definite, notes) of :func:`diagnose`."""
    dyn = problem.dyn
    robot = problem.robot
    lim = problem.limits
    names = robot.joint_names
    act = robot.actuated
    definite, notes = [], []
    pkw = {"p": problem.p} if dyn.n_p else {}
    if not problem.free_T:
        q0, qT = problem.q0, problem.qT
        d = np.abs(qT - q0)
        for i in np.flatnonzero(np.isfinite(d) & (d > lim.velocity * problem.T)):
            definite.append(
                f"joint '{names[i]}' must move {d[i]:.4g} in T = {problem.T:.4g} s, more than its "
                f"velocity limit {lim.velocity[i]:.4g} allows"
            )
    for label, q in (("q0", problem.q0), ("qT", problem.qT)):
        if np.isnan(q).any():
            continue
        g = dyn.gravity(q, **pkw)
        for i in np.flatnonzero(act & (np.abs(g) > lim.effort)):
            u = display_unit(joint_unit("tau", POSITION_UNIT[robot.joints[i].type]))
            notes.append(
                f"joint '{names[i]}' torque limit {lim.effort[i]:.4g} {u} is below the gravity "
                f"torque at {label} ({abs(g[i]):.4g} {u}): the arm can pass {label} at rest but "
                "not stay there"
            )
    return definite, notes


def _message(problem: Problem, solver: str, status: str, success: bool, iterations: int) -> str:
    """The plain-words message of a finished solve (with :func:`diagnose`'s reasons)."""
    if success:
        return _IPOPT_WORDS.get(status, "solved") if solver == "ipopt" else "solved"
    if solver == "ipopt":
        words = _IPOPT_WORDS.get(status, f"failed ({status})")
        tag = f"IPOPT: {status}, {iterations} iterations"
    else:
        words = "infeasible" if status.startswith("SOLVER_RET_INFEASIBLE") else "not solved"
        tag = f"fatrop: {status}, {iterations} iterations"
    definite, notes = _diagnose(problem)
    note = f"; note: {'; '.join(notes)}" if notes else ""
    if words == "infeasible":
        if definite:
            return f"infeasible: {'; '.join(definite)} ({tag}){note}"
        hint = (
            f"; with the horizon fixed at T = {problem.T:.4g} s it may be too short for the "
            "torque limits, try a longer T or a free horizon T=(T_min, T_max)"
            if not problem.free_T
            else ""
        )
        return f"infeasible: no motion satisfies the limits and constraints ({tag}){hint}{note}"
    extra = f"; possible cause: {'; '.join(definite)}" if definite else ""
    return f"{words} ({tag}){extra}{note}"
