"""Issue 23: does Lambda converge when the node spacing halves, with the physical
lengths of the scheme held fixed in mm? (docs/notes/convergence-study.md)

    nice -n 15 python docs/scripts/convergence_study.py [--part conv,fig11,line]
        [--sets cells,start,start-m7,start-lnoise] [--spacings 0.4,0.2,0.1]
        [--phi 0.1,0.3,0.5] [--seeds 3] [--size 100] [--out runs/convergence-study]
        [--dry-run]

Every run goes through ``fingers sweep`` (one worker), into one sweep directory
per candidate set and node spacing under --out; a second call reuses the
finished runs (the sweep skips them), so the tables can be printed again at
no cost. The bead-noise field is the same at every spacing
(``noise.correlation_mm = 13.3333``, 50 cells of the paper's 0.267 mm grid:
the coarse lattice and its draws do not change). The convergence runs end
when their front first reaches a wall (``domain.edge_stop = front``), where
Lambda = A_air / C is taken in a default run too.

Parts:
  conv   Lambda (mean ± standard error over the seeds) and finger tips at each
         spacing, and the change of the mean at each halving, for each set;
  fig11  the recommended set at delta = 0.4 mm: ``fingers reproduce`` (phi
         0.1 ... 0.5, closed runs as the defaults: Fig. 11 and Fig. 9's pockets)
         and phi = 0.05 ... 0.6 to the first wall for the slope over the
         wider range;
  line   line drainage at phi = 0.5 in the experiment's cell, recommended set;
  spikes the spikes of the convergence runs' fronts at each spacing (and of
         the spike-free deposit wedge_front at 0.4 mm), from their run files.

The candidate sets (each also holds the bead noise fixed in mm):
  cells         every other length in nodes or grid cells: the 0.4 defaults;
  start         the stretched front's receivers from 1.6 mm of chain (the
                paper's 4 delta) at every spacing: numerics.stretch_start_mm;
  start-m7      start, and the mobile window as wide in mm as the 7-node
                segment allows: 5 nodes (1.6 mm) at 0.4 mm, all 7 below;
  start-lnoise  start, and the L noise held at +-0.267 mm (the paper's
                delta_grid) instead of +-delta_grid: numerics.thickness_noise;
  start-bend    start, and the move shrunk as delta^2 (0.04 mm at 0.4 mm) so
                that its bend of the threshold, A delta_move / (8 delta^2), stays
                0.11 mm: the recommended set (not in the default --sets:
                --sets start-bend). At 0.4 mm it is ``start`` itself, so the
                fig11 and line parts run ``start`` (--recommended).
  start-wf      start, and the deposit wedge_front (a moved node's beads go into
                its wedge only as deep as its front, the spike-free deposit):
                numerics.deposit; a candidate for the 0.5 default deposit
                (--sets start-wf, --recommended start-wf).
  start-wfd     start-wf, and the wedge's depth beyond the front held in mm:
                numerics.wedge_front_depth_mm = 2/3 of 0.4 mm (the paper's grid
                cell, wedge_front's own margin at 0.4 mm, so start-wf's runs
                there) at every spacing, where start-wf's margin is one grid
                cell (2/3 delta);
  start-wfd0.8  the same with a margin of 0.8 mm (3 paper grid cells);
  start-wfd0    the same with no margin (0 mm): the wedge fills out to L itself,
                the limit of start-wf's one grid cell as delta shrinks.

Each sweep rewrites the results.csv of its directory with its own runs:
to print a table again, rerun the command that made it.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from frictional_fingers import __version__, theory
from frictional_fingers.analysis import FIG11_FIT_PHI, slope_through_origin
from frictional_fingers.sweep import read_results

PAPER_DELTA = 0.4  # mm, the paper's node spacing
NOISE_MM = "13.3333"  # 50 cells of the paper's grid (2/3 of 0.4 mm)
START_MM = 1.6  # 4 delta of the paper: the end of the moved stretch at delta = 0.4 mm
WEDGE_FRONT = "wedge_front"  # the spike-free deposit (numerics.deposit)
# the paper's grid cell, mm, as Numerics.grid_mm computes it at delta = 0.4 mm (bit for bit)
PAPER_GRID = 2.0 / 3.0 * PAPER_DELTA
# wedge_front's margin beyond the front, held in mm (numerics.wedge_front_depth_mm)
WEDGE_FRONT_DEPTHS = {"start-wfd": PAPER_GRID, "start-wfd0.8": 0.8, "start-wfd0": 0.0}

SETS = {
    "cells": "lengths in nodes/cells (the 0.4 defaults), bead noise fixed in mm",
    "start": "stretch_start_mm = 1.6",
    "start-m7": "stretch_start_mm = 1.6, mobile window 1.6 mm at 0.4 and all 7 nodes below",
    "start-lnoise": "stretch_start_mm = 1.6, L noise +-0.267 mm at every delta",
    # a probe, not a candidate: the move's bend of the threshold, about
    # A delta_move / (8 delta^2), held at its 0.4 mm value (delta_move ~ delta^2)
    "start-bend": "stretch_start_mm = 1.6, move_mm = 0.04 (delta / 0.4)^2",
    # start with the spike-free deposit, for the 0.5 default deposit
    "start-wf": "stretch_start_mm = 1.6, deposit = wedge_front",
    # start-wf with the wedge's margin beyond the front fixed in mm instead of a grid cell
    "start-wfd": "stretch_start_mm = 1.6, deposit = wedge_front, wedge_front_depth_mm = 0.2667",
    "start-wfd0.8": "stretch_start_mm = 1.6, deposit = wedge_front, wedge_front_depth_mm = 0.8",
    "start-wfd0": "stretch_start_mm = 1.6, deposit = wedge_front, wedge_front_depth_mm = 0",
}
CANDIDATES = ("cells", "start", "start-m7", "start-lnoise")
RECOMMENDED = "start"  # at delta = 0.4 mm the same runs as start-bend


def settings(name: str, delta: float) -> list[str]:
    """The --set options of candidate set ``name`` at node spacing ``delta`` (mm)."""
    out = [f"numerics.node_spacing_mm={delta:g}", f"noise.correlation_mm={NOISE_MM}"]
    if name == "cells":
        return out
    out.append(f"numerics.stretch_start_mm={START_MM:g}")
    if name == "start-m7":
        out.append(f"numerics.mobile_nodes={5 if delta >= PAPER_DELTA else 7}")
    elif name == "start-lnoise":
        # in grid spacings: delta_grid(0.4) / delta_grid(delta)
        out.append(f"numerics.thickness_noise={PAPER_DELTA / delta:g}")
    elif name == "start-bend":
        out.append(f"numerics.move_mm={0.1 * PAPER_DELTA * (delta / PAPER_DELTA) ** 2:g}")
    elif name == "start-wf":
        out.append(f"numerics.deposit={WEDGE_FRONT}")
    elif name in WEDGE_FRONT_DEPTHS:
        out.append(f"numerics.deposit={WEDGE_FRONT}")
        out.append(f"numerics.wedge_front_depth_mm={WEDGE_FRONT_DEPTHS[name]!r}")
    elif name != "start":
        raise SystemExit(f"unknown set {name!r} (one of {', '.join(SETS)})")
    return out


class Runner:
    def __init__(self, out: Path, dry: bool):
        self.out = out
        self.dry = dry
        exe = Path(sys.executable).parent / "fingers"
        self.fingers = str(exe) if exe.exists() else (shutil.which("fingers") or "fingers")
        self.commands: list[str] = []

    def fingers_cmd(self, args: list[str], directory: Path) -> None:
        shown = "fingers " + " ".join(
            a if " " not in a else repr(a) for a in [*args, "--out", str(directory)]
        )
        self.commands.append(shown)
        if self.dry:
            print("  (dry run)", shown)
            return
        t0 = time.perf_counter()
        proc = subprocess.run(
            [self.fingers, *args, "--out", str(directory)], capture_output=True, text=True
        )
        print(f"  {time.perf_counter() - t0:7.1f} s  {shown}", flush=True)
        if proc.returncode != 0:
            sys.stderr.write(proc.stdout + proc.stderr)
            raise SystemExit(f"convergence_study.py: `{shown}` failed ({proc.returncode})")

    def sweep(self, name: str, args: list[str]) -> list[dict]:
        d = self.out / name
        self.fingers_cmd(["sweep", *args, "--workers", "1", "-q"], d)
        return [] if self.dry else read_results(d)


def sets_args(opts: list[str]) -> list[str]:
    return [a for o in opts for a in ("--set", o)]


def stderr(values: np.ndarray) -> float:
    """Standard error of the mean (0 for a single value)."""
    n = len(values)
    return float(values.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0


def by_phi(rows: list[dict]) -> dict[float, dict]:
    """Per phi: Lambda mean and standard error, tips mean and standard error,
    the seeds' values and the stops, over the finished runs."""
    groups: dict[float, list[dict]] = {}
    for r in rows:
        if r.get("status") == "done":
            groups.setdefault(float(r["phi"]), []).append(r)
    out = {}
    for phi, rs in sorted(groups.items()):
        lam = np.array([float(r["lambda_mm"]) for r in rs])
        tips = np.array([float(r["finger_tips"]) for r in rs])
        n = len(rs)
        stops: dict[str, int] = {}
        for r in rs:
            stops[r["stop_reason"]] = stops.get(r["stop_reason"], 0) + 1
        out[phi] = {
            "n": n,
            "lam": float(lam.mean()),
            "lam_se": stderr(lam),
            "tips": float(tips.mean()),
            "tips_se": stderr(tips),
            "tips_all": tips,
            "most": float(np.mean([float(r["pockets_most"] or 0) for r in rs])),
            "stops": stops,
            "wall_s": float(np.sum([float(r["wall_s"]) for r in rs])),
            "theory": float(r["lambda_theory_mm"]),
        }
    return out


