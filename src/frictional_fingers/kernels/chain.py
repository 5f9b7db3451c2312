"""The node chain and its priority queue, as plain arrays for numba.

Nodes live in fixed-capacity arrays and form a doubly linked list, so a step
replaces a few nodes in O(1) whatever the chain length. Per node:

* ``nf[node, :]`` (float64): position X, Y (mm), curvature KAPPA (1/mm),
  outward unit normal NX, NY (pointing from the air into the liquid), DIST to
  the link cell centre (mm), the thickness noise NOISE (mm), and KEY, a lower
  bound of the node's threshold (mm) used by the queue;
* ``ni[node, :]`` (int64): PREV, NEXT, STATE (FREE, MOBILE, STAGNANT), LINK
  (flat index of the link cell, -1 if none) and HPOS (position in the heap,
  -1 if not queued).

The air is on the left of the chain direction (a closed chain runs counter-
clockwise), so the outward normal is the tangent turned clockwise.

The queue is an indexed binary min-heap of node ids ordered by KEY: every
queued node has one entry, and a key can be raised or lowered in O(log n).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .jit import kernel

# float columns
X, Y, KAPPA, NX, NY, DIST, NOISE, KEY = range(8)
N_FLOAT = 8
# int columns
PREV, NEXT, STATE, LINK, HPOS = range(5)
N_INT = 5
# node states
FREE, MOBILE, STAGNANT = 0, 1, 2


def allocate(capacity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Empty node storage: (nf, ni, heap, free stack) for ``capacity`` nodes."""
    nf = np.zeros((capacity, N_FLOAT))
    ni = np.full((capacity, N_INT), -1, dtype=np.int64)
    ni[:, STATE] = FREE
    heap = np.full(capacity, -1, dtype=np.int64)
    free = np.arange(capacity - 1, -1, -1, dtype=np.int64)  # pop from the end
    return nf, ni, heap, free


def grow(nf, ni, heap, free, n_free, capacity):
    """Copy node storage into arrays of the larger ``capacity``.

    Returns the new (nf, ni, heap, free, n_free); node ids are unchanged.
    """
    old = nf.shape[0]
    nf2, ni2, heap2, _ = allocate(capacity)
    nf2[:old] = nf
    ni2[:old] = ni
    heap2[:old] = heap
    new_ids = np.arange(capacity - 1, old - 1, -1, dtype=np.int64)
    free2 = np.concatenate([new_ids, free[:n_free]])
    free2 = np.concatenate([free2, np.zeros(capacity - free2.shape[0], np.int64)])
    return nf2, ni2, heap2, free2, n_free + capacity - old


@njit(cache=True)
def chain_order(ni, head):
    """Node ids in chain order starting at ``head`` (closed chain)."""
    n = 1
    node = ni[head, NEXT]
    while node != head and node >= 0:
        n += 1
        node = ni[node, NEXT]
    ids = np.empty(n, np.int64)
    node = head
    for k in range(n):
        ids[k] = node
        node = ni[node, NEXT]
    return ids


@njit(cache=True)
def chain_nodes(nf, ni, head, n):
    """Positions (n, 2) and states (n,) of the ``n`` nodes of the chain in
    chain order from ``head`` (as :func:`chain_order`), in one walk along it."""
    xy = np.empty((n, 2))
    state = np.empty(n, ni.dtype)
    node = head
    for k in range(n):
        xy[k, 0] = nf[node, X]
        xy[k, 1] = nf[node, Y]
        state[k] = ni[node, STATE]
        node = ni[node, NEXT]
    if node != head and node >= 0:  # an open chain's last node has no next
        raise ValueError("the chain does not hold the counted number of nodes")
    return xy, state


# --------------------------------------------------------------------------
# indexed min-heap on nf[:, KEY]


@kernel
def _swap(heap, ni, a, b):
    na = heap[a]
    nb = heap[b]
    heap[a] = nb
    heap[b] = na
    ni[nb, HPOS] = a
    ni[na, HPOS] = b


@kernel
def _sift_up(heap, nf, ni, pos):
    while pos > 0:
        parent = (pos - 1) >> 1
        if nf[heap[pos], KEY] < nf[heap[parent], KEY] or (
            nf[heap[pos], KEY] == nf[heap[parent], KEY] and heap[pos] < heap[parent]
        ):
            _swap(heap, ni, pos, parent)
            pos = parent
        else:
            break


@kernel
def _less(nf, a, b):
    return nf[a, KEY] < nf[b, KEY] or (nf[a, KEY] == nf[b, KEY] and a < b)


@kernel
def _sift_down(heap, nf, ni, pos, size):
    while True:
        left = 2 * pos + 1
        if left >= size:
            break
        child = left
        right = left + 1
        if right < size and _less(nf, heap[right], heap[left]):
            child = right
        if _less(nf, heap[child], heap[pos]):
            _swap(heap, ni, pos, child)
            pos = child
        else:
            break


@kernel
def heap_set(heap, nf, ni, cnt, size_slot, node, key):
    """Queue ``node`` with ``key``, or move it if it is already queued."""
    nf[node, KEY] = key
    pos = ni[node, HPOS]
    if pos < 0:
        pos = cnt[size_slot]
        heap[pos] = node
        ni[node, HPOS] = pos
        cnt[size_slot] += 1
        _sift_up(heap, nf, ni, pos)
    else:
        _sift_up(heap, nf, ni, pos)
        _sift_down(heap, nf, ni, ni[node, HPOS], cnt[size_slot])


@kernel
def heap_remove(heap, nf, ni, cnt, size_slot, node):
    """Take ``node`` out of the queue (no-op if it is not queued)."""
    pos = ni[node, HPOS]
    if pos < 0:
        return
    last = cnt[size_slot] - 1
    if pos != last:
        _swap(heap, ni, pos, last)
    cnt[size_slot] -= 1
    heap[last] = -1
    ni[node, HPOS] = -1
    if pos < cnt[size_slot]:
        moved = heap[pos]
        _sift_up(heap, nf, ni, pos)
        _sift_down(heap, nf, ni, ni[moved, HPOS], cnt[size_slot])
