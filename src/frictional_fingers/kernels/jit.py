"""The decorator of the simulation's numba kernels."""

from __future__ import annotations

from numba import njit

# ``njit(cache=True)`` without numba's reference counting (NRT), for kernels
# that neither allocate arrays nor return them. With it, numba takes and
# drops a reference to every array a call receives (two atomic operations
# each: tens of ns for a call with a few arrays), and its pruning pass does not
# remove such pairs across calls (numba issues 2345, 2350): for the small
# kernels of a step that costs as much as their work. A kernel that
# allocates does not compile with it (nor do its callees, which inherit the
# option). A kernel must not return an array either: a reference-counting
# caller would drop a reference it never got. Scratch rows are passed in and
# filled instead.
kernel = njit(cache=True, _nrt=False)
