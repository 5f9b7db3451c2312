"""Write the pinned ("golden") results of small runs that tests/test_golden.py checks.

    .venv/bin/python tests/golden/make_golden.py
    .venv/bin/python tests/golden/make_golden.py --add-keys   # a summary gained a key

Regenerate only on purpose: when a change of the simulation's results is
intended, raise the package version (pyproject.toml and
src/frictional_fingers/__init__.py), write the changelog entry, then run this
script and commit tests/golden. A refactoring must leave every pin as it is.

What it writes, from the code it imports:

- ``configs/<version>/<case>.toml``: each current case's full config,
  ``Config.to_toml()``, as ``fingers config`` of the version writes it. The
  files in ``configs/0.4/`` are 0.4.0's (no ``defaults`` key) and are not
  rewritten: the script checks that they still read as their cases
  (``CASES_04`` with ``defaults = "0.4"``). The pins are of the run of the
  config read back from each file (``Config.from_toml``; ``Config.from_written``,
  which run files use, reads it the same: the script checks that).
- ``summaries.json``: a ``platform`` block (machine, system, the versions of
  python, numpy, numba, scipy and the package, and a sha256 of the package's
  sources) and per case the pins: every deterministic value of the run's
  summary (``Simulation.summary()`` without wall_s, steps_per_s and version)
  and sha256 digests of the final chain (``sim.chain_xy``, float64, chain
  order), bead field (``sim.concentration``), air fractions and recorded time
  series (``sim.series_array()``), so that the pin is bit for bit. Floats go
  through JSON with repr precision, which keeps a float64 exactly.
- ``run-0.4.0/`` (only with ``--run-dir``; else the one 0.4.0 made is kept and
  its resume pinned): an interrupted run directory: its ``config.toml`` and its
  ``run.h5`` (a checkpoint, no summary) gzipped as ``run.h5.gz`` (0.2 MB instead
  of 2.6: a run file's checkpoint holds the stepper's arrays uncompressed, 4096
  node rows and a link-offset table of 1.5 MB at phi 0.3, whatever the cell's
  size); :func:`unpack_run_dir` restores the directory as the runner left it.
  In summaries.json under ``resume``: the pins of that run resumed to its end.
  (run.h5's bytes change from one regeneration to the next, as its checkpoint
  keeps the run's wall time; its pins do not.)

How the run directory is made: ``fingers run`` with ``limits.max_steps`` would
end the run as finished ("max_steps": a summary is written and ``fingers
resume`` refuses it), and a run file's config is the one it resumes with, so a
step limit cannot be lifted on resume. A resumable file is one whose run was
stopped by SIGINT/SIGTERM: the runner's loop (``runner._drive``) then writes a
checkpoint and raises ``runner.Interrupted`` (``fingers run`` exits 130). The
script drives exactly that path, deterministically: it runs
``runner.run_to_directory`` (what ``fingers run`` calls) with the runner's
``Simulation`` replaced by a subclass that raises SIGINT in its own process
once the run has passed half the steps of the whole run (at the end of the
runner's chunk of 2,000 steps that passes it), so the runner's own signal
handler records it and the runner writes the checkpoint as on a Ctrl-C. It
snapshots only at the start and the end (``output.snapshot_every_air_mm2``
larger than the domain), to keep the file small. The pins of the resumed run
come from resuming a copy with ``fingers resume`` (click's CliRunner), its
summary.json and its run file; the script checks that they equal the
uninterrupted run's.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import platform
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any
from unittest import mock

import h5py
import numpy as np

import frictional_fingers
from frictional_fingers import Config, Simulation, open_run
from frictional_fingers.config import CURRENT_DEFAULTS

HERE = Path(__file__).resolve().parent
CONFIGS = HERE / "configs"
SUMMARIES = HERE / "summaries.json"
RUN_DIR = HERE / "run-0.4.0"
RUN_FILE = "run.h5"  # a run directory's run file (storage.RUN_FILE)

# summary keys that are not results: timings and the version that ran
UNPINNED = ("wall_s", "steps_per_s", "version")

SMALL = {"domain.width_mm": 40.0, "domain.height_mm": 40.0}
# version 0.4's fine preset
FINE_04 = {
    "numerics.node_spacing_mm": 0.2,
    "noise.correlation_mm": 50 * 2.0 / 3.0 * 0.4,
    "numerics.stretch_start_mm": 1.2,
    "numerics.mobile_nodes": 7,
}
# version 0.4's cases, "0.4/<name>": (Config.build keyword arguments); the seeds differ
# so that seeding is covered. Their files are as 0.4.0 wrote them (no ``defaults``
# key): they are never rewritten, and they must keep giving 0.4's results.
CASES_04: dict[str, dict[str, Any]] = {
    # the defaults on a small cell, to the natural end (the air reaching a wall,
    # then on until no segment can move)
    "radial_default": dict(phi=0.3, seed=0, **SMALL),
    "nozzle": dict(phi=0.2, seed=1, **SMALL, **{"domain.geometry": "nozzle"}),
    "line": dict(
        phi=0.43,
        seed=2,
        **{"domain.width_mm": 30.0, "domain.height_mm": 30.0, "domain.geometry": "line"},
    ),
    "janssen": dict(
        phi=0.3, seed=3, **SMALL, **{"model.yield_law": "janssen", "model.janssen_length_mm": 2.0}
    ),
    # a tilted cell: the gradient along the default uphill direction (90 deg, +y)
    "tilted": dict(
        phi=0.3,
        seed=4,
        **{
            "domain.width_mm": 30.0,
            "domain.height_mm": 30.0,
            "domain.geometry": "line",
            "model.gradient": 0.1,
        },
    ),
    "link_seven_mobile": dict(
        phi=0.3, seed=5, **SMALL, **{"numerics.deposit": "link", "numerics.mobile_nodes": 7}
    ),
    "per_evaluation_noise": dict(
        phi=0.3, seed=6, **SMALL, **{"numerics.thickness_noise_mode": "per_evaluation"}
    ),
    "fine": dict(phi=0.3, seed=7, **{"domain.width_mm": 30.0, "domain.height_mm": 30.0}, **FINE_04),
    # the run ends when the front first reaches a wall (the 0.3 reading)
    "edge_stop_front": dict(phi=0.3, seed=8, **SMALL, **{"domain.edge_stop": "front"}),
}

# the current version's cases, "<version>/<name>": written by the version's code
CURRENT_CASES: dict[str, dict[str, Any]] = {
    "radial_default": dict(phi=0.3, seed=10, **SMALL),
    "nozzle": dict(phi=0.2, seed=11, **SMALL, **{"domain.geometry": "nozzle"}),
    "line": dict(
        phi=0.43,
        seed=12,
        **{"domain.width_mm": 30.0, "domain.height_mm": 30.0, "domain.geometry": "line"},
    ),
    "fine": dict(
        phi=0.3, seed=13, preset="fine", **{"domain.width_mm": 30.0, "domain.height_mm": 30.0}
    ),
    "edge_stop_front": dict(phi=0.5, seed=14, **SMALL, **{"domain.edge_stop": "front"}),
}
CASES: dict[str, dict[str, Any]] = {
    **{f"0.4/{name}": {**kw, "defaults": "0.4"} for name, kw in CASES_04.items()},
    **{f"{CURRENT_DEFAULTS}/{name}": kw for name, kw in CURRENT_CASES.items()},
}

# the interrupted run directory: a small default run
RUN_FILE_CASE: dict[str, Any] = dict(
    defaults="0.4",
    phi=0.3,
    seed=9,
    name="golden-resume",
    **{
        "domain.width_mm": 30.0,
        "domain.height_mm": 30.0,
        "output.snapshot_every_air_mm2": 10_000.0,  # snapshots at the start and the end only
        "output.checkpoint_every_s": 3600.0,
    },
)  # no timed checkpoint: the file is the same
# each time


def sha256(a: np.ndarray) -> str:
    """Digest of an array's values as little-endian float64, C order."""
    return hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest()


