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
from .field import (
    AIR,
    MAX_TURN,
    add_beads,
    find_any_cell,
    find_link,
    find_link_turned,
    rasterize_loop,
    rasterize_triangle,
)
from .jit import kernel
from .laws import threshold
from .rng import uniform
from .spline import curvature_with, evaluate, lsq_curvature_with, solve_second_derivatives

# float parameters
(P_SPACING, P_GRID, P_MOVE, P_STRETCH, P_A, P_LMAX, P_COS_HALF, P_LNOISE, P_WIDTH,
 P_HEIGHT, P_MARGIN, P_JANSSEN, P_GRADIENT, P_EX, P_EY, P_FRONT_STRETCH,
 P_STRETCH_START) = range(17)
N_PRM = 17  # P_STRETCH_START: 0 = unset (checkpoints of 16 entries predate it);
# P_FRONT_STRETCH: 0 no stretched front, 1 passed on L per length, 2 the annulus's excess
# integer parameters
(I_HALF, I_CURVE, I_LAW, I_NOISE_MODE, I_MAX_NEW, I_STOP_WALLS, I_DEPOSIT, I_PINNED,
 I_MOBILE_HALF, I_CURVE_FIT, I_EDGE_AIR) = range(11)
N_IPRM = 11  # I_STOP_WALLS: bit w set if reaching wall w ends the run; I_PINNED: 1 if the
# end nodes of an open chain stay where they are; I_MOBILE_HALF: the nodes on each side
# of the centre that must be mobile for a segment to move (checkpoints of 8 predate it);
# I_CURVE_FIT: 1 if curvature and normal come from the least-squares cubic (checkpoints
# of 9 predate it); I_EDGE_AIR: 1 if only the air, not its front, reaching a stop wall
# ends the run (checkpoints of 10 predate it)
# when the thickness noise is drawn
PER_NODE, PER_MOVE, PER_EVALUATION, PER_UPDATE = 0, 1, 2, 3
NOISE_MODES = {"per_node": PER_NODE, "per_move": PER_MOVE, "per_evaluation": PER_EVALUATION,
               "per_update": PER_UPDATE}
# where a node's swept beads go: its link, or the free cells of its wedge
TO_LINK, TO_WEDGE, TO_WEDGE_FRONT = 0, 1, 2
DEPOSITS = {"link": TO_LINK, "wedge": TO_WEDGE, "wedge_front": TO_WEDGE_FRONT}
# counters
(C_STEP, C_HEAD, C_NODES, C_HEAP, C_FREE, C_STOP, C_STAGNANT, C_DEFICIT,
 C_FALLBACK, C_TAIL, C_WALL_HEAD, C_WALL_TAIL, C_REJECTED, C_EDGE, C_CENSUS,
 C_POCKETS_PEAK) = range(16)
N_CNT = 16  # C_EDGE: the step at which the air or its front first reached a stop wall
# (0: not yet; checkpoints of 13 predate it); C_CENSUS: the last whole percent of the
# cell's area at which the air's pockets were counted, C_POCKETS_PEAK the most counted
# (Simulation; checkpoints of 14 predate them)
# walls: x = 0, x = W, y = 0, y = H; an open chain's ends lie on walls
LEFT, RIGHT, BOTTOM, TOP = 0, 1, 2, 3
# running totals: air area (mm^2), perimeter (mm), threshold of the last moved
# node (mm), bead mass moved so far (mm^2)
A_AREA, A_PERIM, A_PMIN, A_MOVED, A_EDGE_AREA, A_EDGE_PERIM, A_PEAK_AREA = range(7)
N_ACC = 7  # A_EDGE_*: air area and perimeter at step C_EDGE (checkpoints of 4 predate them);
# A_PEAK_AREA: the air area at the count of C_POCKETS_PEAK (checkpoints of 6 predate it)
# what a step's new nodes reached (_reached_edge)
NO_EDGE, FRONT_AT_EDGE, AIR_AT_EDGE = 0, 1, 2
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
N_WS, N_WI, WS_WIDTH = 37, 5, 4096
WI_SEG, WI_CELLS, WI_IDS, WI_MOVING, WI_GATHER = 0, 1, 2, 3, 4


def scratch() -> tuple[np.ndarray, np.ndarray]:
    """Fresh scratch arrays (ws, wi) for a state tuple."""
    return np.zeros((N_WS, WS_WIDTH)), np.zeros((N_WI, WS_WIDTH), np.int64)


COS_MAX_TURN = float(np.cos(MAX_TURN))
BOUNDARY = 2  # fixed nodes on each side of the moving segment used by the target spline
SAMPLES = 16  # arc-length samples per target-spline interval


# --------------------------------------------------------------------------
# node evaluation


@njit(cache=True, inline="always")
def wall_distance(x, y, wall, width, height):
    """Signed distance (mm) of (x, y) from a wall, positive inside the domain."""
    if wall == LEFT:
        return x
    if wall == RIGHT:
        return width - x
    if wall == BOTTOM:
        return y
    return height - y


@njit(cache=True, inline="always")
def _mirror(x, y, wall, width, height):
    if wall == LEFT:
        return -x, y
    if wall == RIGHT:
        return 2.0 * width - x, y
    if wall == BOTTOM:
        return x, -y
    return x, 2.0 * height - y


