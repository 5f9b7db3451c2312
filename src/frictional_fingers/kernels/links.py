"""Evaluating a node: its local geometry, its link, its threshold and its place in the queue.

A node's *link* is the nearest free cell (neither compact nor air) within
L_max ahead of it, in the sector of half-opening beta/2 around its outward
normal; its distance is the front thickness L (SPEC section 3). The queue
(a binary heap on the node table's KEY column) holds a lower bound of every
mobile node's threshold p = A kappa + sigma(L) - G (x . e): a node's
thickness only grows while its neighbourhood does not move, and the
candidate on top is re-checked before it is taken (:func:`pick`), so the
argmin is exact without rescanning the chain. Lengths in mm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .chain import (
    DIST,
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
from .field import MAX_TURN, find_link, find_link_turned
from .jit import kernel
from .laws import threshold
from .rng import uniform
from .spline import curvature_with, lsq_curvature_with
from .state import (
    BOUNDARY,
    C_HEAP,
    C_STAGNANT,
    C_WALL_HEAD,
    C_WALL_TAIL,
    I_CURVE,
    I_CURVE_FIT,
    I_HALF,
    I_LAW,
    I_MOBILE_HALF,
    I_NOISE_MODE,
    I_PINNED,
    P_A,
    P_COS_HALF,
    P_EX,
    P_EY,
    P_GRADIENT,
    P_GRID,
    P_HEIGHT,
    P_JANSSEN,
    P_LMAX,
    P_LNOISE,
    P_WIDTH,
    PER_EVALUATION,
    PER_UPDATE,
    W_GWORK,
    W_GX,
    W_GY,
)
from .walls import mirror

COS_MAX_TURN = float(np.cos(MAX_TURN))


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
        xs[k - r], ys[k - r] = mirror(
            xs[src], ys[src], cnt[C_WALL_HEAD], prm[P_WIDTH], prm[P_HEIGHT]
        )
    for r in range(ahead + 1, k + 1):
        src = k + 2 * ahead - r
        xs[k + r], ys[k + r] = mirror(
            xs[src], ys[src], cnt[C_WALL_TAIL], prm[P_WIDTH], prm[P_HEIGHT]
        )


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
    nf, ni, ws = st.node_float, st.node_int, st.scratch_f
    k = st.switches[I_CURVE]
    xs = ws[W_GX]
    ys = ws[W_GY]
    _gather(nf, ni, st.counters, st.params, node, k, xs, ys)
    if st.switches[I_CURVE_FIT] == 1:
        kappa, tx, ty = lsq_curvature_with(xs, ys, 2 * k + 1, k, ws[W_GWORK : W_GWORK + 8])
    else:
        kappa, tx, ty = curvature_with(xs, ys, 2 * k + 1, k, ws[W_GWORK : W_GWORK + 8])
    nf[node, KAPPA] = kappa
    nf[node, NX] = ty
    nf[node, NY] = -tx


@njit(cache=True, inline="always")
def node_key(st, node):
    """The queue key of a node: its threshold, or a lower bound of it when the
    thickness noise is redrawn at every evaluation. With noise drawn per
    update, every call draws the node's noise anew and stores it."""
    nf, prm, iprm = st.node_float, st.params, st.switches
    if iprm[I_NOISE_MODE] == PER_EVALUATION:
        thick = nf[node, DIST] - prm[P_LNOISE]
    else:
        if iprm[I_NOISE_MODE] == PER_UPDATE:
            nf[node, NOISE] = prm[P_LNOISE] * (2.0 * uniform(st.rng) - 1.0)
        thick = nf[node, DIST] + nf[node, NOISE]
    return threshold(
        iprm[I_LAW],
        prm[P_A],
        nf[node, KAPPA],
        thick,
        nf[node, X],
        nf[node, Y],
        prm[P_JANSSEN],
        prm[P_GRADIENT],
        prm[P_EX],
        prm[P_EY],
    )


@njit(cache=True, inline="always")
def stagnate(st, node):
    """Mark ``node`` stagnant for the rest of the run."""
    nf, ni, heap, cnt = st.node_float, st.node_int, st.heap, st.counters
    ni[node, STATE] = STAGNANT
    ni[node, LINK] = -1
    heap_remove(heap, nf, ni, cnt, C_HEAP, node)
    cnt[C_STAGNANT] += 1


@njit(cache=True, inline="always")
def direction_bin(nx, ny, offstart):
    """Direction bin of a normal (see field.direction_offsets)."""
    nbins = (offstart.shape[0] - 1) // 2
    return int((np.arctan2(ny, nx) + np.pi) / (2 * np.pi) * nbins) % nbins


