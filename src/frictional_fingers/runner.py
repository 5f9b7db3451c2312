"""Running a simulation into a run directory: the run file's observers, signals,
and the final summary, pattern and run file.

The observers (:mod:`.observers`: snapshots, checkpoints, the progress bar)
watch the Simulation at the moments each says it is due; the physics never
knows about them.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from .config import Config
from .kernels.state import C_STEP
from .observers import WALL_CHECK_STEPS, Checkpoints, Observer, Progress, Snapshots
from .simulation import Simulation
from .storage import RUN_FILE, DamagedCheckpoint, RunData, RunFileError, RunWriter, open_run

LOCK_FILE = ".lock"
# a lock file without a PID in it (its writer died between creating and writing it)
# is taken for stale once it is this old, s
LOCK_EMPTY_STALE_S = 10.0


class Interrupted(Exception):
    """The run was stopped by SIGINT/SIGTERM after writing a checkpoint."""

    def __init__(self, signum: int, directory: Path):
        self.signum = signum
        self.directory = directory
        super().__init__(f"stopped by signal {signum}; resume with: fingers resume {directory}")


class RunLocked(RunFileError):
    """Another live process runs into the same run directory."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _lock(out: Path) -> Path:
    """Create ``out/.lock`` holding this process's PID (O_EXCL, so of two processes
    one wins); a lock whose PID is not alive is stale and taken over. Raises
    RunLocked if a live process holds it."""
    path = out / LOCK_FILE
    for _ in range(3):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                text = path.read_text().strip()
                age = max(0.0, time.time() - path.stat().st_mtime)
            except FileNotFoundError:  # released meanwhile: try again
                continue
            pid = int(text) if text.isdigit() else None
            if pid is None and age < LOCK_EMPTY_STALE_S:
                raise RunLocked(
                    f"{out}: in use by another process (its lock {path} is being written)"
                ) from None
            if pid is not None and _pid_alive(pid):
                raise RunLocked(
                    f"{out}: in use by another process (PID {pid}, lock file "
                    f"{path}; remove it if that process is not this run)"
                ) from None
            path.unlink(missing_ok=True)  # stale: its process has ended
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        return path
    raise RunLocked(f"{out}: in use by another process (lock file {path})")


def _unlock(lock: Path) -> None:
    """Remove ``lock`` if it is still this process's."""
    try:
        if lock.read_text().strip() == str(os.getpid()):
            lock.unlink()
    except OSError:  # removed with a refused run's directory, or not readable
        pass


@contextmanager
def _catch_signals() -> Iterator[list[int]]:
    """Record SIGINT/SIGTERM instead of dying, so the loop can checkpoint."""
    caught: list[int] = []

    def handler(signum, frame):
        caught.append(signum)

    if threading.current_thread() is not threading.main_thread():
        yield caught  # e.g. a Dask worker thread: the worker handles signals
        return
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _snapshots(
    config: Config, writer: RunWriter, state: dict[str, float] | None = None
) -> Snapshots:
    out = config.output
    d = config.domain
    every_air = out.snapshot_every_air_mm2 or 0.01 * d.width_mm * d.height_mm
    return Snapshots(writer, every_air, out.snapshot_every_steps, state)