def change(a: dict, b: dict) -> str:
    """Relative change of the mean from a to b, with its standard error."""
    d = b["lam"] / a["lam"] - 1.0
    err = (b["lam"] / a["lam"]) * math.hypot(a["lam_se"] / a["lam"], b["lam_se"] / b["lam"])
    return f"{100 * d:+.1f} ± {100 * err:.1f} %"


def part_conv(run: Runner, args) -> None:
    spacings = [float(v) for v in args.spacings.split(",")]
    for name in args.sets.split(","):
        stats = {}
        for delta in spacings:
            if name == "cells" and delta < 0.2 and not args.cells_fine:
                continue  # the history's numbers (section 5); --cells-fine runs them
            opts = [*settings(name, delta), "domain.edge_stop=front"]
            rows = run.sweep(
                f"conv-{name}-size{args.size:g}-d{delta:g}",
                [
                    "--phi",
                    args.phi,
                    "--seeds",
                    str(args.seeds),
                    "--width",
                    f"{args.size:g}",
                    "--height",
                    f"{args.size:g}",
                    *sets_args(opts),
                ],
            )
            stats[delta] = by_phi(rows)
        if run.dry:
            continue
        ds = sorted(stats, reverse=True)
        print(f"\nset {name}: {SETS[name]} ({args.size:g} mm, {args.seeds} seeds, first wall)")
        head = " | ".join(f"Λ δ={d:g} (mm)" for d in ds)
        halv = " | ".join(f"{a:g}→{b:g}" for a, b in zip(ds, ds[1:]))
        tips = " | ".join(f"tips δ={d:g}" for d in ds)
        print(f"| φ | Λ theory | {head} | {halv} | {tips} | CPU s |")
        print("|---" * (3 + 2 * len(ds) + len(ds) - 1) + "|")
        for phi in sorted(stats[ds[0]]):
            cells = [stats[d].get(phi) for d in ds]
            if any(c is None for c in cells):
                continue
            lam = " | ".join(
                f"{c['lam']:.2f} ± {c['lam_se']:.2f} ({c['lam'] / c['theory']:.2f})" for c in cells
            )
            ch = " | ".join(change(a, b) for a, b in zip(cells, cells[1:]))
            tp = " | ".join(f"{c['tips']:.1f} ± {c['tips_se']:.1f}" for c in cells)
            cpu = " / ".join(f"{c['wall_s']:.0f}" for c in cells)
            print(f"| {phi:g} | {cells[0]['theory']:.2f} | {lam} | {ch} | {tp} | {cpu} |")
        for phi in sorted(stats[ds[0]]):
            per = "; ".join(
                f"δ={d:g}: tips {', '.join(f'{t:g}' for t in stats[d][phi]['tips_all'])}, "
                + ", ".join(f"{k} {v}" for k, v in stats[d][phi]["stops"].items())
                for d in ds
                if phi in stats[d]
            )
            print(f"  φ = {phi:g}: {per}")


