"""What a test session can leave behind: processes it started that still run,
and files it wrote into the source tree (``conftest._nothing_left_behind``
fails the session on either)."""

from __future__ import annotations

import os
from pathlib import Path

# what the suite may write into the tree: caches, each where its tool keeps it
# (all git-ignored): numba's beside the sources it compiles and CPython's bytecode
# (__pycache__), pytest's and hypothesis's state, the linters', and the benchmark
# scripts' copies of the 0.4.0 sources and of their drivers with numba's caches
CACHES = {"__pycache__", ".pytest_cache", ".hypothesis", ".mypy_cache", ".ruff_cache"}
BENCHMARK_CACHES = (".baseline-", ".profile-cache")


def skipped(parent: Path, name: str) -> bool:
    """Directories the tree listing does not enter: git's, virtual
    environments and caches."""
    if name == ".git" or name in CACHES or name.endswith(".egg-info"):
        return True
    if parent.name == "benchmarks" and name.startswith(BENCHMARK_CACHES):
        return True
    return (parent / name / "pyvenv.cfg").exists()


def tree_files(root: Path) -> set[str]:
    """The files under ``root`` outside the skipped directories, relative."""
    found = set()
    for path, dirs, files in os.walk(root):
        here = Path(path)
        dirs[:] = [d for d in dirs if not skipped(here, d)]
        found.update(str((here / f).relative_to(root)) for f in files)
    return found


# the helpers multiprocessing starts for this process (dask's local clusters use it),
# which end with it
HELPERS = (b"multiprocessing.resource_tracker", b"multiprocessing.forkserver")


def marked_processes(mark: str) -> list[str]:
    """The processes (other than this one and its multiprocessing helpers)
    whose environment holds ``mark``: those this session started and theirs,
    reparented or not. Their PID and command line."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes()
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
            stat = Path(f"/proc/{pid}/stat").read_bytes()
        except OSError:  # ended meanwhile, or not ours to read
            continue
        parent = int(stat.rsplit(b")", 1)[1].split()[1])  # after the command's name
        if parent == os.getpid() and any(helper in cmdline for helper in HELPERS):
            continue
        if mark.encode() in environ.split(b"\0"):
            command = cmdline.replace(b"\0", b" ").decode(errors="replace")
            found.append(f"{pid}: {command[:200]}")
    return found
