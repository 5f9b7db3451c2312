"""Run configuration: paper defaults, validation messages, TOML round trip."""

import numpy as np
import pytest
from pydantic import ValidationError

from frictional_fingers import theory
from frictional_fingers.config import Config, ConfigError, parse_assignments


def test_defaults_are_the_papers():
    c = Config.build()
    num = c.numerics
    assert num.node_spacing_mm == 0.4
    assert num.grid_mm == pytest.approx(2.0 / 3.0 * 0.4, rel=1e-15)
    assert num.move == pytest.approx(0.04, rel=1e-15)
    assert num.segment_nodes == 7
    assert num.sector_deg == 90.0
    assert num.stretch_length == "move"
    assert c.model.a_mm2 == 3.61 == theory.PAPER_A_MM2
    assert c.model.yield_law == "linear" and c.model.gradient == 0.0
    assert c.defaults == "0.5"
    # the physical lengths of the scheme in mm (docs/model.md, "Lengths"): the bead
    # noise's correlation, 50 cells of the paper's grid, and the stretched front's start
    assert c.noise.amplitude == 0.05 and c.noise.correlation_cells is None
    assert c.noise.correlation_mm == pytest.approx(50 * 2.0 / 3.0 * 0.4, rel=1e-15)
    assert c.noise_cells == 50 and num.stretch_start_mm == 1.6
    assert c.noise.mode == "absolute"
    assert c.flow.gap_mm == 0.5
    assert c.domain.width_mm == c.domain.height_mm == 100.0
    assert c.phi == 0.3 and c.seed == 0
    assert c.max_thickness == theory.characteristic_length(c.phi, c.model.a_mm2)
    assert c.limits.max_steps is None and c.limits.max_air_area_mm2 is None
    assert c.run_name == "radial-phi0.3-seed0"


@pytest.mark.parametrize("phi", [0.1, 0.2, 0.5, 0.9])
def test_max_thickness_is_lambda(phi):
    c = Config.build(phi=phi)
    assert c.max_thickness == theory.characteristic_length(phi)
    assert Config.build(phi=phi, **{"numerics.max_thickness_mm": 2.5}).max_thickness == 2.5
    assert Config.build(phi=phi, **{"model.a_mm2": 1.0}).max_thickness == pytest.approx(
        2.0 * theory.chi(phi), rel=1e-15
    )
    scaled = Config.build(phi=phi, **{"numerics.max_thickness_factor": 1.25})
    assert scaled.max_thickness == pytest.approx(
        1.25 * theory.characteristic_length(phi), rel=1e-15
    )
    both = {"numerics.max_thickness_factor": 1.25, "numerics.max_thickness_mm": 2.5}
    assert Config.build(phi=phi, **both).max_thickness == 2.5  # an explicit length wins


def test_explicit_derived_lengths():
    c = Config.build(
        **{
            "numerics.grid_spacing_mm": 0.2,
            "numerics.move_mm": 0.01,
            "numerics.node_spacing_mm": 0.3,
        }
    )
    assert c.numerics.grid_mm == 0.2 and c.numerics.move == 0.01
    c = Config.build(**{"numerics.node_spacing_mm": 0.3})
    assert c.numerics.grid_mm == pytest.approx(0.2) and c.numerics.move == pytest.approx(0.03)


def test_toml_round_trip():
    for c in (
        Config.build(),
        Config.build(
            phi=0.15,
            seed=7,
            name="x",
            **{
                "noise.amplitude": 0.02,
                "numerics.max_thickness_mm": 3.0,
                "limits.max_steps": 1000,
                "limits.max_air_area_mm2": 50.0,
                "domain.initial_beads": "removed",
                "model.yield_law": "janssen",
                "numerics.thickness_noise_mode": "per_evaluation",
                "flow.flux_mm3_per_s": 0.1,
            },
        ),
    ):
        text = c.to_toml()
        back = Config.from_toml(text)
        assert back == c
        assert back.to_dict() == c.to_dict()
        assert back.to_toml() == text


def test_from_toml_with_overrides_and_partial_file():
    c = Config.from_toml(
        "phi = 0.2\n[noise]\namplitude = 0.01\n", seed=3, **{"domain.width_mm": 50}
    )
    assert (c.phi, c.seed, c.noise.amplitude, c.domain.width_mm) == (0.2, 3, 0.01, 50)
    assert c.noise.correlation_cells == 50  # untouched defaults stay
    with pytest.raises(ConfigError, match="not valid TOML"):
        Config.from_toml("phi = = 1")


