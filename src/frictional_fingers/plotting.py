"""Pictures of patterns: air, compact front and sediment, like the paper's Fig. 9.

matplotlib is imported lazily and figures are returned, never shown.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .kernels.field import FULL

AIR_RGB = (1.0, 1.0, 1.0)
FRONT_RGB = (0.08, 0.06, 0.05)
SEDIMENT_LIGHT = np.array([0.86, 0.83, 0.76])  # f = 0
SEDIMENT_DARK = np.array([0.35, 0.32, 0.28])  # f just below 1


def pattern_rgb(concentration: np.ndarray, air_mask: np.ndarray) -> np.ndarray:
    """RGB image (ny, nx, 3): air white, compact front near-black, sediment in
    greys that darken with concentration."""
    f = np.clip(concentration, 0.0, 1.0)[..., None]
    rgb = SEDIMENT_LIGHT + (SEDIMENT_DARK - SEDIMENT_LIGHT) * f
    rgb[concentration >= FULL] = FRONT_RGB
    rgb[air_mask] = AIR_RGB
    return rgb


def plot_pattern(
    concentration: np.ndarray,
    air_mask: np.ndarray,
    grid_mm: float,
    chain_xy: np.ndarray | None = None,
    ax: Any = None,
    title: str | None = None,
    scale_bar_mm: float | None = None,
):
    """Draw a pattern on ``ax`` (a new figure if None) with a scale bar; returns the figure."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6 * concentration.shape[0] / concentration.shape[1]))
    else:
        fig = ax.figure
    ny, nx = concentration.shape
    extent = (0.0, nx * grid_mm, 0.0, ny * grid_mm)
    ax.imshow(
        pattern_rgb(concentration, air_mask), origin="lower", extent=extent, interpolation="nearest"
    )
    if chain_xy is not None and len(chain_xy):
        ax.plot(chain_xy[:, 0], chain_xy[:, 1], lw=0.4, color="tab:red", alpha=0.6)
    width = nx * grid_mm
    bar = scale_bar_mm or _nice_length(width / 5)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            bar,
            f"{bar:g} mm",
            "lower right",
            pad=0.4,
            color="black",
            frameon=True,
            size_vertical=width / 150,
        )
    )
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def _nice_length(x: float) -> float:
    exp = 10 ** np.floor(np.log10(x))
    for m in (5, 2, 1):
        if m * exp <= x:
            return float(m * exp)
    return float(exp)


