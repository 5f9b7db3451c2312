"""One time step of the scheme (SPEC section 4): the move of the weakest segment.

:func:`step` picks the centre of the segment with the lowest threshold,
builds the target spline through its fixed neighbours and its centre moved
by delta_move along the normal (stretched as the paper's Eq. 7 says),
places new nodes along it at the node spacing, clips them at an end's wall,
rasterizes the area swept between the old and the new path exactly, moves
the swept beads into the front, and re-evaluates the nodes whose splines
the move touched. Lengths in mm.
"""

from __future__ import annotations

import numpy as np

from .chain import (
    DIST,
    FREE,
    KAPPA,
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
)
from .deposits import deposit, shed_stretched_front, take_swept_beads, withdraw
from .field import rasterize_loop, rasterize_triangle
from .jit import kernel
from .links import evaluate_node, pick, stagnate, update_geometry, walk
from .rng import uniform
from .spline import chord, evaluate, solve_second_derivatives
from .state import (
    A_AREA,
    A_FIRST_WALL_AREA,
    A_FIRST_WALL_PERIM,
    A_MOVED,
    A_PERIM,
    A_PMIN,
    AIR_AT_WALL,
    BOUNDARY,
    C_FIRST_WALL,
    C_FREE,
    C_HEAD,
    C_HEAP,
    C_NODES,
    C_REJECTED,
    C_STAGNANT,
    C_STEP,
    C_STOP,
    C_TAIL,
    C_WALL_HEAD,
    C_WALL_TAIL,
    FRONT_AT_WALL,
    I_CURVE,
    I_HALF,
    I_MAX_NEW,
    I_NOISE_MODE,
    I_STOP_AT_AIR,
    I_STOP_WALLS,
    NEED_GROW,
    NOT_AT_WALL,
    P_FRONT_STRETCH,
    P_GRID,
    P_HEIGHT,
    P_LMAX,
    P_LNOISE,
    P_MARGIN,
    P_MOVE,
    P_SPACING,
    P_STRETCH,
    P_WIDTH,
    PER_EVALUATION,
    PER_MOVE,
    RUNNING,
    STOP_SHORT,
    STOP_STAGNANT,
    STOP_WALL,
    W_CLIP,
    W_DAREA,
    W_LOOPX,
    W_LOOPY,
    W_MASS,
    W_NX,
    W_NY,
    W_OX,
    W_OY,
    W_PLACE,
    W_TARGET,
    W_WINDOW,
    WI_CELLS,
    WI_IDS,
    WI_MOVING,
    WI_SEG,
)
from .walls import BOTTOM, LEFT, RIGHT, TOP, onto_wall, wall_distance

SAMPLES = 16  # arc-length samples per target-spline interval


@kernel
def _target_spline(st, sid, sx, sy):
    """Knots, values and second derivatives of the five-point target spline,
    into ws[W_TARGET:W_TARGET + 5] (t, px, py, mx, my).

    sid, sx, sy: the segment i-5 .. i+5 (ids, -1 for mirror images, and
    positions). The spline runs through i-5, i-4, the centre moved by P_MOVE
    along its normal, i+4 and i+5, with the old chord lengths as parameters
    and the span i-4 .. i+4 stretched by 1 + kbar * P_STRETCH (paper Eq. 7).
    """
    nf, prm, h = st.node_float, st.params, st.switches[I_HALF]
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
        c = chord(sx[r], sy[r], sx[r + 1], sy[r + 1])
        total += c
        if r < half:
            to_centre += c
    ws = st.scratch_f
    t = ws[W_TARGET]
    px = ws[W_TARGET + 1]
    py = ws[W_TARGET + 2]
    mx = ws[W_TARGET + 3]
    my = ws[W_TARGET + 4]
    last = 2 * half
    t[0] = 0.0
    t[1] = chord(sx[0], sy[0], sx[1], sy[1])
    t[2] = t[1] + stretch * to_centre
    t[3] = t[1] + stretch * total
    t[4] = t[3] + chord(sx[last - 1], sy[last - 1], sx[last], sy[last])
    px[0], py[0] = sx[0], sy[0]
    px[1], py[1] = sx[1], sy[1]
    px[2] = sx[half] + prm[P_MOVE] * nf[centre, NX]
    py[2] = sy[half] + prm[P_MOVE] * nf[centre, NY]
    px[3], py[3] = sx[last - 1], sy[last - 1]
    px[4], py[4] = sx[last], sy[last]
    solve_second_derivatives(t, px, py, 5, mx, my, ws[W_TARGET + 5 : W_TARGET + 10])


