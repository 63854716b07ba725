"""A sweep on a Dask cluster: a loopback-only local cluster of two worker processes runs a
small horizon sweep of the 2R arm, and one local worker runs it again for comparison.

``ocp.run_experiment(spec, out, scheduler=address)`` sends each case to the cluster; on a
real cluster the address is its scheduler's (``ocp run SPEC --scheduler tcp://host:8786``).
Every case starts from the same straight-line guess, so the costs do not depend on where a
case ran. Needs dask.distributed (in the test extra: ``pip install -e ".[test]"``), which is
why it is imported inside ``main``.

Run: python examples/dask_sweep.py [OUT_DIR]   (default out/dask_sweep)
"""

from __future__ import annotations

import sys
from pathlib import Path

import ocp

SPEC = {
    "name": "dask_sweep",
    "model": {"builtin": "planar_2r"},
    "task": {
        "kind": "solve",
        "solve": {"T": 1.0, "q0": [-1.5707963267948966, 0.0], "qT": [0.0, 0.5], "N": 15},
    },
    "sweep": {"grid": {"task.solve.T": [1.0, 1.2, 1.4, 1.6]}},
    "outputs": {"plots": ["sweep"], "formats": ["npz"]},
}


def costs(result) -> dict:
    """{T [s]: (status, cost [N²·m²·s], worker pid)} of an ExperimentResult's rows."""
    return {
        r["parameters"]["task.solve.T"]: (r["status"], r["cost"], r["worker_pid"])
        for r in result.rows
    }


def main(out: str | Path = "out/dask_sweep") -> dict:
    from distributed import LocalCluster  # the test extra

    out = Path(out)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        print(f"Dask scheduler at {cluster.scheduler_address}, 2 worker processes")
        on_dask = ocp.run_experiment(
            SPEC, out / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    local = ocp.run_experiment(SPEC, out / "local", workers=1, progress=False)
    dask_costs, local_costs = costs(on_dask), costs(local)
    print(
        f"{'T [s]':>6s}  {'status':6s}  {'cost on Dask':>14s}  {'cost locally':>14s}  Dask worker pid"
    )
    for T, (status, cost, pid) in sorted(dask_costs.items()):
        print(f"{T:6.2f}  {status:6s}  {cost:14.8f}  {local_costs[T][1]:14.8f}  {pid}")
    print(
        f"Dask: {on_dask.n_ok} ok, {on_dask.n_failed} failed; wrote {out / 'dask'} and {out / 'local'}"
    )
    return {"dask": dask_costs, "local": local_costs, "n_ok": on_dask.n_ok}


if __name__ == "__main__":
    main(*sys.argv[1:])
