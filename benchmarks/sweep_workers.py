"""A 20-case sweep with 2 local workers against the same sweep with 1 (issue 6, acceptance 4).

Runs the real command, ``ocp run examples/horizon_sweep_2r.toml --out DIR --workers W``
(the lecture's 2R arm, minimum torque over 20 horizons, Hermite-Simpson N = 100, each case
verified by simulation and plotted), in fresh output folders, alternating W = 1 and W = 2
for ``--rounds`` rounds so that a slow spell of a shared machine hits both alike. Prints
each round's wall times and ratio, the median ratio (goal: <= 0.6), and how many NLPs each
run built (one per worker process: the NLP is re-solved with new parameters, not rebuilt
per case).

Each round also times the machine's own ceiling: the same pure-Python CPU loop in one
process and in two at once. Two busy vCPUs of a shared VM often deliver less than twice
one core, and that bounds any 2-worker ratio from below.

Run:  python benchmarks/sweep_workers.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "horizon_sweep_2r.toml"
GOAL = 0.6


def run(workers: int, out: Path) -> tuple[float, int, int]:
    """(wall time [s], cases, NLP builds) of one ``ocp run``."""
    cmd = [sys.executable, "-m", "ocp", "run", str(SPEC), "--out", str(out)]
    t0 = time.perf_counter()
    subprocess.run(
        [*cmd, "--workers", str(workers)], check=True, stdout=subprocess.DEVNULL, cwd=ROOT
    )
    wall = time.perf_counter() - t0
    with open(out / "summary.csv", newline="") as fh:
        n = sum(1 for _ in csv.DictReader(fh))
    builds = sum(
        json.loads(p.read_text()).get("rebuilt", False) for p in out.glob("cases/*/summary.json")
    )
    return wall, n, builds


def _spin(n: int = 12_000_000) -> None:
    s = 0
    for i in range(n):
        s += i * i


def ceiling() -> float:
    """Wall time of two CPU-bound processes at once over one alone (1.0 = no parallelism,
    0.5 = two full cores)."""
    import multiprocessing as mp

    def timed(k: int) -> float:
        procs = [mp.Process(target=_spin) for _ in range(k)]
        t0 = time.perf_counter()
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        return time.perf_counter() - t0

    one, two = timed(1), timed(2)
    return two / (2 * one)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="rounds of (1 worker, 2 workers)")
    args = ap.parse_args(argv)
    ratios, ceilings = [], []
    print(f"{SPEC.relative_to(ROOT)}: ocp run --workers 1 vs --workers 2")
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            t1, n1, b1 = run(1, Path(tmp) / f"w1-{k}")
            t2, n2, b2 = run(2, Path(tmp) / f"w2-{k}")
            c = ceiling()
            ratios.append(t2 / t1)
            ceilings.append(c)
            print(
                f"  round {k + 1}: 1 worker {t1:.2f} s ({n1} cases, {b1} NLP built), "
                f"2 workers {t2:.2f} s ({n2} cases, {b2} NLPs built): ratio {t2 / t1:.3f} "
                f"(machine ceiling {c:.3f})"
            )
    med = statistics.median(ratios)
    print(
        f"  median ratio {med:.3f} (min {min(ratios):.3f}, max {max(ratios):.3f}); "
        f"goal <= {GOAL}: {'met' if med <= GOAL else 'NOT met'}"
    )
    print(
        f"  machine ceiling: two CPU-bound processes take {statistics.median(ceilings):.3f}x "
        "the time of one doing both jobs (0.5 = two full cores)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
