"""Version 0.4.0 beside the current code: one benchmark case timed in each.

    .venv/bin/python benchmarks/baseline.py                  # the default run, 3 x each
    .venv/bin/python benchmarks/baseline.py --case chain-5k --repeats 5
    .venv/bin/python benchmarks/baseline.py --list
    .venv/bin/python benchmarks/baseline.py --against HEAD   # the uncommitted change's cost

``--against REV`` puts any commit in 0.4.0's place (extracted into
``benchmarks/.baseline-<commit>/``): the quick check of one change.

The baseline is ``git archive fb6eac1 src`` (version 0.4.0) extracted into
``benchmarks/.baseline-0.4.0/`` (git-ignored; extracted again if the stamp
file does not name that commit). Each version runs in a worker subprocess
of its own: the baseline with ``PYTHONPATH=benchmarks/.baseline-0.4.0/src``,
the current code with ``PYTHONPATH=src`` (the working tree), and each worker
reports ``frictional_fingers.__file__`` and ``__version__`` so that the import
is checked (both say 0.4.0: the path tells them apart). The baseline's
numba cache lives beside its own source, so a worker first warms up (a
5,000-step default run: every kernel compiled or loaded from the cache,
the pocket census called) and then a short run of each case's own config
before the case is timed.

A case is timed in the workers with ``time.perf_counter`` around the
stepping only: ``Simulation(config)`` compiles (or loads) the kernel at
construction in both versions and is timed apart (``init_s``); then the
parent (:func:`compare`, used by ``run_benchmarks.py``) advances the run in
both workers in turns, ``sim.step(chunk)`` in one, then in the other, each
first in every other round (A B B A A B ...), to the run's end or, for a
chain, for a number of steps after some untimed ones. So both versions step
through the same load on a shared machine, and their ratio is far steadier
than that of runs timed one after the other. Each worker sums its time in
``sim.step``; the (steps, time) marks after each chunk give the steps/s over
the first and the last 20 % of a run's steps (interpolated), and the air
area after each chunk, which must be the same in both to the last bit, shows
they ran the same run. The workers also sum their thread's CPU time in
``sim.step`` (time.thread_time): steps per CPU second are blind to the time
a loaded machine gives to others (not to the caches they share), so their
ratio is the steadier one. Only the public API (``Config.build``,
``Simulation``: ``step``, ``steps``, ``proceed``, ``air_area_mm2``,
``n_nodes``, ``stop_reason``) is used, so one worker script serves both
versions.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import time
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
BASELINE_COMMIT = "fb6eac1"
BASELINE_VERSION = "0.4.0"
CACHE = ROOT / "benchmarks" / f".baseline-{BASELINE_VERSION}"
CURRENT_SRC = ROOT / "src"
RESULT = "RESULT "  # prefix of a worker's answer line (anything else on stdout is noise)

# --------------------------------------------------------------------------
# the baseline's source


def _git(*args: str, binary: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["git", *args], cwd=ROOT, capture_output=True, text=not binary, timeout=60
    )


def baseline_problem() -> str | None:
    """Why the baseline cannot be built here (None if it can): no git, not a
    git checkout, or the commit missing (a shallow clone)."""
    if (CACHE / "STAMP").is_file() and (CACHE / "STAMP").read_text().strip().startswith(
        BASELINE_COMMIT
    ):
        return None
    if shutil.which("git") is None:
        return "git is not installed"
    try:
        out = _git("cat-file", "-e", f"{BASELINE_COMMIT}^{{commit}}")
    except (OSError, subprocess.SubprocessError) as exc:
        return f"git failed: {exc}"
    if out.returncode != 0:
        return (
            f"commit {BASELINE_COMMIT} (version {BASELINE_VERSION}) is not in this "
            "repository (a shallow clone?)"
        )
    return None


def ensure_baseline() -> Path:
    """Extract ``git archive fb6eac1 src`` into CACHE once; returns its src dir."""
    problem = baseline_problem()
    if problem:
        raise RuntimeError(problem)
    return extract(BASELINE_COMMIT, CACHE)


def extract(rev: str, cache: Path | None = None) -> Path:
    """``git archive REV src`` extracted once into ``cache`` (default
    benchmarks/.baseline-<commit>, so that its numba cache lives beside it);
    returns its src dir."""
    out = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    if out.returncode != 0:
        raise RuntimeError(f"no commit {rev!r} in this repository")
    full = out.stdout.strip()
    cache = cache or ROOT / "benchmarks" / f".baseline-{full[:12]}"
    src = cache / "src"
    stamp = cache / "STAMP"
    if (
        stamp.is_file()
        and stamp.read_text().strip() == full
        and (src / "frictional_fingers" / "__init__.py").is_file()
    ):
        return src
    out = _git("archive", "--format=tar", full, "src", binary=True)
    if out.returncode != 0:
        raise RuntimeError(f"git archive {rev} failed: {out.stderr!r}")
    if cache.exists():
        shutil.rmtree(cache)
    cache.mkdir(parents=True)
    with tarfile.open(fileobj=BytesIO(out.stdout)) as tar:
        tar.extractall(cache, filter="data")
    stamp.write_text(f"{full}\n")
    return src


def git_describe() -> str:
    """The checkout's commit, '+dirty' if src/ has uncommitted changes."""
    try:
        head = _git("rev-parse", "--short", "HEAD").stdout.strip()
        dirty = _git("status", "--porcelain", "src").stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "?"
    return (head or "?") + ("+dirty" if dirty else "")


