"""Datasets whose chunks are compressed here and written directly: HDF5's own
filter pipeline (shuffle, gzip) reads them back as they were written."""

import zlib

import h5py
import numpy as np
import pytest

from frictional_fingers import chunked

RECORD = np.dtype([("cell", "<u4"), ("change", "<f4"), ("compact", "u1")])


def records(n, seed=0):
    rng = np.random.default_rng(seed)
    out = np.empty(n, RECORD)
    out["cell"] = rng.integers(0, 2**32, n, dtype=np.uint32)
    out["change"] = rng.normal(size=n).astype(np.float32)
    out["compact"] = rng.integers(0, 2, n)
    return out


@pytest.fixture(params=["isal", "zlib"])
def deflate(request, monkeypatch):
    """ISA-L, and zlib as where isal is not installed: both write zlib streams."""
    if request.param == "zlib":
        monkeypatch.setattr(chunked, "_deflate", zlib.compress)
    return request.param


def test_a_created_array_reads_back_through_the_filters(tmp_path, deflate):
    """2-D float64 with edge chunks, and a compound 1-D array: the same values,
    the shuffle and gzip filters recorded, and the chunks stored filtered."""
    field = np.random.default_rng(1).random((301, 77))
    with h5py.File(tmp_path / "a.h5", "w") as f:
        chunked.create(f, "field", field, chunks=(64, 32))
        chunked.create(f, "table", records(1000), chunks=(256,), maxshape=(None,))
        chunked.create(f, "empty", np.zeros((0, 3)))
    with h5py.File(tmp_path / "a.h5", "r") as f:
        np.testing.assert_array_equal(f["field"][()], field)
        np.testing.assert_array_equal(f["table"][()], records(1000))
        assert f["field"].compression == "gzip" and f["field"].shuffle
        assert f["table"].compression == "gzip" and f["table"].shuffle
        assert f["field"].id.get_chunk_info(0).filter_mask == 0  # every filter applied
        assert f["empty"].shape == (0, 3)
        stored = sum(
            f["field"].id.get_chunk_info(k).size for k in range(f["field"].id.get_num_chunks())
        )
        assert stored < field.nbytes  # compressed, not raw


@pytest.mark.parametrize("cuts", [[0, 256, 512], [0, 100, 700, 701, 1500], [0, 3, 10, 2000]])
def test_appends_from_any_row_read_back(tmp_path, cuts, deflate):
    """Appends that start and end inside chunks or on their boundaries, in
    files reopened between them as a run writes them."""
    rows = records(cuts[-1], seed=2)
    with h5py.File(tmp_path / "b.h5", "w") as f:
        f.create_dataset(
            "t", shape=(0,), maxshape=(None,), dtype=RECORD, chunks=(256,), **chunked.FILTERS
        )
    for a, b in zip(cuts, cuts[1:]):
        with h5py.File(tmp_path / "b.h5", "r+") as f:
            assert chunked.append(f["t"], rows[a:b]) == a
    with h5py.File(tmp_path / "b.h5", "r") as f:
        np.testing.assert_array_equal(f["t"][()], rows)


def test_rows_are_written_as_the_dataset_stores_them(tmp_path):
    """Integers into a float64 column (the series' node counts) are converted
    to its type, not written as raw bytes."""
    with h5py.File(tmp_path / "c.h5", "w") as f:
        d = f.create_dataset("s", shape=(600,), dtype="f8", chunks=(256,), **chunked.FILTERS)
        chunked.write_rows(d, 0, np.arange(600, dtype=np.int64))
        np.testing.assert_array_equal(d[()], np.arange(600.0))