@kernel
def _place_nodes(st, wx, wy):
    """Equidistant nodes along the target spline between its knots 1 and 3.

    wx[0], wy[0] and wx[n+1], wy[n+1] are the fixed end nodes; the count n is
    round(S / spacing) - 1 for the spline's arc length S (SPEC step 4).
    """
    prm, iprm = st.params, st.switches
    ns = 2 * SAMPLES
    ws = st.scratch_f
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
        ts[q] = (
            t[1] + (t[2] - t[1]) * q / SAMPLES
            if q <= SAMPLES
            else (t[2] + (t[3] - t[2]) * (q - SAMPLES) / SAMPLES)
        )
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
    prm, ws = st.params, st.scratch_f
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
    return onto_wall(xs[a] + f * (xs[b] - xs[a]), ys[a] + f * (ys[b] - ys[a]), wall, width, height)


@kernel
def _clip_to_wall(st, wall, wx, wy, nw, at_start):
    """Cut the new path where it crosses an end's wall from its mirror side.

    ``at_start``: the path starts beyond the wall (the head's side) rather
    than ends there. The path is rewritten in place to its inside part, whose
    first (or last) point is where the target spline crosses the wall (the
    new end node). Points closer than 0.3 node spacings to the crossing are
    dropped. Returns the new count.
    """
    prm = st.params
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
def _rasterize_swept_loop(st, ox, oy, no, wx, wy, nw, shared_start, shared_end, cells, dareas):
    """Per-cell change of the air fraction between the old and the new path.

    The closed loop "new path, then old path reversed" (closed along a wall
    where an end moved) has signed area equal to the change of the air area,
    and its signed coverage of each cell is the change of that cell's air
    fraction. Returns (cell count, signed area mm^2).
    """
    conc, dg, ws = st.concentration, st.params[P_GRID], st.scratch_f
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
    clip = ws[W_CLIP : W_CLIP + 4]
    count = 0
    for k in range(1, n - 1):
        count = rasterize_triangle(
            lx[0], ly[0], lx[k], ly[k], lx[k + 1], ly[k + 1], dg, nx, ny, cells, dareas, count, clip
        )
    return count, 0.5 * area


# how far (in cell fractions) a cell's air may exceed 1 by rounding before a move
# is taken to sweep air that is already there
AIR_OVERLAP = 1e-9


@kernel
def _sweeps_air(st, cells, dareas, count):
    """Would the swept area's coverage take a cell's air fraction past 1?

    The air fractions are the chain's exact coverage of the cells, so a sum
    above 1 means the move's new path reaches into air elsewhere: through a
    neighbouring part of the interface (two fronts that met). A crossing
    that covers less than a cell's liquid share goes unseen here.
    """
    air = st.air
    for k in range(count):  # noqa: SIM110 (numba compiles no generator into any())
        if air.flat[cells[k]] + dareas[k] > 1.0 + AIR_OVERLAP:
            return True
    return False


@kernel
def _replace(st, moving, n_moving, wx, wy, first, n, before, after):
    """Replace the moving nodes by the n new ones at (wx, wy)[first:first+n].

    ``before``/``after``: the nodes on either side of the moving run (-1 at an
    end of an open chain). Moving ids are reused in order; the new ids go to
    wi[WI_IDS, :n].
    """
    nf, ni, heap, free, cnt, iprm, rng = (
        st.node_float,
        st.node_int,
        st.heap,
        st.free,
        st.counters,
        st.switches,
        st.rng,
    )
    ids = st.scratch_i[WI_IDS, :n]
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
            nf[node, NOISE] = st.params[P_LNOISE] * (2.0 * uniform(rng) - 1.0)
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
    prm = st.params
    for j in range(first, last + 1):
        if wx[j] < 0.0 or wy[j] < 0.0 or wx[j] > prm[P_WIDTH] or wy[j] > prm[P_HEIGHT]:
            return False
    return True


