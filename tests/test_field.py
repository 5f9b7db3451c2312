"""The bead field: link search, exact rasterization, correlated noise, beads."""

import numpy as np
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from frictional_fingers.analysis import polygon_area, polygon_perimeter
from frictional_fingers.kernels import field
from frictional_fingers.kernels.field import (
    AIR,
    COMPACT,
    FULL,
    add_beads,
    bead_mass,
    clipped_area,
    correlated_noise,
    direction_offsets,
    find_any_cell,
    find_link,
    initial_flags,
    rasterize_loop,
    rasterize_polygon,
    rasterize_triangle,
    sorted_offsets,
)

EPS = np.finfo(float).eps


# --------------------------------------------------------------------------
# link search


def flags_of(conc, airmask):
    """The field's flag byte: AIR for cells inside the air, COMPACT for full ones."""
    return initial_flags(conc, airmask.astype(float))


def link_candidates(px, py, nrx, nry, conc, airmask, dg, lmax, cos_half):
    """Brute force over every cell with the rules of SPEC section 3.

    Returns the candidates' flat indices (increasing) and centre distances.
    The centre offset and distance use the kernel's float expressions
    ((i + 1/2) dg - px, sqrt(vx^2 + vy^2)), so distances compare bit for bit.
    """
    ny, nx = conc.shape
    jj, ii = np.mgrid[0:ny, 0:nx]
    vx = (ii + 0.5) * dg - px
    vy = (jj + 0.5) * dg - py
    d = np.sqrt(vx * vx + vy * vy)
    ok = (d <= lmax) & (vx * nrx + vy * nry >= d * cos_half) & (airmask == 0) & (conc < FULL)
    flat = np.flatnonzero(ok)
    return flat, d.ravel()[flat]


def brute_force_link(px, py, nrx, nry, conc, airmask, dg, lmax, cos_half):
    """Min distance, ties to the smaller flat index; (-1, inf) if no candidate."""
    flat, dist = link_candidates(px, py, nrx, nry, conc, airmask, dg, lmax, cos_half)
    if len(flat) == 0:
        return -1, np.inf
    k = np.argmin(dist)  # the first minimum: the smallest flat index among ties
    return int(flat[k]), float(dist[k])


@st.composite
def link_problems(draw):
    ny = draw(st.integers(3, 24))
    nx = draw(st.integers(3, 24))
    dg = draw(st.sampled_from([0.4 * 2.0 / 3.0, 0.25, 0.5, 1.0, 0.3]))
    conc = draw(hnp.arrays(float, (ny, nx), elements=st.sampled_from([0.0, 0.1, 0.3, 0.9, 1.0])))
    airmask = draw(hnp.arrays(np.uint8, (ny, nx), elements=st.sampled_from([0, 0, 0, 1])))
    # a node inside the grid; multiples of dg / 2 put it on cell corners,
    # edges and centres, where distance ties are common
    fx = draw(
        st.one_of(
            st.floats(0, nx, exclude_max=True), st.integers(0, 2 * nx - 1).map(lambda k: k / 2)
        )
    )
    fy = draw(
        st.one_of(
            st.floats(0, ny, exclude_max=True), st.integers(0, 2 * ny - 1).map(lambda k: k / 2)
        )
    )
    px, py = fx * dg, fy * dg
    assume(px < nx * dg and py < ny * dg)
    angle = draw(st.one_of(st.floats(0, 2 * np.pi), st.sampled_from([0, np.pi / 2, np.pi])))
    nrx, nry = np.cos(angle), np.sin(angle)
    lmax = dg * draw(st.floats(1.0, 12.0))
    sector = draw(st.floats(30, 360))
    return px, py, nrx, nry, conc, airmask, dg, lmax, np.cos(np.radians(sector) / 2)


