"""The bead field: concentration, air fraction, correlated noise, link search.

The domain [0, W] x [0, H] (mm) is covered by square cells of side ``dg``;
cell (j, i) (row j along y, column i along x) has its centre at
((i + 1/2) dg, (j + 1/2) dg). Each cell holds

* ``conc[j, i]``: the bead concentration of the cell's liquid part, in units of
  full packing (the SPEC's f: phi in the sediment, 1 in the compact front);
* ``air[j, i]``: the fraction of the cell's area covered by the air, computed
  exactly from the chain polygon;
* ``flags[j, i]`` (uint8): bit AIR once at least half of the cell is air
  ("inside the air"), bit COMPACT once conc reaches 1. A cell with any flag
  is never a link; flags are only ever set, so the link search reads one
  byte per cell.

The bead mass of a cell (mm^2 of compact beads) is conc * (1 - air) * dg^2.
When the air sweeps part of a cell, ``air`` grows and the beads of that part,
conc * d(air) * dg^2, are moved; ``conc`` itself is unchanged. So beads are
only ever moved, never created or destroyed.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.interpolate import RectBivariateSpline

from .jit import kernel
from .state import TOUCH_SHIFT

FULL = 1.0 - 1e-9  # a cell with conc >= FULL is compact: not a link
AIR_MASK_FRACTION = 0.5  # a cell becomes "inside the air" at this air fraction
AIR, COMPACT = 1, 2  # bits of flags


def correlated_noise(
    shape: tuple[int, int], spacing_cells: int, amplitude: float, rng: np.random.Generator
) -> np.ndarray:
    """Noise in [-amplitude, amplitude] correlated over ``spacing_cells`` cells.

    Independent uniform values on a coarse lattice of spacing ``spacing_cells``
    are interpolated bicubically to every cell (SPEC section 5); the bicubic
    overshoot is clipped so the bound holds.
    """
    ny, nx = shape
    cy = ny // spacing_cells + 2
    cx = nx // spacing_cells + 2
    coarse = rng.uniform(-amplitude, amplitude, size=(cy, cx))
    if amplitude == 0.0:
        return np.zeros(shape)
    ky, kx = min(3, cy - 1), min(3, cx - 1)
    ys = np.arange(cy) * float(spacing_cells)
    xs = np.arange(cx) * float(spacing_cells)
    spl = RectBivariateSpline(ys, xs, coarse, kx=ky, ky=kx, s=0)
    fine = spl(np.arange(ny) + 0.5, np.arange(nx) + 0.5)
    return np.clip(fine, -amplitude, amplitude)


def sorted_offsets(radius_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell offsets (di, dj) within ``radius_cells`` sorted by centre distance.

    Returns ``(offsets int64[K, 2], distance float64[K])`` in cells, ties broken
    by (dj, di) so that the order, and hence every run, is deterministic.
    """
    r = int(np.ceil(radius_cells))
    dj, di = np.mgrid[-r : r + 1, -r : r + 1]
    d = np.hypot(di, dj).ravel()
    keep = d <= radius_cells
    order = np.lexsort((di.ravel()[keep], dj.ravel()[keep], d[keep]))
    offsets = np.stack([di.ravel()[keep][order], dj.ravel()[keep][order]], axis=1)
    return offsets.astype(np.int64), d[keep][order].astype(np.float64)


MAX_TURN = np.pi / 128  # largest turn of a normal for which the edge lists serve, rad


