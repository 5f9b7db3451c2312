"""What writing the run file costs a run: the time spent in the run-file writer.

    python benchmarks/storage_overhead.py [--phi 0.3] [--size 100] [--preset fine]
        [--width MM --height MM]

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
import tempfile
import time
from pathlib import Path

from frictional_fingers import Config, runner, storage

PARTS = ("create", "snapshot", "write")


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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--phi", type=float, default=0.3)
    ap.add_argument("--size", type=float, default=100.0)
    ap.add_argument("--width", type=float, help="mm (default: --size)")
    ap.add_argument("--height", type=float, help="mm (default: --size)")
    ap.add_argument("--preset", action="append", default=[])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    config = Config.build(
        preset=args.preset,
        phi=args.phi,
        **{
            "domain.width_mm": args.width or args.size,
            "domain.height_mm": args.height or args.size,
        },
    )
    timed_run(Config.build(**{"limits.max_steps": 200}))  # compile or load the kernels
    best = min((timed_run(config) for _ in range(args.repeats)), key=lambda r: r["writing_s"])
    out = {
        "phi": args.phi,
        "width_mm": args.width or args.size,
        "height_mm": args.height or args.size,
        "preset": args.preset,
        **{k: round(v, 3) for k, v in best.items() if k != "steps"},
        "steps": best["steps"],
        "writing_share": round(best["writing_s"] / best["run_s"], 4),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
