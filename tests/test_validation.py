"""The physics against the paper's Fig. 11 (issue: make the patterns right).

A reduced Fig. 11: phi = 0.1 ... 0.5 x 3 seeds on 100 x 100 mm with the
defaults (about 15 s). Each phi's mean Lambda must lie within 3 standard
errors of its measured mean over the test's own seeds and within 10 % of the
theory 2 sqrt(A) chi(phi) (docs/validation.md's claim; at phi = 0.5 a strict
expected failure: 0.88, the sides capped by L_max = Lambda), and the slope of
Lambda against chi fitted through the origin within 7 % of the paper's
0.38 cm and within 3 standard errors of its measured value (bands that a
change of the physics can fail). A reduced convergence check (delta = 0.4 vs
0.2 mm at phi = 0.3 on 70 mm, within 5 %, and the 0.4 scheme's failure of
it) runs in the default suite; the checks at half the node spacing on 100 mm
are slow: ``pytest -m slow``.
"""

import numpy as np
import pytest

from frictional_fingers import Config, simulate
from frictional_fingers.sweep import run_seed
from frictional_fingers.theory import PAPER_A_MM2, characteristic_length, chi

PHIS = (0.1, 0.2, 0.3, 0.4, 0.5)
SEEDS = 3
# issue 23's bound: halving delta moves mean Lambda by less than 5 %
CONVERGENCE_BOUND = 0.05


def mean_lambda(phi, seeds=SEEDS, **overrides):
    """Mean Lambda (mm) over ``seeds`` runs seeded as the sweep seeds them.

    A default central injection's Lambda is taken when its front first reaches
    a wall; the runs stop there (``domain.edge_stop = "front"``), which gives
    the same Lambda bit for bit (test_simulation checks it) in half the time."""
    overrides = {"domain.edge_stop": "front", **overrides}
    lams = [
        simulate(Config.build(phi=phi, seed=run_seed(0, k), **overrides)).summary["lambda_mm"]
        for k in range(seeds)
    ]
    return float(np.mean(lams))


@pytest.fixture(scope="module")
def fig11():
    return {phi: mean_lambda(phi) for phi in PHIS}


# Lambda / theory per phi over the test's own runs (sweep seeds 0-2, 100 mm,
# frictional-fingers 0.5.0): (mean, standard error of the 3-run mean). The
# per-run spread (standard deviation) is sqrt(3) times the standard error:
# 0.078, 0.040, 0.047, 0.035, 0.058. The band about the measured mean is 3
# standard errors: a change that shifts a phi's mean Lambda by more than its
# seed-to-seed noise explains fails it.
FIG11_RATIO = {
    0.1: (0.9162, 0.0450),
    0.2: (0.9625, 0.0231),
    0.3: (0.9983, 0.0271),
    0.4: (0.9726, 0.0203),
    0.5: (0.8794, 0.0335),
}


@pytest.mark.parametrize("phi", PHIS)
def test_lambda_within_3_se_of_its_measured_mean(fig11, phi):
    ratio = fig11[phi] / characteristic_length(phi)
    measured, se = FIG11_RATIO[phi]
    assert abs(ratio - measured) < 3 * se, (ratio, measured, se)


# docs/validation.md's claim, Lambda within 10 % of the theory. At phi = 0.5 the
# steady finger's side front, u Lambda with u = phi / (1 - phi) = 1, is as thick
# as L_max = Lambda: the sides stagnate as they form and the fingers come out
# narrower (0.88-0.90 of the theory at every delta, docs/validation.md,
# "Convergence"). Strict: it fails once phi = 0.5 meets the claim.
@pytest.mark.parametrize(
    "phi",
    [
        *PHIS[:-1],
        pytest.param(
            0.5,
            marks=pytest.mark.xfail(
                strict=True,
                raises=AssertionError,
                reason="phi = 0.5: Lambda 0.88 of the theory, the sides capped by L_max = Lambda",
            ),
        ),
    ],
)
def test_lambda_within_10_percent_of_theory(fig11, phi):
    ratio = fig11[phi] / characteristic_length(phi)
    assert abs(ratio - 1) < 0.10, ratio