def direction_offsets(radius_cells: float, half_angle: float, nbins: int = 128):
    """Link-search stencils, one per direction bin of the node's normal.

    Bin b covers normal angles [-pi + 2 pi b / nbins, -pi + 2 pi (b + 1) / nbins).
    Its sector list holds, sorted by distance as in :func:`sorted_offsets`,
    every offset that can lie inside a sector of ``half_angle`` (rad) around
    such a normal, widened by the largest angle under which the node's offset
    from its cell centre (at most half a cell diagonal) can be seen. So a
    search over a bin's list finds exactly what a search over all offsets
    finds. Its edge list (bin nbins + b) holds every offset that can lie in
    the sector of a normal turned by at most MAX_TURN from one in bin b but
    not in the sector of the unturned one: see :func:`find_link_turned`.

    Returns (offsets int64[M, 2], distance float64[M], starts int64[2 nbins + 1]):
    list k is offsets[starts[k]:starts[k + 1]].
    """
    offsets, dist = sorted_offsets(radius_cells)
    if half_angle >= np.pi:  # the whole disc for every normal: one bin, no edges
        return offsets, dist, np.array([0, len(dist), len(dist)], np.int64)
    angle = np.arctan2(offsets[:, 1], offsets[:, 0])
    with np.errstate(divide="ignore"):
        slack = np.where(
            dist > np.sqrt(0.5), np.arcsin(np.minimum(1.0, np.sqrt(0.5) / dist)), np.pi
        )
    width = np.pi / nbins  # half a bin
    lists = []
    for edge in (False, True):
        for b in range(nbins):
            centre = -np.pi + (2 * b + 1) * width
            diff = np.abs((angle - centre + np.pi) % (2 * np.pi) - np.pi)
            if edge:
                keep = (
                    (diff >= half_angle - width - slack - 1e-9)
                    & (diff <= half_angle + MAX_TURN + width + slack + 1e-9)
                ) | (dist == 0)
            else:
                keep = (diff <= half_angle + width + slack + 1e-9) | (dist == 0)
            lists.append(np.flatnonzero(keep))
    starts = np.cumsum([0] + [len(k) for k in lists]).astype(np.int64)
    index = np.concatenate(lists)
    return offsets[index].astype(np.int64), dist[index], starts


# --------------------------------------------------------------------------
# exact area of a triangle inside a cell (Sutherland-Hodgman clipping)


@kernel
def _clip(px, py, n, axis, bound, keep_greater, qx, qy):
    """Clip polygon (px, py)[:n] against x or y = bound; result in (qx, qy)."""
    m = 0
    ax, ay = px[n - 1], py[n - 1]
    va = ax if axis == 0 else ay
    ina = va >= bound if keep_greater else va <= bound
    for k in range(n):
        bx, by = px[k], py[k]
        vb = bx if axis == 0 else by
        inb = vb >= bound if keep_greater else vb <= bound
        if ina != inb:
            f = (bound - va) / (vb - va)
            qx[m] = ax + f * (bx - ax)
            qy[m] = ay + f * (by - ay)
            m += 1
        if inb:
            qx[m] = bx
            qy[m] = by
            m += 1
        ax, ay, va, ina = bx, by, vb, inb
    return m


@kernel
def clipped_area(x0, y0, x1, y1, x2, y2, bx0, by0, bx1, by1, wx, wy, vx, vy):
    """Signed area of triangle (x0..y2) inside the box [bx0, bx1] x [by0, by1].

    Positive for a counter-clockwise triangle. wx, wy, vx, vy: scratch (>= 8).
    Only the box sides that cut the triangle's bounding box are clipped.
    """
    wx[0], wy[0], wx[1], wy[1], wx[2], wy[2] = x0, y0, x1, y1, x2, y2
    n = 3
    if min(x0, x1, x2) < bx0:
        n = _clip(wx, wy, n, 0, bx0, True, vx, vy)
        wx, vx = vx, wx
        wy, vy = vy, wy
    if max(x0, x1, x2) > bx1:
        n = _clip(wx, wy, n, 0, bx1, False, vx, vy)
        wx, vx = vx, wx
        wy, vy = vy, wy
    if min(y0, y1, y2) < by0:
        n = _clip(wx, wy, n, 1, by0, True, vx, vy)
        wx, vx = vx, wx
        wy, vy = vy, wy
    if max(y0, y1, y2) > by1:
        n = _clip(wx, wy, n, 1, by1, False, vx, vy)
        wx, vx = vx, wx
        wy, vy = vy, wy
    area = 0.0
    if n < 3:
        return area
    px, py = wx[n - 1], wy[n - 1]
    for k in range(n):
        area += px * wy[k] - wx[k] * py
        px, py = wx[k], wy[k]
    return 0.5 * area


