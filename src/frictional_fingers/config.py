"""Run configuration: frozen, validated, with the paper's values as defaults.

Lengths in mm, areas in mm^2, times in s. ``None`` for a derived length means
"the paper's rule": grid spacing 2/3 of the node spacing, move 0.1 of it, and
the link range L_max the theoretical finger half-width Lambda(phi).

A config round-trips through TOML (:meth:`Config.to_toml`,
:meth:`Config.from_toml`); invalid values raise :class:`ConfigError` with a
message naming the key and the allowed range.

The top-level key ``defaults`` names the version whose defaults fill the keys
a config leaves out (:data:`VERSION_DEFAULTS`): a config file without it was
written before it existed and is read with version 0.4's, so that it keeps
giving 0.4's results.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import Any, Literal, get_args

import numpy as np
import tomli_w
from annotated_types import Ge, Gt, Le, Lt
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from . import theory
from .geometry import INLET_WALLS, OPEN_WALLS, STOP_AT, Geometry
from .kernels.walls import WALL_NAMES, Wall


class ConfigError(ValueError):
    """An invalid configuration value; the message names the key and the range."""


# the bead noise's correlation, mm: 50 cells of the paper's grid (2/3 of 0.4 mm)
PAPER_NOISE_CORRELATION_MM = 50 * 2.0 / 3.0 * 0.4

# the defaults that changed from one version to the next, by the top-level key
# ``defaults``: a key a config leaves out takes its version's value here (else the
# Field's default, the same in every version). 0.5 holds the scheme's physical lengths
# in mm at every node spacing (docs/model.md, "Lengths"): the bead noise's
# correlation and the start of the stretched front's receivers. In 0.4 they were
# counted in grid cells (50) and nodes (the end of the moved stretch: 0 mm).
VERSION_DEFAULTS: dict[str, dict[str, Any]] = {
    "0.4": {
        "numerics.stretch_start_mm": 0.0,
        "noise.correlation_cells": 50,
        "noise.correlation_mm": None,
    },
    "0.5": {
        "numerics.stretch_start_mm": 1.6,
        "noise.correlation_cells": None,
        "noise.correlation_mm": PAPER_NOISE_CORRELATION_MM,
    },
}
DefaultsVersion = Literal["0.4", "0.5"]
CURRENT_DEFAULTS: DefaultsVersion = "0.5"
# what a config file without ``defaults`` was written by
UNVERSIONED_DEFAULTS: DefaultsVersion = "0.4"


def _current(key: str) -> Any:
    return VERSION_DEFAULTS[CURRENT_DEFAULTS][key]


# named sets of dotted-key settings (``Config.build(preset=...)``, ``--preset``)
PRESETS: dict[str, dict[str, Any]] = {
    # a run that goes on after its front reaches a wall: the front piles up against
    # it and the growth goes on until the air itself reaches one (a central
    # injection's default since version 0.4; here for the nozzle and the line too)
    "closed": {"domain.edge_stop": "air"},
    # the injection experiment of the paper's section II (its Fig. 3): a cell 20 cm across
    # and 30 cm long, the nozzle on the middle of a short side (geometry line: its drainage)
    "experiment": {
        "domain.width_mm": 200.0,
        "domain.height_mm": 300.0,
        "domain.geometry": "nozzle",
    },
    # half the paper's node spacing: grid, move and L noise halve with it, the
    # physical lengths stay (docs/validation.md, "Convergence")
    "fine": {"numerics.node_spacing_mm": 0.2},
}


# one preset's name, several (applied in order), or none
PresetNames = str | Sequence[str] | None


def preset_settings(preset: PresetNames) -> dict[str, Any]:
    """The dotted-key settings of one preset or several (later ones win)."""
    names = [preset] if isinstance(preset, str) else list(preset or ())
    settings: dict[str, Any] = {}
    for name in names:
        if name not in PRESETS:
            raise ConfigError(
                f"preset = {name!r}: unknown (allowed: one of {', '.join(sorted(PRESETS))})"
            )
        settings.update(PRESETS[name])
    return settings


# the largest integer an HDF5 int64 attribute (the run file's seed) and the kernels'
# int64 counters hold
INT64_MAX = 2**63 - 1


class _Section(BaseModel):
    # no inf or NaN for any float: none is a sensible length, count or amplitude
    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False
    )


class Domain(_Section):
    """The cell seen from above."""

    width_mm: float = Field(100.0, gt=0, description="domain size along x, mm")
    height_mm: float = Field(100.0, gt=0, description="domain size along y, mm")
    geometry: Geometry = Field(
        "radial",
        description="radial (central disc; the air reaching any wall stops it), "
        "nozzle (half-disc "
        "at y = 0; sealed side walls, the far side y = height stops it) or line (strip along "
        "y = 0; the far side stops it)",
    )
    initial_radius_mm: float = Field(
        2.0, gt=0, description="radius of the initial disc or half-disc, or strip thickness, mm"
    )
    initial_beads: Literal["front", "removed"] = Field(
        "front", description="beads of the initial air disc: pushed into a front, or removed"
    )
    edge_stop: Literal["front", "air"] | None = Field(
        None,
        description="the run ends when the compact front ahead of the air reaches an "
        "open wall (front; see open_walls), or only when the air itself comes within a grid "
        "cell of one (air: a front that reaches a wall piles up against it, since the cells "
        "beyond a wall count as full, and the growth goes on elsewhere). Default (unset): "
        "air for radial (the paper's scheme has no cells beyond the domain), front for "
        "nozzle and line (the suspension leaves the cell through its open far side)",
    )
    end_nodes: Literal["slide", "pinned"] = Field(
        "slide", description="an open chain's end nodes slide along their wall, or stay put"
    )
    open_walls: tuple[Wall, ...] | None = Field(
        None,
        description="walls whose reaching ends the run (breakthrough: by the air or "
        "its front, see edge_stop); the others are sealed, fronts pile up against them. "
        "Default (unset): all four for radial, the far side top for nozzle and line. On the "
        "command line 'left+top', or 'sealed' for none",
    )

    @property
    def stop_at(self) -> Literal["front", "air"]:
        """What must reach an open wall to end the run: edge_stop, or unset the
        geometry's own (STOP_AT: the air for radial, its front for nozzle and line)."""
        return self.edge_stop or STOP_AT[self.geometry]

    @property
    def stop_walls(self) -> tuple[Wall, ...]:
        """The walls whose reaching ends the run: open_walls, or unset the
        geometry's own (OPEN_WALLS); the others are sealed."""
        return OPEN_WALLS[self.geometry] if self.open_walls is None else self.open_walls

    @field_validator("open_walls", mode="before")
    @classmethod
    def _walls_from_text(cls, value: Any) -> Any:
        if isinstance(value, str):
            text = value.strip().lower()
            if text in ("", "sealed"):
                return ()
            return tuple(w.strip() for w in text.replace(",", "+").split("+"))
        return value

    @model_validator(mode="after")
    def _inlet_sealed(self) -> Domain:
        # the walls an open chain's ends slide along (and the line's air side) hold the
        # inlet: a front there would end the run at once
        inlet = INLET_WALLS[self.geometry]
        walls = list(self.open_walls or ())
        opened = sorted(set(walls) & set(inlet))
        if opened:
            allowed = [w for w in WALL_NAMES if w not in inlet]
            raise ValueError(
                f"domain.open_walls = {walls}: "
                f"{', '.join(opened)} holds the {self.geometry}'s inlet; allowed: "
                f"{', '.join(allowed)}"
            )
        return self


