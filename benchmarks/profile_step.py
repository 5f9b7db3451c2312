"""Where does the time of a step go?

    .venv/bin/python benchmarks/profile_step.py [--quick] [--steps 10000] [--json OUT]

cProfile cannot see inside numba kernels, so this script measures them from
the inside, on a realistic state: the default config (phi 0.3, 100 x 100 mm)
after ``--steps`` steps (mid-run; the default run stops at ~19,500).

1. **Kernels in isolation.** Each kernel is called many times from a
   numba-compiled loop over realistic arguments (the chain's nodes, segments
   centred on its mobile nodes), timed with the CPU's time-stamp counter
   inside the loop, minus the cost of the same loop around a trivial kernel.
   Kernels that mutate the state run on copies of the state tuple.
2. **Calls and allocations per step.** A few hundred steps are replayed with
   the kernels of ``stepper``, ``field`` and ``spline`` run as plain Python
   (``py_func``) behind counting wrappers, and ``np.empty`` / ``np.zeros``
   counted per calling function; the chain's heap, the threshold law and the
   generator stay compiled and are only counted. The replay also measures
   how many stencil entries each ``find_link`` examines. A subprocess with
   ``NUMBA_NRT_STATS=1`` counts the real numba heap allocations per step and
   per kernel call.
3. **Statements of a real step.** The source of ``stepper.step`` is rewritten
   (AST) with a time-stamp read around each of its top-level statements and
   compiled; it runs a few thousand steps on a copy of the state and is
   checked bit for bit against ``stepper.step``. Being generated from the
   current source, it follows the package's changes.
4. **What-if / cross-check.** ``_rasterize_sweep`` against an independent
   accumulation-buffer rasterizer of the swept loop written here (with
   ``field._coverage_line``), on the same old/new paths: time and largest
   difference of a cell's area. (On 5b76c37, with the triangle-strip
   rasterizer, this showed the 10x that commit 8098fbe then took.)

Every section is independent: if the package's internals change so that one
fails, it reports the error and the others still run.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import inspect
import json
import os
import subprocess
import sys
import textwrap
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic

from frictional_fingers import Config, Simulation, chain, field, simulation, stepper
from frictional_fingers.chain import LINK, MOBILE, NEXT, PREV, STATE, X, Y

S = stepper
# the stepper's source as imported (the file may be edited while this runs)
STEPPER_SOURCE = Path(stepper.__file__).read_text()


def _params(name):
    fn = getattr(stepper, name, None)
    try:
        return tuple(inspect.signature(fn.py_func).parameters)
    except (AttributeError, TypeError, ValueError):
        return ()


# the internal signatures the isolated move-part timings know (sections 1, 4):
# 1 = up to 8098fbe (closed chain), 2 = with open chains (walk, shared ends)
MOVE_API = {
    (("st", "seg", "ox", "oy", "no"),
     ("st", "ox", "oy", "no", "wx", "wy", "nw", "cells", "dareas")): 1,
    (("st", "sid", "sx", "sy"),
     ("st", "ox", "oy", "no", "wx", "wy", "nw", "shared_start", "shared_end", "cells",
      "dareas")): 2,
}.get((_params("_target_spline"), _params("_rasterize_sweep")), 0)
SEG_WIDTH = int(getattr(stepper, "WS_WIDTH", 64))
# the state arrays proper (the tuple may carry scratch arrays after them)
N_STATE = len(getattr(simulation, "STATE_ARRAYS", ())) or 14


# --------------------------------------------------------------------------
# timing inside numba


@intrinsic
def rdtsc(typingctx):
    """The CPU's time-stamp counter (llvm.readcyclecounter)."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@njit
def _tsc_spin(n):
    a = rdtsc()
    s = 0
    for _ in range(n):
        b = rdtsc()
        s += rdtsc() - b
    return rdtsc() - a, s


def tsc_per_us() -> tuple[float, float]:
    """Time-stamp counter ticks per microsecond, and ticks of an rdtsc pair."""
    _tsc_spin(10)
    t0 = time.perf_counter()
    ticks, pair = _tsc_spin(3_000_000)
    dt = time.perf_counter() - t0
    return ticks / (dt * 1e6), pair / 3_000_000


def copy_state(st):
    return tuple(a.copy() for a in st)


def same_state(a, b) -> bool:
    """Equal state arrays (scratch arrays after them are not compared)."""
    return all(np.array_equal(x, y, equal_nan=True)
               for x, y in zip(a[:N_STATE], b[:N_STATE], strict=True))


def source_hash() -> str:
    src = Path(stepper.__file__).parent
    h = hashlib.sha256()
    for f in sorted(src.glob("*.py")):
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


# --------------------------------------------------------------------------
# the realistic state


SPACING_MM = 0.4  # numerics.node_spacing_mm of the profiled run (--spacing)
PRESETS: list[str] = []  # config presets of the profiled run (--preset), under --spacing


def prepare(steps: int) -> Simulation:
    Simulation(Config.build(**{"limits.max_steps": 200})).run()  # compile / load cache
    sim = Simulation(Config.build(preset=PRESETS, **{"numerics.node_spacing_mm": SPACING_MM}))
    sim.step(steps)
    return sim


def chain_nodes(sim):
    ids = sim.node_ids
    mobile = ids[sim._st[1][ids, STATE] == MOBILE]
    return ids.astype(np.int64), mobile.astype(np.int64)


def segment_centres(sim):
    """Nodes whose whole 2h+1 moving segment is mobile (possible step centres)."""
    ids, _ = chain_nodes(sim)
    ni = sim._st[1]
    h = int(sim._st[12][S.I_HALF])
    mob = ni[ids, STATE] == MOBILE
    n = len(ids)
    ok = [k for k in range(n) if all(mob[(k + r) % n] for r in range(-h, h + 1))]
    return ids[ok]


