"""The results tables of docs/validation.md and README.md have the format that
docs/scripts/results.py writes: its header, its row labels, cells that
parse as the numbers it writes, and the line with the commands and the
version under each table. No sweep runs here; the script's own format and
parse functions do the checking, so a table edited by hand into another
shape fails."""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "validation.md"
README = ROOT / "README.md"


@pytest.fixture(scope="module")
def results():
    spec = importlib.util.spec_from_file_location(
        "docs_scripts_results", ROOT / "docs" / "scripts" / "results.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look the module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_the_validation_page_holds_every_table_in_the_script_s_format(results):
    assert results.check_page(DOC, "doc") == []
    text = DOC.read_text()
    for spec in results.SPECS:
        if spec.page == "doc":
            assert results.find_block(text, spec.name) is not None, spec.name


def test_the_readme_table_has_the_script_s_format(results):
    text = README.read_text()
    if not results.readme_has_markers(text):
        pytest.skip("README.md has no <!-- results:readme:start --> marker yet")
    assert results.check_page(README, "readme") == []


def test_the_version_under_each_table_is_a_package_version(results):
    for path, page in ((DOC, "doc"), (README, "readme")):
        text = path.read_text()
        for spec in results.SPECS:
            block = results.find_block(text, spec.name) if spec.page == page else None
            if block is None:
                continue
            m = results.PROVENANCE.match(results.parse_block(block)["provenance"])
            assert m and re.fullmatch(r"\d+\.\d+\.\d+\S*", m.group(2)), (path.name, spec.name)


def _committed(results, name):
    return results.find_block(DOC.read_text(), name)


def test_a_table_edited_into_another_shape_fails(results):
    spec = results.SPEC["fig11"]
    block = _committed(results, "fig11")
    assert results.check_block(spec, block) == []
    lines = block.splitlines()
    row = next(i for i, ln in enumerate(lines) if ln.startswith("| 0.3 |"))
    cells = lines[row].split("|")
    edits = {
        "a renamed column": block.replace("| Λ / theory |", "| ratio |", 1),
        "a dropped column": "\n".join(
            "|".join([*ln.split("|")[:-2], ""]) if ln.startswith("|") else ln for ln in lines
        ),
        "a dropped row": "\n".join(ln for i, ln in enumerate(lines) if i != row),
        "a renamed row": block.replace("\n| 0.3 |", "\n| 0.30 |", 1),
        "a cell that is no number": "\n".join(
            "|".join([*cells[:4], " about 1 ", *cells[5:]]) if i == row else ln
            for i, ln in enumerate(lines)
        ),
        "a number with its spread dropped": re.sub(
            r"(\| 0\.3 \| \d+\.\d+) ± \d+\.\d+", r"\1", block, count=1
        ),
        "no line with the commands": "\n".join(
            ln for ln in lines if not ln.startswith("*Commands:")
        ),
        "the note reworded": re.sub(r"Fitted slope", "Slope", block, count=1),
    }
    for what, edited in edits.items():
        assert edited != block, what
        assert results.check_block(spec, edited), what


def test_format_and_parse_agree(results):
    """A table the script formats parses back to its cells, notes and commands."""
    spec = results.SPEC["readme"]
    rows = [[f"{p:g}", "5.23 ± 0.15", "5.34", "0.98", "4.3"] for p in results.REPRODUCE_PHIS]
    note = results.format_note(spec.notes[0], "0.360 ± 0.005", "0.318")
    block = results.format_table(spec, rows, [note], ["fingers reproduce"], "0.4.0")
    parsed = results.parse_block(block)
    assert tuple(parsed["header"]) == spec.header
    assert parsed["rows"] == rows
    assert parsed["notes"] == [note]
    assert "`fingers reproduce`" in parsed["provenance"]
    # and the script refuses to write a row that is not in the spec
    with pytest.raises(ValueError):
        results.format_table(spec, rows[:-1], [note], ["fingers reproduce"], "0.4.0")


def test_writing_a_table_changes_only_its_block(results):
    text = "before\n<!-- results:flat:start -->\nold\n<!-- results:flat:end -->\nafter\n"
    new = results.replace_block(text, "flat", "new table\n")
    assert new == (
        "before\n<!-- results:flat:start -->\nnew table\n<!-- results:flat:end -->\nafter\n"
    )
    assert results.find_block("no markers here", "flat") is None


def test_the_validation_page_stays_a_report(results):
    """What holds now, not its history: at most 30,000 characters (the history
    is docs/notes/validation-history.md)."""
    assert len(DOC.read_text()) <= 30_000


def test_every_image_the_notes_show_exists():
    shown = 0
    for page in sorted((ROOT / "docs" / "notes").glob("*.md")):
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", page.read_text()):
            assert (page.parent / target).is_file(), f"{page.name}: {target}"
            shown += 1
    assert shown > 0
