"""The paper's figures from runs: gather the data, run what is missing, fit, save.

:func:`fig11` draws Lambda against chi(phi) from a sweep, with the theory
line and the fitted slope; :func:`fig9` draws rows phi = 0.1, 0.3, 0.5 of
patterns in time, from a sweep or from runs it makes. The drawing itself is
:mod:`.plotting`'s; the command line (``fingers figure``) only parses and
prints.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .config import Config
from .storage import open_run

FIG9_PHI = (0.1, 0.3, 0.5)


class FigureError(ValueError):
    """A figure cannot be made from the runs given; the message says why."""


def sweep_rows(sweep_dir: Path, options: str = "") -> list[dict]:
    """The rows of a sweep's results.csv; FigureError, saying how to make
    them, if there is none (``options``: the sweep's own options)."""
    from .sweep import read_results

    try:
        return read_results(sweep_dir)
    except FileNotFoundError:
        command = f"fingers sweep --out {sweep_dir}" + (f" {options}" if options else "")
        raise FigureError(f"{sweep_dir}: no results.csv (run `{command}`)") from None


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig11(sweep_dir: Path, out: Path) -> dict[str, Any]:
    """Fig. 11 of a sweep's finished runs into ``out`` (and its numbers into
    ``out`` with suffix .json): the slope fitted over phi = 0.1-0.5 and its
    standard error (cm), the phi range fitted, the slope over every phi and
    the theory's slope 2 sqrt(A) (cm); see ``plotting.figure_fig11``."""
    from .analysis import lambda_by_phi, sweep_a_mm2
    from .plotting import figure_fig11

    rows = sweep_rows(sweep_dir)
    points = lambda_by_phi(rows)
    if len(points) < 2:
        raise FigureError(f"{sweep_dir}: need finished runs at two or more phi values")
    try:
        a_mm2 = sweep_a_mm2(rows) or Config.build().model.a_mm2
    except ValueError as err:
        raise FigureError(f"{sweep_dir}: {err}") from None
    plt = _pyplot()
    fig, fit = figure_fig11(points, a_mm2)
    fig.savefig(out, dpi=150)
    plt.close(fig)
    out.with_suffix(".json").write_text(json.dumps({"points": points, **fit}, indent=2) + "\n")
    return fit


def fig9_runs(sweep_dir: Path | None, presets: Sequence[str] = ()) -> tuple[list[Path], Path]:
    """The run directories of Fig. 9's rows and the directory the figure goes to:
    a sweep's first finished run at each phi, or runs made (or reused) under
    runs/fig9[-PRESETS] with the defaults and ``presets``."""
    from .sweep import finish_run

    if sweep_dir is None:
        base = Path("runs/" + "-".join(("fig9", *presets)))
        dirs = []
        for phi in FIG9_PHI:
            cfg = Config.build(preset=list(presets), phi=phi, name=f"fig9-phi{phi:g}")
            finish_run(cfg, base / cfg.run_name)
            dirs.append(base / cfg.run_name)
        return dirs, base
    rows = sweep_rows(sweep_dir)
    dirs = []
    for phi in FIG9_PHI:
        done = [r for r in rows if r["status"] == "done" and abs(float(r["phi"]) - phi) < 1e-9]
        if done:
            dirs.append(sweep_dir / min(done, key=lambda r: int(r["seed_index"]))["run"])
    if not dirs:
        raise FigureError(f"{sweep_dir}: no finished runs at phi = 0.1, 0.3 or 0.5")
    return dirs, sweep_dir


def fig9(
    sweep_dir: Path | None, out: Path | None, columns: int = 4, presets: Sequence[str] = ()
) -> Path:
    """Fig. 9 (rows of patterns in time, see :func:`fig9_runs`) into ``out``, or
    fig9.png in the runs' directory; returns the image's path."""
    from .plotting import figure_fig9

    dirs, base = fig9_runs(sweep_dir, presets)
    plt = _pyplot()
    fig = figure_fig9([open_run(d) for d in dirs], columns)
    out = out or base / "fig9.png"
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


# -- the tilted cell: alignment over tilt (or G) x phi --------------------------------

# the default tilt sweep (`fingers figure tilt` without SWEEP_DIR, docs/scripts/tilt_study.py):
# line drainage of a 100 x 100 mm cell, air entering along y = 0 from above (downhill +y:
# the air moves downhill, the gradient stabilises the front), G = 0.667 sin(tilt)
TILT_DEG = (0.0, 2.0, 5.0, 10.0, 20.0, 45.0, 90.0)
TILT_PHI = (0.2, 0.3, 0.4, 0.5)
TILT_SEEDS = 3
TILT_BASE: dict[str, Any] = {"domain.geometry": "line", "model.downhill": "+y"}


# a grid point's fingers count as aligned when the seed-averaged nematic order
# |<S exp(2 i theta)>| exceeds this (G = 0 line drainage on 100 mm: 0.05-0.15)
ALIGNED = 0.2


def tilt_criterion(
    phi, a_mm2: float = 3.61, thickness_noise_mm: float = 2.0 / 3.0 * 0.4, bead_noise: float = 0.05
):
    """The reduced gradient G_c above which a stabilising gradient aligns line
    drainage's fingers along it: G_c = dp / (2 Lambda).

    A tip that leads its neighbours by dy pays G dy more threshold; the tips'
    thresholds spread by dp = a_L + (eps / phi) L_t (the L noise's bound a_L,
    and the bead noise eps, a relative eps / phi of the beads a tip's front of
    thickness L_t collects). Above G_c no tip can lead by a finger width 2 Lambda,
    so the tips advance abreast and the fingers run side by side along the gradient.
    """
    import numpy as np

    from .theory import characteristic_length, tip_thickness

    phi = np.asarray(phi, dtype=float)
    spread = thickness_noise_mm + bead_noise / phi * tip_thickness(phi, a_mm2)
    return spread / (2.0 * characteristic_length(phi, a_mm2))


def tilt_points(sweep_dir: Path) -> list[dict]:
    """One dict per finished run of a tilt sweep: phi, G (the config's reduced
    gradient), tilt_deg (None if the sweep set G), seed_index, lambda_mm,
    anisotropy, orientation_deg and run (its directory)."""

    rows = sweep_rows(sweep_dir, "--geometry line --tilt-deg ...")
    points = []
    for r in rows:
        if r["status"] != "done":
            continue
        run = Path(sweep_dir) / r["run"]
        config = Config.from_written((run / "config.toml").read_text())
        summary = json.loads((run / "summary.json").read_text())
        if "anisotropy" not in summary:
            raise FigureError(
                f"{run}: its summary has no anisotropy (a run of an older "
                "version: run the sweep again)"
            )
        points.append(
            {
                "phi": config.phi,
                "G": config.model.reduced_gradient,
                "tilt_deg": config.model.tilt_deg,
                "seed_index": int(r["seed_index"]),
                "lambda_mm": float(summary["lambda_mm"]),
                "anisotropy": float(summary["anisotropy"]),
                "orientation_deg": float(summary["orientation_deg"]),
                "run": str(run),
                "stop_reason": r["stop_reason"],
                "a_mm2": config.model.a_mm2,
                "grid_mm": config.numerics.grid_mm,
                "l_noise_mm": config.numerics.thickness_noise * config.numerics.grid_mm,
                "bead_noise": config.noise.amplitude,
            }
        )
    if not points:
        raise FigureError(f"{sweep_dir}: no finished runs")
    return points


def tilt_table(points: list[dict]) -> list[dict]:
    """The grid points of a tilt sweep (by G, then phi): n runs; the mean and the
    standard deviation of the anisotropy S; the seed-averaged nematic order
    <S exp(2 i theta)> as its modulus (order) and angle (orientation_deg, from
    +x); vertical = -<S cos 2 theta> (+1: interface all along y, -1: all along x);
    Lambda's mean; stagnant, the runs whose every node stalled (a front that
    jammed, not reaching the far side); the criterion G_c(phi) and the alignment:
    jammed where most runs are, else vertical or horizontal where the order
    exceeds ALIGNED, else isotropic."""
    import numpy as np

    groups: dict[tuple[float, float], list[dict]] = {}
    for p in points:
        groups.setdefault((round(p["G"], 12), round(p["phi"], 12)), []).append(p)
    out = []
    for (g, phi), ps in sorted(groups.items()):
        s = np.array([p["anisotropy"] for p in ps])
        theta = np.radians([p["orientation_deg"] for p in ps])
        z = np.mean(s * np.exp(2j * theta))
        order = float(abs(z))
        angle = float(np.degrees(np.angle(z)) / 2.0) % 180.0
        first = ps[0]
        crit = float(tilt_criterion(phi, first["a_mm2"], first["l_noise_mm"], first["bead_noise"]))
        stagnant = sum(p["stop_reason"] == "all_stagnant" for p in ps)
        align = (
            "jammed"
            if 2 * stagnant > len(ps)
            else "isotropic"
            if order <= ALIGNED
            else "vertical"
            if 45.0 <= angle < 135.0
            else "horizontal"
        )
        out.append(
            {
                "G": g,
                "tilt_deg": first["tilt_deg"],
                "phi": phi,
                "n": len(ps),
                "anisotropy": float(s.mean()),
                "anisotropy_std": float(s.std(ddof=1)) if len(ps) > 1 else 0.0,
                "order": order,
                "orientation_deg": angle,
                "vertical": float(-np.mean(s * np.cos(2 * theta))),
                "lambda_mm": float(np.mean([p["lambda_mm"] for p in ps])),
                "stagnant": stagnant,
                "G_c": crit,
                "alignment": align,
                "a_mm2": first["a_mm2"],
                "l_noise_mm": first["l_noise_mm"],
                "bead_noise": first["bead_noise"],
            }
        )
    return out


def tilt(sweep_dir: Path, out: Path | None = None) -> tuple[Path, list[dict]]:
    """The tilted cell's phase diagram from a sweep over tilt (or G) x phi of line
    drainage into ``out`` (default SWEEP_DIR/tilt.png), its table into ``out``
    with suffix .json; returns the image's path and the table (tilt_table)."""
    from .plotting import figure_tilt

    points = tilt_points(sweep_dir)
    table = tilt_table(points)
    gs = sorted({e["G"] for e in table})
    phis = sorted({e["phi"] for e in table})
    if len(gs) < 2 or len(phis) < 2:
        raise FigureError(
            f"{sweep_dir}: need finished runs at two or more G (tilts) and two or more phi"
        )
    # the corners of the grid's part where the fronts did not jam (a jammed row's
    # patterns are its initial straight front)
    free = [
        p for p in phis if sum(e["alignment"] != "jammed" for e in table if e["phi"] == p) > 0
    ] or phis
    corners = []
    for g in (gs[0], gs[-1]):
        for phi in (free[0], free[-1]):
            at = [p for p in points if round(p["G"], 12) == g and round(p["phi"], 12) == phi]
            if at:
                corners.append(open_run(min(at, key=lambda p: p["seed_index"])["run"]))
    plt = _pyplot()
    fig = figure_tilt(table, corners, tilt_criterion)
    out = out or Path(sweep_dir) / "tilt.png"
    fig.savefig(out, dpi=130)
    plt.close(fig)
    out.with_suffix(".json").write_text(json.dumps(table, indent=2) + "\n")
    return out, table
