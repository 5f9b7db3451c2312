"""Throughput benchmarks of the frictional-fingers simulator.

    .venv/bin/python benchmarks/run_benchmarks.py            # full run, ~75 s
    .venv/bin/python benchmarks/run_benchmarks.py --quick    # smoke check, < 1 min
    .venv/bin/python benchmarks/run_benchmarks.py --json bench.json
    .venv/bin/python benchmarks/run_benchmarks.py --quick --preset fine --sizes 1000
    .venv/bin/python benchmarks/run_benchmarks.py --sizes 1000 --set numerics.mobile_nodes=7

Three measurements (see benchmarks/README.md for what each number means):

1. default: ``Config.build()`` (phi 0.3, 100 x 100 mm) run to its stop
   condition, in this process after a warm-up run (so numba compilation or
   cache loading is excluded); steps, wall time, steps/s.
2. cold: the same run in a fresh interpreter (``python -c`` with
   ``simulate()``), timed from outside: interpreter start, imports, loading
   the numba cache, the run.
3. chain length: steps/s over a fixed number of steps on chains of ~1,000 to
   ~40,000 nodes (a large initial disc with its beads removed), each in its
   own subprocess so that the grid memory is returned and the peak RSS can be
   reported. The goal is a per-step cost independent of the chain length
   (only the heap's log N may show).

Only the public API (Config, Simulation, simulate) is used, so the script
keeps working while the internals change.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable

# measured peak RSS of a chain-length run: ~34 bytes per grid cell (conc and
# air float64, flags uint8, the rasterizer's accumulation buffer and the
# initial-field temporaries) plus the interpreter and numba (~0.3 GB)
BYTES_PER_CELL = 34.0
BASE_BYTES = 0.35e9


# --------------------------------------------------------------------------
# helpers


def _mem_available() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float("inf")


def _machine() -> dict:
    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "mem_available_gb": round(_mem_available() / 1e9, 1),
    }
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import numba
        import numpy

        info["numba"] = numba.__version__
        info["numpy"] = numpy.__version__
    except ImportError:
        pass
    try:
        import hashlib

        import frictional_fingers

        pkg = Path(frictional_fingers.__file__).parent
        info["package"] = str(pkg)
        h = hashlib.sha256()
        for f in sorted(pkg.glob("*.py")):
            h.update(f.read_bytes())
        info["source_hash"] = h.hexdigest()[:12]
    except ImportError:
        pass
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "src"], cwd=ROOT,
                               capture_output=True, text=True, timeout=10)
        info["git"] = head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def _warm_up() -> float:
    """A tiny run, so that every kernel is compiled (or loaded from the cache)."""
    from frictional_fingers import Config, Simulation

    t0 = time.perf_counter()
    Simulation(Config.build(**{"limits.max_steps": 200})).run()
    return time.perf_counter() - t0


def chain_config(nodes: int, noise: float, spacing: float = 0.4):
    """A run whose initial chain has ~``nodes`` nodes: a disc of radius
    N delta / (2 pi) in a square of side 2R + 40 mm, its beads removed."""
    from frictional_fingers import Config

    radius = nodes * spacing / (2.0 * math.pi)
    width = 2.0 * radius + 40.0
    return Config.build(**{
        "domain.initial_radius_mm": radius,
        "domain.width_mm": width,
        "domain.height_mm": width,
        "domain.initial_beads": "removed",
        "noise.amplitude": noise,
    })


def chain_cells(nodes: int, spacing: float = 0.4) -> int:
    width = 2.0 * nodes * spacing / (2.0 * math.pi) + 40.0
    n = int(round(width / (2.0 / 3.0 * spacing)))
    return n * n


def _preset_arg(presets: tuple[str, ...]) -> dict:
    """``preset=`` only if one is asked for (so the script also runs on
    versions before presets existed)."""
    return {"preset": presets} if presets else {}


# --------------------------------------------------------------------------
# 1. the default run, warm


LONG_RUN_S = 20.0  # a default run longer than this is not repeated
QUICK_CAP = 50_000  # --quick caps the default run (normally ~19,500 steps) at this


def bench_default(repeats: int, max_steps: int | None = None,
                  presets: tuple[str, ...] = (), settings: dict | None = None) -> dict:
    """The default run (with ``presets``, then the dotted-key ``settings``),
    ``repeats`` times (once if it takes over LONG_RUN_S); ``max_steps`` caps
    it (--quick: a safety cap far above its normal length)."""
    from frictional_fingers import Config, Simulation

    warm = _warm_up()
    cfg = Config.build(**_preset_arg(presets), **(settings or {}),
                       **({"limits.max_steps": max_steps} if max_steps else {}))
    runs = []
    for _ in range(repeats):
        if runs and runs[-1]["run_s"] > LONG_RUN_S:
            break
        t0 = time.perf_counter()
        sim = Simulation(cfg)
        t1 = time.perf_counter()
        sim.run()
        t2 = time.perf_counter()
        runs.append({"init_s": t1 - t0, "run_s": t2 - t1, "stepper_s": sim.wall_s,
                     "steps": sim.steps, "nodes": sim.n_nodes, "stop": sim.stop_reason})
    best = min(runs, key=lambda r: r["run_s"])
    run_s = statistics.median(r["run_s"] for r in runs)
    # headline: the best run (least disturbed by other processes), as timeit does
    return {
        "warmup_s": warm,
        "repeats": len(runs),
        "max_steps_cap": max_steps,
        "steps": best["steps"],
        "final_nodes": best["nodes"],
        "stop_reason": best["stop"],
        "init_s": statistics.median(r["init_s"] for r in runs),
        "run_s_median": run_s,
        "run_s_min": best["run_s"],
        "steps_per_s": best["steps"] / best["run_s"],
        "steps_per_s_median": best["steps"] / run_s,
        "us_per_step": 1e6 * best["run_s"] / best["steps"],
        "runs": runs,
    }


# --------------------------------------------------------------------------
# 2. the default run, cold (fresh interpreter)

_COLD = r"""
import json, sys, time
t0 = time.perf_counter()
from frictional_fingers import simulate
t1 = time.perf_counter()
cap = int(sys.argv[1])
r = simulate(**({"limits.max_steps": cap} if cap else {}))
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "simulate_s": t2 - t1,
                  "steps": r.summary["steps"], "stop": r.summary["stop_reason"]}))
