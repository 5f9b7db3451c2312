"""One time step of the scheme (SPEC section 4) and the lazy priority queue.

All kernels take the state tuple ``st`` built by :mod:`.simulation`:

    st = (nf, ni, heap, free, cnt, acc, conc, air, flags,
          offsets, offdist, prm, iprm, rng, offstart, ws, wi)

``nf``/``ni``/``heap``/``free``: the chain (see :mod:`.chain`); ``cnt``
(int64) and ``acc`` (float64): counters and running totals (slots C_* and
A_* below); ``conc``/``air``/``flags``: the bead field (see
:mod:`.field`); ``offsets``/``offdist``/``offstart``: the link-search stencil,
one distance-sorted list per normal direction (see
:func:`.field.direction_offsets`); ``prm``
(float64) and ``iprm`` (int64): parameters (slots P_* and I_*); ``rng``: the
xoshiro state; ``ws``/``wi`` (float64/int64): scratch rows (slots W_*), so a
step allocates nothing. Every length is in mm.

Each step does work local to the moved segment: the queue holds a lower bound
of every mobile node's threshold (a node's thickness only grows while its
neighbourhood does not move), and the candidate on top is re-checked before it
is taken, so the argmin is exact without rescanning the chain.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .chain import (
    DIST,
    FREE,
    HPOS,
    KAPPA,
    KEY,
    LINK,
    MOBILE,
    NEXT,
    NOISE,
    NX,
    NY,
    PREV,
    STAGNANT,
    STATE,
    X,
    Y,
    heap_remove,
    heap_set,
)
from .field import AIR, add_beads, find_any_cell, find_link, rasterize_loop, rasterize_triangle
from .laws import threshold
from .rng import uniform
from .spline import curvature_with, evaluate, solve_second_derivatives

# float parameters
(P_SPACING, P_GRID, P_MOVE, P_STRETCH, P_A, P_LMAX, P_COS_HALF, P_LNOISE, P_WIDTH,
 P_HEIGHT, P_MARGIN, P_JANSSEN, P_GRADIENT, P_EX, P_EY) = range(15)
N_PRM = 15
# integer parameters
I_HALF, I_CURVE, I_LAW, I_NOISE_MODE, I_MAX_NEW = range(5)
N_IPRM = 5
# when the thickness noise is drawn
PER_NODE, PER_MOVE, PER_EVALUATION = 0, 1, 2
NOISE_MODES = {"per_node": PER_NODE, "per_move": PER_MOVE, "per_evaluation": PER_EVALUATION}
# counters
(C_STEP, C_HEAD, C_NODES, C_HEAP, C_FREE, C_STOP, C_STAGNANT, C_DEFICIT,
 C_FALLBACK) = range(9)
N_CNT = 9
# running totals: air area (mm^2), perimeter (mm), threshold of the last moved
# node (mm), bead mass moved so far (mm^2)
A_AREA, A_PERIM, A_PMIN, A_MOVED = range(4)
N_ACC = 4
# step results / stop reasons
RUNNING, STOP_EDGE, STOP_STAGNANT, STOP_MAX_STEPS, STOP_MAX_AREA, STOP_SHORT, NEED_GROW = range(7)
STOP_NAMES = {
    RUNNING: "running",
    STOP_EDGE: "edge",
    STOP_STAGNANT: "all_stagnant",
    STOP_MAX_STEPS: "max_steps",
    STOP_MAX_AREA: "max_air_area",
    STOP_SHORT: "chain_too_short",
}
# scratch rows of ws (float64) and wi (int64)
(W_GX, W_GY, W_GWORK) = (0, 1, 2)  # gather + curvature work (8 rows)
W_OX, W_OY, W_NX, W_NY, W_DAREA, W_MASS = 10, 11, 12, 13, 14, 15
W_TARGET = 16  # t, px, py, mx, my of the target spline (5 rows) + work (5 rows)
W_PLACE = 26  # ts, cum, xs, ys of the arc-length table (4 rows)
W_CLIP = 30  # polygon clipping scratch (4 rows)
W_LOOPX, W_LOOPY, W_WINDOW = 34, 35, 36  # swept loop and its coverage window
N_WS, N_WI, WS_WIDTH = 37, 3, 4096
WI_SEG, WI_CELLS, WI_IDS = 0, 1, 2


def scratch() -> tuple[np.ndarray, np.ndarray]:
    """Fresh scratch arrays (ws, wi) for a state tuple."""
    return np.zeros((N_WS, WS_WIDTH)), np.zeros((N_WI, WS_WIDTH), np.int64)


BOUNDARY = 2  # fixed nodes on each side of the moving segment used by the target spline
SAMPLES = 16  # arc-length samples per target-spline interval


# --------------------------------------------------------------------------
# node evaluation


@njit(cache=True, inline="always")
def _gather(nf, ni, node, k, xs, ys):
    """Positions of node and its k neighbours on each side into xs, ys[:2k+1]."""
    xs[k] = nf[node, X]
    ys[k] = nf[node, Y]
    p = node
    q = node
    for r in range(1, k + 1):
        p = ni[p, PREV]
        q = ni[q, NEXT]
        xs[k - r] = nf[p, X]
        ys[k - r] = nf[p, Y]
        xs[k + r] = nf[q, X]
        ys[k + r] = nf[q, Y]


@njit(cache=True, inline="always")
def update_geometry(st, node):
    """Curvature and outward normal of ``node`` from its local spline."""
    nf, ni, ws = st[0], st[1], st[15]
    k = st[12][I_CURVE]
    xs = ws[W_GX]
    ys = ws[W_GY]
    _gather(nf, ni, node, k, xs, ys)
    kappa, tx, ty = curvature_with(xs, ys, 2 * k + 1, k, ws[W_GWORK:W_GWORK + 8])
    nf[node, KAPPA] = kappa
    nf[node, NX] = ty
    nf[node, NY] = -tx


@njit(cache=True, inline="always")
def node_key(st, node):
    """The queue key of a node: its threshold, or a lower bound of it when the
    thickness noise is redrawn at every evaluation."""
    nf, prm, iprm = st[0], st[11], st[12]
    if iprm[I_NOISE_MODE] == PER_EVALUATION:
        thick = nf[node, DIST] - prm[P_LNOISE]
    else:
        thick = nf[node, DIST] + nf[node, NOISE]
    return threshold(iprm[I_LAW], prm[P_A], nf[node, KAPPA], thick, nf[node, X], nf[node, Y],
                     prm[P_JANSSEN], prm[P_GRADIENT], prm[P_EX], prm[P_EY])


@njit(cache=True, inline="always")
def stagnate(st, node):
    """Mark ``node`` stagnant for the rest of the run."""
    nf, ni, heap, cnt = st[0], st[1], st[2], st[4]
    ni[node, STATE] = STAGNANT
    ni[node, LINK] = -1
    heap_remove(heap, nf, ni, cnt, C_HEAP, node)
    cnt[C_STAGNANT] += 1


@njit(cache=True, inline="always")
def search_link(st, node):
    """Find the node's link from scratch; stagnate it if there is none."""
    nf, ni, flags, offsets, offdist, prm, offstart = (st[0], st[1], st[8], st[9], st[10], st[11],
                                                      st[14])
    nx, ny = nf[node, NX], nf[node, NY]
    nbins = offstart.shape[0] - 1
    b = int((np.arctan2(ny, nx) + np.pi) / (2 * np.pi) * nbins) % nbins
    lo, hi = offstart[b], offstart[b + 1]
    cell, dist = find_link(nf[node, X], nf[node, Y], nx, ny, flags, prm[P_GRID], offsets[lo:hi],
                           offdist[lo:hi], prm[P_LMAX], prm[P_COS_HALF])
    if cell < 0:
        stagnate(st, node)
        return False
    ni[node, LINK] = cell
    nf[node, DIST] = dist
    return True


