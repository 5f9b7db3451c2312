"""The `fingers` command as a user runs it: outputs, errors and exit codes."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import processes
from frictional_fingers.cli import main

SMALL = ["--width", "30", "--height", "30"]


def run_cli(args, capsys):
    """Call the CLI in-process; returns (exit code, stdout, stderr)."""
    try:
        main(args)
        code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 1
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_writes_summary_and_pattern(tmp_path, capsys):
    code, out, _ = run_cli(
        ["run", "--phi", "0.3", "--seed", "2", *SMALL, "--out", str(tmp_path / "r")], capsys
    )
    assert code == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    keys = {
        "phi",
        "seed",
        "width_mm",
        "height_mm",
        "steps",
        "nodes",
        "air_area_mm2",
        "perimeter_mm",
        "lambda_mm",
        "lambda_theory_mm",
        "mass_initial",
        "mass_final",
        "mass_relative_drift",
        "wall_s",
        "steps_per_s",
        "stop_reason",
        "version",
    }
    assert keys <= summary.keys()
    assert summary["phi"] == 0.3 and summary["seed"] == 2 and summary["width_mm"] == 30
    assert summary["mass_relative_drift"] < 1e-9
    # radial in 30 mm: the fronts fill the cell, piled up at its walls, before the air
    # reaches one (edge_stop "air"), so no segment can move at the end (step 10443)
    assert summary["stop_reason"] == "all_stagnant"
    png = (tmp_path / "r" / "pattern.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert "Lambda" in out
    from frictional_fingers.cli import STOPS
    from frictional_fingers.kernels.state import STOP_NAMES

    assert set(STOP_NAMES.values()) == set(STOPS)
    assert (
        f"stopped    {summary['stop_reason']} ({STOPS[summary['stop_reason']]}) after "
        f"{summary['steps']} steps" in out
    )
    assert "pockets_most" in summary and summary["pockets_most"] >= summary["pockets"]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--phi", "1.5"], ["phi", "1.5", "< 1"]),
        (["--phi", "0"], ["phi", "> 0"]),
        (["--seed", "-1"], ["seed", ">= 0"]),
        (["--width", "3"], ["width_mm", "3"]),
        (["--height", "-5"], ["height_mm", "> 0"]),
        (["--max-steps", "-2"], ["max_steps", ">= 0"]),
        (["--bogus"], ["--bogus"]),
        (["--set", "nope=1"], ["nope", "unknown"]),
        (["--set", "numerics.sector_deg=400"], ["sector_deg", "<= 360"]),
        (["--phi", "abc"], ["phi", "abc"]),
    ],
)
def test_bad_input_is_one_line_exit_2(args, words, tmp_path, capsys):
    code, _, err = run_cli(["run", *args, "--out", str(tmp_path / "x")], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], lines[0]


def test_theory_json_matches_table(capsys):
    code, out, _ = run_cli(["theory", "--phi", "0.1,0.3", "--json"], capsys)
    assert code == 0
    rows = json.loads(out)
    assert [r["phi"] for r in rows] == [0.1, 0.3]
    assert rows[1]["lambda_mm"] == pytest.approx(5.34, abs=0.005)
    assert set(rows[0]) == {"phi", "chi", "lambda_mm", "Lt_mm", "R_mm"}


def test_theory_rejects_bad_phi(capsys):
    code, _, err = run_cli(["theory", "--phi", "1.2"], capsys)
    assert code == 2 and "0 < phi < 1" in err


def test_config_prints_a_loadable_default(tmp_path, capsys):
    code, out, _ = run_cli(["config"], capsys)
    assert code == 0
    path = tmp_path / "run.toml"
    path.write_text(out.replace("phi = 0.3", "phi = 0.2"))
    code, _, _ = run_cli(
        [
            "run",
            "--config",
            str(path),
            "--max-steps",
            "50",
            "--out",
            str(tmp_path / "r"),
            "--quiet",
        ],
        capsys,
    )
    assert code == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["phi"] == 0.2 and summary["steps"] == 50


def test_option_overrides_config_file(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("phi = 0.2\n[limits]\nmax_steps = 30\n")
    code, _, _ = run_cli(
        ["run", "--config", str(path), "--phi", "0.4", "--out", str(tmp_path / "r"), "-q"], capsys
    )
    assert code == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["phi"] == 0.4 and summary["steps"] == 30


def test_preset_under_set_and_options(tmp_path, capsys):
    from frictional_fingers import open_run

    code, _, _ = run_cli(
        [
            "run",
            "--preset",
            "fine",
            "--set",
            "numerics.stretch_start_mm=0.8",
            "--phi",
            "0.4",
            "--width",
            "30",
            "--height",
            "30",
            "--max-steps",
            "20",
            "--out",
            str(tmp_path / "r"),
            "-q",
        ],
        capsys,
    )
    assert code == 0
    numerics = open_run(tmp_path / "r").config.numerics
    assert (numerics.node_spacing_mm, numerics.stretch_start_mm) == (0.2, 0.8)
    code, _, err = run_cli(["run", "--preset", "coarse"], capsys)
    assert code == 2 and "--preset" in err and "fine" in err


def test_config_prints_a_preset(capsys):
    code, out, _ = run_cli(["config", "--preset", "fine"], capsys)
    from frictional_fingers import Config

    assert code == 0 and Config.from_toml(out) == Config.build(preset="fine")


def test_fig9_reuses_a_run_only_of_the_same_config(tmp_path):
    from frictional_fingers import Config, storage
    from frictional_fingers.sweep import finish_run

    config = Config.build(**{"domain.width_mm": 30, "domain.height_mm": 30, "limits.max_steps": 20})
    run_file = tmp_path / "r" / "run.h5"
    first = finish_run(config, tmp_path / "r")
    written = run_file.stat().st_mtime_ns
    assert finish_run(config, tmp_path / "r") == first  # the finished run, not a new one
    assert run_file.stat().st_mtime_ns == written
    fine = config.replace(preset="fine")
    assert finish_run(fine, tmp_path / "r")["steps"] == 20
    assert storage.open_run(tmp_path / "r").config == fine


def test_sweep_redoes_a_run_another_package_version_wrote(tmp_path):
    import h5py

    from frictional_fingers import Config, __version__, storage
    from frictional_fingers.sweep import finish_run

    config = Config.build(**{"domain.width_mm": 30, "domain.height_mm": 30, "limits.max_steps": 20})
    run_file = tmp_path / "r" / "run.h5"
    finish_run(config, tmp_path / "r")
    with h5py.File(run_file, "r+") as f:
        f.attrs["package_version"] = "0.0.1"
    finish_run(config, tmp_path / "r")
    # the run was done again by this version, not taken from the old file
    assert storage.open_run(run_file).attrs["package_version"] == __version__


def test_bad_config_file_key(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text("[noise]\namplitude = 2\n")
    code, _, err = run_cli(["run", "--config", str(path), "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "noise.amplitude" in err and "< 1" in err


def test_existing_run_needs_force(tmp_path, capsys):
    args = ["run", *SMALL, "--max-steps", "20", "--out", str(tmp_path / "r"), "-q"]
    assert run_cli(args, capsys)[0] == 0
    code, _, err = run_cli(args, capsys)
    assert code == 2 and "resume" in err
    assert run_cli([*args, "--force"], capsys)[0] == 0


def fingers_script() -> str:
    """The installed ``fingers`` console script: the one next to this interpreter (the
    virtualenv's bin/), not whatever ``fingers`` comes first on PATH."""
    script = shutil.which("fingers", path=str(Path(sys.executable).parent))
    assert script is not None, f"no fingers script installed next to {sys.executable}"
    return script


def test_console_script_entry_point(tmp_path):
    """`fingers` as installed (the plain pip route) runs and exits 2 on bad input."""
    from frictional_fingers import __version__

    exe = [fingers_script()]
    version = subprocess.run([*exe, "--version"], capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and version.stdout.strip() == f"fingers, version {__version__}"
    ok = subprocess.run(
        [*exe, "theory", "--phi", "0.3"], capture_output=True, text=True, timeout=120
    )
    assert ok.returncode == 0 and "5.340" in ok.stdout
    bad = subprocess.run(
        [*exe, "run", "--phi", "2"], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.startswith("fingers: error: phi = 2") and list(tmp_path.iterdir()) == []


# -- the commands' other paths ---------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A finished 30 mm run with snapshots (every 100 steps and 1 % of the area of air)."""
    out = tmp_path_factory.mktemp("cli") / "r"
    main(
        [
            "run",
            *SMALL,
            "--max-steps",
            "500",
            "--set",
            "output.snapshot_every_steps=100",
            "--out",
            str(out),
            "-q",
        ]
    )
    return out


def test_plot_chosen_snapshots_and_an_index_out_of_range(small_run, tmp_path, capsys):
    code, out, _ = run_cli(
        ["plot", str(small_run), "--snapshots", "0,-1", "--out", str(tmp_path)], capsys
    )
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "lambda.png",
        "pressure.png",
        "snapshots.png",
    ]
    assert out.split() == [str(tmp_path / f"{n}.png") for n in ("snapshots", "pressure", "lambda")]
    from frictional_fingers import open_run

    n = len(open_run(small_run).snapshot_info)
    assert n >= 6  # every 100 steps and every 1 % of the cell's area of air
    code, out, err = run_cli(
        ["plot", str(small_run), "--snapshots", f"1,{n}", "--out", str(tmp_path / "x")], capsys
    )
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"fingers: error: --snapshots {n}: the run has {n} snapshots (0 to {n - 1})"
    ]
    assert not (tmp_path / "x").exists()


def test_movie_of_a_run_and_of_a_run_without_snapshots(small_run, tmp_path, capsys):
    import h5py

    code, out, _ = run_cli(
        ["movie", str(small_run), "--gif", "--fps", "5", "--out", str(tmp_path / "m.gif")], capsys
    )
    from frictional_fingers import open_run

    n = len(open_run(small_run).snapshot_info)
    assert code == 0 and out.strip() == f"{tmp_path / 'm.gif'}  ({n} frames)"
    assert (tmp_path / "m.gif").read_bytes()[:6] == b"GIF89a"
    bare = tmp_path / "bare"
    shutil.copytree(small_run, bare)
    with h5py.File(bare / "run.h5", "r+") as f:
        for name in list(f["snapshots"]):
            del f["snapshots"][name]
    code, out, err = run_cli(["movie", str(bare)], capsys)
    assert code == 2 and err.splitlines() == [
        f"fingers: error: {bare}: the run file has no snapshots"
    ]
    assert sorted(p.name for p in bare.iterdir()) == sorted(p.name for p in small_run.iterdir())


def test_table_json(tmp_path, capsys):
    from frictional_fingers.sweep import write_results

    rows = [
        {
            "run": f"r{k}",
            "status": "done",
            "phi": "0.3",
            "lambda_mm": lam,
            "lambda_theory_mm": "5.0",
            "finger_tips": "4",
            "pockets": "1",
            "air_area_mm2": "450",
            "width_mm": "30",
            "height_mm": "30",
            "steps_per_s": "1000",
            "stop_reason": "all_stagnant",
            "overrides": "{}",
        }
        for k, lam in enumerate(["5.0", "6.0"])
    ]
    write_results(
        tmp_path, [*rows, {"run": "r2", "status": "failed", "phi": "0.3", "overrides": "{}"}]
    )
    code, out, _ = run_cli(["table", str(tmp_path), "--json"], capsys)
    assert code == 0
    (entry,) = json.loads(out)
    assert entry["setting"] == "base" and entry["phi"] == 0.3 and entry["n"] == 2
    assert entry["lambda_mm"] == pytest.approx(5.5) and entry["lambda_ratio"] == pytest.approx(1.1)
    assert entry["failed"] == 1 and entry["stops"] == {"all_stagnant": 2}
    assert entry["air_share"] == pytest.approx(0.5)


def test_theory_with_another_a(capsys):
    from frictional_fingers.theory import characteristic_length

    code, out, _ = run_cli(["theory", "--phi", "0.3", "--a-mm2", "2.0", "--json"], capsys)
    assert code == 0
    row = json.loads(out)
    assert row["lambda_mm"] == pytest.approx(float(characteristic_length(0.3, 2.0)), rel=1e-12)
    # Lambda = 2 sqrt(A) chi: a quarter of A, half of Lambda
    code, out, _ = run_cli(["theory", "--phi", "0.3", "--a-mm2", "0.5", "--json"], capsys)
    assert json.loads(out)["lambda_mm"] == pytest.approx(row["lambda_mm"] / 2, rel=1e-12)
    code, out, _ = run_cli(["theory", "--phi", "0.3", "--a-mm2", "2.0"], capsys)
    assert code == 0 and f"{row['lambda_mm']:10.3f}" in out.splitlines()[1]


def test_sweep_exits_nonzero_when_a_run_fails(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "phi0.3-s00").write_text("a file where the first run's directory goes\n")
    code, text, _ = run_cli(
        ["sweep", *SMALL, "--max-steps", "30", "--seeds", "2", "--workers", "1", "--out", str(out)],
        capsys,
    )
    assert code == 1
    assert "phi0.3-s00: failed" in text and "1 done, 1 failed" in text
    from frictional_fingers.sweep import read_results

    assert [r["status"] for r in read_results(out)] == ["failed", "done"]


def test_calibrate_refuses_bad_rows(tmp_path, capsys):
    path = tmp_path / "data.csv"
    for rows, words in (
        ("0.1,8\n0.3,?\n", "must be numbers"),
        ("0.1,8\n1.2,4\n", "phi = 1.2 outside the allowed range 0 < phi < 1"),
        ("0.1,8\n0.3,-4\n", "lambda_mm = -4 outside the allowed range"),
        ("0.1,8\n", "need at least two rows"),
    ):
        path.write_text("phi,lambda_mm\n" + rows)
        code, out, err = run_cli(["calibrate", str(path)], capsys)
        assert code == 2 and out == "" and len(err.splitlines()) == 1, err
        assert words in err
    path.write_text("phi,lambda_mm\n0.1,8\n0.3,5\n")
    assert run_cli(["calibrate", str(path)], capsys)[0] == 0


def test_version(capsys):
    from frictional_fingers import __version__

    code, out, err = run_cli(["--version"], capsys)
    assert code == 0 and out == f"fingers, version {__version__}\n" and err == ""


def test_sigint_during_run_exits_130_and_resume_finishes_it(tmp_path):
    """The real command: SIGINT a second into the stepping writes a checkpoint and exits
    128 + 2; `fingers resume` then runs the rest. A 100 mm cell: over 10^5 steps, a few
    seconds even at the fastest."""
    import signal
    import time

    out = tmp_path / "r"
    proc = processes.start(
        [fingers_script(), "run", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 600  # a cold numba cache compiles for minutes
        while not (out / "run.h5").exists() and proc.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:  # a run still going (the test failed) is killed
        processes.stop(proc)
    assert proc.returncode == 130, stderr
    assert stderr.strip() == f"fingers: stopped by signal 2; resume with: fingers resume {out}"
    assert not (out / "summary.json").exists()
    done = processes.run([fingers_script(), "resume", str(out), "-q"], timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "all_stagnant" and summary["steps"] > 10**5
