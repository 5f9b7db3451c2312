"""The results tables of docs/validation.md and README.md, measured again.

    python docs/scripts/results.py [--out runs/results] [--workers 1] [--only fig11,fig9]
    python docs/scripts/results.py --quick      # small cells, one or two seeds: a test of the
                                                # pipeline; writes copies of the pages into --out
    python docs/scripts/results.py --check      # the committed tables have this script's format

Each table lies between ``<!-- results:NAME:start -->`` and
``<!-- results:NAME:end -->`` in docs/validation.md (README.md: NAME =
readme; a README without those markers is skipped, with a note). The script
runs the commands behind the tables (``fingers reproduce``, ``fingers
sweep`` and ``fingers table --json``, and a few measurements through the
Python API that the command uses), writes each table with a line under it
that gives the commands and the package version, and leaves the rest of
the pages alone. The sweeps go to ``--out``; a second run of the script
reuses the finished runs there (``fingers sweep`` skips them). A change of
defaults means running this script once.

``--check`` only reads the pages: every table must have the header, the row
labels and the kinds of cells (numbers that parse) that this script writes.
tests/test_results_tables.py calls the same functions.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "validation.md"
README = ROOT / "README.md"
SCRIPT = "python docs/scripts/results.py"
PHIS = (0.1, 0.2, 0.3, 0.4, 0.5)
# fingers reproduce's: the paper's phi and the experiments' wider chi range
REPRODUCE_PHIS = (0.05, *PHIS, 0.6)
FIG9_PHIS = (0.1, 0.3, 0.5)
CONVERGENCE_PHIS = (0.1, 0.3, 0.5)
CONVERGENCE_SPACINGS = (0.4, 0.2, 0.1)

# ---------------------------------------------------------------------------
# the format: what a table looks like, written and parsed by the same code

NUM = r"[-+]?\d+(?:\.\d+)?"
# the kinds of cells: name -> regular expression of a whole cell
KINDS: dict[str, str] = {
    "label": r".+",  # a row's name (fixed by the spec)
    "num": NUM,  # 0.93
    "pm": rf"{NUM} ± {NUM}",  # 5.23 ± 0.15
    "pct": rf"{NUM} %",  # 69 %
    "dpct": rf"[-+]{NUM} %",  # +6.9 %
    "of": r"\d+ of \d+",  # 3 of 8
    "range": rf"{NUM}(?: \(\d+-\d+\))?",  # 4.2 (3-6)
    "sci": r"\d(?:\.\d+)?e[-+]\d+|0",  # 3.6e-16
    "int": r"\d+",
    "num3": rf"(?:{NUM}|–)(?: / (?:{NUM}|–)){{2}}",  # 0.93 / 0.98 / 0.92
    "numdash": rf"{NUM}|–",  # a number, or – (not reached)
    "stops": r"[a-z_]+ \d+(?:, [a-z_]+ \d+)*",  # edge 7, all_stagnant 1
    "yesno": r"yes|no",
}
# placeholders in the notes under a table: {num}, {pm}, ... as the cells
# the line under a table: the commands (at least one in backticks) and the version
PROVENANCE = re.compile(
    r"^\*Commands: (.*`[^`]+`.*) \(frictional-fingers (\d+\.\d+\S*); "
    r"written by `python docs/scripts/results\.py`\)\.\*$"
)


@dataclass(frozen=True)
class Spec:
    """One table: its page, header, cell kinds, row labels and notes under it."""

    name: str
    page: str  # "doc" or "readme"
    header: tuple[str, ...]
    kinds: tuple[str, ...]
    rows: tuple[str, ...]  # the first cell of each row, in order
    notes: tuple[str, ...] = ()  # lines under the table, with {kind} placeholders

    def __post_init__(self):
        assert len(self.header) == len(self.kinds), self.name
        assert all(k in KINDS for k in self.kinds), self.name


def _phi_rows(phis: Sequence[float]) -> tuple[str, ...]:
    return tuple(f"{p:g}" for p in phis)


READINGS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # row label -> the sweep's --set options (each sweep also carries edge_stop=front)
    ("defaults", ()),
    ("`numerics.deposit=link`", ("numerics.deposit=link",)),
    (
        "`numerics.deposit=link`, `numerics.front_stretch=false` (the SPEC read literally)",
        ("numerics.deposit=link", "numerics.front_stretch=false"),
    ),
    ("`numerics.deposit=wedge_front`", ("numerics.deposit=wedge_front",)),
    ("`numerics.front_stretch=false`", ("numerics.front_stretch=false",)),
    ("`numerics.front_stretch_area=annulus`", ("numerics.front_stretch_area=annulus",)),
    ("`numerics.mobile_nodes=7` (the paper's whole segment)", ("numerics.mobile_nodes=7",)),
    ("`numerics.thickness_noise_mode=per_move`", ("numerics.thickness_noise_mode=per_move",)),
    ("`numerics.thickness_noise_mode=per_update`", ("numerics.thickness_noise_mode=per_update",)),
    (
        "`numerics.thickness_noise_mode=per_evaluation`",
        ("numerics.thickness_noise_mode=per_evaluation",),
    ),
    ("`numerics.curvature_fit=least_squares`", ("numerics.curvature_fit=least_squares",)),
    ("`numerics.max_thickness_factor=1.25`", ("numerics.max_thickness_factor=1.25",)),
)

EXPERIMENT_ROWS = ("line drainage, φ = 0.43", "nozzle, φ = 0.2", "nozzle, φ = 0.43")
FLAT_ROWS = (
    "line, 60 mm × 60 mm, φ = 0.45",
    "line, 60 mm × 60 mm, φ = 0.5",
    "line, 60 mm × 60 mm, φ = 0.55",
    "line, 60 mm × 60 mm, φ = 0.5, `--preset fine` (δ = 0.2 mm)",
    "line, the experiment's cell, φ = 0.5",
)
WALL_ROWS = (
    "nozzle half-disc, φ = 0.2: height / half-width",
    "nozzle half-disc, φ = 0.43: height / half-width",
    "disc, φ = 0.2: spread of the radius about its centroid (mm)",
)
MASS_ROWS = (
    "central injection, φ = 0.1 … 0.5 × 8 seeds",
    "the experiment's cell: line and nozzle",
    "the readings' sweeps",
)

SPECS: tuple[Spec, ...] = (
    Spec(
        "readme",
        "readme",
        ("φ", "Λ (mm)", "theory (mm)", "Λ / theory", "most pockets per run"),
        ("label", "pm", "num", "num", "num"),
        _phi_rows(REPRODUCE_PHIS),
        (
            "Fitted slope of Λ against χ(φ) over φ = 0.1-0.5: {pm} cm "
            "(over every φ: {num} cm; paper 0.38 cm).",
        ),
    ),
    Spec(
        "fig11",
        "doc",
        (
            "φ",
            "Λ (mm)",
            "theory (mm)",
            "Λ / theory",
            "finger tips at the end",
            "most pockets per run",
            "stops",
        ),
        ("label", "pm", "num", "num", "num", "num", "stops"),
        _phi_rows(REPRODUCE_PHIS),
        (
            "Fitted slope of Λ against χ(φ) through the origin over φ = 0.1-0.5: "
            "**{pm} cm**; over every φ: {num} cm "
            "(theory 2 sqrt(A) = {num} cm; paper 0.38 cm).",
            "On 200 mm × 200 mm, to the first wall, φ = 0.05 gives Λ = {pm} mm, "
            "{num} of the theory.",
        ),
    ),
    Spec(
        "fig9",
        "doc",
        (
            "φ",
            "runs",
            "Λ / theory at the first wall",
            "A_air / C at the end / theory",
            "finger tips at the end",
            "most pockets per run (range)",
            "runs closing a pocket",
            "pockets at the end",
            "air share at the end",
            "stops",
        ),
        ("label", "int", "num", "num", "num", "range", "of", "num", "pct", "stops"),
        _phi_rows(PHIS),
        (
            "Fitted slope through the origin: {num} cm at the first wall, {num} cm for "
            "A_air / C at the end (paper 0.38 cm).",
        ),
    ),
    Spec(
        "convergence",
        "doc",
        (
            "φ",
            "runs",
            "Λ at δ = 0.4 mm (mm)",
            "Λ at δ = 0.2 mm (mm)",
            "Λ at δ = 0.1 mm (mm)",
            "change 0.4 → 0.2",
            "change 0.2 → 0.1",
            "finger tips at δ = 0.4 / 0.2 / 0.1",
        ),
        ("label", "int", "pm", "pm", "pm", "dpct", "dpct", "num3"),
        _phi_rows(CONVERGENCE_PHIS),
        ("The largest change of a halving is {dpct}, at φ = {num}.",),
    ),
    Spec(
        "experiment",
        "doc",
        (
            "injection",
            "runs",
            "far side reached",
            "Λ (mm)",
            "Λ / theory",
            "finger tips",
            "pockets at the end (range)",
            "air share at the end",
        ),
        ("label", "int", "of", "pm", "num", "num", "range", "pct"),
        EXPERIMENT_ROWS,
    ),
    Spec(
        "flat",
        "doc",
        ("line drainage", "far side reached", "Λ / theory", "stops"),
        ("label", "of", "num", "stops"),
        FLAT_ROWS,
    ),
    Spec(
        "walls",
        "doc",
        ("noise-free run", "at 50 mm² of air", "at 150 mm²", "at 300 mm²"),
        ("label", "numdash", "numdash", "numdash"),
        WALL_ROWS,
    ),
    Spec(
        "front",
        "doc",
        ("front at φ = 0.3", "measured (mm)", "theory (mm)"),
        ("label", "pm", "num"),
        ("tips, κ > 0.25 /mm", "sides, -0.05 < κ < 0.05 /mm"),
    ),
    Spec(
        "mass",
        "doc",
        (
            "runs",
            "runs",
            "largest relative mass drift",
            "largest mass left in air (mm²)",
            "self-crossings",
        ),
        ("label", "int", "sci", "sci", "int"),
        MASS_ROWS,
    ),
    Spec(
        "resume",
        "doc",
        ("run", "steps", "interrupted at step", "summary equal", "final chain equal"),
        ("label", "int", "int", "yesno", "yesno"),
        ("`fingers run` (φ = 0.3, seed 0)",),
    ),
    Spec(
        "readings",
        "doc",
        (
            "reading",
            "Λ / theory at φ = 0.1 / 0.3 / 0.5",
            "finger tips at the first wall",
            "φ = 0.5 runs reaching a wall",
        ),
        ("label", "num3", "num3", "of"),
        tuple(label for label, _ in READINGS),
    ),
)
SPEC = {s.name: s for s in SPECS}


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _note_regex(template: str) -> re.Pattern[str]:
    parts = re.split(r"\{(\w+)\}", template)
    out = []
    for i, part in enumerate(parts):
        out.append(f"(?:{KINDS[part]})" if i % 2 else re.escape(part))
    return re.compile("^" + "".join(out) + "$")


def format_note(template: str, *values: str) -> str:
    """A note line: the template with its placeholders filled in order."""
    names = re.findall(r"\{(\w+)\}", template)
    assert len(names) == len(values), (template, values)
    text = template
    for value in values:
        text = re.sub(r"\{\w+\}", lambda _m, v=value: v, text, count=1)
    return text


def provenance(commands: Sequence[str], version: str) -> str:
    # a command in backticks; an entry that has backticks already is prose around them
    joined = "; ".join(c if "`" in c else f"`{c}`" for c in commands)
    return f"*Commands: {joined} (frictional-fingers {version}; written by `{SCRIPT}`).*"


def format_table(
    spec: Spec,
    rows: Sequence[Sequence[str]],
    notes: Sequence[str],
    commands: Sequence[str],
    version: str,
) -> str:
    """The markdown block between a table's markers: table, notes, provenance line."""
    lines = ["| " + " | ".join(spec.header) + " |", "|" + "---|" * len(spec.header)]
    for row in rows:
        lines.append("| " + " | ".join(row) + " |")
    block = "\n".join(lines) + "\n\n"
    for note in notes:
        block += note + "\n\n"
    block += provenance(commands, version) + "\n"
    problems = check_block(spec, block)
    if problems:
        raise ValueError(f"table {spec.name}: " + "; ".join(problems))
    return block