class Model(_Section):
    """The threshold law p = A kappa + sigma(L) - G (x . e)."""

    a_mm2: float = Field(theory.PAPER_A_MM2, gt=0, description="A = xi gamma / sigma_xi, mm^2")
    yield_law: Literal["linear", "janssen"] = Field("linear", description="sigma(L)")
    janssen_length_mm: float = Field(5.0, gt=0, description="Janssen length l, mm")
    gradient: float = Field(
        0.0,
        ge=0,
        description="reduced hydrostatic gradient G (tilted cell; or set tilt_deg, "
        "which derives it)",
    )
    uphill_deg: float = Field(90.0, ge=-360, le=360, description="direction e of the gradient, deg")
    tilt_deg: float | None = Field(
        None,
        ge=0,
        le=90,
        description="tilt alpha of the cell from the horizontal, deg: sets "
        "G = rho_l g sin(alpha) A / gamma (instead of gradient; unset: gradient's G)",
    )
    liquid_density_kg_m3: float = Field(
        1130.0,
        gt=0,
        description="density rho_l of the liquid, kg/m^3, for tilt_deg (air's "
        "neglected; 1130: the 2018 paper's 50 % water-glycerol)",
    )
    surface_tension_n_m: float = Field(
        0.060,
        gt=0,
        description="effective surface tension gamma, N/m, for tilt_deg (0.060: "
        "the 2018 paper's value for its mixture; the effective one may deviate)",
    )
    downhill: Literal["-y", "+y", "-x", "+x"] | None = Field(
        None,
        description="downhill direction in the cell's plane: sets e = -downhill "
        "(instead of uphill_deg; unset: uphill_deg's e)",
    )

    @model_validator(mode="after")
    def _one_way_each(self) -> Model:
        if self.tilt_deg is not None and self.gradient != 0.0:
            raise ValueError(
                f"model.tilt_deg = {self.tilt_deg:g} and model.gradient = {self.gradient:g}: "
                "set one of them (tilt_deg derives G from the tilt)"
            )
        default = Model.model_fields["uphill_deg"].default
        if self.downhill is not None and self.uphill_deg != default:
            raise ValueError(
                f"model.downhill = {self.downhill!r} and model.uphill_deg = "
                f"{self.uphill_deg:g}: set one of them (downhill fixes e = -downhill)"
            )
        return self

    @property
    def reduced_gradient(self) -> float:
        """G, the gradient term's factor: ``gradient``, or with ``tilt_deg`` set the
        hydrostatic pressure rho_l g sin(alpha) per length reduced as the threshold is
        (p = P xi / sigma_xi = P A / gamma): G = rho_l g sin(alpha) A / gamma, A in m^2."""
        if self.tilt_deg is None:
            return self.gradient
        return (
            self.liquid_density_kg_m3
            * STANDARD_GRAVITY
            * float(np.sin(np.radians(self.tilt_deg)))
            * self.a_mm2
            * 1e-6
            / self.surface_tension_n_m
        )

    @property
    def uphill_vector(self) -> tuple[float, float]:
        """The unit vector e (uphill): minus ``downhill`` (exact), or
        (cos, sin) of ``uphill_deg``."""
        if self.downhill is not None:
            return UPHILL_OF[self.downhill]
        angle = np.radians(self.uphill_deg)
        return float(np.cos(angle)), float(np.sin(angle))


