"""The Simulation: exact bead mass, incremental geometry, the lazy queue, stops."""

import functools

import numpy as np
import pytest
from numba import njit

from frictional_fingers import Config, Result, Simulation, __version__, simulate, storage, theory
from frictional_fingers.analysis import (
    finger_tips,
    polygon_area,
    polygon_perimeter,
    sediment_pockets,
    self_crossings,
)
from frictional_fingers.kernels import chain as kchain
from frictional_fingers.kernels import deposits, links, loop
from frictional_fingers.kernels import state as S
from frictional_fingers.kernels.chain import (
    HPOS,
    KEY,
    LINK,
    MOBILE,
    NEXT,
    PREV,
    STAGNANT,
    STATE,
    X,
    Y,
    chain_order,
)
from frictional_fingers.kernels.field import AIR, COMPACT, FULL

SMALL = {"domain.width_mm": 30.0, "domain.height_mm": 30.0}
TINY = {"domain.width_mm": 20.0, "domain.height_mm": 20.0}
# Bead mass is only ever moved, never created or destroyed; the sums over
# ~10^4 cells of O(1) terms in a different order cost ~1e-14 relative, so
# 1e-12 is tight enough to catch a single lost cell (>= 1e-6 of the mass).
MASS_RTOL = 1e-12


def make(phi=0.3, seed=0, **overrides):
    return Simulation(Config.build(phi=phi, seed=seed, **{**SMALL, **overrides}))


# --------------------------------------------------------------------------
# (a) exact mass balance


