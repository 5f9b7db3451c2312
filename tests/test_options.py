"""Options that were only smoke-tested change what they claim to (issue 22).

Each test reasons its expectation from the option's description in
``frictional_fingers.config`` and the kernels' docstrings, and asserts a
direction with a margin measured over a few seeds (the numbers in each
docstring; frictional-fingers 0.4.1). The runs are small (a 40 mm cell);
the whole file takes a few seconds once numba's caches are warm.
"""

import numpy as np
import pytest

from frictional_fingers import Config, Simulation
from frictional_fingers.kernels.chain import FREE, NOISE, STATE, X, Y
from frictional_fingers.kernels.rng import next_u64
from frictional_fingers.kernels.spline import curvature_at, lsq_curvature_at
from frictional_fingers.sweep import run_seed

SMALL = {"domain.width_mm": 40.0, "domain.height_mm": 40.0}
SEEDS = 2


def _draws(before, after, limit=100_000):
    """How many 64-bit draws take the rng state ``before`` to ``after``."""
    s = before.copy()
    for k in range(limit):
        if np.array_equal(s, after):
            return k
        next_u64(s)
    raise AssertionError(f"rng not reached within {limit} draws")


def _noise_tally(mode, seed):
    """Over 20 single steps after 300 (phi = 0.3): how the NOISE column of the
    nodes alive before and after each step changed, split by whether the node
    moved, the rng draws per step, and whether every live node's NOISE is 0."""
    sim = Simulation(
        Config.build(phi=0.3, seed=seed, **SMALL, **{"numerics.thickness_noise_mode": mode})
    )
    sim.step(300)
    st = sim.kernel_state
    tally = {"moved_redrawn": 0, "moved_kept": 0, "still_redrawn": 0, "still_kept": 0}
    draws, all_zero = [], True
    for _ in range(20):
        nf, ni, rng = st.node_float.copy(), st.node_int.copy(), st.rng.copy()
        sim.step(1)
        nf2, ni2 = st.node_float, st.node_int  # the same capacity in 20 steps
        n = min(len(nf), len(nf2))
        alive = (ni[:n, STATE] != FREE) & (ni2[:n, STATE] != FREE)
        moved = (nf[:n, X] != nf2[:n, X]) | (nf[:n, Y] != nf2[:n, Y])
        redrawn = nf[:n, NOISE] != nf2[:n, NOISE]
        tally["moved_redrawn"] += int(np.sum(alive & moved & redrawn))
        tally["moved_kept"] += int(np.sum(alive & moved & ~redrawn))
        tally["still_redrawn"] += int(np.sum(alive & ~moved & redrawn))
        tally["still_kept"] += int(np.sum(alive & ~moved & ~redrawn))
        draws.append(_draws(rng, st.rng))
        all_zero &= bool(np.all(nf2[ni2[:, STATE] != FREE, NOISE] == 0.0))
    return tally, np.array(draws), all_zero


@pytest.mark.parametrize("k", range(SEEDS))
def test_per_node_noise_stays_with_a_moved_node(k):
    """per_node (the default): a node keeps its L noise when it moves; only
    the new nodes a step adds draw (measured: 140 moved nodes in 20 steps,
    none redrawn; 0.05-0.1 draws per step)."""
    tally, draws, all_zero = _noise_tally("per_node", run_seed(0, k))
    assert tally["moved_kept"] >= 100 and tally["moved_redrawn"] == 0, tally
    assert tally["still_redrawn"] == 0, tally
    assert draws.mean() < 1.0 and not all_zero, draws


@pytest.mark.parametrize("k", range(SEEDS))
def test_per_move_redraws_a_moved_nodes_noise_only(k):
    """per_move: every node a step moves draws its noise anew, a node that
    stays keeps it (move._replace; measured: all 140 moved redrawn, none of
    the about 840 others; 7-8 draws per step, one per moved node)."""
    tally, draws, _ = _noise_tally("per_move", run_seed(0, k))
    assert tally["moved_redrawn"] >= 100 and tally["moved_kept"] == 0, tally
    assert tally["still_redrawn"] == 0 and tally["still_kept"] >= 500, tally
    assert draws.min() >= 7, draws  # the 7 nodes of a segment


@pytest.mark.parametrize("k", range(SEEDS))
def test_per_update_redraws_the_noise_of_every_requeued_node(k):
    """per_update: every key evaluation draws the node's noise (links.node_key),
    so nodes that stay but are re-queued (the moved segment's neighbours)
    redraw too (measured: 160 of 840 nodes that stayed, 15 draws a step)."""
    tally, draws, _ = _noise_tally("per_update", run_seed(0, k))
    assert tally["moved_redrawn"] >= 100 and tally["moved_kept"] == 0, tally
    assert tally["still_redrawn"] >= 100, tally
    assert draws.min() > 7, draws  # more than per_move's one per moved node