def source_sha256() -> str:
    """Digest of the package's Python sources (paths and contents)."""
    root = Path(frictional_fingers.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def platform_info() -> dict[str, str]:
    import numba
    import scipy

    return {
        "machine": platform.machine(),
        "system": platform.system(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "frictional_fingers": frictional_fingers.__version__,
        "package_source_sha256": source_sha256(),
    }


def case_config(name: str) -> Config:
    return Config.build(**CASES[name])


def read_config(path: Path) -> Config:
    """The config of a case file, as ``fingers run --config`` reads it; a run
    file's reading (``from_written``) must give the same."""
    text = Path(path).read_text()
    config = Config.from_toml(text)
    written = Config.from_written(text)
    if written != config:
        raise AssertionError(
            f"{path}: Config.from_written reads {written}, Config.from_toml {config}"
        )
    return config


def summary_pins(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in UNPINNED}


def run_pins(config: Config) -> tuple[dict[str, Any], float]:
    """Run ``config`` to its end: (pins, wall seconds)."""
    t0 = time.perf_counter()
    sim = Simulation(config)
    sim.run()
    pins = summary_pins(sim.summary())
    pins.update(
        chain_sha256=sha256(sim.chain_xy),
        concentration_sha256=sha256(sim.concentration),
        air_fraction_sha256=sha256(sim.air_fraction),
        series_sha256=sha256(sim.series_array()),
    )
    return pins, time.perf_counter() - t0


def resume_pins(directory: Path) -> dict[str, Any]:
    """Resume the run directory ``directory`` (in place) with ``fingers resume``
    to its end: the pins of its summary.json and of its run file (the last
    snapshot's chain exactly, its bead field as stored, the series)."""
    from click.testing import CliRunner

    from frictional_fingers.cli import cli

    result = CliRunner().invoke(cli, ["resume", str(directory), "--quiet"], catch_exceptions=False)
    if result.exit_code != 0:
        raise AssertionError(
            f"fingers resume {directory}: exit {result.exit_code}: {result.output}"
        )
    summary = json.loads((Path(directory) / "summary.json").read_text())
    run = open_run(directory)
    last = run.snapshot(-1)
    series = np.stack([run.series[k] for k in sorted(run.series)], axis=1)
    pins = summary_pins(summary)
    pins.update(
        snapshots=len(run.snapshot_info),
        chain_sha256=sha256(last.chain_xy),
        snapshot_concentration_sha256=sha256(last.concentration),
        series_sha256=sha256(series),
    )
    return pins


def interrupting(step: int) -> type[Simulation]:
    """A Simulation class for the runner whose run raises SIGINT once past ``step``."""

    class Interrupting(Simulation):
        signalled = False

        def step(self, n: int = 1, until_air_mm2: float | None = None, observers: Any = ()) -> str:
            reason = super().step(n, until_air_mm2, observers=observers)
            if self.steps >= step and not self.signalled:
                self.signalled = True
                # raise_signal runs the Python handler (the runner's) before it returns
                signal.raise_signal(signal.SIGINT)
            return reason

    return Interrupting


def make_run_dir(out: Path, stop_step: int) -> int:
    """The interrupted run directory of RUN_FILE_CASE, stored in ``out`` as its
    config.toml and its run.h5 gzipped (run.h5.gz, the bytes the runner wrote):
    the step it stopped at."""
    from frictional_fingers import runner

    config = Config.build(**RUN_FILE_CASE)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        with mock.patch.object(runner, "Simulation", interrupting(stop_step)):
            try:
                runner.run_to_directory(config, run_dir, quiet=True)
            except runner.Interrupted:
                pass
            else:
                raise AssertionError("the run finished before it was interrupted")
        assert sorted(p.name for p in run_dir.iterdir()) == ["config.toml", RUN_FILE]
        assert not open_run(run_dir).finished, "the interrupted run file holds a summary"
        with h5py.File(run_dir / RUN_FILE, "r") as f:
            stopped = int(f["checkpoint"].attrs["step"])
        if out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True)
        shutil.copyfile(run_dir / "config.toml", out / "config.toml")
        (out / (RUN_FILE + ".gz")).write_bytes(
            gzip.compress((run_dir / RUN_FILE).read_bytes(), compresslevel=9, mtime=0)
        )
    return stopped


def unpack_run_dir(stored: Path, out: Path) -> Path:
    """The run directory ``stored`` (make_run_dir) as the runner left it, in ``out``."""
    out.mkdir(parents=True)
    shutil.copyfile(stored / "config.toml", out / "config.toml")
    (out / RUN_FILE).write_bytes(gzip.decompress((stored / (RUN_FILE + ".gz")).read_bytes()))
    return out


def main() -> None:
    CONFIGS.mkdir(parents=True, exist_ok=True)
    info = platform_info()
    print("platform:", json.dumps(info))
    Simulation(Config.build(**{**SMALL, "limits.max_steps": 10})).run()  # compile first
    cases: dict[str, Any] = {}
    for old in CONFIGS.glob(f"{CURRENT_DEFAULTS}/*.toml"):
        if f"{CURRENT_DEFAULTS}/{old.stem}" not in CASES:
            old.unlink()
    for name in CASES:
        path = CONFIGS / f"{name}.toml"
        if name.startswith(f"{CURRENT_DEFAULTS}/"):
            path.parent.mkdir(exist_ok=True)
            path.write_text(case_config(name).to_toml())
        config = read_config(path)
        assert config == case_config(name), name
        cases[name], seconds = run_pins(config)
        p = cases[name]
        print(
            f"{name:22s} {p['steps']:7d} steps  {seconds:5.2f} s  {p['stop_reason']:12s} "
            f"Lambda {p['lambda_mm']:.4f} mm  tips {p['finger_tips']}  pockets {p['pockets']} "
            f"(most {p['pockets_most']})",
            flush=True,
        )

    # the run directory: the whole run's steps, the interruption at half of them
    # (0.4.0 made it; --run-dir makes it anew with the present code)
    whole, _ = run_pins(Config.build(**RUN_FILE_CASE))
    if "--run-dir" in sys.argv[1:]:
        make_run_dir(RUN_DIR, whole["steps"] // 2)
    stopped = json.loads(SUMMARIES.read_text())["resume"]["checkpoint_step"]
    with tempfile.TemporaryDirectory() as tmp:
        copy = unpack_run_dir(RUN_DIR, Path(tmp) / "run")
        run_h5 = copy / RUN_FILE
        sizes = f"run.h5 {run_h5.stat().st_size / 1e6:.2f} MB"
        resumed = resume_pins(copy)
    # the summary and the final chain (a run file stores the series with derived
    # columns, the bead field in float32: those are compared by their own pins)
    for key, value in whole.items():
        if key in ("series_sha256", "concentration_sha256", "air_fraction_sha256"):
            continue
        if not _same(resumed[key], value):
            raise AssertionError(
                f"the resumed run differs from the whole run in {key}: "
                f"{resumed[key]!r} != {value!r}"
            )
    size = sum(f.stat().st_size for f in RUN_DIR.iterdir())
    print(
        f"run directory: stopped at step {stopped} of {whole['steps']}, {sizes}, "
        f"stored {size / 1e6:.2f} MB; resumed: {resumed['steps']} steps, "
        f"{resumed['stop_reason']}"
    )
    data = {
        "platform": info,
        "cases": cases,
        "resume": {"directory": RUN_DIR.name, "checkpoint_step": stopped, "pins": resumed},
    }
    SUMMARIES.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n")
    print(
        f"wrote {SUMMARIES.relative_to(HERE.parent.parent)}, "
        f"{len(cases)} configs in {CONFIGS.relative_to(HERE.parent.parent)}, "
        f"{RUN_DIR.relative_to(HERE.parent.parent)}"
    )


def add_keys() -> None:
    """Pin the summary keys that the present code reports and the pins lack
    (a summary that gained a figure), checking that every pinned value is
    unchanged; the configs and the run directory are left as they are."""
    data = json.loads(SUMMARIES.read_text())
    Simulation(Config.build(**{**SMALL, "limits.max_steps": 10})).run()  # compile first
    for name, pinned in data["cases"].items():
        got, _ = run_pins(read_config(CONFIGS / f"{name}.toml"))
        _extend(name, pinned, got)
    with tempfile.TemporaryDirectory() as tmp:
        got = resume_pins(unpack_run_dir(RUN_DIR, Path(tmp) / "run"))
    _extend("resume", data["resume"]["pins"], got)
    SUMMARIES.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n")


def _extend(name: str, pinned: dict[str, Any], got: dict[str, Any]) -> None:
    changed = [k for k in pinned if not _same(got.get(k), pinned[k])]
    if changed:
        raise AssertionError(f"{name}: results changed in {changed}; not adding keys")
    added = {k: v for k, v in got.items() if k not in pinned}
    pinned.update(added)
    print(f"{name:22s} added {sorted(added)}")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return bool(a == b)


if __name__ == "__main__":
    sys.exit(add_keys() if "--add-keys" in sys.argv[1:] else main())
