"""The ``fingers`` command."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import click

from . import __version__, runner, storage
from .config import Config, ConfigError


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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fingers")
def cli() -> None:
    """Frictional fingers in a Hele-Shaw cell (Eriksen et al., PRE 92, 032203, 2015)."""


def _parse_sets(items: tuple[str, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise UserError(f"--set {item!r}: expected KEY=VALUE, e.g. noise.amplitude=0.02")
        key, value = item.split("=", 1)
        out[key.strip()] = _scalar(value.strip())
    return out


def _scalar(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def build_config(config_file: Path | None, options: dict[str, Any], sets: tuple[str, ...]) -> Config:
    """Config from an optional TOML file, then ``--set`` pairs, then named options."""
    overrides = _parse_sets(sets)
    overrides.update({k: v for k, v in options.items() if v is not None})
    if config_file is not None:
        try:
            text = Path(config_file).read_text()
        except OSError as err:
            raise UserError(f"--config {config_file}: {err.strerror}") from None
        return Config.from_toml(text, **overrides)
    return Config.build(**overrides)


@cli.command()
@click.option("--phi", type=float, help="filling fraction, 0 < phi < 1 [0.3]")
@click.option("--seed", type=int, help="random seed, >= 0 [0]")
@click.option("--width", "width", type=float, help="domain width, mm [100]")
@click.option("--height", "height", type=float, help="domain height, mm [100]")
@click.option("--max-steps", type=int, help="stop after this many steps")
@click.option("--name", help="run name [radial-phi<phi>-seed<seed>]")
@click.option("--config", "config_file", type=click.Path(path_type=Path),
              help="TOML config file (see `fingers config`)")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="any config key, e.g. --set noise.amplitude=0.02 (repeatable)")
@click.option("--out", type=click.Path(path_type=Path), help="run directory [runs/<name>]")
@click.option("--quiet", "-q", is_flag=True, help="no progress output")
@click.option("--force", is_flag=True, help="overwrite an existing run in --out")
def run(phi, seed, width, height, max_steps, name, config_file, sets, out, quiet, force) -> None:
    """Run one simulation; write summary.json and pattern.png into the run directory."""
    options = {"phi": phi, "seed": seed, "domain.width_mm": width, "domain.height_mm": height,
               "limits.max_steps": max_steps, "name": name}
    config = build_config(config_file, options, sets)
    out = out or Path("runs") / config.run_name
    if (out / "run.h5").exists() and not force:
        raise UserError(f"{out} already holds a run; use `fingers resume {out}` to continue it "
                        "or --force to start over")
    _guarded(lambda: runner.run_to_directory(config, out, quiet=quiet), out, quiet)


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--quiet", "-q", is_flag=True, help="no progress output")
def resume(directory: Path, quiet: bool) -> None:
    """Continue an interrupted run from its last checkpoint."""
    data = storage.open_run(directory)
    if data.finished:
        raise UserError(f"{directory}: the run has finished ({data.summary['stop_reason']}); "
                        "nothing to resume")
    _guarded(lambda: runner.resume_directory(directory, quiet=quiet), directory, quiet)


def _guarded(start, out: Path, quiet: bool) -> None:
    """Run ``start()``; on SIGINT/SIGTERM say how to resume and exit 128 + signal."""
    try:
        summary = start()
    except runner.Interrupted as stop:
        click.echo(f"fingers: {stop}", err=True)
        sys.exit(128 + stop.signum)
    except OSError as err:
        raise UserError(f"{out}: {err.strerror or err}") from None
    if not quiet:
        click.echo(_format_summary(summary, out))


def _format_summary(s: dict[str, Any], out: Path) -> str:
    return "\n".join([
        f"run        {s['name']}  ->  {out}",
        f"stopped    {s['stop_reason']} after {s['steps']} steps "
        f"({s['wall_s']:.2f} s, {s['steps_per_s']:.0f} steps/s)",
        f"air        {s['air_area_mm2']:.1f} mm2, perimeter {s['perimeter_mm']:.1f} mm, "
        f"{s['nodes']} nodes ({s['stagnant_nodes']} stagnant)",
        f"Lambda     {s['lambda_mm']:.3f} mm  (theory {s['lambda_theory_mm']:.3f} mm, "
        f"ratio {s['lambda_mm'] / s['lambda_theory_mm']:.2f})",
        f"mass       drift {s['mass_relative_drift']:.1e}, in air {s['mass_in_air']:.3f} mm2",
    ])


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--snapshots", "which", help="comma-separated snapshot indices [5 evenly spread]")
@click.option("--count", type=click.IntRange(1, 50), default=5, show_default=True,
              help="number of evenly spread snapshots")
@click.option("--out", type=click.Path(path_type=Path), help="output directory [DIRECTORY]")
def plot(directory: Path, which: str | None, count: int, out: Path | None) -> None:
    """Write snapshots.png, pressure.png (p_min(t)) and lambda.png for a run."""
    from .plotting import write_plots

    data = storage.open_run(directory)
    n = len(data.snapshot_info)
    indices = None
    if which:
        indices = [int(v) for v in _float_list(which, "--snapshots")]
        bad = [k for k in indices if not -n <= k < n]
        if bad:
            raise UserError(f"--snapshots {bad[0]}: the run has {n} snapshots (0 to {n - 1})")
    for path in write_plots(data, out or data.path.parent, indices, count):
        click.echo(str(path))


@cli.command()
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--gif", is_flag=True, help="write a GIF instead of an MP4")
@click.option("--fps", type=click.IntRange(1, 120), default=10, show_default=True)
@click.option("--out", type=click.Path(path_type=Path), help="movie file [DIRECTORY/growth.mp4]")
def movie(directory: Path, gif: bool, fps: int, out: Path | None) -> None:
    """Write a movie of the growth, one frame per snapshot."""
    from .plotting import write_movie

    data = storage.open_run(directory)
    if not data.snapshot_info:
        raise UserError(f"{directory}: the run file has no snapshots")
    path = out or data.path.parent / ("growth.gif" if gif else "growth.mp4")
    frames = write_movie(data, path, fps=fps)
    click.echo(f"{path}  ({frames} frames)")


@cli.command()
@click.option("--phi", default="0.1,0.2,0.3,0.4,0.5", show_default=True,
              help="comma-separated filling fractions")
@click.option("--a-mm2", "a_mm2", type=float, default=None, help="A, mm^2 [3.61]")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def theory(phi: str, a_mm2: float | None, as_json: bool) -> None:
    """chi, Lambda, L_t and R of the steady-finger theory (SPEC section 6)."""
    from . import theory as th

    phis = _float_list(phi, "--phi")
    bad = [p for p in phis if not 0.0 < p < 1.0]
    if bad:
        raise UserError(f"--phi {bad[0]:g}: outside the allowed range 0 < phi < 1")
    if a_mm2 is not None and a_mm2 <= 0:
        raise UserError(f"--a-mm2 {a_mm2:g}: must be > 0")
    rows = th.theory_table(phis, a_mm2 or th.PAPER_A_MM2)
    if as_json:
        click.echo(json.dumps(rows[0] if len(rows) == 1 else rows, indent=2))
        return
    click.echo(f"{'phi':>6} {'chi':>7} {'Lambda mm':>10} {'L_t mm':>8} {'R mm':>7}")
    for r in rows:
        click.echo(f"{r['phi']:6.3f} {r['chi']:7.3f} {r['lambda_mm']:10.3f} {r['Lt_mm']:8.3f} "
                   f"{r['R_mm']:7.3f}")


def _float_list(text: str, option: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated numbers") from None


@cli.command("config")
def show_config() -> None:
    """Print the full default configuration as TOML (a starting point for --config)."""
    click.echo(Config.build().to_toml(), nl=False)