def part_fig11(run: Runner, args) -> None:
    opts = settings(args.recommended, PAPER_DELTA)
    d = run.out / f"fig11-{args.recommended}-reproduce"
    run.fingers_cmd(
        ["reproduce", "--seeds", str(args.fig11_seeds), "--workers", "1", *sets_args(opts)], d
    )
    wide = run.sweep(
        f"fig11-{args.recommended}-wide",
        [
            "--phi",
            "0.05,0.1,0.2,0.3,0.4,0.5,0.6",
            "--seeds",
            str(args.fig11_seeds),
            *sets_args([*opts, "domain.edge_stop=front"]),
        ],
    )
    # the widest fingers (Lambda 16 mm at phi = 0.05) on a cell with room for more of them
    large = run.sweep(
        f"fig11-{args.recommended}-200mm",
        [
            "--phi",
            "0.05,0.1",
            "--seeds",
            str(args.fig11_seeds),
            "--width",
            "200",
            "--height",
            "200",
            *sets_args([*opts, "domain.edge_stop=front"]),
        ],
    )
    if run.dry:
        return
    mixed = [r for r in large if float(r["phi"]) == 0.05] + [
        r for r in wide if float(r["phi"]) != 0.05
    ]
    for label, rows in (
        ("fingers reproduce (closed runs)", read_results(d)),
        ("phi 0.05-0.6, to the first wall", wide),
        ("200 mm x 200 mm, to the first wall", large),
        ("phi 0.05 on 200 mm, 0.1-0.6 on 100 mm, to the first wall", mixed),
    ):
        st = by_phi(rows)
        phis = sorted(st)
        slope, err = slope_through_origin(
            [float(theory.chi(p)) for p in phis], [st[p]["lam"] for p in phis]
        )
        print(f"\nFig. 11, set {args.recommended}, δ = 0.4 mm: {label}")
        print("| φ | runs | Λ (mm) | theory | Λ / theory | tips | most pockets | stops |")
        print("|---|---|---|---|---|---|---|---|")
        for p in phis:
            s = st[p]
            stops = ", ".join(f"{k} {v}" for k, v in s["stops"].items())
            print(
                f"| {p:g} | {s['n']} | {s['lam']:.2f} ± {s['lam_se']:.2f} | {s['theory']:.2f} | "
                f"{s['lam'] / s['theory']:.2f} | {s['tips']:.1f} | {s['most']:.1f} | {stops} |"
            )
        print(
            f"slope through the origin {slope / 10:.4f} ± {err / 10:.4f} cm "
            f"({100 * (slope / 10 / 0.38 - 1):+.1f} % from 0.38 cm)"
        )
        # Fig. 11's fit range (fingers reproduce runs phi = 0.05 ... 0.6 since 0.5)
        lo, hi = FIG11_FIT_PHI
        fit = [p for p in phis if lo <= p <= hi]
        if 2 <= len(fit) < len(phis):
            slope, err = slope_through_origin(
                [float(theory.chi(p)) for p in fit], [st[p]["lam"] for p in fit]
            )
            print(
                f"over phi {lo:g}-{hi:g}: {slope / 10:.4f} ± {err / 10:.4f} cm "
                f"({100 * (slope / 10 / 0.38 - 1):+.1f} % from 0.38 cm)"
            )