def test_dotted_overrides():
    c = Config.build(**{"noise.amplitude": 0.02})
    assert c.noise.amplitude == 0.02
    assert c.noise_cells == 50 and c.phi == 0.3
    # nested data and dotted keys in data merge; overrides win
    c = Config.build(
        {"noise": {"amplitude": 0.03}, "domain.width_mm": 40},
        **{"noise.amplitude": 0.04, "phi": 0.4},
    )
    assert (c.noise.amplitude, c.domain.width_mm, c.phi) == (0.04, 40, 0.4)
    r = c.replace(**{"limits.max_steps": 5})
    assert r.limits.max_steps == 5 and r.noise.amplitude == 0.04 and c.limits.max_steps is None
    with pytest.raises(ConfigError, match="phi.x: 'phi' is a value, not a section"):
        Config.build({"phi": 0.2}, **{"phi.x": 1})
    with pytest.raises(ConfigError, match="phi = {'x': 1}: input should be a valid number"):
        Config.build(**{"phi.x": 1})


def test_assignments_become_typed_settings():
    got = parse_assignments(
        [
            "noise.amplitude = 0.02",
            "seed=3",
            "numerics.front_stretch=False",
            "limits.max_steps=none",
            "numerics.deposit=link",
            "name=a=b",
        ]
    )
    assert got == {
        "noise.amplitude": 0.02,
        "seed": 3,
        "numerics.front_stretch": False,
        "limits.max_steps": None,
        "numerics.deposit": "link",
        "name": "a=b",
    }
    assert type(got["seed"]) is int
    assert parse_assignments(["noise.amplitude=0.02, 0.05,", "seed=1"], lists=True) == {
        "noise.amplitude": [0.02, 0.05],
        "seed": [1],
    }
    for lists, form in ((False, "KEY=VALUE"), (True, "KEY=V1,V2")):
        with pytest.raises(ConfigError, match=f"--set 'noise.amplitude': expected {form}"):
            parse_assignments(["noise.amplitude"], lists=lists)


def test_open_walls_from_text_and_toml():
    build = lambda v, **kw: Config.build(**{"domain.open_walls": v, **kw})  # noqa: E731
    assert Config.build().domain.open_walls is None  # the geometry's own
    assert build("left+top").domain.open_walls == ("left", "top")
    assert build("Top, right").domain.open_walls == ("top", "right")
    assert build("sealed").domain.open_walls == build([]).domain.open_walls == ()
    for c in (build("left+top"), build("sealed")):
        assert Config.from_toml(c.to_toml()) == c
    with pytest.raises(ConfigError, match="domain.open_walls.*'up': input should be 'left'"):
        build("up")
    with pytest.raises(
        ConfigError,
        match="domain.open_walls = \\['bottom', 'top'\\]: bottom "
        "holds the nozzle's inlet; allowed: left, right, top",
    ):
        build("bottom+top", **{"domain.geometry": "nozzle"})
    with pytest.raises(ConfigError, match="left, right holds the line's inlet; allowed: top"):
        build("right+left", **{"domain.geometry": "line"})


def test_mobile_nodes_default_odd_and_as_written():
    c = Config.build()
    assert (c.numerics.mobile_nodes, c.numerics.segment_nodes) == (5, 7)
    with pytest.raises(ConfigError, match="numerics.mobile_nodes = 4: must be odd"):
        Config.build(**{"numerics.mobile_nodes": 4})
    # a run recorded before the key existed moved only whole mobile segments
    old = Config.build(**{"numerics.segment_nodes": 9}).to_toml().replace("mobile_nodes = 5\n", "")
    assert "mobile_nodes" not in old
    assert Config.from_written(old).numerics.mobile_nodes == 9
    assert Config.from_toml(old).numerics.mobile_nodes == 5  # a user's file: the default
    assert Config.from_written(c.to_toml()) == c