def run_to_directory(config: Config, out: Path, quiet: bool = True) -> dict[str, Any]:
    """Run ``config`` from the start into ``out`` (run.h5, summary.json, pattern.png).

    ``out/.lock`` holds the PID of the process running into ``out`` while it
    runs: a second process refuses (RunLocked) and leaves the directory as it is."""
    out = Path(out)
    sim = Simulation(config)  # what the config can make fail, before anything is written
    made = _first_missing(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except BaseException:
        if made is not None:
            shutil.rmtree(made, ignore_errors=True)
        raise
    lock = _lock(out)  # refused: nothing of the other run's is touched
    try:
        new_files = [p for p in (out / "config.toml", out / RUN_FILE) if not p.exists()]
        try:
            (out / "config.toml").write_text(config.to_toml())
            writer = RunWriter(out / RUN_FILE)
            snapshots = _snapshots(config, writer)
            snapshots.start(sim)
            writer.create(sim, True, snapshots.state())
        except BaseException:  # a refused run leaves nothing behind
            if made is not None:
                shutil.rmtree(made, ignore_errors=True)
            else:
                for path in (*new_files, out / (RUN_FILE + ".tmp")):
                    with suppress(OSError):  # out is no directory (a file in its place)
                        path.unlink(missing_ok=True)
            raise
        return _drive(sim, snapshots, writer, out, quiet)
    finally:
        _unlock(lock)


def _first_missing(path: Path) -> Path | None:
    """The outermost of ``path`` and its parents that does not exist yet (None if
    ``path`` exists): what making ``path`` creates."""
    missing = None
    for p in (path, *path.parents):
        if p.exists() or p.is_symlink():
            break
        missing = p
    return missing


def resume_directory(out: Path, quiet: bool = True, from_previous: bool = False) -> dict[str, Any]:
    """Continue the run in ``out`` from its last checkpoint.

    Parameters
    ----------
    out : path
        The run directory.
    quiet : bool
        No progress bar.
    from_previous : bool
        Resume from the checkpoint before the last instead (when the last is
        damaged): the run file is first cut back to it
        (:meth:`.RunWriter.roll_back`), dropping the last checkpoint and the
        series rows and snapshots written after the previous one; the run
        then does that stretch again, with the same result.

    Returns
    -------
    dict
        The finished run's summary.

    Raises
    ------
    RunFileError
        A damaged last checkpoint says so in one line, and whether the
        previous one is intact and how to resume from it
        (:func:`damaged_checkpoint`); nothing is written.
    """
    out = Path(out)
    lock = _lock(out) if out.is_dir() else None
    try:
        data = open_run(out)
        writer = RunWriter(data.path)
        if from_previous:
            data.checkpoint(verify=True, previous=True)  # intact, before anything is cut
            writer.roll_back()
            data = open_run(out)
        try:
            sim, schedule_state = data.resume()
        except DamagedCheckpoint as err:
            raise damaged_checkpoint(data, out, err) from None
        return _drive(sim, _snapshots(data.config, writer, schedule_state), writer, out, quiet)
    finally:
        if lock is not None:
            _unlock(lock)


def damaged_checkpoint(data: RunData, out: Path, err: Exception) -> RunFileError:
    """The error for ``data``'s damaged last checkpoint (``err`` says how):
    one line, which also says whether the previous checkpoint is intact and,
    if it is, how to resume from it (``fingers resume OUT --from-previous``)."""
    if not data.has_previous_checkpoint:
        return RunFileError(f"{err} (no earlier checkpoint is kept)")
    try:
        state, _ = data.checkpoint(verify=True, previous=True)
    except DamagedCheckpoint as prev:
        return RunFileError(
            f"{err}; the previous checkpoint is damaged too ({prev.array} does not "
            "match its checksum): neither can be resumed"
        )
    except (RunFileError, KeyError, ValueError, TypeError, IndexError):
        return RunFileError(
            f"{err}, and the previous checkpoint cannot be read: neither can be resumed"
        )
    step = int(state["counters"][C_STEP])
    return RunFileError(
        f"{err}; the previous checkpoint (step {step}) is intact: "
        f"`fingers resume {out} --from-previous` resumes from it "
        "(the steps after it are run again, to the same result)"
    )


def _drive(
    sim: Simulation, snapshots: Snapshots, writer: RunWriter, out: Path, quiet: bool
) -> dict[str, Any]:
    checkpoints = Checkpoints(writer, snapshots, sim.config.output.checkpoint_every_s)
    observers: list[Observer] = [snapshots, checkpoints]
    if not quiet and sys.stderr.isatty():
        observers.append(Progress())
    with _catch_signals() as caught:
        while sim.proceed:
            sim.step(WALL_CHECK_STEPS, observers=observers)
            if caught:
                checkpoints.write(sim)
                for observer in observers:
                    if isinstance(observer, Progress):
                        observer.finish(sim)
                raise Interrupted(caught[0], out)
        for observer in observers:
            observer.finish(sim)
        summary = sim.summary()
        checkpoints.write(sim, summary=summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    from .plotting import save_pattern

    title = (
        f"phi = {sim.config.phi:g}, seed {sim.config.seed}, {summary['steps']} steps, "
        f"Lambda = {summary['lambda_mm']:.2f} mm (theory {summary['lambda_theory_mm']:.2f})"
    )
    save_pattern(out / "pattern.png", sim, title=title)
    return summary