def parse_block(block: str) -> dict:
    """A block's parts: header, rows (lists of cells), notes and provenance line."""
    lines = block.strip().splitlines()
    table = [ln for ln in lines if ln.startswith("|")]
    rest = [ln.strip() for ln in lines if ln.strip() and not ln.startswith("|")]
    out: dict = {
        "header": _cells(table[0]) if table else [],
        "separator": None,
        "rows": [],
        "notes": rest[:-1],
        "provenance": rest[-1] if rest else "",
    }
    if len(table) > 1:
        out["separator"] = table[1]
        out["rows"] = [_cells(ln) for ln in table[2:]]
    return out


def check_block(spec: Spec, block: str) -> list[str]:
    """What differs from the format this script writes (empty if nothing)."""
    p = parse_block(block)
    problems = []
    if tuple(p["header"]) != spec.header:
        problems.append(f"header {p['header']} is not {list(spec.header)}")
    sep = p["separator"] or ""
    if not re.fullmatch(r"\|(?:\s*:?-+:?\s*\|)+", sep.strip()) or len(_cells(sep)) != len(
        spec.header
    ):
        problems.append("no separator line under the header")
    labels = tuple(r[0] if r else "" for r in p["rows"])
    if labels != spec.rows:
        problems.append(f"rows {list(labels)} are not {list(spec.rows)}")
    for row in p["rows"]:
        if len(row) != len(spec.header):
            problems.append(f"row {row[0]!r}: {len(row)} cells, not {len(spec.header)}")
            continue
        for cell, kind, head in zip(row, spec.kinds, spec.header):
            if not re.fullmatch(KINDS[kind], cell):
                problems.append(f"row {row[0]!r}, column {head!r}: {cell!r} is not a {kind}")
    if len(p["notes"]) != len(spec.notes):
        problems.append(f"{len(p['notes'])} note lines, not {len(spec.notes)}")
    else:
        for note, template in zip(p["notes"], spec.notes):
            if not _note_regex(template).match(note):
                problems.append(f"note {note!r} does not read {template!r}")
    if not PROVENANCE.match(p["provenance"]):
        problems.append(f"no line with the commands and the version: {p['provenance']!r}")
    return problems


