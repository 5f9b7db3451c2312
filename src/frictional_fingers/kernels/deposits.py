"""Where the beads go: the area a move sweeps, the front ahead of the nodes, the stretched front.

A move covers cells (or parts of cells) with air; their beads go to the
nearest new node (:func:`take_swept_beads`) and from there into the compact
front ahead of it (:func:`deposit`): into the node's wedge, or its link. A
move that lengthens the interface stretches the front ahead of it, whose
beads pass to the nodes beside the moved stretch
(:func:`shed_stretched_front`). Bead mass is conserved exactly: masses are
in cell-area units (a compact cell holds 1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .chain import DIST, LINK, MOBILE, NEXT, NX, NY, PREV, STATE, X, Y
from .field import AIR, add_beads, find_any_cell
from .jit import kernel
from .links import direction_bin, link_is_current, search_link, store_link
from .state import (
    C_DEFICIT,
    C_FALLBACK,
    I_DEPOSIT,
    P_COS_HALF,
    P_GRID,
    P_LMAX,
    P_STRETCH_START,
    P_WEDGE_FRONT_DEPTH,
    TO_LINK,
    TO_WEDGE_FRONT,
    TOUCH_SHIFT,
    W_DAREA,
    WI_CELLS,
)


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
    nf, ni, cnt, conc, air, flags, prm = (
        st.node_float,
        st.node_int,
        st.counters,
        st.concentration,
        st.air,
        st.flags,
        st.params,
    )
    if st.switches[I_DEPOSIT] != TO_LINK:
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
                m = add_beads(conc, air, flags, st.touched, ni[node, LINK], m)
            rest += m
            if sweep == 1 and rest == 0.0:
                return
    if rest > 0.0:
        cnt[C_FALLBACK] += 1
        node = nodes[0]
        while rest > 0.0:
            cell = find_any_cell(nf[node, X], nf[node, Y], flags, prm[P_GRID], conc, air, False)
            if cell < 0:
                return
            rest = add_beads(conc, air, flags, st.touched, cell, rest)


@njit(cache=True, inline="always")
def _wedge_edge(st, node, other, twin):
    """A side of the node's wedge: the line through (ax, ay) half-way to
    ``other`` along the two nodes' mean normal, as (ax, ay, ex, ey) with
    (ex, ey) the unit vector across the line towards the node. ``other`` < 0
    (an end of an open chain): the mirror image of ``twin``."""
    nf = st.node_float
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
    out to the node's front thickness (its link distance) plus a margin
    (``numerics.wedge_front_depth_mm``, unset one grid cell): a node whose
    own wedge is filled deeper than the front beside it (which sets its L)
    passes the rest to its link instead of growing a spike.
    """
    nf, ni, conc, air, flags, offsets, offdist, prm, offstart = (
        st.node_float,
        st.node_int,
        st.concentration,
        st.air,
        st.flags,
        st.stencil,
        st.stencil_dist,
        st.params,
        st.stencil_start,
    )
    prev, nxt = ni[node, PREV], ni[node, NEXT]
    ax, ay, aex, aey = _wedge_edge(st, node, prev, nxt)
    bx, by, bex, bey = _wedge_edge(st, node, nxt, prev)
    x, y, ux, uy = nf[node, X], nf[node, Y], nf[node, NX], nf[node, NY]
    dg, lmax, cos_half = prm[P_GRID], prm[P_LMAX], prm[P_COS_HALF]
    wedge_front = st.switches[I_DEPOSIT] == TO_WEDGE_FRONT
    if ni[node, LINK] < 0:  # a moved node: the end of its step re-queues it
        if not store_link(st, node):
            return m  # no link: the node is stagnant, the caller passes m on
    elif wedge_front and not link_is_current(st, node) and not search_link(st, node):
        return m
    if wedge_front:
        lmax = min(lmax, nf[node, DIST] + prm[P_WEDGE_FRONT_DEPTH])
    ny, nx = flags.shape
    ci = int(np.floor(x / dg))
    cj = int(np.floor(y / dg))
    slack = np.hypot(x - (ci + 0.5) * dg, y - (cj + 0.5) * dg)
    b = direction_bin(ux, uy, offstart)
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
        # the wedge's sides before the sector: they reject more free cells,
        # and need no square root (the tests commute)
        da = aex * (vx + x - ax) + aey * (vy + y - ay)
        db = bex * (vx + x - bx) + bey * (vy + y - by)
        if da < 0.0 or db < 0.0 or da + db < 0.5 * dg:
            continue
        d = np.sqrt(vx * vx + vy * vy)
        if d > lmax or vx * ux + vy * uy < d * cos_half:
            continue
        m = add_beads(conc, air, flags, st.touched, j * nx + i, m)
        if m <= 0.0:
            return 0.0
    return m