@njit(cache=True, inline="always")
def _gather(nf, ni, cnt, prm, node, k, xs, ys):
    """Positions of node and its k neighbours on each side into xs, ys[:2k+1],
    continued past an end of an open chain by its mirror image (see walk)."""
    xs[k] = nf[node, X]
    ys[k] = nf[node, Y]
    p = node
    q = node
    back = k
    ahead = k
    for r in range(1, k + 1):
        if back == k:
            p = ni[p, PREV]
            if p < 0:
                back = r - 1
            else:
                xs[k - r] = nf[p, X]
                ys[k - r] = nf[p, Y]
        if ahead == k:
            q = ni[q, NEXT]
            if q < 0:
                ahead = r - 1
            else:
                xs[k + r] = nf[q, X]
                ys[k + r] = nf[q, Y]
    if back < k or ahead < k:
        _fill_mirrors(cnt, prm, k, back, ahead, xs, ys)


@kernel
def _fill_mirrors(cnt, prm, k, back, ahead, xs, ys):
    for r in range(back + 1, k + 1):  # offset -r mirrors offset r - 2 back
        src = k - 2 * back + r
        xs[k - r], ys[k - r] = _mirror(xs[src], ys[src], cnt[C_WALL_HEAD], prm[P_WIDTH],
                                       prm[P_HEIGHT])
    for r in range(ahead + 1, k + 1):
        src = k + 2 * ahead - r
        xs[k + r], ys[k + r] = _mirror(xs[src], ys[src], cnt[C_WALL_TAIL], prm[P_WIDTH],
                                       prm[P_HEIGHT])


@kernel
def walk(nf, ni, cnt, prm, node, k, ids, xs, ys):
    """Node ``node`` and k neighbours on each side, ids[:2k+1] and positions.

    Past an end of an open chain the chain continues as its mirror image in
    the end's wall (id -1): the interface meets a wall at a right angle and
    its curvature and normal near the wall are those of the mirrored curve.
    """
    _gather(nf, ni, cnt, prm, node, k, xs, ys)
    ids[k] = node
    p = node
    q = node
    for r in range(1, k + 1):
        p = ni[p, PREV] if p >= 0 else -1
        q = ni[q, NEXT] if q >= 0 else -1
        ids[k - r] = p
        ids[k + r] = q


@njit(cache=True, inline="always")
def update_geometry(st, node):
    """Curvature and outward normal of ``node`` from its local spline (with
    the chain's mirror images near an end of an open chain)."""
    nf, ni, ws = st[0], st[1], st[15]
    k = st[12][I_CURVE]
    xs = ws[W_GX]
    ys = ws[W_GY]
    _gather(nf, ni, st[4], st[11], node, k, xs, ys)
    if st[12][I_CURVE_FIT] == 1:
        kappa, tx, ty = lsq_curvature_with(xs, ys, 2 * k + 1, k, ws[W_GWORK:W_GWORK + 8])
    else:
        kappa, tx, ty = curvature_with(xs, ys, 2 * k + 1, k, ws[W_GWORK:W_GWORK + 8])
    nf[node, KAPPA] = kappa
    nf[node, NX] = ty
    nf[node, NY] = -tx


@njit(cache=True, inline="always")
def node_key(st, node):
    """The queue key of a node: its threshold, or a lower bound of it when the
    thickness noise is redrawn at every evaluation. With noise drawn per
    update, every call draws the node's noise anew and stores it."""
    nf, prm, iprm = st[0], st[11], st[12]
    if iprm[I_NOISE_MODE] == PER_EVALUATION:
        thick = nf[node, DIST] - prm[P_LNOISE]
    else:
        if iprm[I_NOISE_MODE] == PER_UPDATE:
            nf[node, NOISE] = prm[P_LNOISE] * (2.0 * uniform(st[13]) - 1.0)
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
def _bin(nx, ny, offstart):
    """Direction bin of a normal (see field.direction_offsets)."""
    nbins = (offstart.shape[0] - 1) // 2
    return int((np.arctan2(ny, nx) + np.pi) / (2 * np.pi) * nbins) % nbins


@njit(cache=True, inline="always")
def search_link(st, node):
    """Find the node's link from scratch and re-queue the node with its new
    threshold (a current link must come with its exact key: the queue takes
    such a key as exact); stagnate it if there is none."""
    if not _find_link(st, node):
        return False
    heap_set(st[2], st[0], st[1], st[4], C_HEAP, node, node_key(st, node))
    return True


@njit(cache=True, inline="always")
def _find_link(st, node):
    """Find and store the node's link, without re-queueing it (only for a node
    re-queued later in the same step); stagnate it if there is none."""
    nf, ni, flags, offsets, offdist, prm, offstart = (st[0], st[1], st[8], st[9], st[10], st[11],
                                                      st[14])
    nx, ny = nf[node, NX], nf[node, NY]
    b = _bin(nx, ny, offstart)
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
        onx, ony = nf[node, NX], nf[node, NY]
        update_geometry(st, node)
        if _turned_link(st, node, onx, ony):
            heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))
            return
    elif link_is_current(st, node):  # same geometry: a link still free is still nearest
        heap_set(heap, nf, ni, cnt, C_HEAP, node, node_key(st, node))
        return
    search_link(st, node)


