"""The example scripts run as a user would run them."""

import sys
from pathlib import Path

import processes

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_quickstart(tmp_path):
    out = tmp_path / "qs"
    proc = processes.run([sys.executable, str(EXAMPLES / "quickstart.py"), str(out)], timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Lambda" in proc.stdout
    for name in (
        "run.h5",
        "summary.json",
        "pattern.png",
        "snapshots.png",
        "pressure.png",
        "lambda.png",
    ):
        assert (out / name).stat().st_size > 0, name


BENCHMARK = EXAMPLES.parent / "benchmarks" / "run_benchmarks.py"


def _run_benchmarks_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_benchmarks", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_benchmark_runs_the_default_run_with_a_setting():
    from frictional_fingers import Config, simulate

    bench = _run_benchmarks_module()
    small = {"domain.width_mm": 30.0, "domain.height_mm": 30.0}
    res = bench.bench_default(1, settings=small)
    assert res["steps"] == simulate(Config.build(**small)).summary["steps"]  # the setting applied
    assert bench.bench_default(1, max_steps=300, settings=small)["stop_reason"] == "max_steps"


def test_the_benchmark_refuses_a_bad_setting_naming_it():
    proc = processes.run(
        [sys.executable, str(BENCHMARK), "--set", "numerics.mobile_nodes=4"], timeout=120
    )
    assert proc.returncode == 2
    assert "numerics.mobile_nodes = 4" in proc.stderr and "odd" in proc.stderr


def test_every_image_the_docs_show_is_in_the_repository():
    """README.md and docs/*.md show images by relative paths ![...](path); each
    must exist (images are renamed as the defaults change)."""
    import re

    root = EXAMPLES.parent
    pages = [
        root / "README.md",
        *sorted((root / "docs").glob("*.md")),
        root / "benchmarks" / "README.md",
    ]
    shown = 0
    for page in pages:
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", page.read_text()):
            assert (page.parent / target).is_file(), f"{page.name}: {target}"
            shown += 1
    assert shown >= 20  # the pages do show images: the pattern above finds them