# g, m/s^2 (tilt_deg's hydrostatic gradient)
STANDARD_GRAVITY = 9.81
# the uphill unit vector e of each downhill direction
UPHILL_OF: dict[str, tuple[float, float]] = {
    "-y": (0.0, 1.0),
    "+y": (0.0, -1.0),
    "-x": (1.0, 0.0),
    "+x": (-1.0, 0.0),
}


class Numerics(_Section):
    """Discretisation of the scheme (SPEC sections 3-4)."""

    node_spacing_mm: float = Field(0.4, gt=0, description="ideal node spacing delta, mm")
    grid_spacing_mm: float | None = Field(None, gt=0, description="bead grid spacing (2/3 delta)")
    move_mm: float | None = Field(None, gt=0, description="centre displacement (0.1 delta)")
    stretch_length: Literal["move", "spacing"] = Field(
        "move", description="length in Eq. 7's stretch 1 + kappa_bar * length"
    )
    segment_nodes: int = Field(7, ge=3, le=15, description="moving nodes per step (odd)")
    mobile_nodes: int = Field(
        5,
        ge=1,
        le=15,
        description="nodes at the middle of the moving segment that must be "
        "mobile for it to move (odd; segment_nodes or more: all, the paper's rule)",
    )
    curvature_neighbours: int = Field(4, ge=2, le=10, description="spline neighbours per side")
    curvature_fit: Literal["interpolating", "least_squares"] = Field(
        "interpolating",
        description="curvature from the cubic spline through the node and "
        "its neighbours, or from their least-squares cubic (FITPACK's default smoothing)",
    )
    sector_deg: float = Field(90.0, gt=0, le=360, description="opening of the link sector, deg")
    max_thickness_mm: float | None = Field(None, gt=0, description="link range L_max (Lambda)")
    max_thickness_factor: float = Field(
        1.0, gt=0, le=10, description="L_max in units of Lambda(phi) when max_thickness_mm is unset"
    )
    thickness_noise: float = Field(
        1.0, ge=0, description="amplitude of the L noise, in grid spacings"
    )
    thickness_noise_mode: Literal["per_node", "per_move", "per_evaluation", "per_update"] = Field(
        "per_node", description="when the L noise is drawn"
    )
    deposit: Literal["link", "wedge", "wedge_front"] = Field(
        "wedge",
        description="swept beads go to the node's link, or ahead of it (its wedge), "
        "or into its wedge only as deep as its front (wedge_front)",
    )
    front_stretch: bool = Field(
        True, description="the front a move stretches passes its beads to the sides"
    )
    front_stretch_area: Literal["thickness", "annulus"] = Field(
        "thickness",
        description="area the stretched front passes on per length dl: L dl "
        "(thickness), or only the part of Eq. 10's annulus that pushing along the normals "
        "leaves out, L (L kappa / 2) dl (annulus)",
    )
    stretch_start_mm: float = Field(
        _current("numerics.stretch_start_mm"),
        ge=0,
        description="chain distance from the moved node at which the stretched "
        "front's receivers begin, mm, or the end of the moved stretch (4 delta) "
        "if that is farther (0: always there)",
    )
    wedge_front_depth_mm: float | None = Field(
        None,
        ge=0,
        description="with deposit = wedge_front, how far beyond the node's front "
        "thickness L (its link distance) its wedge takes beads, mm: a length held at "
        "every node spacing (unset: one grid cell, which shrinks with delta; only "
        "with wedge_front)",
    )

    @model_validator(mode="after")
    def _odd_counts(self) -> Numerics:
        if self.segment_nodes % 2 == 0:
            raise ValueError(f"numerics.segment_nodes = {self.segment_nodes}: must be odd, 3 to 15")
        if self.mobile_nodes % 2 == 0:
            raise ValueError(f"numerics.mobile_nodes = {self.mobile_nodes}: must be odd, 1 to 15")
        if self.wedge_front_depth_mm is not None and self.deposit != "wedge_front":
            raise ValueError(
                f"numerics.wedge_front_depth_mm = {self.wedge_front_depth_mm:g} with "
                f"numerics.deposit = {self.deposit!r}: allowed only with deposit = "
                "'wedge_front' (>= 0 mm; unset: one grid cell)"
            )
        return self

    @property
    def grid_mm(self) -> float:
        return self.grid_spacing_mm or 2.0 / 3.0 * self.node_spacing_mm

    @property
    def move(self) -> float:
        return self.move_mm or 0.1 * self.node_spacing_mm

    @property
    def wedge_front_depth(self) -> float:
        """How far beyond L the wedge_front deposit fills, mm: wedge_front_depth_mm,
        or unset one grid cell."""
        if self.wedge_front_depth_mm is None:
            return self.grid_mm
        return self.wedge_front_depth_mm