@kernel
def _turned_link(st, node, onx, ony):
    """Update the link of a node whose normal turned a little from (onx, ony)
    by scanning only the edge of its sector; False if a full search is needed."""
    nf, ni, flags, offsets, offdist, prm, offstart = (st[0], st[1], st[8], st[9], st[10], st[11],
                                                      st[14])
    nnx, nny = nf[node, NX], nf[node, NY]
    if ni[node, LINK] < 0 or onx * nnx + ony * nny < COS_MAX_TURN:
        return False
    b = (offstart.shape[0] - 1) // 2 + _bin(onx, ony, offstart)
    lo, hi = offstart[b], offstart[b + 1]
    cell, dist = find_link_turned(nf[node, X], nf[node, Y], onx, ony, nnx, nny, ni[node, LINK],
                                  flags, prm[P_GRID], offsets[lo:hi], offdist[lo:hi],
                                  prm[P_LMAX], prm[P_COS_HALF])
    if cell < 0:
        return False
    ni[node, LINK] = cell
    nf[node, DIST] = dist
    return True


@njit(cache=True, inline="always")
def _still_mobile(st, node):
    """Is ``node`` mobile now? Refreshes a stale link (raising its key)."""
    ni = st[1]
    if ni[node, STATE] != MOBILE:
        return False
    if link_is_current(st, node):
        return True
    return search_link(st, node)


@njit(cache=True, inline="always")
def _eligible(st, node):
    """Are the node and its I_MOBILE_HALF neighbours on each side mobile (the
    paper: the whole moving segment, I_HALF on each side)?

    With pinned end nodes, no segment whose target spline reaches an end of
    the chain (I_HALF + BOUNDARY nodes each side) may move.
    """
    ni, flags, h = st[1], st[8], st[12][I_MOBILE_HALF]
    if st[12][I_PINNED]:
        p = node
        q = node
        for _ in range(st[12][I_HALF] + BOUNDARY):
            p = ni[p, PREV] if p >= 0 else -1
            q = ni[q, NEXT] if q >= 0 else -1
            if p < 0 or q < 0:
                return False
    p = node
    q = node
    for _ in range(h):
        p = ni[p, PREV] if p >= 0 else -1
        q = ni[q, NEXT] if q >= 0 else -1
        for r in (p, q):
            if r < 0:  # past an end: the mirror image of nodes checked on the other side
                continue
            if ni[r, STATE] != MOBILE:
                return False
            cell = ni[r, LINK]
            if (cell < 0 or flags.flat[cell] != 0) and not _still_mobile(st, r):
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
        search_link(st, node)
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


@kernel
def deposit(st, nodes, masses, n):
    """Put masses[k] (cell-area units) of beads into the front ahead of nodes[k].

    With a wedge deposit the beads first fill the node's wedge (see
    :func:`_deposit_in_wedge`); the rest, or all of it with the link deposit,
    goes to the node's link, a full link passing the rest to the next one. A
    node with no link left turns stagnant and its rest goes to the other
    nodes, then, as a last resort that keeps mass exact, to the nearest free
    cell anywhere.
    """
    nf, ni, cnt, conc, air, flags, prm = st[0], st[1], st[4], st[6], st[7], st[8], st[11]
    if st[12][I_DEPOSIT] != TO_LINK:
        for k in range(n):
            if ni[nodes[k], STATE] == MOBILE:
                masses[k] = _deposit_in_wedge(st, nodes[k], masses[k])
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


@njit(cache=True, inline="always")
def _wedge_edge(st, node, other, twin):
    """A side of the node's wedge: the line through (ax, ay) half-way to
    ``other`` along the two nodes' mean normal, as (ax, ay, ex, ey) with
    (ex, ey) the unit vector across the line towards the node. ``other`` < 0
    (an end of an open chain): the mirror image of ``twin``."""
    nf = st[0]
    x, y, ux, uy = nf[node, X], nf[node, Y], nf[node, NX], nf[node, NY]
    if other >= 0:
        ox, oy = nf[other, X], nf[other, Y]
        dx, dy = nf[other, NX] + ux, nf[other, NY] + uy
    else:
        ox, oy = 2.0 * x - nf[twin, X], 2.0 * y - nf[twin, Y]
        dx, dy = ux, uy
    ax, ay = 0.5 * (x + ox), 0.5 * (y + oy)
    norm = np.hypot(dx, dy)
    ex, ey = -dy / norm, dx / norm
    if ex * (x - ax) + ey * (y - ay) < 0.0:
        ex, ey = -ex, -ey
    return ax, ay, ex, ey


