"""The tilted cell (Eriksen et al., Phys. Rev. Fluids 3, 013801, 2018; docs/tilt.md).

- model.tilt_deg derives the reduced gradient G = rho_l g sin(alpha) A / gamma
  (the threshold's reduction p = P xi / sigma_xi = P A / gamma applied to the
  hydrostatic pressure rho_l g sin(alpha) s); model.downhill sets e = -downhill.
- G = 0 reached through any tilt mapping is the untilted run bit for bit.
- A stabilising gradient (the air moving downhill) well above the criterion
  G_c = dp / (2 Lambda) aligns line drainage's fingers along the gradient.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictional_fingers import Config, simulate
from frictional_fingers.cli import main
from frictional_fingers.config import ConfigError
from frictional_fingers.figures import tilt_criterion
from frictional_fingers.kernels import state as S
from frictional_fingers.state import float_params


def test_tilt_maps_to_the_hand_computed_gradient():
    # alpha = 10 deg, the defaults: rho_l = 1130 kg/m^3, gamma = 0.060 N/m, A = 3.61 mm^2
    expected = 1130 * 9.81 * math.sin(math.radians(10)) * 3.61e-6 / 0.060  # 0.11582
    model = Config.build(**{"model.tilt_deg": 10.0}).model
    assert model.reduced_gradient == pytest.approx(expected, rel=1e-12)
    assert 0.1158 < expected < 0.1159
    assert float_params(Config.build(**{"model.tilt_deg": 10.0}))[S.P_GRADIENT] == pytest.approx(
        expected, rel=1e-12
    )
    # the physical inputs enter as they should: G ~ rho / gamma, A; 90 deg is sin = 1
    other = Config.build(
        **{
            "model.tilt_deg": 90.0,
            "model.liquid_density_kg_m3": 1000.0,
            "model.surface_tension_n_m": 0.072,
            "model.a_mm2": 2.0,
        }
    ).model
    assert other.reduced_gradient == pytest.approx(1000 * 9.81 * 2e-6 / 0.072, rel=1e-12)
    # without a tilt, gradient is G as before
    assert Config.build(**{"model.gradient": 0.05}).model.reduced_gradient == 0.05


@pytest.mark.parametrize(
    ("downhill", "e"),
    [("-y", (0.0, 1.0)), ("+y", (0.0, -1.0)), ("-x", (1.0, 0.0)), ("+x", (-1.0, 0.0))],
)
def test_downhill_sets_the_uphill_vector(downhill, e):
    cfg = Config.build(**{"model.gradient": 0.1, "model.downhill": downhill})
    assert cfg.model.uphill_vector == e
    p = float_params(cfg)
    assert (p[S.P_EX], p[S.P_EY]) == e
    assert Config.from_toml(cfg.to_toml()) == cfg


def test_configs_without_the_new_keys_keep_their_parameters():
    cfg = Config.build(**{"model.gradient": 0.05, "model.uphill_deg": 30.0})
    p = float_params(cfg)
    assert p[S.P_GRADIENT] == 0.05
    assert p[S.P_EX] == np.cos(np.radians(30.0)) and p[S.P_EY] == np.sin(np.radians(30.0))
    default = float_params(Config.build())
    assert default[S.P_GRADIENT] == 0.0
    assert default[S.P_EX] == np.cos(np.radians(90.0)) and default[S.P_EY] == 1.0


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        ({"model.tilt_deg": 5.0, "model.gradient": 0.1}, ("model.tilt_deg", "model.gradient")),
        (
            {"model.downhill": "+y", "model.uphill_deg": 30.0},
            ("model.downhill", "model.uphill_deg"),
        ),
        ({"model.downhill": "down"}, ("model.downhill", "'+y'")),
        ({"model.tilt_deg": 91.0}, ("model.tilt_deg", "<= 90")),
        ({"model.tilt_deg": -1.0}, ("model.tilt_deg", ">= 0")),
        ({"model.surface_tension_n_m": 0.0}, ("model.surface_tension_n_m", "> 0")),
        ({"model.liquid_density_kg_m3": -1.0}, ("model.liquid_density_kg_m3", "> 0")),
    ],
)
def test_bad_tilt_settings_name_their_keys(settings, words):
    with pytest.raises(ConfigError) as err:
        Config.build(**settings)
    assert all(w in str(err.value) for w in words), str(err.value)


@pytest.mark.parametrize(
    "args",
    [
        ["--tilt-deg", "95"],
        ["--downhill", "down"],
        ["--tilt-deg", "5", "--set", "model.gradient=0.1"],
    ],
)
def test_cli_bad_tilt_is_one_line_exit_2(args, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--geometry", "line", "--out", str(tmp_path / "r"), "-q", *args])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fingers: error: model.") and "\n" not in err, err


SMALL = {"domain.geometry": "line", "domain.width_mm": 40.0, "domain.height_mm": 40.0}


def _same_run(a, b):
    assert np.array_equal(a.chain_xy, b.chain_xy)
    assert np.array_equal(a.concentration, b.concentration)
    assert np.array_equal(a.air_fraction, b.air_fraction)
    skip = {"wall_s", "steps_per_s"}
    assert {k: v for k, v in a.summary.items() if k not in skip} == {
        k: v for k, v in b.summary.items() if k not in skip
    }


def test_zero_gradient_through_any_tilt_mapping_is_the_untilted_run():
    """tilt_deg = 0 (with and without downhill) and gradient = 0 with downhill set
    give the untilted run bit for bit (a 40 mm line drainage at phi = 0.3)."""
    untilted = simulate(Config.build(phi=0.3, seed=3, **SMALL))
    assert untilted.summary["steps"] > 1000
    for extra in (
        {"model.tilt_deg": 0.0},
        {"model.tilt_deg": 0.0, "model.downhill": "+y"},
        {"model.gradient": 0.0, "model.downhill": "-x"},
    ):
        cfg = Config.build(phi=0.3, seed=3, **SMALL, **extra)
        assert cfg.model.reduced_gradient == 0.0
        _same_run(simulate(cfg), untilted)


def test_the_criterion_is_a_few_degrees():
    # G_c = (a_L + eps / phi L_t) / (2 Lambda): 0.034 at phi = 0.2 to 0.066 at 0.5
    g_c = tilt_criterion(np.array([0.2, 0.3, 0.4, 0.5]))
    assert np.all(np.diff(g_c) > 0)
    assert g_c[0] == pytest.approx(0.0341, abs=5e-4) and g_c[-1] == pytest.approx(0.066, abs=5e-4)


# line drainage at phi = 0.3 on 70 x 70 mm, the air moving downhill in a vertical cell
# (tilt 90 deg: G = 0.667, 16 times the criterion G_c(0.3) = 0.043) against the flat cell.
# Measured over seeds 1-8 (version 0.5.0, docs/tilt.md): anisotropy 0.130 +- 0.048 (sd)
# flat, 0.295 +- 0.041 tilted; orientation 85-90 deg tilted (8-170 deg flat). With four
# seeds each the difference of the means has a standard error of
# sqrt(0.048^2 / 4 + 0.041^2 / 4) = 0.032: the margin, 3 standard errors under 0.4.1
# (0.028), is 2.7 of them; seeds 1-4 measure 0.142 flat and 0.282 tilted, a difference
# of 0.140.
ALIGN_CELL = {
    "domain.geometry": "line",
    "domain.width_mm": 70.0,
    "domain.height_mm": 70.0,
    "model.downhill": "+y",
}
ALIGN_SEEDS = (1, 2, 3, 4)
ALIGN_MARGIN = 0.085


def test_a_stabilising_gradient_aligns_the_fingers_along_it():
    flat, tilted = [], []
    for seed in ALIGN_SEEDS:
        for tilt, out in ((0.0, flat), (90.0, tilted)):
            cfg = Config.build(phi=0.3, seed=seed, **ALIGN_CELL, **{"model.tilt_deg": tilt})
            out.append(simulate(cfg).summary)
    assert tilted[0]["stop_reason"] == "edge"
    s_flat = np.mean([s["anisotropy"] for s in flat])
    s_tilted = np.mean([s["anisotropy"] for s in tilted])
    assert s_tilted - s_flat > ALIGN_MARGIN, (s_flat, s_tilted)
    # the predicted orientation: the fingers' sides along the gradient (y), 90 deg
    for s in tilted:
        assert abs(s["orientation_deg"] - 90.0) < 15.0, s["orientation_deg"]
