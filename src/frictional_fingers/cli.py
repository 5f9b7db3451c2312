"""The ``fingers`` command."""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path
from typing import Any

import click

from . import __version__, figures, runner, storage
from .config import (
    CURRENT_DEFAULTS,
    INT64_MAX,
    PRESETS,
    Config,
    ConfigError,
    parse_assignments,
    to_commented_toml,
)
from .kernels.state import C_STEP
from .kernels.state import STOP_MEANINGS as STOPS

# --preset NAME, repeatable: named settings (config.PRESETS) under --set and the options
preset_option = click.option(
    "--preset",
    "presets",
    multiple=True,
    type=click.Choice(sorted(PRESETS)),
    help="named settings, repeatable: closed (fronts pile up at every wall until the air "
    "reaches one, as a central injection's do by default: for the nozzle and the "
    "line), experiment (the paper's injection: a nozzle on a 200 x 300 mm cell), fine "
    "(half the node spacing)",
)

# a tilted cell (config model.tilt_deg, model.downhill): values checked by the config
downhill_option = click.option(
    "--downhill",
    metavar="DIR",
    help="downhill direction of a tilted cell: -y, +y, -x or +x (model.downhill; the "
    "gradient's uphill e is its opposite)",
)


# for the duration estimate of a sweep: one core runs the default case at 50,000-67,000
# steps/s, depending on the session (benchmarks/README.md); 30,000 leaves room for output
# and for the slower steps of a fine node spacing (36,000-43,000 steps/s at 0.2 mm)
ESTIMATE_STEPS_PER_S = 30_000.0


