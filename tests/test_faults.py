"""Faults a long run meets (issue 22): a second process on the same run
directory, a full disk during a checkpoint, a run file damaged in its last
checkpoint (and in the one before it). Each goes through the real ``fingers``
command in a subprocess and must end in one line on stderr and exit code 2,
leaving what can be resumed resumable. About 60 s: small 40-60 mm runs.
"""

import json
import math
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import processes
from frictional_fingers import Config, Simulation, runner
from frictional_fingers.observers import Checkpoints
from frictional_fingers.storage import RunWriter

FINGERS = [sys.executable, "-c", "from frictional_fingers.cli import main; main()"]
SMALL = ["--phi", "0.3", "--width", "60", "--height", "60", "--quiet"]
# a checkpoint at every wall-clock check, so that a run writes many
OFTEN = ["--set", "output.checkpoint_every_s=0.05"]


# waiting for a subprocess's run file: its first one waits for numba to compile the
# kernels, which takes minutes with a cold cache (a fresh clone) on a loaded machine
START_S = 600


def fingers(*args, preexec_fn=None, timeout=120):
    return processes.run([*FINGERS, *map(str, args)], timeout=timeout, preexec_fn=preexec_fn)


def one_line_error(proc):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("fingers: error: "), proc.stderr[-2000:]
    return lines[0]


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# -- (a) two processes on one run directory ---------------------------------


def test_a_second_process_on_a_running_directory_is_refused(tmp_path):
    """While ``fingers run`` runs into DIR (DIR/.lock holds its PID), a second
    ``fingers run --force`` and a ``fingers resume`` into DIR refuse in one
    line with exit 2 and leave the first run alone; stopped by SIGTERM, the
    first run checkpoints and removes its lock. (A 200 mm cell, tens of
    seconds of run, so that it is still running when the second comes.)"""
    out = tmp_path / "r"
    first = processes.start(
        [*FINGERS, "run", "--width", "200", "--height", "200", "--quiet", "--out", out, *OFTEN],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + START_S
        while not (out / "run.h5").exists() and first.poll() is None:
            assert time.time() < deadline
            time.sleep(0.02)
        assert first.poll() is None, "the first run ended before the test could race it"
        assert (out / ".lock").read_text().strip() == str(first.pid)
        for args in (["run", *SMALL, "--force", "--out", out], ["resume", out, "--quiet"]):
            line = one_line_error(fingers(*args))
            assert "in use by another process" in line and str(first.pid) in line, line
        assert first.poll() is None, "the first run ended before the test could race it"
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=120)
    finally:
        processes.stop(first)  # a run still going (the test failed) is killed
    assert first.returncode == 128 + signal.SIGTERM, err
    assert (out / "run.h5").exists() and not (out / ".lock").exists()
    assert not (out / "summary.json").exists()


def test_a_lock_held_by_a_live_process_refuses_and_a_stale_one_is_taken_over(tmp_path):
    """A lock holding a live PID (this test's) refuses ``fingers run`` and
    changes nothing in the directory; one whose process has ended is taken
    over, and the run finishes and removes it."""
    out = tmp_path / "r"
    out.mkdir()
    (out / ".lock").write_text(f"{os.getpid()}\n")
    line = one_line_error(
        fingers("run", "--width", "40", "--height", "40", "--quiet", "--out", out)
    )
    assert f"PID {os.getpid()}" in line, line
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
    (out / ".lock").write_text(f"{_dead_pid()}\n")
    proc = fingers("run", "--width", "40", "--height", "40", "--quiet", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "summary.json").exists() and not (out / ".lock").exists()


# -- (b) the disk full during a checkpoint ----------------------------------