@njit(cache=True, inline="always")
def search_link(st, node):
    """Find the node's link from scratch and re-queue the node with its new
    threshold (a current link must come with its exact key: the queue takes
    such a key as exact); stagnate it if there is none."""
    if not store_link(st, node):
        return False
    heap_set(st.heap, st.node_float, st.node_int, st.counters, C_HEAP, node, node_key(st, node))
    return True


@njit(cache=True, inline="always")
def store_link(st, node):
    """Find and store the node's link, without re-queueing it (only for a node
    re-queued later in the same step); stagnate it if there is none."""
    nf, ni, flags, offsets, offdist, prm, offstart = (
        st.node_float,
        st.node_int,
        st.flags,
        st.stencil,
        st.stencil_dist,
        st.params,
        st.stencil_start,
    )
    nx, ny = nf[node, NX], nf[node, NY]
    b = direction_bin(nx, ny, offstart)
    lo, hi = offstart[b], offstart[b + 1]
    cell, dist = find_link(
        nf[node, X],
        nf[node, Y],
        nx,
        ny,
        flags,
        prm[P_GRID],
        offsets[lo:hi],
        offdist[lo:hi],
        prm[P_LMAX],
        prm[P_COS_HALF],
    )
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
    ni, flags = st.node_int, st.flags
    cell = ni[node, LINK]
    return cell >= 0 and flags.flat[cell] == 0


@njit(cache=True, inline="always")
def evaluate_node(st, node, geometry):
    """Re-evaluate a node (optionally its geometry too) and re-queue it."""
    nf, ni, heap, cnt = st.node_float, st.node_int, st.heap, st.counters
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
    nf, ni, flags, offsets, offdist, prm, offstart = (
        st.node_float,
        st.node_int,
        st.flags,
        st.stencil,
        st.stencil_dist,
        st.params,
        st.stencil_start,
    )
    nnx, nny = nf[node, NX], nf[node, NY]
    if ni[node, LINK] < 0 or onx * nnx + ony * nny < COS_MAX_TURN:
        return False
    b = (offstart.shape[0] - 1) // 2 + direction_bin(onx, ony, offstart)
    lo, hi = offstart[b], offstart[b + 1]
    cell, dist = find_link_turned(
        nf[node, X],
        nf[node, Y],
        onx,
        ony,
        nnx,
        nny,
        ni[node, LINK],
        flags,
        prm[P_GRID],
        offsets[lo:hi],
        offdist[lo:hi],
        prm[P_LMAX],
        prm[P_COS_HALF],
    )
    if cell < 0:
        return False
    ni[node, LINK] = cell
    nf[node, DIST] = dist
    return True


@njit(cache=True, inline="always")
def _still_mobile(st, node):
    """Is ``node`` mobile now? Refreshes a stale link (raising its key)."""
    ni = st.node_int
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
    ni, flags, h = st.node_int, st.flags, st.switches[I_MOBILE_HALF]
    if st.switches[I_PINNED]:
        p = node
        q = node
        for _ in range(st.switches[I_HALF] + BOUNDARY):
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


@njit(cache=True, inline="always")
def _top_is_valid(st):
    """Check the queue's top node; fix its key or drop it if needed.

    Returns the node if its key is exact and its segment mobile, else -1 (the
    queue changed; look again).
    """
    nf, ni, heap, cnt = st.node_float, st.node_int, st.heap, st.counters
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


@kernel
def pick(st):
    """The centre of the next moving segment and its threshold (SPEC Eq. 6).

    Returns (-1, inf) when no node can move.
    """
    nf, ni, heap, cnt, prm, iprm, rng = (
        st.node_float,
        st.node_int,
        st.heap,
        st.counters,
        st.params,
        st.switches,
        st.rng,
    )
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
    held = st.held  # the nodes taken off the queue (each node at most once)
    n_held = 0
    while cnt[C_HEAP] > 0 and nf[heap[0], KEY] < best:
        node = _top_is_valid(st)
        if node < 0:
            continue
        noise = prm[P_LNOISE] * (2.0 * uniform(rng) - 1.0)
        p = threshold(
            iprm[I_LAW],
            prm[P_A],
            nf[node, KAPPA],
            nf[node, DIST] + noise,
            nf[node, X],
            nf[node, Y],
            prm[P_JANSSEN],
            prm[P_GRADIENT],
            prm[P_EX],
            prm[P_EY],
        )
        if p < best:
            best = p
            best_node = node
        heap_remove(heap, nf, ni, cnt, C_HEAP, node)
        held[n_held] = node
        n_held += 1
    for k in range(n_held):
        node = held[k]
        if ni[node, STATE] == MOBILE:
            heap_set(heap, nf, ni, cnt, C_HEAP, node, nf[node, KEY])
    return best_node, best