# --------------------------------------------------------------------------
# the worker (runs in the subprocess, under either version)


def _rate(marks: list, a: float, b: float, col: int = 1) -> float:
    """Steps/s between steps a and b, the time (column ``col`` of the (steps, wall,
    cpu) marks) interpolated between the marks."""

    def t_at(s: float) -> float:
        for m0, m1 in zip(marks, marks[1:]):
            if m1[0] >= s:
                f = (s - m0[0]) / (m1[0] - m0[0]) if m1[0] > m0[0] else 1.0
                return m0[col] + (m1[col] - m0[col]) * f
        return marks[-1][col]

    dt = t_at(b) - t_at(a)
    return (b - a) / dt if dt > 0 else float("nan")


class _Case:
    """A case's simulation in the worker: started, advanced chunk by chunk, finished."""

    def __init__(self, case: dict):
        from frictional_fingers import Config, Simulation

        build = dict(case["build"])
        if "defaults" not in Config.model_fields:  # a version before 0.5: its own defaults
            build.pop("defaults", None)
        cfg = Config.build(**build)
        warm = Config.build(**{**build, "limits.max_steps": case.get("warm", 300)})
        Simulation(warm).run()
        t0 = time.perf_counter()
        self.sim = Simulation(cfg)
        self.init_s = time.perf_counter() - t0
        self.nodes_initial = self.sim.n_nodes
        self.sim.step(case.get("warm_steps", 0))  # untimed (chains)

    def advance(self, n: int) -> dict:
        c0, t0 = time.thread_time(), time.perf_counter()
        self.sim.step(n)
        dt, cpu = time.perf_counter() - t0, time.thread_time() - c0
        sim = self.sim
        return {
            "steps": sim.steps,
            "dt": dt,
            "cpu": cpu,
            "running": sim.proceed,
            "air": sim.air_area_mm2,
        }

    def finish(self) -> dict:
        sim = self.sim
        return {
            "init_s": self.init_s,
            "cells": int(sim.concentration.size),
            "nodes_initial": self.nodes_initial,
            "nodes_final": sim.n_nodes,
            "stop_reason": sim.stop_reason,
        }