class Noise(_Section):
    """Correlated perturbation of the initial bead field (SPEC section 5)."""

    amplitude: float = Field(0.05, ge=0, lt=1, description="bound of the perturbation")
    correlation_cells: int | None = Field(
        _current("noise.correlation_cells"),
        ge=1,
        le=INT64_MAX,
        description="coarse-lattice spacing in grid cells (instead of correlation_mm)",
    )
    correlation_mm: float | None = Field(
        _current("noise.correlation_mm"),
        gt=0,
        description="coarse-lattice spacing in mm, rounded to whole grid cells: "
        "the field's width at any node spacing",
    )
    mode: Literal["absolute", "relative"] = Field(
        "absolute", description="f = phi + n (absolute) or phi (1 + n) (relative)"
    )


class Flow(_Section):
    """Cell gap and driving, for physical time t = h (A_air - A_0) / q."""

    gap_mm: float = Field(0.5, gt=0, description="plate gap h, mm")
    flux_mm3_per_s: float = Field(20.0 / 60.0, gt=0, description="air flux q, mm^3/s")


class Limits(_Section):
    """User stop conditions (0 or absent: no limit)."""

    max_steps: int | None = Field(
        None, ge=0, le=INT64_MAX, description="stop after this many steps"
    )
    max_air_area_mm2: float | None = Field(None, gt=0, description="stop at this air area")
    max_time_s: float | None = Field(None, gt=0, description="stop at this physical time")


class Output(_Section):
    """What a run keeps (does not change the simulation)."""

    series_every_steps: int = Field(
        10, ge=1, le=INT64_MAX, description="time-series row every N steps"
    )
    snapshot_every_air_mm2: float | None = Field(
        None,
        gt=0,
        description="snapshot each time the air area grows by this, mm^2 "
        "(default: 1 % of the domain's area)",
    )
    snapshot_every_steps: int | None = Field(
        None, ge=1, le=INT64_MAX, description="snapshot every N steps"
    )
    checkpoint_every_s: float = Field(30.0, gt=0, description="checkpoint interval, wall s")


