"""Shared test set-up: headless matplotlib, strict floating point, a seeded rng,
and a check that the suite leaves no process running and no new file in the
source tree."""

import time
import uuid
from pathlib import Path

import numpy as np
import pytest

import leaks

ROOT = Path(__file__).resolve().parent.parent  # the source tree
# the variable marking the processes this session started (their environment
# inherits it), and how long they may take to end once the suite is done, s
SESSION_MARK = "FRICTIONAL_FINGERS_TEST_SESSION"
ENDING_S = 30.0

_environment = pytest.MonkeyPatch()


def pytest_configure(config):
    # before any test module imports matplotlib; undone when the session ends
    _environment.setenv("MPLBACKEND", "Agg")


def pytest_unconfigure(config):
    _environment.undo()


@pytest.fixture(scope="session", autouse=True)
def _nothing_left_behind():
    """Fail the session if a process it started still runs once the tests are
    done (after ``ENDING_S`` for them to end), or if it wrote a file into the
    source tree outside its caches (tests write into ``tmp_path``). Processes
    are found by a variable their environment inherits (Linux: /proc)."""
    before = leaks.tree_files(ROOT)
    mark = f"{SESSION_MARK}={uuid.uuid4().hex}"
    with pytest.MonkeyPatch.context() as env:
        env.setenv(*mark.split("=", 1))
        yield
    problems = []
    if Path("/proc/self/environ").exists():
        deadline = time.monotonic() + ENDING_S
        while (left := leaks.marked_processes(mark)) and time.monotonic() < deadline:
            time.sleep(0.2)
        if left:
            problems.append("processes the tests started still run:\n  " + "\n  ".join(left))
    new = sorted(leaks.tree_files(ROOT) - before)
    if new:
        problems.append(f"the tests wrote files into {ROOT}:\n  " + "\n  ".join(new[:20]))
    if problems:
        pytest.fail("\n".join(problems), pytrace=False)


@pytest.fixture(autouse=True)
def _raise_on_floating_point_errors():
    """Turn numpy floating-point warnings (overflow, invalid, divide) into errors.

    Underflow stays ignored, as in numpy's default: it is not a warning, and
    gradual underflow is benign (hypothesis readily generates angles like
    1e-300 whose products underflow). Only numpy calls made from Python are
    affected: the numba kernels follow IEEE semantics and never consult
    numpy's error state.
    """
    with np.errstate(all="raise", under="ignore"):
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