def part_line(run: Runner, args) -> None:
    for name in ("cells", args.recommended):
        rows = run.sweep(
            f"line-experiment-{name}",
            [
                "--preset",
                "experiment",
                "--geometry",
                "line",
                "--phi",
                "0.5",
                "--seeds",
                "3",
                *sets_args(settings(name, PAPER_DELTA)),
            ],
        )
        if run.dry:
            continue
        for phi, s in by_phi(rows).items():
            stops = ", ".join(f"{k} {v}" for k, v in s["stops"].items())
            print(
                f"line drainage, experiment cell, φ = {phi:g}, set {name}: {s['n']} runs, "
                f"Λ {s['lam']:.2f} mm ({s['lam'] / s['theory']:.2f} of theory), stops: {stops}"
            )


def spike_share(run_dir: Path) -> tuple[float, float]:
    """The spikes of a run's fronts at its end: the share of compact cells (f = 1,
    not air) farther from the air than 2.5 times their median distance, and the
    99th percentile of that distance over the median (a front of one thickness
    gives about 0 and under 2; spikes and merged fronts make the tail)."""
    from scipy.ndimage import distance_transform_edt

    from frictional_fingers.storage import open_run

    data = open_run(run_dir)
    snap = data.snapshot(-1)
    air = snap.air_mask
    compact = (snap.concentration >= 1.0) & ~air
    depth = distance_transform_edt(~air)[compact]
    med = float(np.median(depth))
    return float(np.mean(depth > 2.5 * med)), float(np.percentile(depth, 99) / med)