def markers(name: str) -> tuple[str, str]:
    return f"<!-- results:{name}:start -->", f"<!-- results:{name}:end -->"


def find_block(text: str, name: str) -> str | None:
    """The text between a table's markers, or None if the page has no markers."""
    start, end = markers(name)
    i, j = text.find(start), text.find(end)
    if i < 0 or j < 0 or j < i:
        return None
    return text[i + len(start) : j]


def replace_block(text: str, name: str, block: str) -> str:
    start, end = markers(name)
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise KeyError(name)
    return text[: i + len(start)] + "\n" + block + text[j:]


def check_page(path: Path, page: str, required: bool = True) -> list[str]:
    """Problems of every table of ``page`` ("doc" or "readme") in the file at ``path``."""
    text = path.read_text()
    problems = []
    for spec in SPECS:
        if spec.page != page:
            continue
        block = find_block(text, spec.name)
        if block is None:
            if required:
                problems.append(f"{path.name}: no markers for table {spec.name}")
            continue
        problems += [f"{path.name}, table {spec.name}: {p}" for p in check_block(spec, block)]
    return problems


def readme_has_markers(text: str) -> bool:
    return find_block(text, "readme") is not None


# ---------------------------------------------------------------------------
# numbers as the tables show them


def f2(x: float) -> str:
    return f"{x:.2f}"


def pm(mean: float, std: float, digits: int = 2) -> str:
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def pct(share: float) -> str:
    return f"{100 * share:.0f} %"


def sci(x: float) -> str:
    return "0" if x == 0 else f"{x:.1e}"


def stops_text(stops: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(stops.items(), key=lambda kv: -kv[1]))