# --------------------------------------------------------------------------
# 1. kernels in isolation (loops compiled with numba, ticks measured inside)


@njit
def _trivial(st, node):
    return st[0][node, X]


@njit
def h_noop(st, nodes, reps):
    acc = 0.0
    t0 = rdtsc()
    for _ in range(reps):
        for k in range(nodes.shape[0]):
            acc += _trivial(st, nodes[k])
    return rdtsc() - t0, acc


@njit
def h_update_geometry(st, nodes, reps):
    t0 = rdtsc()
    for _ in range(reps):
        for k in range(nodes.shape[0]):
            S.update_geometry(st, nodes[k])
    return rdtsc() - t0, 0.0


@njit
def h_search_link(st, nodes, reps):
    t0 = rdtsc()
    for _ in range(reps):
        for k in range(nodes.shape[0]):
            S.search_link(st, nodes[k])
    return rdtsc() - t0, 0.0


@njit
def h_link_is_current(st, nodes, reps):
    s = 0
    t0 = rdtsc()
    for _ in range(reps):
        for k in range(nodes.shape[0]):
            s += S.link_is_current(st, nodes[k])
    return rdtsc() - t0, s


@njit
def h_node_key(st, nodes, reps):
    acc = 0.0
    t0 = rdtsc()
    for _ in range(reps):
        for k in range(nodes.shape[0]):
            acc += S.node_key(st, nodes[k])
    return rdtsc() - t0, acc


@njit
def h_heap_set(st, nodes, reps):
    """Re-key queued nodes by +-1e-3 mm (a typical small change), alternately."""
    nf, ni, heap, cnt = st[0], st[1], st[2], st[4]
    t0 = rdtsc()
    for r in range(reps):
        d = 1e-3 if r % 2 == 0 else -1e-3
        for k in range(nodes.shape[0]):
            node = nodes[k]
            if ni[node, chain.HPOS] >= 0:
                chain.heap_set(heap, nf, ni, cnt, S.C_HEAP, node, nf[node, chain.KEY] + d)
    return rdtsc() - t0, 0.0


@njit
def h_pick(st, reps):
    acc = 0.0
    S.pick(st)  # first call repairs stale queue entries; time the settled call
    t0 = rdtsc()
    for _ in range(reps):
        node, p = S.pick(st)
        acc += p
    return rdtsc() - t0, acc


@njit
def _segment(st, centre, seg, ox, oy):
    """The segment and old path around ``centre``, as stepper.step builds them."""
    nf, ni = st[0], st[1]
    h = st[12][S.I_HALF]
    half = h + S.BOUNDARY
    seg[half] = centre
    for r in range(1, half + 1):
        seg[half - r] = ni[seg[half - r + 1], PREV]
        seg[half + r] = ni[seg[half + r - 1], NEXT]
    no = 2 * h + 3
    for r in range(no):
        ox[r] = nf[seg[S.BOUNDARY - 1 + r], X]
        oy[r] = nf[seg[S.BOUNDARY - 1 + r], Y]
    return no


@njit
def _move_v1(st, centre, seg, sx, sy, ox, oy, wx, wy, cells, dareas, ticks):
    """One move's geometry, API 1: returns (new nodes, swept cells, old points)."""
    seg = seg[: 2 * (st[12][S.I_HALF] + S.BOUNDARY) + 1]  # its length is the segment's
    t0 = rdtsc()
    no = _segment(st, centre, seg, ox, oy)
    t1 = rdtsc()
    t, px, py, mx, my = S._target_spline(st, seg, ox, oy, no)
    t2 = rdtsc()
    n = S._place_nodes(st, t, px, py, mx, my, wx, wy)
    t3 = rdtsc()
    count = S._rasterize_sweep(st, ox, oy, no, wx, wy, n + 2, cells, dareas)[0]
    t4 = rdtsc()
    ticks[0] += t1 - t0
    ticks[1] += t2 - t1
    ticks[2] += t3 - t2
    ticks[3] += t4 - t3
    return n, count, no


@njit
def _move_v2(st, centre, seg, sx, sy, ox, oy, wx, wy, cells, dareas, ticks):
    """One move's geometry, API 2 (closed chain: both ends shared)."""
    h = st[12][S.I_HALF]
    half = h + S.BOUNDARY
    t0 = rdtsc()
    S.walk(st[0], st[1], st[4], st[11], centre, half, seg, sx, sy)
    lo = half - h - 1
    no = 2 * h + 3
    for r in range(no):  # the rasterizer reuses sx, sy as scratch
        ox[r] = sx[lo + r]
        oy[r] = sy[lo + r]
    t1 = rdtsc()
    S._target_spline(st, seg, sx, sy)
    t2 = rdtsc()
    n = S._place_nodes(st, wx, wy)
    t3 = rdtsc()
    count = S._rasterize_sweep(st, ox, oy, no, wx, wy, n + 2, True, True, cells, dareas)[0]
    t4 = rdtsc()
    ticks[0] += t1 - t0
    ticks[1] += t2 - t1
    ticks[2] += t3 - t2
    ticks[3] += t4 - t3
    return n, count, no


_move = _move_v2 if MOVE_API == 2 else _move_v1


@njit
def _rasterize_v1(st, ox, oy, no, wx, wy, nw, cells, dareas):
    return S._rasterize_sweep(st, ox, oy, no, wx, wy, nw, cells, dareas)[0]


@njit
def _rasterize_v2(st, ox, oy, no, wx, wy, nw, cells, dareas):
    return S._rasterize_sweep(st, ox, oy, no, wx, wy, nw, True, True, cells, dareas)[0]


_rasterize = _rasterize_v2 if MOVE_API == 2 else _rasterize_v1


