"""The session's check that nothing is left behind (``conftest._nothing_left_behind``)
finds what it looks for: a process still running that the session started,
reparented or not, and a file written into the tree outside its caches."""

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

import leaks
import processes

pytestmark = pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")

SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]


def _pids(found):
    return {int(line.split(":", 1)[0]) for line in found}


def _gone(mark, timeout=10.0):
    deadline = time.monotonic() + timeout
    while leaks.marked_processes(mark) and time.monotonic() < deadline:
        time.sleep(0.05)
    return leaks.marked_processes(mark) == []


def test_a_process_the_session_started_is_found_until_it_is_stopped():
    mark = f"LEAKS_TEST={uuid.uuid4().hex}"
    name, value = mark.split("=")
    proc = processes.start(SLEEPER, env={**os.environ, name: value})
    try:
        assert _pids(leaks.marked_processes(mark)) == {proc.pid}
    finally:
        processes.stop(proc)
    assert proc.returncode == -signal.SIGKILL
    assert _gone(mark)


def test_a_reparented_grandchild_is_found_and_killed_with_its_group():
    """A command that started a process and ended: the orphan still carries
    the mark, and stopping the command's group (its leader not yet reaped)
    ends it."""
    mark = f"LEAKS_TEST={uuid.uuid4().hex}"
    name, value = mark.split("=")
    script = f"import subprocess; print(subprocess.Popen({SLEEPER!r}).pid)"
    proc = processes.start(
        [sys.executable, "-c", script],
        env={**os.environ, name: value},
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        orphan = int(proc.stdout.readline())
        deadline = time.monotonic() + 30
        while not processes._exited(proc) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert processes._exited(proc)
        assert _pids(leaks.marked_processes(mark)) == {orphan}
    finally:
        processes.stop(proc)
    assert _gone(mark)


def test_a_new_file_in_the_tree_is_found_and_caches_are_not(tmp_path):
    root = tmp_path / "tree"
    for path in (
        "src/pkg/mod.py",
        "src/pkg/__pycache__/mod.cpython-311.pyc",
        ".hypothesis/examples/x",
        "venv/lib/site.py",
        "benchmarks/.profile-cache/step_drivers_1.py",
        "benchmarks/run.py",
    ):
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text("x")
    (root / "venv" / "pyvenv.cfg").write_text("home = /usr\n")
    before = leaks.tree_files(root)
    assert before == {"src/pkg/mod.py", "benchmarks/run.py"}
    for path in ("src/pkg/__pycache__/mod.nbi", "runs/r/run.h5", "docs/out.png"):
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text("x")
    assert leaks.tree_files(root) - before == {"runs/r/run.h5", "docs/out.png"}
