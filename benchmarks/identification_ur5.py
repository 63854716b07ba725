"""Time of ocp.identify on 10 s of 1 kHz UR5 data (60,000 torque rows), by stage.

Plain weighted least squares and the physically consistent fit, with q̇, q̈ given and
with them differentiated from q; VM regressor and compiled regressor. Nothing asserted.
Run:  python benchmarks/identification_ur5.py
"""

from __future__ import annotations

import time

import numpy as np

import models
import ocp
from ocp.identification.excitation_design import (
    _checked_limits,
    fourier_trajectory,
    random_excitation,
)
from tests import robots


def main() -> None:
    nominal, _ = robots.ur5(friction=False)
    dyn_real = models.derive(
        nominal.with_joint_values(viscous=1.0, coulomb=2.0), parameters={"payload_mass": 1.5}
    )
    dyn = models.derive(nominal)
    limits = nominal.limits.replace(velocity=2.0, acceleration=4.0)
    q0, C = random_excitation(6, 10.0, _checked_limits(limits, 6), 5, np.random.default_rng(0))
    tr = fourier_trajectory(q0, C[:5].T, C[5:].T, 10.0, rate=1000.0)
    tau = dyn_real.inverse_dynamics(tr.q, tr.qd, tr.qdd)
    data = tr.replace(tau=tau + np.random.default_rng(1).normal(0, 0.5, tau.shape))
    base = models.base_parameters(dyn)
    t = time.perf_counter()
    Y = dyn.regressor(tr.q, tr.qd, tr.qdd)
    print(f"regressor, 10,001 states, VM map:          {time.perf_counter() - t:6.2f} s  {Y.shape}")
    for label, kw, d in (
        ("plain WLS, q̇ q̈ given", {"physically_consistent": False}, data),
        ("consistent, q̇ q̈ given", {}, data),
        ("consistent, q̇ q̈ from q", {}, data.replace(qd=None, qdd=None)),
    ):
        t = time.perf_counter()
        ident = ocp.identify(dyn, d, base=base, **kw)
        print(f"identify, {label:<24} {time.perf_counter() - t:6.2f} s  {ident.solver}")
    dyn.compile(["regressor"])
    t = time.perf_counter()
    ident = ocp.identify(dyn, data, base=base)
    print(f"identify, consistent, compiled regressor {time.perf_counter() - t:6.2f} s")


if __name__ == "__main__":
    main()
