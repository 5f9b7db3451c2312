"""Measurements on patterns: area, perimeter, Lambda, topology checks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from .kernels.walls import WALL_NAMES


def polygon_area(xy: np.ndarray) -> float:
    """Signed shoelace area (mm^2) of a closed polygon xy[N, 2]; > 0 counter-clockwise."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygon_perimeter(xy: np.ndarray, closed: bool = True) -> float:
    """Length (mm) of the polyline xy[N, 2], closed by default."""
    d = np.diff(np.vstack([xy, xy[:1]]) if closed else xy, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


@njit(cache=True)
def _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    return (d1 * d2 < 0.0) and (d3 * d4 < 0.0)


@njit(cache=True, inline="always")
def _segment_cells(x, y, s, t, x0, y0, cell):
    """Range of bucket columns and rows the bounding box of segment s-t touches."""
    return (
        int((min(x[s], x[t]) - x0) / cell),
        int((max(x[s], x[t]) - x0) / cell),
        int((min(y[s], y[t]) - y0) / cell),
        int((max(y[s], y[t]) - y0) / cell),
    )


@njit(cache=True)
def _count_crossings(x, y, cell, closed):
    n = x.shape[0]
    m = n if closed else n - 1
    x0, y0 = x.min() - cell, y.min() - cell
    nx = int((x.max() - x0) / cell) + 2
    ny = int((y.max() - y0) / cell) + 2
    # bucket every segment into each grid cell its bounding box touches
    counts = np.zeros(nx * ny + 1, np.int64)
    for s in range(m):
        i0, i1, j0, j1 = _segment_cells(x, y, s, (s + 1) % n, x0, y0, cell)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                counts[j * nx + i + 1] += 1
    starts = np.cumsum(counts)
    fill = starts[:-1].copy()
    items = np.empty(starts[-1], np.int64)
    for s in range(m):
        i0, i1, j0, j1 = _segment_cells(x, y, s, (s + 1) % n, x0, y0, cell)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                items[fill[j * nx + i]] = s
                fill[j * nx + i] += 1
    crossings = 0
    for c in range(nx * ny):
        for a in range(starts[c], starts[c + 1]):
            for b in range(a + 1, starts[c + 1]):
                s, u = items[a], items[b]
                if s > u:
                    s, u = u, s
                if u == s + 1 or (closed and s == 0 and u == n - 1):
                    continue  # neighbours share a node
                s1, u1 = (s + 1) % n, (u + 1) % n
                if _segments_cross(x[s], y[s], x[s1], y[s1], x[u], y[u], x[u1], y[u1]):
                    crossings += 1
    return crossings


def self_crossings(xy: np.ndarray, closed: bool = True) -> int:
    """Number of proper crossings between non-adjacent segments of a chain.

    Segments are bucketed on a grid of the mean segment length, so the check
    is O(N) for a chain of N nodes. A pair sharing several buckets is counted
    once per shared bucket; use ``== 0`` as the test.
    """
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 4:
        return 0
    cell = max(polygon_perimeter(xy, closed) / len(xy), 1e-12) * 2.0
    return int(_count_crossings(xy[:, 0].copy(), xy[:, 1].copy(), cell, closed))


# The phi range Fig. 11's slope is fitted over (the paper's simulations). Below
# it the 100 mm cell holds too few fingers to be steady before the first wall
# (Lambda's theory at phi = 0.05 is 16 mm); above it the steady finger's side
# front u Lambda (u = phi / (1 - phi) > 1) is thicker than L_max = Lambda, so no
# steady finger fits the model (docs/validation.md, "Fig. 11").
FIG11_FIT_PHI = (0.1, 0.5)


def slope_through_origin(x, y) -> tuple[float, float]:
    """Least-squares slope of y = s x and its standard error."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if len(x) < 2:
        raise ValueError("need at least two points to fit a slope with an error")
    sxx = float(np.dot(x, x))
    slope = float(np.dot(x, y)) / sxx
    resid = y - slope * x
    stderr = float(np.sqrt(np.dot(resid, resid) / (len(x) - 1) / sxx))
    return slope, stderr


def calibrate(phi, lambda_mm) -> dict[str, float]:
    """The paper's calibration: fit Lambda = s chi(phi), A = (s / 2)^2.

    Returns slope_mm, its stderr, A_mm2 and A_stderr_mm2 (delta method:
    dA = s ds / 2), and n.
    """
    from .theory import chi

    slope, err = slope_through_origin(chi(np.asarray(phi, float)), lambda_mm)
    return {
        "slope_mm": slope,
        "slope_stderr_mm": err,
        "A_mm2": (slope / 2.0) ** 2,
        "A_stderr_mm2": abs(slope) * err / 2.0,
        "n": int(len(np.atleast_1d(phi))),
    }


def lambda_by_phi(rows: list[dict]) -> list[dict[str, float]]:
    """Mean and standard deviation of Lambda over seeds, per phi, from sweep rows
    (rows whose status is not 'done' are left out)."""
    groups: dict[float, list[float]] = {}
    for row in rows:
        if row.get("status", "done") != "done" or row.get("lambda_mm") in (None, ""):
            continue
        groups.setdefault(float(row["phi"]), []).append(float(row["lambda_mm"]))
    out = []
    for phi in sorted(groups):
        values = np.asarray(groups[phi])
        out.append(
            {
                "phi": phi,
                "n": len(values),
                "lambda_mm": float(values.mean()),
                "lambda_std_mm": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
            }
        )
    return out


def sweep_a_mm2(rows: list[dict]) -> float | None:
    """The A (mm^2) of a sweep's finished runs, from their Lambda theory, or None
    if the rows do not say; ValueError if the runs have different A."""
    from .theory import chi

    values = [
        (float(r["lambda_theory_mm"]) / (2.0 * chi(float(r["phi"])))) ** 2
        for r in rows
        if r.get("status", "done") == "done" and r.get("lambda_theory_mm") not in (None, "")
    ]
    if not values:
        return None
    if max(values) - min(values) > 1e-9 * max(values):
        raise ValueError(
            f"the runs have different A ({min(values):.4g} to "
            f"{max(values):.4g} mm^2); Fig. 11 needs one"
        )
    return float(np.mean(values))


def _resample(xy: np.ndarray, closed: bool, spacing: float) -> np.ndarray:
    """Points every ``spacing`` mm of arc length along the polyline xy[N, 2]."""
    pts = np.vstack([xy, xy[:1]]) if closed else xy
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = max(int(s[-1] / spacing), 3)
    t = np.linspace(0.0, s[-1], n, endpoint=not closed)
    return np.column_stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])])


def finger_tips(xy, closed: bool, scale_mm: float, min_turn_deg: float = 120.0) -> int:
    """Number of finger tips of a chain (air on its left), at the length scale
    ``scale_mm`` (a finger's half-width, Lambda).

    A tip is a stretch of chain along which every arc of length pi * scale
    centred on it turns left by more than ``min_turn_deg`` (a finger's cap
    turns by 180 degrees over that length; a straight side, a bump or a
    disc of radius > 1.5 * scale at 120 degrees, by less). A closed chain that
    turns that much everywhere (a small disc) counts as one tip.
    """
    xy = np.asarray(xy, dtype=float)
    if scale_mm <= 0:
        raise ValueError(f"scale_mm must be > 0, got {scale_mm}")
    h = scale_mm / 8.0
    pts = _resample(xy, closed, h)
    seg = np.diff(np.vstack([pts, pts[:1]]) if closed else pts, axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.diff(np.concatenate([heading, heading[:1]]) if closed else heading)
    turn = (turn + np.pi) % (2.0 * np.pi) - np.pi  # turn at each interior point
    w = max(int(round(np.pi * scale_mm / h)), 1)  # vertices within the arc
    if closed:
        if w >= len(turn):
            return int(turn.sum() > np.radians(min_turn_deg))
        window = np.convolve(np.concatenate([turn, turn[: w - 1]]), np.ones(w), "valid")
    else:
        if w > len(turn):
            return 0
        window = np.convolve(turn, np.ones(w), "valid")
    tip = window > np.radians(min_turn_deg)
    if closed and tip.all():
        return 1
    return _count_runs(tip, closed, min_gap=8)  # gaps shorter than scale are joined


def _count_runs(mask: np.ndarray, closed: bool, min_gap: int) -> int:
    """Runs of True in ``mask`` (cyclic if ``closed``), joining runs that are
    separated by fewer than ``min_gap`` False entries."""
    if not mask.any():
        return 0
    if closed:
        mask = np.roll(mask, -int(np.argmin(mask)))  # start inside a gap
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    gaps = starts[1:] - ends[:-1]
    runs = 1 + int(np.count_nonzero(gaps >= min_gap))
    if closed and runs > 1 and len(mask) - ends[-1] + starts[0] < min_gap:
        runs -= 1  # the first and last run meet
    return runs


def sediment_pockets(
    air_mask: np.ndarray,
    concentration: np.ndarray,
    cell_mm: float,
    min_area_mm2: float,
    open_walls: Sequence[str] = WALL_NAMES,
) -> tuple[int, float]:
    """Pockets of sediment the pattern encloses: (count, total area mm^2).

    A pocket is a 4-connected region of cells that are neither air nor
    compact front (f < 1), that does not touch an open edge of the domain
    and covers at least ``min_area_mm2`` (smaller ones are gaps in a front).
    Fronts that meet close such regions off: the paper's "pockets of
    undisturbed settled granular suspension" that a branched pattern leaves
    behind (the bays still open towards the sediment are not counted). The
    ``open_walls`` (of "left", "right", "bottom", "top"; rows are y, columns x)
    are the run's open walls, those whose reaching ends it: a region touching
    one is still open, one against a sealed wall (a nozzle cell's side walls)
    can be a pocket.
    """
    from scipy import ndimage

    if cell_mm <= 0 or min_area_mm2 < 0:
        raise ValueError(
            f"cell_mm must be > 0 and min_area_mm2 >= 0, got {cell_mm}, {min_area_mm2}"
        )
    unknown = set(open_walls) - set(WALL_NAMES)
    if unknown:
        raise ValueError(f"open_walls: {sorted(unknown)} not among {', '.join(WALL_NAMES)}")
    labels, n = ndimage.label(~np.asarray(air_mask, bool) & (np.asarray(concentration) < 1.0))
    area = np.bincount(labels.ravel(), minlength=n + 1) * cell_mm * cell_mm
    keep = area >= min_area_mm2
    keep[0] = False  # air and front
    edge = {"left": labels[:, 0], "right": labels[:, -1], "bottom": labels[0], "top": labels[-1]}
    for name in open_walls:
        keep[edge[name]] = False
    return int(keep.sum()), float(area[keep].sum())


def sweep_table(rows: list[dict]) -> list[dict]:
    """Sweep rows grouped by their settings (the swept keys other than phi;
    "base" for runs of the sweep's base config alone) and phi: run count,
    Lambda mean and standard deviation (mm), Lambda over the theory, mean
    finger tips, mean enclosed pockets at the end and at most during the
    run (counted at every percent of the cell's area), the air's mean share of the cell at
    the end (0-1), mean steps per second and how the runs stopped (tips and
    pockets over the runs that recorded them; None if none did). Rows whose
    status is not 'done' are counted in ``failed`` only."""
    import json

    groups: dict[tuple[str, float], list[dict]] = {}
    for row in rows:
        setting = json.loads(row.get("overrides") or "{}")
        setting.pop("phi", None)
        label = (
            " ".join(
                f"{k}={v if isinstance(v, str) else json.dumps(v)}"
                for k, v in sorted(setting.items())
            )
            or "base"
        )
        groups.setdefault((label, float(row["phi"])), []).append(row)
    table = []
    for (label, phi), members in groups.items():
        done = [r for r in members if r.get("status", "done") == "done"]
        lam = np.array([float(r["lambda_mm"]) for r in done])
        tips = _column(done, "finger_tips")
        pockets = _column(done, "pockets")
        most = _column(done, "pockets_most")
        shares = [
            float(r["air_area_mm2"]) / (float(r["width_mm"]) * float(r["height_mm"]))
            for r in done
            if all(r.get(k) not in (None, "") for k in ("air_area_mm2", "width_mm", "height_mm"))
        ]
        stops: dict[str, int] = {}
        for r in done:
            stops[r["stop_reason"]] = stops.get(r["stop_reason"], 0) + 1
        entry = {
            "setting": label,
            "phi": phi,
            "n": len(done),
            "failed": len(members) - len(done),
            "stops": stops,
        }
        if len(done):
            theory = float(done[0]["lambda_theory_mm"])
            entry.update(
                {
                    "lambda_mm": float(lam.mean()),
                    "lambda_std_mm": float(lam.std(ddof=1)) if len(lam) > 1 else 0.0,
                    "lambda_ratio": float(lam.mean()) / theory,
                    "finger_tips": float(np.mean(tips)) if tips else None,
                    "pockets": float(np.mean(pockets)) if pockets else None,
                    "pockets_most": float(np.mean(most)) if most else None,
                    "air_share": float(np.mean(shares)) if shares else None,
                    "steps_per_s": float(np.mean([float(r["steps_per_s"]) for r in done])),
                }
            )
        table.append(entry)
    return table


def _column(rows: list[dict], key: str) -> list[float]:
    """The values of ``key`` in the rows that have one (older results lack some)."""
    return [float(r[key]) for r in rows if r.get(key) not in (None, "")]