def mean_range(values: Sequence[float]) -> str:
    if not values:
        return "0"
    return f"{statistics.mean(values):.1f} ({int(min(values))}-{int(max(values))})"


def slope_cm(chi: Sequence[float], lam_mm: Sequence[float]) -> float:
    """Slope of Lambda (cm) against chi through the origin, as `fingers figure fig11`."""
    return sum(x * y for x, y in zip(chi, lam_mm)) / sum(x * x for x in chi) / 10.0


# ---------------------------------------------------------------------------
# running the commands


@dataclass
class Runner:
    out: Path
    workers: int
    quick: bool
    log: list[str] = field(default_factory=list)

    @property
    def fingers(self) -> str:
        here = Path(sys.executable).parent / "fingers"
        return str(here) if here.exists() else (shutil.which("fingers") or "fingers")

    @staticmethod
    def rel(path: Path | str) -> str:
        """A path as the tables show it: relative to the working directory if inside it."""
        p = Path(path)
        if p.is_absolute():
            try:
                return str(p.relative_to(Path.cwd()))
            except ValueError:
                pass
        return str(p)

    def shown(self, args: Sequence[str]) -> str:
        """The command as the tables show it."""
        return " ".join(["fingers", *(self.rel(a) if os.sep in a else a for a in args)])

    def run(self, *args: str, ok_codes: tuple[int, ...] = (0,)) -> str:
        t0 = time.perf_counter()
        proc = subprocess.run([self.fingers, *args], capture_output=True, text=True)
        took = time.perf_counter() - t0
        line = f"  {took:6.1f} s  {self.shown(args)}"
        print(line, flush=True)
        self.log.append(line)
        if proc.returncode not in ok_codes:
            sys.stderr.write(proc.stdout + proc.stderr)
            raise SystemExit(f"results.py: `{self.shown(args)}` failed ({proc.returncode})")
        return proc.stdout

    def sweep(self, name: str, *args: str) -> tuple[Path, list[str]]:
        """``fingers sweep ARGS --out OUT/name``; returns the directory and the commands."""
        d = self.out / name
        sweep_args = ["sweep", *args, "--workers", str(self.workers), "--out", str(d), "-q"]
        self.run(*sweep_args)
        return d, [self.shown(sweep_args)]

    def table(self, d: Path) -> tuple[list[dict], str]:
        args = ["table", "--json", str(d)]
        return json.loads(self.run(*args)), self.shown(args)

    def version(self) -> str:
        return self.run("--version").split()[-1]

    def theory(self, phis: Sequence[float]) -> dict[float, dict]:
        rows = json.loads(self.run("theory", "--json", "--phi", ",".join(f"{p:g}" for p in phis)))
        rows = rows if isinstance(rows, list) else [rows]
        return {round(float(r["phi"]), 6): r for r in rows}


def read_rows(d: Path) -> list[dict]:
    with open(d / "results.csv", newline="") as fh:
        return [r for r in csv.DictReader(fh) if r["status"] == "done"]


def by_phi(entries: list[dict], phi: float, setting: str | None = None) -> dict:
    for e in entries:
        if abs(e["phi"] - phi) < 1e-9 and (setting is None or e["setting"] == setting):
            return e
    raise KeyError((phi, setting))


def rows_at(rows: list[dict], phi: float) -> list[dict]:
    return [r for r in rows if abs(float(r["phi"]) - phi) < 1e-9]


def size_args(q: Runner, full: tuple[float, float], small: tuple[float, float]) -> list[str]:
    w, h = small if q.quick else full
    return [] if (w, h) == (100.0, 100.0) else ["--width", f"{w:g}", "--height", f"{h:g}"]


def size_sets(q: Runner, small: float = 40.0) -> list[str]:
    if not q.quick:
        return []
    return ["--set", f"domain.width_mm={small:g}", "--set", f"domain.height_mm={small:g}"]


# ---------------------------------------------------------------------------
# the measurements: each returns {table name: (rows, notes, commands)}

Tables = dict[str, tuple[list[list[str]], list[str], list[str]]]


def measure_reproduce(q: Runner) -> Tables:
    d = q.out / "reproduce"
    args = [
        "reproduce",
        "--seeds",
        "1" if q.quick else "5",
        *size_sets(q),
        "--workers",
        str(q.workers),
        "--out",
        str(d),
    ]
    q.run(*args)
    entries, table_cmd = q.table(d)
    fit = json.loads((d / "fig11.json").read_text())
    # phi = 0.05's fingers (Lambda 16 mm) need a wider cell than 100 mm to be steady
    wide, wide_cmds = q.sweep(
        "reproduce-wide",
        "--phi",
        "0.05",
        "--seeds",
        "1" if q.quick else "5",
        *size_args(q, (200, 200), (60, 60)),
        "--set",
        "domain.edge_stop=front",
    )
    wide_entries, wide_table = q.table(wide)
    w = by_phi(wide_entries, 0.05)
    wide_note = format_note(
        SPEC["fig11"].notes[1], pm(w["lambda_mm"], w["lambda_std_mm"]), f2(w["lambda_ratio"])
    )
    commands = [q.shown(args), table_cmd, *wide_cmds, wide_table]
    fig11, readme = [], []
    for phi in REPRODUCE_PHIS:
        e = by_phi(entries, phi)
        theory = e["lambda_mm"] / e["lambda_ratio"]
        lam = pm(e["lambda_mm"], e["lambda_std_mm"])
        fig11.append(
            [
                f"{phi:g}",
                lam,
                f2(theory),
                f2(e["lambda_ratio"]),
                f"{e['finger_tips']:.1f}",
                f"{e['pockets_most']:.1f}",
                stops_text(e["stops"]),
            ]
        )
        readme.append(
            [f"{phi:g}", lam, f2(theory), f2(e["lambda_ratio"]), f"{e['pockets_most']:.1f}"]
        )
    slope = pm(fit["slope_cm"], fit["slope_stderr_cm"], 3)
    every = f"{fit['slope_all_cm']:.3f}"
    return {
        "fig11": (
            fig11,
            [
                format_note(SPEC["fig11"].notes[0], slope, every, f"{fit['theory_slope_cm']:.2f}"),
                wide_note,
            ],
            commands,
        ),
        "readme": (readme, [format_note(SPEC["readme"].notes[0], slope, every)], [q.shown(args)]),
    }


