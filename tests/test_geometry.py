"""Side nozzle and line drainage: open chains whose ends slide along walls."""

import numpy as np
import pytest

from frictional_fingers import Config, Simulation
from frictional_fingers.analysis import polygon_area
from frictional_fingers.geometry import air_polygon, initial_interface
from frictional_fingers.kernels.walls import BOTTOM, LEFT, RIGHT, TOP


def make(geometry, phi, width=40.0, height=60.0, seed=0, **kw):
    return Simulation(
        Config.build(
            phi=phi,
            seed=seed,
            **{
                "domain.geometry": geometry,
                "domain.width_mm": width,
                "domain.height_mm": height,
                **kw,
            },
        )
    )


def test_the_config_knows_each_geometry_s_inlet_walls():
    """geometry.INLET_WALLS (which walls open_walls may not open) holds the walls
    each geometry's chain starts its ends on, and no wall whose reaching ends
    a run by default."""
    from frictional_fingers.geometry import GEOMETRIES, INLET_WALLS, OPEN_WALLS
    from frictional_fingers.kernels.walls import WALL_NAMES

    names = dict(enumerate(WALL_NAMES))
    for geometry in GEOMETRIES:
        start = initial_interface(geometry, 40, 60, 2.0, 0.4)
        ends = {names[w] for w in (start.head_wall, start.tail_wall) if w >= 0}
        assert ends <= set(INLET_WALLS[geometry]), geometry
        assert not set(INLET_WALLS[geometry]) & set(OPEN_WALLS[geometry]), geometry


def test_initial_interfaces():
    noz = initial_interface("nozzle", 40, 60, 3.0, 0.4)
    assert not noz.closed and noz.head_wall == noz.tail_wall == BOTTOM
    assert noz.xy[0, 1] == 0.0 and noz.xy[-1, 1] == 0.0
    # the paper's cell: sealed except its far short side
    assert Config.build(**{"domain.geometry": "nozzle"}).domain.stop_walls == ("top",)
    np.testing.assert_allclose(np.hypot(noz.xy[:, 0] - 20, noz.xy[:, 1]), 3.0, rtol=1e-12)
    # air on the left: the half-disc has positive area
    m = len(noz.xy) - 1  # segments of the inscribed half polygon
    assert polygon_area(air_polygon("nozzle", noz.xy, 40, 60)) == pytest.approx(
        0.5 * 9.0 * m * np.sin(np.pi / m), rel=1e-12
    )
    line = initial_interface("line", 40, 60, 2.0, 0.4)
    assert (line.head_wall, line.tail_wall) == (RIGHT, LEFT)
    assert Config.build(**{"domain.geometry": "line"}).domain.stop_walls == ("top",)
    assert polygon_area(air_polygon("line", line.xy, 40, 60)) == pytest.approx(80.0, rel=1e-12)


@pytest.mark.parametrize(
    ("geometry", "phi"), [("nozzle", 0.2), ("nozzle", 0.43), ("line", 0.2), ("line", 0.43)]
)
def test_open_chain_run_invariants(geometry, phi):
    """Over a whole run: ends on their walls (1e-9 mm), no node outside the
    domain, exact mass, no crossing, incremental area equal to the polygon."""
    sim = make(geometry, phi)
    walls = {"nozzle": (BOTTOM, BOTTOM), "line": (RIGHT, LEFT)}[geometry]
    w, h = 40.0, 60.0
    dist = {
        LEFT: lambda p: p[0],
        RIGHT: lambda p: w - p[0],
        BOTTOM: lambda p: p[1],
        TOP: lambda p: h - p[1],
    }
    checks = 0
    while sim.proceed:
        sim.step(400)
        xy = sim.chain_xy
        assert abs(dist[walls[0]](xy[0])) < 1e-9 and abs(dist[walls[1]](xy[-1])) < 1e-9
        assert xy[:, 0].min() >= 0 and xy[:, 1].min() >= 0
        assert xy[:, 0].max() <= w and xy[:, 1].max() <= h
        checks += 1
    s = sim.summary()
    # nozzle and line: the compact front reaching the open far side (top) ends the run;
    # in a 60 mm cell it breaks through long before every segment stagnates
    assert checks > 3 and s["stop_reason"] == "edge"
    assert s["mass_relative_drift"] < 1e-9
    assert s["self_crossings"] == 0
    assert sim.air_area_mm2 == pytest.approx(s["air_area_mm2"], rel=1e-9)
    assert sim.perimeter_mm == pytest.approx(s["perimeter_mm"], rel=1e-9)