@settings(deadline=None, max_examples=600)
@given(link_problems())
def test_find_link_matches_brute_force(problem):
    px, py, nrx, nry, conc, airmask, dg, lmax, cos_half = problem
    offsets, offdist = sorted_offsets(lmax / dg + 1.0)
    flags = flags_of(conc, airmask)
    cell, dist = find_link(px, py, nrx, nry, flags, dg, offsets, offdist, lmax, cos_half)
    flat, cand = link_candidates(px, py, nrx, nry, conc, airmask, dg, lmax, cos_half)
    want_cell, want_dist = brute_force_link(px, py, nrx, nry, conc, airmask, dg, lmax, cos_half)
    if want_cell < 0:
        event("no candidate")
        assert (cell, dist) == (-1, np.inf)
        return
    # distances are computed by the same float expressions, so a cell's
    # distance must match bit for bit
    assert cell in flat
    assert dist == cand[flat == cell][0]
    # Exact ties (and near-ties within rounding, 1e-12 dg) between cells are
    # checked by test_find_link_ties below, which exposes a rounding bug in
    # the early stop; here the answer must be one of the nearest cells, and
    # it must be the brute-force answer exactly whenever that is unique.
    near = flat[cand <= want_dist + 1e-12 * dg]
    if len(near) == 1:
        event("unique nearest")
        assert (cell, dist) == (want_cell, want_dist)
    else:
        event("tie")
        assert cell in near
        assert dist == pytest.approx(want_dist, rel=0, abs=1e-12 * dg)


@pytest.mark.parametrize(
    ("dg", "fx", "fy", "masked", "want"),
    [
        # node on the corner of four cells, all at the same distance: the
        # documented tie rule asks for the smallest flat index, 1 * 10 + 0;
        # find_link returns 20 (cell (0, 2))
        (0.4 * 2 / 3, 1, 2, [], 10),
        # node on a corner, its two upper cells masked: cell 50 (0, 5) is
        # 0.07071067811865478 mm away, find_link returns 51 at 0.0707106781186548
        (0.1, 1, 6, [(6, 0), (6, 1)], 50),
    ],
)
def test_find_link_ties(dg, fx, fy, masked, want):
    conc = np.full((10, 10), 0.3)
    airmask = np.zeros((10, 10), np.uint8)
    for j, i in masked:
        airmask[j, i] = 1
    px, py = fx * dg, fy * dg
    lmax, cos_half = 1.0, -1.0  # every direction
    offsets, offdist = sorted_offsets(lmax / dg + 1.0)
    assert brute_force_link(px, py, 1.0, 0.0, conc, airmask, dg, lmax, cos_half)[0] == want
    flags = flags_of(conc, airmask)
    cell, _ = find_link(px, py, 1.0, 0.0, flags, dg, offsets, offdist, lmax, cos_half)
    assert cell == want


def test_find_link_examples():
    flags = np.zeros((10, 10), np.uint8)
    dg = 1.0
    offsets, offdist = sorted_offsets(4.0)
    cos45 = np.cos(np.radians(45))
    # a node at a cell centre is at distance 0 of its own cell: a candidate
    # in any direction
    assert find_link(5.5, 5.5, 1.0, 0.0, flags, dg, offsets, offdist, 3.0, cos45) == (55, 0.0)
    # with its own cell in the air, looking along +x: cell (6, 5) at 1 mm
    flags[5, 5] = AIR
    assert find_link(5.5, 5.5, 1.0, 0.0, flags, dg, offsets, offdist, 3.0, cos45) == (56, 1.0)
    # compact and air cells are skipped: next are (7, 4) and (7, 6) at sqrt(5), the
    # tie goes to the smaller flat index
    flags[5, 6] = COMPACT
    flags[5, 7] = AIR | COMPACT
    cell, dist = find_link(5.5, 5.5, 1.0, 0.0, flags, dg, offsets, offdist, 3.0, cos45)
    assert cell == 4 * 10 + 7 and dist == pytest.approx(np.sqrt(5))
    # looking along -y instead
    cell, dist = find_link(5.5, 5.5, 0.0, -1.0, flags, dg, offsets, offdist, 3.0, cos45)
    assert (cell, dist) == (45, 1.0)
    # nothing in range
    assert find_link(5.5, 5.5, 1.0, 0.0, flags, dg, offsets, offdist, 0.5, 0.0) == (-1, np.inf)


def test_initial_flags():
    conc = np.array([[0.3, 1.0, FULL, np.nextafter(FULL, 0)]])
    air = np.array([[0.5, 0.49, 1.0, 0.0]])
    np.testing.assert_array_equal(initial_flags(conc, air), [[AIR, COMPACT, AIR | COMPACT, 0]])
    assert initial_flags(conc, air).dtype == np.uint8


