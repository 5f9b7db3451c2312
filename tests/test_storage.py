"""Run files: layout, reopening, checkpoints, resume bit for bit, signals, damage."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import processes
from frictional_fingers import Config, RunFileError, Simulation, __version__, open_run, storage
from frictional_fingers.kernels.chain import STATE
from frictional_fingers.kernels.field import FULL
from frictional_fingers.kernels.state import SERIES
from frictional_fingers.runner import resume_directory, run_to_directory


def small(**kw):
    base = {"domain.width_mm": 36, "domain.height_mm": 36, "output.snapshot_every_air_mm2": 20.0}
    base.update(kw)
    return Config.build(phi=0.3, seed=5, **base)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    summary = run_to_directory(small(), out)
    return out, summary


def test_layout(finished):
    out, summary = finished
    with h5py.File(out / "run.h5", "r") as f:
        assert f.attrs["format"] == "frictional-fingers run"
        assert Config.from_toml(f.attrs["config"]) == small()
        versions = json.loads(f.attrs["versions"])
        assert {"numpy", "numba", "h5py", "frictional_fingers"} <= versions.keys()
        assert set(f["series"]) == set(SERIES) | {"time_s", "lambda_mm", "mobile_nodes"}
        g = f["snapshots"]
        assert set(g) == {"index", "chain", "cells"}
        assert all(g[name].compression == "gzip" for name in g)
        index = g["index"][()]
        assert index["step"][0] == 0 and index["step"][-1] == summary["steps"]
        assert index["chain_count"][-1] == summary["nodes"]
        # a snapshot holds only the cells that changed since the one before it
        assert index["cells_count"][1:].max() < 0.2 * f["reference_concentration"].size
        assert "checkpoint" in f
        assert json.loads(f.attrs["summary"])["steps"] == summary["steps"]


def test_reopen_series_and_snapshots(finished):
    out, summary = finished
    run = open_run(out)
    s = run.series
    assert s["step"][0] == 0 and s["step"][-1] == summary["steps"]
    assert np.all(np.diff(s["step"]) > 0)
    # every 10th step recorded plus the last
    assert len(s["step"]) == summary["steps"] // 10 + 1 + (summary["steps"] % 10 != 0)
    np.testing.assert_allclose(s["air_area_mm2"][-1], summary["air_area_mm2"], rtol=1e-9)
    np.testing.assert_allclose(s["lambda_mm"][-1], summary["lambda_end_mm"], rtol=1e-9)
    np.testing.assert_allclose(s["time_s"][-1], summary["time_s"], rtol=1e-9)
    assert np.array_equal(s["mobile_nodes"], s["nodes"] - s["stagnant_nodes"])
    assert s["mobile_nodes"][-1] == summary["nodes"] - summary["stagnant_nodes"]
    assert np.all(np.isfinite(s["p_min_mm"][1:]))
    # snapshots every 20 mm^2 of air, first at the start, last at the end
    areas = [info["air_area_mm2"] for info in run.snapshot_info]
    assert areas[0] == pytest.approx(s["air_area_mm2"][0])
    assert run.snapshot_info[-1]["step"] == summary["steps"]
    assert len(areas) >= (areas[-1] - areas[0]) // 20
    last = run.snapshot(-1)
    assert last.chain_xy.shape == (summary["nodes"], 2)
    assert last.concentration.shape == last.air_fraction.shape
    # the same run in memory: the snapshot's compact front is exact, the rest
    # within float32 rounding of the change, but in cells wholly covered by air
    # (no liquid, no beads), where it is the reference's
    sim = Simulation(small())
    sim.run()
    with h5py.File(out / "run.h5", "r") as f:
        reference = f["reference_concentration"][()]
    covered = sim.air_fraction.astype(np.float32) >= 1.0  # as the run file stores it
    assert covered.sum() > 1000
    compact = (sim.concentration >= FULL) & ~covered
    assert compact.sum() > 100
    # (covered cells read the reference, compact around the initial disc)
    np.testing.assert_array_equal(
        last.concentration >= FULL, compact | (covered & (reference >= FULL))
    )
    assert np.all(last.concentration[compact] == 1.0)
    np.testing.assert_allclose(
        last.concentration[~covered], sim.concentration[~covered], rtol=0, atol=1e-7
    )
    np.testing.assert_array_equal(last.concentration[covered], reference[covered])
    # so the beads it holds are the run's
    cell = sim.grid_mm**2
    held = lambda f, a: float(np.sum(f * (1.0 - a)) * cell)  # noqa: E731
    assert held(last.concentration, last.air_fraction) == pytest.approx(
        held(sim.concentration, sim.air_fraction), rel=1e-6
    )


@pytest.mark.parametrize("stops", [[1], [700, 2300], [1500, 1501, 4000]])
def test_resume_from_checkpoints_is_bit_identical(tmp_path, stops):
    """Stop at several points, write a checkpoint, reopen it, resume: the final
    chain, field and series equal the uninterrupted run exactly."""
    config = small(**{"output.snapshot_every_air_mm2": None})
    whole = Simulation(config)
    whole.run()
    state = Simulation(config).state()
    for stop in stops:
        sim = Simulation.from_state(config, state)
        sim.step(stop - sim.steps)
        state = sim.state()
    resumed = Simulation.from_state(config, state)
    resumed.run()
    assert resumed.steps == whole.steps
    assert np.array_equal(resumed.chain_xy, whole.chain_xy)
    assert np.array_equal(resumed.concentration, whole.concentration)
    assert np.array_equal(resumed.air_fraction, whole.air_fraction)
    assert np.array_equal(resumed.series_array(), whole.series_array(), equal_nan=True)
    assert np.array_equal(resumed.kernel_state.rng, whole.kernel_state.rng)


def test_a_run_recorded_before_mobile_nodes_keeps_the_whole_segment(tmp_path):
    """Version 0.1 moved only wholly mobile segments and wrote no
    numerics.mobile_nodes: its run files and sweep directories read back with
    the whole segment (7), not the new default (5), so a sweep started then
    is not taken as finished by the new defaults."""
    from frictional_fingers.sweep import _existing

    old = small(**{"numerics.mobile_nodes": 7, "limits.max_steps": 200})
    run_to_directory(old, tmp_path)
    with h5py.File(tmp_path / "run.h5", "r+") as f:
        f.attrs["config"] = f.attrs["config"].replace("mobile_nodes = 7\n", "")
    toml = (tmp_path / "config.toml").read_text()
    (tmp_path / "config.toml").write_text(toml.replace("mobile_nodes = 7\n", ""))
    assert "mobile_nodes" not in (tmp_path / "config.toml").read_text()
    assert open_run(tmp_path).config == old
    assert _existing(tmp_path, old)[0] == "finished"
    assert _existing(tmp_path, old.replace(**{"numerics.mobile_nodes": 5}))[0] == "new"


SCRIPT = """
import sys
from pathlib import Path
from frictional_fingers import Config
from frictional_fingers.runner import Interrupted, run_to_directory
cfg = Config.build(phi=0.1, seed=3, **{"domain.width_mm": 300, "domain.height_mm": 300,
                                      "domain.edge_stop": "front",
                                      "output.checkpoint_every_s": 0.2})