def save_pattern(path, sim_or_result, title: str | None = None, dpi: int = 150) -> None:
    """Write the pattern of a Simulation or Result to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    obj = sim_or_result
    grid = obj.config.numerics.grid_mm
    fig = plot_pattern(obj.concentration, obj.air_mask, grid, title=title)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)


# --------------------------------------------------------------------------
# run files


def _pick_snapshots(n: int, count: int) -> list[int]:
    if n == 0:
        return []
    return sorted(set(np.linspace(0, n - 1, min(count, n)).round().astype(int).tolist()))


def plot_snapshots(run, indices: list[int] | None = None, count: int = 5):
    """A row of patterns at chosen snapshots (like a row of the paper's Fig. 9)."""
    import matplotlib.pyplot as plt

    indices = _pick_snapshots(len(run.snapshot_info), count) if indices is None else indices
    if not indices:
        raise ValueError("the run file has no snapshots")
    grid = run.config.numerics.grid_mm
    fig, axes = plt.subplots(1, len(indices), figsize=(3.0 * len(indices), 3.2), squeeze=False)
    for ax, k in zip(axes[0], indices):
        snap = run.snapshot(k)
        plot_pattern(
            snap.concentration,
            snap.air_mask,
            grid,
            ax=ax,
            title=f"t = {snap.time_s / 3600:.2f} h, step {snap.step}",
        )
    fig.suptitle(f"phi = {run.config.phi:g}, seed {run.config.seed}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_pressure(run):
    """The pressure signal: threshold of the moved node p_min against time."""
    import matplotlib.pyplot as plt

    s = run.series
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(s["time_s"] / 3600.0, s["p_min_mm"], lw=0.4)
    ax.set_xlabel("time t = h (A_air - A_0) / q  [h]")
    ax.set_ylabel("p_min  [mm]  (p / (sigma_xi / xi))")
    ax.set_title("pressure signal", fontsize=10)
    fig.tight_layout()
    return fig


def plot_lambda(run):
    """Lambda = A_air / C against time, with the theory value."""
    import matplotlib.pyplot as plt

    from .theory import characteristic_length

    s = run.series
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(s["time_s"] / 3600.0, s["lambda_mm"], label="simulation")
    ax.axhline(
        float(characteristic_length(run.config.phi, run.config.model.a_mm2)),
        ls="--",
        color="k",
        label="theory 2 sqrt(A) chi(phi)",
    )
    ax.set_xlabel("time [h]")
    ax.set_ylabel("Lambda [mm]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def write_plots(run, out_dir, indices: list[int] | None = None, count: int = 5) -> list:
    """Write snapshots.png, pressure.png and lambda.png; returns the paths."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from pathlib import Path

    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths = []
    for name, fig in (
        ("snapshots", plot_snapshots(run, indices, count)),
        ("pressure", plot_pressure(run)),
        ("lambda", plot_lambda(run)),
    ):
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=130)
        plt.close(fig)
        paths.append(path)
    return paths


def write_movie(run, path, fps: int = 10, max_pixels: int = 720) -> int:
    """Write the growth as a movie (MP4 via imageio-ffmpeg, or GIF by the
    suffix), one frame per snapshot; returns the number of frames."""
    from pathlib import Path

    import imageio.v2 as imageio

    path = Path(path)
    frames = 0
    kwargs = (
        {"fps": fps, "macro_block_size": 1}
        if path.suffix.lower() != ".gif"
        else {"duration": 1.0 / fps, "loop": 0}
    )
    with imageio.get_writer(path, **kwargs) as writer:
        for snap in run.snapshots():
            img = pattern_rgb(snap.concentration, snap.air_mask)[::-1]  # y up
            step = max(1, int(np.ceil(max(img.shape[:2]) / max_pixels)))
            img = img[::step, ::step]
            img = img[: img.shape[0] // 2 * 2, : img.shape[1] // 2 * 2]  # even size for H.264
            writer.append_data((img * 255).astype(np.uint8))  # type: ignore[attr-defined]
            frames += 1
    return frames


# --------------------------------------------------------------------------
# the paper's figures


def figure_fig11(points: list[dict], a_mm2: float):
    """Lambda against chi(phi): one point per phi (mean, std over seeds), the
    theory line of slope 2 sqrt(A) and the slope fitted over the points with
    phi in ``analysis.FIG11_FIT_PHI`` (all of them if fewer than two are; the
    others drawn open). Returns (fig, fit): the slope and its standard error
    (cm), the theory's slope, the fit's phi range, and the slope over every
    point."""
    import matplotlib.pyplot as plt

    from .analysis import FIG11_FIT_PHI, slope_through_origin
    from .theory import chi

    phi = np.array([p["phi"] for p in points])
    x = chi(phi)
    y = np.array([p["lambda_mm"] for p in points]) / 10.0  # cm, as in the paper
    err = np.array([p["lambda_std_mm"] for p in points]) / 10.0
    fitted = (phi >= FIG11_FIT_PHI[0] - 1e-12) & (phi <= FIG11_FIT_PHI[1] + 1e-12)
    if fitted.sum() < 2:
        fitted[:] = True
    slope, slope_err = slope_through_origin(x[fitted], y[fitted])
    slope_all, slope_all_err = slope_through_origin(x, y)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.errorbar(
        x[fitted],
        y[fitted],
        yerr=err[fitted],
        fmt="o",
        capsize=3,
        label="simulation (mean ± std over seeds)",
    )
    if not fitted.all():
        ax.errorbar(
            x[~fitted],
            y[~fitted],
            yerr=err[~fitted],
            fmt="o",
            mfc="none",
            capsize=3,
            color="tab:blue",
            label="not fitted",
        )
    xs = np.linspace(0, max(6.0, x.max() * 1.1), 50)
    theory_slope = 2 * np.sqrt(a_mm2) / 10.0
    ax.plot(xs, theory_slope * xs, "k--", label=f"theory, slope 2 sqrt(A) = {theory_slope:.3f} cm")
    lo, hi = phi[fitted].min(), phi[fitted].max()
    ax.plot(
        xs,
        slope * xs,
        "-",
        color="tab:red",
        label=f"fit over phi {lo:g}-{hi:g}, slope {slope:.3f} ± {slope_err:.3f} cm",
    )
    for p, xi, yi in zip(points, x, y):
        ax.annotate(
            f"phi={p['phi']:g}", (xi, yi), textcoords="offset points", xytext=(5, -10), fontsize=7
        )
    ax.set_xlabel("chi(phi)")
    ax.set_ylabel("Lambda [cm]")
    ax.set_xlim(0, xs[-1])
    ax.set_ylim(0, None)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig, {
        "slope_cm": slope,
        "slope_stderr_cm": slope_err,
        "theory_slope_cm": theory_slope,
        "fit_phi": [float(lo), float(hi)],
        "slope_all_cm": slope_all,
        "slope_all_stderr_cm": slope_all_err,
    }


def figure_fig9(runs: list, columns: int = 4):
    """Rows of patterns in time (one row per run, e.g. phi = 0.1, 0.3, 0.5)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(runs), columns, figsize=(2.6 * columns, 2.7 * len(runs)), squeeze=False
    )
    for row, run in zip(axes, runs):
        grid = run.config.numerics.grid_mm
        picked = _pick_snapshots(len(run.snapshot_info), columns)
        for ax, k in zip(row, picked):
            snap = run.snapshot(k)
            plot_pattern(
                snap.concentration,
                snap.air_mask,
                grid,
                ax=ax,
                title=f"phi = {run.config.phi:g}, t = {snap.time_s / 3600:.2f} h",
            )
        for ax in row[len(picked) :]:  # a short run has fewer snapshots than columns
            ax.set_axis_off()
    fig.tight_layout()
    return fig


def figure_tilt(table: list[dict], corners: list, criterion):
    """The tilted cell's phase diagram: (a) the vertical order -<S cos 2 theta>
    and (b) the anisotropy over the grid of G (tilt) x phi, each cell labelled
    with its orientation and the criterion G_c(phi) (``criterion(phi, A, a_L,
    eps)``) drawn over both; (c) Lambda against the tilt (or G) by phi, the
    theory's Lambda(phi) dashed; below, the final patterns of ``corners`` (runs)."""
    import matplotlib.pyplot as plt

    from .theory import characteristic_length

    gs = sorted({e["G"] for e in table})
    phis = sorted({e["phi"] for e in table})
    by = {(e["G"], e["phi"]): e for e in table}
    tilts = {e["G"]: e["tilt_deg"] for e in table}
    fig = plt.figure(figsize=(15.5, 8.4))
    grid = fig.add_gridspec(
        2,
        12,
        height_ratios=[1.0, 0.95],
        hspace=0.3,
        wspace=2.2,
        left=0.05,
        right=0.98,
        top=0.95,
        bottom=0.03,
    )
    first = table[0]
    fine = np.linspace(phis[0], phis[-1], 60)
    g_c = criterion(fine, first["a_mm2"], first["l_noise_mm"], first["bead_noise"])
    xs = np.interp(g_c, gs, np.arange(len(gs)), left=np.nan, right=np.nan)
    ys = np.interp(fine, phis, np.arange(len(phis)))
    labels = [f"{g:.3g}" + ("" if tilts[g] is None else f"\n{tilts[g]:g}°") for g in gs]
    for col, (key, title, cmap, lo, hi) in enumerate(
        (
            ("vertical", "(a) vertical order -<S cos 2θ>", "RdBu_r", -0.5, 0.5),
            ("anisotropy", "(b) anisotropy S (mean)", "viridis", 0.0, 0.6),
        )
    ):
        ax = fig.add_subplot(grid[0, 4 * col : 4 * col + 4])
        values = np.array([[by[(g, p)][key] if (g, p) in by else np.nan for g in gs] for p in phis])
        im = ax.imshow(values, origin="lower", cmap=cmap, vmin=lo, vmax=hi, aspect="auto")
        for i, p in enumerate(phis):
            for j, g in enumerate(gs):
                e = by.get((g, p))
                if e is not None:
                    stuck = f"\njam {e['stagnant']}/{e['n']}" if e["stagnant"] else ""
                    ax.text(
                        j,
                        i,
                        f"{e['orientation_deg']:.0f}°\n{e[key]:.2f}{stuck}",
                        ha="center",
                        va="center",
                        fontsize=6.5,
                        color="white" if key == "anisotropy" and e[key] < 0.3 else "black",
                    )
        ax.plot(xs, ys, color="k", lw=1.5, ls="--", label="criterion G_c = δp / 2Λ")
        ax.set_xticks(range(len(gs)), labels, fontsize=7)
        ax.set_yticks(range(len(phis)), [f"{p:g}" for p in phis])
        ax.set_xlabel("G (tilt)" if any(t is not None for t in tilts.values()) else "G")
        ax.set_ylabel("φ")
        ax.set_title(title, fontsize=9)
        ax.legend(loc="upper left", fontsize=6.5, framealpha=0.8)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
    ax = fig.add_subplot(grid[0, 8:12])
    use_tilt = all(t is not None for t in tilts.values())
    for k, p in enumerate(phis):
        x = [tilts[g] if use_tilt else g for g in gs if (g, p) in by]
        y = [by[(g, p)]["lambda_mm"] for g in gs if (g, p) in by]
        (line,) = ax.plot(x, y, "o-", ms=4, label=f"φ = {p:g}", color=f"C{k}")
        ax.axhline(
            float(characteristic_length(p, first["a_mm2"])), color=line.get_color(), ls=":", lw=1
        )
    ax.set_xlabel("tilt α (deg)" if use_tilt else "G")
    ax.set_ylabel("Λ = A_air / C (mm)")
    ax.set_title("(c) Λ against tilt (dotted: theory Λ(φ), untilted)", fontsize=9)
    ax.legend(fontsize=7)
    for k, run in enumerate(corners[:4]):
        ax = fig.add_subplot(grid[1, 3 * k : 3 * k + 3])
        snap = run.snapshot(len(run.snapshot_info) - 1)
        m = run.config.model
        tilt = "" if m.tilt_deg is None else f", α = {m.tilt_deg:g}°"
        plot_pattern(
            snap.concentration,
            snap.air_mask,
            run.config.numerics.grid_mm,
            ax=ax,
            title=f"φ = {run.config.phi:g}, G = {m.reduced_gradient:.3g}{tilt}",
        )
    return fig
