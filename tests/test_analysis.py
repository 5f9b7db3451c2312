"""Pattern measurements: area, perimeter, Lambda, self-crossings."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from frictional_fingers.analysis import (
    polygon_area,
    polygon_perimeter,
    self_crossings,
)


def regular(n, r=1.0, cx=0.0, cy=0.0, phase=0.0):
    th = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([cx + r * np.cos(th), cy + r * np.sin(th)], axis=1)


@pytest.mark.parametrize("n", [3, 4, 7, 100])
@pytest.mark.parametrize("r", [0.5, 3.0])
def test_regular_polygon(n, r):
    xy = regular(n, r, cx=10.0, cy=-4.0, phase=0.3)
    area = 0.5 * n * r * r * np.sin(2 * np.pi / n)
    perim = 2 * n * r * np.sin(np.pi / n)
    # rtol 1e-12: a few roundings per vertex, with the centre far from the origin
    assert polygon_area(xy) == pytest.approx(area, rel=1e-12)
    assert polygon_perimeter(xy) == pytest.approx(perim, rel=1e-12)
    assert polygon_area(xy[::-1]) == pytest.approx(-area, rel=1e-12)  # clockwise
    assert polygon_perimeter(xy[::-1]) == pytest.approx(perim, rel=1e-12)


def test_rectangle():
    xy = np.array([[1.0, 2.0], [4.0, 2.0], [4.0, 7.0], [1.0, 7.0]])
    assert polygon_area(xy) == 15.0
    assert polygon_area(xy[::-1]) == -15.0
    assert polygon_perimeter(xy) == 16.0
    assert polygon_perimeter(xy, closed=False) == 11.0


def test_self_crossings_simple_shapes():
    assert self_crossings(regular(3)) == 0
    assert self_crossings(regular(50, 3.0)) == 0
    bowtie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert self_crossings(bowtie) > 0
    # figure eight: a lemniscate traced once
    t = 2 * np.pi * np.arange(80) / 80
    eight = np.stack([np.sin(t), np.sin(t) * np.cos(t)], axis=1)
    assert self_crossings(eight) > 0
    # open chains: a Z does not cross, an alpha loop does
    assert self_crossings(np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), closed=False) == 0
    assert self_crossings(np.array([[0, 0], [2, 0], [1, 1], [1, -1.0]]), closed=False) > 0
    assert self_crossings(np.array([[0, 0], [2, 0], [1, 1], [1, -1.0]]), closed=True) > 0


def test_touching_is_not_a_crossing():
    # a vertex on another segment (T-junction) is not a proper crossing
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert self_crossings(xy) == 0


@pytest.mark.parametrize("node", [0, 7, 19])
def test_node_moved_across_opposite_side(node):
    xy = regular(20, 2.0)
    assert self_crossings(xy) == 0
    moved = xy.copy()
    moved[node] = -1.2 * xy[node]  # through the centre, beyond the far side
    assert self_crossings(moved) > 0
    # moved only inwards (still star-shaped about the centre): no crossing
    moved[node] = 0.3 * xy[node]
    assert self_crossings(moved) == 0


def test_fine_chain_with_one_spike():
    # many short segments (fine buckets) and one long spike crossing them
    xy = regular(400, 5.0)
    assert self_crossings(xy) == 0
    xy[100] = xy[300] * 1.05  # the two long edges cross the far side
    assert self_crossings(xy) > 0


@st.composite
def star_polygons(draw):
    n = draw(st.integers(4, 60))
    gaps = np.array(draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n)))
    theta = np.cumsum(gaps) / gaps.sum() * 2 * np.pi
    steps = np.append(np.diff(theta), 2 * np.pi - theta[-1] + theta[0])
    # star-shaped about the centre: every angular step in (0, pi)
    assume(steps.min() > 1e-3 and steps.max() < np.pi - 1e-3)
    radii = np.array(draw(st.lists(st.floats(0.1, 10.0), min_size=n, max_size=n)))
    cx, cy = draw(st.floats(-50, 50)), draw(st.floats(-50, 50))
    return np.stack([cx + radii * np.cos(theta), cy + radii * np.sin(theta)], axis=1)


@settings(deadline=None, max_examples=200)
@given(star_polygons(), st.booleans())
def test_star_polygons_do_not_cross(xy, reverse):
    if reverse:
        xy = xy[::-1].copy()
    assert self_crossings(xy) == 0
    assert (polygon_area(xy) > 0) != reverse  # counter-clockwise is positive