"""


def bench_cold(repeats: int, max_steps: int | None = None) -> dict:
    """``repeats`` fresh-interpreter runs (fewer if one takes over LONG_RUN_S)
    after a short priming run (200 steps, which compiles and caches whatever
    the in-process warm-up did not, e.g. the summary's kernels)."""
    runs = []
    for k in range(repeats + 1):
        if k > 1 and runs[-1]["wall_s"] > LONG_RUN_S:
            break
        cap = 200 if k == 0 else (max_steps or 0)
        t0 = time.perf_counter()
        out = subprocess.run([PY, "-c", _COLD, str(cap)], cwd=ROOT, capture_output=True,
                             text=True, timeout=1800)
        wall = time.perf_counter() - t0
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1:] or ["failed"]}
        rec = json.loads(out.stdout.strip().splitlines()[-1])
        rec["wall_s"] = wall
        runs.append(rec)
    timed = runs[1:]
    return {
        "repeats": len(timed),
        "priming_wall_s": runs[0]["wall_s"],
        "wall_s_min": min(r["wall_s"] for r in timed),
        "wall_s_median": statistics.median(r["wall_s"] for r in timed),
        "import_s_min": min(r["import_s"] for r in timed),
        "simulate_s_min": min(r["simulate_s"] for r in timed),
        "steps": timed[0]["steps"],
        "runs": runs,
    }


# --------------------------------------------------------------------------
# 3. cost per step versus chain length (one subprocess per size)