def test_nozzle_ends_slide_along_the_inlet_wall():
    sim = make("nozzle", 0.3)
    start = sim.chain_xy[[0, -1], 0].copy()
    sim.step(3000)
    now = sim.chain_xy[[0, -1], 0]
    assert now[0] > start[0] + 1.0 and now[1] < start[1] - 1.0  # both ends moved outward


@pytest.mark.parametrize(("phi", "least", "measured"), [(0.2, 0.9, 1.05), (0.43, 0.75, 1.90)])
def test_a_noise_free_half_disc_stays_a_half_disc(phi, least, measured):
    """With the wall a mirror, a noise-free half-disc at the nozzle grows like
    half of a noise-free disc, which stays round (radius spread 0.1 mm at
    300 mm^2 of air, docs/validation.md section 9): no move is refused, and
    the height over the half-width at 150 mm^2 stays above ``least``
    (``measured`` now). At phi = 0.2 both ends stay mobile; at 0.43 the
    front is close to L_max by then (L = 0.32 R, about 3.2 mm against 3.85)
    and an end, whose sector the wall halves, may stagnate: the half-disc
    grows taller than wide (docs/validation.md, "Walls"). Two wall effects
    flattened it before:
    the new end node put on the chord between the placed nodes next to the
    wall, not on the target spline (0.85 at phi = 0.2), and the stretched
    front of a move at the wall passed to the inner side only, thinning the
    front along the wall (0.27 at phi = 0.43)."""
    sim = make(
        "nozzle",
        phi,
        width=100.0,
        height=100.0,
        **{"noise.amplitude": 0.0, "numerics.thickness_noise": 0.0},
    )
    sim.step(10**6, until_air_mm2=150.0)
    xy = sim.chain_xy
    assert sim.summary()["rejected_moves"] == 0
    if phi == 0.2:
        assert sim.node_state[0] == sim.node_state[-1] == 1
    half_width = (xy[:, 0].max() - xy[:, 0].min()) / 2
    assert xy[:, 1].max() / half_width > least, (xy[:, 1].max() / half_width, measured)


@pytest.mark.parametrize("geometry", ["nozzle", "line"])
def test_pinned_end_nodes_stay_put(geometry):
    """With ``domain.end_nodes = "pinned"`` the ends never move, the rest of
    the chain does, and a nozzle's air grows into the cell instead of along
    the inlet wall."""
    sim = make(geometry, 0.3, **{"domain.end_nodes": "pinned"})
    start = sim.chain_xy[[0, -1]].copy()
    sim.run()
    np.testing.assert_array_equal(sim.chain_xy[[0, -1]], start)
    s = sim.summary()
    # pinned ends or not, the front reaches the open far side first (as unpinned)
    assert s["stop_reason"] == "edge" and s["steps"] > 1000
    assert s["mass_relative_drift"] < 1e-9 and s["self_crossings"] == 0
    if geometry == "nozzle":  # the air's extent along the wall stays that of the nozzle
        on_wall = sim.chain_xy[sim.chain_xy[:, 1] < 1.0, 0]
        assert on_wall.max() - on_wall.min() < 2 * 2.0 + 2.0


def test_line_stops_at_the_far_side():
    sim = make("line", 0.3, width=30, height=30)
    sim.run()
    assert sim.stop_reason == "edge"
    xy = sim.chain_xy
    # the front ahead of the air (at most L_max thick) reached y = H
    assert 30.0 - xy[:, 1].max() < sim.config.max_thickness


def test_nozzle_grows_past_the_sealed_side_walls_to_the_open_far_side():
    """The paper's injection cell is sealed but for the short side opposite
    the nozzle: a front that reaches a side wall piles up against it and the
    run goes on until a front reaches the far side."""
    sim = make("nozzle", 0.3, width=20, height=60)
    sim.run()
    s = sim.summary()
    assert s["stop_reason"] == "edge" and s["edge_step"] == s["steps"]
    assert 60.0 - sim.chain_xy[:, 1].max() < sim.config.max_thickness
    # compact front in the outermost cell columns: the fronts met the side walls
    f, air = sim.concentration, sim.air_mask
    for column in (0, -1):
        assert ((f[:, column] >= 1.0) & ~air[:, column]).sum() * sim.grid_mm > 5.0
    assert s["mass_relative_drift"] < 1e-9 and s["self_crossings"] == 0


