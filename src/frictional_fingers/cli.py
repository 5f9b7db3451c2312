"""The ``fingers`` command."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import click

from . import __version__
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
    except (ConfigError, UserError) as err:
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
def run(phi, seed, width, height, max_steps, name, config_file, sets, out, quiet) -> None:
    """Run one simulation; write summary.json and pattern.png into the run directory."""
    options = {"phi": phi, "seed": seed, "domain.width_mm": width, "domain.height_mm": height,
               "limits.max_steps": max_steps, "name": name}
    config = build_config(config_file, options, sets)
    out = out or Path("runs") / config.run_name
    summary = run_to_directory(config, out, quiet=quiet)
    if not quiet:
        click.echo(_format_summary(summary, out))


def run_to_directory(config: Config, out: Path, quiet: bool = True) -> dict[str, Any]:
    """Run ``config`` to its end and write summary.json, pattern.png and config.toml."""
    from .plotting import save_pattern
    from .simulation import Simulation

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"--out {out}: {err.strerror}") from None
    (out / "config.toml").write_text(config.to_toml())
    sim = Simulation(config)
    progress = None if quiet or not sys.stderr.isatty() else _Progress()
    sim.run(chunk=5000, callback=progress)
    if progress is not None:
        progress.close()
    summary = sim.summary()
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    title = (f"phi = {config.phi:g}, seed {config.seed}, {summary['steps']} steps, "
             f"Lambda = {summary['lambda_mm']:.2f} mm (theory {summary['lambda_theory_mm']:.2f})")
    save_pattern(out / "pattern.png", sim, title=title)
    return summary


class _Progress:
    """One status line on the terminal, rewritten after each chunk of steps."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self, sim) -> None:
        elapsed = time.perf_counter() - self.t0
        rate = sim.steps / elapsed if elapsed > 0 else 0.0
        line = (f"\r{sim.steps:>9d} steps  {rate:>8.0f} steps/s  air {sim.air_area_mm2:8.1f} mm2"
                f"  nodes {sim.n_nodes:6d}  Lambda {sim.lambda_mm:5.2f} mm")
        click.echo(line, nl=False, err=True)

    def close(self) -> None:
        click.echo("", err=True)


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