# The slope of Lambda (cm) against chi through the origin: 0.3569 cm from the
# 3-seed means; the three seeds' own slopes are 0.3768, 0.3591, 0.3348 cm
# (standard deviation 0.0211, standard error 0.0122), so the band about it is
# 3 SE = 0.037 cm, and the slope must stay within 7 % of the paper's 0.38 cm
# (it is 6.1 % low with these 3 seeds; docs/validation.md's 5 seeds give the
# slope that claim is about).
SLOPE_CM, SLOPE_SE_CM = 0.3569, 0.0122


def test_fitted_slope_within_7_percent_of_paper_and_3_se_of_its_measured_value(fig11):
    x = np.array([chi(phi) for phi in PHIS])
    y = np.array([fig11[phi] for phi in PHIS]) / 10.0  # cm
    slope = float(np.sum(x * y) / np.sum(x * x))
    paper = 2 * np.sqrt(PAPER_A_MM2) / 10.0  # 0.38 cm
    assert abs(slope / paper - 1) < 0.07, slope
    assert abs(slope - SLOPE_CM) < 3 * SLOPE_SE_CM, slope


def test_a_flat_front_at_phi_043_breaks_up_unless_all_seven_must_be_mobile():
    """Line drainage at phi = 0.43 (60 x 60 mm, 3 seeds): with the middle five
    nodes of a segment required mobile (the default) the front breaks up into
    fingers that reach the far side (Lambda 0.954-1.017 of the theory, their
    mean within 3 standard errors of its measured 0.987); with
    all seven, as the paper's text says, every crest narrower than seven nodes
    (2.4 mm between the outer ones) is frozen and all three runs stop as a flat, stagnant front
    (docs/validation.md section 5)."""
    line = {"domain.geometry": "line", "domain.width_mm": 60.0, "domain.height_mm": 60.0}
    for mobile, stop in ((5, "edge"), (7, "all_stagnant")):
        runs = [
            simulate(
                Config.build(
                    phi=0.43, seed=run_seed(0, k), **line, **{"numerics.mobile_nodes": mobile}
                )
            ).summary
            for k in range(SEEDS)
        ]
        assert [r["stop_reason"] for r in runs] == [stop] * SEEDS, (mobile, runs)
        if stop == "edge":
            # Lambda / theory 0.991, 1.017, 0.954: mean 0.987, standard
            # deviation 0.032, standard error 0.018; the band is 3 SE, 0.055
            ratio = np.mean([r["lambda_mm"] for r in runs]) / characteristic_length(0.43)
            assert abs(ratio - 0.987) < 0.055, ratio


def test_line_drainage_in_the_experiments_cell_encloses_pockets():
    """Line drainage at phi = 0.43 in the experiment's cell (200 x 300 mm, 3
    seeds, about 12 s) grows a branched network whose fronts meet and close
    off pockets of sediment: 4-23 per run over 10 seeds (docs/validation.md
    section 5), where a flat front or unbranched fingers close none."""
    for k in range(SEEDS):
        s = simulate(
            Config.build(
                phi=0.43, seed=run_seed(0, k), preset="experiment", **{"domain.geometry": "line"}
            )
        ).summary
        assert s["stop_reason"] == "edge", s
        assert s["pockets"] >= 1, s  # each at least Lambda^2 (analysis.sediment_pockets)