@njit
def _move_buffers(st):
    iprm = st[12]
    no = 2 * iprm[S.I_HALF] + 3
    w = iprm[S.I_MAX_NEW] + 2
    seg = np.empty(SEG_WIDTH, np.int64)
    sx = np.empty(SEG_WIDTH)
    sy = np.empty(SEG_WIDTH)
    ox = np.empty(no)
    oy = np.empty(no)
    wx = np.empty(SEG_WIDTH)
    wy = np.empty(SEG_WIDTH)
    cells = np.empty(64 * (no + w), np.int64)
    dareas = np.empty(cells.shape[0])
    return seg, sx, sy, ox, oy, wx, wy, cells, dareas


@njit
def h_move_parts(st, centres, reps):
    """Ticks of [segment and old path, _target_spline, _place_nodes,
    _rasterize_sweep] over segments centred on ``centres``; only scratch
    changes. Also returns the mean number of cells touched and of new nodes."""
    seg, sx, sy, ox, oy, wx, wy, cells, dareas = _move_buffers(st)
    ticks = np.zeros(4, np.int64)
    cells_total = 0
    new_total = 0
    for _ in range(reps):
        for c in range(centres.shape[0]):
            n, count, no = _move(st, centres[c], seg, sx, sy, ox, oy, wx, wy, cells, dareas,
                                 ticks)
            cells_total += count
            new_total += n
    calls = reps * centres.shape[0]
    return ticks, cells_total / calls, new_total / calls


@njit
def h_deposit(st, segs, masses):
    """deposit() into disjoint segments of mobile nodes whose links are reset
    (as for the new nodes of a step, which start without a link)."""
    ni = st[1]
    m = segs.shape[1]
    t0 = rdtsc()
    for s in range(segs.shape[0]):
        for k in range(m):
            ni[segs[s, k], LINK] = -1
        S.deposit(st, segs[s], masses, m)
    return rdtsc() - t0


@njit
def h_steps(st, n):
    t0 = rdtsc()
    done = 0
    for _ in range(n):
        if S.step(st) != S.RUNNING:
            break
        done += 1
    return rdtsc() - t0, done


REPEAT = 5  # timings keep the best of REPEAT (least disturbed by other processes)


def _best(fn, *args, repeat=None):
    repeat = repeat or REPEAT
    fn(*args[:-1], 1)  # compile (the last argument is the repetition count)
    return min(fn(*args)[0] for _ in range(repeat))


