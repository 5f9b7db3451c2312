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

from .jit import kernel


@njit(cache=True)
def second_derivatives(t, v, n, m):
    """Not-a-knot second derivatives ``m[:n]`` of the spline through (t, v).

    t must be strictly increasing and n >= 4.
    """
    solve_second_derivatives(t, v, v, n, m, np.empty(n), np.empty((5, n)))


@kernel
def solve_second_derivatives(t, vx, vy, n, mx, my, work, lo=0, hi=-1):
    """Second derivatives of the not-a-knot splines through (t, vx) and (t, vy).

    Both share the matrix, which is factored once. The two not-a-knot
    conditions are eliminated, which leaves a tridiagonal system in
    m[1..n-2] (Thomas algorithm). ``work``: scratch, shape (5, >= n). Only
    m[lo..hi] (hi < 0: up to n - 1) are needed: the back substitution stops
    there (every value it gives is the same as in the full solve).
    """
    if hi < 0:
        hi = n - 1
    h0 = t[1] - t[0]
    h1 = t[2] - t[1]
    hn2 = t[n - 1] - t[n - 2]  # last interval
    hn3 = t[n - 2] - t[n - 3]  # second-last interval
    k = n - 2  # unknowns m[1..n-2]
    lower = work[0]
    di = work[1]
    up = work[2]
    rx = work[3]
    ry = work[4]
    # the slope of an interval serves the rows on both of its sides
    ha = h0
    sxa = (vx[1] - vx[0]) / ha
    sya = (vy[1] - vy[0]) / ha
    for r in range(k):
        i = r + 1
        hb = t[i + 1] - t[i]
        sxb = (vx[i + 1] - vx[i]) / hb
        syb = (vy[i + 1] - vy[i]) / hb
        lower[r] = ha
        di[r] = 2.0 * (ha + hb)
        up[r] = hb
        rx[r] = 6.0 * (sxb - sxa)
        ry[r] = 6.0 * (syb - sya)
        ha, sxa, sya = hb, sxb, syb
    # m0 = ((h0 + h1) m1 - h0 m2) / h1 folded into the first row
    di[0] += h0 * (h0 + h1) / h1
    up[0] -= h0 * h0 / h1
    # m[n-1] = ((hn3 + hn2) m[n-2] - hn2 m[n-3]) / hn3 folded into the last row
    di[k - 1] += hn2 * (hn3 + hn2) / hn3
    lower[k - 1] -= hn2 * hn2 / hn3
    for r in range(1, k):
        w = lower[r] / di[r - 1]
        di[r] -= w * up[r - 1]
        rx[r] -= w * rx[r - 1]
        ry[r] -= w * ry[r - 1]
    mx[k] = rx[k - 1] / di[k - 1]
    my[k] = ry[k - 1] / di[k - 1]
    for r in range(k - 2, max(lo, 1) - 2, -1):
        mx[r + 1] = (rx[r] - up[r] * mx[r + 2]) / di[r]
        my[r + 1] = (ry[r] - up[r] * my[r + 2]) / di[r]
    if lo == 0:
        mx[0] = ((h0 + h1) * mx[1] - h0 * mx[2]) / h1
        my[0] = ((h0 + h1) * my[1] - h0 * my[2]) / h1
    if hi == n - 1:
        mx[n - 1] = ((hn3 + hn2) * mx[n - 2] - hn2 * mx[n - 3]) / hn3
        my[n - 1] = ((hn3 + hn2) * my[n - 2] - hn2 * my[n - 3]) / hn3


@kernel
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


@njit(cache=True, inline="always")
def chord(x0, y0, x1, y1):
    """Distance (mm) from (x0, y0) to (x1, y1), its squares as products: numpy's
    scalar ``**`` goes through ``pow``, which can round the last bit otherwise
    than numba's product, and the pure-Python path must compute what numba does."""
    dx = x1 - x0
    dy = y1 - y0
    return np.sqrt(dx * dx + dy * dy)