@settings(deadline=None, max_examples=300)
@given(link_problems(), st.floats(-np.pi, np.pi, exclude_max=True))
def test_direction_binned_stencil_finds_the_same_link(problem, angle):
    # a search over the stencil of the normal's direction bin finds exactly
    # what a search over all offsets finds
    px, py, _, _, conc, airmask, dg, lmax, cos_half = problem
    nrx, nry = np.cos(angle), np.sin(angle)
    half = np.arccos(cos_half)
    assume(half < np.pi)  # a full circle: test_direction_offsets_full_circle (a bug)
    nbins = 64
    offsets, offdist, starts = direction_offsets(lmax / dg + 1.0, half, nbins)
    assert starts[0] == 0 and np.all(np.diff(starts) >= 0) and starts[-1] == len(offdist)
    # bin b covers normal angles [-pi + 2 pi b / nbins, -pi + 2 pi (b + 1) / nbins)
    b = min(int((angle + np.pi) / (2 * np.pi) * nbins), nbins - 1)
    lo, hi = starts[b], starts[b + 1]
    assert np.all(np.diff(offdist[lo:hi]) >= 0)  # each list sorted by distance
    full_o, full_d = sorted_offsets(lmax / dg + 1.0)
    flags = flags_of(conc, airmask)
    want = find_link(px, py, nrx, nry, flags, dg, full_o, full_d, lmax, cos_half)
    got = find_link(px, py, nrx, nry, flags, dg, offsets[lo:hi], offdist[lo:hi], lmax, cos_half)
    assert got == want


def test_direction_bins_are_narrower_than_the_disc():
    _offsets, _offdist, starts = direction_offsets(20.0, np.radians(45), 64)
    full = len(sorted_offsets(20.0)[1])
    sizes = np.diff(starts)
    assert len(starts) == 2 * 64 + 1  # 64 sector lists, then 64 edge lists
    assert np.all(sizes > 0) and np.all(sizes[:64] < 0.5 * full)  # a 90 deg sector + margins
    assert np.all(sizes[64:] < sizes[:64])  # the edges of a sector are narrower still


