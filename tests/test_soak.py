"""The soak as a slow test: seeded runs over phi and the geometries, each checked.

``python benchmarks/soak.py --runs 200 --size 70`` is the full soak (about a
minute on two cores); this runs its first 40 configurations on 40 mm with
the same checks (no self-crossing, exact mass, a stated end within a bounded
step count), so that ``pytest -m slow`` keeps the soak from rotting.
"""

import importlib.util
from pathlib import Path

import pytest

SOAK = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"


def _soak():
    spec = importlib.util.spec_from_file_location("soak", SOAK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_forty_seeded_runs_end_cleanly():
    soak = _soak()
    rows = [soak.check_run(settings) for settings in soak.soak_configs(40, 40.0)]
    assert {r["domain.geometry"] for r in rows} == set(soak.GEOMETRIES)
    assert [r for r in rows if r["problems"]] == []
