"""Pictures of patterns: air, compact front and sediment, like the paper's Fig. 9.

matplotlib is imported lazily and figures are returned, never shown.
"""

from __future__ import annotations

from typing import Any

import numpy as np

AIR_RGB = (1.0, 1.0, 1.0)
FRONT_RGB = (0.08, 0.06, 0.05)
SEDIMENT_LIGHT = np.array([0.86, 0.83, 0.76])  # f = 0
SEDIMENT_DARK = np.array([0.35, 0.32, 0.28])  # f just below 1


def pattern_rgb(concentration: np.ndarray, air_mask: np.ndarray) -> np.ndarray:
    """RGB image (ny, nx, 3): air white, compact front near-black, sediment in
    greys that darken with concentration."""
    f = np.clip(concentration, 0.0, 1.0)[..., None]
    rgb = SEDIMENT_LIGHT + (SEDIMENT_DARK - SEDIMENT_LIGHT) * f
    rgb[concentration >= 1.0 - 1e-9] = FRONT_RGB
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
    ax.imshow(pattern_rgb(concentration, air_mask), origin="lower", extent=extent,
              interpolation="nearest")
    if chain_xy is not None and len(chain_xy):
        closed = np.vstack([chain_xy, chain_xy[:1]])
        ax.plot(closed[:, 0], closed[:, 1], lw=0.4, color="tab:red", alpha=0.6)
    width = nx * grid_mm
    bar = scale_bar_mm or _nice_length(width / 5)
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{bar:g} mm", "lower right", pad=0.4,
                                  color="black", frameon=True, size_vertical=width / 150))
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