def test_turned_search_equals_full_search():
    """After the normal turns by at most MAX_TURN and more cells get flagged,
    the edge-list search from the old link finds what a full search finds, or
    declines (-2) for one of its two reasons only: the old link flagged since,
    or outside the turned normal's sector. With a fifth of the cells flagged
    anew, declines must stay a minority of the cases, or the turned search
    would be tested on too few."""
    counts = {"used": 0, "declined": 0}

    @settings(deadline=None, max_examples=300, derandomize=True, database=None)
    @given(
        link_problems(),
        st.floats(-np.pi, np.pi, exclude_max=True),
        st.floats(-field.MAX_TURN, field.MAX_TURN),
        st.integers(0, 2**32 - 1),
    )
    def check(problem, angle, turn, seed):
        px, py, _, _, conc, airmask, dg, lmax, cos_half = problem
        half = np.arccos(cos_half)
        nbins = 64
        offsets, offdist, starts = direction_offsets(lmax / dg + 1.0, half, nbins)
        full_o, full_d = sorted_offsets(lmax / dg + 1.0)
        flags = flags_of(conc, airmask)
        onx, ony = np.cos(angle), np.sin(angle)
        old, _ = find_link(px, py, onx, ony, flags, dg, full_o, full_d, lmax, cos_half)
        assume(old >= 0)
        rng = np.random.default_rng(seed)
        more = flags | (rng.random(flags.shape) < 0.2).astype(np.uint8) * 2  # flags only grow
        nnx, nny = np.cos(angle + turn), np.sin(angle + turn)
        nb = (len(starts) - 1) // 2
        b = nb + min(int((angle + np.pi) / (2 * np.pi) * nb), nb - 1)
        lo, hi = starts[b], starts[b + 1]
        got = field.find_link_turned(
            px,
            py,
            onx,
            ony,
            nnx,
            nny,
            old,
            more,
            dg,
            offsets[lo:hi],
            offdist[lo:hi],
            lmax,
            cos_half,
        )
        want = find_link(px, py, nnx, nny, more, dg, full_o, full_d, lmax, cos_half)
        if got[0] == -2:
            event("declined")
            counts["declined"] += 1
            nx = flags.shape[1]
            vx = (old % nx + 0.5) * dg - px
            vy = (old // nx + 0.5) * dg - py
            outside = vx * nnx + vy * nny < np.hypot(vx, vy) * cos_half
            assert more.flat[old] or outside
        else:
            event("turned search used")
            counts["used"] += 1
            assert got == want

    check()
    assert counts["used"] > 100 and counts["declined"] < counts["used"], counts


def test_direction_offsets_full_circle():
    """A 360 deg sector: whatever bin a normal falls in (computed as in
    stepper.search_link from the number of bins), it holds every offset."""
    _offsets, _offdist, starts = direction_offsets(10.0, np.pi, 64)
    full_o, _ = sorted_offsets(10.0)
    nbins = (len(starts) - 1) // 2  # sector lists, then edge lists
    for angle in np.linspace(-np.pi, np.pi, 97):
        b = int((angle + np.pi) / (2 * np.pi) * nbins) % nbins
        assert starts[b + 1] - starts[b] == len(full_o), f"angle {angle}"


def test_sorted_offsets():
    off, dist = sorted_offsets(3.5)
    assert np.all(np.diff(dist) >= 0)
    np.testing.assert_array_equal(dist, np.hypot(off[:, 0], off[:, 1]))
    # every offset within the radius, once
    r = np.arange(-4, 5)
    want = {(i, j) for i in r for j in r if np.hypot(i, j) <= 3.5}
    assert {tuple(o) for o in off} == want and len(off) == len(want)
    # ties in distance ordered by (dj, di), i.e. by flat index
    for d in np.unique(dist):
        group = off[dist == d]
        keys = [(dj, di) for di, dj in group]
        assert keys == sorted(keys)


def test_find_any_cell():
    flags = np.full((8, 9), COMPACT, np.uint8)
    conc, air = np.full(flags.shape, 0.3), np.zeros(flags.shape)

    def find(x, y, with_beads=False):
        return find_any_cell(x, y, flags, 0.5, conc, air, with_beads)

    assert find(1.0, 1.0) == -1  # grid full
    flags[7, 8] = 0
    assert find(0.1, 0.1) == 7 * 9 + 8  # anywhere in the grid
    flags[2, 3] = 0
    assert find(0.1, 0.1) == 2 * 9 + 3  # nearest
    flags[2, 3] = AIR
    assert find(0.1, 0.1) == 7 * 9 + 8
    # from outside the grid too
    assert find(-3.0, 100.0) == 7 * 9 + 8
    # with beads: a free cell that holds none is passed over
    flags[2, 3] = 0
    conc[2, 3] = 0.0
    assert find(0.1, 0.1) == 2 * 9 + 3 and find(0.1, 0.1, True) == 7 * 9 + 8
    air[7, 8] = 1.0  # (a free cell wholly covered: no liquid, no beads)
    assert find(0.1, 0.1, True) == -1


# --------------------------------------------------------------------------
# exact area rasterization

SCRATCH = np.empty((4, 8))


def _tri_area(x0, y0, x1, y1, x2, y2):
    return 0.5 * ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))


def _raster_tri(tri, dg, nx, ny):
    cells = np.empty(nx * ny, np.int64)
    dareas = np.empty(nx * ny)
    count = rasterize_triangle(*tri, dg, nx, ny, cells, dareas, 0, SCRATCH)
    return cells[:count], dareas[:count]


def test_clipped_area_simple():
    w = np.empty((4, 8))
    # unit right triangle, box containing it entirely; then half of it
    assert clipped_area(0, 0, 1, 0, 0, 1, -1, -1, 2, 2, *w) == 0.5
    assert clipped_area(0, 0, 0, 1, 1, 0, -1, -1, 2, 2, *w) == -0.5  # clockwise
    assert clipped_area(0, 0, 1, 0, 0, 1, 0, 0, 0.5, 0.5, *w) == 0.25  # box inside
    assert clipped_area(0, 0, 1, 0, 0, 1, 0.5, 0.5, 1, 1, *w) == 0.0  # box outside
    assert clipped_area(0, 0, 1, 0, 0, 1, 0, 0, 1, 0.5, *w) == pytest.approx(0.375, abs=1e-15)


coords = st.floats(0.0, 6.0, allow_nan=False)


