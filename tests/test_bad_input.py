"""Bad input to every command, as a new user types it: each case exits with code 2
and at most three lines on the terminal, names the key or value (and the allowed
range where there is one), shows no traceback, and leaves no file or directory
behind."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from commands import cli_commands
from frictional_fingers.cli import main
from frictional_fingers.config import INT64_MAX

SMALL = ["--width", "30", "--height", "30"]
HUGE_INT = "99999999999999999999999"


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    """A small finished run with snapshots, shared by the cases that need one."""
    out = tmp_path_factory.mktemp("good") / "run"
    main(
        [
            "run",
            *SMALL,
            "--max-steps",
            "300",
            "--set",
            "output.snapshot_every_steps=100",
            "--out",
            str(out),
            "-q",
        ]
    )
    assert (out / "summary.json").is_file()
    return out


# -- set-ups: each makes files in the case's directory before it runs ------------------


def _write(name, data):
    def setup(tmp, good):
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)

    return setup


def _mkdir(name):
    def setup(tmp, good):
        (tmp / name).mkdir(parents=True)

    return setup


def _copy_run(name, edit=None, truncate=False):
    """A copy of the good run in tmp/name, its run file edited by ``edit(h5file)``
    or cut to half its length."""

    def setup(tmp, good):
        shutil.copytree(good, tmp / name)
        run_file = tmp / name / "run.h5"
        if truncate:
            data = run_file.read_bytes()
            run_file.write_bytes(data[: len(data) // 2])
        if edit is not None:
            with h5py.File(run_file, "r+") as f:
                edit(f)

    return setup


def _other_hdf5(name):
    def setup(tmp, good):
        (tmp / name).mkdir()
        with h5py.File(tmp / name / "run.h5", "w") as f:
            f.create_dataset("x", data=[1.0, 2.0])
            f.attrs["format"] = "some other program"

    return setup


def _newer(f):
    f.attrs["format_version"] = 99


def _no_snapshots(f):
    for name in list(f["snapshots"]):
        del f["snapshots"][name]


def _no_checkpoint(f):
    del f["checkpoint"]
    del f.attrs["summary"]


def _unfinished(f):
    del f.attrs["summary"]


def _drop_checkpoint_array(f):
    _unfinished(f)
    del f["checkpoint"]["counters"]


def _drop_checkpoint_attr(f):
    _unfinished(f)
    del f["checkpoint"].attrs["mass_initial"]


def _reshape_checkpoint(f):
    _unfinished(f)
    del f["checkpoint"]["concentration"]
    f["checkpoint"].create_dataset("concentration", data=[[0.3]])


def _retype_checkpoint(f):
    _unfinished(f)
    flags = f["checkpoint"]["flags"][()]
    del f["checkpoint"]["flags"]
    f["checkpoint"].create_dataset("flags", data=flags.astype(float))


def _text_version(f):
    f.attrs["format_version"] = "two"


def _bad_summary(f):
    f.attrs["summary"] = "{not json"


def _damage_last_snapshot(f):
    del f["snapshots"]["chain"]


def _sweep_results(name):
    """A valid results.csv of two phi values (for fig11's output path)."""

    def setup(tmp, good):
        from frictional_fingers.sweep import write_results

        (tmp / name).mkdir()
        write_results(
            tmp / name,
            [
                {"run": "a", "phi": "0.2", "lambda_mm": "7", "status": "done"},
                {"run": "b", "phi": "0.4", "lambda_mm": "4", "status": "done"},
            ],
        )

    return setup


def _both(*setups):
    def setup(tmp, good):
        for s in setups:
            s(tmp, good)

    return setup


BINARY = bytes(range(256)) * 8
FILE = _write("afile", "a regular file\n")
CSV_OK = "phi,lambda_mm\n0.1,8\n0.3,5\n"

# (id, arguments ({tmp}: the case's directory, {good}: the good run), words the message
# must hold, set-up)
CASES = [
    # fingers run: each numeric option zero, negative, NaN, inf, huge, wrong type (0 is a
    # valid seed and max-steps: no limit)
    ("run-phi-zero", ["run", "--phi", "0"], ["phi", "> 0"], None),
    ("run-phi-negative", ["run", "--phi", "-0.3"], ["phi", "-0.3", "> 0"], None),
    ("run-phi-nan", ["run", "--phi", "nan"], ["phi", "nan", "finite"], None),
    ("run-phi-inf", ["run", "--phi", "inf"], ["phi", "inf", "finite"], None),
    ("run-phi-huge", ["run", "--phi", "1e9"], ["phi", "1000000000", "< 1"], None),
    ("run-phi-text", ["run", "--phi", "abc"], ["--phi", "abc"], None),
    ("run-width-zero", ["run", "--width", "0"], ["width_mm", "> 0"], None),
    ("run-width-negative", ["run", "--width", "-30"], ["width_mm", "-30", "> 0"], None),
    ("run-width-nan", ["run", "--width", "nan"], ["width_mm", "finite"], None),
    ("run-width-inf", ["run", "--width", "inf"], ["width_mm", "inf", "finite"], None),
    (
        "run-width-huge",
        ["run", "--width", "1e9", "--height", "1e9"],
        ["domain.width_mm", "1e+09", "memory", "this machine has"],
        None,
    ),
    ("run-width-text", ["run", "--width", "30mm"], ["--width", "30mm"], None),
    ("run-height-zero", ["run", "--height", "0"], ["height_mm", "> 0"], None),
    ("run-height-negative", ["run", "--height", "-5"], ["height_mm", "> 0"], None),
    ("run-height-nan", ["run", "--height", "nan"], ["height_mm", "finite"], None),
    ("run-height-inf", ["run", "--height", "-inf"], ["height_mm", "finite"], None),
    ("run-height-huge", ["run", "--height", "1e12"], ["domain.height_mm", "memory"], None),
    ("run-height-text", ["run", "--height", "tall"], ["--height", "tall"], None),
    ("run-seed-negative", ["run", "--seed", "-1"], ["seed", ">= 0"], None),
    ("run-seed-huge", ["run", "--seed", HUGE_INT], ["seed", HUGE_INT, f"<= {INT64_MAX}"], None),
    ("run-seed-nan", ["run", "--seed", "nan"], ["--seed", "nan"], None),
    ("run-seed-inf", ["run", "--seed", "inf"], ["--seed", "inf"], None),
    ("run-seed-float", ["run", "--seed", "1.5"], ["--seed", "1.5"], None),
    ("run-max-steps-negative", ["run", "--max-steps", "-2"], ["max_steps", ">= 0"], None),
    (
        "run-max-steps-huge",
        ["run", "--max-steps", HUGE_INT],
        ["max_steps", f"<= {INT64_MAX}"],
        None,
    ),
    ("run-max-steps-nan", ["run", "--max-steps", "nan"], ["--max-steps", "nan"], None),
    ("run-max-steps-inf", ["run", "--max-steps", "inf"], ["--max-steps", "inf"], None),
    ("run-max-steps-text", ["run", "--max-steps", "ten"], ["--max-steps", "ten"], None),
    ("run-unknown-option", ["run", "--bogus"], ["--bogus"], None),
    ("run-unknown-geometry", ["run", "--geometry", "square"], ["--geometry", "square"], None),
    # config files
    ("config-missing", ["run", "--config", "{tmp}/none.toml"], ["none.toml", "No such"], None),
    (
        "config-unparsable",
        ["run", "--config", "{tmp}/c.toml"],
        ["not valid TOML"],
        _write("c.toml", "phi = = 0.3\n"),
    ),
    (
        "config-unknown-section",
        ["run", "--config", "{tmp}/c.toml"],
        ["bogus", "unknown key"],
        _write("c.toml", "[bogus]\nx = 1\n"),
    ),
    (
        "config-unknown-key",
        ["run", "--config", "{tmp}/c.toml"],
        ["noise.bogus", "unknown key"],
        _write("c.toml", "[noise]\nbogus = 1\n"),
    ),
    (
        "config-wrong-type",
        ["run", "--config", "{tmp}/c.toml"],
        ["phi", "'abc'", "number"],
        _write("c.toml", 'phi = "abc"\n'),
    ),
    (
        "config-section-as-value",
        ["run", "--config", "{tmp}/c.toml"],
        ["domain", "3"],
        _write("c.toml", "domain = 3\n"),
    ),
    (
        "config-out-of-range",
        ["run", "--config", "{tmp}/c.toml"],
        ["noise.amplitude", "2", "< 1"],
        _write("c.toml", "[noise]\namplitude = 2\n"),
    ),
    (
        "config-nan",
        ["run", "--config", "{tmp}/c.toml"],
        ["domain.width_mm", "finite"],
        _write("c.toml", "[domain]\nwidth_mm = nan\n"),
    ),
    (
        "config-binary",
        ["run", "--config", "{tmp}/c.toml"],
        ["c.toml", "not a text"],
        _write("c.toml", BINARY),
    ),
    ("config-directory", ["run", "--config", "{tmp}/d"], ["--config", "directory"], _mkdir("d")),
    # --set
    ("set-malformed", ["run", "--set", "phi"], ["--set", "'phi'", "KEY=VALUE"], None),
    ("set-no-key", ["run", "--set", "=0.3"], ["--set", "'=0.3'", "KEY=VALUE"], None),
    ("set-unknown-key", ["run", "--set", "nope=1"], ["nope", "unknown key"], None),
    (
        "set-unknown-nested-key",
        ["run", "--set", "domain.nope=1"],
        ["domain.nope", "unknown key"],
        None,
    ),
    (
        "set-out-of-range",
        ["run", "--set", "numerics.sector_deg=400"],
        ["sector_deg", "400", "<= 360"],
        None,
    ),
    (
        "set-wrong-type",
        ["run", "--set", "noise.amplitude=lots"],
        ["noise.amplitude", "'lots'", "number"],
        None,
    ),
    ("set-key-under-a-value", ["run", "--set", "phi.x=1"], ["phi"], None),
    ("set-inf", ["run", "--set", "flow.gap_mm=inf"], ["flow.gap_mm", "finite"], None),
    (
        "set-huge-int",
        ["run", "--set", f"output.series_every_steps={HUGE_INT}"],
        ["series_every_steps", f"<= {INT64_MAX}"],
        None,
    ),
    ("set-odd", ["run", "--set", "numerics.segment_nodes=8"], ["segment_nodes", "odd"], None),
    ("set-unknown-preset", ["run", "--preset", "coarse"], ["--preset", "fine"], None),
    (
        "set-unknown-defaults",
        ["run", "--set", "defaults=0.3"],
        ["defaults", "'0.4'", "'0.5'"],
        None,
    ),
    (
        "set-both-noise-widths",
        ["run", "--set", "noise.correlation_cells=30", "--set", "noise.correlation_mm=8"],
        ["noise.correlation_cells = 30", "noise.correlation_mm = 8", "set one"],
        None,
    ),
    (
        "set-wedge-front-depth-without-wedge-front",
        ["run", "--set", "numerics.wedge_front_depth_mm=0.8"],
        ["numerics.wedge_front_depth_mm = 0.8", "numerics.deposit = 'wedge'", "'wedge_front'"],
        None,
    ),
    # a domain too large for memory, by the grid, the chain and the link stencil
    (
        "memory-grid",
        ["run", "--set", "numerics.node_spacing_mm=1e-5"],
        ["domain.width_mm", "memory", "this machine has"],
        None,
    ),
    (
        "memory-chain",
        ["run", "--set", "numerics.grid_spacing_mm=10", "--set", "numerics.node_spacing_mm=1e-8"],
        ["numerics.node_spacing_mm", "1e-08", "memory"],
        None,
    ),
    (
        "memory-stencil",
        ["run", "--set", "numerics.max_thickness_mm=1e6"],
        ["numerics.max_thickness_mm", "memory"],
        None,
    ),
    (
        "memory-sweep",
        ["sweep", "--width", "1e8", "--height", "1e8", "--out", "{tmp}/s"],
        ["domain.width_mm", "memory"],
        None,
    ),
    # output paths under a regular file or in its place
    ("run-out-under-file", ["run", *SMALL, "--out", "{tmp}/afile/r"], ["afile"], FILE),
    ("run-out-is-file", ["run", *SMALL, "--out", "{tmp}/afile"], ["afile", "File exists"], FILE),
    (
        "sweep-out-under-file",
        ["sweep", *SMALL, "--seeds", "1", "--out", "{tmp}/afile/s"],
        ["afile"],
        FILE,
    ),
    ("plot-out-under-file", ["plot", "{good}", "--out", "{tmp}/afile/p"], ["afile"], FILE),
    (
        "movie-out-under-file",
        ["movie", "{good}", "--gif", "--out", "{tmp}/afile/m.gif"],
        ["afile"],
        FILE,
    ),
    (
        "fig11-out-under-file",
        ["figure", "fig11", "{tmp}/s", "--out", "{tmp}/afile/f.png"],
        ["afile"],
        _both(FILE, _sweep_results("s")),
    ),
    # fingers resume, plot, movie: run directories that hold no (readable) run
    ("resume-missing", ["resume", "{tmp}/none"], ["none", "no such run file"], None),
    ("resume-empty", ["resume", "{tmp}/d"], ["d/run.h5", "no such run file"], _mkdir("d")),
    (
        "resume-junk",
        ["resume", "{tmp}/d"],
        ["run.h5", "cannot be read"],
        _write("d/run.h5", "junk\n"),
    ),
    (
        "resume-truncated",
        ["resume", "{tmp}/r"],
        ["run.h5", "truncated"],
        _copy_run("r", truncate=True),
    ),
    (
        "resume-other-hdf5",
        ["resume", "{tmp}/d"],
        ["run.h5", "not a frictional-fingers"],
        _other_hdf5("d"),
    ),
    (
        "resume-newer-format",
        ["resume", "{tmp}/r"],
        ["format version 99", "newer"],
        _copy_run("r", _newer),
    ),
    ("resume-finished", ["resume", "{good}"], ["finished", "nothing to resume"], None),
    (
        "resume-no-checkpoint",
        ["resume", "{tmp}/r"],
        ["no checkpoint"],
        _copy_run("r", _no_checkpoint),
    ),
    (
        "resume-checkpoint-array-missing",
        ["resume", "{tmp}/r"],
        ["damaged run file", "checkpoint", "counters"],
        _copy_run("r", _drop_checkpoint_array),
    ),
    (
        "resume-checkpoint-attr-missing",
        ["resume", "{tmp}/r"],
        ["damaged run file", "mass_initial"],
        _copy_run("r", _drop_checkpoint_attr),
    ),
    (
        "resume-checkpoint-wrong-shape",
        ["resume", "{tmp}/r"],
        ["checkpoint/concentration", "(1, 1)", "(112, 112)"],
        _copy_run("r", _reshape_checkpoint),
    ),
    (
        "resume-checkpoint-wrong-type",
        ["resume", "{tmp}/r"],
        ["checkpoint/flags", "float64", "expected uint8"],
        _copy_run("r", _retype_checkpoint),
    ),
    (
        "resume-version-not-a-number",
        ["resume", "{tmp}/r"],
        ["damaged run file", "'two'"],
        _copy_run("r", _text_version),
    ),
    (
        "resume-summary-not-json",
        ["resume", "{tmp}/r"],
        ["damaged run file", "summary"],
        _copy_run("r", _bad_summary),
    ),
    (
        "plot-damaged-snapshot",
        ["plot", "{tmp}/r", "--snapshots", "-1"],
        ["damaged run file", "chain"],
        _copy_run("r", _damage_last_snapshot),
    ),
    (
        "movie-damaged-snapshot",
        ["movie", "{tmp}/r", "--gif"],
        ["damaged run file", "chain"],
        _copy_run("r", _damage_last_snapshot),
    ),
    ("plot-missing", ["plot", "{tmp}/none"], ["none", "no such run file"], None),
    ("plot-empty", ["plot", "{tmp}/d"], ["no such run file"], _mkdir("d")),
    ("plot-junk", ["plot", "{tmp}/d"], ["run.h5", "cannot be read"], _write("d/run.h5", BINARY)),
    ("plot-truncated", ["plot", "{tmp}/r"], ["run.h5", "truncated"], _copy_run("r", truncate=True)),
    ("plot-other-hdf5", ["plot", "{tmp}/d"], ["not a frictional-fingers"], _other_hdf5("d")),
    ("plot-newer-format", ["plot", "{tmp}/r"], ["format version 99"], _copy_run("r", _newer)),
    (
        "plot-snapshot-out-of-range",
        ["plot", "{good}", "--snapshots", "0,99"],
        ["--snapshots 99", "0 to"],
        None,
    ),
    (
        "plot-snapshot-text",
        ["plot", "{good}", "--snapshots", "first"],
        ["--snapshots", "'first'", "integers"],
        None,
    ),
    ("plot-snapshot-nan", ["plot", "{good}", "--snapshots", "nan"], ["--snapshots"], None),
    ("plot-snapshot-float", ["plot", "{good}", "--snapshots", "1.5"], ["--snapshots"], None),
    ("plot-count-zero", ["plot", "{good}", "--count", "0"], ["--count", "1<=x<=50"], None),
    ("plot-count-negative", ["plot", "{good}", "--count", "-3"], ["--count", "1<=x<=50"], None),
    ("plot-count-nan", ["plot", "{good}", "--count", "nan"], ["--count", "nan"], None),
    ("plot-count-inf", ["plot", "{good}", "--count", "inf"], ["--count", "inf"], None),
    ("plot-count-huge", ["plot", "{good}", "--count", HUGE_INT], ["--count", "1<=x<=50"], None),
    ("plot-count-text", ["plot", "{good}", "--count", "five"], ["--count", "five"], None),
    ("movie-missing", ["movie", "{tmp}/none"], ["no such run file"], None),
    ("movie-junk", ["movie", "{tmp}/d"], ["cannot be read"], _write("d/run.h5", "x")),
    ("movie-truncated", ["movie", "{tmp}/r"], ["truncated"], _copy_run("r", truncate=True)),
    ("movie-newer-format", ["movie", "{tmp}/r"], ["format version 99"], _copy_run("r", _newer)),
    ("movie-no-snapshots", ["movie", "{tmp}/r"], ["no snapshots"], _copy_run("r", _no_snapshots)),
    ("plot-no-snapshots", ["plot", "{tmp}/r"], ["no snapshots"], _copy_run("r", _no_snapshots)),
    ("movie-fps-zero", ["movie", "{good}", "--fps", "0"], ["--fps", "1<=x<=120"], None),
    ("movie-fps-negative", ["movie", "{good}", "--fps", "-1"], ["--fps", "1<=x<=120"], None),
    ("movie-fps-nan", ["movie", "{good}", "--fps", "nan"], ["--fps", "nan"], None),
    ("movie-fps-inf", ["movie", "{good}", "--fps", "inf"], ["--fps", "inf"], None),
    ("movie-fps-huge", ["movie", "{good}", "--fps", "1000"], ["--fps", "1<=x<=120"], None),
    ("movie-fps-text", ["movie", "{good}", "--fps", "fast"], ["--fps", "fast"], None),
    # fingers table and figure: sweep directories without (usable) results
    ("table-missing", ["table", "{tmp}/none"], ["none", "no sweep results"], None),
    ("table-empty", ["table", "{tmp}/d"], ["no sweep results"], _mkdir("d")),
    ("table-junk", ["table", "{tmp}/d"], ["not the results.csv"], _write("d/results.csv", BINARY)),
    (
        "table-wrong-columns",
        ["table", "{tmp}/d"],
        ["not the results.csv"],
        _write("d/results.csv", "a,b\n1,2\n"),
    ),
    ("table-run-file", ["table", "{good}/run.h5"], ["not the results.csv"], None),
    ("fig11-missing", ["figure", "fig11", "{tmp}/none"], ["no results.csv"], None),
    (
        "fig11-junk",
        ["figure", "fig11", "{tmp}/d"],
        ["not the results.csv"],
        _write("d/results.csv", BINARY),
    ),
    (
        "fig11-wrong-columns",
        ["figure", "fig11", "{tmp}/d"],
        ["need finished runs", "phi"],
        _write("d/results.csv", "a,b\n1,2\n"),
    ),
    (
        "fig11-non-numbers",
        ["figure", "fig11", "{tmp}/d"],
        ["not the results.csv"],
        _write("d/results.csv", "run,status,phi,lambda_mm\na,done,x,y\nb,done,0.3,z\n"),
    ),
    ("fig9-missing", ["figure", "fig9", "{tmp}/none"], ["no results.csv"], None),
    (
        "fig9-wrong-columns",
        ["figure", "fig9", "{tmp}/d"],
        ["no column 'status'"],
        _write("d/results.csv", "a,b\n1,2\n"),
    ),
    ("fig9-columns-zero", ["figure", "fig9", "--columns", "0"], ["--columns", "2<=x<=8"], None),
    ("fig9-columns-negative", ["figure", "fig9", "--columns", "-2"], ["--columns"], None),
    ("fig9-columns-nan", ["figure", "fig9", "--columns", "nan"], ["--columns", "nan"], None),
    ("fig9-columns-inf", ["figure", "fig9", "--columns", "inf"], ["--columns", "inf"], None),
    ("fig9-columns-huge", ["figure", "fig9", "--columns", "100"], ["--columns", "2<=x<=8"], None),
    ("fig9-columns-text", ["figure", "fig9", "--columns", "four"], ["--columns", "four"], None),
    ("tilt-missing", ["figure", "tilt", "{tmp}/none"], ["none", "no results.csv"], None),
    (
        "tilt-wrong-columns",
        ["figure", "tilt", "{tmp}/d"],
        ["d"],
        _write("d/results.csv", "a,b\n1,2\n"),
    ),
    ("tilt-workers-zero", ["figure", "tilt", "--workers", "0"], ["--workers 0", "1 to"], None),
    ("tilt-workers-text", ["figure", "tilt", "--workers", "two"], ["--workers", "two"], None),
    ("run-tilt-too-large", ["run", "--tilt-deg", "100"], ["model.tilt_deg", "<= 90"], None),
    ("run-tilt-nan", ["run", "--tilt-deg", "nan"], ["model.tilt_deg", "finite"], None),
    (
        "run-tilt-and-gradient",
        ["run", "--tilt-deg", "10", "--set", "model.gradient=0.1"],
        ["model.tilt_deg", "model.gradient"],
        None,
    ),
    ("run-downhill-unknown", ["run", "--downhill", "up"], ["model.downhill", "'up'", "+y"], None),
    ("sweep-tilt-text", ["sweep", "--tilt-deg", "abc"], ["--tilt-deg", "numbers"], None),
    ("sweep-tilt-nan", ["sweep", "--tilt-deg", "10,nan"], ["model.tilt_deg", "finite"], None),
    # fingers measure: photographs
    (
        "measure-scale-zero",
        ["measure", "--mm-per-px", "0", "{tmp}/a.png"],
        ["--mm-per-px", "> 0"],
        _write("a.png", BINARY),
    ),
    (
        "measure-scale-nan",
        ["measure", "--mm-per-px", "nan", "{tmp}/a.png"],
        ["--mm-per-px", "finite"],
        _write("a.png", BINARY),
    ),
    (
        "measure-missing-image",
        ["measure", "--mm-per-px", "0.1", "{tmp}/none.png"],
        ["none.png", "cannot be read"],
        None,
    ),
    (
        "measure-junk-image",
        ["measure", "--mm-per-px", "0.1", "{tmp}/a.png"],
        ["a.png", "not a readable image"],
        _write("a.png", BINARY),
    ),
    (
        "measure-bad-crop",
        ["measure", "--mm-per-px", "0.1", "--crop", "a,b", "{tmp}/a.png"],
        ["--crop", "four integers"],
        _write("a.png", BINARY),
    ),
    # fingers sweep
    ("sweep-seeds-zero", ["sweep", "--seeds", "0"], ["--seeds 0", "1 to"], None),
    ("sweep-seeds-negative", ["sweep", "--seeds", "-3"], ["--seeds -3", "1 to"], None),
    ("sweep-seeds-huge", ["sweep", "--seeds", "1000000000"], ["--seeds", "1 to 10000"], None),
    ("sweep-seeds-nan", ["sweep", "--seeds", "nan"], ["--seeds", "nan"], None),
    ("sweep-seeds-inf", ["sweep", "--seeds", "inf"], ["--seeds", "inf"], None),
    ("sweep-seeds-text", ["sweep", "--seeds", "three"], ["--seeds", "three"], None),
    ("sweep-workers-zero", ["sweep", "--workers", "0"], ["--workers 0", "1 to"], None),
    ("sweep-workers-negative", ["sweep", "--workers", "-1"], ["--workers -1", "1 to"], None),
    ("sweep-workers-huge", ["sweep", "--workers", "100000"], ["--workers", "1 to 256"], None),
    ("sweep-workers-nan", ["sweep", "--workers", "nan"], ["--workers", "nan"], None),
    ("sweep-workers-inf", ["sweep", "--workers", "inf"], ["--workers", "inf"], None),
    ("sweep-workers-text", ["sweep", "--workers", "all"], ["--workers", "all"], None),
    ("sweep-seed-negative", ["sweep", "--seed", "-1"], ["--seed -1", "0 to"], None),
    ("sweep-seed-huge", ["sweep", "--seed", HUGE_INT], ["--seed", str(INT64_MAX)], None),
    ("sweep-phi-zero", ["sweep", "--phi", "0"], ["phi", "> 0"], None),
    ("sweep-phi-nan", ["sweep", "--phi", "0.2,nan"], ["phi", "finite"], None),
    ("sweep-phi-text", ["sweep", "--phi", "0.2,abc"], ["--phi", "numbers"], None),
    ("sweep-phi-empty", ["sweep", "--phi", ","], ["--phi", "numbers"], None),
    ("sweep-width-inf", ["sweep", "--width", "inf"], ["width_mm", "finite"], None),
    ("sweep-max-steps-negative", ["sweep", "--max-steps", "-1"], ["max_steps", ">= 0"], None),
    ("sweep-set-malformed", ["sweep", "--set", "noise.amplitude"], ["--set", "KEY=V1,V2"], None),
    (
        "sweep-scheduler-no-port",
        ["sweep", *SMALL, "--seeds", "1", "--scheduler", "nonsense", "--out", "{tmp}/s"],
        ["scheduler nonsense", "port"],
        None,
    ),
    (
        "sweep-scheduler-no-port-in-a-sweep-dir",
        ["sweep", *SMALL, "--seeds", "1", "--scheduler", "tcp://localhost", "--out", "{tmp}/s"],
        ["scheduler tcp://localhost"],
        _mkdir("s"),
    ),
    (
        "reproduce-seeds-zero",
        ["reproduce", "--seeds", "0", "--out", "{tmp}/rp"],
        ["--seeds 0"],
        None,
    ),
    (
        "reproduce-workers-zero",
        ["reproduce", "--workers", "0", "--out", "{tmp}/rp"],
        ["--workers 0"],
        None,
    ),
    # fingers theory
    ("theory-phi-zero", ["theory", "--phi", "0"], ["--phi 0", "0 < phi < 1"], None),
    ("theory-phi-negative", ["theory", "--phi", "-0.1"], ["--phi -0.1", "0 < phi < 1"], None),
    ("theory-phi-nan", ["theory", "--phi", "nan"], ["--phi nan", "0 < phi < 1"], None),
    ("theory-phi-inf", ["theory", "--phi", "inf"], ["--phi inf", "0 < phi < 1"], None),
    ("theory-phi-huge", ["theory", "--phi", "1e300"], ["--phi 1e+300", "0 < phi < 1"], None),
    ("theory-phi-text", ["theory", "--phi", "low"], ["--phi", "'low'", "numbers"], None),
    ("theory-a-zero", ["theory", "--a-mm2", "0"], ["--a-mm2 0", "> 0"], None),
    ("theory-a-negative", ["theory", "--a-mm2", "-1"], ["--a-mm2 -1", "> 0"], None),
    ("theory-a-nan", ["theory", "--a-mm2", "nan"], ["--a-mm2 nan", "finite"], None),
    ("theory-a-inf", ["theory", "--a-mm2", "inf"], ["--a-mm2 inf", "finite"], None),
    ("theory-a-huge", ["theory", "--a-mm2", "1e400"], ["--a-mm2 inf", "finite"], None),
    ("theory-a-text", ["theory", "--a-mm2", "big"], ["--a-mm2", "big"], None),
    (
        "theory-janssen-nan",
        ["theory", "--yield-law", "janssen", "--janssen-length", "nan"],
        ["--janssen-length nan", "> 0"],
        None,
    ),
    # fingers calibrate: CSV files
    ("calibrate-missing", ["calibrate", "{tmp}/none.csv"], ["none.csv", "No such"], None),
    ("calibrate-empty", ["calibrate", "{tmp}/d.csv"], ["phi", "lambda_mm"], _write("d.csv", "")),
    (
        "calibrate-header-only",
        ["calibrate", "{tmp}/d.csv"],
        ["phi", "lambda_mm"],
        _write("d.csv", "phi,lambda_mm\n"),
    ),
    (
        "calibrate-wrong-columns",
        ["calibrate", "{tmp}/d.csv"],
        ["phi", "lambda_mm"],
        _write("d.csv", "phi,width\n0.1,3\n0.3,4\n"),
    ),
    (
        "calibrate-non-numbers",
        ["calibrate", "{tmp}/d.csv"],
        ["numbers"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n0.3,five\n"),
    ),
    (
        "calibrate-short-row",
        ["calibrate", "{tmp}/d.csv"],
        ["numbers"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n0.3\n"),
    ),
    (
        "calibrate-phi-out-of-range",
        ["calibrate", "{tmp}/d.csv"],
        ["phi = 1.5", "0 < phi < 1"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n1.5,5\n"),
    ),
    (
        "calibrate-phi-nan",
        ["calibrate", "{tmp}/d.csv"],
        ["phi = nan", "0 < phi < 1"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\nnan,5\n"),
    ),
    (
        "calibrate-lambda-negative",
        ["calibrate", "{tmp}/d.csv"],
        ["lambda_mm = -5", "0 <"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n0.3,-5\n"),
    ),
    (
        "calibrate-lambda-inf",
        ["calibrate", "{tmp}/d.csv"],
        ["lambda_mm = inf"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n0.3,inf\n"),
    ),
    (
        "calibrate-single-row",
        ["calibrate", "{tmp}/d.csv"],
        ["two rows"],
        _write("d.csv", "phi,lambda_mm\n0.1,8\n"),
    ),
    (
        "calibrate-binary",
        ["calibrate", "{tmp}/d.csv"],
        ["d.csv", "not a CSV"],
        _write("d.csv", BINARY),
    ),
    ("calibrate-directory", ["calibrate", "{tmp}/d"], ["d", "directory"], _mkdir("d")),
    # commands and options that do not exist
    ("unknown-command", ["simulate"], ["simulate"], None),
    ("config-unknown-preset", ["config", "--preset", "coarse"], ["coarse"], None),
]

# the cases that go through the installed ``fingers`` script too (a subprocess)
SCRIPT_CASES = {"run-width-inf", "run-seed-huge", "calibrate-binary"}


def _listing(root: Path) -> dict[str, int]:
    return (
        {str(p.relative_to(root)): p.stat().st_size for p in root.rglob("*")}
        if root.exists()
        else {}
    )


def _fill(args, tmp, good):
    return [a.replace("{tmp}", str(tmp)).replace("{good}", str(good)) for a in args]


def fingers_script() -> str:
    """The ``fingers`` console script installed next to the running interpreter."""
    script = shutil.which("fingers", path=str(Path(sys.executable).parent))
    assert script is not None, "no fingers script next to " + sys.executable
    return script


def _check(code, err, out, words, tmp, before, good, good_before):
    text = (out + err).strip()
    lines = text.splitlines()
    assert code == 2, text
    assert 1 <= len(lines) <= 3, text
    assert "Traceback" not in text
    for word in words:
        assert word in text, (word, text)
    assert _listing(tmp) == before, "left behind: " + str(set(_listing(tmp)) - set(before))
    assert _listing(good) == good_before


def test_the_corpus_is_large_and_covers_every_command():
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)
    commands = {c[1][0] if c[1][0] != "figure" else " ".join(c[1][:2]) for c in CASES}
    assert commands >= cli_commands()  # and an unknown command


@pytest.mark.parametrize(("name", "args", "words", "setup"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_exits_2_with_a_short_message_and_leaves_nothing(
    name, args, words, setup, good_run, tmp_path, monkeypatch, capsys
):
    work = tmp_path / "work"
    work.mkdir()
    if setup is not None:
        setup(work, good_run)
    monkeypatch.chdir(work)  # so that default outputs (runs/...) would show up here
    before = _listing(work)
    good_before = _listing(good_run)
    argv = _fill(args, work, good_run)
    try:
        main(argv)
        code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 1
    captured = capsys.readouterr()
    _check(code, captured.err, captured.out, words, work, before, good_run, good_before)
    if name in SCRIPT_CASES:
        done = subprocess.run(
            [fingers_script(), *argv],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "COLUMNS": "100"},
        )
        _check(
            done.returncode, done.stderr, done.stdout, words, work, before, good_run, good_before
        )


def test_a_run_that_fails_while_it_is_set_up_leaves_no_directory(tmp_path, monkeypatch, capsys):
    """What fails after the checks (here the run file's creation: a full disc) takes the
    directories it made with it, and is one line with exit code 2."""
    from frictional_fingers import storage

    def full_disc(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(storage.RunWriter, "create", full_disc)
    with pytest.raises(SystemExit) as stop:
        main(["run", *SMALL, "--out", str(tmp_path / "a" / "b"), "-q"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and "No space left" in err
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "kept").mkdir()  # a directory that was there stays, without a stray file
    with pytest.raises(SystemExit):
        main(["run", *SMALL, "--out", str(tmp_path / "kept"), "-q"])
    assert [p.name for p in tmp_path.iterdir()] == ["kept"]
    assert list((tmp_path / "kept").iterdir()) == []


def test_the_memory_estimate_refuses_what_this_machine_cannot_hold(monkeypatch, tmp_path, capsys):
    """The estimate counts every per-cell array (about 60 bytes a cell: the state's
    field, air and flags, the run file's reference, a checkpoint's copies, a snapshot's
    work), so a machine of 10 MiB refuses the default 100 mm cell (140,625 cells, about
    8 MiB of them alone) and says what it would need; where the system does not say
    how much memory it has, nothing is refused."""
    from frictional_fingers import config as cfg

    default = cfg.Config.build()
    parts = cfg.memory_estimate(default)
    cells = (100 / default.numerics.grid_mm) ** 2
    assert parts["domain.width_mm, domain.height_mm"] == pytest.approx(cells * cfg.BYTES_PER_CELL)
    assert cfg.BYTES_PER_CELL >= 8 + 8 + 1 + 8  # at least the state and the reference
    monkeypatch.setattr(cfg, "machine_memory", lambda: 10 * 2**20)
    with pytest.raises(SystemExit) as stop:
        main(["run", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and len(err.splitlines()) == 1
    assert "domain.width_mm, domain.height_mm = 100 x 100 mm" in err
    assert "more than this machine has (10 MiB)" in err and not (tmp_path / "r").exists()
    assert cfg.Config.build(**{"domain.width_mm": 30, "domain.height_mm": 30})  # 4 MiB: fits
    monkeypatch.setattr(cfg, "machine_memory", lambda: None)
    assert cfg.Config.build(**{"domain.width_mm": 1e6, "domain.height_mm": 1e6})