def test_the_experiments_injection_cell_grows_branched_fingers_with_pockets():
    """The paper's injection experiment (preset experiment: a nozzle on the
    200 x 300 mm cell, sealed but for its far side), phi = 0.43, sweep seeds
    0-1 (about 10 s): the fingers meet the sealed side walls, branch, close
    pockets and break through at the far side. Over sweep seeds 0-9
    (frictional-fingers 0.5.0): Lambda 0.936-0.976 of the theory, 30-96 tips,
    12-43 pockets, 15-34 % of the cell air at breakthrough, a compact front
    against both side walls in 8 runs and against one in the other two (seeds
    1 and 3 break through first); the bounds below leave room below the
    smallest of them. Lambda / theory of seeds 0-1 is 0.947 and 0.971 (mean
    0.959); the 10 seeds' spread, 0.013, makes the standard error of a 2-run
    mean 0.0094, and the band about 0.959 is 3 of it, 0.028."""
    ratios = []
    walls_met = set()
    for k in range(2):
        result = simulate(Config.build(phi=0.43, seed=run_seed(0, k), preset="experiment"))
        s = result.summary
        assert s["stop_reason"] == "edge" and s["edge_step"] == s["steps"], s
        assert 300.0 - result.chain_xy[:, 1].max() < result.config.max_thickness
        ratios.append(s["lambda_mm"] / s["lambda_theory_mm"])
        assert s["finger_tips"] >= 20 and s["pockets"] >= 5, s
        assert s["air_area_mm2"] / (200.0 * 300.0) > 0.12, s
        f, air = result.concentration, result.air_mask
        met = {c for c in (0, -1) if ((f[:, c] >= 1.0) & ~air[:, c]).any()}
        assert met, "no compact front against a side wall"
        walls_met |= met
        assert s["mass_relative_drift"] < 1e-9 and s["self_crossings"] == 0
    assert walls_met == {0, -1}  # between them, against both side walls
    assert abs(np.mean(ratios) - 0.959) < 0.028, ratios


# delta halved (grid, move and L noise scale with it); Lambda as mean_lambda takes it
FINE = {"numerics.node_spacing_mm": 0.2, "domain.edge_stop": "front"}


@pytest.fixture(scope="module")
def fine():
    """The reduced Fig. 11 at half the paper's node spacing (about 35 s)."""
    return {
        phi: [
            simulate(Config.build(phi=phi, seed=run_seed(0, k), **FINE)).summary
            for k in range(SEEDS)
        ]
        for phi in PHIS
    }


@pytest.mark.slow
def test_halving_the_spacing_changes_lambda_by_less_than_5_percent(fig11, fine):
    """Node spacing 0.4 -> 0.2 mm (grid, move and L noise scale with it) at
    phi = 0.3 on 100 mm: measured -3.4 % (3 seeds)."""
    coarse = fig11[0.3]
    halved = float(np.mean([s["lambda_mm"] for s in fine[0.3]]))
    assert abs(halved / coarse - 1) < CONVERGENCE_BOUND, (coarse, halved)


# Lambda / theory at delta = 0.2 mm (the ``fine`` fixture's runs, sweep seeds 0-2):
# (mean, standard error of the 3-run mean), frictional-fingers 0.5.0. Every phi
# is within 8 % of the theory there; the bound stays the 10 % claimed at the
# default spacing.
FINE_RATIO = {
    0.1: (0.9212, 0.0450),
    0.2: (0.9939, 0.0216),
    0.3: (0.9644, 0.0128),
    0.4: (0.9556, 0.0076),
    0.5: (0.9230, 0.0119),
}


@pytest.mark.slow
@pytest.mark.parametrize("phi", PHIS)
def test_at_half_the_spacing_lambda_stays_within_10_percent(fine, phi):
    ratio = np.mean([s["lambda_mm"] for s in fine[phi]]) / characteristic_length(phi)
    measured, se = FINE_RATIO[phi]
    assert abs(ratio - 1) < 0.10, ratio
    assert abs(ratio - measured) < 3 * se, (ratio, measured, se)


