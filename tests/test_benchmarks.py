"""The benchmark scripts run (their --quick versions), so that the harness cannot rot silently.

Each run takes 10-40 s with warm numba caches. The first run against 0.4.0
after a fresh clone extracts its source and compiles it into its own numba
cache (benchmarks/.baseline-0.4.0/), which takes a few minutes once: that
test is marked slow (``pytest -m slow``).
"""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

import processes

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
CASES = ("default", "fine", "experiment", "chain-1k", "chain-5k", "chain-20k")


def _baseline_problem() -> str | None:
    spec = importlib.util.spec_from_file_location("ff_bench_baseline", BENCH / "baseline.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.baseline_problem()


NO_BASELINE = _baseline_problem()


def _run(script: str, *args: str) -> str:
    proc = processes.run(
        [sys.executable, str(BENCH / script), *args], cwd=BENCH.parent, timeout=900
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


def _rows(out: str) -> dict[str, str]:
    """The rows of the steps/s table, by case."""
    table = out.split("== steps/s")[1].split("\n\n")[0]
    return {line.split()[0]: line for line in table.splitlines()[2:] if line.strip()}


@pytest.mark.slow  # a fresh clone compiles 0.4.0's kernels first: minutes
@pytest.mark.skipif(NO_BASELINE is not None, reason=f"no 0.4.0 baseline: {NO_BASELINE}")
def test_run_benchmarks_quick_against_0_4_0(tmp_path):
    out = _run("run_benchmarks.py", "--quick", "--json", str(tmp_path / "r.json"))
    assert ".baseline-0.4.0/src/frictional_fingers/__init__.py" in out  # 0.4.0 imported
    assert "current/0.4.0" in out
    rows = _rows(out)
    assert set(rows) == set(CASES)
    assert not any("RUNS DIFFER" in row for row in rows.values())
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["versions"] == ["0.4.0", "current"]
    for case in CASES:
        assert res["cases"][case]["ratio"]["median"] > 0
    assert "default" in out.split("== late vs early")[1]


def test_run_benchmarks_quick_current_only():
    out = _run("run_benchmarks.py", "--quick", "--current-only")
    assert set(_rows(out)) == set(CASES)
    assert "current/0.4.0" not in out


def test_profile_step_quick(tmp_path):
    out = _run("profile_step.py", "--quick", "--json", str(tmp_path / "p.json"))
    for part in (
        "links.pick",
        "links.update_geometry",
        "links.search_link",
        "links.evaluate_node",
        "remainder",
        "move.step, whole",
    ):
        assert part in out
    points = json.loads((tmp_path / "p.json").read_text())["points"]
    assert [p["steps"] for p in points] == [500, 2000]
    for p in points:
        assert p["step_us"] > 0 and p["timed_steps"] > 0
        assert all(q["us"] > 0 and q["calls_per_step"] >= 1 for q in p["parts"].values())