@settings(deadline=None, max_examples=300)
@given(tri=st.tuples(*[coords] * 6), dg=st.sampled_from([0.4 * 2 / 3, 0.5, 0.37]))
def test_rasterize_triangle_sums_to_signed_area(tri, dg):
    nx = ny = int(np.ceil(6.0 / dg)) + 1  # the triangle lies inside the grid
    area = _tri_area(*tri)
    cells, dareas = _raster_tri(tri, dg, nx, ny)
    assert len(np.unique(cells)) == len(cells)
    total = dareas.sum() * dg * dg
    # rtol 1e-12 of the area, plus the rounding of each clipped piece's
    # shoelace sum in absolute coordinates (up to 6 mm): ~eps * 6^2 per piece
    # (measured 3.6e-15 for a 0.002 mm^2 triangle split over four cells)
    box = np.ptp(tri[0::2]) * np.ptp(tri[1::2])
    assert total == pytest.approx(area, rel=1e-12, abs=8 * EPS * 36.0 * max(len(cells), 1))
    # each cell holds at most its area, with the triangle's orientation sign
    assert np.all(np.abs(dareas) <= 1 + 1e-12)
    if abs(area) > 1e-9 * box:
        assert np.all(np.sign(dareas[np.abs(dareas) > 1e-12]) == np.sign(area))


def test_rasterize_triangle_orientation(rng):
    dg, nx, ny = 0.25, 30, 30
    for _ in range(20):
        p = rng.uniform(0.1, 7.4, (3, 2))
        tri = tuple(p.ravel())
        rev = tuple(p[::-1].ravel())
        c1, a1 = _raster_tri(tri, dg, nx, ny)
        c2, a2 = _raster_tri(rev, dg, nx, ny)
        o1, o2 = np.argsort(c1), np.argsort(c2)
        np.testing.assert_array_equal(c1[o1], c2[o2])
        np.testing.assert_allclose(a1[o1], -a2[o2], rtol=0, atol=1e-13)


def test_rasterize_triangle_ignores_parts_outside_the_grid():
    # the triangle (-1,-1) (3,-1) (-1,3) covers exactly the unit cells with i + j <= 0
    cells, dareas = _raster_tri((-1.0, -1.0, 3.0, -1.0, -1.0, 3.0), 1.0, 4, 4)
    total = dict(zip(cells.tolist(), dareas.tolist(), strict=True))
    assert total == {0: 1.0, 1: pytest.approx(0.5), 4: pytest.approx(0.5)}


def test_rasterize_triangle_accumulates_into_existing_cells():
    dg, nx, ny = 1.0, 4, 4
    cells = np.empty(16, np.int64)
    dareas = np.empty(16)
    count = rasterize_triangle(0.0, 0.0, 1.0, 0.0, 1.0, 1.0, dg, nx, ny, cells, dareas, 0, SCRATCH)
    count = rasterize_triangle(
        0.0, 0.0, 1.0, 1.0, 0.0, 1.0, dg, nx, ny, cells, dareas, count, SCRATCH
    )
    assert count == 1 and cells[0] == 0 and dareas[0] == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError, match="accumulator full"):
        rasterize_triangle(
            0.1, 0.1, 3.5, 0.1, 0.1, 3.5, dg, nx, ny, cells[:2], dareas[:2], 0, SCRATCH
        )


@st.composite
def star_polygons(draw, max_radius=None):
    """A star-shaped polygon (about its centre) inside [0, 12]^2, and the centre."""
    n = draw(st.integers(3, 40))
    cx = draw(st.floats(4.0, 8.0))
    cy = draw(st.floats(4.0, 8.0))
    gaps = np.array(draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n)))
    theta = np.cumsum(gaps) / gaps.sum() * 2 * np.pi * draw(st.floats(0.999, 1.0))
    steps = np.append(np.diff(theta), 2 * np.pi - theta[-1] + theta[0])
    # star-shaped about the centre: every angular step in (0, pi)
    assume(steps.min() > 1e-3 and steps.max() < np.pi - 1e-3)
    radii = np.array(draw(st.lists(st.floats(0.05, 3.9), min_size=n, max_size=n)))
    xy = np.stack([cx + radii * np.cos(theta), cy + radii * np.sin(theta)], axis=1)
    if draw(st.booleans()):
        xy = xy[::-1]  # clockwise
    return xy, (cx, cy)