@kernel
def _deposit_in_wedge(st, node, m):
    """Put ``m`` (cell-area units) of beads into the free cells of the node's
    wedge within L_max and the link sector, nearest first (by distance from
    the centre of the node's cell, as the stencil is sorted); return the rest.
    A node's link distance is found for its present normal (a moved node,
    which has no link yet, gets it first), and cells only fill, so no free
    cell of its sector is nearer: the scan starts at the first stencil entry
    that can be that far, which changes nothing but the time a thick front
    costs.

    The wedge is bounded by the lines that leave the points half-way to the
    two neighbours along their mean normals: the part of the front that the
    node pushes along its normal (the front element of the paper's Eq. 10).
    Where the normals converge (a concave front) the wedge closes; its part
    narrower than half a cell is left out, so the rest goes to the node's
    link and fills the corner evenly instead of growing a spike of single
    cells towards the focus. With ``wedge_front`` the wedge takes beads only
    out to the node's front thickness (its link distance) plus one cell: a
    node whose own wedge is filled deeper than the front beside it (which
    sets its L) passes the rest to its link instead of growing a spike.
    """
    nf, ni, conc, air, flags, offsets, offdist, prm, offstart = (
        st[0], st[1], st[6], st[7], st[8], st[9], st[10], st[11], st[14])
    prev, nxt = ni[node, PREV], ni[node, NEXT]
    ax, ay, aex, aey = _wedge_edge(st, node, prev, nxt)
    bx, by, bex, bey = _wedge_edge(st, node, nxt, prev)
    x, y, ux, uy = nf[node, X], nf[node, Y], nf[node, NX], nf[node, NY]
    dg, lmax, cos_half = prm[P_GRID], prm[P_LMAX], prm[P_COS_HALF]
    wedge_front = st[12][I_DEPOSIT] == TO_WEDGE_FRONT
    if ni[node, LINK] < 0:  # a moved node: the end of its step re-queues it
        if not _find_link(st, node):
            return m  # no link: the node is stagnant, the caller passes m on
    elif wedge_front and not link_is_current(st, node) and not search_link(st, node):
        return m
    if wedge_front:
        lmax = min(lmax, nf[node, DIST] + dg)
    ny, nx = flags.shape
    ci = int(np.floor(x / dg))
    cj = int(np.floor(y / dg))
    slack = np.hypot(x - (ci + 0.5) * dg, y - (cj + 0.5) * dg)
    b = _bin(ux, uy, offstart)
    # entries nearer than this (centre distance + slack < link distance) are
    # full or outside the sector; the margin keeps rounding ties in the scan
    lo, hi = offstart[b], offstart[b + 1]
    skip = (nf[node, DIST] - slack) / dg - 1e-9
    for k in range(lo + np.searchsorted(offdist[lo:hi], skip), hi):
        if offdist[k] * dg - slack > lmax:
            break
        i = ci + offsets[k, 0]
        j = cj + offsets[k, 1]
        if i < 0 or j < 0 or i >= nx or j >= ny or flags[j, i]:
            continue
        vx = (i + 0.5) * dg - x
        vy = (j + 0.5) * dg - y
        d = np.sqrt(vx * vx + vy * vy)
        if d > lmax or vx * ux + vy * uy < d * cos_half:
            continue
        da = aex * (vx + x - ax) + aey * (vy + y - ay)
        db = bex * (vx + x - bx) + bey * (vy + y - by)
        if da < 0.0 or db < 0.0 or da + db < 0.5 * dg:
            continue
        m = add_beads(conc, air, flags, j * nx + i, m)
        if m <= 0.0:
            return 0.0
    return m


@kernel
def _from_middle(st, ids, n, side, p):
    """Chain length (mm) from the middle new node ids[n // 2] to node ``p``
    just beyond the moved stretch on ``side`` (0: before it), or to the
    stretch's end node if ``p`` < 0 (a wall)."""
    nf = st[0]
    d = 0.0
    j = n // 2
    last = 0 if side == 0 else n - 1
    way = -1 if side == 0 else 1
    while j != last:
        a, b = ids[j], ids[j + way]
        d += np.hypot(nf[b, X] - nf[a, X], nf[b, Y] - nf[a, Y])
        j += way
    if p >= 0:
        d += np.hypot(nf[p, X] - nf[ids[last], X], nf[p, Y] - nf[ids[last], Y])
    return d


