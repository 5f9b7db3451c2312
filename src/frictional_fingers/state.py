"""A run's state built from its configuration: the one place that packs a config into arrays.

:func:`pack` draws the initial bead field, lays the initial chain, deposits
the beads of the initial air and fills the queue, and returns the state as
a dict of named arrays (the names of :class:`.kernels.state.State`) plus the
run's initial mass and air area. That dict is also what a checkpoint holds;
:func:`kernel_state` turns it into the kernels' :class:`State`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .analysis import polygon_area, polygon_perimeter
from .config import Config
from .geometry import air_polygon, initial_interface
from .kernels import chain
from .kernels import state as S
from .kernels.chain import MOBILE, NEXT, NOISE, PREV, STATE, X, Y
from .kernels.field import (
    bead_mass,
    correlated_noise,
    direction_offsets,
    initial_flags,
    rasterize_polygon,
)
from .kernels.laws import LAWS
from .kernels.loop import initialize, record_row
from .kernels.rng import new_state, uniform
from .kernels.state import State
from .kernels.walls import wall_bits


def kernel_state(arrays: dict[str, np.ndarray]) -> State:
    """The kernels' state from named arrays (a checkpoint's), with fresh scratch.

    The arrays are used as they are, not copied.
    """
    capacity = arrays["node_float"].shape[0]
    cells = arrays["concentration"].size
    return State._make([*(arrays[name] for name in S.STORED), *S.scratch(capacity, cells)])


def float_params(config: Config) -> np.ndarray:
    """The float parameters ``st.params`` (slots P_*) of ``config``; lengths in mm."""
    num = config.numerics
    p = np.zeros(S.N_PRM)
    p[S.P_SPACING] = num.node_spacing_mm
    p[S.P_GRID] = num.grid_mm
    p[S.P_MOVE] = num.move
    p[S.P_STRETCH] = num.move if num.stretch_length == "move" else num.node_spacing_mm
    p[S.P_A] = config.model.a_mm2
    p[S.P_LMAX] = config.max_thickness
    p[S.P_COS_HALF] = np.cos(np.radians(num.sector_deg) / 2.0)
    p[S.P_FRONT_STRETCH] = (
        0.0 if not num.front_stretch else 2.0 if num.front_stretch_area == "annulus" else 1.0
    )
    p[S.P_STRETCH_START] = num.stretch_start_mm or 0.0
    p[S.P_WEDGE_FRONT_DEPTH] = num.wedge_front_depth
    p[S.P_LNOISE] = num.thickness_noise * num.grid_mm
    p[S.P_WIDTH] = config.domain.width_mm
    p[S.P_HEIGHT] = config.domain.height_mm
    p[S.P_MARGIN] = num.grid_mm
    p[S.P_JANSSEN] = config.model.janssen_length_mm
    p[S.P_GRADIENT] = config.model.reduced_gradient
    p[S.P_EX], p[S.P_EY] = config.model.uphill_vector
    return p


def int_switches(config: Config) -> np.ndarray:
    """The integer switches ``st.switches`` (slots I_*) of ``config``."""
    num = config.numerics
    domain = config.domain
    p = np.zeros(S.N_IPRM, np.int64)
    p[S.I_HALF] = num.segment_nodes // 2
    p[S.I_MOBILE_HALF] = min(num.mobile_nodes, num.segment_nodes) // 2
    p[S.I_CURVE] = num.curvature_neighbours
    p[S.I_LAW] = LAWS[config.model.yield_law]
    p[S.I_NOISE_MODE] = S.NOISE_MODES[num.thickness_noise_mode]
    p[S.I_MAX_NEW] = 4 * num.segment_nodes
    p[S.I_DEPOSIT] = S.DEPOSITS[num.deposit]
    p[S.I_PINNED] = int(domain.end_nodes == "pinned")
    p[S.I_CURVE_FIT] = int(num.curvature_fit == "least_squares")
    p[S.I_STOP_WALLS] = wall_bits(domain.stop_walls)
    p[S.I_STOP_AT_AIR] = int(domain.stop_at == "air")
    return p


def initial_field(config: Config, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """The bead concentration f at the start: phi and the correlated noise, in [0, 1)."""
    noise_cfg = config.noise
    noise = correlated_noise(shape, config.noise_cells, noise_cfg.amplitude, rng)
    phi = config.phi
    conc = phi + noise if noise_cfg.mode == "absolute" else phi * (1.0 + noise)
    return np.clip(conc, 0.0, np.nextafter(1.0, 0.0))


def initial_masses(displaced: float, xy: np.ndarray, closed: bool) -> np.ndarray:
    """The initial air's beads (cell-area units) shared by the nodes in
    proportion to their part of the chain's length (half of each segment they
    touch): equal on a closed initial chain (a regular polygon), half a
    share for the end nodes of an open one."""
    n = len(xy)
    if closed:
        return np.full(n, displaced / n)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    share = np.zeros(n)
    share[:-1] += 0.5 * seg
    share[1:] += 0.5 * seg
    return displaced * share / share.sum()


def _lay_chain(
    xy: np.ndarray, closed: bool, head_wall: int, tail_wall: int
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Node storage holding the chain ``xy`` (mm) and its counters; the node ids."""
    capacity = max(4096, 4 * len(xy))
    nf, ni, heap, free = chain.allocate(capacity)
    n = len(xy)
    ids = free[capacity - n :][::-1].copy()
    for k, node in enumerate(ids):
        nf[node, X], nf[node, Y] = xy[k]
        ni[node, PREV] = ids[k - 1]
        ni[node, NEXT] = ids[(k + 1) % n]
        ni[node, STATE] = MOBILE
    if not closed:
        ni[ids[0], PREV] = -1
        ni[ids[-1], NEXT] = -1
    cnt = np.zeros(S.N_CNT, np.int64)
    cnt[S.C_HEAD] = ids[0]
    cnt[S.C_TAIL] = ids[-1]
    cnt[S.C_WALL_HEAD] = head_wall
    cnt[S.C_WALL_TAIL] = tail_wall
    cnt[S.C_NODES] = n
    cnt[S.C_FREE] = capacity - n
    arrays = {"node_float": nf, "node_int": ni, "heap": heap, "free": free, "counters": cnt}
    return arrays, ids