@njit(cache=True, inline="always")
def link_is_current(st, node):
    """True if the stored link is still the node's link.

    Cells only ever fill up or join the air, so a link cell that is still
    neither full nor air is still the nearest candidate (the node's normal has
    not changed, or the node would have been re-evaluated).
    """
    ni, flags = st[1], st[8]
    cell = ni[node, LINK]
    return cell >= 0 and flags.flat[cell] == 0


@njit(cache=True, inline="always")
def evaluate_node(st, node, geometry):
    """Re-evaluate a node (optionally its geometry too) and re-queue it."""
    nf, ni, heap, cnt = st[0], st[1], st[2], st[4]
    if ni[node, STATE] != MOBILE:
        return
    if geometry:
        update_geometry(st, node)
    elif link_is_current(st, node):  # same geometry: a link still free is still nearest
        heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))
        return
    if search_link(st, node):
        heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))


@njit(cache=True, inline="always")
def _still_mobile(st, node):
    """Is ``node`` mobile now? Refreshes a stale link (raising its key)."""
    nf, ni, heap, cnt = st[0], st[1], st[2], st[4]
    if ni[node, STATE] != MOBILE:
        return False
    if link_is_current(st, node):
        return True
    if not search_link(st, node):
        return False
    heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))
    return True


@njit(cache=True, inline="always")
def _eligible(st, node):
    """Whole moving segment (node and I_HALF neighbours each side) mobile?"""
    ni, flags, h = st[1], st[8], st[12][I_HALF]
    flat = flags.ravel()
    p = node
    q = node
    for _ in range(h):
        p = ni[p, PREV]
        q = ni[q, NEXT]
        for r in (p, q):
            if ni[r, STATE] != MOBILE:
                return False
            cell = ni[r, LINK]
            if (cell < 0 or flat[cell] != 0) and not _still_mobile(st, r):
                return False
    return True


