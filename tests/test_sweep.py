"""Sweeps: grid expansion, seeds, skip/redo, failures, and a real Dask cluster
(scheduler and workers as separate processes on loopback)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import processes
from frictional_fingers import Config, simulate
from frictional_fingers.analysis import calibrate, lambda_by_phi
from frictional_fingers.sweep import expand, read_results, run_seed, run_sweep
from frictional_fingers.theory import characteristic_length

BASE = {"domain.width_mm": 24, "domain.height_mm": 24}


def test_expand_grid_and_seeds():
    base = Config.build(**BASE)
    points = expand(base, {"phi": [0.2, 0.4], "noise.amplitude": [0.0, 0.02]}, 3, 7)
    assert len(points) == 12
    assert len({p.name for p in points}) == 12
    seeds = {p.config.seed for p in points}
    assert seeds == {run_seed(7, k) for k in range(3)}  # same seeds at every grid point
    assert {p.config.noise.amplitude for p in points} == {0.0, 0.02}
    assert run_seed(7, 0) != run_seed(8, 0)


def test_local_sweep_rows_skip_and_failures(tmp_path):
    base = Config.build(**BASE)
    points = expand(base, {"phi": [0.2, 0.4]}, 2, 0)
    rows = run_sweep(points, tmp_path, workers=2)
    assert [r["status"] for r in rows] == ["done"] * 4
    table = read_results(tmp_path)
    assert len(table) == 4 and {"run", "phi", "seed", "lambda_mm", "stop_reason"} <= set(table[0])
    # a run in a sweep equals the same run alone
    alone = simulate(points[1].config)
    assert float(table[1]["lambda_mm"]) == pytest.approx(alone.lambda_mm, rel=1e-12)
    # re-running skips finished runs (their files are untouched)
    mtime = os.path.getmtime(tmp_path / points[0].name / "run.h5")
    (tmp_path / points[3].name / "run.h5").unlink()  # a lost run is redone
    rows2 = run_sweep(points, tmp_path, workers=1)
    assert os.path.getmtime(tmp_path / points[0].name / "run.h5") == mtime
    assert (tmp_path / points[3].name / "run.h5").exists()
    assert [r["lambda_mm"] for r in rows2] == [r["lambda_mm"] for r in rows]


def test_unfinished_run_is_resumed(tmp_path):
    from frictional_fingers.runner import run_to_directory

    base = Config.build(**BASE)
    (point,) = expand(base, {"phi": [0.3]}, 1, 0)
    ref = run_to_directory(point.config, tmp_path / "ref")
    # an interrupted run: the file holds a checkpoint part way
    from frictional_fingers import Simulation
    from frictional_fingers.storage import RunWriter

    out = tmp_path / "sweep" / point.name
    out.mkdir(parents=True)
    (out / "config.toml").write_text(point.config.to_toml())
    sim = Simulation(point.config)
    writer = RunWriter(out / "run.h5")
    writer.create(sim, False, {})
    sim.step(ref["steps"] // 2)
    writer.write(sim, [], {})
    (row,) = run_sweep([point], tmp_path / "sweep", workers=1)
    assert row["status"] == "done" and row["steps"] == ref["steps"]
    assert float(row["lambda_mm"]) == pytest.approx(ref["lambda_mm"], rel=1e-12)


def test_failing_run_is_recorded_and_sweep_goes_on(tmp_path):
    base = Config.build(**BASE)
    points = expand(base, {"phi": [0.3]}, 2, 0)
    # make one run directory unwritable as a directory: a file in its place
    (tmp_path / points[0].name).write_text("not a directory")
    rows = run_sweep(points, tmp_path, workers=1)
    assert rows[0]["status"] == "failed" and rows[0]["error"]
    assert rows[1]["status"] == "done"
    assert read_results(tmp_path)[0]["status"] == "failed"


def _wait_for(path, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.exists() and path.stat().st_size > 0:
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass
        time.sleep(0.2)
    raise AssertionError(f"{path} did not appear")


@pytest.fixture
def cluster(tmp_path):
    """A `dask scheduler` and two `dask worker` processes on loopback, each
    leading a process group of its own (a worker's nanny and worker process
    share it, so that a test can kill the two together); at teardown, and if
    the cluster fails to come up, each group is asked to end and then killed."""
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    sched_file = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        processes.start(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            **quiet,
        )
    ]
    try:
        address = _wait_for(sched_file)["address"]
        workers = [
            processes.start(
                [
                    dask,
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                **quiet,
            )
            for _ in range(2)
        ]
        procs += workers
        from dask.distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        processes.stop(*procs, grace_s=20)


def test_sweep_through_scheduler_cli(cluster, tmp_path, capsys):
    from frictional_fingers.cli import main

    address, _ = cluster
    main(
        [
            "sweep",
            "--phi",
            "0.2,0.4",
            "--seeds",
            "2",
            "--width",
            "24",
            "--height",
            "24",
            "--scheduler",
            address,
            "--out",
            str(tmp_path / "s"),
            "-q",
        ]
    )
    rows = read_results(tmp_path / "s")
    assert [r["status"] for r in rows] == ["done"] * 4


def test_sweep_survives_a_killed_worker(cluster, tmp_path):
    """A worker killed while it certainly runs a task: the sweep finishes, and
    its results equal an undisturbed sweep's bit for bit."""
    from dask.distributed import Client

    address, _ = cluster
    base = Config.build(**{"domain.width_mm": 50, "domain.height_mm": 50})
    points = expand(base, {"phi": [0.15, 0.25]}, 3, 1)
    killed: list[str] = []

    def executing(dask_worker) -> list[str]:  # run on the worker (pickled by value)
        return [str(ts.key) for ts in dask_worker.state.executing]

    def kill_a_busy_worker(row, done, total):
        if killed:
            return
        with Client(address, timeout="30s") as client:
            for _ in range(200):  # until a worker is seen running a task
                busy = {a: keys for a, keys in client.run(executing).items() if keys}
                if busy:
                    break
                time.sleep(0.05)
            assert busy, "no worker ran a task to kill it in"
            worker, keys = next(iter(busy.items()))
            pid = client.run(os.getpid, workers=[worker])[worker]
        os.killpg(os.getpgid(pid), signal.SIGKILL)  # the worker and its nanny
        killed.extend(keys)

    rows = run_sweep(points, tmp_path / "killed", scheduler=address, on_result=kill_a_busy_worker)
    assert killed and all(k.startswith("run-") for k in killed)
    assert [r["status"] for r in rows] == ["done"] * 6
    undisturbed = run_sweep(points, tmp_path / "quiet", workers=1)
    timing = ("wall_s", "steps_per_s")
    for a, b in zip(rows, undisturbed, strict=True):
        sa = json.loads((tmp_path / "killed" / a["run"] / "summary.json").read_text())
        sb = json.loads((tmp_path / "quiet" / b["run"] / "summary.json").read_text())
        assert {k: v for k, v in sa.items() if k not in timing} == {
            k: v for k, v in sb.items() if k not in timing
        }