def _link_finished_runs(src: Path, dst: Path) -> None:
    """The runs of ``src`` (a sweep directory) in ``dst`` too, as links: a sweep over
    the same seeds finds them finished and does not run them again."""
    dst.mkdir(parents=True, exist_ok=True)
    for run in src.iterdir():
        if (run / "summary.json").exists() and not (dst / run.name).exists():
            os.symlink(os.path.relpath(run, dst), dst / run.name)


def measure_fig9(q: Runner) -> Tables:
    # the first five seeds are those of `fingers reproduce`: linked, not run again
    _link_finished_runs(q.out / "reproduce", q.out / "sweep8")
    d, commands = q.sweep(
        "sweep8",
        "--phi",
        ",".join(f"{p:g}" for p in PHIS),
        "--seeds",
        "2" if q.quick else "8",
        *size_args(q, (100, 100), (40, 40)),
    )
    entries, table_cmd = q.table(d)
    commands.append(table_cmd)
    rows = read_rows(d)
    theory = q.theory(PHIS)
    table, chi, first, end = [], [], [], []
    for phi in PHIS:
        e = by_phi(entries, phi)
        runs = rows_at(rows, phi)
        lam_th = float(runs[0]["lambda_theory_mm"])
        lam_end = statistics.mean(float(r["lambda_end_mm"]) for r in runs)
        most = [float(r["pockets_most"]) for r in runs]
        closing = sum(1 for m in most if m >= 1)
        table.append(
            [
                f"{phi:g}",
                str(e["n"]),
                f2(e["lambda_ratio"]),
                f2(lam_end / lam_th),
                f"{e['finger_tips']:.1f}",
                mean_range(most),
                f"{closing} of {len(runs)}",
                f"{e['pockets']:.2f}",
                pct(e["air_share"]),
                stops_text(e["stops"]),
            ]
        )
        chi.append(float(theory[round(phi, 6)]["chi"]))
        first.append(e["lambda_mm"])
        end.append(lam_end)
    note = format_note(
        SPEC["fig9"].notes[0], f"{slope_cm(chi, first):.3f}", f"{slope_cm(chi, end):.3f}"
    )
    return {"fig9": (table, [note], commands)}


def measure_convergence(q: Runner) -> Tables:
    # Lambda is taken when the front first reaches a wall, so runs that end there
    # (domain.edge_stop=front) give the default runs' Lambda bit for bit, sooner
    d, commands = q.sweep(
        "convergence",
        "--phi",
        ",".join(f"{p:g}" for p in CONVERGENCE_PHIS),
        "--seeds",
        "1" if q.quick else "3",
        *size_args(q, (100, 100), (40, 40)),
        "--set",
        "numerics.node_spacing_mm=" + ",".join(f"{s:g}" for s in CONVERGENCE_SPACINGS),
        "--set",
        "domain.edge_stop=front",
    )
    rows = read_rows(d)
    table = []
    largest = (0.0, CONVERGENCE_PHIS[0])
    for phi in CONVERGENCE_PHIS:
        lams: dict[float, list[float]] = {}
        tips: dict[float, list[float]] = {}
        for r in rows_at(rows, phi):
            spacing = json.loads(r["overrides"])["numerics.node_spacing_mm"]
            lams.setdefault(spacing, []).append(float(r["lambda_mm"]))
            tips.setdefault(spacing, []).append(float(r["finger_tips"]))
        means = [statistics.mean(lams[s]) for s in CONVERGENCE_SPACINGS]
        for a, b in zip(means, means[1:]):
            if abs(b / a - 1) > abs(largest[0]):
                largest = (b / a - 1, phi)
        std = lambda v: statistics.stdev(v) if len(v) > 1 else 0.0  # noqa: E731
        table.append(
            [
                f"{phi:g}",
                str(len(lams[CONVERGENCE_SPACINGS[0]])),
                *(pm(statistics.mean(lams[s]), std(lams[s])) for s in CONVERGENCE_SPACINGS),
                *(f"{100 * (b / a - 1):+.1f} %" for a, b in zip(means, means[1:])),
                " / ".join(f"{statistics.mean(tips[s]):.1f}" for s in CONVERGENCE_SPACINGS),
            ]
        )
    note = format_note(
        SPEC["convergence"].notes[0], f"{100 * largest[0]:+.2f} %", f"{largest[1]:g}"
    )
    return {"convergence": (table, [note], commands)}