@settings(deadline=None, max_examples=200)
@given(poly=star_polygons(), dg=st.sampled_from([0.4 * 2 / 3, 0.5, 0.3, 1.0]))
def test_rasterize_polygon_is_exact(poly, dg):
    xy, (cx, cy) = poly
    n = int(np.ceil(12.0 / dg)) + 1
    air = np.zeros((n, n))
    rasterize_polygon(xy[:, 0].copy(), xy[:, 1].copy(), dg, air)
    area = abs(polygon_area(xy))
    # total: rtol 1e-12, plus for thin spiky polygons of small area the
    # rounding of the edge walk: ~eps * (coordinates in cells) per boundary
    # cell, 64x over (measured worst ~1e-12 cell units for a 0.1 mm^2 star)
    crossings = polygon_perimeter(xy) / dg + len(xy)
    tol = 64 * EPS * (xy.max() / dg) * crossings * dg * dg
    assert air.sum() * dg * dg == pytest.approx(area, rel=1e-12, abs=tol)
    # per cell: the fan of triangles from the star centre tiles the polygon
    fan = _fan_coverage(xy, cx, cy, dg, n)
    np.testing.assert_allclose(air.ravel(), np.abs(fan), rtol=0, atol=1e-12)
    assert np.all((air >= 0) & (air <= 1))


def _fan_coverage(xy, cx, cy, dg, n):
    """Signed per-cell coverage of a star polygon summed over the triangles
    from its centre (cx, cy) to each edge: an independent reference."""
    fan = np.zeros(n * n)
    for a in range(len(xy)):
        b = (a + 1) % len(xy)
        cells, dareas = _raster_tri((cx, cy, *xy[a], *xy[b]), dg, n, n)
        np.add.at(fan, cells, dareas)
    return fan


def _raster_loop(xy, dg, nx, ny, buf_size=100_000):
    cells = np.empty(nx * ny, np.int64)
    dareas = np.empty(nx * ny)
    xs, ys = xy[:, 0].copy(), xy[:, 1].copy()
    count = rasterize_loop(xs, ys, len(xs), dg, nx, ny, cells, dareas, 0, np.empty(buf_size))
    return cells[: max(count, 0)], dareas[: max(count, 0)], count


@settings(deadline=None, max_examples=200)
@given(poly=star_polygons(), dg=st.sampled_from([0.4 * 2 / 3, 0.5, 0.3, 1.0]))
def test_rasterize_loop_is_exact_and_signed(poly, dg):
    xy, (cx, cy) = poly
    n = int(np.ceil(12.0 / dg)) + 1
    cells, dareas, count = _raster_loop(xy, dg, n, n)
    assert count >= 0 and len(np.unique(cells)) == len(cells)
    area = polygon_area(xy)  # signed: counter-clockwise loops count positive
    crossings = polygon_perimeter(xy) / dg + len(xy)
    tol = 64 * EPS * (xy.max() / dg) * crossings * dg * dg  # as for rasterize_polygon
    assert dareas.sum() * dg * dg == pytest.approx(area, rel=1e-12, abs=tol)
    got = np.zeros(n * n)
    got[cells] = dareas
    fan = _fan_coverage(xy, cx, cy, dg, n)
    # cells below the kernel's 1e-13 cut-off are left out
    np.testing.assert_allclose(got, fan, rtol=0, atol=1e-12)