def _child_chain(nodes: int, noise: float, warm_steps: int, steps: int, blocks: int) -> dict:
    """Runs in the subprocess: build, warm up, time ``steps`` steps in ``blocks``
    equal blocks (the block rates show whether the cost drifts as the pattern
    develops)."""
    import resource

    _warm_up()
    cfg = chain_config(nodes, noise)
    t0 = time.perf_counter()
    from frictional_fingers import Simulation

    sim = Simulation(cfg)
    init = time.perf_counter() - t0
    n0 = sim.n_nodes
    sim.step(warm_steps)
    rates = []
    total_t = 0.0
    s_start = sim.steps
    for _ in range(blocks):
        if not sim.proceed:
            break
        s0 = sim.steps
        t0 = time.perf_counter()
        sim.step(steps // blocks)
        dt = time.perf_counter() - t0
        total_t += dt
        rates.append((sim.steps - s0) / dt)
    timed = sim.steps - s_start
    return {
        "nodes_initial": n0,
        "nodes_final": sim.n_nodes,
        "cells": int(sim.concentration.size),
        "width_mm": cfg.domain.width_mm,
        "init_s": init,
        "steps_timed": timed,
        "steps_per_s": timed / total_t if total_t > 0 else float("nan"),
        "steps_per_s_blocks": rates,
        "steps_per_s_best_block": max(rates) if rates else float("nan"),
        "stop_reason": sim.stop_reason,
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9,
    }


def bench_chain(sizes, noise: float, warm_steps: int, steps: int, blocks: int) -> list:
    rows = []
    for nodes in sizes:
        cells = chain_cells(nodes)
        need = BASE_BYTES + BYTES_PER_CELL * cells
        avail = _mem_available()
        if need > 0.85 * avail:
            rows.append({"nodes_target": nodes, "cells": cells, "skipped":
                         f"needs ~{need / 1e9:.1f} GB, {avail / 1e9:.1f} GB available"})
            print(f"  {nodes:>6} nodes: skipped ({rows[-1]['skipped']})", flush=True)
            continue
        args = [PY, __file__, "--child-chain", str(nodes), "--noise", str(noise),
                "--warm-steps", str(warm_steps), "--steps", str(steps), "--blocks", str(blocks)]
        t0 = time.perf_counter()
        out = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=1800)
        if out.returncode != 0:
            err = (out.stderr.strip().splitlines() or ["failed"])[-1]
            rows.append({"nodes_target": nodes, "cells": cells, "error": err})
            print(f"  {nodes:>6} nodes: error {err}", flush=True)
            continue
        rec = json.loads(out.stdout.strip().splitlines()[-1])
        rec["nodes_target"] = nodes
        rec["subprocess_s"] = time.perf_counter() - t0
        rows.append(rec)
        print(f"  {rec['nodes_initial']:>6} nodes: {rec['steps_per_s']:>8.0f} steps/s, "
              f"init {rec['init_s']:.1f} s, peak {rec['peak_rss_gb']:.1f} GB", flush=True)
    return rows


# --------------------------------------------------------------------------
# report