def test_calibration_recovers_known_a():
    """Synthetic data with a known A and 3% noise: the fit finds A within its
    standard error (a 2.5-sigma band: fails by chance with probability ~1%)."""
    rng = np.random.default_rng(11)
    a_true = 2.7
    phi = np.repeat([0.1, 0.2, 0.3, 0.4, 0.5], 4)
    lam = characteristic_length(phi, a_true) * (1 + 0.03 * rng.standard_normal(phi.size))
    fit = calibrate(phi, lam)
    assert fit["n"] == 20
    assert abs(fit["A_mm2"] - a_true) < 2.5 * fit["A_stderr_mm2"]
    assert fit["A_stderr_mm2"] < 0.05 * a_true
    exact = calibrate(phi, characteristic_length(phi, a_true))
    assert exact["A_mm2"] == pytest.approx(a_true, rel=1e-12)
    assert exact["A_stderr_mm2"] == pytest.approx(0.0, abs=1e-12)


def test_calibrate_cli(tmp_path, capsys):
    from frictional_fingers.cli import main

    path = tmp_path / "data.csv"
    phi = [0.1, 0.3, 0.5]
    lines = ["phi,lambda_mm,other"] + [f"{p},{characteristic_length(p, 3.0)},x" for p in phi]
    path.write_text("\n".join(lines) + "\n")
    main(["calibrate", str(path), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"slope_mm", "A_mm2", "A_stderr_mm2", "n"}
    assert out["A_mm2"] == pytest.approx(3.0, rel=1e-9) and out["n"] == 3
    path.write_text("phi,width\n0.1,3\n")
    with pytest.raises(SystemExit) as stop:
        main(["calibrate", str(path)])
    assert stop.value.code == 2


def test_lambda_by_phi_and_fig11(tmp_path, capsys):
    from frictional_fingers.cli import main

    rows = [
        {"phi": "0.2", "lambda_mm": "7.0", "status": "done"},
        {"phi": "0.2", "lambda_mm": "7.4", "status": "done"},
        {"phi": "0.4", "lambda_mm": "4.0", "status": "done"},
        {"phi": "0.4", "lambda_mm": "", "status": "failed"},
    ]
    pts = lambda_by_phi(rows)
    assert pts[0]["lambda_mm"] == pytest.approx(7.2) and pts[0]["n"] == 2
    assert pts[0]["lambda_std_mm"] == pytest.approx(np.std([7.0, 7.4], ddof=1))
    assert pts[1]["n"] == 1
    from frictional_fingers.sweep import write_results

    write_results(tmp_path, [{**r, "run": f"r{k}"} for k, r in enumerate(rows)])
    main(["figure", "fig11", str(tmp_path)])
    out = capsys.readouterr().out
    assert "fitted slope" in out and (tmp_path / "fig11.png").stat().st_size > 5000
    fit = json.loads((tmp_path / "fig11.json").read_text())
    from frictional_fingers.theory import chi

    x = chi(np.array([0.2, 0.4]))
    y = np.array([0.72, 0.40])
    assert fit["slope_cm"] == pytest.approx(float(x @ y / (x @ x)), rel=1e-9)


def test_fig11_fits_the_papers_phi_range():
    """The slope is fitted over phi = 0.1-0.5 (FIG11_FIT_PHI) when two or more
    points lie there, else over every point; the slope over every point is
    reported too."""
    from frictional_fingers.analysis import slope_through_origin
    from frictional_fingers.plotting import figure_fig11
    from frictional_fingers.theory import chi

    def point(phi, lam):
        return {"phi": phi, "lambda_mm": lam, "lambda_std_mm": 0.1}

    points = [point(0.05, 12.0), point(0.1, 10.0), point(0.3, 5.3), point(0.6, 1.9)]
    _, fit = figure_fig11(points, 3.61)
    x, y = chi(np.array([0.1, 0.3])), np.array([1.0, 0.53])
    assert fit["fit_phi"] == [0.1, 0.3]
    assert fit["slope_cm"] == pytest.approx(float(x @ y / (x @ x)), rel=1e-12)
    every = slope_through_origin(chi(np.array([0.05, 0.1, 0.3, 0.6])), [1.2, 1.0, 0.53, 0.19])
    assert fit["slope_all_cm"] == pytest.approx(every[0], rel=1e-12)
    _, outside = figure_fig11([point(0.6, 1.9), point(0.7, 1.2)], 3.61)
    assert outside["fit_phi"] == [0.6, 0.7] and outside["slope_cm"] == outside["slope_all_cm"]


def test_fig11_theory_line_uses_the_sweeps_a(tmp_path, capsys):
    from frictional_fingers.analysis import sweep_a_mm2
    from frictional_fingers.cli import main
    from frictional_fingers.sweep import write_results
    from frictional_fingers.theory import characteristic_length

    rows = [
        {
            "run": f"r{k}",
            "phi": str(phi),
            "lambda_mm": "5.0",
            "status": "done",
            "lambda_theory_mm": str(characteristic_length(phi, 2.0)),
        }
        for k, phi in enumerate([0.2, 0.4])
    ]
    assert sweep_a_mm2(rows) == pytest.approx(2.0, rel=1e-12)
    assert sweep_a_mm2([{"phi": "0.2", "lambda_mm": "5"}]) is None
    write_results(tmp_path, rows)
    main(["figure", "fig11", str(tmp_path)])
    fit = json.loads((tmp_path / "fig11.json").read_text())
    assert fit["theory_slope_cm"] == pytest.approx(2 * np.sqrt(2.0) / 10, rel=1e-12)
    rows[1]["lambda_theory_mm"] = str(characteristic_length(0.4, 3.61))
    write_results(tmp_path, rows)
    with pytest.raises(SystemExit) as stop:
        main(["figure", "fig11", str(tmp_path)])
    assert stop.value.code == 2 and "different A" in capsys.readouterr().err


def test_reproduce_passes_its_settings_to_every_run(tmp_path, capsys):
    from frictional_fingers.cli import main

    out = tmp_path / "r"
    main(
        [
            "reproduce",
            "--seeds",
            "1",
            "--set",
            "domain.width_mm=20",
            "--set",
            "domain.height_mm=20",
            "--set",
            "numerics.node_spacing_mm=0.3",
            "--out",
            str(out),
        ]
    )
    rows = read_results(out)
    assert sorted(float(r["phi"]) for r in rows) == [0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert all(r["status"] == "done" and float(r["width_mm"]) == 20 for r in rows)
    for r in rows:
        config = Config.from_toml((out / r["run"] / "config.toml").read_text())
        assert config.numerics.node_spacing_mm == 0.3
    assert (out / "fig11.png").stat().st_size > 5000 and (out / "fig9.png").stat().st_size > 5000
    printed = capsys.readouterr().out
    # the slope over the paper's phi = 0.1-0.5, and over every phi
    fit = json.loads((out / "fig11.json").read_text())
    assert fit["fit_phi"] == [0.1, 0.5] and fit["slope_all_cm"] != fit["slope_cm"]
    assert f"Fig. 11: fitted slope {fit['slope_cm']:.4f}" in printed
    assert f"over phi 0.1-0.5, {fit['slope_all_cm']:.4f} cm over every phi" in printed
    by_phi = {float(r["phi"]): r for r in rows}
    ratio = float(by_phi[0.05]["lambda_mm"]) / float(by_phi[0.05]["lambda_theory_mm"])
    assert f"Lambda / theory by phi: 0.05: {ratio:.2f}, 0.1: " in printed


def _row(phi, lam, setting, status="done", stop="edge", tips=3, pockets="", air="2500", most=""):
    return {
        "phi": str(phi),
        "lambda_mm": str(lam),
        "lambda_theory_mm": "5.0",
        "finger_tips": str(tips),
        "pockets": str(pockets),
        "pockets_most": str(most),
        "steps_per_s": "1000",
        "air_area_mm2": air,
        "width_mm": "100",
        "height_mm": "50",
        "stop_reason": stop,
        "status": status,
        "overrides": json.dumps({**setting, "phi": phi}),
    }


def test_sweep_table_groups_by_setting_and_phi():
    from frictional_fingers.analysis import sweep_table

    rows = [
        _row(0.3, 5.0, {"noise.amplitude": 0.1}, pockets=1, most=4),
        _row(0.3, 6.0, {"noise.amplitude": 0.1}, stop="all_stagnant", tips=5, air="1500", most=1),
        _row(0.3, 9.9, {"noise.amplitude": 0.1}, status="failed"),
        _row(0.5, 3.0, {}, air=""),
    ]
    first, second = sweep_table(rows)
    assert first["setting"] == "noise.amplitude=0.1" and first["phi"] == 0.3
    assert first["n"] == 2 and first["failed"] == 1
    assert first["lambda_mm"] == pytest.approx(5.5)
    assert first["lambda_std_mm"] == pytest.approx(np.std([5.0, 6.0], ddof=1))
    assert first["lambda_ratio"] == pytest.approx(1.1) and first["finger_tips"] == 4.0
    assert first["pockets"] == 1.0  # the run without a count (an older result) is left out
    assert second["pockets"] is None
    assert first["pockets_most"] == 2.5 and second["pockets_most"] is None
    assert first["air_share"] == pytest.approx((0.5 + 0.3) / 2) and second["air_share"] is None
    assert first["stops"] == {"edge": 1, "all_stagnant": 1}
    assert second["setting"] == "base" and second["n"] == 1 and second["lambda_std_mm"] == 0


def test_table_cli(tmp_path, capsys):
    from frictional_fingers.cli import main
    from frictional_fingers.sweep import write_results

    write_results(
        tmp_path,
        [{**_row(0.3, 5.0, {}), "run": "a"}, {**_row(0.3, 5.0, {}, status="failed"), "run": "b"}],
    )
    main(["table", str(tmp_path)])
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[8:11] == ["most", "air", "%"]
    assert out[1].split()[:11] == [
        "base",
        "0.3",
        "1",
        "5.00",
        "±",
        "0.00",
        "1.00",
        "3.0",
        "-",
        "-",
        "50.0",
    ]
    assert out[1].endswith("edge 1, failed 1")
    for bad in (tmp_path / "missing", tmp_path / "other.csv"):
        (tmp_path / "other.csv").write_text("a,b\n1,2\n")
        with pytest.raises(SystemExit) as stop:
            main(["table", str(bad)])
        assert stop.value.code == 2