def worker() -> int:
    """Serve one JSON request a line from stdin ({"op": "start", "case": ...},
    {"op": "advance", "n": ...}, {"op": "finish"}), answering RESULT + JSON."""
    import frictional_fingers
    from frictional_fingers import Config, Simulation

    t0 = time.perf_counter()
    Simulation(Config.build(**{"limits.max_steps": 5000})).run()
    hello = {
        "file": frictional_fingers.__file__,
        "version": frictional_fingers.__version__,
        "warmup_s": time.perf_counter() - t0,
    }
    print(RESULT + json.dumps(hello), flush=True)
    case = None
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        try:
            if req["op"] == "start":
                case = _Case(req["case"])
                out = {"steps": case.sim.steps}
            elif req["op"] == "advance":
                out = case.advance(req["n"])
            else:
                out, case = case.finish(), None
        except Exception as exc:  # report, keep serving
            out = {"error": f"{type(exc).__name__}: {exc}"}
        print(RESULT + json.dumps(out), flush=True)
    return 0


# --------------------------------------------------------------------------
# the parent's side


class Worker:
    """A worker subprocess importing frictional_fingers from ``src``."""

    def __init__(self, label: str, src: Path):
        self.label = label
        env = {**os.environ, "PYTHONPATH": str(src)}
        self.proc = subprocess.Popen(
            [PY, str(Path(__file__).resolve()), "--worker"],
            cwd=ROOT,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
        )
        self.hello = self._answer()
        if "error" in self.hello:
            raise RuntimeError(f"{label}: {self.hello['error']}")
        expect = Path(src).resolve() / "frictional_fingers" / "__init__.py"
        if Path(self.hello["file"]).resolve() != expect:
            raise RuntimeError(f"{label}: imported {self.hello['file']}, expected {expect}")

    def _answer(self) -> dict:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith(RESULT):
                return json.loads(line[len(RESULT) :])
        return {"error": f"worker exited (code {self.proc.wait()})"}

    def call(self, **request) -> dict:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        out = self._answer()
        if "error" in out:
            raise RuntimeError(f"{self.label}, {request.get('op')}: {out['error']}")
        return out

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def start_workers(with_baseline: bool = True, against: str | None = None) -> dict[str, Worker]:
    """{'0.4.0': worker, 'current': worker} (only 'current' without the
    baseline); with ``against``, that commit's worker in place of 0.4.0's."""
    workers = {}
    if against:
        workers[against] = Worker(against, extract(against))
    elif with_baseline:
        workers[BASELINE_VERSION] = Worker(BASELINE_VERSION, ensure_baseline())
    workers["current"] = Worker("current", CURRENT_SRC)
    return workers


def spread(values: list[float]) -> dict:
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
    }


def _timed_run(workers: dict[str, Worker], case: dict) -> dict[str, dict]:
    """One run of ``case`` in every worker, advanced a chunk at a time in turns
    (A B B A A B ...: both versions step through the same load); each one's steps,
    wall and CPU time in ``Simulation.step``, and its (steps, wall, cpu) marks."""
    marks, airs, rec, start = {}, {}, {}, {}
    for label, w in workers.items():
        start[label] = w.call(op="start", case=case)["steps"]
        marks[label], airs[label] = [(0, 0.0, 0.0)], []
    limit = case.get("steps")  # timed steps of a chain; None: to the run's end
    active = list(workers)
    rounds = 0
    while active:
        # each version goes first in every other round (A B B A A B ...), so that
        # neither always follows the other
        order = active if rounds % 2 == 0 else active[::-1]
        rounds += 1
        for label in list(order):
            done, t, c = marks[label][-1]
            n = case["chunk"] if limit is None else min(case["chunk"], limit - done)
            a = workers[label].call(op="advance", n=n)
            marks[label].append((a["steps"] - start[label], t + a["dt"], c + a["cpu"]))
            airs[label].append(a["air"])
            if not a["running"] or (limit is not None and a["steps"] - start[label] >= limit):
                active.remove(label)
    for label, w in workers.items():
        steps, wall, cpu = marks[label][-1]
        rec[label] = {**w.call(op="finish"), "steps": steps, "wall_s": wall, "cpu_s": cpu}
        rec[label]["steps_per_s"] = steps / wall if wall > 0 else float("nan")
        rec[label]["steps_per_cpu_s"] = steps / cpu if cpu > 0 else float("nan")
        rec[label]["marks"], rec[label]["airs"] = marks[label], airs[label]
    return rec