@pytest.mark.parametrize("k", range(SEEDS))
def test_per_evaluation_stores_no_noise_and_draws_at_every_pick(k):
    """per_evaluation: no noise is stored (state.py draws none, move._replace
    none), and every pick draws for the candidates whose lower bound is below
    the best draw (links: the argmin of the draws); measured 1-23 draws a step,
    mean 5.7-6.7, where per_node draws 0.05-0.1."""
    _, draws, all_zero = _noise_tally("per_evaluation", run_seed(0, k))
    assert all_zero
    assert draws.min() >= 1 and draws.mean() > 3.0, draws
    _, per_node, _ = _noise_tally("per_node", run_seed(0, k))
    assert draws.mean() > 20 * max(per_node.mean(), 0.05), (draws, per_node)


@pytest.mark.parametrize("k", range(3))
def test_relative_bead_noise_scales_the_fields_spread_with_phi(k):
    """noise.mode = "relative": f = phi (1 + n) instead of phi + n, with the
    same field n for a seed, so the initial spread (away from the initial disc
    and the front its beads make) is phi times the absolute one and doubles
    from phi = 0.2 to 0.4, where the absolute spread stays (measured 0.0246
    and 0.0247 for both phi)."""
    spreads = {}
    for mode in ("absolute", "relative"):
        for phi in (0.2, 0.4):
            sim = Simulation(
                Config.build(phi=phi, seed=run_seed(0, k), **SMALL, **{"noise.mode": mode})
            )
            f = sim.concentration
            dg = sim.config.numerics.grid_mm
            yy, xx = np.mgrid[0 : f.shape[0], 0 : f.shape[1]]
            far = np.hypot((xx + 0.5) * dg - 20.0, (yy + 0.5) * dg - 20.0) > 8.0
            spreads[mode, phi] = float(f[far].std())
    assert spreads["absolute", 0.2] > 0.02
    assert spreads["absolute", 0.4] == pytest.approx(spreads["absolute", 0.2], rel=1e-9)
    for phi in (0.2, 0.4):
        assert spreads["relative", phi] == pytest.approx(phi * spreads["absolute", phi], rel=1e-9)
    assert spreads["relative", 0.4] / spreads["relative", 0.2] == pytest.approx(2.0, rel=1e-9)


def test_stretch_length_spacing_sweeps_more_area_per_step():
    """numerics.stretch_length = "spacing": Eq. 7's stretch 1 + kappa_bar * length
    with length delta instead of the move (0.1 delta), so on a growing disc
    (kappa_bar > 0) each step's target spline is longer and sweeps more: over
    3000 steps at phi = 0.3 the air grows by 0.06742, 0.06717, 0.06738 mm^2
    a step against 0.06685, 0.06676, 0.06679 (+0.6 to +0.9 %, seeds 0-2)."""
    for k in range(3):
        per_step = {}
        for length in ("move", "spacing"):
            sim = Simulation(
                Config.build(
                    phi=0.3, seed=run_seed(0, k), **SMALL, **{"numerics.stretch_length": length}
                )
            )
            a0 = sim.air_area_mm2
            sim.step(3000)
            assert sim.steps == 3000
            per_step[length] = (sim.air_area_mm2 - a0) / sim.steps
        assert per_step["spacing"] > 1.003 * per_step["move"], (k, per_step)


def test_least_squares_curvature_is_smoother_than_the_interpolating_one():
    """numerics.curvature_fit: the least-squares cubic through the node and its
    4 neighbours a side smooths where the interpolating spline follows every
    node. Nine nodes 0.4 mm apart on a circle of 5 mm, both give 1/R within
    1 % without noise; with a radial jitter of 0.02 mm (300 draws, 3 seeds)
    the interpolating curvature scatters by 3.7-4.0 / R and the
    least-squares one by 0.065-0.072 / R, 56 times less."""
    r0, n, c = 5.0, 9, 4
    th = (np.arange(n) - c) * 0.4 / r0
    x, y = r0 * np.cos(th), r0 * np.sin(th)
    assert curvature_at(x, y, n, c)[0] * r0 == pytest.approx(1.0, abs=0.01)
    assert lsq_curvature_at(x, y, n, c)[0] * r0 == pytest.approx(1.0, abs=0.015)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        interp, lsq = [], []
        for _ in range(300):
            r = r0 + rng.normal(0.0, 0.02, n)
            xs, ys = r * np.cos(th), r * np.sin(th)
            interp.append(curvature_at(xs, ys, n, c)[0] * r0)
            lsq.append(lsq_curvature_at(xs, ys, n, c)[0] * r0)
        assert np.std(lsq) < np.std(interp) / 10, (np.std(lsq), np.std(interp))
        assert abs(np.mean(lsq) - 1.0) < 0.05


