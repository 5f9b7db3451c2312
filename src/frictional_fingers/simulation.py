"""The Simulation object: the state of a run, stepped and inspected from Python.

    sim = Simulation(Config.build(phi=0.3, seed=0))
    while sim.proceed:
        sim.step(1000)
    print(sim.lambda_mm, sim.stop_reason)

or in one call, ``result = simulate(config)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import theory
from .analysis import sediment_pockets
from .config import Config
from .kernels import chain
from .kernels import state as S
from .kernels.chain import KEY
from .kernels.field import AIR, bead_mass
from .kernels.loop import record_row, run
from .kernels.walls import walls_of_bits
from .observers import WALL_CHECK_STEPS, Observer, PocketCensus
from .state import kernel_state, pack

RECORD_ROWS = 4096  # rows of the time-series buffer the kernel fills between returns


class Simulation:
    """State of one run: chain, bead field, queue, random state, counters."""

    def __init__(self, config: Config, _state: dict[str, Any] | None = None):
        self.config = config
        self.grid_mm = config.numerics.grid_mm
        if _state is None:
            _state = pack(config)
        self._st = kernel_state(_state)
        self.mass_initial = float(_state["mass_initial"])
        self.air_initial_mm2 = float(_state["air_initial_mm2"])
        self.wall_s = float(_state.get("wall_s", 0.0))
        self._rows = [np.asarray(_state["series"], dtype=float).reshape(-1, len(S.SERIES))]
        self._record = np.empty((RECORD_ROWS, len(S.SERIES)))
        self._census = PocketCensus(config.domain.width_mm, config.domain.height_mm)
        limit, self._area_code = self._area_limit()
        self._limits = (config.limits.max_steps or 0, limit)
        # compile (or load from numba's cache) the stepping kernel now, taking no
        # step, so that wall_s and steps/s count the stepping alone
        run(self._st, self.steps, 0.0, 0, 0.0, S.STOP_MAX_AREA, self._record, 1)

    @classmethod
    def from_state(cls, config: Config, state: dict[str, Any]) -> Simulation:
        """Rebuild a simulation from :meth:`state` (a checkpoint); it continues
        exactly as the original would have. It works on the state's arrays
        (no copy): rebuild two simulations from two states."""
        return cls(config, _state=state)

    def state(self) -> dict[str, Any]:
        """Everything needed to continue the run bit for bit (copies)."""
        out: dict[str, Any] = {name: getattr(self._st, name).copy() for name in S.STORED}
        out.update(
            mass_initial=self.mass_initial,
            air_initial_mm2=self.air_initial_mm2,
            wall_s=self.wall_s,
            series=self.series_array(),
        )
        return out

    @property
    def kernel_state(self) -> S.State:
        """The kernels' view of the run (:class:`.kernels.state.State`), for
        diagnostics and white-box tests: its arrays are the run's own, so
        writing to them changes the run."""
        return self._st

    # -- stepping ----------------------------------------------------------
    @property
    def proceed(self) -> bool:
        """False once a stop condition (including the config's limits) is met."""
        return int(self._st.counters[S.C_STOP]) == S.RUNNING

    def step(
        self, n: int = 1, until_air_mm2: float | None = None, observers: Sequence[Observer] = ()
    ) -> str:
        """Advance up to ``n`` steps, never past the config's limits, pausing
        for the pocket census and each of ``observers`` when it is due. Stops
        early once the air area reaches ``until_air_mm2`` (mm^2), if given.

        Returns the stop reason ("running" if none was met).
        """
        watchers = (self._census, *observers)
        target = self.steps + n
        t0 = time.perf_counter()
        watched = 0.0  # the time the caller's observers take is not the run's
        while self.proceed and self.steps < target:
            if until_air_mm2 is not None and self.air_area_mm2 >= until_air_mm2:
                break
            code = self._advance(target, until_air_mm2, watchers)
            if code == S.NEED_GROW:
                self._grow()
                continue
            now = time.perf_counter()
            for watcher in watchers:
                if watcher.due(self).reached(self, now):
                    watcher.handle(self)
                    if watcher is not self._census:
                        watched += time.perf_counter() - now
                    now = time.perf_counter()
        self.wall_s += time.perf_counter() - t0 - watched
        if not self.proceed and self._rows[-1][-1, 0] != self.steps:
            last = np.empty((1, len(S.SERIES)))
            record_row(self._st, last, 0)
            self._rows.append(last)
        return self.stop_reason

    def _advance(
        self, target: int, until_air_mm2: float | None, watchers: Sequence[Observer]
    ) -> int:
        """One call of the kernel, up to the first stop or pause; returns its code."""
        dues = [w.due(self) for w in watchers]
        pause_step = min([float(target)] + [d.step for d in dues])
        if any(math.isfinite(d.wall_s) for d in dues):
            pause_step = min(pause_step, self.steps + WALL_CHECK_STEPS)
        pause_area = min([until_air_mm2 or math.inf] + [d.air_mm2 for d in dues])
        max_steps, max_area = self._limits
        code, rows = run(
            self._st,
            int(pause_step),
            pause_area if math.isfinite(pause_area) else 0.0,
            max_steps,
            max_area,
            self._area_code,
            self._record,
            self.config.output.series_every_steps,
        )
        if rows:
            self._rows.append(self._record[:rows].copy())
        return code

    def run(
        self,
        chunk: int = 20000,
        callback: Callable[[Simulation], Any] | None = None,
        observers: Sequence[Observer] = (),
    ) -> str:
        """Step until a stop condition, with ``observers`` watching;
        ``callback(sim)`` after every ``chunk`` steps."""
        while self.proceed:
            self.step(chunk, observers=observers)
            if callback is not None:
                callback(self)
        for watcher in observers:
            watcher.finish(self)
        return self.stop_reason

    def _area_limit(self) -> tuple[float, int]:
        """The user's air-area limit (mm^2, 0 for none: a time limit is the air
        area at which the constant flux reaches it) and its stop code."""
        lim = self.config.limits
        area, code = 0.0, S.STOP_MAX_AREA
        if lim.max_air_area_mm2 is not None:
            area = lim.max_air_area_mm2
        if lim.max_time_s is not None:
            flow = self.config.flow
            at_time = self.air_initial_mm2 + lim.max_time_s * flow.flux_mm3_per_s / flow.gap_mm
            if area == 0.0 or at_time < area:
                area, code = at_time, S.STOP_MAX_TIME
        return area, code

    @property
    def census_count(self) -> int:
        """The last whole percent of the cell's area at which the pockets were counted."""
        return int(self._st.counters[S.C_CENSUS])

    def record_census(self, count: int, pockets: int) -> None:
        """Record a pocket count taken at percent ``count``; keep the most counted."""
        cnt = self._st.counters
        cnt[S.C_CENSUS] = count
        if pockets > cnt[S.C_POCKETS_PEAK]:
            cnt[S.C_POCKETS_PEAK] = pockets
            self._st.totals[S.A_PEAK_AREA] = self.air_area_mm2

    @property
    def lambda_theory_mm(self) -> float:
        """The steady-finger theory's Lambda for this run's phi and A, mm."""
        return float(theory.characteristic_length(self.config.phi, self.config.model.a_mm2))

    def pockets(self) -> tuple[int, float]:
        """The sediment pockets the pattern encloses now: (count, area mm^2), as
        :func:`analysis.sediment_pockets` counts them with a least area of the
        theory's Lambda squared and this run's open walls."""
        return sediment_pockets(
            self.air_mask,
            self.concentration,
            self.grid_mm,
            self.lambda_theory_mm**2,
            self.open_walls,
        )

    def _grow(self) -> None:
        st = self._st
        nf, ni, heap, free, n_free = chain.grow(
            st.node_float,
            st.node_int,
            st.heap,
            st.free,
            st.counters[S.C_FREE],
            2 * st.node_float.shape[0],
        )
        st.counters[S.C_FREE] = n_free
        self._st = st._replace(
            node_float=nf, node_int=ni, heap=heap, free=free, held=np.zeros(nf.shape[0], np.int64)
        )  # the other scratch (touched among it) carries over

    # -- inspection --------------------------------------------------------
    @property
    def stop_reason(self) -> str:
        """Why the run stopped ("running" while it goes on); see kernels.state.STOP_NAMES."""
        return S.STOP_NAMES[int(self._st.counters[S.C_STOP])]

    def series_array(self) -> np.ndarray:
        """The recorded time series, shape (rows, len(S.SERIES))."""
        if len(self._rows) > 1:
            self._rows = [np.concatenate(self._rows)]
        return self._rows[0]

    @property
    def series(self) -> dict[str, np.ndarray]:
        """Recorded time series by column name (see :data:`S.SERIES`), plus
        time_s and lambda_mm."""
        data = self.series_array()
        out = {name: data[:, k].copy() for k, name in enumerate(S.SERIES)}
        out["time_s"] = self._time_at(out["air_area_mm2"])
        out["lambda_mm"] = out["air_area_mm2"] / out["perimeter_mm"]
        return out

    @property
    def closed(self) -> bool:
        """True for a closed chain (radial), False for one with ends on walls."""
        return int(self._st.counters[S.C_WALL_HEAD]) < 0

    @property
    def open_walls(self) -> tuple[str, ...]:
        """The walls whose reaching (by the air or its front, domain.edge_stop) ends
        the run; the others are sealed. Read from the state, so a resumed run
        reports its own."""
        return walls_of_bits(int(self._st.switches[S.I_STOP_WALLS]))

    @property
    def steps(self) -> int:
        return int(self._st.counters[S.C_STEP])

    @property
    def node_ids(self) -> np.ndarray:
        """Node ids in chain order (counter-clockwise)."""
        return chain.chain_order(self._st.node_int, int(self._st.counters[S.C_HEAD]))

    @property
    def chain_xy(self) -> np.ndarray:
        """Node coordinates in chain order, shape (N, 2), mm."""
        return self.chain_nodes()[0]

    @property
    def node_state(self) -> np.ndarray:
        """Per node in chain order: 1 mobile, 2 stagnant."""
        return self.chain_nodes()[1]

    def chain_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`chain_xy` and :attr:`node_state` together, in one walk along the chain."""
        st = self._st
        head, n = int(st.counters[S.C_HEAD]), int(st.counters[S.C_NODES])
        return chain.chain_nodes(st.node_float, st.node_int, head, n)

    @property
    def thresholds(self) -> np.ndarray:
        """Stored queue keys (lower bounds of the thresholds, mm) in chain order."""
        return self._st.node_float[self.node_ids, KEY].copy()

    @property
    def concentration(self) -> np.ndarray:
        """Bead concentration f[j, i] of each cell's liquid part (row j along y)."""
        return self._st.concentration

    @property
    def air_fraction(self) -> np.ndarray:
        """Fraction of each cell covered by air."""
        return self._st.air

    @property
    def air_mask(self) -> np.ndarray:
        """True for cells inside the air (at least half covered)."""
        return (self._st.flags & AIR) != 0

    @property
    def n_nodes(self) -> int:
        return int(self._st.counters[S.C_NODES])

    @property
    def n_stagnant(self) -> int:
        """Stagnant nodes in the chain (one moved along with a mobile segment, see
        ``numerics.mobile_nodes``, is replaced by a new node)."""
        return int(self._st.counters[S.C_STAGNANT])

    @property
    def fallback_deposits(self) -> int:
        """Deposits whose beads found no front near their node and went to the
        nearest free cell anywhere (0 in a healthy run)."""
        return int(self._st.counters[S.C_FALLBACK])

    @property
    def air_area_mm2(self) -> float:
        return float(self._st.totals[S.A_AREA])

    @property
    def perimeter_mm(self) -> float:
        return float(self._st.totals[S.A_PERIM])

    @property
    def lambda_mm(self) -> float:
        """The pattern's A_air / C now, mm (the summary's ``lambda_mm`` is taken
        when the front first reached a wall, if the run grew on after that)."""
        return self.air_area_mm2 / self.perimeter_mm

    @property
    def p_min(self) -> float:
        """Threshold of the last moved node (the pressure signal), mm."""
        return float(self._st.totals[S.A_PMIN])

    @property
    def time_s(self) -> float:
        """Physical time h (A_air - A_0) / q, s."""
        return float(self._time_at(self.air_area_mm2))

    def _time_at(self, air_area_mm2):
        """Physical time (s) at which the air area is ``air_area_mm2``."""
        flow = self.config.flow
        return flow.gap_mm * (air_area_mm2 - self.air_initial_mm2) / flow.flux_mm3_per_s

    @property
    def mass_mm2(self) -> float:
        """Total bead mass of the field, mm^2 of compact packing."""
        return bead_mass(self.concentration, self.air_fraction, self.grid_mm)

    @property
    def mass_in_air_mm2(self) -> float:
        """Bead mass left in cells inside the air (partly covered cells), mm^2."""
        m = self.air_mask
        return bead_mass(self.concentration[m], self.air_fraction[m], self.grid_mm)

    def summary(self) -> dict[str, Any]:
        """The run's figures, as written to summary.json (:func:`.summary.summarize`)."""
        from .summary import summarize

        return summarize(self)


@dataclass
class Result:
    """A finished run: its config, summary figures and final state."""

    config: Config
    summary: dict[str, Any]
    chain_xy: np.ndarray
    concentration: np.ndarray
    air_fraction: np.ndarray
    air_mask: np.ndarray

    @property
    def lambda_mm(self) -> float:
        """The summary's Lambda, mm: A_air / C when the front first reached a
        wall, or at the end if it never did."""
        return float(self.summary["lambda_mm"])


def simulate(config: Config | None = None, **overrides: Any) -> Result:
    """Run one simulation to its stop condition; ``overrides`` are dotted config keys."""
    config = (
        (config or Config.build()).replace(**overrides) if overrides else (config or Config.build())
    )
    sim = Simulation(config)
    sim.run()
    return Result(
        config,
        sim.summary(),
        sim.chain_xy,
        sim.concentration.copy(),
        sim.air_fraction.copy(),
        sim.air_mask,
    )
