"""Throughput of the current code against version 0.4.0, case by case.

    .venv/bin/python benchmarks/run_benchmarks.py             # full, ~5-10 min; writes results.json
    .venv/bin/python benchmarks/run_benchmarks.py --quick     # tiny version of every case, once
    .venv/bin/python benchmarks/run_benchmarks.py --cases default,chain-5k --repeats 5
    .venv/bin/python benchmarks/run_benchmarks.py --current-only --set numerics.mobile_nodes=7

For each case it prints the steps/s of 0.4.0 (commit fb6eac1, extracted by
``baseline.py``) and of the current code (the working tree's src/), each
the median (and min-max) of ``--repeats`` runs, and the ratio current /
0.4.0, median and min-max of the run-by-run ratios. The two versions run in
worker subprocesses of their own, and each run of a case is advanced in
both at once, 2,500 steps at a time in turns (A B B A A B ...), so that both
see the same load on a shared machine; the air area after every chunk must
be the same in both to the last bit (else the row says RUNS DIFFER). The
ratio of steps per CPU second (the workers' thread time in ``step``) is also
printed: it is blind to the time a loaded machine gives to others. Numba
compilation is excluded (each worker warms up first) and only the time in
``Simulation.step`` counts (see ``baseline.py``). The cases:

Every case runs 0.4's defaults (``defaults = "0.4"``; the 0.4.0 side has no
such key and drops it), so that both versions take the same run:

* ``default``: ``Config.build(defaults="0.4")`` (phi 0.3, 100 x 100 mm) run to
  its end (110,118 steps); its steps/s over the first and the last 20 % of its
  steps give the cost of a step late in a run against early;
* ``fine``: 0.4's ``--preset fine`` (``FINE_04``) on 100 mm, capped at 150,000
  steps (its whole run, 417,372 steps, takes ~25-50 s a time here);
* ``experiment``: ``Config.build(preset="experiment", phi=0.2)`` (nozzle,
  200 x 300 mm), capped at 150,000 steps;
* ``chain-1k``, ``chain-5k``, ``chain-20k``: the line geometry on a cell
  ``nodes x 0.4`` mm wide and 30 mm high (a chain of that many nodes, the
  initial beads removed, noise 0.05), 20,000 steps timed after 2,000
  untimed: the cost of a step should not grow with the chain.

``--quick`` runs a tiny version of every case once (for the test);
``--json PATH`` writes the results (the full run writes
``benchmarks/results.json`` by default) with the machine, its load and the
git commit. ``--preset``/``--set`` change the default case only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline

ROOT = baseline.ROOT
RESULTS = ROOT / "benchmarks" / "results.json"
NODE_SPACING_MM = 0.4  # the default numerics.node_spacing_mm
# the cases run 0.4's defaults in both versions: the same runs, bit for bit
SAME_RUNS = {"defaults": "0.4"}
# 0.4's fine preset (0.5's is the node spacing alone)
FINE_04 = {
    "numerics.node_spacing_mm": 0.2,
    "noise.correlation_mm": 50 * 2.0 / 3.0 * 0.4,
    "numerics.stretch_start_mm": 1.2,
    "numerics.mobile_nodes": 7,
}
FULL_REPEATS = {"default": 5}  # other cases: --repeats (3)


def chain_build(nodes: int, noise: float = 0.05) -> dict:
    """Config.build keys of a line of ~``nodes`` nodes: width nodes x 0.4 mm."""
    return {
        **SAME_RUNS,
        "domain.geometry": "line",
        "domain.width_mm": nodes * NODE_SPACING_MM,
        "domain.height_mm": 30.0,
        "domain.initial_beads": "removed",
        "noise.amplitude": noise,
    }


def cases(quick: bool = False, default_build: dict | None = None) -> list[dict]:
    """The benchmark cases (``quick``: tiny versions), as baseline's workers take
    them: Config.build keys, the steps a worker takes before a run is timed
    (``warm``, a separate run of the same config), the untimed ``warm_steps``
    and the timed ``steps`` of a chain (None: to the run's end), and the
    ``chunk`` of steps the two versions take in turns."""
    cap = {"limits.max_steps": 2000 if quick else 150_000}
    out = [
        {
            "name": "default",
            "build": {**SAME_RUNS, **(default_build or {}), **(cap if quick else {})},
        },
        {"name": "fine", "build": {**SAME_RUNS, **FINE_04, **cap}},
        {"name": "experiment", "build": {**SAME_RUNS, "preset": "experiment", "phi": 0.2, **cap}},
    ]
    for c in out:
        c.update(mode="run", steps=None, chunk=500 if quick else 2500)
    for nodes in (1000, 5000, 20000):
        out.append(
            {
                "name": f"chain-{nodes // 1000}k",
                "mode": "steps",
                "build": chain_build(nodes),
                "warm_steps": 200 if quick else 2000,
                "steps": 1000 if quick else 20000,
                "chunk": 500 if quick else 2500,
            }
        )
    for c in out:
        c["warm"] = 300
    return out


def bench_default(
    repeats: int,
    max_steps: int | None = None,
    presets: tuple[str, ...] = (),
    settings: dict | None = None,
) -> dict:
    """The default run (with ``presets``, then ``settings``) in this process,
    current code only, ``repeats`` times after a warm-up; ``max_steps`` caps it."""
    from frictional_fingers import Config, Simulation

    Simulation(Config.build(**{"limits.max_steps": 200})).run()
    cfg = Config.build(
        **({"preset": presets} if presets else {}),
        **(settings or {}),
        **({"limits.max_steps": max_steps} if max_steps else {}),
    )
    runs = []
    for _ in range(repeats):
        sim = Simulation(cfg)
        t0 = time.perf_counter()
        sim.run()
        runs.append(
            {"run_s": time.perf_counter() - t0, "steps": sim.steps, "stop_reason": sim.stop_reason}
        )
    run_s = statistics.median(r["run_s"] for r in runs)
    return {
        "steps": runs[0]["steps"],
        "stop_reason": runs[0]["stop_reason"],
        "run_s_median": run_s,
        "steps_per_s": runs[0]["steps"] / run_s,
        "runs": runs,
    }


def machine() -> dict:
    info: dict = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as fh:
            info["cpu"] = next(
                line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")
            )
        with open("/proc/meminfo") as fh:
            kb = next(int(line.split()[1]) for line in fh if line.startswith("MemTotal:"))
            info["mem_gb"] = round(kb / 1e6, 1)
    except (OSError, StopIteration):
        pass
    import numba
    import numpy

    info.update(numba=numba.__version__, numpy=numpy.__version__)
    return info


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def _fmt(s: dict) -> str:
    return f"{s['median']:>8,.0f} ({s['min']:,.0f}-{s['max']:,.0f})"


def table(results: dict) -> str:
    labels = results["versions"]
    old = baseline.BASELINE_VERSION in labels
    head = f"  {'case':<11} {'steps':>8} {'n':>2}  " + "  ".join(
        f"{lab + ' steps/s (min-max)':<28}" for lab in labels
    )
    lines = [
        "",
        "== steps/s: median (min-max) of n runs a version, interleaved; numba compiling "
        "excluded ==",
        head + ("  current/0.4.0 (min-max)  by CPU time" if old else ""),
    ]
    for name, res in results["cases"].items():
        row = f"  {name:<11} {res['current']['steps']:>8} {res['current']['n']:>2}  " + "  ".join(
            f"{_fmt(res[lab]):<28}" for lab in labels
        )
        if old:
            r = res["ratio"]
            c = res["ratio_cpu"]
            row += (
                f"  {r['median']:.3f} ({r['min']:.3f}-{r['max']:.3f})  "
                f"{c['median']:.3f} ({c['min']:.3f}-{c['max']:.3f})"
            )
            if not (res["same_steps"] and res["same_run"]):
                row += "  RUNS DIFFER"
        lines.append(row)
    lines += [
        "",
        "== steps per CPU second (the workers' thread time in step; median, min-max) ==",
        f"  {'case':<11} " + "  ".join(f"{lab + ' (min-max)':<28}" for lab in labels),
    ]
    for name, res in results["cases"].items():
        cells = "  ".join(f"{_fmt(res[lab]['cpu']):<28}" for lab in labels)
        lines.append(f"  {name:<11} {cells}")
    lines += [
        "",
        "== late vs early in a run: steps/s over the first and the last 20 % of its steps ==",
        "  (cost late/early = early / late steps/s; by wall time, then by CPU time; "
        "median, min-max)",
    ]
    for name, res in results["cases"].items():
        if res["case"]["mode"] != "run":
            continue
        for lab in labels:
            runs = res["runs"][lab]
            early = statistics.median(x["early_steps_per_s"] for x in runs)
            late = statistics.median(x["late_steps_per_s"] for x in runs)
            parts = []
            for key in ("steps_per_s", "steps_per_cpu_s"):
                costs = [x["early_" + key] / x["late_" + key] for x in runs]
                parts.append(f"{statistics.median(costs):.3f} ({min(costs):.3f}-{max(costs):.3f})")
            lines.append(
                f"  {name:<11} {lab:<8} early {early:>8,.0f}  late {late:>8,.0f}  cost "
                f"late/early {parts[0]}, CPU {parts[1]}; nodes "
                f"{runs[0]['nodes_initial']} -> {runs[0]['nodes_final']}"
            )
    return "\n".join(lines)


README = Path(__file__).resolve().parents[1] / "README.md"
README_MARKERS = ("<!-- benchmarks:start -->", "<!-- benchmarks:end -->")


def readme_table(results: dict) -> str:
    """The README's speed table: each case's ratio current / 0.4.0 by CPU time
    and by wall time (medians, min-max), and the run that measured them."""
    lines = [
        "| case | steps | runs | current / 0.4.0, by CPU time | by wall time |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, res in results["cases"].items():
        c, r = res["ratio_cpu"], res["ratio"]
        same = "" if res["same_steps"] and res["same_run"] else " (RUNS DIFFER)"
        lines.append(
            f"| {name} | {res['current']['steps']:,} | {res['current']['n']} | "
            f"{c['median']:.2f} ({c['min']:.2f}-{c['max']:.2f}){same} | "
            f"{r['median']:.2f} ({r['min']:.2f}-{r['max']:.2f}) |"
        )
    m = results["machine"]
    same = all(r["same_steps"] and r["same_run"] for r in results["cases"].values())
    lines += [
        "",
        f"*`python {results['command']}` at {results['git']} on {m['cpus']} cores "
        f"({m.get('cpu', '?')}), load {results['load_start'][0]:.1f} at the start; "
        "medians (min-max) of the run-by-run ratios; "
        + (
            "every run the same as 0.4.0's to the last bit"
            if same
            else "the rows marked RUNS DIFFER did not run as 0.4.0 did"
        )
        + ". Written by `python benchmarks/run_benchmarks.py --write-readme`.*",
    ]
    return "\n".join(lines)


def write_readme(results: dict, readme: Path = README) -> None:
    """Replace the table between README_MARKERS in ``readme``."""
    write_between(readme, README_MARKERS, readme_table(results))


def write_between(path: Path, markers: tuple[str, str], table: str) -> None:
    """Replace what stands between the two ``markers`` in the file ``path``."""
    text = path.read_text()
    start, end = markers
    if start not in text or end not in text:
        raise SystemExit(f"{path}: no {start} ... {end} markers")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{start}\n{table}\n{end}{tail}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="a tiny version of every case, once")
    ap.add_argument(
        "--json",
        metavar="PATH",
        help="write the results here (full run: default benchmarks/results.json; --quick: none)",
    )
    ap.add_argument("--cases", help="comma-separated case names (default: all)")
    ap.add_argument(
        "--repeats", type=int, help="runs of each case per version (default 3; the default case 5)"
    )
    ap.add_argument(
        "--current-only",
        action="store_true",
        help="no 0.4.0 baseline (also taken when git or its commit is missing)",
    )
    ap.add_argument(
        "--preset",
        action="append",
        default=[],
        metavar="NAME",
        help="a config preset for the default case (repeatable)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="sets",
        help="a config setting for the default case (repeatable)",
    )
    ap.add_argument(
        "--write-readme",
        nargs="?",
        const=str(RESULTS),
        metavar="JSON",
        help="only write the README's speed table from a full run's results "
        "(default benchmarks/results.json), then exit",
    )
    args = ap.parse_args(argv)
    if args.write_readme:
        results = json.loads(Path(args.write_readme).read_text())
        if results.get("quick") or not results.get("baseline_commit"):
            ap.error(f"{args.write_readme}: not a full run against 0.4.0")
        write_readme(results)
        print(f"wrote the speed table of {README}")
        return 0

    from frictional_fingers import Config, ConfigError
    from frictional_fingers.config import parse_assignments

    try:
        settings = parse_assignments(args.sets)
        default_build = {**({"preset": args.preset} if args.preset else {}), **settings}
        Config.build(**default_build)
    except ConfigError as exc:
        ap.error(str(exc))
    todo = cases(args.quick, default_build)
    if args.cases:
        wanted = args.cases.split(",")
        unknown = set(wanted) - {c["name"] for c in todo}
        if unknown:
            ap.error(
                f"unknown case(s) {', '.join(sorted(unknown))}; known: "
                f"{', '.join(c['name'] for c in todo)}"
            )
        todo = [c for c in todo if c["name"] in wanted]

    problem = None if args.current_only else baseline.baseline_problem()
    with_old = not args.current_only and problem is None
    if problem:
        print(f"no 0.4.0 baseline: {problem}; timing the current code only", flush=True)
    t_start = time.perf_counter()
    results: dict = {
        "machine": machine(),
        "git": baseline.git_describe(),
        "baseline_commit": baseline.BASELINE_COMMIT if with_old else None,
        "command": " ".join(["benchmarks/run_benchmarks.py", *(argv or sys.argv[1:])]),
        "quick": args.quick,
        "load_start": _load(),
        "cases": {},
    }
    workers = baseline.start_workers(with_old)
    try:
        results["versions"] = list(workers)
        results["workers"] = {lab: w.hello for lab, w in workers.items()}
        for lab, w in workers.items():
            print(
                f"{lab:<8} imports {w.hello['file']} (version {w.hello['version']}; "
                f"warm-up {w.hello['warmup_s']:.1f} s)",
                flush=True,
            )
        for case in todo:
            reps = 1 if args.quick else args.repeats or FULL_REPEATS.get(case["name"], 3)
            results["cases"][case["name"]] = baseline.compare(
                workers, case, reps, log=lambda s: print(s, flush=True)
            )
    finally:
        for w in workers.values():
            w.close()
    results["load_end"] = _load()
    results["total_s"] = time.perf_counter() - t_start
    print(table(results))
    m = results["machine"]
    print(
        f"\n(total {results['total_s']:.0f} s; {m.get('cpu', '?')}, {m['cpus']} cpus; "
        f"load {results['load_start']} -> {results['load_end']}; git {results['git']})"
    )
    out = args.json or (None if args.quick else str(RESULTS))
    if out:
        Path(out).write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