@kernel
def _shed_stretched_front(st, ids, masses, n, before, after, stretched, reach):
    """Move the beads of a front stretched along the interface to its sides.

    A move that lengthens the interface by dl stretches the front ahead of
    it (mean thickness L) as the paper's Eq. 10 does at a finger tip: the
    front area L dl (``stretched``, cell-area units) leaves the moved stretch
    ids[:n] for the nodes within ``reach`` (mm of chain, at least one node)
    on either side, beyond the moved stretch or, if the stretch-start
    parameter is set, beyond that chain distance from the stretch's middle
    node, whichever is farther. Taken from the new nodes' beads in
    proportion (at most 90 % of them) and given in equal parts to those
    nodes' fronts; no cell is emptied, so the flags stay monotone. At a wall
    the chain continues as its mirror image, so a walk that reaches an end
    node turns back along the chain (the mirror's share comes back to the
    nodes it mirrors).
    """
    nf, ni, wi, ws = st[0], st[1], st[16], st[15]
    total = 0.0
    for j in range(n):
        total += masses[j]
    shed = min(stretched, 0.9 * total)
    if shed <= 0.0:
        return
    sides = wi[WI_CELLS]  # free once the sweep is applied
    ns = 0
    start = st[11][P_STRETCH_START]
    for side in range(2):
        way = PREV if side == 0 else NEXT
        p = before if side == 0 else after
        turned = False
        walked = 0.0
        skip = 0.0  # chain length to pass before the receivers begin
        if start > 0.0:
            skip = max(0.0, start - _from_middle(st, ids, n, side, p))
        if p < 0:  # the moved stretch ends on a wall: continue in its mirror image
            end = ids[0] if side == 0 else ids[n - 1]
            way = NEXT if side == 0 else PREV
            turned = True
            p = ni[end, way]
            if p >= 0:
                walked = np.hypot(nf[p, X] - nf[end, X], nf[p, Y] - nf[end, Y])
        first = ns
        while p >= 0 and ns < sides.shape[0]:
            if walked >= skip + reach and ns > first:
                break
            if walked >= skip:
                sides[ns] = p
                ns += 1
            q = ni[p, way]
            if q < 0 and not turned:  # an end node on a wall: back along the mirror
                way = NEXT if way == PREV else PREV
                turned = True
                q = ni[p, way]
            if q >= 0:
                walked += np.hypot(nf[q, X] - nf[p, X], nf[q, Y] - nf[p, Y])
            p = q
    if ns == 0:
        return
    for j in range(n):
        masses[j] -= shed * masses[j] / total
    share = ws[W_DAREA]  # free once the sweep is applied
    for j in range(ns):
        share[j] = shed / ns
    deposit(st, sides, share, ns)


@kernel
def sweep_cells(st, cells, dareas, count, wx, wy, first, n_new, masses):
    """Apply the air-fraction changes of a step and collect the moved beads.

    The beads of each newly covered cell part go to the nearest new node
    (at (wx, wy)[first:first + n_new]; ``masses``, cell-area units); cells the air left keep their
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
                d = (wx[first + j] - cx) ** 2 + (wy[first + j] - cy) ** 2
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


@kernel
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


@kernel
def _target_spline(st, sid, sx, sy):
    """Knots, values and second derivatives of the five-point target spline,
    into ws[W_TARGET:W_TARGET + 5] (t, px, py, mx, my).

    sid, sx, sy: the segment i-5 .. i+5 (ids, -1 for mirror images, and
    positions). The spline runs through i-5, i-4, the centre moved by P_MOVE
    along its normal, i+4 and i+5, with the old chord lengths as parameters
    and the span i-4 .. i+4 stretched by 1 + kbar * P_STRETCH (paper Eq. 7).
    """
    nf, prm, h = st[0], st[11], st[12][I_HALF]
    half = h + BOUNDARY
    centre = sid[half]
    kbar = 0.0
    for r in range(half - h, half + h + 1):
        kbar += nf[sid[r] if sid[r] >= 0 else centre, KAPPA]
    kbar /= 2 * h + 1
    stretch = 1.0 + kbar * prm[P_STRETCH]
    to_centre = 0.0
    total = 0.0
    for r in range(half - h - 1, half + h + 1):
        c = np.sqrt((sx[r + 1] - sx[r]) ** 2 + (sy[r + 1] - sy[r]) ** 2)
        total += c
        if r < half:
            to_centre += c
    ws = st[15]
    t = ws[W_TARGET]
    px = ws[W_TARGET + 1]
    py = ws[W_TARGET + 2]
    mx = ws[W_TARGET + 3]
    my = ws[W_TARGET + 4]
    last = 2 * half
    t[0] = 0.0
    t[1] = np.sqrt((sx[1] - sx[0]) ** 2 + (sy[1] - sy[0]) ** 2)
    t[2] = t[1] + stretch * to_centre
    t[3] = t[1] + stretch * total
    t[4] = t[3] + np.sqrt((sx[last] - sx[last - 1]) ** 2 + (sy[last] - sy[last - 1]) ** 2)
    px[0], py[0] = sx[0], sy[0]
    px[1], py[1] = sx[1], sy[1]
    px[2] = sx[half] + prm[P_MOVE] * nf[centre, NX]
    py[2] = sy[half] + prm[P_MOVE] * nf[centre, NY]
    px[3], py[3] = sx[last - 1], sy[last - 1]
    px[4], py[4] = sx[last], sy[last]
    solve_second_derivatives(t, px, py, 5, mx, my, ws[W_TARGET + 5:W_TARGET + 10])


@kernel
def _place_nodes(st, wx, wy):
    """Equidistant nodes along the target spline between its knots 1 and 3.

    wx[0], wy[0] and wx[n+1], wy[n+1] are the fixed end nodes; the count n is
    round(S / spacing) - 1 for the spline's arc length S (SPEC step 4).
    """
    prm, iprm = st[11], st[12]
    ns = 2 * SAMPLES
    ws = st[15]
    t = ws[W_TARGET]
    px = ws[W_TARGET + 1]
    py = ws[W_TARGET + 2]
    mx = ws[W_TARGET + 3]
    my = ws[W_TARGET + 4]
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


@kernel
def _spline_crossing(st, wall, at_start):
    """Where the target spline crosses ``wall``, from the arc-length samples of
    :func:`_place_nodes` (a chord between two placed nodes would put an end
    node that should advance behind the curve: between two nodes mirrored
    about the wall it would not move at all)."""
    prm, ws = st[11], st[15]
    width, height = prm[P_WIDTH], prm[P_HEIGHT]
    xs = ws[W_PLACE + 2]
    ys = ws[W_PLACE + 3]
    ns = 2 * SAMPLES
    a = -1
    for q in range(ns + 1):
        if wall_distance(xs[q], ys[q], wall, width, height) < 0.0:
            if at_start:
                a = q  # the last sample beyond the wall
            elif a < 0:
                a = q  # the first
    b = min(max(a + 1 if at_start else a - 1, 0), ns)  # sample 0 (or ns) is beyond the wall
    da = wall_distance(xs[a], ys[a], wall, width, height)
    db = wall_distance(xs[b], ys[b], wall, width, height)
    f = da / (da - db) if da != db else 0.0
    return _onto_wall(xs[a] + f * (xs[b] - xs[a]), ys[a] + f * (ys[b] - ys[a]), wall, width,
                      height)


@njit(cache=True, inline="always")
def _onto_wall(x, y, wall, width, height):
    """The point (x, y) moved onto ``wall`` along the wall's normal."""
    if wall == LEFT:
        return 0.0, y
    if wall == RIGHT:
        return width, y
    if wall == BOTTOM:
        return x, 0.0
    return x, height


