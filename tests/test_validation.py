"""The physics against the paper's Fig. 11 (issue: make the patterns right).

A reduced Fig. 11: phi = 0.1 ... 0.5 x 3 seeds on 100 x 100 mm with the
defaults (about 15 s). Each phi's mean Lambda must lie within 20 % of the
theory 2 sqrt(A) chi(phi), the band the issue sets, and the slope of Lambda
against chi fitted through the origin within 10 % of the paper's 0.38 cm.
The convergence check (halving the node spacing) is slow: ``pytest -m slow``.
"""

import numpy as np
import pytest

from frictional_fingers import Config, simulate
from frictional_fingers.sweep import run_seed
from frictional_fingers.theory import PAPER_A_MM2, characteristic_length, chi

PHIS = (0.1, 0.2, 0.3, 0.4, 0.5)
SEEDS = 3


def mean_lambda(phi, seeds=SEEDS, **overrides):
    """Mean Lambda (mm) over ``seeds`` runs seeded as the sweep seeds them."""
    lams = [simulate(Config.build(phi=phi, seed=run_seed(0, k), **overrides)).summary["lambda_mm"]
            for k in range(seeds)]
    return float(np.mean(lams))


@pytest.fixture(scope="module")
def fig11():
    return {phi: mean_lambda(phi) for phi in PHIS}


@pytest.mark.parametrize("phi", PHIS)
def test_lambda_within_20_percent_of_theory(fig11, phi):
    ratio = fig11[phi] / characteristic_length(phi)
    assert abs(ratio - 1) < 0.20, ratio


def test_fitted_slope_within_10_percent_of_paper(fig11):
    x = np.array([chi(phi) for phi in PHIS])
    y = np.array([fig11[phi] for phi in PHIS]) / 10.0  # cm
    slope = float(np.sum(x * y) / np.sum(x * x))
    paper = 2 * np.sqrt(PAPER_A_MM2) / 10.0  # 0.38 cm
    assert abs(slope / paper - 1) < 0.10, slope


@pytest.mark.slow
def test_halving_the_spacing_changes_lambda_by_less_than_10_percent():
    """Node spacing 0.4 -> 0.2 mm (grid and move scale with it) at phi = 0.3."""
    coarse = mean_lambda(0.3)
    fine = mean_lambda(0.3, **{"numerics.node_spacing_mm": 0.2})
    assert abs(fine / coarse - 1) < 0.10, (coarse, fine)
