"""The Simulation object: the state of a run, stepped and inspected from Python.

    sim = Simulation(Config.build(phi=0.3, seed=0))
    while sim.proceed:
        sim.step(1000)
    print(sim.lambda_mm, sim.stop_reason)

or in one call, ``result = simulate(config)``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import __version__, chain, stepper, theory
from .analysis import finger_tips, polygon_area, polygon_perimeter, sediment_pockets, self_crossings
from .chain import KEY, MOBILE, NEXT, PREV, STATE, X, Y
from .config import Config
from .field import (
    AIR,
    bead_mass,
    correlated_noise,
    direction_offsets,
    initial_flags,
    rasterize_polygon,
)
from .geometry import WALLS, air_polygon, initial_interface
from .laws import LAWS
from .rng import new_state, uniform

S = stepper  # slot names live in the stepper module
# the pockets are counted each time the air grows by this share of the cell's area
CENSUS_SHARE = 0.01
# the arrays of the stepper's state tuple, in order
STATE_ARRAYS = ("nf", "ni", "heap", "free", "cnt", "acc", "conc", "air", "flags", "offsets",
                "offdist", "prm", "iprm", "rng", "offstart")


def _initial_masses(displaced: float, xy: np.ndarray, closed: bool) -> np.ndarray:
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


class Simulation:
    """State of one run: chain, bead field, queue, random state, counters."""

    def __init__(self, config: Config, _state: dict[str, Any] | None = None):
        self.config = config
        self.grid_mm = config.numerics.grid_mm
        if _state is None:
            _state = self._initial_state()
        names = STATE_ARRAYS
        # a checkpoint from before an entry was added gets the config's value for a
        # new parameter and zero for a new counter or total
        current = {"prm": self._float_params, "iprm": self._int_params,
                   "cnt": lambda: np.zeros(S.N_CNT, np.int64),
                   "acc": lambda: np.zeros(S.N_ACC)}
        for key, fresh in current.items():
            full = fresh()
            if len(_state[key]) < len(full):
                full[:len(_state[key])] = _state[key]
                _state = {**_state, key: full}
        self._st = tuple(_state[k] for k in names) + stepper.scratch()
        self.rng_state = self._st[names.index("rng")]
        self.mass_initial = float(_state["mass_initial"])
        self.air_initial_mm2 = float(_state["air_initial_mm2"])
        self.wall_s = float(_state.get("wall_s", 0.0))
        self._code = int(_state.get("code", stepper.RUNNING))
        self._rows = [np.asarray(_state["series"], dtype=float).reshape(-1, len(stepper.SERIES))]
        self._record = np.empty((4096, len(stepper.SERIES)))
        # compile (or load from numba's cache) the stepping kernel now, taking no
        # step, so that wall_s and steps/s count the stepping alone
        stepper.run_recorded(self._st, self.steps, 0.0, self._record,
                             config.output.series_every_steps)

    @classmethod
    def from_state(cls, config: Config, state: dict[str, Any]) -> Simulation:
        """Rebuild a simulation from :meth:`state` (a checkpoint); it continues
        exactly as the original would have. It works on the state's arrays
        (no copy): rebuild two simulations from two states."""
        return cls(config, _state=state)

    def state(self) -> dict[str, Any]:
        """Everything needed to continue the run bit for bit (copies)."""
        out: dict[str, Any] = {k: a.copy() for k, a in zip(STATE_ARRAYS, self._st)}
        out.update(mass_initial=self.mass_initial, air_initial_mm2=self.air_initial_mm2,
                   wall_s=self.wall_s, code=self._code, series=self.series_array())
        return out

    def _initial_state(self) -> dict[str, Any]:
        config = self.config
        num = config.numerics
        dg = self.grid_mm
        seeds = np.random.SeedSequence(config.seed).spawn(2)
        nx = int(round(config.domain.width_mm / dg))
        ny = int(round(config.domain.height_mm / dg))
        conc = self._initial_field((ny, nx), np.random.default_rng(seeds[0]))
        air = np.zeros((ny, nx))
        d = config.domain
        start = initial_interface(d.geometry, d.width_mm, d.height_mm, d.initial_radius_mm,
                                  num.node_spacing_mm)
        xy = start.xy
        poly = air_polygon(d.geometry, xy, d.width_mm, d.height_mm)
        rasterize_polygon(poly[:, 0].copy(), poly[:, 1].copy(), dg, air)
        displaced = float(np.sum(conc * air))  # cell-area units
        if config.domain.initial_beads == "removed":
            displaced = 0.0
        mass_initial = bead_mass(conc, air, dg) + displaced * dg * dg
        capacity = max(4096, 4 * len(xy))
        nf, ni, heap, free = chain.allocate(capacity)
        n = len(xy)
        ids = free[capacity - n :][::-1].copy()
        for k, node in enumerate(ids):
            nf[node, X], nf[node, Y] = xy[k]
            ni[node, PREV] = ids[k - 1]
            ni[node, NEXT] = ids[(k + 1) % n]
            ni[node, STATE] = MOBILE
        cnt = np.zeros(S.N_CNT, np.int64)
        cnt[S.C_HEAD] = ids[0]
        cnt[S.C_TAIL] = ids[-1]
        cnt[S.C_WALL_HEAD] = start.head_wall
        cnt[S.C_WALL_TAIL] = start.tail_wall
        if not start.closed:
            ni[ids[0], PREV] = -1
            ni[ids[-1], NEXT] = -1
        cnt[S.C_NODES] = n
        cnt[S.C_FREE] = capacity - n
        acc = np.zeros(S.N_ACC)
        acc[S.A_AREA] = polygon_area(poly)
        acc[S.A_PERIM] = polygon_perimeter(xy, closed=start.closed)
        acc[S.A_PMIN] = np.nan
        offsets, offdist, offstart = direction_offsets(
            config.max_thickness / dg + 1.0, np.radians(num.sector_deg) / 2.0)
        rng = new_state(seeds[1])
        iprm = self._int_params()
        iprm[S.I_STOP_WALLS] = sum(1 << WALLS[w] for w in set(d.stop_walls))
        iprm[S.I_EDGE_AIR] = int(d.stop_at == "air")
        st = (nf, ni, heap, free, cnt, acc, conc, air, initial_flags(conc, air), offsets, offdist,
              self._float_params(), iprm, rng, offstart) + stepper.scratch()
        if num.thickness_noise_mode != "per_evaluation":
            lnoise = num.thickness_noise * dg
            for node in ids:
                nf[node, chain.NOISE] = lnoise * (2.0 * uniform(rng) - 1.0)
        stepper.initialize(st, ids, _initial_masses(displaced, xy, start.closed))
        first = np.empty((1, len(stepper.SERIES)))
        stepper.record_row(st, first, 0)
        state = dict(zip(STATE_ARRAYS, st[: len(STATE_ARRAYS)]))
        state.update(mass_initial=mass_initial, air_initial_mm2=float(acc[S.A_AREA]),
                     series=first)
        return state

    # -- set-up ------------------------------------------------------------
    def _initial_field(self, shape, rng) -> np.ndarray:
        noise_cfg = self.config.noise
        noise = correlated_noise(shape, self.config.noise_cells, noise_cfg.amplitude, rng)
        phi = self.config.phi
        conc = phi + noise if noise_cfg.mode == "absolute" else phi * (1.0 + noise)
        return np.clip(conc, 0.0, np.nextafter(1.0, 0.0))

    def _float_params(self) -> np.ndarray:
        c = self.config
        num = c.numerics
        p = np.zeros(S.N_PRM)
        p[S.P_SPACING] = num.node_spacing_mm
        p[S.P_GRID] = num.grid_mm
        p[S.P_MOVE] = num.move
        p[S.P_STRETCH] = num.move if num.stretch_length == "move" else num.node_spacing_mm
        p[S.P_A] = c.model.a_mm2
        p[S.P_LMAX] = c.max_thickness
        p[S.P_COS_HALF] = np.cos(np.radians(num.sector_deg) / 2.0)
        p[S.P_FRONT_STRETCH] = (0.0 if not num.front_stretch
                                 else 2.0 if num.front_stretch_area == "annulus" else 1.0)
        p[S.P_STRETCH_START] = num.stretch_start_mm or 0.0
        p[S.P_LNOISE] = num.thickness_noise * num.grid_mm
        p[S.P_WIDTH] = c.domain.width_mm
        p[S.P_HEIGHT] = c.domain.height_mm
        p[S.P_MARGIN] = num.grid_mm
        p[S.P_JANSSEN] = c.model.janssen_length_mm
        p[S.P_GRADIENT] = c.model.gradient
        p[S.P_EX] = np.cos(np.radians(c.model.uphill_deg))
        p[S.P_EY] = np.sin(np.radians(c.model.uphill_deg))
        return p

    def _int_params(self) -> np.ndarray:
        num = self.config.numerics
        p = np.zeros(S.N_IPRM, np.int64)
        p[S.I_HALF] = num.segment_nodes // 2
        p[S.I_MOBILE_HALF] = min(num.mobile_nodes, num.segment_nodes) // 2
        p[S.I_CURVE] = num.curvature_neighbours
        p[S.I_LAW] = LAWS[self.config.model.yield_law]
        p[S.I_NOISE_MODE] = stepper.NOISE_MODES[num.thickness_noise_mode]
        p[S.I_MAX_NEW] = 4 * num.segment_nodes
        p[S.I_DEPOSIT] = stepper.DEPOSITS[num.deposit]
        p[S.I_PINNED] = int(self.config.domain.end_nodes == "pinned")
        p[S.I_CURVE_FIT] = int(num.curvature_fit == "least_squares")
        return p

    # -- stepping ----------------------------------------------------------
    @property
    def proceed(self) -> bool:
        """False once a stop condition (including the config's limits) is met."""
        return self.stop_reason == "running"

    def step(self, n: int = 1, until_air_mm2: float | None = None) -> str:
        """Advance up to ``n`` steps, never past the config's limits, and stop
        early once the air area reaches ``until_air_mm2`` (for snapshots).

        Returns the stop reason ("running" if none was met).
        """
        if not self.proceed:
            return self.stop_reason
        limits = self.config.limits
        target = self.steps + n
        if limits.max_steps:  # None or 0: no limit
            target = min(target, limits.max_steps)
        area_limit = self._area_limit()
        pause_area = False
        if until_air_mm2 is not None and (area_limit <= 0 or until_air_mm2 < area_limit):
            area_limit, pause_area = until_air_mm2, True
        t0 = time.perf_counter()
        every = self.config.output.series_every_steps
        while True:
            census = self._next_census_mm2()
            limit = census if area_limit <= 0 else min(area_limit, census)
            code, rows = stepper.run_recorded(self._st, target, limit, self._record, every)
            if rows:
                self._rows.append(self._record[:rows].copy())
            if code == stepper.NEED_GROW:
                self._grow()
            elif code == stepper.STOP_MAX_AREA and limit == census and (
                    area_limit <= 0 or self.air_area_mm2 < area_limit):
                self._take_census()
            elif code != stepper.RECORD_FULL:
                break
        self.wall_s += time.perf_counter() - t0
        if code == stepper.STOP_MAX_STEPS and self.steps < (limits.max_steps or np.inf):
            code = stepper.RUNNING  # only this call's n was reached
        if code == stepper.STOP_MAX_AREA and pause_area:
            code = stepper.RUNNING  # only the caller's pause was reached
        self._code = code
        if code != stepper.RUNNING and self._rows[-1][-1, 0] != self.steps:
            last = np.empty((1, len(stepper.SERIES)))
            stepper.record_row(self._st, last, 0)
            self._rows.append(last)
        return self.stop_reason

    def run(self, chunk: int = 20000, callback: Callable[[Simulation], Any] | None = None) -> str:
        """Step until a stop condition; ``callback(sim)`` after every chunk."""
        while self.proceed:
            self.step(chunk)
            if callback is not None:
                callback(self)
        return self.stop_reason

    def _area_limit(self) -> float:
        lim = self.config.limits
        bounds = []
        if lim.max_air_area_mm2 is not None:
            bounds.append(lim.max_air_area_mm2)
        if lim.max_time_s is not None:
            flow = self.config.flow
            bounds.append(self.air_initial_mm2 + lim.max_time_s * flow.flux_mm3_per_s / flow.gap_mm)
        return min(bounds) if bounds else 0.0

    def _census_mm2(self) -> float:
        """Air area between two counts of the pockets: 1 % of the cell, mm^2."""
        return CENSUS_SHARE * self.config.domain.width_mm * self.config.domain.height_mm

    def _next_census_mm2(self) -> float:
        return (int(self._st[4][S.C_CENSUS]) + 1) * self._census_mm2()

    def _take_census(self) -> None:
        """Count the pockets now (the air has passed the next whole percent of the
        cell) and keep the most counted; the counts depend only on the run, not
        on how its steps were called."""
        cnt, acc = self._st[4], self._st[5]
        # at least the percent just passed, even where rounding puts the area a hair
        # below its multiple of the step (else the same pause would come back at once)
        passed = int(self.air_area_mm2 // self._census_mm2())
        cnt[S.C_CENSUS] = max(int(cnt[S.C_CENSUS]) + 1, passed)
        pockets = self.pockets()[0]
        if pockets > cnt[S.C_POCKETS_PEAK]:
            cnt[S.C_POCKETS_PEAK] = pockets
            acc[S.A_PEAK_AREA] = self.air_area_mm2

    @property
    def lambda_theory_mm(self) -> float:
        """The steady-finger theory's Lambda for this run's phi and A, mm."""
        return float(theory.characteristic_length(self.config.phi, self.config.model.a_mm2))

    def pockets(self) -> tuple[int, float]:
        """The sediment pockets the pattern encloses now: (count, area mm^2), as
        :func:`analysis.sediment_pockets` counts them with a least area of the
        theory's Lambda squared and this run's open edges."""
        return sediment_pockets(self.air_mask, self.concentration, self.grid_mm,
                                self.lambda_theory_mm ** 2, self.open_edges)

    def _grow(self) -> None:
        nf, ni, heap, free, cnt = self._st[:5]
        nf, ni, heap, free, n_free = chain.grow(nf, ni, heap, free, cnt[S.C_FREE], 2 * nf.shape[0])
        cnt[S.C_FREE] = n_free
        self._st = (nf, ni, heap, free) + self._st[4:]

    # -- inspection --------------------------------------------------------
    @property
    def stop_reason(self) -> str:
        code = self._code
        if code == stepper.STOP_MAX_AREA and self.config.limits.max_time_s is not None:
            return "max_time" if self._area_limit() < (
                self.config.limits.max_air_area_mm2 or np.inf) else "max_air_area"
        return stepper.STOP_NAMES[code]

    def series_array(self) -> np.ndarray:
        """The recorded time series, shape (rows, len(stepper.SERIES))."""
        if len(self._rows) > 1:
            self._rows = [np.concatenate(self._rows)]
        return self._rows[0]

    @property
    def series(self) -> dict[str, np.ndarray]:
        """Recorded time series by column name (see :data:`stepper.SERIES`), plus
        time_s and lambda_mm."""
        data = self.series_array()
        out = {name: data[:, k].copy() for k, name in enumerate(stepper.SERIES)}
        out["time_s"] = self._time_at(out["air_area_mm2"])
        out["lambda_mm"] = out["air_area_mm2"] / out["perimeter_mm"]
        return out

    @property
    def closed(self) -> bool:
        """True for a closed chain (radial), False for one with ends on walls."""
        return int(self._st[4][S.C_WALL_HEAD]) < 0

    @property
    def open_edges(self) -> tuple[str, ...]:
        """The domain's open edges (analysis.EDGES): those whose reaching (by the air
        or its front, domain.edge_stop) ends the run; the others are sealed walls."""
        walls = int(self._st[12][S.I_STOP_WALLS])
        return tuple(name for name, wall in WALLS.items() if walls & (1 << wall))

    @property
    def steps(self) -> int:
        return int(self._st[4][S.C_STEP])

    @property
    def node_ids(self) -> np.ndarray:
        """Node ids in chain order (counter-clockwise)."""
        return chain.chain_order(self._st[1], int(self._st[4][S.C_HEAD]))

    @property
    def chain_xy(self) -> np.ndarray:
        """Node coordinates in chain order, shape (N, 2), mm."""
        return self._st[0][self.node_ids][:, [X, Y]].copy()

    @property
    def node_state(self) -> np.ndarray:
        """Per node in chain order: 1 mobile, 2 stagnant."""
        return self._st[1][self.node_ids, STATE].copy()

    @property
    def thresholds(self) -> np.ndarray:
        """Stored queue keys (lower bounds of the thresholds, mm) in chain order."""
        return self._st[0][self.node_ids, KEY].copy()

    @property
    def concentration(self) -> np.ndarray:
        """Bead concentration f[j, i] of each cell's liquid part (row j along y)."""
        return self._st[6]

    @property
    def air_fraction(self) -> np.ndarray:
        """Fraction of each cell covered by air."""
        return self._st[7]

    @property
    def air_mask(self) -> np.ndarray:
        """True for cells inside the air (at least half covered)."""
        return (self._st[8] & AIR) != 0

    @property
    def n_nodes(self) -> int:
        return int(self._st[4][S.C_NODES])

    @property
    def n_stagnant(self) -> int:
        """Stagnant nodes in the chain (one moved along with a mobile segment, see
        ``numerics.mobile_nodes``, is replaced by a new node)."""
        return int(self._st[4][S.C_STAGNANT])

    @property
    def air_area_mm2(self) -> float:
        return float(self._st[5][S.A_AREA])

    @property
    def perimeter_mm(self) -> float:
        return float(self._st[5][S.A_PERIM])

    @property
    def lambda_mm(self) -> float:
        """The pattern's A_air / C now, mm (the summary's ``lambda_mm`` is taken
        when the front first reached a wall, if the run grew on after that)."""
        return self.air_area_mm2 / self.perimeter_mm

    @property
    def p_min(self) -> float:
        """Threshold of the last moved node (the pressure signal), mm."""
        return float(self._st[5][S.A_PMIN])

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
        """The run's figures, as written to summary.json."""
        cfg = self.config
        xy = self.chain_xy
        d = cfg.domain
        area = polygon_area(air_polygon(d.geometry, xy, d.width_mm, d.height_mm))
        perimeter = polygon_perimeter(xy, closed=self.closed)
        mass = self.mass_mm2
        cnt = self._st[4]
        lambda_theory = self.lambda_theory_mm
        pockets, pocket_area = self.pockets()
        acc = self._st[5]
        peak, peak_area = int(cnt[S.C_POCKETS_PEAK]), float(acc[S.A_PEAK_AREA])
        if pockets > peak:  # the end has more than any count before it
            peak, peak_area = pockets, area
        edge_step = int(cnt[S.C_EDGE])
        if 0 < edge_step < self.steps:  # grown on after its front first reached a wall
            lam = float(acc[S.A_EDGE_AREA] / acc[S.A_EDGE_PERIM])
        else:
            lam = area / perimeter
        return {
            "name": cfg.run_name,
            "phi": cfg.phi,
            "seed": cfg.seed,
            "width_mm": cfg.domain.width_mm,
            "height_mm": cfg.domain.height_mm,
            "geometry": cfg.domain.geometry,
            "steps": self.steps,
            "nodes": self.n_nodes,
            "stagnant_nodes": self.n_stagnant,
            "air_area_mm2": area,
            "perimeter_mm": perimeter,
            "lambda_mm": lam,
            "lambda_end_mm": area / perimeter,
            "edge_step": edge_step,
            "lambda_theory_mm": lambda_theory,
            "finger_tips": finger_tips(xy, self.closed, lambda_theory),
            "pockets": pockets,
            "pocket_area_mm2": pocket_area,
            "pockets_most": peak,
            "pockets_most_air_mm2": peak_area,
            "time_s": self.time_s,
            "mass_initial": self.mass_initial,
            "mass_final": mass,
            "mass_relative_drift": abs(mass - self.mass_initial) / self.mass_initial,
            "mass_in_air": self.mass_in_air_mm2,
            "mass_moved": float(self._st[5][S.A_MOVED]),
            "self_crossings": self_crossings(xy, closed=self.closed),
            "rejected_moves": int(cnt[S.C_REJECTED]),
            "fallback_deposits": int(cnt[S.C_FALLBACK]),
            "retraction_deficits": int(cnt[S.C_DEFICIT]),
            "wall_s": self.wall_s,
            "steps_per_s": self.steps / self.wall_s if self.wall_s > 0 else 0.0,
            "stop_reason": self.stop_reason,
            "version": __version__,
        }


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
    config = (config or Config.build()).replace(**overrides) if overrides else (
        config or Config.build())
    sim = Simulation(config)
    sim.run()
    return Result(config, sim.summary(), sim.chain_xy, sim.concentration.copy(),
                  sim.air_fraction.copy(), sim.air_mask)