@kernel
def _accumulate(cells, dareas, count, flat, value, known=-1):
    """Add ``value`` to cell ``flat`` of the sparse accumulator; returns the count.

    Only cells[:known] (known < 0: all ``count``) may already hold ``flat``.
    """
    k = (count if known < 0 else known) - 1
    while k >= 0 and cells[k] != flat:  # recent cells first: the strip is local
        k -= 1
    if k < 0:
        if count == cells.shape[0]:
            raise ValueError("rasterize_triangle: accumulator full")
        cells[count] = flat
        dareas[count] = value
        return count + 1
    dareas[k] += value
    return count


@kernel
def rasterize_triangle(x0, y0, x1, y1, x2, y2, dg, nx, ny, cells, dareas, count, scratch):
    """Add the signed area fraction of a triangle in every cell it touches.

    ``cells[:count]`` (flat index j * nx + i) and ``dareas[:count]`` (fraction
    of a cell's area) form a small sparse accumulator; returns the new count.
    Parts outside the grid are ignored.
    """
    inv = 1.0 / (dg * dg)
    fi0 = int(np.floor(min(x0, x1, x2) / dg))
    fi1 = int(np.floor(max(x0, x1, x2) / dg))
    fj0 = int(np.floor(min(y0, y1, y2) / dg))
    fj1 = int(np.floor(max(y0, y1, y2) / dg))
    if fi0 == fi1 and fj0 == fj1:  # inside one cell: no clipping
        if 0 <= fi0 < nx and 0 <= fj0 < ny:
            a = 0.5 * ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
            if a != 0.0:
                count = _accumulate(cells, dareas, count, fj0 * nx + fi0, a * inv)
        return count
    for j in range(max(fj0, 0), min(fj1, ny - 1) + 1):
        for i in range(max(fi0, 0), min(fi1, nx - 1) + 1):
            a = clipped_area(
                x0,
                y0,
                x1,
                y1,
                x2,
                y2,
                i * dg,
                j * dg,
                (i + 1) * dg,
                (j + 1) * dg,
                scratch[0],
                scratch[1],
                scratch[2],
                scratch[3],
            )
            if a != 0.0:
                count = _accumulate(cells, dareas, count, j * nx + i, a * inv)
    return count


@kernel
def _coverage_line(acc, x0, y0, x1, y1):
    """Accumulate the signed coverage of one edge (cell units) into acc[ny, nx + 2].

    The accumulation-buffer scheme of font rasterizers (font-rs): after a
    running sum along each row, acc holds the exact signed area of the
    polygon in each cell.
    """
    if y0 == y1:
        return
    direction = 1.0
    if y0 > y1:
        direction = -1.0
        x0, y0, x1, y1 = x1, y1, x0, y0
    dxdy = (x1 - x0) / (y1 - y0)
    x = x0
    ny = acc.shape[0]
    for row in range(max(int(np.floor(y0)), 0), min(int(np.ceil(y1)), ny)):
        dy = min(row + 1.0, y1) - max(float(row), y0)
        xnext = x + dxdy * dy
        d = dy * direction
        lo, hi = (x, xnext) if x < xnext else (xnext, x)
        lo_floor = np.floor(lo)
        i0 = int(lo_floor)
        i1 = int(np.ceil(hi))
        if i1 <= i0 + 1:
            xmf = 0.5 * (x + xnext) - lo_floor
            acc[row, i0] += d - d * xmf
            acc[row, i0 + 1] += d * xmf
        else:
            inv = 1.0 / (hi - lo)
            f0 = lo - lo_floor
            a0 = 0.5 * inv * (1.0 - f0) * (1.0 - f0)
            f1 = hi - i1 + 1.0
            am = 0.5 * inv * f1 * f1
            acc[row, i0] += d * a0
            if i1 == i0 + 2:
                acc[row, i0 + 1] += d * (1.0 - a0 - am)
            else:
                a1 = inv * (1.5 - f0)
                acc[row, i0 + 1] += d * (a1 - a0)
                for xi in range(i0 + 2, i1 - 1):
                    acc[row, xi] += d * inv
                a2 = a1 + (i1 - i0 - 3) * inv
                acc[row, i1 - 1] += d * (1.0 - a2 - am)
            acc[row, i1] += d * am
        x = xnext


