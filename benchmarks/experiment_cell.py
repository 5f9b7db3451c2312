"""End-to-end runs of the experiment's cell (200 x 300 mm) for each geometry,
with the cost per step early and late in the run.

    python benchmarks/experiment_cell.py OUT_DIR [--phi 0.2,0.43] [--geometry nozzle,line,radial]
        [--seeds 0,1,2] [--set domain.end_nodes=pinned ...]

Writes OUT_DIR/<geometry>-phi<phi>/ (summary.json, pattern.png; no run file) and
prints, per run, its pattern measures (Lambda, tips, pockets, air share, time at
the default flux) and steps/s over the first and the last fifth of its steps.
"""

import argparse
import json
import time
from pathlib import Path

from frictional_fingers import Config, Simulation
from frictional_fingers.config import parse_assignments
from frictional_fingers.plotting import save_pattern


def measure(config: Config, chunk: int = 5000):
    sim = Simulation(config)
    sim.step(10)  # compile / load the numba cache outside the timing
    marks = []
    while sim.proceed:
        t0 = time.perf_counter()
        s0 = sim.steps
        sim.step(chunk)
        marks.append((sim.steps - s0, time.perf_counter() - t0, sim.n_nodes))
    n = max(1, len(marks) // 5)

    def rate(part):
        steps = sum(m[0] for m in part)
        wall = sum(m[1] for m in part)
        return steps / wall if wall > 0 else float("nan")

    return sim, rate(marks[:n]), rate(marks[-n:]), marks[0][2], marks[-1][2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--phi", default="0.2,0.43")
    ap.add_argument("--geometry", default="nozzle,line")
    ap.add_argument("--width", type=float, default=200.0)
    ap.add_argument("--height", type=float, default=300.0)
    ap.add_argument("--seeds", default="0")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a config override, as for fingers run",
    )
    args = ap.parse_args()
    overrides = parse_assignments(args.set)
    rows = []
    runs = [
        (g, float(p), int(s))
        for g in args.geometry.split(",")
        for p in args.phi.split(",")
        for s in args.seeds.split(",")
    ]
    for geometry, phi, seed in runs:
        cfg = Config.build(
            phi=phi,
            seed=seed,
            name=f"{geometry}-phi{phi:g}-seed{seed}",
            **{
                "domain.geometry": geometry,
                "domain.width_mm": args.width,
                "domain.height_mm": args.height,
                **overrides,
            },
        )
        sim, early, late, n0, n1 = measure(cfg)
        s = sim.summary()
        out = args.out / cfg.run_name
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(s, indent=2))
        save_pattern(
            out / "pattern.png",
            sim,
            title=(
                f"{geometry}, phi = {phi:g}: {s['steps']} steps, Lambda {s['lambda_mm']:.2f} mm "
                f"(theory {s['lambda_theory_mm']:.2f})"
            ),
        )
        row = {
            "geometry": geometry,
            "phi": phi,
            "seed": seed,
            "steps": s["steps"],
            "stop": s["stop_reason"],
            "lambda_mm": round(s["lambda_mm"], 3),
            "lambda_theory_mm": round(s["lambda_theory_mm"], 3),
            "finger_tips": s["finger_tips"],
            "pockets": s["pockets"],
            "air_share": round(s["air_area_mm2"] / (args.width * args.height), 3),
            "time_h": round(s["time_s"] / 3600, 2),
            "mass_drift": s["mass_relative_drift"],
            "wall_s": round(s["wall_s"], 1),
            "nodes_early": n0,
            "nodes_late": n1,
            "steps_per_s_early": round(early),
            "steps_per_s_late": round(late),
            "late_over_early": round(late / early, 3),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    (args.out / "experiment_cell.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