def _file_size_limit(limit):
    def apply():
        # ignored, SIGXFSZ would kill the process; so a write past the limit fails (EFBIG)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_during_a_checkpoint_stops_in_one_line_and_the_run_resumes(tmp_path):
    """``RLIMIT_FSIZE`` of 6.6 MB: the 60 mm run's first run file (3.2 MB, one
    checkpoint) and its first checkpoints' copies (6.1 MB, the last two
    checkpoints) fit, a later one's (the running file grows with its
    snapshots to 7.1 MB by the end) does not. The run stops in one line
    (exit 2) naming the file that could not be written and that the run file
    is as it was; no partial ``run.h5.tmp`` and no lock are left, and
    ``fingers resume`` without the limit finishes the run from the last
    checkpoint that was written."""
    out = tmp_path / "r"
    proc = fingers("run", *SMALL, "--out", out, *OFTEN, preexec_fn=_file_size_limit(6_600_000))
    line = one_line_error(proc)
    assert "File too large" in line and "run.h5.tmp could not be written" in line, line
    assert "is as it was" in line, line
    assert not (out / "run.h5.tmp").exists() and not (out / ".lock").exists()
    assert not (out / "summary.json").exists()
    with h5py.File(out / "run.h5", "r") as f:
        assert "checkpoint" in f and "summary" not in f.attrs
        step = int(f["checkpoint"].attrs["step"])
    assert step > 0
    proc = fingers("resume", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (out / "summary.json").exists()


# -- (c) a run file damaged in its last checkpoint --------------------------


@pytest.fixture(scope="module")
def unfinished(tmp_path_factory):
    """An unfinished run file: a 60 mm run stopped by SIGTERM after its first
    checkpoint (exit 128 + 15)."""
    out = tmp_path_factory.mktemp("faults") / "cut"
    p = processes.start(
        [*FINGERS, "run", *SMALL, "--out", out, *OFTEN],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + START_S
        while not (out / "run.h5").exists():
            assert p.poll() is None and time.time() < deadline, "the run did not start"
            time.sleep(0.02)
        time.sleep(0.3)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        processes.stop(p)
    assert p.returncode == 128 + signal.SIGTERM, err
    return out


def _damaged_copy(source, tmp_path, *arrays, name="damaged"):
    """A copy of the run directory ``source`` with the stored bytes of each of
    ``arrays`` (``group/array``; a bare name is the last checkpoint's) overwritten
    with random bytes (HDF5 keeps no checksum of raw data, so the file still
    opens)."""
    out = tmp_path / name
    shutil.copytree(source, out)
    for k, array in enumerate(arrays):
        path = array if "/" in array else f"checkpoint/{array}"
        with h5py.File(out / "run.h5", "r") as f:
            d = f[path]
            offset, size = d.id.get_offset(), d.id.get_storage_size()
        assert offset is not None  # the running checkpoints are stored contiguous, uncompressed
        with open(out / "run.h5", "r+b") as fh:
            fh.seek(offset)
            fh.write(np.random.default_rng(1 + k).bytes(size))
    return out


@pytest.mark.parametrize("name", ["counters", "node_int", "concentration"])
def test_a_checkpoint_with_damaged_arrays_is_refused_in_one_line(unfinished, tmp_path, name):
    """Random bytes over one array of the last checkpoint: resuming it crashed
    the process (a segmentation fault or bus error, exit -11/-7, for
    ``counters`` and ``node_int``); ``fingers resume`` says it is damaged in
    one line, exit 2, and writes nothing."""
    out = _damaged_copy(unfinished, tmp_path, name)
    before = (out / "run.h5").read_bytes()
    line = one_line_error(fingers("resume", out, "--quiet"))
    assert "damaged run file" in line and name in line and "checksum" in line, line
    assert (out / "run.h5").read_bytes() == before and not (out / ".lock").exists()


def test_a_run_file_cut_short_in_its_last_checkpoint_is_refused_in_one_line(unfinished, tmp_path):
    """The run file truncated inside its last checkpoint (the last 300 kB
    missing): ``fingers resume`` says it cannot be read, one line, exit 2."""
    out = tmp_path / "cut"
    shutil.copytree(unfinished, out)
    path = out / "run.h5"
    os.truncate(path, path.stat().st_size - 300_000)
    line = one_line_error(fingers("resume", out, "--quiet"))
    assert "truncated or corrupted" in line, line


def test_the_undamaged_unfinished_run_resumes(unfinished, tmp_path):
    """The checksums match what was written: the same file, undamaged, resumes."""
    out = tmp_path / "ok"
    shutil.copytree(unfinished, out)
    proc = fingers("resume", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert Path(out / "summary.json").exists()


# -- (d) the checkpoint before the last -------------------------------------

CONFIG = {"phi": 0.3, "domain.width_mm": 60.0, "domain.height_mm": 60.0}  # as SMALL
PREVIOUS_STEP, LAST_STEP = 3000, 6000
TIMING = ("wall_s", "steps_per_s")


def _stopped(out, steps):
    """The run directory of CONFIG that a run stopped after checkpoints at
    ``steps`` leaves (its first written at step 0): the runner's writer and
    observers, driven in this process so that the checkpoints come at exactly
    these steps."""
    config = Config.build(**CONFIG)
    sim = Simulation(config)
    out.mkdir(parents=True)
    (out / "config.toml").write_text(config.to_toml())
    writer = RunWriter(out / "run.h5")
    snapshots = runner._snapshots(config, writer)
    snapshots.start(sim)
    writer.create(sim, True, snapshots.state())
    checkpoints = Checkpoints(writer, snapshots, math.inf)
    for n in steps:
        sim.step(n - sim.steps, observers=[snapshots])
        checkpoints.write(sim)
    assert sim.proceed
    return out


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """``two``: stopped with checkpoints at PREVIOUS_STEP and LAST_STEP;
    ``one``: stopped at PREVIOUS_STEP, then resumed by ``fingers resume``;
    ``whole``: the same run undisturbed (``fingers run``); ``first``: stopped
    after its first checkpoint (step 0), so with no previous one."""
    base = tmp_path_factory.mktemp("previous")
    runs = {
        "two": _stopped(base / "two", [PREVIOUS_STEP, LAST_STEP]),
        "one": _stopped(base / "one", [PREVIOUS_STEP]),
        "first": _stopped(base / "first", []),
        "whole": base / "whole",
    }
    done = fingers("resume", runs["one"], "--quiet")
    assert done.returncode == 0, done.stderr
    config = runs["one"] / "config.toml"
    done = fingers("run", "--config", config, "--out", runs["whole"], "--quiet")
    assert done.returncode == 0, done.stderr
    return runs


def _tables(path):
    """The series' columns and the snapshot tables of a run file, by path."""
    with h5py.File(path, "r") as f:
        names = [f"series/{c}" for c in f["series"]] + [f"snapshots/{t}" for t in f["snapshots"]]
        return {name: f[name][()] for name in names}


def test_the_running_file_keeps_the_checkpoint_before_the_last(stopped):
    """Each checkpoint records the rows of the series and snapshot tables
    when it was written; the running file keeps the last one and the one
    before it, the finished file only the last."""
    with h5py.File(stopped["two"] / "run.h5", "r") as f:
        last, previous = f["checkpoint"].attrs, f["checkpoint_previous"].attrs
        assert (last["step"], previous["step"]) == (LAST_STEP, PREVIOUS_STEP)
        assert last["series_rows"] == f["series/step"].shape[0] == LAST_STEP // 10 + 1
        assert previous["series_rows"] == PREVIOUS_STEP // 10 + 1
        index = f["snapshots/index"][()]
        assert last["index_rows"] == len(index)
        assert 0 < previous["index_rows"] < len(index)  # snapshots came between the two
        kept = index[: previous["index_rows"]]
        assert kept["step"][-1] <= PREVIOUS_STEP < index["step"][len(kept)]
        end = kept[-1]
        assert previous["chain_rows"] == end["chain_start"] + end["chain_count"]
        assert previous["cells_rows"] == end["cells_start"] + end["cells_count"]
    for name in ("one", "whole"):
        with h5py.File(stopped[name] / "run.h5", "r") as f:
            assert "summary" in f.attrs
            assert "checkpoint" in f and "checkpoint_previous" not in f


def test_a_damaged_last_checkpoint_offers_the_previous_one(stopped, tmp_path):
    """Random bytes over the last checkpoint's counters: ``fingers resume``
    says in one line (exit 2) that the run file is damaged, which array, and
    that the previous checkpoint is intact, with the command that resumes
    from it; it writes nothing."""
    out = _damaged_copy(stopped["two"], tmp_path, "counters")
    before = (out / "run.h5").read_bytes()
    line = one_line_error(fingers("resume", out, "--quiet"))
    assert line.startswith(f"fingers: error: {out / 'run.h5'}: damaged run file"), line
    assert "the last checkpoint's counters does not match its checksum" in line, line
    assert f"the previous checkpoint (step {PREVIOUS_STEP}) is intact" in line, line
    assert f"`fingers resume {out} --from-previous`" in line, line
    assert (out / "run.h5").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "run.h5"]


def test_resuming_from_the_previous_checkpoint_equals_an_undisturbed_run(stopped, tmp_path):
    """``fingers resume --from-previous`` on that file says in a note what it
    drops and finishes the run: its summary (but the timings), series and
    snapshots are those of the undisturbed run, bit for bit; no row of the
    stretch after the previous checkpoint is kept twice. Its tables are those
    of the undisturbed run and of the run stopped at the previous checkpoint
    and resumed, byte for byte: every snapshot compares every cell touched
    since the one before, wherever it is."""
    out = _damaged_copy(stopped["two"], tmp_path, "counters")
    proc = fingers("resume", out, "--from-previous", "--quiet")
    assert proc.returncode == 0, proc.stderr
    note = proc.stderr.strip().splitlines()
    assert len(note) == 1 and note[0].startswith("fingers: note: "), proc.stderr
    assert f"from the previous checkpoint (step {PREVIOUS_STEP})" in note[0], note
    assert sorted(p.name for p in out.iterdir()) == [
        "config.toml",
        "pattern.png",
        "run.h5",
        "summary.json",
    ]

    def summary(run):
        s = json.loads((run / "summary.json").read_text())
        return {k: v for k, v in s.items() if k not in TIMING}

    assert summary(out) == summary(stopped["whole"])
    got, whole = _tables(out / "run.h5"), _tables(stopped["whole"] / "run.h5")
    assert got.keys() == whole.keys()
    for name in got:
        assert got[name].tobytes() == whole[name].tobytes(), name
    assert np.all(np.diff(got["snapshots/index"]["step"]) > 0)
    assert np.all(np.diff(got["series/step"]) > 0)
    one = _tables(stopped["one"] / "run.h5")
    assert got.keys() == one.keys()
    for name in got:
        assert got[name].tobytes() == one[name].tobytes(), name


def test_both_checkpoints_damaged_are_refused_in_one_line(stopped, tmp_path):
    """Random bytes over the last checkpoint's counters and the previous
    one's node_int: ``fingers resume``, with or without --from-previous, says
    so in one line (exit 2, no traceback) and writes nothing."""
    out = _damaged_copy(stopped["two"], tmp_path, "counters", "checkpoint_previous/node_int")
    before = (out / "run.h5").read_bytes()
    line = one_line_error(fingers("resume", out, "--quiet"))
    assert "the last checkpoint's counters does not match its checksum" in line, line
    assert "the previous checkpoint is damaged too (node_int" in line, line
    assert "neither can be resumed" in line and "--from-previous" not in line, line
    line = one_line_error(fingers("resume", out, "--from-previous", "--quiet"))
    assert "the previous checkpoint's node_int does not match its checksum" in line, line
    assert (out / "run.h5").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "run.h5"]


def test_with_no_previous_checkpoint_there_is_none_to_offer(stopped, tmp_path):
    """A run stopped after its first checkpoint keeps no other: damaged, its
    error says so; --from-previous is refused in one line, the last checkpoint
    damaged or not, and nothing is cut."""
    intact = _damaged_copy(stopped["first"], tmp_path, name="intact")
    damaged = _damaged_copy(stopped["first"], tmp_path, "counters")
    line = one_line_error(fingers("resume", damaged, "--quiet"))
    assert line.endswith("counters does not match its checksum (no earlier checkpoint is kept)")
    for out in (intact, damaged):
        before = (out / "run.h5").read_bytes()
        line = one_line_error(fingers("resume", out, "--from-previous", "--quiet"))
        assert line == f"fingers: error: {out / 'run.h5'}: no previous checkpoint to resume from"
        assert (out / "run.h5").read_bytes() == before
