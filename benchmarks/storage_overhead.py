"""What writing the run file costs a run: the time spent in the run-file writer.

    python benchmarks/storage_overhead.py [--phi 0.3] [--size 100] [--preset fine]
        [--width MM --height MM]
    python benchmarks/storage_overhead.py --write-docs   # every case of TABLE_CASES,
                                                         # into docs/performance.md

Runs ``runner.run_to_directory`` (what ``fingers run`` does: series every 10
steps, a snapshot at every percent of the cell's air, the run file rewritten
every 30 s and at the end) into a temporary directory and times every call
of the writer, ``RunWriter.create``, ``snapshot`` and ``write``. Reports
each, their sum, the run's stepping time (the summary's ``wall_s``, which
counts neither) and the sum's share of it. The pattern image, drawn once
per run, is not writing and is left out. The least of ``--repeats`` runs.
"""

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

from run_benchmarks import write_between  # benchmarks/, the script's own folder

from frictional_fingers import Config, runner, storage

PARTS = ("create", "snapshot", "write")
DOCS = Path(__file__).resolve().parent.parent / "docs" / "performance.md"
MARKERS = ("<!-- storage:start -->", "<!-- storage:end -->")
# the runs of the docs' table: (what the table calls it, the options of this script)
TABLE_CASES = (
    ("default, 100 mm", {}),
    ("`--size 200`", {"size": 200.0}),
    ("`--size 300`", {"size": 300.0}),
    ("`--preset fine` (δ = 0.2 mm)", {"preset": ["fine"]}),
    (
        "`--preset experiment --phi 0.2 --width 200 --height 300`",
        {"preset": ["experiment"], "phi": 0.2, "width": 200.0, "height": 300.0},
    ),
)


def timed_run(config: Config) -> dict[str, float]:
    """Run ``config`` into a temporary directory: seconds in each writer call."""
    spent = dict.fromkeys(PARTS, 0.0)
    originals = {name: getattr(storage.RunWriter, name) for name in PARTS}

    def timing(name):
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return originals[name](*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t0

        return call

    for name in PARTS:
        setattr(storage.RunWriter, name, timing(name))
    try:
        with tempfile.TemporaryDirectory() as tmp:
            summary = runner.run_to_directory(config, Path(tmp) / "run")
    finally:
        for name, original in originals.items():
            setattr(storage.RunWriter, name, original)
    return {
        **spent,
        "writing_s": sum(spent.values()),
        "run_s": summary["wall_s"],
        "steps": summary["steps"],
    }


def measure(phi=0.3, size=100.0, width=None, height=None, preset=(), repeats=2) -> dict:
    """The writer's times in the run of these options, least of ``repeats``."""
    config = Config.build(
        preset=list(preset),
        phi=phi,
        **{"domain.width_mm": width or size, "domain.height_mm": height or size},
    )
    best = min((timed_run(config) for _ in range(repeats)), key=lambda r: r["writing_s"])
    return {
        "phi": phi,
        "width_mm": width or size,
        "height_mm": height or size,
        "preset": list(preset),
        **{k: round(v, 3) for k, v in best.items() if k != "steps"},
        "steps": best["steps"],
        "writing_share": round(best["writing_s"] / best["run_s"], 4),
    }


def docs_table(repeats: int) -> str:
    """The docs' table: every case of TABLE_CASES measured now."""
    load = os.getloadavg()[0]
    lines = ["| run | stepping | writing | share |", "|---|---:|---:|---:|"]
    for name, options in TABLE_CASES:
        r = measure(repeats=repeats, **options)
        lines.append(
            f"| {name} | {r['run_s']:.1f} s | {r['writing_s']:.2f} s | "
            f"{100 * r['writing_share']:.1f} % |"
        )
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    lines += [
        "",
        f"*`python benchmarks/storage_overhead.py --write-docs --repeats {repeats}` at "
        f"{commit or '?'} on {os.cpu_count()} cores, load {load:.1f} at the start; the least "
        "writing time of the repeats.*",
    ]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--phi", type=float, default=0.3)
    ap.add_argument("--size", type=float, default=100.0)
    ap.add_argument("--width", type=float, help="mm (default: --size)")
    ap.add_argument("--height", type=float, help="mm (default: --size)")
    ap.add_argument("--preset", action="append", default=[])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--write-docs", action="store_true", help=f"measure TABLE_CASES into {DOCS}")
    args = ap.parse_args()
    timed_run(Config.build(**{"limits.max_steps": 200}))  # compile or load the kernels
    if args.write_docs:
        table = docs_table(args.repeats)
        write_between(DOCS, MARKERS, table)
        print(table)
        return
    options = {"width": args.width, "height": args.height, "preset": args.preset}
    print(json.dumps(measure(args.phi, args.size, repeats=args.repeats, **options)))


if __name__ == "__main__":
    main()