def test_rasterize_loop_opposite_orientations_cancel():
    # a unit square cell, then reversed; then a bow tie whose lobes have
    # opposite orientations
    dg, n = 1.0, 5
    ccw = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    cells, dareas, _ = _raster_loop(ccw, dg, n, n)
    assert dict(zip(cells.tolist(), dareas.tolist(), strict=True)) == {6: pytest.approx(1.0)}
    cells, dareas, _ = _raster_loop(ccw[::-1], dg, n, n)
    assert dict(zip(cells.tolist(), dareas.tolist(), strict=True)) == {6: pytest.approx(-1.0)}
    # bow tie: the triangles (1,1)-(3,1)-(2,2) ccw and (2,2)-(1,3)-(3,3) cw
    bow = np.array([[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [3.0, 3.0]])
    cells, dareas, _ = _raster_loop(bow, dg, n, n)
    got = dict(zip(cells.tolist(), dareas.tolist(), strict=True))
    assert sum(got.values()) == pytest.approx(0.0, abs=1e-14)
    assert got == {
        6: pytest.approx(0.5),
        7: pytest.approx(0.5),
        11: pytest.approx(-0.5),
        12: pytest.approx(-0.5),
    }


def test_rasterize_loop_ignores_cells_outside_and_small_buffer():
    dg, n = 1.0, 4
    sq = np.array([[-1.0, -1.0], [1.5, -1.0], [1.5, 1.5], [-1.0, 1.5]])
    cells, dareas, _ = _raster_loop(sq, dg, n, n)
    got = dict(zip(cells.tolist(), dareas.tolist(), strict=True))
    assert got == {
        0: pytest.approx(1.0),
        1: pytest.approx(0.5),
        4: pytest.approx(0.5),
        5: pytest.approx(0.25),
    }
    # a window buffer too small for the loop's bounding box: -1
    assert _raster_loop(sq, dg, n, n, buf_size=4)[2] == -1
    # accumulates into an existing accumulator
    cells = np.empty(16, np.int64)
    dareas = np.empty(16)
    xs, ys = sq[:, 0].copy(), sq[:, 1].copy()
    count = rasterize_loop(xs, ys, 4, dg, n, n, cells, dareas, 0, np.empty(1000))
    count = rasterize_loop(xs, ys, 4, dg, n, n, cells, dareas, count, np.empty(1000))
    assert count == 4 and dareas[:4].sum() == pytest.approx(4.5)


def test_rasterize_polygon_full_cells_and_accumulation():
    # a square [1, 3]^2 on a unit grid covers four cells fully; a 0.5 offset
    # covers nine cells, the edge ones by halves and corners by quarters
    air = np.zeros((5, 5))
    sq = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]])
    rasterize_polygon(sq[:, 0].copy(), sq[:, 1].copy(), 1.0, air)
    want = np.zeros((5, 5))
    want[1:3, 1:3] = 1.0
    np.testing.assert_array_equal(air, want)
    air = np.zeros((5, 5))
    sq2 = sq + 0.5
    rasterize_polygon(sq2[:, 0].copy(), sq2[:, 1].copy(), 1.0, air)
    want = np.array([[0.25, 0.5, 0.25], [0.5, 1.0, 0.5], [0.25, 0.5, 0.25]])
    np.testing.assert_allclose(air[1:4, 1:4], want, atol=1e-15)
    assert air.sum() == pytest.approx(4.0, abs=1e-14)
    # the routine adds to the field
    rasterize_polygon(sq2[:, 0].copy(), sq2[:, 1].copy(), 1.0, air)
    assert air.sum() == pytest.approx(8.0, abs=1e-14)


def test_rasterize_circle_cells_inside_are_full():
    dg, r, c = 2.0 / 3.0 * 0.4, 2.0, 5.0
    th = 2 * np.pi * np.arange(31) / 31
    xy = np.stack([c + r * np.cos(th), c + r * np.sin(th)], axis=1)
    n = 38
    air = np.zeros((n, n))
    rasterize_polygon(xy[:, 0].copy(), xy[:, 1].copy(), dg, air)
    jj, ii = np.mgrid[0:n, 0:n]
    # cells whose farthest corner is inside the inscribed circle of the polygon
    corner = np.hypot(
        np.maximum(abs(ii * dg - c), abs((ii + 1) * dg - c)),
        np.maximum(abs(jj * dg - c), abs((jj + 1) * dg - c)),
    )
    inside = corner < r * np.cos(np.pi / 31)
    assert inside.sum() > 100
    np.testing.assert_allclose(air[inside], 1.0, rtol=0, atol=1e-12)
    outside = np.hypot((ii + 0.5) * dg - c, (jj + 0.5) * dg - c) > r + dg
    # zero up to the rounding residue of the running row sums (~1e-16 right
    # of the polygon: the accumulation scheme's edge contributions cancel only
    # to rounding)
    np.testing.assert_allclose(air[outside], 0.0, rtol=0, atol=1e-14)
    assert air.sum() * dg * dg == pytest.approx(polygon_area(xy), rel=1e-12)


# --------------------------------------------------------------------------
# correlated noise


def test_correlated_noise_bounds_mean_and_correlation():
    amp = 0.05
    f = correlated_noise((1000, 1000), 50, amp, np.random.default_rng(7))
    assert f.shape == (1000, 1000)
    assert np.all(np.abs(f) <= amp)
    # not constant, and uses most of the range
    assert f.std() > 0.2 * amp and np.ptp(f) > amp
    # the mean of 22 x 22 independent coarse values uniform in [-a, a] has
    # std a / sqrt(3) / 22 = 0.026 a: 0.15 a is ~6 sigma
    assert abs(f.mean()) < 0.15 * amp

    def corr(a, b):
        return np.corrcoef(a.ravel(), b.ravel())[0, 1]

    # neighbours (and 5 cells apart, a tenth of the lattice spacing) are
    # nearly equal: the interpolant is smooth on the scale of the spacing
    assert corr(f[:, :-1], f[:, 1:]) > 0.99
    assert corr(f[:-1, :], f[1:, :]) > 0.99
    assert corr(f[:, :-5], f[:, 5:]) > 0.9
    # 5 lattice spacings apart the coarse values are independent
    assert abs(corr(f[:, :-250], f[:, 250:])) < 0.2