@kernel
def _clip_to_wall(st, wall, wx, wy, nw, at_start):
    """Cut the new path where it crosses an end's wall from its mirror side.

    ``at_start``: the path starts beyond the wall (the head's side) rather
    than ends there. The path is rewritten in place to its inside part, whose
    first (or last) point is where the target spline crosses the wall (the
    new end node). Points closer than 0.3 node spacings to the crossing are
    dropped. Returns the new count.
    """
    prm = st[11]
    width, height = prm[P_WIDTH], prm[P_HEIGHT]
    if not at_start:  # work on the reversed path
        for a in range(nw // 2):
            b = nw - 1 - a
            wx[a], wx[b] = wx[b], wx[a]
            wy[a], wy[b] = wy[b], wy[a]
    last_out = 0
    for j in range(nw):
        if wall_distance(wx[j], wy[j], wall, width, height) < 0.0:
            last_out = j
    cx, cy = _spline_crossing(st, wall, at_start)
    first = last_out + 1
    if first < nw - 1 and np.hypot(wx[first] - cx, wy[first] - cy) < 0.3 * prm[P_SPACING]:
        first += 1
    wx[0], wy[0] = cx, cy
    n = 1
    for j in range(first, nw):
        wx[n], wy[n] = wx[j], wy[j]
        n += 1
    if not at_start:
        for a in range(n // 2):
            b = n - 1 - a
            wx[a], wx[b] = wx[b], wx[a]
            wy[a], wy[b] = wy[b], wy[a]
    return n


@kernel
def _rasterize_sweep(st, ox, oy, no, wx, wy, nw, shared_start, shared_end, cells, dareas):
    """Per-cell change of the air fraction between the old and the new path.

    The closed loop "new path, then old path reversed" (closed along a wall
    where an end moved) has signed area equal to the change of the air area,
    and its signed coverage of each cell is the change of that cell's air
    fraction. Returns (cell count, signed area mm^2).
    """
    conc, dg, ws = st[6], st[11][P_GRID], st[15]
    ny, nx = conc.shape
    lx = ws[W_LOOPX]
    ly = ws[W_LOOPY]
    n = 0
    for b in range(nw):
        lx[n], ly[n] = wx[b], wy[b]
        n += 1
    for a in range(no - 2 if shared_end else no - 1, 0 if shared_start else -1, -1):
        lx[n], ly[n] = ox[a], oy[a]
        n += 1
    area = 0.0
    px, py = lx[n - 1], ly[n - 1]
    for k in range(n):
        area += px * ly[k] - lx[k] * py
        px, py = lx[k], ly[k]
    if area <= 0.0:  # the move would not gain air: the caller rejects it
        return 0, 0.5 * area
    count = rasterize_loop(lx, ly, n, dg, nx, ny, cells, dareas, 0, ws[W_WINDOW])
    if count >= 0:
        return count, 0.5 * area
    # a loop too large for the window: a fan of triangles, clipped per cell
    clip = ws[W_CLIP:W_CLIP + 4]
    count = 0
    for k in range(1, n - 1):
        count = rasterize_triangle(lx[0], ly[0], lx[k], ly[k], lx[k + 1], ly[k + 1], dg, nx, ny,
                                   cells, dareas, count, clip)
    return count, 0.5 * area


@kernel
def _replace(st, moving, n_moving, wx, wy, first, n, before, after):
    """Replace the moving nodes by the n new ones at (wx, wy)[first:first+n].

    ``before``/``after``: the nodes on either side of the moving run (-1 at an
    end of an open chain). Moving ids are reused in order; the new ids go to
    wi[WI_IDS, :n].
    """
    nf, ni, heap, free, cnt, iprm, rng = st[0], st[1], st[2], st[3], st[4], st[12], st[13]
    ids = st[16][WI_IDS, :n]
    for j in range(n_moving):  # a stagnant node moved along is replaced by a new one
        if ni[moving[j], STATE] == STAGNANT:
            cnt[C_STAGNANT] -= 1
    for j in range(n):
        if j < n_moving:
            ids[j] = moving[j]
            fresh = iprm[I_NOISE_MODE] == PER_MOVE
        else:
            cnt[C_FREE] -= 1
            ids[j] = free[cnt[C_FREE]]
            fresh = iprm[I_NOISE_MODE] != PER_EVALUATION
        node = ids[j]
        if fresh:
            nf[node, NOISE] = st[11][P_LNOISE] * (2.0 * uniform(rng) - 1.0)
        nf[node, X] = wx[first + j]
        nf[node, Y] = wy[first + j]
        ni[node, STATE] = MOBILE
        ni[node, LINK] = -1
    for j in range(n, n_moving):
        node = moving[j]
        heap_remove(heap, nf, ni, cnt, C_HEAP, node)
        ni[node, STATE] = FREE
        ni[node, LINK] = -1
        free[cnt[C_FREE]] = node
        cnt[C_FREE] += 1
    prev = before
    for j in range(n):
        if prev >= 0:
            ni[prev, NEXT] = ids[j]
        ni[ids[j], PREV] = prev
        prev = ids[j]
    ni[prev, NEXT] = after
    if after >= 0:
        ni[after, PREV] = prev
    if before < 0:
        cnt[C_HEAD] = ids[0]
    elif ni[cnt[C_HEAD], STATE] == FREE:
        cnt[C_HEAD] = before
    if after < 0:
        cnt[C_TAIL] = ids[n - 1]
    cnt[C_NODES] += n - n_moving


@kernel
def _inside(st, wx, wy, first, last):
    """Are the path points first..last inside the domain (walls included)?"""
    prm = st[11]
    for j in range(first, last + 1):
        if wx[j] < 0.0 or wy[j] < 0.0 or wx[j] > prm[P_WIDTH] or wy[j] > prm[P_HEIGHT]:
            return False
    return True


@njit(cache=True)
def step(st):
    """Advance the interface by one segment move; returns a step result code."""
    ni, cnt, acc, prm, iprm = st[1], st[4], st[5], st[11], st[12]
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
    # the segment i-5 .. i+5 (mirror images past an end of an open chain)
    sid = wi[WI_SEG]
    sx = ws[W_LOOPX]  # free until the sweep is rasterized
    sy = ws[W_LOOPY]
    walk(st[0], ni, cnt, prm, centre, half, sid, sx, sy)
    _target_spline(st, sid, sx, sy)
    wx = ws[W_NX]
    wy = ws[W_NY]
    nw = _place_nodes(st, wx, wy) + 2
    # old path (fixed node or moving end, moving nodes, fixed node or moving end)
    lo = half - h - 1
    hi = half + h + 1
    shared_start = sid[lo] >= 0
    shared_end = sid[hi] >= 0
    if not shared_start:
        while sid[lo] < 0:
            lo += 1
        nw = _clip_to_wall(st, cnt[C_WALL_HEAD], wx, wy, nw, True)
    if not shared_end:
        while sid[hi] < 0:
            hi -= 1
        nw = _clip_to_wall(st, cnt[C_WALL_TAIL], wx, wy, nw, False)
    first = 1 if shared_start else 0
    n = nw - (1 if shared_start else 0) - (1 if shared_end else 0)
    if n < 1 or not _inside(st, wx, wy, first, first + n - 1):
        # the move would leave the domain: this node stays where it is
        stagnate(st, centre)
        cnt[C_REJECTED] += 1
        return RUNNING
    no = hi - lo + 1
    ox = ws[W_OX]
    oy = ws[W_OY]
    moving = wi[WI_MOVING]
    n_moving = 0
    for r in range(no):
        ox[r] = sx[lo + r]
        oy[r] = sy[lo + r]
        node = sid[lo + r]
        if not ((r == 0 and shared_start) or (r == no - 1 and shared_end)):
            moving[n_moving] = node
            n_moving += 1
    before = sid[lo] if shared_start else -1
    after = sid[hi] if shared_end else -1
    old_length = 0.0
    for r in range(no - 1):
        old_length += np.sqrt((ox[r + 1] - ox[r]) ** 2 + (oy[r + 1] - oy[r]) ** 2)
    new_length = 0.0
    for r in range(nw - 1):
        new_length += np.sqrt((wx[r + 1] - wx[r]) ** 2 + (wy[r + 1] - wy[r]) ** 2)
    # beads swept by the air
    cells = wi[WI_CELLS]
    dareas = ws[W_DAREA]
    count, darea = _rasterize_sweep(st, ox, oy, no, wx, wy, nw, shared_start, shared_end, cells,
                                    dareas)
    if darea <= 0.0:
        # a move that gains no air (a cusp, where the target spline folds back)
        # is refused and its centre frozen: otherwise two such moves can undo
        # each other for ever
        stagnate(st, centre)
        cnt[C_REJECTED] += 1
        return RUNNING
    masses = ws[W_MASS, :n]
    masses[:] = 0.0
    moved, deficit = sweep_cells(st, cells, dareas, count, wx, wy, first, n, masses)
    stretch = prm[P_FRONT_STRETCH] > 0.0 and new_length > old_length
    thick = 0.0  # mean front thickness of the moving nodes (read before they move), mm
    per_length = 0.0  # area passed on per length of stretch, mm
    if stretch:
        kbar = 0.0  # their mean curvature, 1/mm (for the annulus only)
        annulus = prm[P_FRONT_STRETCH] > 1.5
        for r in range(n_moving):
            # a stagnant node (moved along when I_MOBILE_HALF < I_HALF) has no
            # free cell within L_max: its front is at least that thick
            mobile = ni[moving[r], STATE] == MOBILE
            thick += (st[0][moving[r], DIST] if mobile else prm[P_LMAX]) / n_moving
            if annulus:
                kbar += st[0][moving[r], KAPPA] / n_moving
        # the front's thickness L, or (annulus) only what Eq. 10's annulus adds to
        # the front pushed along the normals, L * L kappa / 2
        per_length = thick * max(0.0, 0.5 * thick * kbar) if annulus else thick
    _replace(st, moving, n_moving, wx, wy, first, n, before, after)
    ids = wi[WI_IDS, :n]
    for j in range(n):
        update_geometry(st, ids[j])
    if stretch:
        _shed_stretched_front(st, ids, masses, n, before, after,
                              per_length * (new_length - old_length) / (prm[P_GRID] * prm[P_GRID]),
                              thick)
    deposit(st, ids, masses, n)
    if deficit > 0.0:
        withdraw(st, ids, n, deficit)
    # re-evaluate the new nodes and every node whose spline they touch
    for j in range(n):
        evaluate_node(st, ids[j], False)
    p = before
    q = after
    for _ in range(iprm[I_CURVE]):
        if p >= 0:
            evaluate_node(st, p, True)
            p = ni[p, PREV]
        if q >= 0:
            evaluate_node(st, q, True)
            q = ni[q, NEXT]
    acc[A_AREA] += darea
    acc[A_PERIM] += new_length - old_length
    acc[A_PMIN] = pmin
    acc[A_MOVED] += moved * prm[P_GRID] * prm[P_GRID]
    cnt[C_STEP] += 1
    edge = _reached_edge(st, ids, n)
    if edge != NO_EDGE and cnt[C_EDGE] == 0:  # the end of free growth
        cnt[C_EDGE] = cnt[C_STEP]
        acc[A_EDGE_AREA] = acc[A_AREA]
        acc[A_EDGE_PERIM] = acc[A_PERIM]
    if edge == AIR_AT_EDGE or (edge == FRONT_AT_EDGE and iprm[I_EDGE_AIR] == 0):
        cnt[C_STOP] = STOP_EDGE
        return STOP_EDGE
    return RUNNING


@kernel
def _reached_edge(st, ids, n):
    """Has the air, or the compact front ahead of it, reached a stop wall?

    AIR_AT_EDGE if a new node is within P_MARGIN of a wall whose bit is set in
    I_STOP_WALLS, else FRONT_AT_EDGE if a new node's link cell (the outer
    boundary of its front) lies in the outermost ring of cells along such a
    wall, else NO_EDGE.
    """
    nf, ni, conc, prm = st[0], st[1], st[6], st[11]
    walls = st[12][I_STOP_WALLS]
    found = NO_EDGE
    ny, nx = conc.shape
    margin = prm[P_MARGIN]
    for j in range(n):
        x = nf[ids[j], X]
        y = nf[ids[j], Y]
        cell = ni[ids[j], LINK]
        ci = cell % nx if cell >= 0 else -1
        cj = cell // nx if cell >= 0 else -1
        for wall in range(4):
            if not walls & (1 << wall):
                continue
            if wall_distance(x, y, wall, prm[P_WIDTH], prm[P_HEIGHT]) < margin:
                return AIR_AT_EDGE
            if cell >= 0 and ((wall == LEFT and ci == 0) or (wall == RIGHT and ci == nx - 1)
                              or (wall == BOTTOM and cj == 0) or (wall == TOP and cj == ny - 1)):
                found = FRONT_AT_EDGE
    return found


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
    """Step until a stop condition, ``max_steps`` total steps or ``max_area``
    mm^2 of air (<= 0: no limit), writing a row of ``record`` (columns SERIES)
    after every ``every``-th step and after a last step that stops the run
    (:meth:`Simulation.step` adds the last row of a run that stops without one).

    Returns (result code, rows written); RECORD_FULL when ``record`` filled up.
    """
    cnt, acc = st[4], st[5]
    rows = 0
    while cnt[C_STEP] < max_steps:
        if max_area > 0.0 and acc[A_AREA] >= max_area:
            return STOP_MAX_AREA, rows
        if rows == record.shape[0]:
            return RECORD_FULL, rows
        before = cnt[C_STEP]
        code = step(st)
        if code == NEED_GROW:
            return code, rows
        # a rejected move counts no step: no second row for the same step
        if cnt[C_STEP] != before and (code != RUNNING or cnt[C_STEP] % every == 0):
            record_row(st, record, rows)
            rows += 1
        if code != RUNNING:
            return code, rows
    return STOP_MAX_STEPS, rows