def test_a_file_without_defaults_keeps_04s_results():
    """A config file written before the key ``defaults`` existed (0.4's
    ``fingers config``: correlation_cells, no correlation_mm, no
    stretch_start_mm) is read with 0.4's defaults, by ``--config`` and by a run
    file alike; a file that names a version gets that version's."""
    v04 = Config.build(defaults="0.4")
    assert (v04.noise.correlation_cells, v04.noise.correlation_mm) == (50, None)
    assert v04.numerics.stretch_start_mm == 0.0 and v04.noise_cells == 50
    text = v04.to_toml().replace('defaults = "0.4"\n', "")
    assert "defaults" not in text and "correlation_mm" not in text
    assert Config.from_toml(text) == Config.from_written(text) == v04
    assert Config.from_toml(v04.to_toml()) == v04  # defaults = "0.4" written out
    assert Config.from_toml("phi = 0.2\n") == Config.build(defaults="0.4", phi=0.2)
    assert Config.from_toml('defaults = "0.5"\nphi = 0.2\n') == Config.build(phi=0.2)
    # --set defaults=0.4 reads as a number
    assert Config.build(**parse_assignments(["defaults=0.4"])) == v04
    # 0.4 kept both noise keys, correlation_mm (if set) winning
    both = Config.build(defaults="0.4", **{"noise.correlation_mm": 10.0})
    assert (both.noise.correlation_cells, both.noise_cells) == (50, 38)


def test_the_bead_noise_width_is_given_by_one_key():
    """correlation_cells and correlation_mm are two ways to give one width: one
    of them set, the other unset; both at once is refused (but in 0.4 files)."""
    cells = Config.build(**{"noise.correlation_cells": 30})
    assert (cells.noise.correlation_mm, cells.noise_cells) == (None, 30)
    assert Config.from_toml(cells.to_toml()) == cells
    mm = Config.build(**{"noise.correlation_mm": 8.0})
    assert (mm.noise.correlation_cells, mm.noise_cells) == (None, 30)
    with pytest.raises(ConfigError, match="noise.correlation_cells = 30 and noise.correlation_mm"):
        Config.build(**{"noise.correlation_cells": 30, "noise.correlation_mm": 8.0})
    with pytest.raises(ConfigError, match="set one of them"):
        Config.build().replace(**{"noise.correlation_cells": 30})
    with pytest.raises(ConfigError, match="defaults = '0.3'"):
        Config.build(defaults="0.3")
    # both unset is neither given: the version's default, in either version
    unset = {"noise.correlation_cells": None, "noise.correlation_mm": None}
    assert Config.build(**unset).noise_cells == 50
    assert Config.build(defaults="0.4", **unset).noise == Config.build(defaults="0.4").noise


def test_presets_sit_between_the_file_and_the_overrides():
    from frictional_fingers.config import PRESETS

    fine = Config.build(preset="fine")
    assert PRESETS["fine"] == {"numerics.node_spacing_mm": 0.2}
    # at half the spacing the default's bead-noise field (50 cells of 0.267 mm) and
    # stretched-front start stay, also when the spacing is halved again
    default = Config.build()
    assert fine.noise_cells == 100 and default.noise_cells == 50
    assert fine.numerics.stretch_start_mm == default.numerics.stretch_start_mm == 1.6
    assert Config.build(preset="fine", **{"numerics.node_spacing_mm": 0.1}).noise_cells == 200
    both = Config.build(preset=("experiment", "fine"))
    assert (both.domain.width_mm, both.numerics.node_spacing_mm) == (200.0, 0.2)
    # the experiment is the paper's injection (nozzle); its drainage is one override away
    assert both.domain.geometry == "nozzle"
    line = Config.build(preset="experiment", **{"domain.geometry": "line"})
    assert (line.domain.geometry, line.domain.height_mm) == ("line", 300.0)
    # data < preset < overrides
    c = Config.from_toml(
        "[numerics]\nnode_spacing_mm = 0.3\nstretch_start_mm = 2.0\n",
        preset="fine",
        **{"numerics.stretch_start_mm": 0.8},
    )
    assert (c.numerics.node_spacing_mm, c.numerics.stretch_start_mm) == (0.2, 0.8)
    assert Config.build(preset=()) == default == Config.build(preset=None)
    with pytest.raises(ConfigError, match="preset = 'coarse': unknown .*closed, experiment, fine"):
        Config.build(preset="coarse")