def test_correlated_noise_seeded_and_small_spacing():
    a = correlated_noise((60, 80), 10, 0.1, np.random.default_rng(3))
    b = correlated_noise((60, 80), 10, 0.1, np.random.default_rng(3))
    c = correlated_noise((60, 80), 10, 0.1, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # spacing 1: every cell nearly independent of its neighbour
    d = correlated_noise((200, 200), 1, 0.1, np.random.default_rng(3))
    assert np.all(np.abs(d) <= 0.1)
    assert np.corrcoef(d[:, :-1].ravel(), d[:, 1:].ravel())[0, 1] < 0.8


@pytest.mark.parametrize(("shape", "spacing"), [((10, 12), 50), ((3, 200), 50), ((75, 75), 2)])
def test_correlated_noise_shapes(shape, spacing):
    f = correlated_noise(shape, spacing, 0.05, np.random.default_rng(0))
    assert f.shape == shape
    assert np.all(np.isfinite(f)) and np.all(np.abs(f) <= 0.05)
    assert np.ptp(f) > 0


def test_correlated_noise_zero_amplitude():
    np.testing.assert_array_equal(
        correlated_noise((20, 30), 5, 0.0, np.random.default_rng(0)), np.zeros((20, 30))
    )


# --------------------------------------------------------------------------
# beads


@settings(deadline=None, max_examples=300)
@given(
    conc=st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 0.5, 1.0 - 1e-12])),
    air=st.one_of(st.floats(0.0, 1.0, exclude_max=True), st.sampled_from([0.0, 0.75])),
    mass=st.one_of(st.floats(0.0, 2.0), st.floats(0.0, 1e-6)),
)
def test_add_beads_capacity_and_mass(conc, air, mass):
    c = np.array([[0.2, conc]])
    a = np.array([[0.0, air]])
    flags = initial_flags(c, a)
    f0 = flags[0, 1]
    before = c[0, 1] * (1.0 - a[0, 1])
    cap = (1.0 - conc) * (1.0 - air)
    touched = np.zeros(1, np.uint8)
    rest = add_beads(c, a, flags, touched, 1, mass)
    assert touched[0] == 1  # cell 1's run, for the next snapshot to compare
    after = c[0, 1] * (1.0 - a[0, 1])
    assert c[0, 0] == 0.2 and a[0, 1] == air and flags[0, 0] == 0  # nothing else touched
    assert 0.0 <= rest <= mass
    # the capacity (1 - conc)(1 - air) is respected: conc never exceeds 1
    assert conc <= c[0, 1] <= 1.0
    if mass >= cap:
        assert c[0, 1] == 1.0 and rest == mass - cap
    else:
        assert rest == 0.0
    # COMPACT set exactly when the cell is full; other bits kept
    assert bool(flags[0, 1] & COMPACT) == (c[0, 1] >= FULL)
    assert flags[0, 1] & f0 == f0
    # mass moved into the cell plus the rest is the mass offered: exact up
    # to the rounding of the two or three operations (a few ulps of 1)
    assert (after - before) + rest == pytest.approx(mass, rel=0, abs=8 * EPS)


def test_add_beads_fills_in_steps():
    conc = np.array([0.4])
    air = np.array([0.5])
    flags = np.zeros(1, np.uint8)
    touched = np.zeros(1, np.uint8)
    assert add_beads(conc, air, flags, touched, 0, 0.1) == 0.0
    assert conc[0] == pytest.approx(0.6) and flags[0] == 0
    rest = add_beads(conc, air, flags, touched, 0, 1.0)  # capacity left 0.4 * 0.5 = 0.2
    assert conc[0] == 1.0 and rest == pytest.approx(0.8) and flags[0] == COMPACT
    assert add_beads(conc, air, flags, touched, 0, 0.3) == 0.3  # a full cell takes nothing


def test_bead_mass():
    conc = np.array([[0.5, 1.0], [0.25, 0.0]])
    air = np.array([[0.0, 0.5], [1.0, 0.2]])
    assert bead_mass(conc, air, 0.5) == pytest.approx((0.5 + 0.5) * 0.25)


def test_full_threshold():
    assert 1.0 >= field.FULL > np.nextafter(1.0, 0.0) - 1e-6