def _table(results: dict) -> str:
    d, c, rows = results["default"], results.get("cold", {}), results["chain"]
    presets = results["params"].get("presets") or ()
    args = ([f"preset={presets!r}"] if presets else []) + [
        f"{k}={v!r}" for k, v in (results["params"].get("settings") or {}).items()]
    lines = ["", f"== default run (Config.build({', '.join(args)}): phi 0.3, 100 x 100 mm) =="]
    cap = f"; capped at {d['max_steps_cap']} steps" if d.get("max_steps_cap") else ""
    lines.append(f"  steps              {d['steps']:>10d}   (stop: {d['stop_reason']}, "
                 f"{d['final_nodes']} nodes at the end{cap})")
    lines.append(f"  init               {d['init_s']:>10.3f} s")
    lines.append(f"  run (warm)         {d['run_s_min']:>10.3f} s   best of "
                 f"{d['repeats']}, median {d['run_s_median']:.3f} s")
    lines.append(f"  throughput         {d['steps_per_s']:>10.0f} steps/s  "
                 f"({d['us_per_step']:.1f} us/step; median run {d['steps_per_s_median']:.0f} "
                 "steps/s)")
    if "wall_s_min" in c:
        lines.append(f"  cold, fresh python {c['wall_s_min']:>10.3f} s   best of {c['repeats']} "
                     f"(import {c['import_s_min']:.2f} s + simulate {c['simulate_s_min']:.2f} s "
                     f"+ interpreter); priming run (200 steps) {c['priming_wall_s']:.2f} s")
    elif c:
        lines.append(f"  cold run failed: {c.get('error')}")
    lines.append("")
    lines.append("== cost per step versus chain length (initial beads removed, noise "
                 f"{results['params']['noise']:g}; {results['params']['steps']} steps timed "
                 f"in {results['params']['blocks']} blocks after "
                 f"{results['params']['warm_steps']}) ==")
    lines.append(f"  {'nodes':>7} {'grid cells':>12} {'init s':>8} {'steps/s':>9} "
                 f"{'us/step':>8} {'first/last block':>17} {'peak GB':>8}  nodes at end")
    for r in rows:
        if "skipped" in r or "error" in r:
            lines.append(f"  {r['nodes_target']:>7} {r['cells']:>12,d}  "
                         f"{r.get('skipped') or r.get('error')}")
            continue
        b = r["steps_per_s_blocks"]
        lines.append(f"  {r['nodes_initial']:>7} {r['cells']:>12,d} {r['init_s']:>8.2f} "
                     f"{r['steps_per_s']:>9.0f} {1e6 / r['steps_per_s']:>8.1f} "
                     f"{b[0]:>8.0f}/{b[-1]:<8.0f} "
                     f"{r['peak_rss_gb']:>8.2f}  {r['nodes_final']} ({r['stop_reason']})")
    ok = [r for r in rows if "steps_per_s" in r]
    if len(ok) >= 2:
        lines.append(f"  ratio steps/s({ok[0]['nodes_initial']}) / steps/s"
                     f"({ok[-1]['nodes_initial']}) = {results['chain_ratio']:.3f}; best blocks "
                     f"{results['chain_ratio_best_blocks']:.3f}  (1.0: cost independent of "
                     "chain length)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="reduced run (< 1 min)")
    ap.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    ap.add_argument("--sizes", type=lambda s: [int(x) for x in s.split(",")],
                    help="chain lengths, comma separated (default 1000,5000,20000,40000; "
                    "quick: 1000,5000)")
    ap.add_argument("--noise", type=float, default=0.05,
                    help="noise.amplitude of the chain-length runs (default 0.05)")
    ap.add_argument("--steps", type=int, help="timed steps per size (default 20000; "
                    "quick: 10000)")
    ap.add_argument("--blocks", type=int, help="blocks the timed steps are split into "
                    "(default 4; quick: 2)")
    ap.add_argument("--warm-steps", type=int, default=2000,
                    help="untimed steps before the timed blocks (default 2000)")
    ap.add_argument("--preset", action="append", default=[], metavar="NAME",
                    help="a config preset for the default run, e.g. fine (repeatable; the "
                    "cold and chain-length runs keep the defaults)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                    help="a config setting for the default run, e.g. numerics.mobile_nodes=7 "
                    "(repeatable; applied after the presets)")
    ap.add_argument("--child-chain", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.child_chain:
        rec = _child_chain(args.child_chain, args.noise, args.warm_steps, args.steps,
                           args.blocks)
        print(json.dumps(rec))
        return 0

    from frictional_fingers import Config, ConfigError
    from frictional_fingers.config import parse_assignments

    try:
        settings = parse_assignments(args.sets)
        Config.build(**_preset_arg(tuple(args.preset)), **settings)
    except ConfigError as exc:
        ap.error(str(exc))
    sizes = args.sizes or ([1000, 5000] if args.quick else [1000, 5000, 20000, 40000])
    steps = args.steps or (10000 if args.quick else 20000)
    blocks = args.blocks or (2 if args.quick else 4)
    t_start = time.perf_counter()
    results: dict = {"machine": _machine(), "quick": args.quick,
                     "params": {"sizes": sizes, "noise": args.noise, "steps": steps,
                                "blocks": blocks, "warm_steps": args.warm_steps,
                                "presets": tuple(args.preset), "settings": settings}}
    print("default run (warm) ...", flush=True)
    cap = QUICK_CAP if args.quick else None
    results["default"] = bench_default(1 if args.quick else 5, cap, tuple(args.preset),
                                       settings)
    print("default run (cold, fresh interpreter) ...", flush=True)
    results["cold"] = bench_cold(1 if args.quick else 3, cap)
    print("cost per step versus chain length ...", flush=True)
    results["chain"] = bench_chain(sizes, args.noise, args.warm_steps, steps, blocks)
    ok = [r for r in results["chain"] if "steps_per_s" in r]
    if len(ok) >= 2:
        results["chain_ratio"] = ok[0]["steps_per_s"] / ok[-1]["steps_per_s"]
        results["chain_ratio_best_blocks"] = (ok[0]["steps_per_s_best_block"]
                                              / ok[-1]["steps_per_s_best_block"])
    results["total_s"] = time.perf_counter() - t_start
    print(_table(results))
    m = results["machine"]
    print(f"\n(total {results['total_s']:.0f} s; {m.get('cpu', '?')}, {m.get('cpus')} cpus; "
          f"package {m.get('package', '?')}, source {m.get('source_hash', '?')}, "
          f"git {m.get('git', '?')})")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
