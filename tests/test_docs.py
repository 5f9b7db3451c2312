"""The documentation: the README's size and links, the generated configuration
reference, and ``fingers config --comments``."""

import importlib.util
import re
import tomllib
from pathlib import Path

from click.testing import CliRunner

from commands import cli_commands
from frictional_fingers.cli import cli
from frictional_fingers.config import Config, describe_keys, to_commented_toml

ROOT = Path(__file__).resolve().parent.parent


def _dotted(data, prefix=""):
    for key, value in data.items():
        if isinstance(value, dict):
            yield from _dotted(value, f"{prefix}{key}.")
        else:
            yield prefix + key


def test_config_comments_parse_back_to_the_same_config():
    for preset in ((), ("fine",), ("experiment", "closed")):
        args = ["config", "--comments"] + [a for p in preset for a in ("--preset", p)]
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 0, result.output
        assert Config.from_toml(result.output) == Config.build(preset=list(preset))


def test_config_comments_describe_every_key_above_it():
    text = to_commented_toml(Config.build(**{"limits.max_steps": 5, "domain.open_walls": "top"}))
    lines = text.splitlines()
    plain = Config().to_toml()
    for key in _dotted(tomllib.loads(plain)):
        name = key.rsplit(".", 1)[-1]
        at = next(i for i, line in enumerate(lines) if line.startswith(f"{name} = "))
        above = " ".join(lines[max(at - 6, 0) : at])
        assert lines[at - 1].startswith("# ") and "allowed:" in above, key
    assert "max_steps = 5" in lines and 'open_walls = ["top"]' in lines
    assert "# name is unset" in lines  # an unset key is a comment: still valid TOML
    assert "unit mm;" in text and "allowed: number > 0 and < 1" in text


def test_describe_keys_units_and_ranges():
    keys = {d["key"]: d for d in describe_keys()}
    assert keys["phi"]["allowed"] == "number > 0 and < 1"
    assert keys["domain.width_mm"]["unit"] == "mm" and keys["domain.width_mm"]["default"] == 100
    assert keys["numerics.deposit"]["allowed"] == "one of link, wedge, wedge_front"
    assert keys["domain.edge_stop"]["allowed"].endswith("or unset")
    assert keys["flow.flux_mm3_per_s"]["unit"] == "mm³/s"
    assert all(d["description"] for d in keys.values())


def _reference_module():
    spec = importlib.util.spec_from_file_location(
        "docs_reference", ROOT / "docs" / "gen" / "reference.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_configuration_reference_lists_every_key_fingers_config_prints():
    reference = _reference_module().config_reference_markdown()
    result = CliRunner().invoke(cli, ["config"])
    keys = list(_dotted(tomllib.loads(result.output)))
    assert len(keys) > 30
    for key in keys:
        assert f"| `{key}` |" in reference, key
    for d in describe_keys():  # the unset ones too, with unit, range and meaning
        row = next(line for line in reference.splitlines() if line.startswith(f"| `{d['key']}` |"))
        assert d["allowed"].split(",")[0] in row and d["description"][:20] in row


def test_the_cli_reference_has_every_command():
    text = _reference_module().cli_markdown()
    for command in sorted(cli_commands()):
        assert f"### `fingers {command}`" in text, command
    assert "--comments" in text


def test_the_readme_is_short_and_shows_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text) <= 10_000, len(text)
    assert "make run" in text and "make test" in text
    assert "<!-- results:readme:start -->" in text and "<!-- results:readme:end -->" in text
    assert "10.1103/PhysRevE.92.032203" in text


def test_every_link_from_the_readme_into_the_repository_resolves():
    text = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)\s#]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert any(t.startswith("docs/") for t in local)
    for target in local:
        assert (ROOT / target).is_file(), target


def test_every_page_in_the_docs_nav_exists_or_is_generated():
    nav = re.findall(r":\s+(\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M)
    generated = {"api.md"}  # written by docs/gen/pages.py at build time
    assert "configuration.md" in nav and "model.md" in nav
    for page in nav:
        assert page in generated or (ROOT / "docs" / page).is_file(), page


def test_the_readme_speed_table_is_the_benchmark_script_s():
    """The README's ratios against 0.4.0 are written by run_benchmarks.py
    --write-readme: a row for every case of the full run, with its ratio."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "run_benchmarks", ROOT / "benchmarks" / "run_benchmarks.py"
    )
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    text = (ROOT / "README.md").read_text()
    start, end = bench.README_MARKERS
    block = text.split(start, 1)[1].split(end, 1)[0]
    names = [c["name"] for c in bench.cases()]
    rows = [line for line in block.splitlines() if line.startswith("| ") and "---" not in line]
    assert [row.split("|")[1].strip() for row in rows[1:]] == names
    assert "--write-readme" in block