try:
    run_to_directory(cfg, Path(sys.argv[1]))
except Interrupted as stop:
    print("interrupted", stop.signum)
    sys.exit(128 + stop.signum)
"""


@pytest.fixture
def start():
    """``start(out)``: SCRIPT's 300 mm run into ``out`` in a subprocess, once it
    has checkpointed past the start; a run still going when the test ends
    (a failed one) is killed with whatever it started."""
    procs = []

    def start(out):
        proc = processes.start(
            [sys.executable, "-c", SCRIPT, str(out)], stdout=subprocess.PIPE, text=True
        )
        procs.append(proc)
        deadline = time.time() + 600  # a cold numba cache compiles for minutes
        while time.time() < deadline and proc.poll() is None:
            try:
                if open_run(out).series["step"][-1] > 2000:
                    return proc
            except (RunFileError, OSError, KeyError, IndexError):
                pass
            time.sleep(0.2)
        raise AssertionError("the run did not start")

    yield start
    for proc in procs:
        processes.stop(proc)


def test_sigint_leaves_resumable_file_equal_to_uninterrupted(tmp_path, start):
    out = tmp_path / "r"
    proc = start(out)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted 2" in stdout
    run = open_run(out)
    assert not run.finished
    at_stop = int(run.series["step"][-1])
    summary = resume_directory(out)
    assert summary["steps"] > at_stop
    whole = tmp_path / "w"
    cfg = Config.from_toml(open_run(out).attrs["config"])
    ref = run_to_directory(cfg, whole)
    a, b = open_run(out), open_run(whole)
    assert ref["steps"] == summary["steps"]
    assert np.array_equal(a.snapshot(-1).chain_xy, b.snapshot(-1).chain_xy)
    assert np.array_equal(a.snapshot(-1).concentration, b.snapshot(-1).concentration)
    assert len(a.snapshot_info) == len(b.snapshot_info)
    for key in a.series:
        assert np.array_equal(a.series[key], b.series[key], equal_nan=True), key


def test_sigterm_checkpoints_and_resumes(tmp_path, capsys, start):
    from frictional_fingers.cli import main

    out = tmp_path / "r"
    proc = start(out)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "interrupted 15" in stdout
    assert not open_run(out).finished
    main(["resume", str(out), "-q"])
    assert open_run(out).finished


def test_sigkill_loses_only_work_since_checkpoint(tmp_path, start):
    out = tmp_path / "r"
    proc = start(out)
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    run = open_run(out)  # still opens
    state, _ = run.checkpoint()
    step = int(state["counters"][0])  # the checkpoint's step; series rows come every 10 steps
    assert step > 2000 and 0 <= step - run.series["step"][-1] < 10
    resume_directory(out)
    assert open_run(out).finished


def test_corrupted_and_truncated_files_give_clear_errors(finished, tmp_path):
    out, _ = finished
    data = (out / "run.h5").read_bytes()
    bad = tmp_path / "trunc"
    bad.mkdir()
    (bad / "run.h5").write_bytes(data[: len(data) // 3])
    with pytest.raises(RunFileError, match="run file"):
        open_run(bad)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "run.h5").write_bytes(b"not an hdf5 file" * 100)
    with pytest.raises(RunFileError):
        open_run(junk)
    with pytest.raises(RunFileError, match="no such run file"):
        open_run(tmp_path / "missing")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something else"
    with pytest.raises(RunFileError, match="not a frictional-fingers run file"):
        open_run(other)


def test_cli_errors_for_damaged_run(finished, tmp_path, capsys):
    from frictional_fingers.cli import main

    out, _ = finished
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run.h5").write_bytes((out / "run.h5").read_bytes()[:4000])
    for cmd in (["resume", str(bad)], ["plot", str(bad)], ["movie", str(bad)]):
        with pytest.raises(SystemExit) as stop:
            main(cmd)
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_plot_and_movie_files(finished, tmp_path, capsys):
    from frictional_fingers.cli import main

    out, _ = finished
    n = len(open_run(out).snapshot_info)
    main(["plot", str(out), "--out", str(tmp_path), "--count", "3"])
    for name in ("snapshots", "pressure", "lambda"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5000
    main(["movie", str(out), "--out", str(tmp_path / "g.mp4")])
    main(["movie", str(out), "--gif", "--out", str(tmp_path / "g.gif")])
    assert f"({n} frames)" in capsys.readouterr().out
    import imageio.v2 as imageio

    assert len(imageio.mimread(tmp_path / "g.gif")) == n
    reader = imageio.get_reader(tmp_path / "g.mp4")
    assert reader.count_frames() == n
    reader.close()


def test_resume_of_finished_run_is_refused(finished, capsys):
    from frictional_fingers.cli import main

    out, _ = finished
    with pytest.raises(SystemExit) as stop:
        main(["resume", str(out)])
    assert stop.value.code == 2 and "finished" in capsys.readouterr().err


def test_resume_of_a_run_from_another_version_says_so(tmp_path, capsys):
    from frictional_fingers.cli import main
    from frictional_fingers.storage import RunWriter

    for name, version in (("same", __version__), ("older", "0.0.1")):
        sim = Simulation(small())
        (tmp_path / name).mkdir()
        writer = RunWriter(tmp_path / name / "run.h5")
        writer.create(sim, False, {})
        sim.step(200)
        writer.write(sim, [], {})
        with h5py.File(tmp_path / name / "run.h5", "a") as f:
            f.attrs["package_version"] = version
        main(["resume", str(tmp_path / name), "--quiet"])
        note = "was written by version 0.0.1, this is " + __version__
        assert (note in capsys.readouterr().err) == (version != __version__)


def test_run_file_does_not_grow_with_checkpoints(tmp_path):
    """Rewriting the checkpoint reuses its space (no growth per checkpoint)."""
    from frictional_fingers.storage import RunWriter

    config = small(**{"output.snapshot_every_air_mm2": None})
    sim = Simulation(config)
    writer = RunWriter(tmp_path / "run.h5")
    writer.create(sim, False, {})
    sizes = []
    for _ in range(4):
        sim.step(200)
        writer.write(sim, [], {})
        sizes.append(os.path.getsize(tmp_path / "run.h5"))
    assert sizes[-1] - sizes[1] < 200_000  # only the series rows grow


def test_a_0_4_1_run_file_resumes_and_keeps_a_previous_checkpoint_from_its_second_write(
    tmp_path,
):
    """A run file as 0.4.1 wrote it (format 2, one checkpoint recording no
    table rows) resumes as before, to the undisturbed run's summary; resumed,
    its first write rewrites that checkpoint in place (nothing to go back to:
    its rows are not known), the second keeps the first as the previous one."""
    from frictional_fingers.storage import TABLE_ROWS, RunWriter

    config = small()
    old = tmp_path / "old"
    old.mkdir()
    (old / "config.toml").write_text(config.to_toml())
    sim = Simulation(config)
    writer = RunWriter(old / "run.h5")
    writer.create(sim, True, {})
    sim.step(1500)
    writer.write(sim, [writer.snapshot(sim)], {})
    with h5py.File(old / "run.h5", "a") as f:
        del f["checkpoint_previous"]
        for key in TABLE_ROWS:
            del f["checkpoint"].attrs[key]
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("config.toml", "run.h5"):
        (copy / name).write_bytes((old / name).read_bytes())

    data = open_run(old)
    sim, _ = data.resume()
    assert sim.steps == 1500
    writer = RunWriter(old / "run.h5")
    steps = []
    for _ in range(2):
        sim.step(500)
        writer.write(sim, [], {})
        steps.append(sim.steps)
        with h5py.File(old / "run.h5", "r") as f:
            assert f["checkpoint"].attrs["step"] == sim.steps
            assert f["checkpoint"].attrs["series_rows"] == f["series/step"].shape[0]
            kept = f["checkpoint_previous"].attrs["step"] if "checkpoint_previous" in f else None
        assert kept == (None if len(steps) == 1 else steps[0])

    timing = ("wall_s", "steps_per_s")
    resumed = resume_directory(copy)
    whole = run_to_directory(config, tmp_path / "whole")
    assert {k: v for k, v in resumed.items() if k not in timing} == {
        k: v for k, v in whole.items() if k not in timing
    }


def test_snapshot_field_round_trip(tmp_path):
    """A snapshot's concentration is stored as a float32 change from the
    reference field: it reads back to within float32 rounding (1e-6), but in
    cells wholly covered by air, which hold no beads: there it is the
    reference's (the beads it holds are the run's to rounding)."""
    from frictional_fingers.storage import RunWriter

    config = small()
    sim = Simulation(config)
    writer = RunWriter(tmp_path / "run.h5")
    writer.create(sim, False, {})
    sim.step(3000)
    writer.write(sim, [writer.snapshot(sim)], {})
    snap = open_run(tmp_path).snapshot(0)
    covered = sim.air_fraction.astype(np.float32) >= 1.0  # as the run file stores it
    assert covered.sum() > 100
    np.testing.assert_allclose(
        snap.concentration[~covered], sim.concentration[~covered], rtol=0, atol=1e-6
    )
    np.testing.assert_array_equal(snap.concentration[covered], writer.reference[covered])
    held = (snap.concentration * (1.0 - snap.air_fraction)).sum() * sim.grid_mm**2
    assert held == pytest.approx(sim.mass_mm2, rel=1e-6)
    np.testing.assert_allclose(snap.air_fraction, sim.air_fraction, rtol=0, atol=1e-6)
    assert np.array_equal(snap.chain_xy, sim.chain_xy)


def test_fig9_rows_with_fewer_snapshots_than_columns(finished):
    # a run with few snapshots leaves its extra panels blank, not as empty axes
    from frictional_fingers.plotting import figure_fig9

    out, _ = finished
    run = open_run(out)
    n = len(run.snapshot_info)
    fig = figure_fig9([run], columns=n + 2)
    shown = [ax.axison for ax in fig.axes]
    assert shown == [True] * n + [False, False]


def test_snapshots_of_a_format_1_file_read_as_they_were_stored(tmp_path):
    """Run files of 0.4 (format 1) hold each snapshot whole in a window around
    the pattern; they read as that window says, built here by hand from the
    file (f = reference + change, 1 where compact; no air outside the window)."""
    import gzip
    import shutil

    stored = Path(__file__).resolve().parent / "golden" / "run-0.4.0"
    directory = tmp_path / "run"
    directory.mkdir()
    shutil.copyfile(stored / "config.toml", directory / "config.toml")
    (directory / "run.h5").write_bytes(gzip.decompress((stored / "run.h5.gz").read_bytes()))
    run = open_run(directory)
    assert run.attrs["format_version"] == 1 and len(run.snapshot_info) >= 1
    with h5py.File(directory / "run.h5", "r") as f:
        reference = f["reference_concentration"][()]
        for k, name in enumerate(sorted(f["snapshots"])):
            g = f["snapshots"][name]
            j0, j1, i0, i1 = g["window"][()]
            conc = reference.copy()
            conc[j0:j1, i0:i1] += g["concentration_change"][()]
            conc[j0:j1, i0:i1][g["compact"][()].astype(bool)] = 1.0
            air = np.zeros(conc.shape, np.float32)
            air[j0:j1, i0:i1] = g["air_fraction"][()]
            snap = run.snapshot(k)
            np.testing.assert_array_equal(snap.concentration, conc)
            np.testing.assert_array_equal(snap.air_fraction, air)
            np.testing.assert_array_equal(snap.chain_xy, g["chain_xy"][()])


def test_a_snapshot_stores_only_what_changed_since_the_one_before(finished):
    """Each snapshot holds the cells whose stored fields changed since the
    snapshot before it; read in any order, every snapshot is the whole field."""
    out, _ = finished
    run = open_run(out)
    n = len(run.snapshot_info)
    forward = [run.snapshot(k) for k in range(n)]
    backward = [open_run(out).snapshot(k) for k in reversed(range(n))][::-1]
    for a, b in zip(forward, backward):
        np.testing.assert_array_equal(a.concentration, b.concentration)
        np.testing.assert_array_equal(a.air_fraction, b.air_fraction)
    with h5py.File(out / "run.h5", "r") as f:
        counts = f["snapshots"]["index"]["cells_count"]
        cells = f["reference_concentration"].size
        assert len(counts) == n and counts.sum() == f["snapshots"]["cells"].shape[0]
    assert max(counts[1:]) < 0.2 * cells


@pytest.mark.parametrize("deposit", ["wedge", "link"])
def test_snapshots_compare_only_touched_cells_and_miss_none(tmp_path, monkeypatch, deposit):
    """A snapshot compares only the cells of runs a kernel touched since the
    last one (``State.touched``); the tables are those of comparing every
    cell of the window each time (every run marked before each snapshot)."""
    config = small(**{"numerics.deposit": deposit, "output.snapshot_every_air_mm2": 4.0})
    run_to_directory(config, tmp_path / "touched")
    delta = storage._delta

    def every_cell(sim, *args):
        sim.kernel_state.touched[:] = 1
        return delta(sim, *args)

    monkeypatch.setattr(storage, "_delta", every_cell)
    run_to_directory(config, tmp_path / "every")
    with (
        h5py.File(tmp_path / "touched" / "run.h5") as a,
        h5py.File(tmp_path / "every" / "run.h5") as b,
    ):
        assert a["snapshots/index"].shape[0] > 20
        for name in ("index", "cells", "chain"):
            np.testing.assert_array_equal(a["snapshots"][name][()], b["snapshots"][name][()])


@pytest.mark.parametrize("geometry", ["radial", "line"])
def test_the_chain_read_in_one_walk_is_the_chain(geometry):
    """``Simulation.chain_nodes`` (what a snapshot stores) against the chain
    ordered by ids, for a closed and an open chain."""
    sim = Simulation(small(**{"domain.geometry": geometry, "limits.max_steps": 3000}))
    sim.run()
    xy, state = sim.chain_nodes()
    ids = sim.node_ids  # ordered by chain.chain_order, a walk to the head
    np.testing.assert_array_equal(xy, sim.kernel_state.node_float[ids][:, :2])
    np.testing.assert_array_equal(state, sim.kernel_state.node_int[ids, STATE])