# --------------------------------------------------------------------------
# picking the next segment


@njit(cache=True, inline="always")
def _top_is_valid(st):
    """Check the queue's top node; fix its key or drop it if needed.

    Returns the node if its key is exact and its segment mobile, else -1 (the
    queue changed; look again).
    """
    nf, ni, heap, cnt = st[0], st[1], st[2], st[4]
    node = heap[0]
    if not link_is_current(st, node):
        if search_link(st, node):
            heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))
        return -1
    if not _eligible(st, node):
        # a neighbour is stagnant for good: this node can only move again once
        # its neighbourhood moves, which re-queues it
        if ni[node, STATE] == MOBILE and ni[node, HPOS] >= 0:
            heap_remove(heap, nf, ni, cnt, C_HEAP, node)
        return -1
    if heap[0] != node:  # refreshing neighbours reordered the queue
        return -1
    return node


@njit(cache=True)
def pick(st):
    """The centre of the next moving segment and its threshold (SPEC Eq. 6).

    Returns (-1, inf) when no node can move.
    """
    nf, ni, heap, cnt, prm, iprm, rng = st[0], st[1], st[2], st[4], st[11], st[12], st[13]
    if iprm[I_NOISE_MODE] != PER_EVALUATION:
        while cnt[C_HEAP] > 0:
            node = _top_is_valid(st)
            if node >= 0:
                return node, nf[node, KEY]
        return -1, np.inf
    # fresh noise at every evaluation: draw for every node whose lower bound
    # is below the best draw so far; the argmin of the draws is exact
    best = np.inf
    best_node = -1
    held = np.empty(cnt[C_HEAP], np.int64)
    n_held = 0
    while cnt[C_HEAP] > 0 and nf[heap[0], KEY] < best:
        node = _top_is_valid(st)
        if node < 0:
            continue
        noise = prm[P_LNOISE] * (2.0 * uniform(rng) - 1.0)
        p = threshold(iprm[I_LAW], prm[P_A], nf[node, KAPPA], nf[node, DIST] + noise,
                      nf[node, X], nf[node, Y], prm[P_JANSSEN], prm[P_GRADIENT], prm[P_EX],
                      prm[P_EY])
        if p < best:
            best = p
            best_node = node
        heap_remove(heap, nf, ni, cnt, C_HEAP, node)
        if n_held == held.shape[0]:
            bigger = np.empty(2 * n_held + 1, np.int64)
            bigger[:n_held] = held
            held = bigger
        held[n_held] = node
        n_held += 1
    for k in range(n_held):
        node = held[k]
        if ni[node, STATE] == MOBILE:
            heap_set(heap, nf, ni, cnt, C_HEAP, node, nf[node, KEY])
    return best_node, best


