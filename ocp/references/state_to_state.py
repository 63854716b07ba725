"""One ruckig state-to-state calculation, its errors translated to name the joint."""

from __future__ import annotations

import re

import ruckig

from models.errors import InputError


def _translate(msg: str, names) -> str:
    msg = " ".join(str(msg).replace("[ruckig]", "").split())

    def repl(m):
        i = int(m.group(1))
        return f"joint '{names[i]}'" if 0 <= i < len(names) else m.group(0)

    msg = re.sub(r"(?:DoF|dof):? (\d+)", repl, msg)
    return msg.split(" input:")[0]


def _solve(
    fn, names, p0, v0, a0, pT, vT, aT, vmax, amax, jmax, sync, minimum_duration, rate, discrete
):
    """One ruckig state-to-state calculation; ValueError naming the joint on failure."""
    n = len(names)
    otg = ruckig.Ruckig(n, 1.0 / rate) if discrete else ruckig.Ruckig(n)
    inp = ruckig.InputParameter(n)
    inp.current_position = list(p0)
    inp.current_velocity = list(v0)
    inp.current_acceleration = list(a0)
    inp.target_position = list(pT)
    inp.target_velocity = list(vT)
    inp.target_acceleration = list(aT)
    inp.max_velocity = list(vmax)
    inp.max_acceleration = list(amax)
    inp.max_jerk = list(jmax)
    inp.synchronization = sync
    if discrete:
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    if minimum_duration is not None:
        inp.minimum_duration = float(minimum_duration)
    try:
        otg.validate_input(inp, True, True)
    except ruckig.RuckigError as e:
        raise InputError.at(
            fn, f"ruckig rejected the input: {_translate(e, names)}", None, "accepted by ruckig"
        ) from None
    tr = ruckig.Trajectory(n)
    try:
        result = otg.calculate(inp, tr)
    except ruckig.RuckigError as e:
        raise InputError.at(
            fn, f"ruckig failed: {_translate(e, names)}", None, "solvable by ruckig"
        ) from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):  # pragma: no cover
        # never seen after validate_input (20,000 random inputs); a safety net that names
        # the joint(s) that cannot reach the target on their own
        culprits = []
        for i in range(n):
            o1, i1 = ruckig.Ruckig(1), ruckig.InputParameter(1)
            for attr in (
                "current_position",
                "current_velocity",
                "current_acceleration",
                "target_position",
                "target_velocity",
                "target_acceleration",
                "max_velocity",
                "max_acceleration",
                "max_jerk",
            ):
                setattr(i1, attr, [getattr(inp, attr)[i]])
            try:
                ok = o1.calculate(i1, ruckig.Trajectory(1)) in (
                    ruckig.Result.Working,
                    ruckig.Result.Finished,
                )
            except ruckig.RuckigError:
                ok = False
            if not ok:
                culprits.append(
                    f"joint '{names[i]}' (target q={pT[i]:.6g}, q̇={vT[i]:.6g}, q̈={aT[i]:.6g} with "
                    f"v_max={vmax[i]:.6g}, a_max={amax[i]:.6g}, j_max={jmax[i]:.6g})"
                )
        who = "; ".join(culprits) if culprits else "the joints cannot be synchronised"
        raise InputError.at(
            fn,
            f"ruckig found no trajectory ({result.name}): {who}",
            result.name,
            "reachable within the limits",
        )
    return tr
