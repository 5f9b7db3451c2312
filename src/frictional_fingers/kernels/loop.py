"""The run loop: steps until a stop, a pause the caller asked for, or a full record buffer.

The loop knows two kinds of end. A *stop* ends the run for good and is
stored in the counters (``C_STOP``): the air at an open wall, no segment
that can move, a chain too short, or one of the user's limits (steps, air
area, physical time as an air area). A *pause* only returns control to the
caller, who asked for it: a step count or an air area at which an observer
(census, snapshot, progress) is due, or a full record buffer.
"""

from __future__ import annotations

from .deposits import deposit
from .jit import kernel
from .links import evaluate_node, update_geometry
from .move import step
from .state import (
    A_AREA,
    A_PERIM,
    A_PMIN,
    C_NODES,
    C_STAGNANT,
    C_STEP,
    C_STOP,
    NEED_GROW,
    PAUSE_AREA,
    PAUSE_STEP,
    RECORD_FULL,
    RUNNING,
    STOP_MAX_STEPS,
)


@kernel
def initialize(st, ids, masses):
    """Geometry, initial front (beads of the initial air deposited) and queue."""
    n = ids.shape[0]
    for k in range(n):
        update_geometry(st, ids[k])
    deposit(st, ids, masses, n)
    for k in range(n):
        evaluate_node(st, ids[k], False)


@kernel
def record_row(st, record, row):
    """Write the state's SERIES columns into ``record[row]``."""
    cnt, acc = st.counters, st.totals
    record[row, 0] = cnt[C_STEP]
    record[row, 1] = acc[A_AREA]
    record[row, 2] = acc[A_PERIM]
    record[row, 3] = acc[A_PMIN]
    record[row, 4] = cnt[C_NODES]
    record[row, 5] = cnt[C_STAGNANT]


@kernel
def run(st, pause_step, pause_area, max_steps, max_area, max_area_code, record, every):
    """Step until a stop or a pause, writing a row of ``record`` (columns SERIES)
    after every ``every``-th step and after a last step that stops the run.

    Stops (stored in ``C_STOP``): those of :func:`.move.step`, ``max_steps``
    steps in all, or an air area of ``max_area`` mm^2, stored as
    ``max_area_code`` (STOP_MAX_AREA or STOP_MAX_TIME: a time limit is an air
    area at the constant flux); 0 for no such limit. Pauses: PAUSE_STEP at
    ``pause_step`` steps, PAUSE_AREA at ``pause_area`` mm^2 of air (<= 0:
    none), RECORD_FULL when ``record`` is full, NEED_GROW when the chain needs
    more room. Returns (code, rows written).
    """
    cnt, acc = st.counters, st.totals
    rows = 0
    while True:
        if max_steps > 0 and cnt[C_STEP] >= max_steps:
            cnt[C_STOP] = STOP_MAX_STEPS
            return STOP_MAX_STEPS, rows
        if cnt[C_STEP] >= pause_step:
            return PAUSE_STEP, rows
        if max_area > 0.0 and acc[A_AREA] >= max_area:
            cnt[C_STOP] = max_area_code
            return max_area_code, rows
        if pause_area > 0.0 and acc[A_AREA] >= pause_area:
            return PAUSE_AREA, rows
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