def test_open_walls_choose_where_a_run_breaks_through():
    """domain.open_walls: a front that reaches an open wall ends the run, one
    that reaches a sealed wall piles up against it."""
    tall = {"domain.width_mm": 16, "domain.height_mm": 60, "domain.edge_stop": "front"}
    default = make("radial", 0.3, **tall)
    default.run()  # every wall open: the disc ends at the first side wall it meets
    assert default.open_walls == ("left", "right", "bottom", "top")
    assert default.chain_xy[:, 1].max() < 60 - default.config.max_thickness
    top = make("radial", 0.3, **tall, **{"domain.open_walls": "top"})
    top.run()
    s = top.summary()
    assert top.open_walls == ("top",) and s["stop_reason"] == "edge"
    assert 60.0 - top.chain_xy[:, 1].max() < top.config.max_thickness
    assert s["steps"] > 3 * default.steps and s["mass_relative_drift"] < 1e-9
    # the nozzle's side walls opened again: the run ends at the first of them
    noz = make("nozzle", 0.3, width=20, **{"domain.open_walls": "left+right+top"})
    noz.run()
    xy = noz.chain_xy
    assert noz.stop_reason == "edge" and xy[:, 1].max() < 60 - noz.config.max_thickness
    assert min(xy[:, 0].min(), 20 - xy[:, 0].max()) < noz.config.max_thickness
    # sealed all round: the run goes on until no segment can move
    sealed = make("radial", 0.3, width=20, height=20, **{"domain.open_walls": "sealed"})
    sealed.run()
    s = sealed.summary()
    assert sealed.open_walls == () and s["stop_reason"] == "all_stagnant"
    assert s["edge_step"] == 0 and s["lambda_mm"] == pytest.approx(s["lambda_end_mm"])
    assert s["air_area_mm2"] > 0.5 * 400 and s["mass_relative_drift"] < 1e-9


def test_curvature_at_an_end_uses_the_mirror():
    """A straight line meeting the walls at right angles has zero curvature at
    its ends, and normals that point along the wall."""
    sim = make("line", 0.3, **{"noise.amplitude": 0.0})
    from frictional_fingers.kernels.chain import KAPPA, NX, NY

    ids = sim.node_ids
    nf = sim.kernel_state.node_float
    assert abs(nf[ids[0], KAPPA]) < 1e-9 and abs(nf[ids[-1], KAPPA]) < 1e-9
    np.testing.assert_allclose(nf[ids[[0, -1]]][:, [NX, NY]], [[0, 1], [0, 1]], atol=1e-9)


def test_open_chain_resume_is_bit_identical():
    config = Config.build(
        phi=0.3,
        seed=4,
        **{"domain.geometry": "nozzle", "domain.width_mm": 40, "domain.height_mm": 60},
    )
    whole = Simulation(config)
    whole.run()
    part = Simulation(config)
    part.step(1234)
    resumed = Simulation.from_state(config, part.state())
    resumed.run()
    assert np.array_equal(whole.chain_xy, resumed.chain_xy)
    assert np.array_equal(whole.concentration, resumed.concentration)


def test_experiment_preset_and_geometry_options(tmp_path, capsys):
    import json

    from frictional_fingers.cli import main

    main(
        [
            "run",
            "--preset",
            "experiment",
            "--geometry",
            "nozzle",
            "--max-steps",
            "200",
            "--out",
            str(tmp_path / "r"),
            "-q",
        ]
    )
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert (s["width_mm"], s["height_mm"], s["geometry"], s["steps"]) == (200, 300, "nozzle", 200)
    with pytest.raises(SystemExit) as stop:
        main(["run", "--geometry", "spiral", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2


def test_too_small_domains_are_refused():
    from frictional_fingers import ConfigError

    with pytest.raises(ConfigError, match="height_mm"):
        Config.build(**{"domain.geometry": "line", "domain.height_mm": 2.0})
    with pytest.raises(ConfigError, match="initial_radius_mm"):
        Config.build(**{"domain.geometry": "nozzle", "domain.initial_radius_mm": 0.5})


@pytest.mark.parametrize("seed", [0, 1])
def test_line_lambda_within_25_percent_of_theory(seed):
    # issue 5's band; with beads deposited to each node's link instead of
    # its wedge, Lambda was 1.4-1.7x theory here
    sim = make("line", 0.3, width=60, height=90, seed=seed)
    sim.run()
    s = sim.summary()
    assert s["stop_reason"] == "edge"
    assert abs(s["lambda_mm"] / s["lambda_theory_mm"] - 1) < 0.25


def test_initial_beads_are_shared_by_length_of_chain():
    # the end nodes of an open chain carry half a segment, so half a share
    from frictional_fingers.state import initial_masses

    xy = np.column_stack([np.linspace(0.0, 4.0, 11), np.zeros(11)])
    m = initial_masses(2.0, xy, closed=False)
    assert m.sum() == pytest.approx(2.0, rel=1e-15)
    np.testing.assert_allclose(m[1:-1], 0.2, rtol=1e-14)
    np.testing.assert_allclose(m[[0, -1]], 0.1, rtol=1e-14)
    np.testing.assert_array_equal(initial_masses(2.0, xy, closed=True), np.full(11, 2.0 / 11))