def measure_experiment(q: Runner) -> Tables:
    seeds = "1" if q.quick else "10"
    cell = ["--width", "40", "--height", "60"] if q.quick else []
    line, c1 = q.sweep(
        "experiment-line",
        "--preset",
        "experiment",
        "--geometry",
        "line",
        "--phi",
        "0.43",
        "--seeds",
        seeds,
        *cell,
    )
    nozzle, c2 = q.sweep(
        "experiment-nozzle",
        "--preset",
        "experiment",
        "--geometry",
        "nozzle",
        "--phi",
        "0.2,0.43",
        "--seeds",
        seeds,
        *cell,
    )
    commands = c1 + c2
    table = []
    for label, d, phi in (
        (EXPERIMENT_ROWS[0], line, 0.43),
        (EXPERIMENT_ROWS[1], nozzle, 0.2),
        (EXPERIMENT_ROWS[2], nozzle, 0.43),
    ):
        entries, cmd = q.table(d)
        if cmd not in commands:
            commands.append(cmd)
        e = by_phi(entries, phi)
        runs = rows_at(read_rows(d), phi)
        far = sum(1 for r in runs if r["stop_reason"] == "edge")
        table.append(
            [
                label,
                str(e["n"]),
                f"{far} of {len(runs)}",
                pm(e["lambda_mm"], e["lambda_std_mm"]),
                f2(e["lambda_ratio"]),
                f"{e['finger_tips']:.1f}",
                mean_range([float(r["pockets"]) for r in runs]),
                pct(e["air_share"]),
            ]
        )
    return {"experiment": (table, [], commands)}


def measure_flat(q: Runner) -> Tables:
    seeds = "1" if q.quick else "3"
    small = ["--width", "30", "--height", "30"] if q.quick else ["--width", "60", "--height", "60"]
    d1, c1 = q.sweep(
        "flat-line", "--geometry", "line", "--phi", "0.45,0.5,0.55", "--seeds", seeds, *small
    )
    d2, c2 = q.sweep(
        "flat-line-fine",
        "--geometry",
        "line",
        "--phi",
        "0.5",
        "--seeds",
        seeds,
        *small,
        "--preset",
        "fine",
    )
    cell = ["--width", "40", "--height", "60"] if q.quick else []
    d3, c3 = q.sweep(
        "flat-line-experiment",
        "--preset",
        "experiment",
        "--geometry",
        "line",
        "--phi",
        "0.5",
        "--seeds",
        seeds,
        *cell,
    )
    table = []
    for label, d, phi in (
        (FLAT_ROWS[0], d1, 0.45),
        (FLAT_ROWS[1], d1, 0.5),
        (FLAT_ROWS[2], d1, 0.55),
        (FLAT_ROWS[3], d2, 0.5),
        (FLAT_ROWS[4], d3, 0.5),
    ):
        runs = rows_at(read_rows(d), phi)
        far = sum(1 for r in runs if r["stop_reason"] == "edge")
        ratio = statistics.mean(float(r["lambda_mm"]) / float(r["lambda_theory_mm"]) for r in runs)
        stops: dict[str, int] = {}
        for r in runs:
            stops[r["stop_reason"]] = stops.get(r["stop_reason"], 0) + 1
        table.append([label, f"{far} of {len(runs)}", f2(ratio), stops_text(stops)])
    return {"flat": (table, [], c1 + c2 + c3)}


def measure_readings(q: Runner) -> Tables:
    """Each row's runs are those of `fingers sweep --phi 0.1,0.3,0.5 --seeds 3 --set
    KEY=VALUE --set domain.edge_stop=front` (Lambda is taken at the first wall, where
    these runs end); the script runs all rows in one sweep of frictional_fingers.sweep
    (the API of that command: the same configs and seeds, one Dask cluster)."""
    from frictional_fingers import sweep as sw
    from frictional_fingers.config import Config, parse_assignments

    seeds = 1 if q.quick else 3
    size = {"domain.width_mm": 40.0, "domain.height_mm": 40.0} if q.quick else {}
    base = Config.build(**size)
    d = q.out / "readings"
    points, wanted = [], []
    for _, sets in READINGS:
        settings = (*sets, "domain.edge_stop=front")
        grid = {"phi": list(FIG9_PHIS), **parse_assignments(settings, lists=True)}
        points += sw.expand(base, grid, seeds, 0)
        wanted.append(parse_assignments(settings))
    t0 = time.perf_counter()
    sw.run_sweep(points, d, workers=q.workers)
    print(
        f"  {time.perf_counter() - t0:6.1f} s  {len(points)} runs of the readings -> {q.rel(d)}",
        flush=True,
    )
    rows = read_rows(d)
    table = []
    for (label, _), setting in zip(READINGS, wanted):
        mine = [
            r
            for r in rows
            if {k: v for k, v in json.loads(r["overrides"]).items() if k != "phi"} == setting
        ]
        ratio, tips = [], []
        for phi in FIG9_PHIS:
            runs = rows_at(mine, phi)
            ratio.append(
                statistics.mean(float(r["lambda_mm"]) / float(r["lambda_theory_mm"]) for r in runs)
            )
            tips.append(statistics.mean(float(r["finger_tips"]) for r in runs))
        half = rows_at(mine, 0.5)
        reach = sum(1 for r in half if r["stop_reason"] == "edge")
        table.append(
            [
                label,
                " / ".join(f2(v) for v in ratio),
                " / ".join(f"{v:.1f}" for v in tips),
                f"{reach} of {len(half)}",
            ]
        )
    size_text = " --width 40 --height 40" if q.quick else ""
    shown = [
        f"fingers sweep --phi 0.1,0.3,0.5 --seeds {seeds}{size_text} --set KEY=VALUE "
        "--set domain.edge_stop=front",
        f"each row's `--set KEY=VALUE`, all rows in one sweep into `{q.rel(d)}`",
    ]
    return {"readings": (table, [], shown)}


