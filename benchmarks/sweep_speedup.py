"""Speed-up of a sweep with 2 Dask workers against 1, and what a cluster would give.

    python benchmarks/sweep_speedup.py                        # 4 runs on 300 mm (~20 s each)
    python benchmarks/sweep_speedup.py --runs 6 --size 150    # shorter runs
    python benchmarks/sweep_speedup.py --json OUT.json

Measured on this machine, in this order:

* the cluster's start-up: ``LocalCluster(n_workers=W, threads_per_worker=1)``
  and a ``Client`` on it until the workers answer, for W = 1 and 2 (the
  median of 3);
* the same sweep (phi = 0.3, ``--runs`` seeds on ``size`` x ``size`` mm, run
  files written as ``fingers sweep`` writes them) with 1 and with 2 workers,
  wall-clock from the call of ``run_sweep`` to its return, start-up
  included, into fresh directories (a first small sweep warms numba's cache);
* per run: its stepping time (the run's ``wall_s``) and the rest of the
  task's time (reading the config, building the Simulation, the run file,
  the summary): the per-run overhead, from the sweep on one worker.

Printed: the speed-up of 2 workers against 1, and from the measured
start-up s, run time t and per-run overhead o, the time and speed-up of N
runs on W workers, T(W) = s + ceil(N / W) t_busy against T(1) = s + N (t + o),
for a 32-core cluster of 4 nodes (W = 32), where t_busy is a run's time
with every core busy, as the 2-worker sweep measured it (the cores share
caches and memory bandwidth; a node of 8 cores may share more). The
scheduler's own cost per task (milliseconds) is left out, and so is the
start-up of workers on other machines, which a deployment adds once.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

from frictional_fingers import Config
from frictional_fingers.sweep import expand, run_sweep


def startup(workers: int) -> float:
    """Seconds from creating a LocalCluster of ``workers`` to its workers answering."""
    from dask.distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    client.wait_for_workers(workers)
    client.run(lambda: 0)
    elapsed = time.perf_counter() - t0
    client.close()
    cluster.close()
    return elapsed


def timed(points, workers: int) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rows = run_sweep(points, Path(tmp), workers=workers)
        wall = time.perf_counter() - t0
    failed = [r for r in rows if r["status"] != "done"]
    if failed:
        raise SystemExit(f"sweep_speedup: {len(failed)} runs failed: {failed[0]['error']}")
    return wall, rows


def cluster_estimate(n: int, workers: int, s: float, alone: float, busy: float):
    """(time, speed-up against one worker) of n runs on ``workers`` workers:
    a run takes ``alone`` s on a machine to itself and ``busy`` s when every
    core runs one (what 2 workers measured here: the cores share caches and
    memory)."""
    one = s + n * alone
    many = s + math.ceil(n / workers) * busy
    return many, one / many


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=4, help="runs in the sweep (default 4)")
    ap.add_argument("--size", type=float, default=300.0, help="cell side, mm (default 300)")
    ap.add_argument("--study", type=int, default=320, help="runs of the cluster estimate")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    base = Config.build(**{"domain.width_mm": args.size, "domain.height_mm": args.size})
    points = expand(base, {"phi": [0.3]}, args.runs, 0)
    small = expand(Config.build(**{"domain.width_mm": 30.0, "domain.height_mm": 30.0}), {}, 2, 0)
    timed(small, 2)  # numba's cache warm in the workers' processes
    start = {w: statistics.median(startup(w) for _ in range(3)) for w in (1, 2)}
    one, rows1 = timed(points, 1)
    two, _ = timed(points, 2)
    stepping = [float(r["wall_s"]) for r in rows1]
    t = statistics.mean(stepping)
    o = max(0.0, (one - start[1]) / len(points) - t)
    busy = (two - start[2]) / math.ceil(len(points) / 2)  # a run's time with both cores busy
    est_time, est_speedup = cluster_estimate(args.study, 32, start[2], t + o, busy)
    out = {
        "runs": args.runs,
        "size_mm": args.size,
        "startup_s": {str(w): round(v, 2) for w, v in start.items()},
        "wall_1_worker_s": round(one, 2),
        "wall_2_workers_s": round(two, 2),
        "speedup_2": round(one / two, 3),
        "stepping_s_per_run": round(t, 2),
        "overhead_s_per_run": round(o, 2),
        "run_s_both_cores_busy": round(busy, 2),
        "study_runs": args.study,
        "estimate_32_workers_s": round(est_time, 1),
        "estimate_32_workers_speedup": round(est_speedup, 1),
    }
    print(
        f"cluster start-up: {start[1]:.2f} s (1 worker), {start[2]:.2f} s (2 workers)\n"
        f"{args.runs} runs of {args.size:g} mm: {t:.1f} s of stepping and {o:.2f} s of "
        f"overhead each ({t + o:.1f} s a run alone, {busy:.1f} s with both cores busy)\n"
        f"1 worker {one:.1f} s, 2 workers {two:.1f} s: speed-up {one / two:.2f}\n"
        f"estimate, {args.study} such runs on 32 workers (4 nodes x 8 cores): "
        f"{est_time:.0f} s, {est_speedup:.1f} x one worker "
        f"(efficiency {est_speedup / 32:.0%})"
    )
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