@pytest.mark.slow
def test_the_fine_preset_grows_branched_fingers_at_phi_05():
    """The ``fine`` preset (half the node spacing): all three reproduction
    seeds at phi = 0.5 break out of their disc and reach a wall with at least
    three finger tips (measured 3, 3 and 5). (The runs end there:
    ``domain.edge_stop = "front"``.)"""
    runs = [
        simulate(
            Config.build(
                preset="fine", phi=0.5, seed=run_seed(0, k), **{"domain.edge_stop": "front"}
            )
        ).summary
        for k in range(SEEDS)
    ]
    assert [s["stop_reason"] for s in runs] == ["edge"] * SEEDS
    assert min(s["finger_tips"] for s in runs) >= 3, [s["finger_tips"] for s in runs]


# Lambda / theory at the first wall of sweep seeds 0-1 (the Fig. 11 runs' Lambda
# bit for bit): 0.914, 0.912 at phi = 0.5 (mean 0.913), 1.009, 1.039 at 0.3
# (mean 1.024). The band about each mean is 3 standard errors of a 2-run mean
# with the per-run spread of the 3 Fig. 11 seeds (0.058 and 0.047): 0.123, 0.099.
@pytest.mark.parametrize(
    ("phi", "share", "ratio", "band"), [(0.5, 0.30, 0.913, 0.123), (0.3, 0.45, 1.024, 0.099)]
)
def test_the_100mm_cell_grows_branched_fingers_that_enclose_pockets(phi, share, ratio, band):
    """A default central injection grows on past the first wall until the air
    reaches one (SPEC section 7; fronts pile up against the walls), and the
    100 mm cell fills with the paper's Fig. 9 patterns: by 30 % air at
    phi = 0.5 the sweep seeds 0-3 hold 16-18 tips and 4-5 enclosed pockets,
    by 45 % at phi = 0.3 16-20 tips and 1-2 pockets (runs that end when the
    front first reaches a wall, ``domain.edge_stop = "front"``, enclose none).
    Lambda is taken when the front first reached a wall."""
    from frictional_fingers import Simulation

    lam = characteristic_length(phi)
    ratios = []
    for k in range(2):
        sim = Simulation(Config.build(phi=phi, seed=run_seed(0, k)))
        sim.step(10**9, until_air_mm2=share * 100.0 * 100.0)
        s = sim.summary()
        assert s["pockets"] >= 1 and s["finger_tips"] >= 10
        assert 0 < s["edge_step"] < s["steps"]
        ratios.append(s["lambda_mm"] / lam)
    assert abs(np.mean(ratios) - ratio) < band, ratios


# The reduced convergence check (default suite, about 30 s): phi = 0.3 on a
# 70 mm cell, sweep seeds 0-2, delta = 0.4 vs 0.2 mm, runs ending at the first wall.
SMALL = {"domain.width_mm": 70.0, "domain.height_mm": 70.0}
HALVED = {"numerics.node_spacing_mm": 0.2}


def test_halving_the_spacing_on_70mm_changes_lambda_by_less_than_5_percent():
    """delta 0.4 -> 0.2 mm at phi = 0.3 on 70 mm, 3 seeds, with the defaults
    (the bead-noise field and the stretched front's start held in mm):
    measured 5.182 -> 5.233 mm, +1.0 % (per-run spread 0.15 and 0.16 mm, so
    the change's standard error is 2.4 %)."""
    coarse = mean_lambda(0.3, **SMALL)
    fine = mean_lambda(0.3, **SMALL, **HALVED)
    assert abs(fine / coarse - 1) < CONVERGENCE_BOUND, (coarse, fine)


def test_the_04_scheme_fails_the_same_check():
    """The control that the check can fail: 0.4's defaults, the noise field held
    fixed in mm but the stretched front's receivers counted in nodes, move
    Lambda by +14.2 % (5.196 -> 5.934 mm) on the same halving."""
    v04 = {"defaults": "0.4", "noise.correlation_mm": 50 * 2.0 / 3.0 * 0.4}
    coarse = mean_lambda(0.3, **SMALL, **v04)
    fine = mean_lambda(0.3, **SMALL, **v04, **HALVED)
    assert fine / coarse - 1 > 2 * CONVERGENCE_BOUND, (coarse, fine)