@kernel
def chord_parameters(x, y, n, t):
    """Chord-length parameters t[:n] of the points (x, y), t[0] = 0."""
    t[0] = 0.0
    for i in range(1, n):
        dx = x[i] - x[i - 1]
        dy = y[i] - y[i - 1]
        t[i] = t[i - 1] + np.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always")
def curvature_and_tangent(dx, dy, ddx, ddy):
    """Signed curvature (1/mm) and unit tangent of a plane curve from its
    first and second derivatives at a point."""
    speed = np.sqrt(dx * dx + dy * dy)
    kappa = (dx * ddy - dy * ddx) / (speed * speed * speed)
    return kappa, dx / speed, dy / speed


@njit(cache=True)
def curvature_at(x, y, n, c):
    """Curvature (1/mm) and unit tangent of the spline through n points at point c.

    The curvature is positive where the curve turns left (counter-clockwise),
    which for a chain with the air on its left is the SPEC's sign convention
    (centre of curvature on the air side).
    """
    return curvature_with(x, y, n, c, np.empty((8, n)))


@kernel
def curvature_with(x, y, n, c, work):
    """:func:`curvature_at` with caller-provided scratch ``work[8, >= n]``."""
    t = work[0]
    mx = work[1]
    my = work[2]
    chord_parameters(x, y, n, t)
    j = c if c < n - 1 else n - 2
    solve_second_derivatives(t, x, y, n, mx, my, work[3:], j, j + 1)
    _, dx, ddx = evaluate(t, x, mx, j, t[c])
    _, dy, ddy = evaluate(t, y, my, j, t[c])
    return curvature_and_tangent(dx, dy, ddx, ddy)


@njit(cache=True)
def lsq_curvature_at(x, y, n, c):
    """Curvature (1/mm) and unit tangent at point c of the least-squares cubic
    through n >= 4 points, parameterised by chord length (what FITPACK's
    ``splprep`` returns with its default smoothing, s = m - sqrt(2 m), for a
    few points: the smoothest spline within s, a single cubic)."""
    return lsq_curvature_with(x, y, n, c, np.empty((8, n)))


@kernel
def lsq_curvature_with(x, y, n, c, work):
    """:func:`lsq_curvature_at` with caller-provided scratch ``work[8, >= n]``."""
    t = work[0]
    chord_parameters(x, y, n, t)
    t0 = t[c]
    h = max(t[n - 1] - t0, t0 - t[0])
    # normal equations in s = (t - t0) / h: a[r, q] = sum s^(r+q), right-hand sides bx, by
    a = work[1:5, :4]
    bx = work[5, :4]
    by = work[6, :4]
    a[:, :] = 0.0
    bx[:] = 0.0
    by[:] = 0.0
    for i in range(n):
        s = (t[i] - t0) / h
        pr = 1.0
        for r in range(4):
            pq = pr
            for q in range(4):
                a[r, q] += pq
                pq *= s
            bx[r] += x[i] * pr
            by[r] += y[i] * pr
            pr *= s
    for col in range(4):  # Gauss-Jordan with partial pivoting
        piv = col
        for r in range(col + 1, 4):
            if abs(a[r, col]) > abs(a[piv, col]):
                piv = r
        if piv != col:
            for q in range(4):
                a[col, q], a[piv, q] = a[piv, q], a[col, q]
            bx[col], bx[piv] = bx[piv], bx[col]
            by[col], by[piv] = by[piv], by[col]
        for r in range(4):
            if r != col:
                f = a[r, col] / a[col, col]
                for q in range(col, 4):
                    a[r, q] -= f * a[col, q]
                bx[r] -= f * bx[col]
                by[r] -= f * by[col]
    dx = bx[1] / a[1, 1] / h
    dy = by[1] / a[1, 1] / h
    ddx = 2.0 * bx[2] / a[2, 2] / (h * h)
    ddy = 2.0 * by[2] / a[2, 2] / (h * h)
    return curvature_and_tangent(dx, dy, ddx, ddy)
