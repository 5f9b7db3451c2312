"""Golden runs: small runs of the configs 0.4.0 wrote, and a 0.4.0 run file resumed,
give exactly the results pinned in tests/golden/summaries.json.

Any change of a simulation's results fails here. When one is intended: raise the
package version, write the changelog entry, then regenerate the pins with
``python tests/golden/make_golden.py`` and commit tests/golden.

On the platform that wrote the pins (same machine, system and numpy, numba and
scipy versions) every pinned value must be equal, the sha256 digests of the
final chain, bead field, air fractions and series included. Elsewhere see
INT_RTOL and FLOAT_RTOL.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from typing import Any

import h5py
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
REGENERATE = (
    "If the change is intended: raise the version, write the changelog entry, "
    "then regenerate with `python tests/golden/make_golden.py` and commit "
    "tests/golden"
)


def _load_script():
    spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


golden = _load_script()
PINS = json.loads((GOLDEN / "summaries.json").read_text())

# the platform is the same as the pins' if these are: the kernels' arithmetic is
# numba's (LLVM) code on this machine, numpy's for the bead noise, the sums and the
# random streams, scipy's for Lambda(phi) (Lambert W) and the pocket labels
SAME_PLATFORM_KEYS = ("machine", "system", "numpy", "numba", "scipy")
THIS_PLATFORM = golden.platform_info()
SAME_PLATFORM = all(THIS_PLATFORM[k] == PINS["platform"][k] for k in SAME_PLATFORM_KEYS)

# Elsewhere the digests are skipped (one last bit of any value changes them) and:
# - counts (steps, nodes, tips, pockets, ...) may differ by 1 % of the pinned
#   value (rounded down: a count below 100 must be equal). Another compiler or
#   libm may round a sum or a transcendental function differently in the last
#   bit; the run usually takes the same steps (a threshold rarely falls within
#   an ulp of another), and when it does not, its figures differ far beyond
#   these tolerances and fail: then regenerate the pins on that platform first,
#   from the code they were pinned with, before a refactoring is checked on it.
# - floats to FLOAT_RTOL relative, for last-bit differences of the figures'
#   own sums (areas, perimeters, masses: the order numpy's pairwise or SIMD
#   sums add in depends on the machine); values that are rounding residues
#   (the mass drift, of order 1e-16) to an absolute FLOAT_ATOL.
INT_RTOL = 0.01
FLOAT_RTOL = 1e-6
FLOAT_ATOL = {"mass_relative_drift": 1e-12}


def _differences(pinned: dict[str, Any], got: dict[str, Any]) -> list[str]:
    out = []
    for key, want in pinned.items():
        if key not in got:
            out.append(f"{key}: pinned {want!r}, missing")
            continue
        have = got[key]
        if key.endswith("_sha256"):
            if SAME_PLATFORM and have != want:
                out.append(f"{key}: pinned {want}, got {have}")
        elif isinstance(want, (bool, str)) or want is None:
            if have != want:
                out.append(f"{key}: pinned {want!r}, got {have!r}")
        elif isinstance(want, int):
            ok = (
                have == want
                if SAME_PLATFORM
                else (isinstance(have, int) and abs(have - want) <= int(INT_RTOL * abs(want)))
            )
            if not ok:
                out.append(f"{key}: pinned {want!r}, got {have!r}")
        else:
            both_nan = isinstance(have, float) and math.isnan(have) and math.isnan(want)
            if both_nan:
                continue
            ok = (
                have == want
                if SAME_PLATFORM
                else math.isclose(have, want, rel_tol=FLOAT_RTOL, abs_tol=FLOAT_ATOL.get(key, 0.0))
            )
            if not ok:
                out.append(f"{key}: pinned {want!r}, got {have!r}")
    out += [f"{key}: not pinned, got {got[key]!r}" for key in got if key not in pinned]
    return out


def _check(what: str, pinned: dict[str, Any], got: dict[str, Any]) -> None:
    diffs = _differences(pinned, got)
    if not diffs:
        return
    pins_platform = PINS["platform"]
    how = (
        "exactly: this platform wrote the pins"
        if SAME_PLATFORM
        else f"within INT_RTOL = {INT_RTOL} and FLOAT_RTOL = {FLOAT_RTOL}, digests skipped: "
        f"the pins are from {pins_platform}, this is {THIS_PLATFORM}"
    )
    source = (
        "the package's sources are those that wrote the pins"
        if THIS_PLATFORM["package_source_sha256"] == pins_platform["package_source_sha256"]
        else "the package's sources differ from those that wrote the pins"
    )
    pytest.fail(
        f"golden {what}: the results differ from the pins ({how}):\n  "
        + "\n  ".join(diffs)
        + f"\n({source}.) {REGENERATE}",
        pytrace=False,
    )


def test_the_pins_are_of_the_cases():
    """Every case has its config file and its pins, and the files are the cases'."""
    names = sorted(golden.CASES)
    configs = GOLDEN / "configs"
    assert sorted(str(p.relative_to(configs))[:-5] for p in configs.glob("*/*.toml")) == names
    assert sorted(PINS["cases"]) == names
    for name in names:
        assert golden.read_config(GOLDEN / "configs" / f"{name}.toml") == golden.case_config(
            name
        ), f"{name}: configs/{name}.toml is not the case's config; {REGENERATE}"


@pytest.mark.parametrize("case", sorted(PINS["cases"]))
def test_golden_run(case):
    """The case's config file (0.4.0's, or the current version's), run to its
    end, gives the pinned results."""
    config = golden.read_config(GOLDEN / "configs" / f"{case}.toml")
    got, _ = golden.run_pins(config)
    _check(f"case {case!r}", PINS["cases"][case], got)


def test_golden_resume_of_a_run_file(tmp_path):
    """The interrupted run directory 0.4.0 wrote, resumed with `fingers resume`,
    ends with the pinned results (those of the uninterrupted run)."""
    from frictional_fingers import open_run

    pinned = PINS["resume"]
    out = golden.unpack_run_dir(GOLDEN / pinned["directory"], tmp_path / "run")
    run = open_run(out)
    assert run.attrs["package_version"] == "0.4.0" and not run.finished
    with h5py.File(out / "run.h5", "r") as f:
        assert int(f["checkpoint"].attrs["step"]) == pinned["checkpoint_step"]
    got = golden.resume_pins(out)
    _check(f"resume of {pinned['directory']}", pinned["pins"], got)