def measure_mass(q: Runner) -> Tables:
    groups = (
        (MASS_ROWS[0], [q.out / "sweep8"]),
        (MASS_ROWS[1], [q.out / "experiment-line", q.out / "experiment-nozzle"]),
        (MASS_ROWS[2], [q.out / "readings"]),
    )
    table, commands = [], []
    for label, dirs in groups:
        rows = [r for d in dirs if (d / "results.csv").exists() for r in read_rows(d)]
        if not rows:
            raise SystemExit(f"results.py: table mass needs the sweeps in {dirs} (run them first)")
        drift = max(abs(float(r["mass_relative_drift"])) for r in rows)
        in_air = max(abs(float(r["mass_in_air"])) for r in rows)
        crossings = sum(int(float(r["self_crossings"])) for r in rows)
        table.append([label, str(len(rows)), sci(drift), sci(in_air), str(crossings)])
    commands = [
        "the columns mass_relative_drift, mass_in_air and self_crossings of the "
        "`results.csv` of the sweeps of the tables fig9, experiment and readings"
    ]
    return {"mass": (table, [], commands)}


def measure_resume(q: Runner) -> Tables:
    """`fingers run`, stopped by SIGINT after its first checkpoint, `fingers resume`,
    against the same run uninterrupted: the same summary and final chain."""
    import numpy as np

    from frictional_fingers.storage import open_run

    base = q.out / "resume"
    if base.exists():
        shutil.rmtree(base)
    size = ["--width", "60", "--height", "60"] if q.quick else []
    common = [
        "run",
        "--phi",
        "0.3",
        "--seed",
        "0",
        *size,
        "--set",
        "output.checkpoint_every_s=1",
        "--quiet",
        "--force",
    ]
    whole_args = [*common, "--out", str(base / "whole")]
    q.run(*whole_args)
    cut_args = [*common, "--out", str(base / "cut")]
    proc = subprocess.Popen(
        [q.fingers, *cut_args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    cut_at = 0
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        try:
            cut_at = int(open_run(base / "cut").series["step"][-1])
        except Exception:  # not written yet, or being replaced
            cut_at = 0
        if cut_at > 0:
            proc.send_signal(signal.SIGINT)
            break
        time.sleep(0.1)
    code = proc.wait()
    if code != 128 + signal.SIGINT:
        raise SystemExit(f"results.py: the run to interrupt ended with {code}, not by SIGINT")
    cut_at = int(open_run(base / "cut").series["step"][-1])
    resume_args = ["resume", str(base / "cut"), "--quiet"]
    q.run(*resume_args)
    keys = (
        "steps",
        "nodes",
        "stagnant_nodes",
        "air_area_mm2",
        "perimeter_mm",
        "lambda_mm",
        "lambda_end_mm",
        "edge_step",
        "finger_tips",
        "pockets",
        "pockets_most",
        "mass_final",
        "mass_relative_drift",
        "stop_reason",
    )
    a = json.loads((base / "whole" / "summary.json").read_text())
    b = json.loads((base / "cut" / "summary.json").read_text())
    same_summary = all(a.get(k) == b.get(k) for k in keys)
    same_chain = bool(
        np.array_equal(
            open_run(base / "whole").snapshot(-1).chain_xy,
            open_run(base / "cut").snapshot(-1).chain_xy,
        )
    )
    table = [
        [
            SPEC["resume"].rows[0],
            str(a["steps"]),
            str(cut_at),
            "yes" if same_summary else "no",
            "yes" if same_chain else "no",
        ]
    ]
    commands = [
        q.shown(whole_args),
        f"`{q.shown(cut_args)}` stopped by SIGINT after its first checkpoint",
        q.shown(resume_args),
    ]
    return {"resume": (table, [], commands)}


def measure_walls(q: Runner) -> Tables:
    """Noise-free runs: the nozzle's half-disc against the inlet wall, and a disc."""
    import numpy as np

    from frictional_fingers import Config, Simulation

    quiet = {"noise.amplitude": 0.0, "numerics.thickness_noise": 0.0}
    table = []
    for label, geometry, phi in (
        (WALL_ROWS[0], "nozzle", 0.2),
        (WALL_ROWS[1], "nozzle", 0.43),
        (WALL_ROWS[2], "radial", 0.2),
    ):
        sim = Simulation(Config.build(phi=phi, **{"domain.geometry": geometry, **quiet}))
        cells = [label]
        for area in (50.0, 150.0, 300.0):
            sim.step(10**7, until_air_mm2=area)
            if sim.air_area_mm2 < area:  # stopped before: not reached
                cells.append("–")
                continue
            xy = sim.chain_xy
            if geometry == "nozzle":
                half_width = (xy[:, 0].max() - xy[:, 0].min()) / 2
                cells.append(f2(xy[:, 1].max() / half_width))
            else:
                r = np.hypot(*(xy - xy.mean(axis=0)).T)
                cells.append(f"{r.max() - r.min():.3f}")
        table.append(cells)
    commands = [
        'Simulation(Config.build(phi=PHI, **{"domain.geometry": GEOMETRY, '
        '"noise.amplitude": 0, "numerics.thickness_noise": 0})).step(..., '
        "until_air_mm2=AREA)"
    ]
    return {"walls": (table, [], commands)}


def measure_front(q: Runner) -> Tables:
    args = [sys.executable, str(Path(__file__).with_name("front_profile.py")), *size_sets(q)]
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode:
        sys.stderr.write(proc.stdout + proc.stderr)
        raise SystemExit("results.py: docs/scripts/front_profile.py failed")
    out = proc.stdout
    print(f"  {time.perf_counter() - t0:6.1f} s  python docs/scripts/front_profile.py", flush=True)
    line = r"\[{}, {}\) /mm:\s+\d+ nodes, L ({}) \+- ({}) mm"

    def read(lo, hi):
        m = re.search(line.format(re.escape(lo), re.escape(hi), NUM, NUM), out)
        if not m:
            raise SystemExit(f"results.py: front_profile.py printed no bin [{lo}, {hi}):\n{out}")
        return float(m.group(1)), float(m.group(2))

    tip, side = read("+0.25", "+inf"), read("-0.05", "+0.05")
    th = q.theory([0.3])[0.3]
    lam = float(th["lambda_mm"])
    lt = float(th["Lt_mm"])
    ls = 0.3 / 0.7 * lam  # Eq. 8: L_s = u Lambda, u = phi / (1 - phi)
    table = [
        ["tips, κ > 0.25 /mm", pm(*tip), f2(lt)],
        ["sides, -0.05 < κ < 0.05 /mm", pm(*side), f2(ls)],
    ]
    return {
        "front": (
            table,
            [],
            ["python docs/scripts/front_profile.py", "fingers theory --phi 0.3 --json"],
        )
    }


# which measurements fill which tables, in the order they run (mass reads the sweeps
# of fig9, experiment and readings)
MEASUREMENTS: tuple[tuple[tuple[str, ...], Callable[[Runner], Tables]], ...] = (
    (("fig11", "readme"), measure_reproduce),
    (("fig9",), measure_fig9),
    (("convergence",), measure_convergence),
    (("experiment",), measure_experiment),
    (("flat",), measure_flat),
    (("readings",), measure_readings),
    (("mass",), measure_mass),
    (("resume",), measure_resume),
    (("walls",), measure_walls),
    (("front",), measure_front),
)


def write_pages(tables: dict[str, str], doc: Path, readme: Path) -> None:
    text = doc.read_text()
    for name, block in tables.items():
        if SPEC[name].page != "doc":
            continue
        if find_block(text, name) is None:
            raise SystemExit(f"results.py: {doc} has no markers {markers(name)[0]}")
        text = replace_block(text, name, block)
    doc.write_text(text)
    print(f"wrote {sum(SPEC[n].page == 'doc' for n in tables)} tables into {doc}")
    if "readme" in tables:
        rtext = readme.read_text()
        if not readme_has_markers(rtext):
            print(
                f"{readme} has no markers {markers('readme')[0]} ... "
                f"{markers('readme')[1]}: its table is not written"
            )
        else:
            readme.write_text(replace_block(rtext, "readme", tables["readme"]))
            print(f"wrote the readme table into {readme}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="directory for the runs [runs/results; runs/results-quick with --quick]",
    )
    ap.add_argument("--workers", type=int, default=1, help="worker processes per sweep [1]")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small cells and one or two seeds: tests the pipeline in a few "
        "minutes; writes copies of the pages into --out unless --doc/--readme",
    )
    ap.add_argument("--only", help="comma-separated tables to measure [all]")
    ap.add_argument(
        "--check",
        action="store_true",
        help="only check that the pages' tables have this script's format",
    )
    ap.add_argument("--doc", type=Path, help="page with the tables [docs/validation.md]")
    ap.add_argument("--readme", type=Path, help="README with the readme table [README.md]")
    args = ap.parse_args(argv)

    if args.check:
        doc, readme = args.doc or DOC, args.readme or README
        problems = check_page(doc, "doc")
        if readme_has_markers(readme.read_text()):
            problems += check_page(readme, "readme")
        else:
            print(f"{readme.name}: no markers {markers('readme')[0]}: its table is not checked")
        for p in problems:
            print(p)
        print("format ok" if not problems else f"{len(problems)} problems")
        return 1 if problems else 0

    out = (args.out or Path("runs/results-quick" if args.quick else "runs/results")).resolve()
    out.mkdir(parents=True, exist_ok=True)
    doc, readme = args.doc, args.readme
    if args.quick:  # never the repository's pages unless asked
        if doc is None:
            doc = out / "validation.md"
            shutil.copy(DOC, doc)
        if readme is None:
            readme = out / "README.md"
            shutil.copy(README, readme)
    doc, readme = doc or DOC, readme or README
    wanted = set(args.only.split(",")) if args.only else set(SPEC)
    unknown = wanted - set(SPEC)
    if unknown:
        ap.error(f"--only: no table {sorted(unknown)[0]!r} (tables: {', '.join(SPEC)})")

    q = Runner(out, args.workers, args.quick)
    t0 = time.perf_counter()
    version = q.version()
    blocks: dict[str, str] = {}
    for names, measure in MEASUREMENTS:
        if not wanted & set(names):
            continue
        print(f"{measure.__name__} -> {', '.join(names)}", flush=True)
        for name, (rows, notes, commands) in measure(q).items():
            if name in wanted:
                blocks[name] = format_table(SPEC[name], rows, notes, commands, version)
    write_pages(blocks, doc, readme)
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
