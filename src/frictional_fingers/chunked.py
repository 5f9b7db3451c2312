"""Compressed HDF5 datasets written chunk by chunk, compressed here.

The datasets are ordinary chunked datasets with HDF5's shuffle and gzip
(deflate) filters, which every HDF5 reader decodes. Their chunks are
shuffled and deflated here, by ISA-L (the ``isal`` package, faster than
zlib; zlib where it is not installed), and
written with HDF5's direct chunk write, which bypasses HDF5's own, slower
filter pipeline. A chunk only partly filled by an append goes through that
pipeline, and is written again whole once the rows after it fill it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit

try:  # a zlib stream either way
    from isal.isal_zlib import compress as _deflate
except ImportError:  # pragma: no cover - isal has wheels for the usual platforms
    from zlib import compress as _deflate

# the filters of every compressed dataset (lossless), shuffle before gzip: HDF5 applies
# them (gzip level 1) to a chunk an append leaves unfilled, chunk_bytes (at LEVEL) to
# every other chunk
FILTERS = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
LEVEL = 2  # ISA-L's level 2: as fast as its level 1, and a little smaller


def chunk_bytes(block: np.ndarray) -> bytes:
    """One chunk as the shuffle and deflate filters store it: the k-th bytes of
    every element together, for each k, then deflated."""
    raw = np.ascontiguousarray(block).view(np.uint8).reshape(block.size, block.dtype.itemsize)
    out = np.empty(raw.size, np.uint8)
    _shuffle(raw, out)
    return _deflate(out, LEVEL)


@njit(cache=True)
def _shuffle(raw, out):
    """HDF5's shuffle of the (elements, bytes) array ``raw`` into ``out``."""
    n, width = raw.shape
    for b in range(width):
        for i in range(n):
            out[b * n + i] = raw[i, b]


def create(group, name: str, data: np.ndarray, chunks=True, maxshape=None):
    """A new compressed dataset ``name`` of ``group`` holding ``data`` (chunk
    shape ``chunks``, or h5py's choice; an empty array without a chunk shape
    is stored uncompressed, as HDF5 cannot guess one). Returns the dataset."""
    if data.size == 0 and chunks is True:
        return group.create_dataset(name, data=data, maxshape=maxshape)
    dset = group.create_dataset(
        name, shape=data.shape, dtype=data.dtype, chunks=chunks, maxshape=maxshape, **FILTERS
    )
    _write_whole_chunks(dset, np.asarray(data, dset.dtype), (0,) * data.ndim)
    return dset


def append(dset, rows: np.ndarray) -> int:
    """Append ``rows`` to the 1-D resizable compressed dataset ``dset``;
    returns the first new row's index."""
    start = dset.shape[0]
    dset.resize((start + len(rows),))
    write_rows(dset, start, rows)
    return start


def write_rows(dset, start: int, rows: np.ndarray) -> None:
    """Write ``rows`` into the 1-D compressed dataset ``dset`` from row ``start``."""
    rows = np.asarray(rows, dset.dtype)
    size = dset.chunks[0]
    end = start + len(rows)
    first = -(-start // size) * size  # the first chunk that the rows fill from its start
    last = max(end // size * size, first)  # and the end of the last one they fill
    if first >= end:
        dset[start:end] = rows
        return
    if start < first:
        dset[start:first] = rows[: first - start]
    _write_whole_chunks(dset, rows[first - start : last - start], (first,))
    if last < end:
        dset[last:end] = rows[last - start :]


def _write_whole_chunks(dset, data: np.ndarray, origin: tuple[int, ...]) -> None:
    """Write ``data`` at ``origin`` (on chunk boundaries) chunk by chunk; a chunk
    at the dataset's edge is padded with zeros (its fill value) to full size."""
    shape = dset.chunks
    counts = [math.ceil(n / c) for n, c in zip(data.shape, shape)]
    for index in itertools.product(*(range(k) for k in counts)):
        lo = [k * c for k, c in zip(index, shape)]
        block = data[tuple(slice(a, a + c) for a, c in zip(lo, shape))]
        if block.shape != shape:
            full = np.zeros(shape, data.dtype)
            full[tuple(slice(0, n) for n in block.shape)] = block
            block = full
        offset = tuple(o + a for o, a in zip(origin, lo))
        dset.id.write_direct_chunk(offset, chunk_bytes(block))
