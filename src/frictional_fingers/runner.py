"""Running a simulation into a run directory: snapshots, checkpoints, signals,
progress, and the final summary, pattern and run file.

The observers (snapshot schedule, checkpoint timer, progress line) watch the
Simulation between chunks of steps; the physics never knows about them.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config
from .simulation import Simulation
from .storage import RUN_FILE, RunWriter, open_run, snapshot_of

CHUNK_STEPS = 2000  # steps between looks at signals, progress and checkpoints


class Interrupted(Exception):
    """The run was stopped by SIGINT/SIGTERM after writing a checkpoint."""

    def __init__(self, signum: int, directory: Path):
        self.signum = signum
        self.directory = directory
        super().__init__(f"stopped by signal {signum}; resume with: fingers resume {directory}")


class Schedule:
    """When the next snapshot is due: by air area and/or by steps."""

    def __init__(self, config: Config, state: dict[str, float] | None = None):
        out = config.output
        d = config.domain
        self.every_air = out.snapshot_every_air_mm2 or 0.01 * d.width_mm * d.height_mm
        self.every_steps = out.snapshot_every_steps
        state = state or {}
        self.next_air = state.get("next_snapshot_air_mm2", np.inf)
        self.next_step = state.get("next_snapshot_step", np.inf)

    def start(self, sim: Simulation) -> None:
        if self.every_air:
            self.next_air = sim.air_area_mm2 + self.every_air
        if self.every_steps:
            self.next_step = sim.steps + self.every_steps

    def due(self, sim: Simulation) -> bool:
        return sim.air_area_mm2 >= self.next_air or sim.steps >= self.next_step

    def advance(self, sim: Simulation) -> None:
        while self.every_air and self.next_air <= sim.air_area_mm2:
            self.next_air += self.every_air
        while self.every_steps and self.next_step <= sim.steps:
            self.next_step += self.every_steps

    def state(self) -> dict[str, float]:
        return {"next_snapshot_air_mm2": float(self.next_air),
                "next_snapshot_step": float(self.next_step)}


class Progress:
    """A status line on a terminal, rewritten in place."""

    def __init__(self, stream=None, steps: int = 0):
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.steps0 = steps

    def __call__(self, sim: Simulation) -> None:
        elapsed = time.perf_counter() - self.t0
        rate = (sim.steps - self.steps0) / elapsed if elapsed > 0 else 0.0
        self.stream.write(
            f"\r{sim.steps:>9d} steps {rate:>8.0f}/s  air {sim.air_area_mm2:8.1f} mm2  "
            f"nodes {sim.n_nodes:6d}  Lambda {sim.lambda_mm:5.2f} mm  "
            f"edge {edge_fraction(sim):4.0%}")
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def edge_fraction(sim: Simulation) -> float:
    """How far the air has come toward the nearest edge: 0 at the start, 1 at it."""
    xy = sim.chain_xy
    d = sim.config.domain
    gap = min(xy[:, 0].min(), xy[:, 1].min(), d.width_mm - xy[:, 0].max(),
              d.height_mm - xy[:, 1].max())
    start = min(d.width_mm, d.height_mm) / 2.0 - d.initial_radius_mm
    return float(np.clip(1.0 - gap / start, 0.0, 1.0))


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


def run_to_directory(config: Config, out: Path, quiet: bool = True) -> dict[str, Any]:
    """Run ``config`` from the start into ``out`` (run.h5, summary.json, pattern.png)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.toml").write_text(config.to_toml())
    writer = RunWriter(out / RUN_FILE)
    sim = Simulation(config)
    schedule = Schedule(config)
    schedule.start(sim)
    writer.create(sim, True, schedule.state())
    return _drive(sim, schedule, writer, out, quiet)


def resume_directory(out: Path, quiet: bool = True) -> dict[str, Any]:
    """Continue the run in ``out`` from its last checkpoint."""
    out = Path(out)
    data = open_run(out)
    sim, schedule_state = data.resume()
    schedule = Schedule(data.config, schedule_state)
    return _drive(sim, schedule, RunWriter(data.path), out, quiet)


def _drive(sim: Simulation, schedule: Schedule, writer: RunWriter, out: Path,
           quiet: bool) -> dict[str, Any]:
    pending: list = []
    progress = None if quiet or not sys.stderr.isatty() else Progress(steps=sim.steps)
    interval = sim.config.output.checkpoint_every_s
    last_write = time.perf_counter()
    with _catch_signals() as caught:
        while sim.proceed:
            until = schedule.next_air if np.isfinite(schedule.next_air) else None
            steps = CHUNK_STEPS
            if np.isfinite(schedule.next_step):
                steps = int(max(1, min(steps, schedule.next_step - sim.steps)))
            sim.step(steps, until_air_mm2=until)
            if schedule.due(sim) or not sim.proceed:
                pending.append(snapshot_of(sim, writer.reference))
                schedule.advance(sim)
            if progress is not None:
                progress(sim)
            if caught:
                writer.write(sim, pending, schedule.state())
                if progress is not None:
                    progress.close()
                raise Interrupted(caught[0], out)
            if time.perf_counter() - last_write > interval:
                writer.write(sim, pending, schedule.state())
                pending = []
                last_write = time.perf_counter()
        if progress is not None:
            progress.close()
        summary = sim.summary()
        writer.write(sim, pending, schedule.state(), summary=summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    from .plotting import save_pattern

    title = (f"phi = {sim.config.phi:g}, seed {sim.config.seed}, {summary['steps']} steps, "
             f"Lambda = {summary['lambda_mm']:.2f} mm (theory {summary['lambda_theory_mm']:.2f})")
    save_pattern(out / "pattern.png", sim, title=title)
    return summary