@kernel
def rasterize_loop(xs, ys, n, dg, nx, ny, cells, dareas, count, buf):
    """Add the signed area fraction of a closed loop (xs, ys)[:n] (mm) per cell.

    Counter-clockwise loops count positive, and a cell covered by parts of
    opposite orientation gets their difference, so for the loop "new path,
    then old path reversed" of a step this is exactly the change of each
    cell's air fraction. Works in a window over the loop's bounding box with
    the accumulation scheme of :func:`_coverage_line`; ``buf`` is scratch of
    at least (rows + 1) * (cols + 3) entries. Returns the new count, or -1 if
    ``buf`` is too small. Cells outside the grid are ignored.
    """
    xmin = xmax = xs[0]
    ymin = ymax = ys[0]
    for k in range(1, n):
        xmin = min(xmin, xs[k])
        xmax = max(xmax, xs[k])
        ymin = min(ymin, ys[k])
        ymax = max(ymax, ys[k])
    i0 = int(np.floor(xmin / dg))
    j0 = int(np.floor(ymin / dg))
    cols = int(np.floor(xmax / dg)) - i0 + 3
    rows = int(np.floor(ymax / dg)) - j0 + 1
    if rows * cols > buf.shape[0]:
        return -1
    acc = buf[: rows * cols].reshape((rows, cols))
    acc[:, :] = 0.0
    ox = i0 * dg
    oy = j0 * dg
    u0 = u = (xs[0] - ox) / dg  # window coordinates (cells) of the edge's start
    v0 = v = (ys[0] - oy) / dg
    for k in range(1, n + 1):
        un, vn = ((xs[k] - ox) / dg, (ys[k] - oy) / dg) if k < n else (u0, v0)
        _coverage_line(acc, u, v, un, vn)
        u, v = un, vn
    known = count  # the window's cells are distinct: only earlier ones can repeat
    for r in range(rows):
        j = j0 + r
        run = 0.0
        for c in range(cols):
            run += acc[r, c]
            i = i0 + c
            # |run| < 1e-13: rounding residue of the running sum (exactly 0 in
            # exact arithmetic for a cell the loop does not touch)
            if abs(run) > 1e-13 and 0 <= i < nx and 0 <= j < ny:
                count = _accumulate(cells, dareas, count, j * nx + i, -run, known)
    return count


@njit(cache=True)
def rasterize_polygon(xs, ys, dg, air):
    """Add the exact area fraction of a closed polygon (mm) to ``air[ny, nx]``.

    The polygon must lie inside the grid. Cost: the cells its edges cross
    plus one pass over the rows it spans.
    """
    ny, nx = air.shape
    acc = np.zeros((ny, nx + 2))
    n = xs.shape[0]
    for k in range(n):
        kk = (k + 1) % n
        _coverage_line(acc, xs[k] / dg, ys[k] / dg, xs[kk] / dg, ys[kk] / dg)
    for j in range(ny):
        run = 0.0
        for i in range(nx):
            run += acc[j, i]
            air[j, i] += min(abs(run), 1.0)


# --------------------------------------------------------------------------
# link search