def _deepest_compact_cell(deposit, seed, **overrides):
    """The distance (in units of L_max) from the chain of the compact cell
    farthest from it, at 300 mm^2 of air, phi = 0.3."""
    return _deepest_and_field(deposit, seed, **overrides)[0]


def _deepest_and_field(deposit, seed, **overrides):
    """_deepest_compact_cell's depth, and the run's concentration field."""
    sim = Simulation(
        Config.build(phi=0.3, seed=seed, **SMALL, **{"numerics.deposit": deposit}, **overrides)
    )
    sim.step(10**9, until_air_mm2=300.0)
    dg, lmax = sim.config.numerics.grid_mm, sim.config.max_thickness
    f, air = sim.concentration, sim.air_mask
    jj, ii = np.nonzero((f >= 1.0 - 1e-12) & ~air)
    cells = np.c_[(ii + 0.5) * dg, (jj + 0.5) * dg]
    nodes = sim.chain_xy
    deepest = 0.0
    for start in range(0, len(cells), 512):
        block = cells[start : start + 512]
        d = np.sqrt(((block[:, None, :] - nodes[None, :, :]) ** 2).sum(-1)).min(axis=1)
        deepest = max(deepest, float(d.max()))
    return deepest / lmax, f


@pytest.mark.parametrize("k", range(3))
def test_wedge_front_limits_the_deposit_depth(k):
    """numerics.deposit: "wedge" fills a node's wedge out to L_max, nearest
    first; "wedge_front" only out to the node's front thickness plus one cell
    (deposits._deposit_in_wedge), passing the rest to its link; "link" puts
    it all into the link, the nearest free cell, so the front grows evenly.
    The deepest compact cell from the chain at 300 mm^2 (seeds 0-2;
    frictional-fingers 0.5.0): wedge 0.811, 0.813, 0.649 L_max; wedge_front
    0.544, 0.496, 0.525; link 0.429, 0.385, 0.412. The margins asserted,
    0.08 L_max, are below the smallest measured gap (0.11)."""
    depth = {d: _deepest_compact_cell(d, run_seed(0, k)) for d in ("link", "wedge", "wedge_front")}
    assert depth["wedge_front"] < depth["wedge"] - 0.08, depth
    assert depth["link"] < depth["wedge_front"] - 0.08, depth


@pytest.mark.parametrize("k", range(3))
def test_wedge_front_depth_sets_how_deep_beyond_the_front_a_wedge_fills(k):
    """numerics.wedge_front_depth_mm: with wedge_front a node's wedge takes
    beads out to its front thickness L plus this margin (unset: one grid
    cell, 0.267 mm at the default spacing). Setting it to that grid cell is
    the unset run bit for bit; a margin of 0.8 mm lets the wedges fill
    deeper, a margin of 0 less deep. The deepest compact cell from the chain
    at 300 mm^2 (seeds 0-2; frictional-fingers 0.5.0): unset 0.544, 0.496,
    0.525 L_max; 0.8 mm 0.651, 0.619, 0.624; 0 mm 0.410, 0.375, 0.439 (the
    wedge deposit 0.811, 0.813, 0.649). The margins asserted, 0.05 and 0.04
    L_max, are about half the smallest measured gaps (0.099 and 0.086)."""
    seed = run_seed(0, k)
    depth, field = _deepest_and_field("wedge_front", seed)
    grid = Config.build(**SMALL).numerics.grid_mm
    key = "numerics.wedge_front_depth_mm"
    _, same = _deepest_and_field("wedge_front", seed, **{key: grid})
    np.testing.assert_array_equal(field, same)
    deeper = _deepest_compact_cell("wedge_front", seed, **{key: 0.8})
    shallower = _deepest_compact_cell("wedge_front", seed, **{key: 0.0})
    assert deeper > depth + 0.05, (deeper, depth)
    assert shallower < depth - 0.04, (shallower, depth)


def test_the_per_evaluation_pick_keeps_its_held_nodes_as_the_chain_grows():
    """The per-evaluation pick parks the nodes it takes off the queue in
    ``State.held``, one slot a node (no allocation on the step's path): the
    array must follow the chain's capacity when the chain grows (a run grows
    it when the free nodes run short; forced here, a small run never needs
    it), and the run must go on as the same state rebuilt afresh does."""
    config = Config.build(phi=0.3, **SMALL, **{"numerics.thickness_noise_mode": "per_evaluation"})
    sim = Simulation(config)
    sim.step(500)
    capacity = sim.kernel_state.node_float.shape[0]
    sim._grow()
    st = sim.kernel_state
    assert st.node_float.shape[0] == 2 * capacity
    assert st.held.shape == (2 * capacity,)
    again = Simulation.from_state(config, sim.state())  # fresh scratch, held included
    sim.step(3000)
    again.step(3000)
    assert again.steps == sim.steps == 3500
    np.testing.assert_array_equal(again.chain_xy, sim.chain_xy)