@kernel
def step(st):
    """Advance the interface by one segment move; returns a step result code."""
    ni, cnt, acc, prm, iprm = st.node_int, st.counters, st.totals, st.params, st.switches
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
    ws, wi = st.scratch_f, st.scratch_i
    # the segment i-5 .. i+5 (mirror images past an end of an open chain)
    sid = wi[WI_SEG]
    sx = ws[W_LOOPX]  # free until the sweep is rasterized
    sy = ws[W_LOOPY]
    walk(st.node_float, ni, cnt, prm, centre, half, sid, sx, sy)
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
        old_length += chord(ox[r], oy[r], ox[r + 1], oy[r + 1])
    new_length = 0.0
    for r in range(nw - 1):
        new_length += chord(wx[r], wy[r], wx[r + 1], wy[r + 1])
    # beads swept by the air
    cells = wi[WI_CELLS]
    dareas = ws[W_DAREA]
    count, darea = _rasterize_swept_loop(
        st, ox, oy, no, wx, wy, nw, shared_start, shared_end, cells, dareas
    )
    if darea <= 0.0:
        # a move that gains no air (a cusp, where the target spline folds back)
        # is refused and its centre frozen: otherwise two such moves can undo
        # each other for ever
        stagnate(st, centre)
        cnt[C_REJECTED] += 1
        return RUNNING
    if _sweeps_air(st, cells, dareas, count):
        # the move would cover air that is there already: it would cross
        # another part of the interface, across a front thinner than a move
        stagnate(st, centre)
        cnt[C_REJECTED] += 1
        return RUNNING
    masses = ws[W_MASS, :n]
    masses[:] = 0.0
    moved, deficit = take_swept_beads(st, cells, dareas, count, wx, wy, first, n, masses)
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
            thick += (st.node_float[moving[r], DIST] if mobile else prm[P_LMAX]) / n_moving
            if annulus:
                kbar += st.node_float[moving[r], KAPPA] / n_moving
        # the front's thickness L, or (annulus) only what Eq. 10's annulus adds to
        # the front pushed along the normals, L * L kappa / 2
        per_length = thick * max(0.0, 0.5 * thick * kbar) if annulus else thick
    _replace(st, moving, n_moving, wx, wy, first, n, before, after)
    ids = wi[WI_IDS, :n]
    for j in range(n):
        update_geometry(st, ids[j])
    if stretch:
        shed_stretched_front(
            st,
            ids,
            masses,
            n,
            before,
            after,
            per_length * (new_length - old_length) / (prm[P_GRID] * prm[P_GRID]),
            thick,
        )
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
    edge = _reached_wall(st, ids, n)
    if edge != NOT_AT_WALL and cnt[C_FIRST_WALL] == 0:  # the end of free growth
        cnt[C_FIRST_WALL] = cnt[C_STEP]
        acc[A_FIRST_WALL_AREA] = acc[A_AREA]
        acc[A_FIRST_WALL_PERIM] = acc[A_PERIM]
    if edge == AIR_AT_WALL or (edge == FRONT_AT_WALL and iprm[I_STOP_AT_AIR] == 0):
        cnt[C_STOP] = STOP_WALL
        return STOP_WALL
    return RUNNING


@kernel
def _reached_wall(st, ids, n):
    """Has the air, or the compact front ahead of it, reached a stop wall?

    AIR_AT_WALL if a new node is within P_MARGIN of a wall whose bit is set in
    I_STOP_WALLS, else FRONT_AT_WALL if a new node's link cell (the outer
    boundary of its front) lies in the outermost ring of cells along such a
    wall, else NOT_AT_WALL.
    """
    nf, ni, conc, prm = st.node_float, st.node_int, st.concentration, st.params
    walls = st.switches[I_STOP_WALLS]
    found = NOT_AT_WALL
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
                return AIR_AT_WALL
            if cell >= 0 and (
                (wall == LEFT and ci == 0)
                or (wall == RIGHT and ci == nx - 1)
                or (wall == BOTTOM and cj == 0)
                or (wall == TOP and cj == ny - 1)
            ):
                found = FRONT_AT_WALL
    return found