@kernel
def find_link(px, py, nrx, nry, flags, dg, offsets, offdist, lmax, cos_half):
    """Nearest candidate cell with conc < 1 seen from a node (SPEC section 3).

    Candidates: cell centres within ``lmax`` (mm) of the node (px, py), inside
    the sector of half-angle acos(cos_half) around the unit normal (nrx, nry),
    inside the grid and without flags (not air, not compact). ``offsets``/``offdist`` are the
    cell offsets sorted by centre distance (in cells), so the scan stops as
    soon as no further cell can be nearer. Ties go to the smaller flat index.
    Returns ``(flat index, distance mm)``, or ``(-1, inf)`` if there is none.
    """
    ny, nx = flags.shape
    ci = int(np.floor(px / dg))
    cj = int(np.floor(py / dg))
    # distance from the node to the centre of its own cell bounds the error of
    # the centre-to-centre distances in offdist
    slack = np.hypot(px - (ci + 0.5) * dg, py - (cj + 0.5) * dg)
    reach = int(lmax / dg) + 2
    interior = reach <= ci < nx - reach and reach <= cj < ny - reach
    centre = cj * nx + ci
    best = np.inf
    best_cell = -1
    limit = lmax
    for k in range(offsets.shape[0]):
        # lower bound of this and every later cell's distance; the margin
        # keeps exact ties (rounding of offdist * dg - slack) in the scan
        lower = offdist[k] * dg - slack - 1e-12 * dg
        if lower > limit:
            break
        di = offsets[k, 0]
        dj = offsets[k, 1]
        if interior:
            flat = centre + dj * nx + di
        else:
            i = ci + di
            j = cj + dj
            if i < 0 or j < 0 or i >= nx or j >= ny:
                continue
            flat = j * nx + i
        if flags.flat[flat]:
            continue
        vx = (ci + di + 0.5) * dg - px
        vy = (cj + dj + 0.5) * dg - py
        d = np.sqrt(vx * vx + vy * vy)
        if d > lmax or vx * nrx + vy * nry < d * cos_half:
            continue
        if d < best or (d == best and flat < best_cell):
            best = d
            best_cell = flat
            limit = min(lmax, best)
    return best_cell, best