# --------------------------------------------------------------------------
# beads


@njit(cache=True)
def deposit(st, nodes, masses, n):
    """Put masses[k] (cell-area units) of beads into the links of nodes[k].

    A full link passes the rest to the node's next link; a node with no link
    left turns stagnant and its rest goes to the other nodes, then, as a last
    resort that keeps mass exact, to the nearest free cell anywhere.
    """
    nf, ni, cnt, conc, air, flags, prm = st[0], st[1], st[4], st[6], st[7], st[8], st[11]
    rest = 0.0
    for sweep in range(2):
        for k in range(n):
            node = nodes[k]
            if sweep == 0:
                m = masses[k]
            else:
                m = rest
                rest = 0.0
            while m > 0.0 and ni[node, STATE] == MOBILE:
                if not link_is_current(st, node) and not search_link(st, node):
                    break
                m = add_beads(conc, air, flags, ni[node, LINK], m)
            rest += m
            if sweep == 1 and rest == 0.0:
                return
    if rest > 0.0:
        cnt[C_FALLBACK] += 1
        node = nodes[0]
        while rest > 0.0:
            cell = find_any_cell(nf[node, X], nf[node, Y], flags, prm[P_GRID])
            if cell < 0:
                return
            rest = add_beads(conc, air, flags, cell, rest)