class Config(_Section):
    """Everything that fixes a run; with the seed it fixes it bit for bit."""

    defaults: DefaultsVersion = Field(
        CURRENT_DEFAULTS,
        description="the version whose defaults fill the keys left out "
        "(a config file without this key: 0.4)",
    )
    phi: float = Field(0.3, gt=0, lt=1, description="normalised filling fraction")
    seed: int = Field(0, ge=0, le=INT64_MAX, description="random seed")
    name: str | None = Field(None, description="run name (default: derived from phi and seed)")
    domain: Domain = Domain()
    model: Model = Model()
    numerics: Numerics = Numerics()
    noise: Noise = Noise()
    flow: Flow = Flow()
    limits: Limits = Limits()
    output: Output = Output()

    @model_validator(mode="before")
    @classmethod
    def _version_defaults(cls, data: Any) -> Any:
        """Fill the keys whose default changed with their version's values
        (:data:`VERSION_DEFAULTS`). The bead noise's width is given by one of its
        two keys (a 0.4 config has both, and correlation_mm, if set, wins)."""
        if not isinstance(data, dict):
            return data
        version = data.get("defaults", CURRENT_DEFAULTS)
        if isinstance(version, float):  # --set defaults=0.4 reads as a number
            version = data["defaults"] = f"{version:g}"
        if version not in VERSION_DEFAULTS:
            return data  # the field's own check names the allowed values
        data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
        noise = data.setdefault("noise", {})
        if not isinstance(noise, dict) or not isinstance(data.setdefault("numerics", {}), dict):
            return data
        cells, mm = noise.get("correlation_cells"), noise.get("correlation_mm")
        if cells is None and mm is None:  # neither given: the version's default
            noise.pop("correlation_cells", None)
            noise.pop("correlation_mm", None)
        elif version != UNVERSIONED_DEFAULTS:  # 0.4 kept both, correlation_mm winning
            if cells is not None and mm is not None:
                raise ValueError(
                    f"noise.correlation_cells = {cells!r} and noise.correlation_mm = {mm!r}: "
                    "set one of them (the other unset)"
                )
            noise.setdefault("correlation_cells", None)
            noise.setdefault("correlation_mm", None)
        for key, value in VERSION_DEFAULTS[version].items():
            section, name = key.split(".")
            data[section].setdefault(name, value)
        return data

    @model_validator(mode="after")
    def _fits(self) -> Config:
        d = self.domain
        r = d.initial_radius_mm
        grid = self.numerics.grid_mm
        need_w = 2.0 * (r + 4.0 * grid)
        need_h = need_w if d.geometry == "radial" else r + 8.0 * grid
        for key, size, need in (
            ("width_mm", d.width_mm, need_w),
            ("height_mm", d.height_mm, need_h),
        ):
            if size < need:
                raise ValueError(
                    f"domain.{key} = {size:g}: too small for the initial air "
                    f"(initial_radius_mm = {r:g}); must be >= {need:g} mm"
                )
        spacing = self.numerics.node_spacing_mm
        lengths = {"radial": 2 * np.pi * r, "nozzle": np.pi * r, "line": d.width_mm}
        n = lengths[d.geometry] / spacing
        need_n = 2 * (self.numerics.segment_nodes // 2 + 2) + 5
        if n < need_n:
            raise ValueError(
                f"domain.initial_radius_mm = {r:g}: the initial chain has {n:.0f} nodes, too "
                f"few for a segment of {self.numerics.segment_nodes} (needs {need_n}); use a "
                "larger radius or a smaller node spacing"
            )
        # the target spline of a move runs through the nodes half + 2 away on either
        # side of the centre: on a circle of air they must lie less than a quarter
        # turn away, or the spline folds back and the first moves are refused
        arc = 2 * (self.numerics.segment_nodes // 2 + 2) * spacing
        if d.geometry != "line" and arc >= np.pi * r:
            raise ValueError(
                f"domain.initial_radius_mm = {r:g}: a move's spline spans {arc:g} mm of "
                f"the initial circle, half of it or more; must be > {arc / np.pi:.3g} mm "
                "(or use a smaller node spacing)"
            )
        if self.noise_cells < 1:
            raise ValueError(
                f"noise.correlation_mm = {self.noise.correlation_mm:g}: rounds to no grid "
                f"cell ({grid:g} mm); must be > {grid / 2:g} mm"
            )
        _check_memory(self)
        return self

    # -- derived values --------------------------------------------------
    @property
    def run_name(self) -> str:
        return self.name or f"{self.domain.geometry}-phi{self.phi:g}-seed{self.seed}"

    @property
    def noise_cells(self) -> int:
        """Coarse-lattice spacing of the bead noise, grid cells."""
        if self.noise.correlation_mm is not None:
            return int(round(self.noise.correlation_mm / self.numerics.grid_mm))
        assert self.noise.correlation_cells is not None  # _version_defaults sets one
        return self.noise.correlation_cells

    @property
    def max_thickness(self) -> float:
        """L_max, mm: the configured value or max_thickness_factor * Lambda(phi)."""
        return self.numerics.max_thickness_mm or self.numerics.max_thickness_factor * float(
            theory.characteristic_length(self.phi, self.model.a_mm2)
        )

    # -- construction and I/O ---------------------------------------------
    @classmethod
    def build(
        cls, data: dict[str, Any] | None = None, *, preset: PresetNames = None, **overrides: Any
    ) -> Config:
        """Validated config from nested ``data``, then named presets, then dotted-key
        ``overrides`` (each overriding the one before).

        ``Config.build(phi=0.2, preset="fine", **{"noise.amplitude": 0.02})``;
        raises ConfigError.
        """
        merged = _nested(dict(data or {}))
        for key, value in {**preset_settings(preset), **overrides}.items():
            _set_dotted(merged, key, value)
        try:
            return cls.model_validate(merged)
        except ValidationError as err:
            raise ConfigError(_describe(err)) from None

    def replace(self, **overrides: Any) -> Config:
        """A copy with dotted-key overrides, validated."""
        return Config.build(self.to_dict(), **overrides)

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    def to_toml(self) -> str:
        return tomli_w.dumps(_drop_none(self.to_dict()))

    @classmethod
    def from_toml(cls, text: str, *, preset: PresetNames = None, **overrides: Any) -> Config:
        """The config of a TOML file; one without ``defaults`` is read with 0.4's."""
        return cls.build(_versioned(_parse_toml(text)), preset=preset, **overrides)

    @classmethod
    def from_written(cls, text: str) -> Config:
        """The config of a run as a run file or run directory recorded it (TOML).

        A key added to the package since then gets the value the run had, not
        the new default: ``numerics.mobile_nodes`` (default 5 since version
        0.2) was the whole segment before it existed.
        """
        data = _versioned(_parse_toml(text))
        numerics = data.setdefault("numerics", {})
        if isinstance(numerics, dict) and "mobile_nodes" not in numerics:
            numerics["mobile_nodes"] = numerics.get(
                "segment_nodes", Numerics.model_fields["segment_nodes"].default
            )
        return cls.build(data)


# -- the memory a run needs, checked before anything is allocated --

# bytes per grid cell: the state's concentration and air fraction (float64) and flags
# (uint8); the run file writer's reference field (float64); a checkpoint's copies of the
# three (state.pack, Simulation.state); a snapshot's work arrays (storage.snapshot_of:
# the concentration with the reference where air covers a cell and its change, float64,
# then stored as float32 change and air fraction and uint8 compact and covered masks)
BYTES_PER_CELL = (8 + 8 + 1) + 8 + (8 + 8 + 1) + (8 + 8 + 4 + 4 + 1 + 1)
# bytes per node of the chain (kernels.chain.allocate: 8 float64 and 5 int64 columns,
# the heap and the free stack), twice over while the storage grows into a copy
BYTES_PER_NODE = 2 * (8 * 8 + 5 * 8 + 8 + 8)
# bytes per offset of the link-search stencils (kernels.field.direction_offsets: two
# int64 and a float64 per entry, and the index that picks it)
BYTES_PER_OFFSET = 8 + 8 + 8 + 8


def machine_memory() -> int | None:
    """The machine's physical memory, bytes (None where the system does not say)."""
    import os

    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def memory_estimate(config: Config) -> dict[str, float]:
    """Rough bytes a run of ``config`` needs at most, by the keys that set each part:
    the grid's per-cell arrays (domain size over the grid spacing), the chain (at most
    the domain's area over L_max long, at the node spacing) and the link-search
    stencils (a disc of radius L_max in grid cells, one sector of it per direction bin)."""
    d = config.domain
    num = config.numerics
    dg = num.grid_mm
    cells = (d.width_mm / dg) * (d.height_mm / dg)
    lmax = config.max_thickness
    radius = lmax / dg + 2.0
    disc = np.pi * radius * radius
    share = min(1.0, num.sector_deg / 360.0 + 4.0 / 128)
    stencil = disc * (1.0 + 128 * share + 16) * BYTES_PER_OFFSET
    initial = {"radial": 2 * np.pi, "nozzle": np.pi}.get(d.geometry, 0.0) * d.initial_radius_mm
    length = max(initial, d.width_mm, d.width_mm * d.height_mm / lmax)
    nodes = max(4096.0, 4.0 * length / num.node_spacing_mm)
    return {
        "domain.width_mm, domain.height_mm": cells * BYTES_PER_CELL,
        "numerics.node_spacing_mm": nodes * BYTES_PER_NODE,
        "numerics.max_thickness_mm": stencil,
    }


def _bytes(n: float) -> str:
    for unit, size in (("PiB", 2.0**50), ("TiB", 2.0**40), ("GiB", 2.0**30), ("MiB", 2.0**20)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1024:.3g} KiB"


def _check_memory(config: Config) -> None:
    memory = machine_memory()
    if not memory:
        return
    parts = memory_estimate(config)
    total = sum(parts.values())
    if total <= memory:
        return
    key = max(parts, key=lambda k: parts[k])
    d = config.domain
    dg = config.numerics.grid_mm
    values = {
        "domain.width_mm, domain.height_mm": f"{d.width_mm:g} x {d.height_mm:g} mm at a grid "
        f"spacing of {dg:g} mm ({d.width_mm / dg * (d.height_mm / dg):.3g} cells)",
        "numerics.node_spacing_mm": f"{config.numerics.node_spacing_mm:g} mm",
        "numerics.max_thickness_mm": f"L_max {config.max_thickness:g} mm, "
        f"{config.max_thickness / dg:.3g} grid cells",
    }
    raise ValueError(
        f"{key} = {values[key]}: a run needs about {_bytes(total)} of memory, "
        f"more than this machine has ({_bytes(memory)})"
    )


def parse_assignments(items: Sequence[str], lists: bool = False) -> dict[str, Any]:
    """Dotted-key settings from "KEY=VALUE" strings (the fingers command's
    --set): {"noise.amplitude": 0.02}. Values become bool, None, int or float
    where they read as one, else stay strings. With ``lists``, each value is a
    comma-separated list ("KEY=V1,V2"; a sweep's axes)."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            example = "noise.amplitude=0.02,0.05" if lists else "noise.amplitude=0.02"
            form = "KEY=V1,V2,..." if lists else "KEY=VALUE"
            raise ConfigError(f"--set {item!r}: expected {form}, e.g. {example}")
        key, value = (part.strip() for part in item.split("=", 1))
        if not key or "" in key.split("."):
            form = "KEY=V1,V2,..." if lists else "KEY=VALUE"
            raise ConfigError(
                f"--set {item!r}: expected {form} with a dotted KEY, e.g. noise.amplitude"
            )
        out[key] = (
            [_scalar(v.strip()) for v in value.split(",") if v.strip()] if lists else _scalar(value)
        )
    return out


def _scalar(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def _parse_toml(text: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"config file is not valid TOML: {err}") from None


def _versioned(data: dict[str, Any]) -> dict[str, Any]:
    """A config file's data, read with 0.4's defaults if it names no version."""
    return {"defaults": UNVERSIONED_DEFAULTS, **data}


def _nested(data: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out[key] = _nested(value)
        else:
            _set_dotted(out, key, value)
    return out


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key}: '{part}' is a value, not a section")
        node = nxt
    node[parts[-1]] = value


def _drop_none(data: dict[str, Any]) -> dict[str, Any]:
    return {
        k: _drop_none(v) if isinstance(v, dict) else v for k, v in data.items() if v is not None
    }


def _field_info(loc: tuple):
    model: Any = Config
    info = None
    for part in loc:
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None
        info = fields[part]
        model = info.annotation
    return info


def _allowed(info) -> str:
    if info is None:
        return ""
    bounds = []

    def num(v: Any) -> str:
        return str(v) if isinstance(v, int) and abs(v) > 10**6 else f"{v:g}"

    for m in info.metadata:
        if isinstance(m, Gt):
            bounds.append(f"> {num(m.gt)}")
        elif isinstance(m, Ge):
            bounds.append(f">= {num(m.ge)}")
        elif isinstance(m, Lt):
            bounds.append(f"< {num(m.lt)}")
        elif isinstance(m, Le):
            bounds.append(f"<= {num(m.le)}")
    return " and ".join(bounds)


def _describe(err: ValidationError) -> str:
    """One line per problem: 'key = value: what is wrong (allowed: range)'."""
    lines = []
    for e in err.errors():
        loc = tuple(p for p in e["loc"] if isinstance(p, str))
        key = ".".join(loc) or "config"
        if e["type"] == "extra_forbidden":
            lines.append(f"{key}: unknown key")
            continue
        if e["type"] == "value_error":
            lines.append(str(e["ctx"]["error"]))
            continue
        allowed = _allowed(_field_info(loc))
        ctx = e.get("ctx", {})
        if "expected" in ctx:
            allowed = f"one of {ctx['expected']}"
        msg = f"{key} = {e['input']!r}: {e['msg'].lower()}"
        if allowed:
            msg += f" (allowed: {allowed})"
        lines.append(msg)
    return "; ".join(lines)


# -- describing the keys: the configuration reference and `fingers config --comments` --

# units that a key's name does not end in (the others: _mm, _mm2, _mm3_per_s, _s, _deg, ...)
_UNITS = {"thickness_noise": "grid spacings", "correlation_cells": "grid cells"}
_SUFFIX_UNITS = (
    ("_mm3_per_s", "mm³/s"),
    ("_mm2", "mm²"),
    ("_mm", "mm"),
    ("_deg", "deg"),
    ("_cells", "grid cells"),
    ("_steps", "steps"),
    ("_s", "s"),
)


def _choices(annotation: Any) -> list[str]:
    """The values a Literal allows (also inside ``| None`` and ``tuple[...]``)."""
    if getattr(annotation, "__origin__", None) is Literal:
        return [str(a) for a in get_args(annotation)]
    return [c for arg in get_args(annotation) for c in _choices(arg)]


def _describe_key(name: str, info: Any) -> dict[str, Any]:
    """Unit, default and allowed values of one Field, from its type and constraints."""
    sub = info.annotation
    args = get_args(sub)
    choices = _choices(sub)
    unit = "-"
    if choices and any(getattr(a, "__origin__", None) is tuple for a in (sub, *args)):
        allowed = f"any of {', '.join(choices)} (none: 'sealed')"
    elif choices:
        allowed = "one of " + ", ".join(choices)
    elif sub is bool:
        allowed = "true or false"
    elif str in (sub, *args):
        allowed = "text"
    else:
        allowed = " ".join(
            filter(None, ["integer" if int in (sub, *args) else "number", _allowed(info)])
        )
        unit = _UNITS.get(name) or next((u for s, u in _SUFFIX_UNITS if name.endswith(s)), "-")
    if type(None) in args:
        allowed += ", or unset"
    default = info.get_default(call_default_factory=True)
    return {
        "default": list(default) if isinstance(default, tuple) else default,
        "unit": unit,
        "allowed": allowed,
        "description": info.description or "",
    }


def describe_keys(config: Config | None = None) -> list[dict[str, Any]]:
    """Every key of the configuration, in ``fingers config`` order: dicts with
    ``key`` (dotted), ``section``, ``value`` (in ``config``, default the defaults),
    ``default``, ``unit``, ``allowed`` and ``description`` (the Field's). The one
    description of the keys: the docs' configuration reference and
    ``fingers config --comments`` are made from it."""
    values = (config or Config()).to_dict()
    out = []
    for name, info in Config.model_fields.items():
        section = info.annotation
        if isinstance(section, type) and issubclass(section, BaseModel):
            out += [
                {
                    "key": f"{name}.{key}",
                    "section": name,
                    "value": values[name][key],
                    **_describe_key(key, sub),
                }
                for key, sub in section.model_fields.items()
            ]
        else:
            out.append(
                {"key": name, "section": "", "value": values[name], **_describe_key(name, info)}
            )
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def to_commented_toml(config: Config | None = None) -> str:
    """The configuration as TOML (default: the defaults) with each key's
    description, unit, default and allowed values in ``#`` comments above it;
    an unset key is a comment too. It parses back to the same Config
    (``Config.from_toml``)."""
    import textwrap

    lines: list[str] = []
    section = ""
    for d in describe_keys(config):
        if d["section"] != section:
            section = d["section"]
            doc = (Config.model_fields[section].annotation.__doc__ or "").strip()
            lines += ["", f"[{section}]", f"# {doc}", ""]
        default = "unset" if d["default"] is None else _toml_value(d["default"])
        unit = "" if d["unit"] == "-" else f"unit {d['unit']}; "
        text = f"{d['description']} ({unit}default {default}; allowed: {d['allowed']})"
        lines += textwrap.wrap(text, 88, initial_indent="# ", subsequent_indent="# ")
        name = d["key"].rsplit(".", 1)[-1]
        lines.append(
            f"# {name} is unset" if d["value"] is None else f"{name} = {_toml_value(d['value'])}"
        )
    return "\n".join(lines) + "\n"