@kernel
def _from_middle(st, ids, n, side, p):
    """Chain length (mm) from the middle new node ids[n // 2] to node ``p``
    just beyond the moved stretch on ``side`` (0: before it), or to the
    stretch's end node if ``p`` < 0 (a wall)."""
    nf = st.node_float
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
def shed_stretched_front(st, ids, masses, n, before, after, stretched, reach):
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
    nf, ni, wi, ws = st.node_float, st.node_int, st.scratch_i, st.scratch_f
    total = 0.0
    for j in range(n):
        total += masses[j]
    shed = min(stretched, 0.9 * total)
    if shed <= 0.0:
        return
    sides = wi[WI_CELLS]  # free once the sweep is applied
    ns = 0
    start = st.params[P_STRETCH_START]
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
def take_swept_beads(st, cells, dareas, count, wx, wy, first, n_new, masses):
    """Apply the air-fraction changes of a step and collect the moved beads.

    The beads of each newly covered cell part go to the nearest new node
    (at (wx, wy)[first:first + n_new]; ``masses``, cell-area units); cells the air left keep their
    concentration, so they are refilled from those beads first. Returns
    (bead mass moved, deficit): the deficit, if the air gave back more than
    it took, must be withdrawn elsewhere (:func:`withdraw`).
    """
    conc, air, flags, dg = st.concentration, st.air, st.flags, st.params[P_GRID]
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
                dx = wx[first + j] - cx
                dy = wy[first + j] - cy
                d = dx * dx + dy * dy  # products, not **: see spline.chord
                if d < bestd:
                    bestd = d
                    best = j
            masses[best] += m
            taken += m
        elif dareas[k] < 0.0:
            needed -= conc.flat[cell] * dareas[k]
        air.flat[cell] = new
        st.touched[cell >> TOUCH_SHIFT] = 1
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
    """Take ``mass`` (cell-area units) from the link cells of ``nodes``, and
    what they cannot give from the nearest cells with beads (the run's
    fallbacks count this), so that no bead is made.

    Link cells are not compact, and neither are the others taken from, so
    taking beads changes no flag and no node's link: the queue stays exact.
    Returns what could not be taken (0 unless no free cell holds beads).
    """
    nf, ni, cnt, conc, air = st.node_float, st.node_int, st.counters, st.concentration, st.air
    cnt[C_DEFICIT] += 1
    for k in range(n):
        node = nodes[k]
        if mass <= 0.0:
            break
        if ni[node, STATE] != MOBILE or (
            not link_is_current(st, node) and not search_link(st, node)
        ):
            continue
        mass = _take_beads(conc, air, st.touched, ni[node, LINK], mass)
    if mass > 0.0:
        cnt[C_FALLBACK] += 1
        x, y, dg = nf[nodes[0], X], nf[nodes[0], Y], st.params[P_GRID]
        while mass > 0.0:
            cell = find_any_cell(x, y, st.flags, dg, conc, air, True)
            if cell < 0:
                break
            mass = _take_beads(conc, air, st.touched, cell, mass)
    return mass


@njit(cache=True, inline="always")
def _take_beads(conc, air, touched, cell, mass):
    """Take up to ``mass`` (cell-area units) of beads from ``cell``; the rest."""
    touched[cell >> TOUCH_SHIFT] = 1
    have = conc.flat[cell] * (1.0 - air.flat[cell])
    take = min(have, mass)
    conc.flat[cell] = (have - take) / (1.0 - air.flat[cell])
    return mass - take