@njit(cache=True)
def sweep_cells(st, cells, dareas, count, wx, wy, n_new, masses):
    """Apply the air-fraction changes of a step and collect the moved beads.

    The beads of each newly covered cell part go to the nearest new node
    (``masses``, cell-area units); cells the air left keep their
    concentration, so they are refilled from those beads first. Returns
    (bead mass moved, deficit): the deficit, if the air gave back more than
    it took, must be withdrawn elsewhere (:func:`withdraw`).
    """
    conc, air, flags, dg = st[6], st[7], st[8], st[11][P_GRID]
    nx = conc.shape[1]
    taken = 0.0
    needed = 0.0
    for k in range(count):
        cell = cells[k]
        old = air.flat[cell]
        new = min(max(old + dareas[k], 0.0), 1.0)
        dareas[k] = new - old
        if dareas[k] > 0.0:
            m = conc.flat[cell] * dareas[k]
            cx = (cell % nx + 0.5) * dg
            cy = (cell // nx + 0.5) * dg
            best = 0
            bestd = np.inf
            for j in range(n_new):
                d = (wx[j + 1] - cx) ** 2 + (wy[j + 1] - cy) ** 2
                if d < bestd:
                    bestd = d
                    best = j
            masses[best] += m
            taken += m
        elif dareas[k] < 0.0:
            needed -= conc.flat[cell] * dareas[k]
        air.flat[cell] = new
        if new >= 0.5:
            flags.flat[cell] |= AIR
    if needed <= 0.0:
        return taken, 0.0
    if taken >= needed:
        scale = (taken - needed) / taken
        for j in range(n_new):
            masses[j] *= scale
        return taken, 0.0
    for j in range(n_new):
        masses[j] = 0.0
    return taken, needed - taken


@njit(cache=True)
def withdraw(st, nodes, n, mass):
    """Take ``mass`` (cell-area units) from the link cells of ``nodes``.

    Link cells are not compact, so taking beads from them changes no flag and
    no node's link: the queue stays exact. Returns what could not be taken.
    """
    ni, cnt, conc, air = st[1], st[4], st[6], st[7]
    cnt[C_DEFICIT] += 1
    for k in range(n):
        node = nodes[k]
        if mass <= 0.0:
            break
        if ni[node, STATE] != MOBILE or (not link_is_current(st, node)
                                          and not search_link(st, node)):
            continue
        cell = ni[node, LINK]
        have = conc.flat[cell] * (1.0 - air.flat[cell])
        take = min(have, mass)
        conc.flat[cell] = (have - take) / (1.0 - air.flat[cell])
        mass -= take
    return mass


# --------------------------------------------------------------------------
# the step


@njit(cache=True)
def _target_spline(st, seg, ox, oy, no):
    """Knots, values and second derivatives of the five-point target spline."""
    nf, prm, h = st[0], st[11], st[12][I_HALF]
    centre = seg[BOUNDARY + h]
    kbar = 0.0
    for r in range(2 * h + 1):
        kbar += nf[seg[BOUNDARY + r], KAPPA]
    kbar /= 2 * h + 1
    stretch = 1.0 + kbar * prm[P_STRETCH]
    to_centre = 0.0
    total = 0.0
    for r in range(no - 1):
        c = np.hypot(ox[r + 1] - ox[r], oy[r + 1] - oy[r])
        total += c
        if r < h + 1:
            to_centre += c
    first, last = seg[0], seg[seg.shape[0] - 1]
    ws = st[15]
    t = ws[W_TARGET]
    px = ws[W_TARGET + 1]
    py = ws[W_TARGET + 2]
    mx = ws[W_TARGET + 3]
    my = ws[W_TARGET + 4]
    t[0] = 0.0
    t[1] = np.hypot(ox[0] - nf[first, X], oy[0] - nf[first, Y])
    t[2] = t[1] + stretch * to_centre
    t[3] = t[1] + stretch * total
    t[4] = t[3] + np.hypot(nf[last, X] - ox[no - 1], nf[last, Y] - oy[no - 1])
    px[0], py[0] = nf[first, X], nf[first, Y]
    px[1], py[1] = ox[0], oy[0]
    px[2] = nf[centre, X] + prm[P_MOVE] * nf[centre, NX]
    py[2] = nf[centre, Y] + prm[P_MOVE] * nf[centre, NY]
    px[3], py[3] = ox[no - 1], oy[no - 1]
    px[4], py[4] = nf[last, X], nf[last, Y]
    solve_second_derivatives(t, px, py, 5, mx, my, ws[W_TARGET + 5:W_TARGET + 10])
    return t, px, py, mx, my


@njit(cache=True)
def _place_nodes(st, t, px, py, mx, my, wx, wy):
    """Equidistant nodes along the target spline between its knots 1 and 3.

    wx[0], wy[0] and wx[n+1], wy[n+1] are the fixed end nodes; the count n is
    round(S / spacing) - 1 for the spline's arc length S (SPEC step 4).
    """
    prm, iprm = st[11], st[12]
    ns = 2 * SAMPLES
    ws = st[15]
    ts = ws[W_PLACE]
    cum = ws[W_PLACE + 1]
    xs = ws[W_PLACE + 2]
    ys = ws[W_PLACE + 3]
    for q in range(ns + 1):
        j = 1 if q < SAMPLES else 2
        ts[q] = t[1] + (t[2] - t[1]) * q / SAMPLES if q <= SAMPLES else (
            t[2] + (t[3] - t[2]) * (q - SAMPLES) / SAMPLES)
        xs[q] = evaluate(t, px, mx, j, ts[q])[0]
        ys[q] = evaluate(t, py, my, j, ts[q])[0]
        cum[q] = 0.0 if q == 0 else cum[q - 1] + np.hypot(xs[q] - xs[q - 1], ys[q] - ys[q - 1])
    length = cum[ns]
    n = int(np.round(length / prm[P_SPACING])) - 1
    n = min(max(n, 1), iprm[I_MAX_NEW])
    wx[0], wy[0] = px[1], py[1]
    wx[n + 1], wy[n + 1] = px[3], py[3]
    q = 0
    for j in range(1, n + 1):
        target = length * j / (n + 1)
        while cum[q + 1] < target:
            q += 1
        f = (target - cum[q]) / (cum[q + 1] - cum[q])
        s = ts[q] + f * (ts[q + 1] - ts[q])
        interval = 1 if s < t[2] else 2
        wx[j] = evaluate(t, px, mx, interval, s)[0]
        wy[j] = evaluate(t, py, my, interval, s)[0]
    return n


@njit(cache=True)
def _rasterize_sweep(st, ox, oy, no, wx, wy, nw, cells, dareas):
    """Per-cell change of the air fraction between the old and the new path.

    The closed loop "new path, then old path reversed" has signed area equal
    to the change of the air area, and its signed coverage of each cell is the
    change of that cell's air fraction. Returns (cell count, signed area mm^2).
    """
    conc, dg, ws = st[6], st[11][P_GRID], st[15]
    ny, nx = conc.shape
    lx = ws[W_LOOPX]
    ly = ws[W_LOOPY]
    n = 0
    for b in range(nw):
        lx[n], ly[n] = wx[b], wy[b]
        n += 1
    for a in range(no - 2, 0, -1):
        lx[n], ly[n] = ox[a], oy[a]
        n += 1
    area = 0.0
    px, py = lx[n - 1], ly[n - 1]
    for k in range(n):
        area += px * ly[k] - lx[k] * py
        px, py = lx[k], ly[k]
    count = rasterize_loop(lx, ly, n, dg, nx, ny, cells, dareas, 0, ws[W_WINDOW])
    if count >= 0:
        return count, 0.5 * area
    # a loop too large for the window: a strip of triangles, clipped per cell
    clip = ws[W_CLIP:W_CLIP + 4]
    a = 0
    b = 0
    count = 0
    while a < no - 1 or b < nw - 1:
        if b == nw - 1 or (a < no - 1 and (a + 1) * (nw - 1) <= (b + 1) * (no - 1)):
            x0, y0, x1, y1, x2, y2 = wx[b], wy[b], ox[a + 1], oy[a + 1], ox[a], oy[a]
            a += 1
        else:
            x0, y0, x1, y1, x2, y2 = wx[b], wy[b], wx[b + 1], wy[b + 1], ox[a], oy[a]
            b += 1
        count = rasterize_triangle(x0, y0, x1, y1, x2, y2, dg, nx, ny, cells, dareas, count,
                                   clip)
    return count, 0.5 * area


@njit(cache=True)
def _relink(st, seg, wx, wy, n):
    """Replace the moving nodes by the n new ones; returns their ids."""
    nf, ni, heap, free, cnt, iprm, rng = st[0], st[1], st[2], st[3], st[4], st[12], st[13]
    h = iprm[I_HALF]
    moving = 2 * h + 1
    ids = st[16][WI_IDS, :n]
    for j in range(n):
        if j < moving:
            ids[j] = seg[BOUNDARY + j]
            fresh = iprm[I_NOISE_MODE] == PER_MOVE
        else:
            cnt[C_FREE] -= 1
            ids[j] = free[cnt[C_FREE]]
            fresh = iprm[I_NOISE_MODE] != PER_EVALUATION
        node = ids[j]
        if fresh:
            nf[node, NOISE] = st[11][P_LNOISE] * (2.0 * uniform(rng) - 1.0)
        nf[node, X] = wx[j + 1]
        nf[node, Y] = wy[j + 1]
        ni[node, STATE] = MOBILE
        ni[node, LINK] = -1
    for j in range(n, moving):
        node = seg[BOUNDARY + j]
        heap_remove(heap, nf, ni, cnt, C_HEAP, node)
        ni[node, STATE] = FREE
        ni[node, LINK] = -1
        free[cnt[C_FREE]] = node
        cnt[C_FREE] += 1
        if cnt[C_HEAD] == node:
            cnt[C_HEAD] = seg[BOUNDARY - 1]
    prev = seg[BOUNDARY - 1]
    for j in range(n):
        ni[prev, NEXT] = ids[j]
        ni[ids[j], PREV] = prev
        prev = ids[j]
    ni[prev, NEXT] = seg[BOUNDARY + moving]
    ni[seg[BOUNDARY + moving], PREV] = prev
    cnt[C_NODES] += n - moving
    return ids


@njit(cache=True)
def step(st):
    """Advance the interface by one segment move; returns a step result code."""
    nf, ni, cnt, acc, prm, iprm = st[0], st[1], st[4], st[5], st[11], st[12]
    h = iprm[I_HALF]
    half = h + BOUNDARY
    if cnt[C_NODES] < 2 * half + 3:
        cnt[C_STOP] = STOP_SHORT
        return STOP_SHORT
    if cnt[C_FREE] < iprm[I_MAX_NEW]:
        return NEED_GROW
    centre, pmin = pick(st)
    if centre < 0:
        cnt[C_STOP] = STOP_STAGNANT
        return STOP_STAGNANT
    ws, wi = st[15], st[16]
    # the segment i-5 .. i+5
    seg = wi[WI_SEG, :2 * half + 1]
    seg[half] = centre
    for r in range(1, half + 1):
        seg[half - r] = ni[seg[half - r + 1], PREV]
        seg[half + r] = ni[seg[half + r - 1], NEXT]
    # old path: fixed node, the 2h+1 moving nodes, fixed node
    no = 2 * h + 3
    ox = ws[W_OX]
    oy = ws[W_OY]
    for r in range(no):
        ox[r] = nf[seg[BOUNDARY - 1 + r], X]
        oy[r] = nf[seg[BOUNDARY - 1 + r], Y]
    t, px, py, mx, my = _target_spline(st, seg, ox, oy, no)
    wx = ws[W_NX]
    wy = ws[W_NY]
    n = _place_nodes(st, t, px, py, mx, my, wx, wy)
    nw = n + 2
    # beads swept by the air
    cells = wi[WI_CELLS]
    dareas = ws[W_DAREA]
    count, darea = _rasterize_sweep(st, ox, oy, no, wx, wy, nw, cells, dareas)
    masses = ws[W_MASS, :n]
    masses[:] = 0.0
    moved, deficit = sweep_cells(st, cells, dareas, count, wx, wy, n, masses)
    old_length = 0.0
    for r in range(no - 1):
        old_length += np.hypot(ox[r + 1] - ox[r], oy[r + 1] - oy[r])
    new_length = 0.0
    for r in range(nw - 1):
        new_length += np.hypot(wx[r + 1] - wx[r], wy[r + 1] - wy[r])
    ids = _relink(st, seg, wx, wy, n)
    for j in range(n):
        update_geometry(st, ids[j])
    deposit(st, ids, masses, n)
    if deficit > 0.0:
        withdraw(st, ids, n, deficit)
    # re-evaluate the new nodes and every node whose spline they touch
    for j in range(n):
        evaluate_node(st, ids[j], False)
    p = seg[BOUNDARY - 1]
    q = seg[BOUNDARY + 2 * h + 1]
    for _ in range(iprm[I_CURVE]):
        evaluate_node(st, p, True)
        evaluate_node(st, q, True)
        p = ni[p, PREV]
        q = ni[q, NEXT]
    acc[A_AREA] += darea
    acc[A_PERIM] += new_length - old_length
    acc[A_PMIN] = pmin
    acc[A_MOVED] += moved * prm[P_GRID] * prm[P_GRID]
    cnt[C_STEP] += 1
    if _reached_edge(st, ids, n):
        cnt[C_STOP] = STOP_EDGE
        return STOP_EDGE
    return RUNNING


@njit(cache=True)
def _reached_edge(st, ids, n):
    """Has the air, or the compact front ahead of it, reached the domain edge?

    True if a new node is within P_MARGIN of the edge or its link cell (the
    outer boundary of its front) lies in the outermost ring of cells.
    """
    nf, ni, conc, prm = st[0], st[1], st[6], st[11]
    ny, nx = conc.shape
    margin = prm[P_MARGIN]
    for j in range(n):
        x = nf[ids[j], X]
        y = nf[ids[j], Y]
        if x < margin or y < margin or x > prm[P_WIDTH] - margin or y > prm[P_HEIGHT] - margin:
            return True
        cell = ni[ids[j], LINK]
        if cell >= 0:
            ci = cell % nx
            cj = cell // nx
            if ci == 0 or cj == 0 or ci == nx - 1 or cj == ny - 1:
                return True
    return False


@njit(cache=True)
def run_steps(st, max_steps, max_area):
    """Step until a stop condition, ``max_steps`` total steps or ``max_area``
    mm^2 of air (<= 0: no limit); returns the result code."""
    cnt, acc = st[4], st[5]
    while cnt[C_STEP] < max_steps:
        if max_area > 0.0 and acc[A_AREA] >= max_area:
            return STOP_MAX_AREA
        code = step(st)
        if code != RUNNING:
            return code
    return STOP_MAX_STEPS


@njit(cache=True)
def initialize(st, ids, masses):
    """Geometry, initial front (beads of the initial air deposited) and queue."""
    n = ids.shape[0]
    for k in range(n):
        update_geometry(st, ids[k])
    deposit(st, ids, masses, n)
    for k in range(n):
        evaluate_node(st, ids[k], False)


# columns of the per-step record: step, air area (mm^2), perimeter (mm),
# threshold of the moved node p_min (mm), nodes, stagnant nodes
SERIES = ("step", "air_area_mm2", "perimeter_mm", "p_min_mm", "nodes", "stagnant_nodes")
RECORD_FULL = 100  # run_recorded result: the record buffer is full, call again


@njit(cache=True)
def record_row(st, record, row):
    cnt, acc = st[4], st[5]
    record[row, 0] = cnt[C_STEP]
    record[row, 1] = acc[A_AREA]
    record[row, 2] = acc[A_PERIM]
    record[row, 3] = acc[A_PMIN]
    record[row, 4] = cnt[C_NODES]
    record[row, 5] = cnt[C_STAGNANT]


@njit(cache=True)
def run_recorded(st, max_steps, max_area, record, every):
    """:func:`run_steps` that writes a row of ``record`` (columns SERIES) after
    every ``every``-th step and after the last one.

    Returns (result code, rows written); RECORD_FULL when ``record`` filled up.
    """
    cnt, acc = st[4], st[5]
    rows = 0
    while cnt[C_STEP] < max_steps:
        if max_area > 0.0 and acc[A_AREA] >= max_area:
            return STOP_MAX_AREA, rows
        if rows == record.shape[0]:
            return RECORD_FULL, rows
        code = step(st)
        if code == NEED_GROW:
            return code, rows
        if code != RUNNING or cnt[C_STEP] % every == 0:
            record_row(st, record, rows)
            rows += 1
        if code != RUNNING:
            return code, rows
    return STOP_MAX_STEPS, rows