class UserError(Exception):
    """A problem with the user's input: printed on one line, exit code 2."""


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the command group with one-line errors and exit code 2."""
    try:
        cli.main(args=argv, prog_name="fingers", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("fingers: aborted", err=True)
        sys.exit(130)
    except click.exceptions.ClickException as err:  # usage errors, bad options
        click.echo(f"fingers: error: {err.format_message()}", err=True)
        sys.exit(2)
    except (ConfigError, UserError, storage.RunFileError) as err:
        click.echo(f"fingers: error: {err}", err=True)
        sys.exit(2)
    except OSError as err:  # an output path that cannot be written, a file that cannot be read
        where = f"{err.filename}: " if err.filename else ""
        click.echo(f"fingers: error: {where}{err.strerror or err}", err=True)
        sys.exit(2)
    except MemoryError:
        click.echo(
            "fingers: error: not enough memory (a smaller domain or a coarser "
            "numerics.node_spacing_mm needs less)",
            err=True,
        )
        sys.exit(2)


# bounds of the sweep's counts: more runs or local workers than these are a typo, not a plan
MAX_SEEDS = 10_000
MAX_WORKERS = 256


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fingers")
def cli() -> None:
    """Frictional fingers in a Hele-Shaw cell (Eriksen et al., PRE 92, 032203, 2015)."""


def build_config(
    config_file: Path | None,
    options: dict[str, Any],
    sets: tuple[str, ...],
    presets: tuple[str, ...] = (),
) -> Config:
    """Config from an optional TOML file, then presets, then ``--set`` pairs, then named
    options, each overriding the one before."""
    overrides = parse_assignments(sets)
    overrides.update({k: v for k, v in options.items() if v is not None})
    if config_file is not None:
        try:
            text = Path(config_file).read_text()
        except OSError as err:
            raise UserError(f"--config {config_file}: {err.strerror}") from None
        except UnicodeDecodeError:
            raise UserError(f"--config {config_file}: not a text (TOML) file") from None
        config = Config.from_toml(text, preset=presets, **overrides)
        if "defaults" not in overrides and config.defaults != CURRENT_DEFAULTS:
            click.echo(
                f"fingers: note: --config {config_file} is read with version "
                f"{config.defaults}'s defaults (a file without `defaults` is 0.4's); "
                f'add defaults = "{CURRENT_DEFAULTS}" for the current ones',
                err=True,
            )
        return config
    return Config.build(preset=presets, **overrides)


@cli.command()
@click.option("--phi", type=float, help="filling fraction, 0 < phi < 1 [0.3]")
@click.option("--seed", type=int, help="random seed, >= 0 [0]")
@click.option("--width", "width", type=float, help="domain width, mm [100]")
@click.option("--height", "height", type=float, help="domain height, mm [100]")
@click.option("--max-steps", type=int, help="stop after this many steps")
@click.option(
    "--geometry",
    type=click.Choice(["radial", "nozzle", "line"]),
    help="central disc, side nozzle or line drainage [radial]",
)
@preset_option
@click.option(
    "--tilt-deg",
    "tilt_deg",
    type=float,
    help="tilt of the cell, deg: G = rho_l g sin(tilt) A / gamma (model.tilt_deg)",
)
@downhill_option
@click.option("--name", help="run name [<geometry>-phi<phi>-seed<seed>]")
@click.option(
    "--config",
    "config_file",
    type=click.Path(path_type=Path),
    help="TOML config file (see `fingers config`)",
)
@click.option(
    "--set",
    "sets",
    multiple=True,
    metavar="KEY=VALUE",
    help="any config key, e.g. --set noise.amplitude=0.02 (repeatable)",
)
@click.option("--out", type=click.Path(path_type=Path), help="run directory [runs/<name>]")
@click.option("--quiet", "-q", is_flag=True, help="no progress output")
@click.option("--force", is_flag=True, help="overwrite an existing run in --out")
def run(
    phi,
    seed,
    width,
    height,
    max_steps,
    geometry,
    presets,
    tilt_deg,
    downhill,
    name,
    config_file,
    sets,
    out,
    quiet,
    force,
) -> None:
    """Run one simulation; write summary.json and pattern.png into the run directory."""
    options = {
        "phi": phi,
        "seed": seed,
        "domain.width_mm": width,
        "domain.height_mm": height,
        "limits.max_steps": max_steps,
        "domain.geometry": geometry,
        "name": name,
        "model.tilt_deg": tilt_deg,
        "model.downhill": downhill,
    }
    config = build_config(config_file, options, sets, presets)
    out = out or Path("runs") / config.run_name
    if (out / "run.h5").exists() and not force:
        raise UserError(
            f"{out} already holds a run; use `fingers resume {out}` to continue it "
            "or --force to start over"
        )
    _guarded(lambda: runner.run_to_directory(config, out, quiet=quiet), out, quiet)


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--quiet", "-q", is_flag=True, help="no progress output")
@click.option(
    "--from-previous",
    is_flag=True,
    help="resume from the checkpoint before the last (when the last is damaged): "
    "the run file is cut back to it and the steps since are run again",
)
def resume(directory: Path, quiet: bool, from_previous: bool) -> None:
    """Continue an interrupted run from its last checkpoint."""
    data = _open_run(directory)
    summary = _damaged(directory, "summary", lambda: data.summary)
    if summary is not None:
        raise UserError(
            f"{directory}: the run has finished ({summary.get('stop_reason')}); nothing to resume"
        )
    if from_previous:
        state = _check_checkpoint(directory, data, previous=True)
        click.echo(
            f"fingers: note: {directory}: resuming from the previous checkpoint (step "
            f"{int(state['counters'][C_STEP])}); its last checkpoint and what was written "
            "after the previous one are dropped",
            err=True,
        )
    else:
        try:
            _check_checkpoint(directory, data)
        except UserError as err:  # the last checkpoint damaged: is there an older one?
            raise UserError(str(runner.damaged_checkpoint(data, directory, err))) from None
    written = data.attrs.get("package_version")
    if written != __version__:
        click.echo(
            f"fingers: note: {directory} was written by version {written}, this is "
            f"{__version__}: the run goes on from its stored state and parameters, "
            f"not necessarily as {written} would have run it",
            err=True,
        )
    _guarded(
        lambda: runner.resume_directory(directory, quiet=quiet, from_previous=from_previous),
        directory,
        quiet,
    )


# what reading a run file that h5py opens but whose content is damaged raises
DAMAGED = (KeyError, ValueError, TypeError, IndexError)


def _damaged(directory: Path, what: str, read):
    """``read()``, its failure on a damaged run file one line."""
    try:
        return read()
    except DAMAGED as err:
        text = str(err.args[0] if isinstance(err, KeyError) and err.args else err)
        text = text.splitlines()[0] if text else type(err).__name__
        raise UserError(f"{directory}: damaged run file ({what}: {text})") from None


def _open_run(directory: Path) -> storage.RunData:
    return _damaged(directory, "attributes", lambda: storage.open_run(directory))


def _check_checkpoint(
    directory: Path, data: storage.RunData, previous: bool = False
) -> dict[str, Any]:
    """The last (or ``previous``) checkpoint's arrays of the types the kernels take
    and the grid's of the config's shape: anything else would fail deep in the
    kernels (numba's typing) or index out of bounds. The previous checkpoint must
    also match its checksums (the last one's are checked as the run resumes, so
    that its error can offer the previous one). Returns its state."""
    import numpy as np

    from .kernels.state import STORED
    from .state import pack

    which = "checkpoint_previous" if previous else "checkpoint"
    # the previous checkpoint's checksums too: it is taken only if it is intact
    state, _ = _damaged(
        directory, which, lambda: data.checkpoint(verify=previous, previous=previous)
    )
    d = data.config.domain
    dg = data.config.numerics.grid_mm
    grid = (int(round(d.height_mm / dg)), int(round(d.width_mm / dg)))
    tiny: dict[str, Any] = {"domain.width_mm": 10.0, "domain.height_mm": 10.0}
    like = pack(Config.build(**tiny))  # the arrays' types, whatever the size
    for name in STORED:
        have, want = state.get(name), like[name]
        if (
            not isinstance(have, np.ndarray)
            or have.dtype != want.dtype
            or have.ndim != want.ndim
            or (name in ("concentration", "air", "flags") and have.shape != grid)
        ):
            got = (
                f"{have.dtype} {have.shape}"
                if isinstance(have, np.ndarray)
                else type(have).__name__
            )
            raise UserError(
                f"{directory}: damaged run file ({which}/{name}: {got}, "
                f"expected {want.dtype} with {want.ndim} dimensions"
                + (
                    f", {grid}"
                    if want.ndim == 2 and name in ("concentration", "air", "flags")
                    else ""
                )
                + ")"
            )
    return state


def _guarded(start, out: Path, quiet: bool) -> None:
    """Run ``start()``; on SIGINT/SIGTERM say how to resume and exit 128 + signal."""
    try:
        summary = start()
    except runner.Interrupted as stop:
        click.echo(f"fingers: {stop}", err=True)
        sys.exit(128 + stop.signum)
    except OSError as err:
        raise UserError(f"{out}: {err.strerror or err}") from None
    except MemoryError:
        raise UserError(
            f"{out}: not enough memory for the run (a smaller domain or a "
            "coarser numerics.node_spacing_mm needs less)"
        ) from None
    if not quiet:
        click.echo(_format_summary(summary, out))


def _format_summary(s: dict[str, Any], out: Path) -> str:
    edge = s.get("edge_step", 0)
    grown_on = (
        f"; when the front first reached a wall, step {edge}: "
        f"{s['lambda_end_mm']:.3f} mm at the end"
        if 0 < edge < s["steps"]
        else ""
    )
    most = s.get("pockets_most", 0)  # absent from summaries written before 0.4
    share = 100 * s.get("pockets_most_air_mm2", 0.0) / (s["width_mm"] * s["height_mm"])
    peak = f"; at most {most}, at {share:.0f} % air" if most > s["pockets"] else ""
    return "\n".join(
        [
            f"run        {s['name']}  ->  {out}",
            f"stopped    {s['stop_reason']} ({STOPS.get(s['stop_reason'], '?')}) after "
            f"{s['steps']} steps "
            f"({s['wall_s']:.2f} s, {s['steps_per_s']:.0f} steps/s)",
            f"air        {s['air_area_mm2']:.1f} mm2, perimeter {s['perimeter_mm']:.1f} mm, "
            f"{s['nodes']} nodes ({s['stagnant_nodes']} stagnant)",
            f"Lambda     {s['lambda_mm']:.3f} mm  (theory {s['lambda_theory_mm']:.3f} mm, "
            f"ratio {s['lambda_mm'] / s['lambda_theory_mm']:.2f}{grown_on})",
            f"tips       {_count(s['finger_tips'], 'finger tip')} at the scale of the theory's "
            f"Lambda; {_count(s['pockets'], 'enclosed pocket')} ({s['pocket_area_mm2']:.0f} mm2)"
            f"{peak}",
            f"mass       drift {s['mass_relative_drift']:.1e}, in air {s['mass_in_air']:.3f} mm2",
        ]
    )


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--snapshots", "which", help="comma-separated snapshot indices [5 evenly spread]")
@click.option(
    "--count",
    type=click.IntRange(1, 50),
    default=5,
    show_default=True,
    help="number of evenly spread snapshots",
)
@click.option("--out", type=click.Path(path_type=Path), help="output directory [DIRECTORY]")
def plot(directory: Path, which: str | None, count: int, out: Path | None) -> None:
    """Write snapshots.png, pressure.png (p_min(t)) and lambda.png for a run."""
    from .plotting import write_plots

    data = _open_run(directory)
    n = len(data.snapshot_info)
    if not n:
        raise UserError(f"{directory}: the run file has no snapshots")
    indices = None
    if which:
        indices = _int_list(which, "--snapshots")
        bad = [k for k in indices if not -n <= k < n]
        if bad:
            raise UserError(f"--snapshots {bad[0]}: the run has {n} snapshots (0 to {n - 1})")
    paths = _damaged(
        directory, "snapshots", lambda: write_plots(data, out or data.path.parent, indices, count)
    )
    for path in paths:
        click.echo(str(path))


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--gif", is_flag=True, help="write a GIF instead of an MP4")
@click.option("--fps", type=click.IntRange(1, 120), default=10, show_default=True)
@click.option("--out", type=click.Path(path_type=Path), help="movie file [DIRECTORY/growth.mp4]")
def movie(directory: Path, gif: bool, fps: int, out: Path | None) -> None:
    """Write a movie of the growth, one frame per snapshot."""
    from .plotting import write_movie

    data = _open_run(directory)
    if not data.snapshot_info:
        raise UserError(f"{directory}: the run file has no snapshots")
    path = out or data.path.parent / ("growth.gif" if gif else "growth.mp4")
    if not path.parent.is_dir():  # found before the movie writer leaves a half-open file
        raise UserError(f"--out {path}: {path.parent} is not a directory")
    existed = path.exists()
    try:
        frames = _damaged(directory, "snapshots", lambda: write_movie(data, path, fps=fps))
    except BaseException:  # no half-written movie left behind
        if not existed:
            path.unlink(missing_ok=True)
        raise
    click.echo(f"{path}  ({frames} frames)")


def _sweep_grid(phi: str, sets: tuple[str, ...]) -> dict[str, list[Any]]:
    return {"phi": _float_list(phi, "--phi"), **parse_assignments(sets, lists=True)}


def _do_sweep(grid, seeds, seed, base: Config, workers, scheduler, out, quiet):
    from . import sweep as sw

    if not 1 <= seeds <= MAX_SEEDS:
        raise UserError(f"--seeds {seeds}: must be 1 to {MAX_SEEDS}")
    if not 0 <= seed <= INT64_MAX:
        raise UserError(f"--seed {seed}: must be 0 to {INT64_MAX}")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise UserError(f"--workers {workers}: must be 1 to {MAX_WORKERS}")
    points = sw.expand(base, grid, seeds, seed)
    est = sum(sw.estimate_steps(p.config) for p in points) / ESTIMATE_STEPS_PER_S
    n_workers = workers or (None if scheduler else os.cpu_count())
    if not quiet:
        where = scheduler or f"{n_workers} local workers"
        click.echo(
            f"sweep: {len(points)} runs on {where} -> {out}  "
            f"(rough estimate {est / (n_workers or 1):.0f} s)"
        )

    def report(row, done, total):
        if not quiet:
            extra = (
                f"Lambda {float(row['lambda_mm']):.2f} mm, {row['finger_tips']} tips, "
                f"{row['stop_reason']}"
                if row["status"] == "done"
                else row["error"]
            )
            click.echo(f"  [{done}/{total}] {row['run']}: {row['status']}  {extra}")

    try:
        rows = sw.run_sweep(points, out, workers=workers, scheduler=scheduler, on_result=report)
    except sw.SweepError as err:
        raise UserError(str(err)) from None
    failed = [r for r in rows if r["status"] != "done"]
    if not quiet:
        click.echo(f"{len(rows) - len(failed)} done, {len(failed)} failed -> {out / sw.RESULTS}")
    return rows


@cli.command()
@click.option("--phi", default="0.3", show_default=True, help="comma-separated filling fractions")
@click.option("--seeds", type=int, default=3, show_default=True, help="runs per grid point")
@click.option("--seed", type=int, default=0, show_default=True, help="sweep seed")
@click.option("--width", type=float, help="domain width, mm [100]")
@click.option("--height", type=float, help="domain height, mm [100]")
@click.option("--max-steps", type=int, help="stop each run after this many steps")
@click.option("--geometry", type=click.Choice(["radial", "nozzle", "line"]), help="[radial]")
@preset_option
@click.option(
    "--tilt-deg",
    "tilt_deg",
    metavar="A1,A2",
    help="comma-separated cell tilts, deg (model.tilt_deg; several are swept)",
)
@downhill_option
@click.option("--config", "config_file", type=click.Path(path_type=Path), help="base TOML config")
@click.option(
    "--set",
    "sets",
    multiple=True,
    metavar="KEY=V1,V2",
    help="another swept config key, e.g. --set noise.amplitude=0.02,0.05",
)
@click.option("--workers", type=int, help="local worker processes [one per core]")
@click.option("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
@click.option(
    "--out", type=click.Path(path_type=Path), default=Path("runs/sweep"), show_default=True
)
@click.option("--quiet", "-q", is_flag=True)
def sweep(
    phi,
    seeds,
    seed,
    width,
    height,
    max_steps,
    geometry,
    presets,
    tilt_deg,
    downhill,
    config_file,
    sets,
    workers,
    scheduler,
    out,
    quiet,
) -> None:
    """Run a grid of simulations over phi, seeds and other keys on Dask."""
    tilts = None if tilt_deg is None else _float_list(tilt_deg, "--tilt-deg")
    options = {
        "domain.width_mm": width,
        "domain.height_mm": height,
        "limits.max_steps": max_steps,
        "domain.geometry": geometry,
        "model.downhill": downhill,
        "model.tilt_deg": tilts[0] if tilts and len(tilts) == 1 else None,
    }
    base = build_config(config_file, options, (), presets)
    grid = _sweep_grid(phi, sets)
    if tilts and len(tilts) > 1:  # swept (each checked by the config before any run)
        grid["model.tilt_deg"] = tilts
    rows = _do_sweep(grid, seeds, seed, base, workers, scheduler, out, quiet)
    if any(r["status"] != "done" for r in rows):
        sys.exit(1)


@cli.command()
@click.argument("sweep_dir", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def table(sweep_dir: Path, as_json: bool) -> None:
    """A sweep's results by setting and phi: Lambda, Lambda / theory, tips, pockets
    at the end and at most during the runs, the air's share of the cell at the end
    (%), steps/s and stops."""
    from .analysis import sweep_table
    from .sweep import read_results

    try:
        rows = read_results(sweep_dir)
    except OSError as err:
        raise UserError(f"{sweep_dir}: no sweep results ({err.strerror})") from None
    except (UnicodeDecodeError, csv.Error):
        raise UserError(f"{sweep_dir}: not the results.csv of a sweep (not CSV text)") from None
    try:
        entries = sweep_table(rows)
    except (KeyError, ValueError, TypeError) as err:
        raise UserError(f"{sweep_dir}: not the results.csv of a sweep ({_why(err)})") from None
    if as_json:
        click.echo(json.dumps(entries, indent=2))
        return
    width = max([len("setting")] + [len(e["setting"]) for e in entries])
    click.echo(
        f"{'setting':<{width}}  {'phi':>5} {'n':>3}  {'Lambda mm':>12} {'/theory':>7} "
        f"{'tips':>5} {'pockets':>7} {'most':>5} {'air %':>5} {'steps/s':>8}  stops"
    )
    for e in entries:
        stops = ", ".join(f"{k} {v}" for k, v in sorted(e["stops"].items()))
        if e["failed"]:
            stops += f", failed {e['failed']}"
        if not e["n"]:
            click.echo(f"{e['setting']:<{width}}  {e['phi']:5.3g} {0:3d}  {stops}")
            continue
        lam = f"{e['lambda_mm']:.2f} ± {e['lambda_std_mm']:.2f}"
        click.echo(
            f"{e['setting']:<{width}}  {e['phi']:5.3g} {e['n']:3d}  {lam:>12} "
            f"{e['lambda_ratio']:7.2f} {_mean(e['finger_tips'], 5, 1)} "
            f"{_mean(e['pockets'], 7, 2)} {_mean(e['pockets_most'], 5, 1)} "
            f"{_mean(e['air_share'], 5, 1, 100)} "
            f"{e['steps_per_s']:8.0f}  "
            f"{stops}"
        )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _mean(value: float | None, width: int, decimals: int, scale: float = 1.0) -> str:
    """A table cell (value times scale); '-' where no run recorded the quantity
    (older results)."""
    return f"{'-':>{width}}" if value is None else f"{scale * value:{width}.{decimals}f}"


@cli.group()
def figure() -> None:
    """The paper's figures: fig11 (Lambda against chi) and fig9 (patterns in time);
    tilt (the tilted cell's alignment, Eriksen et al. 2018)."""


@figure.command("fig11")
@click.argument("sweep_dir", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="image [SWEEP_DIR/fig11.png]")
def fig11(sweep_dir: Path, out: Path | None) -> None:
    """Lambda against chi(phi) from a sweep, with the theory line and the fitted slope."""
    out = out or sweep_dir / "fig11.png"
    fit = _fig11(sweep_dir, out)
    lo, hi = fit["fit_phi"]
    click.echo(
        f"fitted slope {fit['slope_cm']:.4f} ± {fit['slope_stderr_cm']:.4f} cm "
        f"over phi {lo:g}-{hi:g} (theory {fit['theory_slope_cm']:.4f} cm, ratio "
        f"{fit['slope_cm'] / fit['theory_slope_cm']:.3f}) -> {out}"
    )


@figure.command("fig9")
@click.argument("sweep_dir", required=False, type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="image [fig9.png in the run dir]")
@click.option("--columns", type=click.IntRange(2, 8), default=4, show_default=True)
@preset_option
def fig9(sweep_dir: Path | None, out: Path | None, columns: int, presets: tuple[str, ...]) -> None:
    """Rows phi = 0.1, 0.3, 0.5 of patterns in time (runs them if no SWEEP_DIR)."""
    if sweep_dir is not None and presets:
        raise UserError("--preset: only without SWEEP_DIR (a sweep's runs are already made)")
    path = _fig9(sweep_dir, out, columns, presets)
    click.echo(str(path))


@figure.command("tilt")
@click.argument("sweep_dir", required=False, type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="image [SWEEP_DIR/tilt.png]")
@click.option(
    "--workers",
    type=int,
    default=1,
    show_default=True,
    help="local worker processes, without SWEEP_DIR",
)
def tilt_figure(sweep_dir: Path | None, out: Path | None, workers: int) -> None:
    """The tilted cell's alignment over tilt x phi (line drainage, air moving downhill):
    orientation and anisotropy, corner patterns, Lambda against tilt. Without
    SWEEP_DIR runs the default sweep (tilt 0-90 deg, phi 0.2-0.5, 3 seeds) into
    runs/tilt first."""
    if sweep_dir is None:
        sweep_dir = Path("runs/tilt")
        base = Config.build(**figures.TILT_BASE)
        grid = {"phi": list(figures.TILT_PHI), "model.tilt_deg": list(figures.TILT_DEG)}
        _do_sweep(grid, figures.TILT_SEEDS, 0, base, workers, None, sweep_dir, False)
    try:
        path, table = figures.tilt(sweep_dir, out)
    except figures.FigureError as err:
        raise UserError(str(err)) from None
    except (KeyError, ValueError, TypeError, csv.Error) as err:
        raise UserError(f"{sweep_dir}: not the results.csv of a sweep ({_why(err)})") from None
    click.echo(
        f"{'G':>6} {'tilt':>5} {'phi':>5} {'n':>2} {'S':>11} {'order':>5} "
        f"{'orient':>6} {'vert':>6} {'Lambda':>6} {'G_c':>6}  alignment"
    )
    for e in table:
        tilt = "-" if e["tilt_deg"] is None else f"{e['tilt_deg']:g}"
        click.echo(
            f"{e['G']:6.3f} {tilt:>5} {e['phi']:5.2f} {e['n']:2d} "
            f"{e['anisotropy']:5.2f}±{e['anisotropy_std']:.2f} {e['order']:5.2f} "
            f"{e['orientation_deg']:6.0f} {e['vertical']:6.2f} {e['lambda_mm']:6.2f} "
            f"{e['G_c']:6.3f}  {e['alignment']}"
        )
    click.echo(str(path))


def _fig11(sweep_dir: Path, out: Path) -> dict[str, Any]:
    try:
        return figures.fig11(sweep_dir, out)
    except figures.FigureError as err:
        raise UserError(str(err)) from None
    except IsADirectoryError:  # a results.csv that is a directory
        raise UserError(f"{sweep_dir}: not a sweep directory (no results.csv)") from None
    except (KeyError, ValueError, TypeError, csv.Error) as err:
        raise UserError(f"{sweep_dir}: not the results.csv of a sweep ({_why(err)})") from None


def _fig9(
    sweep_dir: Path | None, out: Path | None, columns: int, presets: tuple[str, ...] = ()
) -> Path:
    try:
        return figures.fig9(sweep_dir, out, columns, presets)
    except figures.FigureError as err:
        raise UserError(str(err)) from None
    except IsADirectoryError:
        raise UserError(f"{sweep_dir}: not a sweep directory (no results.csv)") from None
    except (KeyError, ValueError, TypeError, csv.Error) as err:  # its results.csv or run files
        raise UserError(f"{sweep_dir}: not a sweep's results and runs ({_why(err)})") from None


def _why(err: Exception) -> str:
    if isinstance(err, KeyError) and err.args and str(err.args[0]).isidentifier():
        return f"no column {err}"  # a row of results.csv without it
    if isinstance(err, UnicodeDecodeError):
        return "not CSV text"
    return str(err).splitlines()[0] if str(err) else type(err).__name__


# fingers reproduce's filling fractions: the paper's 0.1-0.5 and the experiments' wider
# chi range (about 1-6) on either side
REPRODUCE_PHIS = "0.05,0.1,0.2,0.3,0.4,0.5,0.6"


@cli.command()
@click.option(
    "--out", type=click.Path(path_type=Path), default=Path("runs/reproduce"), show_default=True
)
@click.option("--seeds", type=int, default=5, show_default=True)
@click.option(
    "--phi",
    "phis",
    default=REPRODUCE_PHIS,
    show_default=True,
    help="filling fractions, comma-separated (the slope is fitted over 0.1-0.5)",
)
@click.option(
    "--set",
    "sets",
    multiple=True,
    metavar="KEY=VALUE",
    help="a config key for every run, e.g. --set numerics.node_spacing_mm=0.2 (repeatable)",
)
@preset_option
@click.option("--workers", type=int, help="local worker processes [one per core]")
@click.option("--scheduler", help="address of a running Dask scheduler")
def reproduce(
    out: Path,
    seeds: int,
    phis: str,
    sets: tuple[str, ...],
    presets: tuple[str, ...],
    workers: int | None,
    scheduler: str | None,
) -> None:
    """The paper's Fig. 11 and Fig. 9: phi = 0.05 ... 0.6 x seeds on 100 x 100 mm."""
    from .analysis import sweep_table

    grid = {"phi": _float_list(phis, "--phi")}
    base = build_config(None, {}, sets, presets)
    rows = _do_sweep(grid, seeds, 0, base, workers, scheduler, out, False)
    fit = _fig11(out, out / "fig11.png")
    lo, hi = fit["fit_phi"]
    click.echo(
        f"Fig. 11: fitted slope {fit['slope_cm']:.4f} ± {fit['slope_stderr_cm']:.4f} cm over "
        f"phi {lo:g}-{hi:g}, {fit['slope_all_cm']:.4f} cm over every phi "
        f"(paper 0.38 cm, theory {fit['theory_slope_cm']:.4f} cm) -> {out / 'fig11.png'}"
    )
    ratios = [f"{e['phi']:g}: {e['lambda_ratio']:.2f}" for e in sweep_table(rows) if e["n"]]
    click.echo(f"Lambda / theory by phi: {', '.join(ratios)}  (`fingers table {out}`)")
    click.echo(f"Fig. 9: {_fig9(out, out / 'fig9.png', 4)}")


@cli.command()
@click.argument("data", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def calibrate(data: Path, as_json: bool) -> None:
    """Fit Lambda = s chi(phi) to measured (phi, lambda_mm) pairs; A = (s/2)^2.

    DATA is a CSV with columns phi and lambda_mm (others are ignored), such as
    the one `fingers measure --csv` writes once a phi column is added."""
    from .analysis import calibrate as fit

    try:  # utf-8-sig: a spreadsheet's byte-order mark would hide a first column "phi"
        with open(data, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as err:
        raise UserError(f"{data}: {err.strerror}") from None
    except (UnicodeDecodeError, csv.Error):
        raise UserError(f"{data}: not a CSV text file with columns phi and lambda_mm") from None
    if not rows or "phi" not in rows[0] or "lambda_mm" not in rows[0]:
        raise UserError(f"{data}: needs a header with columns phi and lambda_mm")
    try:
        phi = [float(r["phi"]) for r in rows]
        lam = [float(r["lambda_mm"]) for r in rows]
    except (TypeError, ValueError):
        raise UserError(f"{data}: phi and lambda_mm must be numbers on every row") from None
    bad = [p for p in phi if not 0 < p < 1]
    if bad:
        raise UserError(f"{data}: phi = {bad[0]:g} outside the allowed range 0 < phi < 1")
    bad = [v for v in lam if not 0 < v < float("inf")]
    if bad:
        raise UserError(
            f"{data}: lambda_mm = {bad[0]:g} outside the allowed range 0 < lambda_mm < inf"
        )
    if len(phi) < 2:
        raise UserError(f"{data}: need at least two rows")
    result = fit(phi, lam)
    if as_json:
        click.echo(json.dumps(result, indent=2))
        return
    click.echo(
        f"n       {result['n']}\nslope   {result['slope_mm']:.4f} ± "
        f"{result['slope_stderr_mm']:.4f} mm\nA       {result['A_mm2']:.4f} ± "
        f"{result['A_stderr_mm2']:.4f} mm2"
    )


@cli.command()
@click.option(
    "--phi",
    default="0.1,0.2,0.3,0.4,0.5",
    show_default=True,
    help="comma-separated filling fractions",
)
@click.option("--a-mm2", "a_mm2", type=float, default=None, help="A, mm^2 [3.61]")
@click.option(
    "--yield-law",
    type=click.Choice(["linear", "janssen"]),
    default="linear",
    show_default=True,
    help="sigma(L): L, or l (exp(L / l) - 1) (docs/janssen.md)",
)
@click.option(
    "--janssen-length",
    "janssen_mm",
    type=float,
    default=None,
    help="Janssen length l, mm, with --yield-law janssen [5]",
)
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def theory(
    phi: str, a_mm2: float | None, yield_law: str, janssen_mm: float | None, as_json: bool
) -> None:
    """chi (for Janssen its equivalent Lambda / 2 sqrt(A)), Lambda, L_t and R of the
    steady-finger theory (SPEC section 6; docs/janssen.md)."""
    from . import theory as th

    phis = _float_list(phi, "--phi")
    bad = [p for p in phis if not 0.0 < p < 1.0]
    if bad:
        raise UserError(f"--phi {bad[0]:g}: outside the allowed range 0 < phi < 1")
    if a_mm2 is not None and not 0 < a_mm2 < float("inf"):  # also NaN
        raise UserError(f"--a-mm2 {a_mm2:g}: must be > 0 and finite")
    if janssen_mm is not None and yield_law != "janssen":
        raise UserError(f"--janssen-length {janssen_mm:g}: only with --yield-law janssen")
    if yield_law == "janssen":
        janssen_mm = Config.build().model.janssen_length_mm if janssen_mm is None else janssen_mm
        if not 0.0 < janssen_mm < float("inf"):  # also NaN
            raise UserError(
                f"--janssen-length {janssen_mm:g}: must be > 0 and finite "
                "(the linear law is --yield-law linear)"
            )
    rows = th.theory_table(phis, a_mm2 or th.PAPER_A_MM2, janssen_mm)
    if as_json:
        click.echo(json.dumps(rows[0] if len(rows) == 1 else rows, indent=2))
        return
    side = janssen_mm is not None  # the side front L_s: = p for the linear law
    if side:
        click.echo(f"Janssen law, l = {janssen_mm:g} mm (chi: Lambda / 2 sqrt(A))")
    click.echo(
        f"{'phi':>6} {'chi':>7} {'Lambda mm':>10} {'L_t mm':>8} {'R mm':>7}"
        + (f" {'L_s mm':>8}" if side else "")
    )
    for r in rows:
        click.echo(
            f"{r['phi']:6.3f} {r['chi']:7.3f} {r['lambda_mm']:10.3f} {r['Lt_mm']:8.3f} "
            f"{r['R_mm']:7.3f}" + (f" {r['Ls_mm']:8.3f}" if side else "")
        )


def _float_list(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated numbers") from None
    if not values:
        raise UserError(f"{option} {text!r}: expected comma-separated numbers")
    return values


def _int_list(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated integers") from None
    if not values:
        raise UserError(f"{option} {text!r}: expected comma-separated integers")
    return values


@cli.command("config")
@preset_option
@click.option(
    "--comments",
    is_flag=True,
    help="each key's description, unit, default and allowed values as a comment",
)
def show_config(presets: tuple[str, ...], comments: bool) -> None:
    """Print the full default configuration (or a preset's) as TOML: a starting
    point for --config."""
    config = Config.build(preset=presets)
    click.echo(to_commented_toml(config) if comments else config.to_toml(), nl=False)


# -- fingers measure: Lambda and finger statistics from photographs ------------------

MEASURE_NEEDS = "`fingers measure` needs scikit-image: pip install frictional-fingers[image]"


@cli.command("measure")
@click.argument("images", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--mm-per-px",
    "mm_per_px",
    type=float,
    required=True,
    help="scale of the photographs, mm per pixel (> 0)",
)
@click.option(
    "--inlet",
    type=click.Choice(["bottom", "top", "left", "right", "none"]),
    default="bottom",
    show_default=True,
    help="side where the air enters (a strip or nozzle there; its border is no "
    "interface); none: a hole in the plate, the largest air region is kept",
)
@click.option(
    "--crop",
    help="X0,Y0,X1,Y1: the box measured, pixels (x a column, y a row "
    "from the top; X1, Y1 exclusive)",
)
@click.option(
    "--mask",
    type=click.Path(path_type=Path),
    help="image of the cell's inside (non-zero), the size of the photographs",
)
@click.option("--json", "as_json", is_flag=True, help="print a JSON list, one object per image")
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(path_type=Path),
    help="write one row per image (add a phi column for `fingers calibrate`)",
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    help="directory for overlays: <image>-interface.png, the interface on the photo",
)
def measure_images(
    images: tuple[Path, ...],
    mm_per_px: float,
    inlet: str,
    crop: str | None,
    mask: Path | None,
    as_json: bool,
    csv_path: Path | None,
    out: Path | None,
) -> None:
    """Lambda (air area / interface length), finger widths, tips, orientation and
    wavelength from photographs of a cell: air bright, compact front dark, sediment
    grey. Every image is measured before anything is written."""
    try:
        import skimage  # noqa: F401
    except ImportError:
        raise UserError(MEASURE_NEEDS) from None
    from . import measure as ms

    try:
        box = ms.parse_crop(crop) if crop is not None else None
        ms.check_outputs(csv_path, out)
        results = ms.measure_files(list(images), mm_per_px, inlet, box, mask)
    except ms.MeasureError as err:
        raise UserError(str(err)) from None
    if out is not None:
        ms.write_overlays(list(images), results, out, box)
    if csv_path is not None:
        ms.write_csv(csv_path, results)
    if as_json:
        click.echo(json.dumps([m.as_dict() for m in results], indent=2))
        return
    for m in results:
        click.echo(
            f"{m.image}  Lambda {m.lambda_mm:.3f} mm  air {m.air_area_mm2:.1f} mm2  "
            f"interface {m.perimeter_mm:.1f} mm  width {m.finger_width_mm:.2f} mm  "
            f"tips {m.tips}  orientation {m.orientation_deg:.0f} deg (anisotropy "
            f"{m.anisotropy:.2f})  wavelength {m.wavelength_mm:.1f} mm"
        )