@kernel
def find_link_turned(
    px, py, onx, ony, nnx, nny, old_cell, flags, dg, offsets, offdist, lmax, cos_half
):
    """The link after the node's normal turned from (onx, ony) to (nnx, nny).

    ``old_cell`` is the link a search with the old normal found; flags have
    only been set since. Every nearer cell in the old sector was flagged then
    and still is, so only cells of the new sector outside the old one can be
    nearer: ``offsets`` must be the edge list (see :func:`direction_offsets`)
    of the old normal's bin. Returns (flat index, distance mm), or (-2, 0.0)
    if the old link is flagged now or outside the new sector (then search
    from scratch).
    """
    ny, nx = flags.shape
    if old_cell < 0 or flags.flat[old_cell]:
        return -2, 0.0
    vx = (old_cell % nx + 0.5) * dg - px
    vy = (old_cell // nx + 0.5) * dg - py
    best = np.sqrt(vx * vx + vy * vy)
    if vx * nnx + vy * nny < best * cos_half:
        return -2, 0.0
    best_cell = old_cell
    ci = int(np.floor(px / dg))
    cj = int(np.floor(py / dg))
    slack = np.hypot(px - (ci + 0.5) * dg, py - (cj + 0.5) * dg)
    for k in range(offsets.shape[0]):
        if offdist[k] * dg - slack - 1e-12 * dg > best:
            break
        i = ci + offsets[k, 0]
        j = cj + offsets[k, 1]
        if i < 0 or j < 0 or i >= nx or j >= ny:
            continue
        flat = j * nx + i
        if flags.flat[flat]:
            continue
        vx = (i + 0.5) * dg - px
        vy = (j + 0.5) * dg - py
        d = np.sqrt(vx * vx + vy * vy)
        if d > lmax or vx * nnx + vy * nny < d * cos_half:
            continue
        if d < best or (d == best and flat < best_cell):
            best = d
            best_cell = flat
    return best_cell, best


@kernel
def find_any_cell(px, py, flags, dg, conc, air, with_beads):
    """Nearest non-full cell outside the air in any direction and at any range,
    and with ``with_beads`` one that holds beads (f (1 - air) > 0).

    The last resort of a deposit whose nodes have no link left, and of a
    withdrawal their links cannot cover, so that beads are never lost nor
    made. Returns the flat index, or -1 if there is none.
    """
    ny, nx = flags.shape
    ci = min(max(int(np.floor(px / dg)), 0), nx - 1)
    cj = min(max(int(np.floor(py / dg)), 0), ny - 1)
    best = np.inf
    best_cell = -1
    for r in range(max(nx, ny)):
        if best < (r - 1) * dg:
            break
        for j in range(cj - r, cj + r + 1):
            if j < 0 or j >= ny:
                continue
            step = 1 if (j == cj - r or j == cj + r) else 2 * r
            for i in range(ci - r, ci + r + 1, max(step, 1)):
                if i < 0 or i >= nx or flags[j, i]:
                    continue
                if with_beads and conc[j, i] * (1.0 - air[j, i]) <= 0.0:
                    continue
                d = np.hypot((i + 0.5) * dg - px, (j + 0.5) * dg - py)
                if d < best:
                    best = d
                    best_cell = j * nx + i
    return best_cell


@kernel
def add_beads(conc, air, flags, touched, flat, mass):
    """Put up to ``mass`` (cell-area units) into cell ``flat``; return the rest."""
    touched[flat >> TOUCH_SHIFT] = 1
    free = 1.0 - air.flat[flat]
    cap = (1.0 - conc.flat[flat]) * free
    if mass >= cap:
        conc.flat[flat] = 1.0
        flags.flat[flat] |= COMPACT
        return mass - cap
    conc.flat[flat] += mass / free
    if conc.flat[flat] >= FULL:
        flags.flat[flat] |= COMPACT
    return 0.0


def initial_flags(conc: np.ndarray, air: np.ndarray) -> np.ndarray:
    """flags of a field: AIR where air >= 1/2, COMPACT where conc >= FULL."""
    flags = (air >= AIR_MASK_FRACTION).astype(np.uint8)  # AIR == 1
    flags[conc >= FULL] |= COMPACT
    return flags


def bead_mass(conc: np.ndarray, air: np.ndarray, dg: float) -> float:
    """Total bead mass (mm^2 of compact packing) of the field."""
    return float(np.sum(conc * (1.0 - air)) * dg * dg)


@njit(cache=True)
def stored_changes(conc, air, reference, touched, last, out):
    """The cells whose fields as a snapshot stores them changed since the
    snapshot before, of those in the runs set in ``touched`` (see
    kernels.state.TOUCH_SHIFT), which are cleared.

    A snapshot stores per cell the change of f from ``reference`` (float32; 0
    where float32 air covers the cell wholly, which then holds no beads), the
    air fraction (float32) and whether f >= FULL (uint8). ``last`` holds the
    fields of the snapshot before (change, air, compact: full-grid arrays) and
    is updated in place; ``out`` (cells uint32, change, air, compact) receives
    the changed cells in row-major order. Returns their count. Every array
    must be C-contiguous (its flat view is written through).
    """
    f_, a_, r_ = conc.reshape(-1), air.reshape(-1), reference.reshape(-1)
    last_change, last_air, last_compact = last
    last_change = last_change.reshape(-1)
    last_air = last_air.reshape(-1)
    last_compact = last_compact.reshape(-1)
    cells, changes, airs, compacts = out
    n = 0
    for run in range(touched.shape[0]):
        if not touched[run]:
            continue
        touched[run] = 0
        for flat in range(run << TOUCH_SHIFT, min((run + 1) << TOUCH_SHIFT, f_.shape[0])):
            a = np.float32(a_[flat])
            f = r_[flat] if a >= 1.0 else f_[flat]
            c = np.float32(f - r_[flat])
            k = np.uint8(1) if f >= FULL else np.uint8(0)
            if c != last_change[flat] or a != last_air[flat] or k != last_compact[flat]:
                last_change[flat], last_air[flat], last_compact[flat] = c, a, k
                cells[n], changes[n], airs[n], compacts[n] = flat, c, a, k
                n += 1
    return n
