"""The kernels' state: one named tuple of arrays, and the names of its slots.

Every kernel takes a :class:`State` ``st`` and reads its arrays by name
(``st.counters[C_STEP]``). numba compiles a ``NamedTuple`` of arrays like a
plain tuple, so naming the fields costs nothing at run time. The state holds
every array a run needs, scratch included, so a step allocates nothing.
Lengths are in mm, areas in mm^2, bead masses in cell-area units (a compact
cell's beads are 1).

The slot constants below index the small arrays: ``P_*`` the float parameters
(``st.params``), ``I_*`` the integer switches (``st.switches``), ``C_*`` the
counters (``st.counters``), ``A_*`` the running totals (``st.totals``) and
``W_*``/``WI_*`` the scratch rows. :mod:`frictional_fingers.state` fills them
from a configuration.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class State(NamedTuple):
    """The arrays of a run, as the kernels see them."""

    node_float: np.ndarray  # (capacity, N_FLOAT) per node: X, Y, KAPPA, NX, NY, DIST, NOISE, KEY
    node_int: np.ndarray  # (capacity, N_INT) per node: PREV, NEXT, STATE, LINK, HPOS
    heap: np.ndarray  # (capacity,) node ids, a binary heap on KEY (see chain)
    free: np.ndarray  # (capacity,) unused node ids, the first C_FREE of them valid
    counters: np.ndarray  # (N_CNT,) int64, slots C_*
    totals: np.ndarray  # (N_ACC,) float64, slots A_*
    concentration: np.ndarray  # (ny, nx) bead concentration f of each cell's liquid part
    air: np.ndarray  # (ny, nx) air-covered fraction of each cell
    flags: np.ndarray  # (ny, nx) uint8, AIR and COMPACT bits (see field)
    stencil: np.ndarray  # (k, 2) cell offsets of the link search, per direction bin
    stencil_dist: np.ndarray  # (k,) their distances, cells, sorted within each bin
    params: np.ndarray  # (N_PRM,) float64, slots P_*
    switches: np.ndarray  # (N_IPRM,) int64, slots I_*
    rng: np.ndarray  # (4,) uint64 xoshiro256** state (see rng)
    stencil_start: np.ndarray  # (2 nbins + 1,) where each bin's stencil begins
    scratch_f: np.ndarray  # (N_WS, WS_WIDTH) float64 scratch rows, slots W_*
    scratch_i: np.ndarray  # (N_WI, WS_WIDTH) int64 scratch rows, slots WI_*
    held: np.ndarray  # (capacity,) int64 scratch: the nodes a pick takes off the queue
    touched: np.ndarray  # (ny nx >> TOUCH_SHIFT + 1,) uint8 scratch: see TOUCH_SHIFT


# the scratch arrays, made fresh for a state (not stored)
SCRATCH = ("scratch_f", "scratch_i", "held", "touched")
# touched[flat >> TOUCH_SHIFT] is set when the concentration or air of the cell of flat
# index flat changes; a snapshot compares only the cells of runs set since its last scan
# (field.stored_changes clears them). A fresh state has every run set.
TOUCH_SHIFT = 6
# the arrays a checkpoint stores: all but the scratch
STORED = tuple(name for name in State._fields if name not in SCRATCH)

# float parameters (st.params)
(
    P_SPACING,
    P_GRID,
    P_MOVE,
    P_STRETCH,
    P_A,
    P_LMAX,
    P_COS_HALF,
    P_LNOISE,
    P_WIDTH,
    P_HEIGHT,
    P_MARGIN,
    P_JANSSEN,
    P_GRADIENT,
    P_EX,
    P_EY,
    P_FRONT_STRETCH,
    P_STRETCH_START,
    P_WEDGE_FRONT_DEPTH,
) = range(18)
N_PRM = 18
# P_FRONT_STRETCH: 0 no stretched front, 1 passed on L per length, 2 the annulus's excess;
# P_STRETCH_START: 0 = unset (the end of the moved stretch); P_WEDGE_FRONT_DEPTH: how far
# beyond its link distance a node's wedge takes beads with wedge_front, mm (one grid cell
# if numerics.wedge_front_depth_mm is unset)

# integer switches (st.switches)
(
    I_HALF,
    I_CURVE,
    I_LAW,
    I_NOISE_MODE,
    I_MAX_NEW,
    I_STOP_WALLS,
    I_DEPOSIT,
    I_PINNED,
    I_MOBILE_HALF,
    I_CURVE_FIT,
    I_STOP_AT_AIR,
) = range(11)
N_IPRM = 11
# I_STOP_WALLS: bit w set if reaching wall w ends the run; I_PINNED: 1 if the end nodes of
# an open chain stay where they are; I_MOBILE_HALF: the nodes on each side of the centre
# that must be mobile for a segment to move; I_CURVE_FIT: 1 if curvature and normal come
# from the least-squares cubic; I_STOP_AT_AIR: 1 if only the air, not its front, reaching a
# stop wall ends the run

# when the thickness noise is drawn (I_NOISE_MODE)
PER_NODE, PER_MOVE, PER_EVALUATION, PER_UPDATE = 0, 1, 2, 3
NOISE_MODES = {
    "per_node": PER_NODE,
    "per_move": PER_MOVE,
    "per_evaluation": PER_EVALUATION,
    "per_update": PER_UPDATE,
}
# where a node's swept beads go (I_DEPOSIT): its link, or the free cells of its wedge
TO_LINK, TO_WEDGE, TO_WEDGE_FRONT = 0, 1, 2
DEPOSITS = {"link": TO_LINK, "wedge": TO_WEDGE, "wedge_front": TO_WEDGE_FRONT}

# counters (st.counters)
(
    C_STEP,
    C_HEAD,
    C_NODES,
    C_HEAP,
    C_FREE,
    C_STOP,
    C_STAGNANT,
    C_DEFICIT,
    C_FALLBACK,
    C_TAIL,
    C_WALL_HEAD,
    C_WALL_TAIL,
    C_REJECTED,
    C_FIRST_WALL,
    C_CENSUS,
    C_POCKETS_PEAK,
) = range(16)
N_CNT = 16
# C_STOP: the stop code once the run has stopped (RUNNING before); C_WALL_HEAD/TAIL: the
# walls of an open chain's ends (-1: closed); C_FIRST_WALL: the step at which the air or its
# front first reached a stop wall (0: not yet); C_CENSUS: the last whole percent of the
# cell's area at which the pockets were counted, C_POCKETS_PEAK the most counted

# running totals (st.totals): air area (mm^2), perimeter (mm), threshold of the last moved
# node (mm), bead mass moved so far (mm^2), air area and perimeter at step C_FIRST_WALL, and the
# air area at the count of C_POCKETS_PEAK
A_AREA, A_PERIM, A_PMIN, A_MOVED, A_FIRST_WALL_AREA, A_FIRST_WALL_PERIM, A_PEAK_AREA = range(7)
N_ACC = 7

# what a step's new nodes reached
NOT_AT_WALL, FRONT_AT_WALL, AIR_AT_WALL = 0, 1, 2

# step results and stop codes (C_STOP); NEED_GROW asks the caller for a larger chain
RUNNING, STOP_WALL, STOP_STAGNANT, STOP_MAX_STEPS, STOP_MAX_AREA, STOP_SHORT, NEED_GROW = range(7)
STOP_MAX_TIME = 7
# pauses of the run loop (not stops): the caller's step or air-area target was reached,
# or its record buffer is full
PAUSE_STEP, PAUSE_AREA, RECORD_FULL = 100, 101, 102
STOP_NAMES = {
    RUNNING: "running",
    STOP_WALL: "edge",
    STOP_STAGNANT: "all_stagnant",
    STOP_MAX_STEPS: "max_steps",
    STOP_MAX_AREA: "max_air_area",
    STOP_MAX_TIME: "max_time",
    STOP_SHORT: "chain_too_short",
}
# what each stop reason means, in words
STOP_MEANINGS = {
    "running": "the run goes on",
    "edge": "the air or its front reached an open wall",
    "all_stagnant": "no segment can move",
    "max_steps": "the step limit",
    "max_air_area": "the air area limit",
    "max_time": "the time limit",
    "chain_too_short": "the chain is too short to move",
}

# columns of the per-step record: step, air area (mm^2), perimeter (mm), threshold of the
# moved node p_min (mm), nodes, stagnant nodes
SERIES = ("step", "air_area_mm2", "perimeter_mm", "p_min_mm", "nodes", "stagnant_nodes")

# scratch rows of scratch_f (float64) and scratch_i (int64)
(W_GX, W_GY, W_GWORK) = (0, 1, 2)  # gather + curvature work (8 rows)
W_OX, W_OY, W_NX, W_NY, W_DAREA, W_MASS = 10, 11, 12, 13, 14, 15
W_TARGET = 16  # t, px, py, mx, my of the target spline (5 rows) + work (5 rows)
W_PLACE = 26  # ts, cum, xs, ys of the arc-length table (4 rows)
W_CLIP = 30  # polygon clipping scratch (4 rows)
W_LOOPX, W_LOOPY, W_WINDOW = 34, 35, 36  # swept loop and its coverage window
N_WS, N_WI, WS_WIDTH = 37, 4, 4096
WI_SEG, WI_CELLS, WI_IDS, WI_MOVING = 0, 1, 2, 3

# fixed nodes on each side of the moving segment that the target spline runs through
BOUNDARY = 2


def scratch(capacity: int, cells: int) -> tuple[np.ndarray, ...]:
    """Fresh scratch arrays (scratch_f, scratch_i, held, touched) for a state of
    ``capacity`` nodes on a grid of ``cells`` cells."""
    return (
        np.zeros((N_WS, WS_WIDTH)),
        np.zeros((N_WI, WS_WIDTH), np.int64),
        np.zeros(capacity, np.int64),
        np.ones((cells >> TOUCH_SHIFT) + 1, np.uint8),
    )