def compare(workers: dict[str, Worker], case: dict, repeats: int, log=print) -> dict:
    """Run ``case`` ``repeats`` times in each worker, the two advancing in turns
    a chunk at a time; steps/s of each version (median, min, max), the
    run-by-run ratios current / 0.4.0, and the steps/s over the first and the
    last 20 % of each run's steps."""
    runs: dict[str, list] = {label: [] for label in workers}
    same = True
    for r in range(repeats):
        recs = _timed_run(workers, case)
        airs = [rec.pop("airs") for rec in recs.values()]
        same = same and all(a == airs[0] for a in airs)
        for label, rec in recs.items():
            marks = rec.pop("marks")
            n = rec["steps"]
            rec["early_steps_per_s"] = _rate(marks, 0, 0.2 * n)
            rec["late_steps_per_s"] = _rate(marks, 0.8 * n, n)
            rec["early_steps_per_cpu_s"] = _rate(marks, 0, 0.2 * n, 2)
            rec["late_steps_per_cpu_s"] = _rate(marks, 0.8 * n, n, 2)
            runs[label].append(rec)
            log(
                f"  {case['name']:<12} #{r + 1} {label:<8} {rec['steps']:>8} steps "
                f"{rec['steps_per_s']:>9.0f} steps/s ({rec['stop_reason']})"
            )
    out: dict = {"case": case, "runs": runs}
    for label, recs in runs.items():
        out[label] = spread([x["steps_per_s"] for x in recs])
        out[label]["cpu"] = spread([x["steps_per_cpu_s"] for x in recs])
        out[label]["steps"] = recs[0]["steps"]
        if len({x["steps"] for x in recs}) != 1:
            out[label]["steps_differ"] = sorted({x["steps"] for x in recs})
    others = [label for label in runs if label != "current"]
    if others:  # 0.4.0, or the commit compared against
        old, new = runs[others[0]], runs["current"]
        out["ratio"] = spread([b["steps_per_s"] / a["steps_per_s"] for a, b in zip(old, new)])
        out["ratio_cpu"] = spread(
            [b["steps_per_cpu_s"] / a["steps_per_cpu_s"] for a, b in zip(old, new)]
        )
        out["same_steps"] = [a["steps"] for a in old] == [b["steps"] for b in new]
        # the air area after every chunk equal to the last bit: the same run
        out["same_run"] = same
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--case", default="default", help="a case of run_benchmarks.CASES")
    ap.add_argument("--quick", action="store_true", help="the case's quick version")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--list", action="store_true", help="list the cases")
    ap.add_argument(
        "--against",
        metavar="REV",
        help="compare with this commit instead of 0.4.0 (HEAD: the uncommitted change's cost)",
    )
    args = ap.parse_args(argv)
    if args.worker:
        return worker()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run_benchmarks import cases

    table = {c["name"]: c for c in cases(quick=args.quick)}
    if args.list:
        for name, c in table.items():
            print(f"{name:<12} {c['build']}")
        return 0
    problem = None if args.against else baseline_problem()
    if problem:
        print(f"no baseline: {problem}", file=sys.stderr)
        return 2
    workers = start_workers(against=args.against)
    old = args.against or BASELINE_VERSION
    try:
        for label, w in workers.items():
            print(
                f"{label:<8} {w.hello['file']} (version {w.hello['version']}, "
                f"warm-up {w.hello['warmup_s']:.1f} s)"
            )
        res = compare(workers, table[args.case], args.repeats)
    finally:
        for w in workers.values():
            w.close()
    r, c = res["ratio"], res["ratio_cpu"]
    print(
        f"{args.case}: {old} {res[old]['median']:.0f}, current "
        f"{res['current']['median']:.0f} steps/s; ratio {r['median']:.3f} "
        f"({r['min']:.3f}-{r['max']:.3f}), by CPU time {c['median']:.3f} "
        f"({c['min']:.3f}-{c['max']:.3f}), {r['n']} runs; same runs: {res['same_run']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
