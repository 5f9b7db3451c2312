"""The Janssen yield law in runs against the steady-finger theory (docs/janssen.md).

Central injections on 60 x 60 mm, sweep seeds 0-7, ending when the front
first reaches a wall (``domain.edge_stop = "front"``, where Lambda is taken
anyway); about 7 s with a warm numba cache. Each Janssen run is compared
with the linear run of the same seed: the per-seed ratio
Lambda(Janssen) / Lambda(linear), whose mean the theory predicts as
characteristic_length(phi, janssen_mm=l) / characteristic_length(phi).

Spreads measured over sweep seeds 0-15 (60 mm, phi = 0.3, version 0.5.0):
Lambda's standard deviation 0.31 mm for the linear law (5.9 % of 5.23 mm),
0.27 mm at l = 1000 mm and 0.12 mm at l = 2 mm; the per-seed ratio's 0.038 at
l = 1000 mm and 0.031 at l = 2 mm (0.051 and 0.017 over seeds 0-7), so its mean
over 8 seeds has a standard error of 0.013 and 0.011 (0.0071 and 0.0099 under
0.4.1, from which the first test's band is taken).
"""

import numpy as np
import pytest

from frictional_fingers import Config, simulate, theory
from frictional_fingers.sweep import run_seed

SEEDS = 8
CELL = {"domain.edge_stop": "front", "domain.width_mm": 60.0, "domain.height_mm": 60.0}


def lambdas(phi, janssen_mm=None):
    """Lambda (mm) of sweep seeds 0 .. SEEDS-1, linear law if ``janssen_mm`` is None."""
    law = (
        {}
        if janssen_mm is None
        else {"model.yield_law": "janssen", "model.janssen_length_mm": janssen_mm}
    )
    return np.array(
        [
            simulate(Config.build(phi=phi, seed=run_seed(0, k), **CELL, **law)).summary["lambda_mm"]
            for k in range(SEEDS)
        ]
    )


@pytest.fixture(scope="module")
def linear_03():
    return lambdas(0.3)


def predicted_ratio(phi, janssen_mm):
    return float(
        theory.characteristic_length(phi, janssen_mm=janssen_mm) / theory.characteristic_length(phi)
    )


def test_a_long_janssen_length_is_the_linear_law(linear_03):
    """l = 1000 mm: sigma(L) = L (1 + L / 2000 + ...), the theory's ratio 0.99914. The
    mean per-seed ratio must lie within 3 x 0.038 / sqrt(8) = 0.040 of it: 3 standard
    errors of the per-seed spread of the ratio (0.038 over seeds 0-15, version 0.5.0).
    Measured 1.0095 over seeds 0-7 (1.0096 over 0-15)."""
    ratio = float(np.mean(lambdas(0.3, 1000.0) / linear_03))
    assert predicted_ratio(0.3, 1000.0) == pytest.approx(0.99914, abs=1e-5)
    assert abs(ratio - predicted_ratio(0.3, 1000.0)) < 3 * 0.038 / np.sqrt(SEEDS), ratio


def test_a_janssen_length_near_the_side_front_narrows_the_fingers_as_predicted(linear_03):
    """l = 2 mm at phi = 0.3, comparable to the side front (L_s = 2.29 mm linear, 1.66 mm
    Janssen): the theory predicts Lambda 27.4 % down (5.34 -> 3.88 mm). The measured
    change must have that sign and lie within 15 % of it: a band of 0.041 on the ratio,
    3.7 standard errors (0.011). Measured (version 0.5.0): ratio 0.752 over seeds 0-7,
    a change of -24.8 % (9 % of the prediction off; -26.5 % over seeds 0-15)."""
    predicted = predicted_ratio(0.3, 2.0) - 1.0
    assert predicted == pytest.approx(-0.274, abs=1e-3)
    change = float(np.mean(lambdas(0.3, 2.0) / linear_03)) - 1.0
    assert change < 0
    assert abs(change - predicted) < 0.15 * abs(predicted), change


@pytest.mark.xfail(
    strict=True,
    reason="phi = 0.5: measured change -24 %, predicted -34 % "
    "(docs/janssen.md): the linear runs' sides are capped by L_max = Lambda",
)
def test_the_predicted_change_at_phi_05():
    """l = 2 mm at phi = 0.5: predicted -34.0 % (3.25 -> 2.15 mm), measured -23.7 %
    (version 0.5.0: ratio 0.763 over seeds 0-7, per-seed standard deviation 0.029):
    30 % of the prediction off, 10 standard errors, so the 15 % band fails. The Janssen
    runs match their theory (2.23 mm, 1.04 of it); the linear ones are 0.90 of theirs:
    at phi = 0.5 the side's front L_s = Lambda equals the link range L_max = Lambda,
    which cuts the linear law's side fronts short (with L_max = 1.5 Lambda they reach
    0.97 and the change is -30.1 %)."""
    predicted = predicted_ratio(0.5, 2.0) - 1.0
    change = float(np.mean(lambdas(0.5, 2.0) / lambdas(0.5))) - 1.0
    assert change < 0
    assert abs(change - predicted) < 0.15 * abs(predicted), change
