"""Local interpolating cubic splines of the interface (numba kernels).

The chain is a plane curve r(t) = (x(t), y(t)) parameterised by chord length
(the piecewise-linear arc length), as in the paper. Each coordinate is an
interpolating cubic spline with not-a-knot ends (what FITPACK's interpolating
``splprep(s=0, k=3)`` gives), stored by its knot values and second
derivatives M. Lengths in mm.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def second_derivatives(t, v, n, m):
    """Not-a-knot second derivatives ``m[:n]`` of the spline through (t, v).

    t must be strictly increasing and n >= 4. The two not-a-knot conditions are
    eliminated, which leaves a tridiagonal system in m[1..n-2] (Thomas).
    """
    h0 = t[1] - t[0]
    h1 = t[2] - t[1]
    hn2 = t[n - 1] - t[n - 2]  # last interval
    hn3 = t[n - 2] - t[n - 3]  # second-last interval
    k = n - 2  # unknowns m[1..n-2]
    lo = np.empty(k)
    di = np.empty(k)
    up = np.empty(k)
    rhs = np.empty(k)
    for r in range(k):
        i = r + 1
        ha = t[i] - t[i - 1]
        hb = t[i + 1] - t[i]
        lo[r] = ha
        di[r] = 2.0 * (ha + hb)
        up[r] = hb
        rhs[r] = 6.0 * ((v[i + 1] - v[i]) / hb - (v[i] - v[i - 1]) / ha)
    # m0 = ((h0 + h1) m1 - h0 m2) / h1 folded into the first row
    di[0] += h0 * (h0 + h1) / h1
    up[0] -= h0 * h0 / h1
    # m[n-1] = ((hn3 + hn2) m[n-2] - hn2 m[n-3]) / hn3 folded into the last row
    di[k - 1] += hn2 * (hn3 + hn2) / hn3
    lo[k - 1] -= hn2 * hn2 / hn3
    # Thomas algorithm
    for r in range(1, k):
        w = lo[r] / di[r - 1]
        di[r] -= w * up[r - 1]
        rhs[r] -= w * rhs[r - 1]
    m[k] = rhs[k - 1] / di[k - 1]
    for r in range(k - 2, -1, -1):
        m[r + 1] = (rhs[r] - up[r] * m[r + 2]) / di[r]
    m[0] = ((h0 + h1) * m[1] - h0 * m[2]) / h1
    m[n - 1] = ((hn3 + hn2) * m[n - 2] - hn2 * m[n - 3]) / hn3


@njit(cache=True)
def evaluate(t, v, m, j, s):
    """Value, first and second derivative of the spline at s in interval j."""
    h = t[j + 1] - t[j]
    a = t[j + 1] - s
    b = s - t[j]
    ca = v[j] / h - m[j] * h / 6.0
    cb = v[j + 1] / h - m[j + 1] * h / 6.0
    val = (m[j] * a * a * a + m[j + 1] * b * b * b) / (6.0 * h) + ca * a + cb * b
    d1 = (-m[j] * a * a + m[j + 1] * b * b) / (2.0 * h) - ca + cb
    d2 = (m[j] * a + m[j + 1] * b) / h
    return val, d1, d2


@njit(cache=True)
def chord_parameters(x, y, n, t):
    """Chord-length parameters t[:n] of the points (x, y), t[0] = 0."""
    t[0] = 0.0
    for i in range(1, n):
        t[i] = t[i - 1] + np.hypot(x[i] - x[i - 1], y[i] - y[i - 1])


@njit(cache=True)
def curvature_at(x, y, n, c):
    """Curvature (1/mm) and unit tangent of the spline through n points at point c.

    The curvature is positive where the curve turns left (counter-clockwise),
    which for a chain with the air on its left is the SPEC's sign convention
    (centre of curvature on the air side).
    """
    t = np.empty(n)
    mx = np.empty(n)
    my = np.empty(n)
    chord_parameters(x, y, n, t)
    second_derivatives(t, x, n, mx)
    second_derivatives(t, y, n, my)
    j = c if c < n - 1 else n - 2
    _, dx, ddx = evaluate(t, x, mx, j, t[c])
    _, dy, ddy = evaluate(t, y, my, j, t[c])
    speed = np.hypot(dx, dy)
    kappa = (dx * ddy - dy * ddx) / (speed * speed * speed)
    return kappa, dx / speed, dy / speed
