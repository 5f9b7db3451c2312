"""The scripts of docs/validation.md run and measure what they say.

Some read the stepper's internal arrays, the others run files and sweep
directories, so a change there would break them without failing any other
test.
"""

import re
import sys
from pathlib import Path

import pytest

import processes

SCRIPTS = Path(__file__).resolve().parent.parent / "docs" / "scripts"
NUMBER = r"([-+]?\d+\.\d+)"


def _run(script, *args):
    proc = processes.run([sys.executable, str(SCRIPTS / script), *args], timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_leader_gap_reads_the_stepper_s_thresholds():
    out = _run("leader_gap.py", "--size", "40", "--seeds", "1", "--every", "300")
    rows = {}
    for name in ("leader", "rest", "flank"):
        m = re.search(
            rf"{name}\s+p {NUMBER}\s+A kappa \+ L {NUMBER} = {NUMBER} \+ {NUMBER}"
            rf"\s+normal column {NUMBER}",
            out,
        )
        assert m, out
        rows[name] = [float(v) for v in m.groups()]
    grid = 2.0 / 3.0 * 0.4  # the default grid spacing: the L noise's bound, mm
    for p, raw, _, thick, column in rows.values():
        # the script's A kappa + L is the stepper's threshold but for the L noise
        assert abs(p - raw) <= grid + 0.001
        # the cell where the normal leaves the compact front is a link candidate
        # (within a cell of the normal), so the nearest one is no farther
        assert thick <= column + grid


def test_move_share_follows_every_move_of_the_run_to_the_edge():
    from frictional_fingers import Config, simulate

    out = _run("move_share.py", "--size", "40")
    bands = [
        (int(lo), int(n))
        for lo, n in re.findall(r"(\d+)-\s*\d+ mm\s+\d\.\d+\s+\((\d+) moves\)", out)
    ]
    assert bands, out
    # on 40 mm the run reaches the edge before 48 mm: every step is counted once
    steps = simulate(
        Config.build(
            **{"domain.width_mm": 40.0, "domain.height_mm": 40.0, "domain.edge_stop": "front"}
        )
    )
    assert sum(n for _, n in bands) == steps.summary["steps"]
    # the farthest move read from the step's nodes reaches the wall, 20 mm out
    assert bands[-1][0] >= 20


def test_front_profile_finds_tips_thinner_than_sides():
    out = _run("front_profile.py")
    side = re.search(r"\[-0\.05, \+0\.05\) /mm:\s+\d+ nodes, L " + NUMBER, out)
    tip = re.search(r"\[\+0\.25, \+inf\) /mm:\s+\d+ nodes, L " + NUMBER, out)
    assert side and tip, out
    assert float(tip.group(1)) < float(side.group(1))  # Eq. 8: L_s = A / R + L_t


def test_cell_reach_reads_each_run_s_final_interface(tmp_path):
    from frictional_fingers import Config, Simulation
    from frictional_fingers.cli import main
    from frictional_fingers.sweep import read_results

    out = tmp_path / "noz"
    main(
        [
            "sweep",
            "--geometry",
            "nozzle",
            "--phi",
            "0.3",
            "--seeds",
            "2",
            "--width",
            "30",
            "--height",
            "30",
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ]
    )
    text = _run("cell_reach.py", str(out), "--into", "10")
    reach = [float(v) for v in re.findall(r"reach\s+" + NUMBER + " mm", text)]
    assert len(reach) == 2, text
    # the reach of a run is its final interface's farthest point from the inlet
    # wall, read again here from the same runs done afresh
    for row, got in zip(read_results(out), reach):
        sim = Simulation(Config.from_written((out / row["run"] / "config.toml").read_text()))
        sim.run()
        assert abs(got - sim.chain_xy[:, 1].max()) < 0.05  # printed to 0.1 mm


def test_deposit_figure_draws_the_four_readings(tmp_path):
    from frictional_fingers import Config, simulate
    from frictional_fingers.sweep import run_seed

    image = tmp_path / "deposit.png"
    text = _run("deposit_figure.py", "--out", str(image), "--size", "40")
    assert image.stat().st_size > 10_000
    lam = {
        (label.strip(), float(phi)): float(v)
        for label, phi, v in re.findall(r"^(.+?)\s+phi (\d\.\d): Lambda " + NUMBER, text, re.M)
    }
    assert len(lam) == 12, text
    # the third row is the defaults
    for phi in (0.1, 0.3, 0.5):
        default = simulate(
            Config.build(
                phi=phi,
                seed=run_seed(0, 0),
                **{"domain.width_mm": 40.0, "domain.height_mm": 40.0, "domain.edge_stop": "front"},
            )
        )
        assert abs(lam["wedge + front stretch", phi] - default.lambda_mm) < 0.005
    # section 1: beads given to the link even the front out and broaden the fingers
    assert lam["link", 0.3] > lam["wedge + front stretch", 0.3]


def test_handovers_cuts_the_moves_where_they_jump_away(monkeypatch):
    import importlib.util

    import numpy as np

    monkeypatch.syspath_prepend(str(SCRIPTS))  # its shared _cell module, as when run
    spec = importlib.util.spec_from_file_location("handovers", SCRIPTS / "handovers.py")
    handovers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(handovers)
    # 100 moves along x, a jump of 30 mm, 10 moves there, then back near the first site
    xy = np.array([(0.1 * t, 0.0) for t in range(100)] + [(40.0, 0.0)] * 10 + [(9.95, 0.0)] * 5)
    assert handovers.episodes(xy, window=10.0) == [(0, 100), (100, 110), (110, 115)]
    out = _run("handovers.py", "--size", "40", "--seeds", "1")
    assert re.search(r"\d+ handovers; moves per episode: median \d+", out), out


def test_closed_cell_follows_a_run_past_its_first_wall():
    out = _run(
        "closed_cell.py", "--phi", "0.5", "--seeds", "1", "--size", "40", "--shares", "0.05,0.9"
    )
    at = re.search(r"reached a wall " + NUMBER + " mm", out)
    rows = dict(re.findall(r"(air \d+%|at the end): 1 runs, Lambda\s+" + NUMBER, out))
    assert at and "air 5%" in rows and "at the end" in rows, out
    # a closed 40 mm cell never fills to 90 %: that share is left out, not made up
    assert "air 90%" not in rows
    from frictional_fingers import Config, simulate
    from frictional_fingers.sweep import run_seed

    front = simulate(
        Config.build(
            phi=0.5, seed=run_seed(0, 0), **{"domain.width_mm": 40.0, "domain.height_mm": 40.0}
        )
    )
    # the Lambda it reports at the first wall is the default run's, which stops there
    assert float(at.group(1)) == pytest.approx(front.lambda_mm, abs=0.005)
