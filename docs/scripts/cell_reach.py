"""How far the air got in each run of a sweep of the experiment's cell.

    fingers sweep --preset experiment --geometry nozzle --phi 0.2,0.43 --seeds 10 --out runs/nozzle
    python docs/scripts/cell_reach.py runs/nozzle [--into 50]

For every run (its last snapshot): the stop reason, Lambda, and the reach,
the largest distance of the interface from the inlet side y = 0 (mm). A run
whose reach is above --into mm grew fingers into the cell rather than only
along the inlet wall (for docs/validation.md, section 6).
"""

import argparse
from collections import defaultdict
from pathlib import Path

from frictional_fingers.storage import open_run
from frictional_fingers.sweep import read_results


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--into", type=float, default=50.0, help="reach counted as into the cell, mm")
    args = ap.parse_args()
    groups = defaultdict(list)
    for row in read_results(args.sweep):
        last = open_run(args.sweep / row["run"] / "run.h5").snapshot(-1)
        reach = float(last.chain_xy[:, 1].max())
        groups[float(row["phi"])].append((row["stop_reason"], float(row["lambda_mm"]), reach))
    for phi, runs in sorted(groups.items()):
        into = sum(r[2] > args.into for r in runs)
        print(f"phi = {phi:g}: {into} of {len(runs)} runs reach more than {args.into:g} mm")
        for stop, lam, reach in runs:
            print(f"    {stop:13s} Lambda {lam:5.2f} mm  reach {reach:6.1f} mm")


if __name__ == "__main__":
    main()