def part_spikes(run: Runner, args) -> None:
    """The spike measure of the convergence runs of each set and delta, and of a
    sweep with the spike-free deposit (wedge_front) at 0.4 mm for comparison
    (the recommended set's keys, its deposit once: start-wf has it already)."""
    opts = settings(args.recommended, PAPER_DELTA)
    if f"numerics.deposit={WEDGE_FRONT}" not in opts:
        opts.append(f"numerics.deposit={WEDGE_FRONT}")
    run.sweep(
        "spikes-wedge_front-d0.4",
        [
            "--phi",
            args.phi,
            "--seeds",
            str(args.seeds),
            *sets_args([*opts, "domain.edge_stop=front"]),
        ],
    )
    if run.dry:
        return
    dirs = {"wedge_front, δ=0.4": run.out / "spikes-wedge_front-d0.4"}
    for name in args.sets.split(","):
        for delta in (float(v) for v in args.spacings.split(",")):
            d = run.out / f"conv-{name}-size{args.size:g}-d{delta:g}"
            if (d / "results.csv").exists():
                dirs[f"{name}, δ={delta:g}"] = d
    print(
        "\nspikes at the first wall: share of compact cells deeper than 2.5 x the median "
        "depth (± its standard error over the seeds) / 99th percentile over the median, "
        "mean over the seeds"
    )
    phis = [float(v) for v in args.phi.split(",")]
    print("| runs | " + " | ".join(f"φ = {p:g}" for p in phis) + " |")
    print("|---" * (1 + len(phis)) + "|")
    for label, d in dirs.items():
        rows = [r for r in read_results(d) if r.get("status") == "done"]
        cells = []
        for p in phis:
            got = [spike_share(d / r["run"]) for r in rows if float(r["phi"]) == p]
            if not got:
                cells.append("–")
                continue
            got_a = np.array(got)
            share, tail = np.mean(got_a, axis=0)
            se = stderr(got_a[:, 0])
            cells.append(f"{100 * share:.1f} ± {100 * se:.1f} % / {tail:.2f}")
        print(f"| {label} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", default="conv,fig11,line")
    ap.add_argument("--sets", default=",".join(CANDIDATES), help=f"of {', '.join(SETS)}")
    ap.add_argument("--recommended", default=RECOMMENDED, choices=list(SETS))
    ap.add_argument("--spacings", default="0.4,0.2,0.1")
    ap.add_argument("--phi", default="0.1,0.3,0.5")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--fig11-seeds", type=int, default=5)
    ap.add_argument("--size", type=float, default=100.0, help="square domain side, mm")
    ap.add_argument(
        "--cells-fine", action="store_true", help="run the 'cells' set at delta < 0.2 mm too"
    )
    ap.add_argument("--out", type=Path, default=Path("runs/convergence-study"))
    ap.add_argument("--dry-run", action="store_true", help="print the commands only")
    args = ap.parse_args()
    run = Runner(args.out, args.dry_run)
    print(f"frictional-fingers {__version__}; runs in {args.out}")
    parts = args.part.split(",")
    if "conv" in parts:
        part_conv(run, args)
    if "fig11" in parts:
        part_fig11(run, args)
    if "line" in parts:
        part_line(run, args)
    if "spikes" in parts:
        part_spikes(run, args)


if __name__ == "__main__":
    main()