def isolation(sim, tpu: float, quick: bool) -> dict:
    st = sim._st
    ids, mobile = chain_nodes(sim)
    centres = segment_centres(sim)
    reps = 20 if quick else 200
    out: dict = {"nodes": len(ids), "mobile": len(mobile), "centres": len(centres)}
    noop = _best(h_noop, st, ids, reps) / (reps * len(ids))
    out["loop_overhead_us"] = noop / tpu
    res = {}

    def per_call(name, fn, args, calls, note):
        try:
            args = (copy_state(args[0]),) + tuple(args[1:])
            res[name] = {"us": max(_best(fn, *args) / calls - noop, 0.0) / tpu,
                         "calls_timed": calls, "note": note}
        except Exception as err:  # report and go on
            res[name] = {"error": f"{type(err).__name__}: {err}"}

    per_call("update_geometry", h_update_geometry, (st, ids, reps), reps * len(ids),
             "one node's local spline: curvature and normal")
    per_call("search_link", h_search_link, (st, mobile, reps), reps * len(mobile),
             "link search from scratch (find_link) + store")
    per_call("link_is_current", h_link_is_current, (st, mobile, reps), reps * len(mobile),
             "is the stored link still a candidate?")
    per_call("node_key", h_node_key, (st, mobile, reps), reps * len(mobile), "threshold law")
    per_call("heap_set (re-key)", h_heap_set, (st, mobile, reps), reps * len(mobile),
             "indexed heap: sift after a small key change")
    try:
        stc = copy_state(st)
        h_pick(stc, 1)
        n = reps * 10
        res["pick (settled)"] = {"us": min(h_pick(stc, n)[0] for _ in range(REPEAT)) / n / tpu,
                                 "calls_timed": n,
                                 "note": "valid top: link checks of centre + 6 neighbours"}
    except Exception as err:
        res["pick (settled)"] = {"error": f"{type(err).__name__}: {err}"}
    try:
        if not MOVE_API:
            raise RuntimeError("internal signatures of _target_spline/_rasterize_sweep not "
                               "known to this script (section 3 times these statements)")
        mreps = max(reps // 10, 2)
        stc = copy_state(st)
        h_move_parts(stc, centres[:2], 1)
        best = None
        for _ in range(REPEAT):
            ticks, mean_cells, mean_new = h_move_parts(stc, centres, mreps)
            best = ticks if best is None else np.minimum(best, ticks)
        calls = mreps * len(centres)
        for k, (name, note) in enumerate([
            ("segment + old path", "ids of the 11 nodes, 9 old positions"),
            ("_target_spline", "5-knot target spline"),
            ("_place_nodes", "arc-length table, equidistant new nodes"),
            ("_rasterize_sweep", f"area swept by the move, {mean_cells:.1f} cells"),
        ]):
            res[name] = {"us": best[k] / calls / tpu, "calls_timed": calls, "note": note}
        out["mean_new_nodes"] = mean_new
        out["mean_swept_cells"] = mean_cells
    except Exception as err:
        res["move parts"] = {"error": f"{type(err).__name__}: {err}"[:300]}
    try:
        m = 2 * int(st[12][S.I_HALF]) + 1
        order = {int(n): k for k, n in enumerate(ids)}
        wins, used = [], set()
        for c in centres:  # disjoint windows of m consecutive chain nodes
            k = order[int(c)]
            win = [int(ids[(k + r) % len(ids)]) for r in range(-(m // 2), m // 2 + 1)]
            if used.isdisjoint(win):
                wins.append(win)
                used.update(win)
        segs = np.array(wins, dtype=np.int64)
        dg = st[11][S.P_GRID]
        moved_cells = st[5][S.A_MOVED] / (dg * dg) / max(sim.steps, 1)  # cell units per step
        masses = np.full(m, moved_cells / m)
        h_deposit(copy_state(st), segs[:1], masses)
        best = min(h_deposit(copy_state(st), segs, masses) for _ in range(5))
        res["deposit"] = {"us": best / len(segs) / tpu, "calls_timed": len(segs),
                          "note": f"{m} new nodes without links, {moved_cells:.2f} cells "
                                  "of beads (incl. their link searches)"}
    except Exception as err:
        res["deposit"] = {"error": f"{type(err).__name__}: {err}"}
    try:
        n = 500 if quick else 3000
        h_steps(copy_state(st), 1)
        best = None
        for _ in range(REPEAT):
            ticks, done = h_steps(copy_state(st), n)
            best = ticks / done if best is None else min(best, ticks / done)
        res["step (full)"] = {"us": best / tpu, "calls_timed": n,
                              "note": f"stepper.step, {n} consecutive steps from this state"}
    except Exception as err:
        res["step (full)"] = {"error": f"{type(err).__name__}: {err}"}
    out["kernels"] = res
    return out


# --------------------------------------------------------------------------
# 2. calls and allocations per step (kernels as plain Python behind counters)

PYTHON_MODULES = ("frictional_fingers.stepper", "frictional_fingers.field",
                  "frictional_fingers.spline")
ALLOCATORS = ("empty", "zeros", "ones", "full", "empty_like", "zeros_like", "copy", "array")


class _CountingNumpy:
    """Stands in for ``np`` in the kernels' modules: counts array allocations."""

    def __init__(self, allocs: Counter):
        self._allocs = allocs

    def __getattr__(self, name):
        attr = getattr(np, name)
        if name not in ALLOCATORS:
            return attr
        allocs = self._allocs

        def alloc(*a, **k):
            allocs[f"{sys._getframe(1).f_code.co_name}: np.{name}"] += 1
            return attr(*a, **k)

        return alloc


def _scan_counter(pyf, scans: list):
    """Wrap find_link's Python version: record the stencil entries it examines
    (the loop stops at the first entry whose lower bound exceeds the result)."""
    sig = inspect.signature(pyf)

    def counted(*a):
        cell, dist = pyf(*a)
        try:
            b = sig.bind(*a).arguments
            dg, px, py = b["dg"], b["px"], b["py"]
            slack = np.hypot(px - (np.floor(px / dg) + 0.5) * dg,
                             py - (np.floor(py / dg) + 0.5) * dg)
            lower = np.asarray(b["offdist"]) * dg - slack
            stop = min(dist, b["lmax"])
            scans.append((int(np.searchsorted(lower, stop, side="right")), len(lower),
                          float(dist) if cell >= 0 else np.nan))
        except (KeyError, TypeError):
            pass
        return cell, dist

    return counted


def _relink_counter(pyf, relinks: Counter):
    """Wrap search_link's Python version: per caller, calls and how many found
    the link the node already had (a search whose result was known)."""

    def counted(st, node):
        caller = sys._getframe(2).f_code.co_name
        old = int(st[1][node, LINK])
        found = pyf(st, node)
        relinks[(caller, "calls")] += 1
        relinks[(caller, "same")] += int(found and old >= 0 and int(st[1][node, LINK]) == old)
        return found

    return counted


def count_calls(sim, steps: int) -> dict:
    """Replay ``steps`` steps as Python with every kernel call counted."""
    calls: Counter = Counter()
    allocs: Counter = Counter()
    scans: list = []
    relinks: Counter = Counter()
    mods = [sys.modules[m] for m in PYTHON_MODULES]
    saved = []
    wrappers = {}

    def wrapper(disp):
        if id(disp) in wrappers:
            return wrappers[id(disp)]
        pyf = disp.py_func
        short = pyf.__module__.rsplit(".", 1)[-1] + "." + pyf.__name__
        target = pyf if pyf.__module__ in PYTHON_MODULES else disp
        if short == "field.find_link":
            target = _scan_counter(pyf, scans)
        elif short == "stepper.search_link":
            target = _relink_counter(pyf, relinks)

        def counted(*a):
            calls[short] += 1
            return target(*a)

        wrappers[id(disp)] = counted
        return counted

    for mod in mods:
        for name, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher):
                saved.append((mod, name, obj))
                setattr(mod, name, wrapper(obj))
        saved.append((mod, "np", mod.np))
        mod.np = _CountingNumpy(allocs)
    st = copy_state(sim._st)
    done = 0
    t0 = time.perf_counter()
    try:
        step = stepper.step  # the counting wrapper of the Python step
        for _ in range(steps):
            if step(st) != S.RUNNING:
                break
            done += 1
    finally:
        for mod, name, obj in reversed(saved):
            setattr(mod, name, obj)
    wall = time.perf_counter() - t0
    ref = copy_state(sim._st)  # the same steps compiled must give the same state
    for _ in range(done):
        stepper.step(ref)
    per_step = {k: v / done for k, v in sorted(calls.items(), key=lambda kv: -kv[1])}
    alloc_step = {k: v / done for k, v in sorted(allocs.items(), key=lambda kv: -kv[1])}
    out = {"steps": done, "python_wall_s": wall, "matches_compiled": same_state(st, ref),
           "calls_per_step": per_step, "allocations_per_step": alloc_step,
           "allocations_per_step_total": sum(alloc_step.values())}
    out["search_link_by_caller"] = {
        c: {"per_step": relinks[(c, "calls")] / done,
            "same_link_fraction": relinks[(c, "same")] / relinks[(c, "calls")]}
        for c in sorted({c for c, _ in relinks}, key=lambda c: -relinks[(c, "calls")])}
    if scans:
        arr = np.array(scans, dtype=float)
        out["find_link_scan"] = {
            "calls": len(scans), "mean_entries_scanned": float(arr[:, 0].mean()),
            "mean_stencil_entries": float(arr[:, 1].mean()),
            "mean_link_distance_mm": float(np.nanmean(arr[:, 2])),
            "lmax_mm": float(sim._st[11][S.P_LMAX])}
    return out


# --------------------------------------------------------------------------
# 2b. real numba heap allocations (NUMBA_NRT_STATS=1, in a subprocess)


@njit
def a_update_geometry(st, nodes):
    for k in range(nodes.shape[0]):
        S.update_geometry(st, nodes[k])


@njit
def a_search_link(st, nodes):
    for k in range(nodes.shape[0]):
        S.search_link(st, nodes[k])


@njit
def a_pick(st, n):
    for _ in range(n):
        S.pick(st)


@njit
def a_steps(st, n):
    for _ in range(n):
        S.step(st)


def _child_nrt(steps: int) -> dict:
    from numba.core.runtime import rtsys

    sim = prepare(steps)
    ids, mobile = chain_nodes(sim)
    centres = segment_centres(sim)
    out = {}

    def measure(name, fn, st, arg, calls):
        try:
            fn(copy_state(st), arg[:1] if isinstance(arg, np.ndarray) else 1)  # compile
            a = rtsys.get_allocation_stats().alloc
            fn(st, arg)
            b = rtsys.get_allocation_stats().alloc
            out[name] = (b - a) / calls
        except Exception as err:  # report and go on
            out[name] = f"{type(err).__name__}: {err}"

    measure("update_geometry", a_update_geometry, copy_state(sim._st), ids, len(ids))
    measure("search_link", a_search_link, copy_state(sim._st), mobile, len(mobile))
    stc = copy_state(sim._st)
    a_pick(stc, 1)
    measure("pick (settled)", a_pick, stc, 100, 100)
    try:
        stc = copy_state(sim._st)
        h_move_parts(stc, centres[:1], 1)
        a = rtsys.get_allocation_stats().alloc
        h_move_parts(stc, centres, 1)
        b = rtsys.get_allocation_stats().alloc
        own = 10  # the harness's own buffers
        out["_target_spline+_place_nodes+_rasterize_sweep"] = (b - a - own) / len(centres)
    except Exception as err:
        out["_target_spline+_place_nodes+_rasterize_sweep"] = str(err)
    measure("step", a_steps, copy_state(sim._st), 1000, 1000)
    return out


def nrt_allocations(steps: int) -> dict:
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    proc = subprocess.run([sys.executable, __file__, "--child-nrt", "--steps", str(steps),
                           "--spacing", str(SPACING_MM),
                           *[a for name in PRESETS for a in ("--preset", name)]],
                          env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------
# 3. statements of a real step: stepper.step rewritten with time stamps


def build_timed_step():
    """stepper.step with ticks[k] += the time of its k-th top-level statement.

    Returns (compiled function, statement labels).
    """
    module = ast.parse(STEPPER_SOURCE)
    fn = next(f for f in module.body if isinstance(f, ast.FunctionDef) and f.name == "step")
    src = textwrap.dedent(ast.get_source_segment(STEPPER_SOURCE, fn, padded=True))
    tree = ast.parse(src)
    fn = tree.body[0]
    fn.decorator_list = []
    fn.name = "_ff_timed_step"
    fn.args.args.append(ast.arg(arg="_ff_ticks"))
    labels, body = [], []
    for stmt in fn.body:
        if (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
                and isinstance(stmt.value.value, str)):
            continue  # docstring
        seg = ast.get_source_segment(src, stmt) or ast.unparse(stmt)
        label = " ".join(seg.split())
        labels.append(label[:60] + ("..." if len(label) > 60 else ""))
        k = len(labels) - 1
        body += ast.parse("_ff_t0 = _ff_rdtsc()").body
        body.append(stmt)
        body += ast.parse(f"_ff_ticks[{k}] += _ff_rdtsc() - _ff_t0").body
    fn.body = body
    tree.body = [fn]
    ast.fix_missing_locations(tree)
    ns = dict(vars(stepper))
    ns.update(_ff_rdtsc=rdtsc)
    exec(compile(tree, "<timed stepper.step>", "exec"), ns)
    return njit(ns["_ff_timed_step"]), labels


def _make_runner(timed):
    @njit
    def run(st, n, ticks):
        done = 0
        t0 = rdtsc()
        for _ in range(n):
            if timed(st, ticks) != S.RUNNING:
                break
            done += 1
        return rdtsc() - t0, done

    return run


def statements(sim, tpu: float, pair_ticks: float, quick: bool, in_place: bool = False,
               n: int | None = None) -> dict:
    """Per-statement times of ``n`` steps; on copies of the state and checked
    against stepper.step, or (``in_place``, for huge grids) on the state itself
    and unchecked."""
    timed, labels = build_timed_step()
    run = _make_runner(timed)
    n = n or (500 if quick else 3000)
    if in_place:
        ticks = np.zeros(len(labels), np.int64)
        run(sim._st, 1, ticks)  # compile
        ticks[:] = 0
        total, done = run(sim._st, n, ticks)
        per = np.maximum(ticks / done - pair_ticks, 0.0) / tpu
        return {"steps": done, "matches_stepper_step": None,
                "us_per_step": total / done / tpu,
                "statements_us": [[lab, float(us)] for lab, us in zip(labels, per, strict=True)]}
    run(copy_state(sim._st), 1, np.zeros(len(labels), np.int64))  # compile
    best = None
    for _ in range(REPEAT):
        ticks = np.zeros(len(labels), np.int64)
        st = copy_state(sim._st)
        total, done = run(st, n, ticks)
        if best is None or total < best[0]:
            best = (total, done, ticks, st)
    total, done, ticks, st = best
    ref = copy_state(sim._st)
    h_steps(ref, done)
    per = np.maximum(ticks / done - pair_ticks, 0.0) / tpu
    return {"steps": done, "matches_stepper_step": same_state(st, ref),
            "us_per_step": total / done / tpu,
            "statements_us": [[lab, float(us)] for lab, us in zip(labels, per, strict=True)]}


# --------------------------------------------------------------------------
# 4. what-if: the sweep rasterized with an accumulation buffer


@njit
def sweep_coverage(ox, oy, no, wx, wy, nw, dg, nx, ny, buf, cells, dareas):
    """What-if for _rasterize_sweep: the signed cell coverage of the loop new
    path -> old path reversed, with field._coverage_line (the accumulation
    buffer of rasterize_polygon) on a window around the segment. Same cells
    and areas as the triangle strip (both integrate the winding number)."""
    minx, maxx, miny, maxy = np.inf, -np.inf, np.inf, -np.inf
    for k in range(no):
        minx, maxx = min(minx, ox[k]), max(maxx, ox[k])
        miny, maxy = min(miny, oy[k]), max(maxy, oy[k])
    for k in range(nw):
        minx, maxx = min(minx, wx[k]), max(maxx, wx[k])
        miny, maxy = min(miny, wy[k]), max(maxy, wy[k])
    i0 = int(np.floor(minx / dg))
    j0 = int(np.floor(miny / dg))
    w = int(np.floor(maxx / dg)) - i0 + 1
    h = int(np.floor(maxy / dg)) - j0 + 1
    a = buf[:h, : w + 2]
    a[:, :] = 0.0
    m = nw + no
    for k in range(m):
        kk = k + 1 if k + 1 < m else 0
        if k < nw:
            xa, ya = wx[k], wy[k]
        else:
            xa, ya = ox[no - 1 - (k - nw)], oy[no - 1 - (k - nw)]
        if kk < nw:
            xb, yb = wx[kk], wy[kk]
        else:
            xb, yb = ox[no - 1 - (kk - nw)], oy[no - 1 - (kk - nw)]
        field._coverage_line(a, xa / dg - i0, ya / dg - j0, xb / dg - i0, yb / dg - j0)
    count = 0
    for j in range(h):
        run = 0.0
        for i in range(w + 1):
            run += a[j, i]
            if run != 0.0:
                ci = i0 + i
                cj = j0 + j
                if 0 <= ci < nx and 0 <= cj < ny:
                    cells[count] = cj * nx + ci
                    dareas[count] = -run  # the loop runs clockwise for an advance
                    count += 1
    return count


@njit
def _sweep_paths(st, centres, OX, OY, WX, WY, NW):
    """Old and new paths of the segments centred on ``centres``."""
    seg, sx, sy, ox, oy, wx, wy, cells, dareas = _move_buffers(st)
    ticks = np.zeros(4, np.int64)
    no = 0
    for c in range(centres.shape[0]):
        n, count, no = _move(st, centres[c], seg, sx, sy, ox, oy, wx, wy, cells, dareas, ticks)
        OX[c, :no] = ox[:no]
        OY[c, :no] = oy[:no]
        WX[c, : n + 2] = wx[: n + 2]
        WY[c, : n + 2] = wy[: n + 2]
        NW[c] = n + 2
    return no


@njit
def h_sweep(st, OX, OY, WX, WY, NW, no, coverage, reps):
    dg = st[11][S.P_GRID]
    ny, nx = st[6].shape
    cells = np.empty(64 * (no + WX.shape[1]), np.int64)
    dareas = np.empty(cells.shape[0])
    buf = np.empty((WX.shape[1] + no, WX.shape[1] + no + 2))
    tot = 0
    t0 = rdtsc()
    for _ in range(reps):
        for c in range(OX.shape[0]):
            if coverage:
                count = sweep_coverage(OX[c], OY[c], no, WX[c], WY[c], NW[c], dg, nx, ny, buf,
                                       cells, dareas)
            else:
                count = _rasterize(st, OX[c], OY[c], no, WX[c], WY[c], NW[c], cells, dareas)
            tot += count
    return rdtsc() - t0, tot


@njit
def sweep_difference(st, OX, OY, WX, WY, NW, no):
    """Largest difference of a cell's area fraction between the two rasterizers."""
    dg = st[11][S.P_GRID]
    ny, nx = st[6].shape
    size = 64 * (no + WX.shape[1])
    c1 = np.empty(size, np.int64)
    a1 = np.empty(size)
    c2 = np.empty(size, np.int64)
    a2 = np.empty(size)
    buf = np.empty((WX.shape[1] + no, WX.shape[1] + no + 2))
    worst = 0.0
    for c in range(OX.shape[0]):
        n1 = _rasterize(st, OX[c], OY[c], no, WX[c], WY[c], NW[c], c1, a1)
        n2 = sweep_coverage(OX[c], OY[c], no, WX[c], WY[c], NW[c], dg, nx, ny, buf, c2, a2)
        for p in range(n1):
            v = 0.0
            for q in range(n2):
                if c2[q] == c1[p]:
                    v = a2[q]
            worst = max(worst, abs(v - a1[p]))
        for q in range(n2):
            v = 0.0
            for p in range(n1):
                if c1[p] == c2[q]:
                    v = a1[p]
            worst = max(worst, abs(v - a2[q]))
    return worst


def what_if(sim, tpu: float, quick: bool) -> dict:
    st = sim._st
    out = {}
    # the package's rasterizer versus an accumulation buffer written here
    try:
        if not MOVE_API:
            raise RuntimeError("internal signature of _rasterize_sweep not known to this script")
        stc = copy_state(st)
        centres = segment_centres(sim)
        k = len(centres)
        no_ = 2 * int(st[12][S.I_HALF]) + 3
        width = int(st[12][S.I_MAX_NEW]) + 2
        OX, OY = np.zeros((k, no_)), np.zeros((k, no_))
        WX, WY, NW = np.zeros((k, width)), np.zeros((k, width)), np.zeros(k, np.int64)
        no = _sweep_paths(stc, centres, OX, OY, WX, WY, NW)
        sreps = 5 if quick else 50
        for cov in (False, True):
            h_sweep(stc, OX[:1], OY[:1], WX[:1], WY[:1], NW[:1], no, cov, 1)
        t_tri = t_cov = np.inf
        for _ in range(5):  # interleaved, so that a load change hits both alike
            t_tri = min(t_tri, h_sweep(stc, OX, OY, WX, WY, NW, no, False, sreps)[0])
            t_cov = min(t_cov, h_sweep(stc, OX, OY, WX, WY, NW, no, True, sreps)[0])
        out["rasterize_sweep"] = {
            "triangles_us": t_tri / (sreps * k) / tpu, "coverage_us": t_cov / (sreps * k) / tpu,
            "max_area_difference": float(sweep_difference(stc, OX, OY, WX, WY, NW, no)),
            "sweeps": k}
    except Exception as err:
        out["rasterize_sweep"] = {"error": f"{type(err).__name__}: {err}"}
    return out


# --------------------------------------------------------------------------
# report


def _share_rows(iso: dict, counts: dict | None) -> list:
    """(label, calls per step, us per call): the isolated costs times the calls."""
    k = iso["kernels"]
    cps = (counts or {}).get("calls_per_step", {})
    n_new = iso.get("mean_new_nodes", 7.0)
    rows = [
        ("pick (settled path)", "pick (settled)", cps.get("stepper.pick", 1.0)),
        ("update_geometry", "update_geometry", cps.get("stepper.update_geometry", n_new + 8)),
        ("search_link", "search_link", cps.get("stepper.search_link", 2 * n_new + 8)),
        ("link_is_current", "link_is_current", cps.get("stepper.link_is_current", 0.0)),
        ("node_key", "node_key", cps.get("stepper.node_key", n_new + 8)),
        ("heap_set", "heap_set (re-key)", cps.get("chain.heap_set", n_new + 8)),
        ("segment + old path", "segment + old path", 1.0),
        ("_target_spline", "_target_spline", 1.0),
        ("_place_nodes", "_place_nodes", 1.0),
        ("_rasterize_sweep", "_rasterize_sweep", 1.0),
    ]
    return [(label, calls, k[key]["us"]) for label, key, calls in rows if "us" in k.get(key, {})]


def report(res: dict) -> str:
    L = []
    iso = res.get("isolation", {})
    counts = res.get("counts") or {}
    step_us = iso.get("kernels", {}).get("step (full)", {}).get("us")
    L.append(f"state: default config after {res['state_steps']} steps, {iso.get('nodes')} nodes "
             f"({iso.get('mobile')} mobile); source {res['source_hash']}; "
             f"TSC {res['tsc_per_us']:.0f} ticks/us")
    if "kernels" in iso:
        L.append("")
        L.append("== 1. kernels in isolation (us per call; loop overhead "
                 f"{1e3 * iso['loop_overhead_us']:.1f} ns subtracted) ==")
        for name, r in iso["kernels"].items():
            if "error" in r:
                L.append(f"  {name:<20} ERROR {r['error']}")
            else:
                L.append(f"  {name:<20} {r['us']:>8.3f} us   {r['note']}")
    elif "error" in iso:
        L.append(f"\n== 1. kernels in isolation: ERROR {iso['error']}")
    if "calls_per_step" in counts:
        L.append("")
        L.append(f"== 2. calls per step ({counts['steps']} steps replayed as Python; "
                 f"same state as compiled: {counts['matches_compiled']}) ==")
        for name, v in counts["calls_per_step"].items():
            if v >= 0.05:
                L.append(f"  {name:<28} {v:>8.2f}")
        fl = counts.get("find_link_scan")
        if fl:
            L.append(f"  find_link examines {fl['mean_entries_scanned']:.0f} stencil entries per "
                     f"call (of {fl['mean_stencil_entries']:.0f} passed); mean link distance "
                     f"{fl['mean_link_distance_mm']:.2f} mm, L_max {fl['lmax_mm']:.2f} mm")
        for caller, r in counts.get("search_link_by_caller", {}).items():
            L.append(f"  search_link from {caller:<16} {r['per_step']:>6.2f} per step, "
                     f"{100 * r['same_link_fraction']:>3.0f}% of them find the link it had")
        L.append(f"  np allocations per step: {counts['allocations_per_step_total']:.1f} "
                 "(in the Python replay, by calling function)")
        for name, v in counts["allocations_per_step"].items():
            L.append(f"    {name:<40} {v:>7.2f}")
    elif "error" in counts:
        L.append(f"\n== 2. calls per step: ERROR {counts['error']}")
    nrt = res.get("nrt")
    if nrt:
        L.append("")
        if "error" in nrt:
            L.append(f"== 2b. numba heap allocations: ERROR {nrt['error']}")
        else:
            L.append("== 2b. numba heap allocations (NUMBA_NRT_STATS=1), per call ==")
            for name, v in nrt.items():
                L.append(f"  {name:<46} {v if isinstance(v, str) else f'{v:7.1f}'}")
    if step_us and "kernels" in iso:
        L.append("")
        L.append(f"== estimated share of a step ({step_us:.2f} us; calls per step x isolated "
                 "cost) ==")
        L.append(f"  {'kernel':<22} {'calls':>7} {'us/call':>8} {'us/step':>8} {'share':>7}")
        tot = 0.0
        for label, calls, us in _share_rows(iso, counts):
            tot += calls * us
            L.append(f"  {label:<22} {calls:>7.2f} {us:>8.3f} {calls * us:>8.2f} "
                     f"{100 * calls * us / step_us:>6.1f}%")
        L.append(f"  {'(sum)':<22} {'':>7} {'':>8} {tot:>8.2f} {100 * tot / step_us:>6.1f}%"
                 "   (search_link counts deposit's, pick's and evaluate_node's searches)")
    ph = res.get("statements")
    if ph:
        L.append("")
        if "error" in ph:
            L.append(f"== 3. statements of a step: ERROR {ph['error']}")
        else:
            L.append(f"== 3. top-level statements of stepper.step ({ph['steps']} steps, "
                     f"{ph['us_per_step']:.2f} us/step; identical to stepper.step: "
                     f"{ph['matches_stepper_step']}) ==")
            rest = 0.0
            for label, us in ph["statements_us"]:
                if us >= 0.1:
                    L.append(f"  {label:<64} {us:>6.2f} us {100 * us / ph['us_per_step']:>5.1f}%")
                else:
                    rest += us
            L.append(f"  {'(the other statements)':<64} {rest:>6.2f} us "
                     f"{100 * rest / ph['us_per_step']:>5.1f}%")
    wi = res.get("what_if")
    if wi:
        L.append("")
        L.append("== 4. what-if / cross-check (measured here, not in the package) ==")
        r = wi.get("rasterize_sweep", {})
        if "error" in r:
            L.append(f"  _rasterize_sweep with an accumulation buffer: ERROR {r['error']}")
        elif r:
            L.append(f"  swept loop via field._coverage_line (here): {r['coverage_us']:.2f} us "
                     f"vs the package's _rasterize_sweep {r['triangles_us']:.2f} us "
                     f"({r['triangles_us'] / r['coverage_us']:.1f}x; max cell-area "
                     f"difference {r['max_area_difference']:.1e} over {r['sweeps']} sweeps)")
    return "\n".join(L)


def chain_profile(nodes: int, steps: int, out_json: str | None) -> int:
    """Statement times on a long chain (huge grid): where does extra cost go?"""
    sys.path.insert(0, str(Path(__file__).parent))
    from run_benchmarks import chain_config

    tpu, pair = tsc_per_us()
    Simulation(Config.build(**{"limits.max_steps": 200})).run()
    t0 = time.perf_counter()
    sim = Simulation(chain_config(nodes, 0.05))
    init = time.perf_counter() - t0
    sim.step(steps)
    res = {"nodes": sim.n_nodes, "cells": int(sim.concentration.size), "init_s": init,
           "state_steps": sim.steps, "source_hash": source_hash()}
    res["statements"] = statements(sim, tpu, pair, False, in_place=True, n=20000)
    ph = res["statements"]
    print(f"chain of {res['nodes']} nodes, {res['cells']:,d} cells, after {sim.steps - 20000} "
          f"steps: {ph['us_per_step']:.2f} us/step over {ph['steps']} steps")
    for label, us in ph["statements_us"]:
        if us >= 0.1:
            print(f"  {label:<64} {us:>6.2f} us {100 * us / ph['us_per_step']:>5.1f}%")
    if out_json:
        Path(out_json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (~20 s)")
    ap.add_argument("--steps", type=int, default=10000, help="steps before profiling")
    ap.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    ap.add_argument("--chain", type=int, metavar="N",
                    help="instead: per-statement times on a chain of ~N nodes (the "
                    "run_benchmarks.py chain-length set-up), in place, after --steps steps")
    ap.add_argument("--spacing", type=float, default=0.4, metavar="MM",
                    help="node spacing delta of the profiled run (grid and move scale with it)")
    ap.add_argument("--preset", action="append", default=[], metavar="NAME",
                    help="a config preset of the profiled run, e.g. fine (repeatable; "
                    "give --spacing too, which overrides the preset's)")
    ap.add_argument("--child-nrt", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    global SPACING_MM
    SPACING_MM = args.spacing
    PRESETS[:] = args.preset
    if args.child_nrt:
        print(json.dumps(_child_nrt(args.steps)))
        return 0
    if args.chain:
        return chain_profile(args.chain, args.steps, args.json)

    global REPEAT
    REPEAT = 3 if args.quick else 5
    t_start = time.perf_counter()
    tpu, pair = tsc_per_us()
    sim = prepare(args.steps)
    res: dict = {"state_steps": sim.steps, "source_hash": source_hash(), "tsc_per_us": tpu,
                 "rdtsc_pair_ticks": pair}

    def section(key, fn, *a):
        print(f"{key} ...", flush=True)
        try:
            res[key] = fn(*a)
        except Exception as err:  # report and go on
            traceback.print_exc()
            res[key] = {"error": f"{type(err).__name__}: {err}"}

    section("isolation", isolation, sim, tpu, args.quick)
    section("counts", count_calls, sim, 100 if args.quick else 400)
    section("nrt", nrt_allocations, args.steps)
    section("statements", statements, sim, tpu, pair, args.quick)
    section("what_if", what_if, sim, tpu, args.quick)
    res["total_s"] = time.perf_counter() - t_start
    print()
    print(report(res))
    print(f"\n(total {res['total_s']:.0f} s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
            fh.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