@pytest.mark.parametrize("phi", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("initial_beads", ["front", "removed"])
def test_mass_is_conserved(phi, initial_beads):
    sim = make(phi, **{"domain.initial_beads": initial_beads})
    # the beads of the initial disc are in the front already (or gone)
    assert sim.mass_mm2 == pytest.approx(sim.mass_initial, rel=MASS_RTOL)
    if initial_beads == "front":
        # displaced beads counted in the initial mass: phi pi r0^2 within noise
        assert sim.mass_initial == pytest.approx(phi * 900.0, rel=0.25)
    for _ in range(4):
        sim.step(500)
        assert sim.mass_mm2 == pytest.approx(sim.mass_initial, rel=MASS_RTOL)
    assert sim.steps == 2000
    s = sim.summary()
    assert s["mass_relative_drift"] < 1e-9
    assert s["mass_final"] == sim.mass_mm2 and s["mass_initial"] == sim.mass_initial
    # concentrations stay physical
    conc = sim.concentration
    assert np.all(conc >= 0.0) and np.all(conc <= 1.0)
    assert np.all((sim.air_fraction >= 0.0) & (sim.air_fraction <= 1.0))


@pytest.mark.parametrize("mobile", [1, 5])
def test_stagnant_nodes_moved_along_keep_mass_and_the_count(mobile):
    # With fewer mobile nodes required than the segment moves, a move may take
    # stagnant nodes along: they are replaced by new nodes, their beads go to
    # the mobile ones, and the stagnant count follows.
    sim = make(0.5, seed=2, **{"numerics.mobile_nodes": mobile})
    dragged = 0
    nf, ni = sim.kernel_state.node_float, sim.kernel_state.node_int
    while sim.proceed and sim.steps < 2500:
        stagnant = sim.node_ids[sim.node_state == STAGNANT]
        where = nf[stagnant, X].copy()
        sim.step(1)
        dragged += int(np.sum((ni[stagnant, STATE] != STAGNANT) | (nf[stagnant, X] != where)))
        assert sim.n_stagnant == int(np.sum(sim.node_state == STAGNANT))
    assert dragged >= 5, dragged  # measured 11 with mobile_nodes = 5, 40 with 1
    assert sim.mass_mm2 == pytest.approx(sim.mass_initial, rel=MASS_RTOL)


def test_removed_initial_beads_lowers_the_mass():
    front = make(0.3, **{"domain.initial_beads": "front"})
    removed = make(0.3, **{"domain.initial_beads": "removed"})
    disc = np.pi * 2.0**2
    # the initial disc holds phi pi r0^2 of beads (noise +-0.05 around phi)
    diff = front.mass_initial - removed.mass_initial
    assert diff == pytest.approx(0.3 * disc, rel=0.2)


# --------------------------------------------------------------------------
# (b), (c) incremental geometry and topology


@pytest.mark.parametrize("phi", [0.1, 0.5])
def test_incremental_area_and_perimeter(phi):
    sim = make(phi)
    for _ in range(5):
        xy = sim.chain_xy
        # running sums of ~10^3 step increments of the exact polygon changes:
        # 1e-9 relative leaves ~10^4 roundings of slack
        assert sim.air_area_mm2 == pytest.approx(polygon_area(xy), rel=1e-9)
        assert sim.perimeter_mm == pytest.approx(polygon_perimeter(xy), rel=1e-9)
        assert sim.lambda_mm == pytest.approx(sim.air_area_mm2 / sim.perimeter_mm)
        assert len(xy) == sim.n_nodes
        sim.step(600)
    # the air grew
    assert sim.air_area_mm2 > 3 * np.pi * 2.0**2


def test_air_fraction_matches_chain_polygon():
    # the per-cell air fractions are the exact coverage of the air polygon,
    # so (far from the domain edge) they sum to the air area; rel 1e-9 covers
    # the rasterizer's dropped < 1e-13 residues over ~10^4 cell updates
    sim = make(0.3)
    sim.step(1500)
    dg = sim.grid_mm
    assert sim.air_fraction.sum() * dg * dg == pytest.approx(sim.air_area_mm2, rel=1e-9)


@pytest.mark.parametrize("phi", [0.1, 0.3, 0.5])
def test_final_chain_does_not_cross_itself(phi):
    sim = make(phi)
    sim.step(3000)
    assert self_crossings(sim.chain_xy) == 0
    assert sim.summary()["self_crossings"] == 0
    assert polygon_area(sim.chain_xy) > 0  # still counter-clockwise


# --------------------------------------------------------------------------
# (d) reproducibility


def test_same_config_same_run():
    a, b = make(0.3, seed=5), make(0.3, seed=5)
    a.step(1000)
    for _ in range(10):
        b.step(100)
    assert a.steps == b.steps == 1000
    np.testing.assert_array_equal(a.chain_xy, b.chain_xy)
    np.testing.assert_array_equal(a.concentration, b.concentration)
    np.testing.assert_array_equal(a.air_fraction, b.air_fraction)
    np.testing.assert_array_equal(a.thresholds, b.thresholds)
    assert a.p_min == b.p_min
    c = make(0.3, seed=6)
    c.step(1000)
    assert c.chain_xy.shape != a.chain_xy.shape or not np.array_equal(c.chain_xy, a.chain_xy)
    assert not np.array_equal(c.concentration, a.concentration)


def test_a_noise_width_in_mm_gives_the_field_of_its_cell_count():
    fine = {"numerics.node_spacing_mm": 0.2, "domain.width_mm": 30, "domain.height_mm": 30}
    by_cells = Simulation(Config.build(seed=3, **fine, **{"noise.correlation_cells": 100}))
    by_mm = Simulation(Config.build(seed=3, **fine, **{"noise.correlation_mm": 13.3333}))
    np.testing.assert_array_equal(by_mm.concentration, by_cells.concentration)
    small = {"domain.width_mm": 30, "domain.height_mm": 30}
    default = Simulation(Config.build(seed=3, **small))  # 50 cells of 0.267 mm
    same_width = Simulation(Config.build(seed=3, **small, **{"noise.correlation_mm": 13.3333}))
    np.testing.assert_array_equal(same_width.concentration, default.concentration)


def test_growing_node_storage_does_not_change_the_run():
    a, b = make(0.3, seed=2), make(0.3, seed=2)
    a.step(400)
    b.step(400)
    capacity = b.kernel_state.node_float.shape[0]
    b._grow()
    assert b.kernel_state.node_float.shape[0] == 2 * capacity
    a.step(600)
    b.step(600)
    np.testing.assert_array_equal(a.node_ids, b.node_ids)
    np.testing.assert_array_equal(a.chain_xy, b.chain_xy)
    np.testing.assert_array_equal(a.concentration, b.concentration)


# --------------------------------------------------------------------------
# (e) the lazy queue picks the exact argmin


def copy_state(st):
    return S.State(*(a.copy() for a in st))


def exact_argmin(st):
    """Brute force on a copy: re-evaluate every mobile node from scratch
    (geometry, link, key), then the min (key, id) over nodes whose middle
    ``numerics.mobile_nodes`` of the moving segment are mobile. Returns
    ((key, node), re-evaluated state)."""
    st = copy_state(st)
    nf, ni, cnt = st.node_float, st.node_int, st.counters
    h = st.switches[S.I_MOBILE_HALF]
    ids = chain_order(ni, int(cnt[S.C_HEAD]))
    for node in ids:
        links.evaluate_node(st, node, True)  # no-op unless mobile
    best = (np.inf, -1)
    for node in ids:
        p = q = node
        ok = ni[node, STATE] == MOBILE
        for _ in range(h):
            p, q = ni[p, PREV], ni[q, NEXT]
            ok = ok and ni[p, STATE] == MOBILE and ni[q, STATE] == MOBILE
        if ok:
            best = min(best, (nf[node, KEY], int(node)))
    return best, st


def check_pick(st):
    """pick on a copy equals the brute force; stored keys are lower bounds."""
    (key, node), exact = exact_argmin(st)
    got_node, got_key = links.pick(copy_state(st))
    # the same float operations on the same data: the key compares exactly
    assert (int(got_node), got_key) == (node, key)
    # every queued node's stored key is a lower bound of its exact threshold
    nf, heap, cnt = st.node_float, st.heap, st.counters
    queued = heap[: cnt[S.C_HEAP]]
    ex_nf, ex_ni = exact.node_float, exact.node_int
    still = queued[ex_ni[queued, STATE] == MOBILE]
    assert np.all(nf[still, KEY] <= ex_nf[still, KEY])
    return node, key


def perturb(st, rng, dg):
    """Fill some cells as deposits and the air do: stored keys stay lower bounds.

    The link cells of a few random mobile nodes become compact or join the
    air (those nodes' keys are now too low), and once in a while every cell
    around one node fills up, which stagnates it and makes its neighbours
    ineligible.
    """
    nf, ni = st.node_float, st.node_int
    conc, flags = st.concentration, st.flags
    mobile = np.flatnonzero((ni[:, STATE] == MOBILE) & (ni[:, LINK] >= 0))
    for node in rng.choice(mobile, size=min(12, len(mobile)), replace=False):
        cell = ni[node, LINK]
        if rng.random() < 0.8:
            conc.flat[cell] = 1.0
            flags.flat[cell] |= COMPACT
        else:
            flags.flat[cell] |= AIR
    if rng.random() < 0.3:
        node = rng.choice(mobile)
        ny, nx = conc.shape
        jj, ii = np.mgrid[0:ny, 0:nx]
        d = np.hypot((ii + 0.5) * dg - nf[node, X], (jj + 0.5) * dg - nf[node, Y])
        near = d < st.params[S.P_LMAX] + 2 * dg
        conc[near] = 1.0
        flags[near] |= COMPACT


@pytest.mark.parametrize(
    ("mode", "mobile"), [("per_move", 5), ("per_node", 5), ("per_node", 7), ("per_node", 1)]
)
def test_pick_is_the_exact_argmin(mode, mobile):
    sim = make(
        0.3, seed=3, **{"numerics.thickness_noise_mode": mode, "numerics.mobile_nodes": mobile}
    )
    sim.step(200)
    for _ in range(200):
        _node, key = check_pick(sim.kernel_state)
        assert sim.step(1) == "running"
        assert sim.p_min == key  # the threshold of the node that moved
    assert sim.steps == 400


@pytest.mark.parametrize(("phi", "mobile"), [(0.3, 5), (0.5, 5), (0.5, 7)])
def test_pick_is_the_exact_argmin_with_stale_links(phi, mobile):
    # In a plain run a node's link rarely goes stale (the nodes near a move
    # are re-evaluated anyway), so fill cells by hand as deposits would and
    # check the lazy refresh still finds the argmin.
    rng = np.random.default_rng(11)
    sim = make(phi, seed=4, **{"numerics.mobile_nodes": mobile})
    sim.step(300)
    stale_tops = 0
    for _ in range(60):
        st = copy_state(sim.kernel_state)
        perturb(st, rng, sim.grid_mm)
        (_key, node), _ = exact_argmin(st)
        stale_tops += int(st.heap[0]) != node  # the raw queue's top was wrong
        check_pick(st)
        sim.step(5)
    # the test is only meaningful if the queue's top was often not the answer
    assert stale_tops > 10


@njit
def _keys_off(st):
    """Queued mobile nodes whose link is current but whose key is not their
    threshold: the queue takes such a key as exact, so there must be none."""
    nf, ni = st.node_float, st.node_int
    off = 0
    for node in range(ni.shape[0]):
        if (
            ni[node, STATE] == MOBILE
            and ni[node, HPOS] >= 0
            and links.link_is_current(st, node)
            and links.node_key(st, node) != nf[node, KEY]
        ):
            off += 1
    return off


@pytest.mark.parametrize("overrides", [{}, {"numerics.deposit": "wedge_front"}])
def test_a_current_link_comes_with_its_exact_key(overrides):
    # The beads of a stretched front go to nodes beyond the moved stretch and
    # may send one of them to a new link without its neighbourhood being
    # re-evaluated; its key must follow (before the fix, 339 keys were off in
    # the 2,207 steps of this run, and 56 in 5,000 steps of the default run).
    sim = make(0.5, seed=0, **overrides)
    off = 0
    while sim.proceed and sim.steps < 3000:
        sim.step(1)
        off += _keys_off(sim.kernel_state)
    assert sim.steps >= 1500 and off == 0


def test_pick_with_no_mobile_node():
    sim = make(0.3)
    st = copy_state(sim.kernel_state)
    st.flags[:] |= COMPACT  # everything full: no node has a link
    assert links.pick(st) == (-1, np.inf)
    assert np.all(st.node_int[sim.node_ids, STATE] == STAGNANT)
    assert np.all(st.node_int[sim.node_ids, HPOS] == -1)
    assert st.counters[S.C_HEAP] == 0


def test_links_are_candidates():
    sim = make(0.3)
    sim.step(500)
    st = sim.kernel_state
    ni, conc, flags = st.node_int, st.concentration, st.flags
    # the flag byte agrees with the field
    np.testing.assert_array_equal((flags & AIR) != 0, sim.air_mask)
    assert np.all(((flags & COMPACT) != 0) == (conc >= FULL))
    assert np.all(sim.air_fraction[(flags & AIR) != 0] >= 0.5)
    n_links = 0
    for node in sim.node_ids:
        if ni[node, STATE] == MOBILE:
            cell = ni[node, LINK]
            assert cell >= 0
            if flags.flat[cell] == 0:
                n_links += 1
                assert conc.flat[cell] < FULL and not sim.air_mask.flat[cell]
    assert n_links > 0.5 * sim.n_nodes


# --------------------------------------------------------------------------
# (f) stop conditions


def test_small_domain_stops_at_the_edge():
    """A central injection's fronts reach the walls of a 20 mm cell and pile up there
    (edge_stop unset is "air" for radial: a front at a wall does not end the run);
    the cell, four Lambda across, fills with fronts before the air comes within a
    cell of a wall, so the run ends with every segment stagnant (at step 4035 of
    this seed, the front first at a wall at step 2780), never by "edge"."""
    cfg = Config.build(phi=0.3, **TINY)
    sim = Simulation(cfg)
    reason = sim.run(chunk=1000)
    assert reason == "all_stagnant"
    assert not sim.proceed
    xy = sim.chain_xy
    assert np.all((xy > 0) & (xy < 20.0))
    assert sim.mass_mm2 == pytest.approx(sim.mass_initial, rel=MASS_RTOL)
    steps = sim.steps
    assert sim.step(100) == reason and sim.steps == steps  # stopped for good
    # the front reached a wall well before the end, and the chain sits within a
    # front's reach (L_max and two cells) of the walls
    assert 0 < sim.summary()["edge_step"] < steps
    margin = 2 * sim.grid_mm + cfg.max_thickness
    assert xy.min() < margin or xy.max() > 20.0 - margin


def test_max_steps_limit():
    sim = make(0.3, **{"limits.max_steps": 250})
    assert sim.step(100) == "running" and sim.steps == 100
    assert sim.step(1000) == "max_steps" and sim.steps == 250
    assert not sim.proceed
    sim2 = make(0.3, **{"limits.max_steps": 250})
    assert sim2.run(chunk=60) == "max_steps" and sim2.steps == 250


def test_max_air_area_limit():
    limit = 40.0
    sim = make(0.3, **{"limits.max_air_area_mm2": limit})
    assert sim.run(chunk=500) == "max_air_area"
    # stops at the first step that reaches the area; one segment move sweeps
    # at most ~ (2h+1) spacing x move = 0.1 mm^2, so 1 mm^2 is generous
    assert limit <= sim.air_area_mm2 < limit + 1.0


def test_max_time_limit():
    sim = make(0.3, **{"limits.max_time_s": 30.0, "limits.max_air_area_mm2": 500.0})
    assert sim.run(chunk=500) == "max_time"
    # t = h (A - A0) / q: one step (< 1 mm^2 of air, as above) is < h / q seconds
    flow = sim.config.flow
    assert 30.0 <= sim.time_s < 30.0 + flow.gap_mm * 1.0 / flow.flux_mm3_per_s


def test_max_steps_zero_means_no_limit():
    sim = make(0.3, **{"limits.max_steps": 0})
    sim.step(10)  # must not hang: one call
    assert sim.steps == 10


# --------------------------------------------------------------------------
# (g) model variants


@pytest.mark.parametrize(
    "overrides",
    [
        {"numerics.thickness_noise_mode": "per_node"},
        {"numerics.thickness_noise_mode": "per_move"},
        {"numerics.thickness_noise_mode": "per_evaluation"},
        {"numerics.thickness_noise_mode": "per_update"},
        {"numerics.deposit": "link"},
        {"numerics.deposit": "wedge_front"},
        {"numerics.front_stretch": False},
        {"numerics.front_stretch_area": "annulus"},
        {"numerics.curvature_fit": "least_squares"},
        {"numerics.stretch_length": "spacing"},
        {"numerics.stretch_length": "move"},
        {"model.yield_law": "janssen", "model.janssen_length_mm": 2.0},
        {"noise.mode": "relative"},
        {"noise.amplitude": 0.0, "numerics.thickness_noise": 0.0},
        {"model.gradient": 0.3, "model.uphill_deg": 30.0},
        {"numerics.segment_nodes": 3, "numerics.sector_deg": 180.0},
        {"numerics.segment_nodes": 9, "numerics.curvature_neighbours": 6},
        {"numerics.max_thickness_mm": 2.0, "phi": 0.2},
        {"numerics.mobile_nodes": 1, "phi": 0.5},
        {"numerics.mobile_nodes": 7},
        {"numerics.mobile_nodes": 3, "numerics.thickness_noise_mode": "per_evaluation", "phi": 0.5},
    ],
    ids=lambda o: ",".join(f"{k.split('.')[-1]}={v}" for k, v in o.items()),
)
def test_variants_conserve_mass(overrides):
    overrides = dict(overrides)
    phi = overrides.pop("phi", 0.3)
    sim = make(phi, seed=1, **overrides)
    sim.step(400)
    assert sim.steps == 400 or sim.stop_reason != "running"
    assert sim.steps > 100
    assert sim.mass_mm2 == pytest.approx(sim.mass_initial, rel=MASS_RTOL)
    xy = sim.chain_xy
    assert sim.air_area_mm2 == pytest.approx(polygon_area(xy), rel=1e-9)
    assert self_crossings(xy) == 0
    assert np.isfinite(sim.p_min)


def test_full_circle_sector_runs():
    sim = make(0.3, seed=1, **{"numerics.sector_deg": 360.0})
    sim.step(100)
    assert sim.steps == 100 and sim.n_stagnant < sim.n_nodes


@pytest.mark.parametrize("mode", ["per_evaluation", "per_update"])
def test_redrawn_noise_is_reproducible(mode):
    a = make(0.3, seed=9, **{"numerics.thickness_noise_mode": mode})
    b = make(0.3, seed=9, **{"numerics.thickness_noise_mode": mode})
    a.step(300)
    b.step(150)
    b.step(150)
    np.testing.assert_array_equal(a.chain_xy, b.chain_xy)
    np.testing.assert_array_equal(a.kernel_state.rng, b.kernel_state.rng)


def wedge_cells_by_brute_force(st, node):
    """Free cells of a node's wedge on a straight chain in the order they are
    filled (distance from the centre of the node's cell, ties by row then
    column): the normals are parallel, so the wedge is the strip between
    the mid-points to the two neighbours, cut to the link sector and L_max."""
    nf, ni, flags, prm = st.node_float, st.node_int, st.flags, st.params
    dg = prm[S.P_GRID]
    x, y = nf[node, X], nf[node, Y]
    lo = 0.5 * (x + nf[ni[node, PREV], X])
    hi = 0.5 * (x + nf[ni[node, NEXT], X])
    lo, hi = min(lo, hi), max(lo, hi)
    jj, ii = np.indices(flags.shape)
    cx, cy = (ii + 0.5) * dg, (jj + 0.5) * dg
    d = np.hypot(cx - x, cy - y)
    ok = (
        (flags == 0)
        & (d <= prm[S.P_LMAX])
        & (cy - y >= d * prm[S.P_COS_HALF])
        & (cx >= lo)
        & (cx <= hi)
    )
    cells = np.flatnonzero(ok)
    own = np.hypot(cx - (np.floor(x / dg) + 0.5) * dg, cy - (np.floor(y / dg) + 0.5) * dg)
    return cells[np.argsort(np.round(own.ravel()[cells] / dg, 12), kind="stable")]


@pytest.mark.parametrize("from_link", [False, True])
def test_wedge_deposit_fills_the_strip_ahead_nearest_first(from_link):
    """A straight front (line geometry, no noise): a node's beads go to the
    free cells straight ahead of it, between the mid-points to its
    neighbours, nearest first, exactly as much as it was given; the same
    whether the node has its link (the scan starts at the link distance, a
    lower bound of its free cells) or, as a moved node, none yet (it finds
    it first)."""
    sim = make(
        0.3,
        seed=2,
        **{"domain.geometry": "line", "noise.amplitude": 0.0, "numerics.thickness_noise": 0.0},
    )
    st = sim.kernel_state
    nf, conc, air = st.node_float, st.concentration, st.air
    node = sim.node_ids[len(sim.node_ids) // 2]
    assert nf[node, kchain.NX] == pytest.approx(0.0, abs=1e-12)  # normal +y
    expected = wedge_cells_by_brute_force(st, node)
    room = (1.0 - conc.ravel()[expected]) * (1.0 - air.ravel()[expected])
    mass = room[:3].sum() + 0.5 * room[3]  # fills three cells and half a fourth
    before = conc.copy()
    ni = st.node_int
    assert ni[node, LINK] >= 0 and nf[node, kchain.DIST] > 0.5
    if not from_link:
        ni[node, LINK] = -1  # as for a moved node
    rest = deposits._deposit_in_wedge(st, node, mass)
    assert ni[node, LINK] >= 0  # found before the scan
    assert rest == 0.0
    changed = np.flatnonzero(conc.ravel() != before.ravel())
    np.testing.assert_array_equal(np.sort(changed), np.sort(expected[:4]))
    np.testing.assert_array_equal(conc.ravel()[expected[:3]], 1.0)
    added = ((conc - before) * (1.0 - air)).sum()
    assert added == pytest.approx(mass, rel=1e-12)


def deposit_ahead_of_a_deep_strip(deposit, depth=1.6, mass=0.5):
    """Compact the strip ahead of one node of a straight front (line, no
    noise, front 0.81 mm thick) out to ``depth`` mm, leave the strips beside
    it alone, and give the node ``mass`` beads through its wedge. Returns
    (mass not placed, gain per cell, the strip's cells beyond ``depth``, the
    node's link distance + one cell, mm)."""
    sim = make(
        0.3,
        seed=2,
        **{
            "domain.geometry": "line",
            "noise.amplitude": 0.0,
            "numerics.thickness_noise": 0.0,
            "numerics.deposit": deposit,
        },
    )
    st = sim.kernel_state
    nf, conc, air, flags = st.node_float, st.concentration, st.air, st.flags
    dg = st.params[S.P_GRID]
    node = sim.node_ids[len(sim.node_ids) // 2]
    strip = wedge_cells_by_brute_force(st, node)
    d = np.hypot(
        (strip % conc.shape[1] + 0.5) * dg - nf[node, X],
        (strip // conc.shape[1] + 0.5) * dg - nf[node, Y],
    )
    conc.flat[strip[d <= depth]] = 1.0
    flags.flat[strip[d <= depth]] |= COMPACT
    before = conc.copy()
    rest = deposits._deposit_in_wedge(st, node, mass)
    return rest, (conc - before) * (1.0 - air), strip[d > depth], nf[node, kchain.DIST] + dg


def test_wedge_fills_its_strip_deeper_than_the_front():
    rest, gained, beyond, _ = deposit_ahead_of_a_deep_strip("wedge")
    assert rest == 0.0
    assert gained.ravel()[beyond].sum() == pytest.approx(0.5, rel=1e-12)


def test_wedge_front_fills_only_as_deep_as_the_front():
    """``wedge_front`` takes beads into a wedge only out to the node's link
    distance plus one cell. Here the link is beside the 1.6 mm strip, closer
    than that, so nothing goes into the strip and all comes back to the
    caller (which gives it to the link)."""
    rest, gained, _, reach = deposit_ahead_of_a_deep_strip("wedge_front")
    assert reach < 1.6
    assert rest == 0.5 and not gained.any()


def shed_on_a_straight_front(pick, **overrides):
    """Shed 0.6 of the beads of three moved nodes (1 each) with reach 1 mm on
    a straight line front (0.4 mm spacing, no noise; the receivers from the
    end of the moved stretch, ``stretch_start_mm = 0``, unless ``overrides``
    say otherwise); ``pick(ids)`` gives (moved ids, node before, node after).
    Checks that the moved nodes keep 0.8 each and no cell lost beads; returns
    (nf, ids, beads gained per grid column, column centres x in mm)."""
    sim = make(
        0.3,
        seed=2,
        **{
            "domain.geometry": "line",
            "noise.amplitude": 0.0,
            "numerics.thickness_noise": 0.0,
            "numerics.stretch_start_mm": 0.0,
            **overrides,
        },
    )
    st = sim.kernel_state
    nf, conc, air = st.node_float, st.concentration, st.air
    ids = sim.node_ids
    moved, before, after = pick(ids)
    masses = np.ones(3)
    old = conc * (1.0 - air)
    deposits.shed_stretched_front(st, moved, masses, 3, before, after, 0.6, 1.0)
    np.testing.assert_allclose(masses, 0.8, rtol=1e-14)
    gained = conc * (1.0 - air) - old
    assert gained.min() >= 0.0
    assert gained.sum() == pytest.approx(0.6, rel=1e-12)
    cx = (np.arange(conc.shape[1]) + 0.5) * st.params[S.P_GRID]
    return nf, ids, gained.sum(axis=0), cx


def around_the_middle(ids):
    mid = len(ids) // 2
    return ids[mid - 1 : mid + 2], ids[mid - 2], ids[mid + 2]


def test_stretched_front_goes_to_the_sides():
    """The shed beads leave the new nodes in proportion and go, in equal
    parts, ahead of the nodes within ``reach`` of chain on either side (on a
    straight chain with 0.4 mm spacing and reach 1 mm: three nodes a side)."""
    nf, ids, gained, cx = shed_on_a_straight_front(around_the_middle)
    dg = cx[1] - cx[0]
    mid = len(ids) // 2
    for end, outward in ((ids[mid - 2], ids[mid - 4]), (ids[mid + 2], ids[mid + 4])):
        lo, hi = sorted((nf[end, X], nf[outward, X]))
        near = (cx >= lo - 0.2 - dg) & (cx <= hi + 0.2 + dg)
        assert gained[near].sum() == pytest.approx(0.3, rel=1e-12)


def test_stretched_front_at_a_wall_goes_to_the_mirror_image_too():
    """A moved stretch that ends on a wall sheds, on its wall side, to the
    mirror images of the nodes within ``reach`` beyond the wall, whose
    shares come back to the nodes they mirror (by the symmetry of the mirror
    move). Straight line front, spacing 0.4 mm, reach 1 mm, the first three
    nodes moved (ids[0] on the wall at x = 30 mm): ids[1] and ids[2] on the
    wall side, ids[3..5] on the other, 0.12 each."""
    nf, ids, gained, cx = shed_on_a_straight_front(lambda ids: (ids[:3], -1, ids[3]))
    assert nf[ids[0], X] == 30.0 and nf[ids[1], X] == pytest.approx(29.6)
    wall_side = cx > 0.5 * (nf[ids[2], X] + nf[ids[3], X])
    assert gained[wall_side].sum() == pytest.approx(0.24, rel=1e-12)
    beyond = cx < 0.5 * (nf[ids[5], X] + nf[ids[6], X])
    assert gained[~wall_side & ~beyond].sum() == pytest.approx(0.36, rel=1e-12)


def test_stretched_front_from_a_physical_distance():
    """With ``numerics.stretch_start_mm`` the receivers begin that far along
    the chain from the moved stretch's middle node, not at its end. Straight
    front, spacing 0.4 mm, three nodes moved (the middle one 0.8 mm from the
    first fixed node), reach 1 mm, start 2 mm: the nodes 2.0, 2.4 and 2.8 mm
    from the middle on either side, 0.1 each."""
    nf, ids, gained, cx = shed_on_a_straight_front(
        around_the_middle, **{"numerics.stretch_start_mm": 2.0}
    )
    x0 = nf[ids[len(ids) // 2], X]
    for sign in (-1.0, 1.0):  # 0.1 each at 2.0, 2.4, 2.8 mm, nothing nearer
        far = sign * (cx - x0)
        assert gained[(far > 1.8) & (far < 3.0)].sum() == pytest.approx(0.3, rel=1e-12)
        assert gained[(far > -0.2) & (far < 1.8)].sum() == 0.0


def test_a_checkpoint_from_before_a_new_parameter_resumes():
    """Checkpoints written before P_STRETCH_START, I_MOBILE_HALF and C_FIRST_WALL
    were added hold 16 float and 8 integer parameters and 13 counters; they
    resume with the config's values for the new parameters (a run file's
    config gives the whole segment for mobile_nodes, Config.from_written) and
    zero for the new counters, and continue bit for bit."""
    cfg = Config.build(phi=0.3, seed=4, **TINY, **{"numerics.mobile_nodes": 7})
    sim = Simulation(cfg)
    sim.step(300)
    state, copy = sim.state(), sim.state()  # from_state takes the arrays over: two copies
    v1 = {old: copy[new] for old, new in storage.V1_NAMES.items()}
    v1.update({k: v for k, v in copy.items() if k not in storage.V1_NAMES.values()})
    v1.update(prm=v1["prm"][:16], iprm=v1["iprm"][:8], cnt=v1["cnt"][:13], acc=v1["acc"][:4])
    b = _resumed_alike(cfg, state, storage.migrate_checkpoint(v1, 1, cfg))
    assert len(b.kernel_state.params) == S.N_PRM and len(b.kernel_state.switches) == S.N_IPRM
    assert len(b.kernel_state.counters) == S.N_CNT and len(b.kernel_state.totals) == S.N_ACC
    assert b.kernel_state.switches[S.I_MOBILE_HALF] == 3


def _resumed_alike(cfg, state, migrated):
    """The run resumed from ``migrated`` (a checkpoint of ``state`` as an older
    format held it, brought to the present one), after checking that it goes
    on 500 steps exactly as the run resumed from ``state``."""
    a, b = Simulation.from_state(cfg, state), Simulation.from_state(cfg, migrated)
    a.step(500)
    b.step(500)
    np.testing.assert_array_equal(a.chain_xy, b.chain_xy)
    np.testing.assert_array_equal(a.concentration, b.concentration)
    return b


def test_a_checkpoint_from_before_the_wedge_front_depth_resumes():
    """Format-2 checkpoints written before P_WEDGE_FRONT_DEPTH hold 17 float
    parameters; migrate_checkpoint pads them with the config's depth (here
    0.8 mm with wedge_front), and the run continues bit for bit."""
    cfg = Config.build(
        phi=0.3,
        seed=4,
        **TINY,
        **{"numerics.deposit": "wedge_front", "numerics.wedge_front_depth_mm": 0.8},
    )
    sim = Simulation(cfg)
    sim.step(300)
    state, copy = sim.state(), sim.state()
    old = storage.migrate_checkpoint({**copy, "params": copy["params"][:17]}, 2, cfg)
    b = _resumed_alike(cfg, state, old)
    assert len(b.kernel_state.params) == S.N_PRM
    assert b.kernel_state.params[S.P_WEDGE_FRONT_DEPTH] == 0.8


def tip_over_side_thickness(**overrides):
    """Mean L of the nodes with kappa > 0.15 /mm over that of the nodes with
    |kappa| < 0.05 /mm when the front of a default run (phi 0.3, seed 0) first
    reaches a wall (after that, fronts pile up against the walls)."""
    return _tip_over_side(tuple(sorted(overrides.items())))


@functools.cache
def _tip_over_side(overrides):
    """(the runs are deterministic: each reading is run once for all tests)"""
    sim = Simulation(
        Config.build(phi=0.3, seed=0, **{"domain.edge_stop": "front", **dict(overrides)})
    )
    sim.run()
    nf = sim.kernel_state.node_float
    ids = sim.node_ids[sim.node_state == MOBILE]
    kappa, thick = nf[ids, kchain.KAPPA], nf[ids, kchain.DIST]
    return thick[kappa > 0.15].mean() / thick[np.abs(kappa) < 0.05].mean()


def test_tips_thinner_than_sides_as_eq8_says():
    """A steady finger's side is marginal (paper Eq. 8): L_s = A / R + L_t, so
    L_t / L_s = 0.50 at phi = 0.3. Beads pushed along the normals with the
    stretched front passed to the sides (the defaults) come within 20 % of it
    (measured 0.556 at seed 0; 0.576, 0.560 at seeds 1, 2); without the
    stretch the tips are thicker (0.753), and with beads given to the link
    (nearest free cell within 45 degrees) the front evens out (0.794)."""
    expected = theory.tip_thickness(0.3) / (
        theory.PAPER_A_MM2 / theory.tip_radius(0.3) + theory.tip_thickness(0.3)
    )
    assert expected == pytest.approx(0.50, abs=0.01)
    stretched = tip_over_side_thickness()
    wedge = tip_over_side_thickness(**{"numerics.front_stretch": False})
    link = tip_over_side_thickness(**{"numerics.front_stretch": False, "numerics.deposit": "link"})
    assert abs(stretched / expected - 1) < 0.20
    assert stretched < 0.65 < wedge < 0.77 < link


def test_annulus_passes_on_only_what_the_normals_leave_out():
    """``front_stretch_area = "annulus"`` passes on L (L kappa / 2) per length of
    stretch instead of L: about a fifth as much at a tip (L kappa ~ 0.3-0.4),
    so its tips are nearly as thick as with no stretch at all (tip / side
    0.688 at seed 0 against 0.556 with L and 0.753 without)."""
    annulus = tip_over_side_thickness(**{"numerics.front_stretch_area": "annulus"})
    assert (
        tip_over_side_thickness() + 0.05
        < annulus
        < tip_over_side_thickness(**{"numerics.front_stretch": False}) + 0.02
    )


# --------------------------------------------------------------------------
# (h) end to end

SUMMARY_KEYS = {
    "phi",
    "seed",
    "width_mm",
    "height_mm",
    "steps",
    "nodes",
    "air_area_mm2",
    "perimeter_mm",
    "lambda_mm",
    "lambda_theory_mm",
    "finger_tips",
    "pockets",
    "pocket_area_mm2",
    "mass_initial",
    "mass_final",
    "mass_relative_drift",
    "wall_s",
    "steps_per_s",
    "stop_reason",
    "version",
}


def test_simulate_end_to_end():
    cfg = Config.build(phi=0.3, seed=1, **TINY)
    result = simulate(cfg)
    assert isinstance(result, Result)
    s = result.summary
    assert set(s) >= SUMMARY_KEYS
    assert s["phi"] == 0.3 and s["seed"] == 1
    assert s["width_mm"] == s["height_mm"] == 20.0
    # radial: the fronts pile up at the walls of the 20 mm cell until no segment can move,
    # before the air itself reaches a wall (this seed: step 4207)
    assert s["stop_reason"] == "all_stagnant"
    assert s["version"] == __version__
    assert s["steps"] > 100 and s["nodes"] == len(result.chain_xy)
    assert s["air_area_mm2"] == pytest.approx(polygon_area(result.chain_xy), rel=1e-15)
    assert s["perimeter_mm"] == pytest.approx(polygon_perimeter(result.chain_xy), rel=1e-15)
    assert s["lambda_end_mm"] == pytest.approx(s["air_area_mm2"] / s["perimeter_mm"])
    # the default grows on past its first wall: Lambda is the free pattern's, taken then
    # (test_edge_stop_air_grows_on_after_the_front_reaches_a_wall checks its value)
    assert 0 < s["edge_step"] < s["steps"] and s["lambda_mm"] != s["lambda_end_mm"]
    assert result.lambda_mm == s["lambda_mm"]
    assert s["lambda_theory_mm"] == pytest.approx(theory.characteristic_length(0.3))
    assert s["finger_tips"] == finger_tips(result.chain_xy, True, s["lambda_theory_mm"])
    assert (s["pockets"], s["pocket_area_mm2"]) == sediment_pockets(
        result.air_mask, result.concentration, cfg.numerics.grid_mm, s["lambda_theory_mm"] ** 2
    )
    assert s["mass_relative_drift"] < 1e-9
    assert s["mass_final"] == pytest.approx(s["mass_initial"], rel=MASS_RTOL)
    assert s["wall_s"] > 0 and s["steps_per_s"] > 0
    assert result.concentration.shape == result.air_fraction.shape == result.air_mask.shape
    assert result.config == cfg
    # overrides go through the config and the run is the same
    again = simulate(Config.build(phi=0.3, seed=1), **TINY)
    np.testing.assert_array_equal(again.chain_xy, result.chain_xy)
    assert again.summary["steps"] == s["steps"]


def test_summary_consistent_with_simulation():
    sim = make(0.3, **{"limits.max_steps": 300})
    sim.run()
    s = sim.summary()
    assert s["steps"] == 300 and s["stop_reason"] == "max_steps"
    assert s["nodes"] == sim.n_nodes and s["stagnant_nodes"] == sim.n_stagnant
    # the stagnation counter agrees with the nodes' states
    assert sim.n_stagnant == int(np.count_nonzero(sim.node_state == STAGNANT))
    assert s["time_s"] == pytest.approx(sim.time_s)
    assert s["name"] == "radial-phi0.3-seed0"


def test_lambda_of_the_initial_disc():
    """Before any step, Lambda = A / C of the initial disc: R / 2 times the
    inscribed polygon's factor cos(pi / n) (its area over perimeter ratio)."""
    sim = Simulation(
        Config.build(
            **{"domain.width_mm": 30, "domain.height_mm": 30, "domain.initial_radius_mm": 3.0}
        )
    )
    n = sim.n_nodes
    want = 1.5 * np.cos(np.pi / n)
    assert sim.summary()["lambda_mm"] == pytest.approx(want, rel=1e-12)
    assert sim.lambda_mm == pytest.approx(want, rel=1e-12)


def test_a_chain_longer_than_the_scratch_rows_starts_and_runs():
    """An initial disc of more nodes than a scratch row holds (4096): the
    initial deposit covers the whole chain at once and must not use the
    fixed-width scratch. Mass stays exact over the first steps."""
    cfg = Config.build(
        phi=0.3,
        seed=1,
        **{
            "domain.width_mm": 290.0,
            "domain.height_mm": 290.0,
            "domain.initial_radius_mm": 140.0,
            "domain.initial_beads": "removed",
            "numerics.node_spacing_mm": 0.2,
        },
    )
    sim = Simulation(cfg)
    assert sim.n_nodes > S.WS_WIDTH
    sim.step(200)
    assert sim.steps == 200
    assert abs(sim.mass_mm2 - sim.mass_initial) / sim.mass_initial < MASS_RTOL


def test_edge_stop_air_grows_on_after_the_front_reaches_a_wall():
    """With ``domain.edge_stop = "air"`` (a central injection's default) a front
    that reaches a wall piles up against it and the run goes on; until then it
    is the run that stops there (``"front"``) bit for bit, so the summary's
    Lambda (taken when the front first reached a wall) is that run's, and
    lambda_end_mm is the pattern's at the end."""
    cfg = Config.build(phi=0.5, seed=0, **{"domain.width_mm": 40.0, "domain.height_mm": 40.0})
    assert cfg.domain.edge_stop is None  # the geometry's own: air for radial
    front = Simulation(cfg.replace(**{"domain.edge_stop": "front"}))
    assert front.run() == "edge"
    air = Simulation(cfg)
    air.step(front.steps)
    np.testing.assert_array_equal(air.chain_xy, front.chain_xy)
    np.testing.assert_array_equal(air.concentration, front.concentration)
    air.run()
    s, f = air.summary(), front.summary()
    assert s["edge_step"] == f["edge_step"] == front.steps < s["steps"]
    assert s["lambda_mm"] == pytest.approx(f["lambda_mm"], rel=1e-9)
    assert s["lambda_end_mm"] == pytest.approx(s["air_area_mm2"] / s["perimeter_mm"])
    assert s["air_area_mm2"] > 2 * f["air_area_mm2"]  # it kept growing
    assert s["mass_relative_drift"] < MASS_RTOL and s["self_crossings"] == 0
    xy = air.chain_xy  # nothing left the domain
    assert xy.min() >= 0.0 and xy.max() <= 40.0


def test_a_new_simulation_compiles_the_step_kernel_its_steps_use():
    """Simulation() compiles the stepping kernel without taking a step, so a
    run's wall_s (and steps/s) leaves numba's compiling out: the steps that
    follow use that same specialization, none is added for their types."""
    if not hasattr(loop.run, "signatures"):
        pytest.skip("kernels run as plain Python (NUMBA_DISABLE_JIT)")
    sim = Simulation(Config.build(**TINY))
    assert sim.steps == 0 and sim.series_array().shape[0] == 1
    compiled = list(loop.run.signatures)
    assert len(compiled) == 1
    sim.step(300)
    sim.step(10**6, until_air_mm2=sim.air_area_mm2 + 5.0)
    assert list(loop.run.signatures) == compiled


def test_the_most_pockets_are_counted_at_every_percent_of_the_cell():
    """summary["pockets_most"]: the most pockets counted when the air passed
    each whole percent of the cell's area, the same however the steps are
    called (one run(), steps of 137, a resume from a checkpoint) and equal to
    a count by hand at each percent. This 50 mm cell at phi = 0.3 closes a
    pocket (at 63 % air) and compacts it again before it jams (of seeds 0-11,
    only seed 11 does)."""
    cfg = Config.build(phi=0.3, seed=11, **{"domain.width_mm": 50.0, "domain.height_mm": 50.0})
    whole = Simulation(cfg)
    whole.run()
    s = whole.summary()
    assert s["pockets_most"] > s["pockets"] == 0
    chunked = Simulation(cfg)
    chunked.step(1000)
    chunked = Simulation.from_state(cfg, chunked.state())
    while chunked.proceed:
        chunked.step(137)
    c = chunked.summary()
    assert (c["pockets_most"], c["pockets_most_air_mm2"]) == (
        s["pockets_most"],
        s["pockets_most_air_mm2"],
    )
    by_hand = Simulation(cfg)
    counts = []
    for k in range(1, 101):
        by_hand.step(10**9, until_air_mm2=k * 25.0)
        if by_hand.air_area_mm2 >= k * 25.0:  # paused at the percent, not stopped
            counts.append((by_hand.pockets()[0], by_hand.air_area_mm2))
        if not by_hand.proceed:
            break
    most = max(counts, key=lambda c: c[0])
    assert most[0] == s["pockets_most"]
    assert most[1] == pytest.approx(s["pockets_most_air_mm2"], rel=1e-12)
    np.testing.assert_array_equal(by_hand.chain_xy, whole.chain_xy)


def test_a_count_of_the_pockets_always_moves_on_to_the_next_percent():
    """Where the air area equals a multiple of the census step exactly, the
    floor of their quotient can round one below it (20 mm x 19.9 mm: 3 x 3.98
    // 3.98 = 2.0); the count must still move on, or the same pause would come
    back at once and the run never end."""
    from frictional_fingers.observers import PocketCensus

    sim = Simulation(Config.build(**{"domain.width_mm": 20.0, "domain.height_mm": 19.9}))
    census = PocketCensus(20.0, 19.9)
    step = PocketCensus.SHARE * 20.0 * 19.9
    assert (3 * step) // step == 2.0  # the rounding this test is about
    cnt, acc = sim.kernel_state.counters, sim.kernel_state.totals
    cnt[S.C_CENSUS], acc[S.A_AREA] = 2, 3 * step
    census.handle(sim)
    assert cnt[S.C_CENSUS] == 3 and census.due(sim).air_mm2 > acc[S.A_AREA]


def test_edge_stop_air_from_the_nozzle_keeps_the_chain_in_the_cell():
    """An open chain whose front reached a side wall grows on, its ends sliding
    along the inlet wall, with the mass exact and the chain inside the cell."""
    cfg = Config.build(
        phi=0.3,
        seed=1,
        **{
            "domain.geometry": "nozzle",
            "domain.width_mm": 40.0,
            "domain.height_mm": 60.0,
            "domain.edge_stop": "air",
        },
    )
    sim = Simulation(cfg)
    sim.run()
    s = sim.summary()
    assert 0 < s["edge_step"] < s["steps"]
    assert s["mass_relative_drift"] < MASS_RTOL and s["self_crossings"] == 0
    xy = sim.chain_xy
    assert xy[:, 0].min() >= 0.0 and xy[:, 0].max() <= 40.0
    assert xy[:, 1].min() >= 0.0 and xy[:, 1].max() <= 60.0
