"""The default run's CPU time: the working tree against another commit, interleaved.

    .venv/bin/python benchmarks/ab.py HEAD            # the uncommitted change's cost
    .venv/bin/python benchmarks/ab.py fb6eac1 --rounds 5

For quick checks while optimising, before ``run_benchmarks.py``: ``git
archive REV src`` is extracted to a temporary directory (with its own numba
cache, beside its sources), and each round runs the default run
(``Config.build()``) to its end once with the working tree's ``src`` and
once with REV's, each in a fresh process, timing ``Simulation.step`` by the
thread's CPU time (compiling excluded). Prints the times, the ratio of the
least times (the least disturbed on a shared machine) and of the medians,
and whether both took the same steps.
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ONE_RUN = """
import time
from frictional_fingers import Config, Simulation
sim = Simulation(Config.build())
t = time.thread_time()
sim.step(10**12)
print(time.thread_time() - t, sim.steps)
"""


def one_run(src: Path) -> tuple[float, int]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run(
        [sys.executable, "-c", ONE_RUN],
        env=env,
        cwd=tempfile.gettempdir(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return float(out[0]), int(out[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rev", help="the commit to compare with (e.g. HEAD)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", args.rev, "src"], capture_output=True, check=True
    ).stdout
    with tempfile.TemporaryDirectory(prefix="fingers-ab-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tmp, filter="data")
        other = Path(tmp) / "src"
        one_run(other)  # compiles REV's kernels into its cache
        work, base, steps = [], [], set()
        for _ in range(args.rounds):
            for times, src in ((work, ROOT / "src"), (base, other)):
                cpu, n = one_run(src)
                times.append(cpu)
                steps.add(n)
    print(f"working tree: {' '.join(f'{t:.3f}' for t in sorted(work))} s")
    print(f"{args.rev}: {' '.join(f'{t:.3f}' for t in sorted(base))} s")
    print(
        f"working tree / {args.rev}: {min(work) / min(base):.3f} (least), "
        f"{statistics.median(work) / statistics.median(base):.3f} (median); "
        + ("the same steps" if len(steps) == 1 else f"STEPS DIFFER: {sorted(steps)}")
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