@pytest.mark.parametrize(
    ("overrides", "fragments"),
    [
        ({"phi": 1.5}, ["phi = 1.5", "> 0 and < 1"]),
        ({"phi": 0}, ["phi = 0", "> 0 and < 1"]),
        ({"phi": 1}, ["phi = 1", "> 0 and < 1"]),
        ({"seed": -1}, ["seed = -1", ">= 0"]),
        ({"domain.width_mm": 5}, ["domain.width_mm = 5", "too small", ">= 6.13333 mm"]),
        ({"domain.height_mm": 3}, ["domain.height_mm = 3", ">= 6.13333 mm"]),
        ({"domain.width_mm": -1}, ["domain.width_mm = -1", "> 0"]),
        ({"foo": 1}, ["foo", "unknown key"]),
        ({"noise.foo": 1}, ["noise.foo", "unknown key"]),
        (
            {"numerics.stretch_length": "x"},
            ["numerics.stretch_length = 'x'", "'move'", "'spacing'"],
        ),
        (
            {"numerics.thickness_noise_mode": "never"},
            ["numerics.thickness_noise_mode", "'per_node'"],
        ),
        ({"numerics.segment_nodes": 8}, ["numerics.segment_nodes = 8", "odd", "3 to 15"]),
        ({"numerics.segment_nodes": 17}, ["numerics.segment_nodes = 17", ">= 3 and <= 15"]),
        ({"numerics.sector_deg": 400}, ["numerics.sector_deg = 400", "> 0 and <= 360"]),
        ({"noise.amplitude": 1.0}, ["noise.amplitude = 1.0", ">= 0 and < 1"]),
        ({"numerics.grid_spacing_mm": -0.1}, ["numerics.grid_spacing_mm = -0.1", "> 0"]),
        ({"numerics.stretch_start_mm": -1}, ["numerics.stretch_start_mm = -1", ">= 0"]),
        (
            {"numerics.wedge_front_depth_mm": -0.1, "numerics.deposit": "wedge_front"},
            ["numerics.wedge_front_depth_mm = -0.1", ">= 0"],
        ),
        (
            {"numerics.wedge_front_depth_mm": 0.8},
            ["numerics.wedge_front_depth_mm = 0.8", "numerics.deposit = 'wedge'", "wedge_front"],
        ),
        ({"limits.max_steps": -3}, ["limits.max_steps = -3", ">= 0"]),
        ({"phi": "abc"}, ["phi = 'abc'", "valid number"]),
        ({"domain.initial_radius_mm": 0.3}, ["domain.initial_radius_mm = 0.3", "too few"]),
        # 17 nodes are enough for a segment, but a move's spline through the nodes
        # five away would wrap around more than half the disc (such runs stopped
        # after 3 steps with every segment frozen)
        (
            {"domain.initial_radius_mm": 1.1},
            ["domain.initial_radius_mm = 1.1", "must be > 1.27 mm"],
        ),
        ({"noise.correlation_mm": 0.1}, ["noise.correlation_mm = 0.1", "> 0.133333 mm"]),
        ({"noise.correlation_mm": -1}, ["noise.correlation_mm = -1", "> 0"]),
    ],
)
def test_config_error_names_key_and_range(overrides, fragments):
    with pytest.raises(ConfigError) as info:
        Config.build(**overrides)
    msg = str(info.value)
    for fragment in fragments:
        assert fragment in msg, msg


def test_config_error_lists_every_problem():
    with pytest.raises(ConfigError) as info:
        Config.build(phi=2.0, seed=-1)
    msg = str(info.value)
    assert "phi = 2.0" in msg and "seed = -1" in msg and ";" in msg
    assert isinstance(info.value, ValueError)


def test_frozen():
    c = Config.build()
    with pytest.raises(ValidationError):
        c.phi = 0.2
    with pytest.raises(ValidationError):
        c.noise.amplitude = 0.1
    assert c.phi == 0.3 and c.noise.amplitude == 0.05
    assert hash(c) == hash(Config.build())


def test_width_limit_is_exact():
    # the smallest allowed width: 2 (r0 + 4 grid cells)
    need = 2.0 * (2.0 + 4.0 * 2.0 / 3.0 * 0.4)
    Config.build(**{"domain.width_mm": need + 1e-9})
    with pytest.raises(ConfigError):
        Config.build(**{"domain.width_mm": need - 1e-9})
    assert np.isclose(need, 6.13333, atol=1e-5)


def test_noise_width_in_mm_is_whole_grid_cells_at_any_spacing():
    assert Config.build().noise_cells == 50  # correlation_cells, the paper's 50 grid points
    width = 50 * 2.0 / 3.0 * 0.4  # mm, the default field's
    for spacing, cells in ((0.4, 50), (0.2, 100), (0.1, 200)):
        c = Config.build(**{"numerics.node_spacing_mm": spacing, "noise.correlation_mm": width})
        assert c.noise_cells == cells