def pack(config: Config) -> dict[str, Any]:
    """The state of ``config``'s run at step 0 (the seed fixes it bit for bit).

    Returns the named arrays of :class:`State` (no scratch) and
    ``mass_initial`` (mm^2 of compact beads), ``air_initial_mm2`` and
    ``series`` (the time series' first row).
    """
    num = config.numerics
    dg = num.grid_mm
    d = config.domain
    seeds = np.random.SeedSequence(config.seed).spawn(2)
    shape = (int(round(d.height_mm / dg)), int(round(d.width_mm / dg)))
    conc = initial_field(config, shape, np.random.default_rng(seeds[0]))
    air = np.zeros(shape)
    start = initial_interface(
        d.geometry, d.width_mm, d.height_mm, d.initial_radius_mm, num.node_spacing_mm
    )
    poly = air_polygon(d.geometry, start.xy, d.width_mm, d.height_mm)
    rasterize_polygon(poly[:, 0].copy(), poly[:, 1].copy(), dg, air)
    displaced = 0.0 if d.initial_beads == "removed" else float(np.sum(conc * air))
    mass_initial = bead_mass(conc, air, dg) + displaced * dg * dg
    arrays, ids = _lay_chain(start.xy, start.closed, start.head_wall, start.tail_wall)
    totals = np.zeros(S.N_ACC)
    totals[S.A_AREA] = polygon_area(poly)
    totals[S.A_PERIM] = polygon_perimeter(start.xy, closed=start.closed)
    totals[S.A_PMIN] = np.nan
    stencil, stencil_dist, stencil_start = direction_offsets(
        config.max_thickness / dg + 1.0, np.radians(num.sector_deg) / 2.0
    )
    rng = new_state(seeds[1])
    arrays.update(
        totals=totals,
        concentration=conc,
        air=air,
        flags=initial_flags(conc, air),
        stencil=stencil,
        stencil_dist=stencil_dist,
        params=float_params(config),
        switches=int_switches(config),
        rng=rng,
        stencil_start=stencil_start,
    )
    st = kernel_state(arrays)
    if num.thickness_noise_mode != "per_evaluation":
        lnoise = num.thickness_noise * dg
        for node in ids:
            st.node_float[node, NOISE] = lnoise * (2.0 * uniform(rng) - 1.0)
    initialize(st, ids, initial_masses(displaced, start.xy, start.closed))
    first = np.empty((1, len(S.SERIES)))
    record_row(st, first, 0)
    return {
        **arrays,
        "mass_initial": mass_initial,
        "air_initial_mm2": float(totals[S.A_AREA]),
        "series": first,
    }
