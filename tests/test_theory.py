"""Steady-finger theory (paper Eqs. 8-16) against the SPEC table."""

import numpy as np
import pytest

from frictional_fingers import theory

# SPEC table (A = 3.61 mm^2): phi, chi, Lambda (mm), L_t (mm), R (mm), as printed
TABLE = [
    (0.1, "2.92", "11.1", "0.62", "5.9"),
    (0.2, "1.90", "7.2", "0.90", "4.0"),
    (0.3, "1.41", "5.3", "1.14", "3.2"),
    (0.5, "0.86", "3.3", "1.63", "2.2"),
]


# The table's R(0.1) = 5.9 is R = 5.8485 mm double-rounded (5.8485 -> 5.85
# -> 5.9); rounded once it would print 5.8. Every other entry is within half a
# unit of its last printed digit.
DOUBLE_ROUNDED = {(0.1, "R")}


def matches_printed(value: float, printed: str, double: bool = False) -> bool:
    """Does ``value`` print as ``printed``: within half a unit of the last
    printed digit, or, with ``double``, after rounding first to one more digit?"""
    decimals = len(printed.split(".")[1])
    half = 0.5 * 10.0**-decimals
    p = float(printed)
    if double:
        value = round(value, decimals + 1)
        half += 1e-12
    return abs(value - p) <= half


@pytest.mark.parametrize("phi, chi, lam, lt, r", TABLE)
def test_spec_table(phi, chi, lam, lt, r):
    a = theory.PAPER_A_MM2
    assert a == 3.61
    got = {
        "chi": theory.chi(phi),
        "lambda": theory.characteristic_length(phi, a),
        "Lt": theory.tip_thickness(phi, a),
        "R": theory.tip_radius(phi, a),
    }
    for key, printed in zip(got, (chi, lam, lt, r), strict=True):
        assert matches_printed(got[key], printed, (phi, key) in DOUBLE_ROUNDED), key


def test_double_rounded_entry():
    # the one table entry that needs the double-rounding allowance
    assert theory.tip_radius(0.1) == pytest.approx(5.8485, abs=1e-4)
    assert matches_printed(5.8485, "5.8") and not matches_printed(5.8485, "5.9")
    assert matches_printed(5.8485, "5.9", double=True)
    assert not matches_printed(5.8485, "6.0", double=True)


def test_theory_table_rows():
    rows = theory.theory_table([0.1, 0.5])
    assert [row["phi"] for row in rows] == [0.1, 0.5]
    for row, (phi, chi, lam, lt, r) in zip(rows, [TABLE[0], TABLE[3]], strict=True):
        for key, printed in zip(("chi", "lambda_mm", "Lt_mm", "R_mm"), (chi, lam, lt, r),
                                strict=True):
            double = (phi, key.removesuffix("_mm")) in DOUBLE_ROUNDED
            assert matches_printed(row[key], printed, double), key
            assert isinstance(row[key], float)


@pytest.mark.parametrize("phi", [0.01, 0.1, 0.3, 0.5, 0.9, 0.99])
@pytest.mark.parametrize("a", [3.61, 1.0, 10.0])
def test_relations(phi, a):
    # Lambda = 2 sqrt(A) chi (Eq. 15): same float operations, so exact
    assert theory.characteristic_length(phi, a) == 2.0 * np.sqrt(a) * theory.chi(phi)
    # R = L_t / (L_t / R) and L_t^2 = A L_t / R, to rounding
    ratio = theory.tip_ratio(phi)
    assert theory.tip_radius(phi, a) * ratio == pytest.approx(theory.tip_thickness(phi, a),
                                                              rel=1e-14)
    assert theory.tip_thickness(phi, a) ** 2 == pytest.approx(a * ratio, rel=1e-14)
    # L_t / R = sqrt((1 + phi) / (1 - phi)) - 1 (Eq. 12)
    assert ratio == pytest.approx(np.sqrt((1 + phi) / (1 - phi)) - 1, rel=1e-14)


def test_vectorised():
    phis = np.array([0.1, 0.2, 0.3, 0.5])
    np.testing.assert_array_equal(theory.chi(phis), [theory.chi(p) for p in phis])
    assert np.all(np.diff(theory.chi(phis)) < 0)  # wider fingers at lower phi
    assert np.all(np.diff(theory.tip_thickness(phis)) > 0)


@pytest.mark.parametrize("phi", [1e-2, 1e-3, 1e-4, 1e-6])
def test_small_phi_limit(phi):
    # chi -> sqrt((1 - phi) / phi) at leading order; expanding Eq. 16 the
    # relative correction is -phi/4 + O(phi^2), so |ratio - 1| < phi / 2
    ratio = theory.chi(phi) / np.sqrt((1 - phi) / phi)
    assert abs(ratio - 1.0) < phi / 2
    if phi <= 1e-4:
        assert abs(ratio - 1.0) < 0.01


def test_small_phi_limit_converges():
    errors = [abs(theory.chi(p) / np.sqrt((1 - p) / p) - 1.0) for p in (1e-1, 1e-2, 1e-3)]
    assert errors[0] > errors[1] > errors[2]


BAD_PHI = [0.0, 1.0, -0.1, 1.5, -np.inf, np.inf]
FUNCS = [theory.chi, theory.tip_ratio, theory.characteristic_length, theory.tip_thickness,
         theory.tip_radius]


@pytest.mark.parametrize("func", FUNCS, ids=lambda f: f.__name__)
@pytest.mark.parametrize("phi", BAD_PHI)
def test_phi_outside_unit_interval_raises(func, phi):
    with pytest.raises(ValueError, match="phi must lie in"):
        func(phi)


@pytest.mark.parametrize("func", FUNCS, ids=lambda f: f.__name__)
def test_array_with_one_bad_phi_raises(func):
    with pytest.raises(ValueError):
        func(np.array([0.2, 0.3, 1.0]))


@pytest.mark.parametrize("func", FUNCS, ids=lambda f: f.__name__)
def test_nan_phi_raises(func):
    with pytest.raises(ValueError):
        func(np.nan)
