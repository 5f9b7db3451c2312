"""Steady-finger theory of the paper (Eqs. 8-16; SPEC section 6). Lengths in mm."""

from __future__ import annotations

import numpy as np

PAPER_A_MM2 = 3.61  # xi gamma / sigma_xi = 0.0361 cm^2 (paper, from Fig. 11)


def _check_phi(phi):
    phi = np.asarray(phi, dtype=float)
    if not np.all((phi > 0) & (phi < 1)):  # also rejects NaN
        raise ValueError(f"phi must lie in (0, 1), got {phi}")
    return phi


def tip_ratio(phi):
    """L_t / R = sqrt((1 + phi) / (1 - phi)) - 1 (paper Eq. 12)."""
    phi = _check_phi(phi)
    return np.sqrt((1 + phi) / (1 - phi)) - 1


def chi(phi):
    """chi(phi) = ((1 - phi) / phi) sqrt(sqrt((1 + phi) / (1 - phi)) - 1) (Eq. 16)."""
    phi = _check_phi(phi)
    return (1 - phi) / phi * np.sqrt(tip_ratio(phi))


def characteristic_length(phi, a_mm2=PAPER_A_MM2):
    """Lambda = 2 sqrt(A) chi(phi): half the finger width, mm (Eq. 15)."""
    return 2.0 * np.sqrt(a_mm2) * chi(phi)


def tip_thickness(phi, a_mm2=PAPER_A_MM2):
    """L_t = sqrt(A (sqrt((1+phi)/(1-phi)) - 1)): front thickness at a tip, mm (Eq. 14)."""
    return np.sqrt(a_mm2 * tip_ratio(phi))


def tip_radius(phi, a_mm2=PAPER_A_MM2):
    """R = L_t / (L_t / R): radius of a steady finger tip, mm."""
    return tip_thickness(phi, a_mm2) / tip_ratio(phi)


def theory_table(phis, a_mm2=PAPER_A_MM2) -> list[dict]:
    """chi, Lambda, L_t and R for each phi, as dicts."""
    return [
        {
            "phi": float(p),
            "chi": float(chi(p)),
            "lambda_mm": float(characteristic_length(p, a_mm2)),
            "Lt_mm": float(tip_thickness(p, a_mm2)),
            "R_mm": float(tip_radius(p, a_mm2)),
        }
        for p in phis
    ]
