"""HDF5 run files: config, time series, snapshots and a checkpoint (h5py).

Layout of ``DIR/run.h5`` (format version 2)::

    /                     attrs: format, format_version, package_version,
                          versions (JSON: python, numpy, scipy, numba, h5py),
                          config (TOML), seed, summary (JSON, once finished)
    /series/<column>      1-D, one row per recorded step: step, air_area_mm2,
                          perimeter_mm, p_min_mm, nodes, stagnant_nodes, and derived
                          from them time_s (h (A_air - A_0) / q), lambda_mm
                          (A_air / C) and mobile_nodes
    /reference_concentration  (ny, nx) float64: the bead field at the start
    /snapshots/index      a record per snapshot: step, air_area_mm2, time_s, and
                          where its rows start in chain and cells, and how many
    /snapshots/chain      records x, y (float64, mm) and state (int8: 1 mobile,
                          2 stagnant) of each snapshot's nodes, in chain order
                          (air on the left)
    /snapshots/cells      records cell (uint32, flat index j * nx + i), change
                          (float32: f minus the reference; 0 where air covers
                          the cell wholly), air (float32: the air fraction) and
                          compact (uint8: 1 where f = 1 exactly), for every cell
                          where one of them differs from the snapshot before
                          (before the first: no change, no air, the reference's
                          compact cells)
    (format 1, 0.1-0.4: a group /snapshots/<k> per snapshot, k = 000000, ...,
    with chain_xy, node_state and, in a window [j0, j1, i0, i1] around the
    pattern, the whole concentration_change, compact and air_fraction)
    /checkpoint/<array>   the complete state (float64/int64, exact) at the last
                          checkpoint before the run finished, one dataset per
                          array of kernels.state.State but the scratch; attrs: step,
                          mass_initial, air_initial_mm2, wall_s,
                          next_snapshot_air_mm2, next_snapshot_step, checksums
                          (JSON: a CRC-32 of each array), and the rows the growing
                          tables had when it was written: series_rows (of each
                          /series column), index_rows, chain_rows and cells_rows
                          (of /snapshots/index, chain and cells; written after 0.4.1)
    /checkpoint_previous  the checkpoint before the last, as /checkpoint (only
                          while the run goes on, and once two were written after
                          0.4.1): a run whose last checkpoint is damaged resumes
                          from it (:meth:`RunWriter.roll_back` cuts the tables
                          back to its rows)

Every array but the running checkpoints is compressed losslessly (gzip with
shuffle). The two running checkpoints take turns: each write renames the
last to ``checkpoint_previous`` and rewrites the one before it in place as
the new ``checkpoint`` (HDF5 links renamed, no data copied), so the file
does not grow with checkpoints; the finished file keeps only the last,
compressed. The file is only ever replaced whole: each write goes to a copy
that is then renamed over the old file (``os.replace``). A run killed at any
moment leaves the last complete file, which opens and resumes.
"""

from __future__ import annotations

import errno
import json
import os
import platform
import re
import zlib
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from . import __version__, chunked
from .config import Config, ConfigError
from .kernels import state as S
from .kernels.field import FULL, stored_changes
from .state import float_params, int_switches

FORMAT = "frictional-fingers run"
FORMAT_VERSION = 2
# format 1 (versions 0.1-0.4) named the checkpoint's arrays by the stepper's tuple and
# kept the stop code in an attribute; its short parameter and counter arrays predate
# slots added since (see migrate_checkpoint)
V1_NAMES = {
    "nf": "node_float",
    "ni": "node_int",
    "cnt": "counters",
    "acc": "totals",
    "conc": "concentration",
    "offsets": "stencil",
    "offdist": "stencil_dist",
    "prm": "params",
    "iprm": "switches",
    "offstart": "stencil_start",
}
RUN_FILE = "run.h5"
CHECKPOINT = "checkpoint"  # the last checkpoint's group
PREVIOUS = "checkpoint_previous"  # the one before it, while the run goes on
SPARE = "checkpoint_spare"  # a name for the moment the two swap
# a checkpoint's attributes holding the rows the growing tables had when it was written
# (the series' columns each have series_rows), and the tables
TABLE_ROWS = {
    "series_rows": "series",
    "index_rows": "snapshots/index",
    "chain_rows": "snapshots/chain",
    "cells_rows": "snapshots/cells",
}
DERIVED = ("time_s", "lambda_mm", "mobile_nodes")  # series columns computed from the others


class RunFileError(Exception):
    """A run file that is missing, truncated, corrupted or not a run file."""


class DamagedCheckpoint(RunFileError):
    """A checkpoint whose array ``array`` does not match its stored checksum."""

    def __init__(self, message: str, array: str):
        super().__init__(message)
        self.array = array


def _h5py():
    import h5py

    return h5py


def dependency_versions() -> dict[str, str]:
    import numba
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "h5py": _h5py().__version__,
        "frictional_fingers": __version__,
    }


@dataclass
class Snapshot:
    """The pattern at one step. Its concentration is the run's but in cells
    wholly covered by air (air_fraction 1 as stored, in float32), which hold no
    liquid and no beads: there it is the reference field's."""

    step: int
    air_area_mm2: float
    time_s: float
    chain_xy: np.ndarray
    node_state: np.ndarray
    concentration: np.ndarray
    air_fraction: np.ndarray

    @property
    def air_mask(self) -> np.ndarray:
        return self.air_fraction >= 0.5


# a snapshot's records: its chain's nodes, and the cells that changed since the one before
CHAIN_RECORD = np.dtype([("x", "<f8"), ("y", "<f8"), ("state", "i1")])
CELL_RECORD = np.dtype([("cell", "<u4"), ("change", "<f4"), ("air", "<f4"), ("compact", "u1")])
INDEX_RECORD = np.dtype(
    [
        ("step", "<i8"),
        ("air_area_mm2", "<f8"),
        ("time_s", "<f8"),
        ("chain_start", "<i8"),
        ("chain_count", "<i8"),
        ("cells_start", "<i8"),
        ("cells_count", "<i8"),
    ]
)


class StoredFields(NamedTuple):
    """A snapshot's fields over the whole grid as a run file stores them: the
    change of f from the reference (float32; 0 in cells wholly covered by air,
    which hold no beads), the air fraction (float32) and where f = 1 exactly
    (uint8: the float32 change cannot restore 1)."""

    change: np.ndarray
    air: np.ndarray
    compact: np.ndarray

    @classmethod
    def before_any(cls, reference: np.ndarray) -> StoredFields:
        """The fields the first snapshot is stored against: no change, no air,
        and the reference's compact cells."""
        return cls(
            np.zeros(reference.shape, np.float32),
            np.zeros(reference.shape, np.float32),
            (reference >= FULL).astype(np.uint8),
        )

    def copy(self) -> StoredFields:
        return StoredFields(self.change.copy(), self.air.copy(), self.compact.copy())

    def concentration(self, reference: np.ndarray) -> np.ndarray:
        """f restored from these fields and the reference (float64)."""
        conc = reference + self.change
        conc[self.compact.astype(bool)] = 1.0
        return conc


@dataclass
class _Pending:
    """A snapshot waiting to be written: its fields where they differ from the
    snapshot before it (flat cell indices and the values there)."""

    step: int
    air_area_mm2: float
    time_s: float
    chain_xy: np.ndarray
    node_state: np.ndarray
    cells: np.ndarray
    change: np.ndarray
    air: np.ndarray
    compact: np.ndarray


def _delta(sim, reference: np.ndarray, last: StoredFields) -> _Pending:
    """The snapshot of ``sim`` against the fields ``last`` of the one before it
    (updated in place): the cells whose fields changed, of those the kernels
    touched since (:func:`.kernels.field.stored_changes`)."""
    touched = sim.kernel_state.touched
    # at most the cells of the runs set (the last run may reach past the grid)
    size = min(int(np.count_nonzero(touched)) << S.TOUCH_SHIFT, sim.concentration.size)
    out = (
        np.empty(size, np.uint32),
        np.empty(size, np.float32),
        np.empty(size, np.float32),
        np.empty(size, np.uint8),
    )
    n = stored_changes(sim.concentration, sim.air_fraction, reference, touched, tuple(last), out)
    xy, state = sim.chain_nodes()
    return _Pending(
        sim.steps,
        sim.air_area_mm2,
        sim.time_s,
        xy,
        state,
        *(column[:n].copy() for column in out),
    )


class RunWriter:
    """Writes a run file; every :meth:`write` replaces the file atomically."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._reference: np.ndarray | None = None
        self._last: StoredFields | None = None  # the fields of the last snapshot taken

    @property
    def reference(self) -> np.ndarray:
        """The bead field that snapshots are stored against."""
        if self._reference is None:
            with _open(self.path) as f:
                self._reference = f["reference_concentration"][()]
        return self._reference

    def snapshot(self, sim) -> _Pending:
        """A snapshot of ``sim`` now, to be written by the next :meth:`write`:
        its fields where they differ from the snapshot before it."""
        if self._last is None:  # resumed: the last snapshot is read from the file
            self._last = open_run(self.path).stored_fields(-1)
            sim.kernel_state.touched[:] = 1  # every cell compared with it
        return _delta(sim, self.reference, self._last)

    def create(self, sim, first_snapshot: bool, schedule: dict[str, float]) -> None:
        """A new run file for ``sim`` with its first snapshots and a checkpoint.

        The bead field of ``sim`` now is the reference snapshots are stored
        against.
        """
        h5py = _h5py()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with _writing(tmp, self.path):
            with h5py.File(tmp, "w", **IN_MEMORY) as f:
                self._create(f, sim, first_snapshot, schedule)
                image = _image(f)
            _write_image(tmp, image)
        _replace(tmp, self.path)

    def _create(self, f, sim, first_snapshot: bool, schedule: dict[str, float]) -> None:
        """Fill the new run file ``f``."""
        config = sim.config
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["package_version"] = __version__
        f.attrs["versions"] = json.dumps(dependency_versions())
        f.attrs["config"] = config.to_toml()
        f.attrs["seed"] = config.seed
        g = f.create_group("series")
        for name in S.SERIES + DERIVED:
            chunked.create(g, name, np.empty(0), chunks=(4096,), maxshape=(None,))
        f.create_group("snapshots")
        self._reference = sim.concentration.copy()
        chunked.create(f, "reference_concentration", self._reference)
        self._last = StoredFields.before_any(self._reference)
        sim.kernel_state.touched[:] = 1  # every cell compared with it
        snaps = [self.snapshot(sim)] if first_snapshot else []
        self._fill(f, sim, snaps, schedule, None)

    def write(
        self,
        sim,
        snapshots: list[_Pending],
        schedule: dict[str, float],
        summary: dict[str, Any] | None = None,
    ) -> None:
        """Append the new series rows and ``snapshots``, replace the checkpoint;
        with ``summary``, mark the run finished.

        While the run goes on, the file is read into memory and its checkpoint
        rewritten in place there (uncompressed, so that a checkpoint costs
        little; the one written before stays as ``checkpoint_previous``, see
        :func:`_rotate`); the image goes to ``run.h5.tmp`` by plain writes,
        then replaces the file. The last write builds the file afresh from the
        old one's objects (HDF5 copies their stored chunks as they are) with
        the last checkpoint compressed and without the previous one, so the
        finished file has no unused space and is small.
        """
        h5py = _h5py()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with _writing(tmp, self.path):
            if summary is None:
                # the file's copy in memory (never written back, so no lock on it)
                with h5py.File(self.path, "r+", locking=False, **IN_MEMORY) as f:
                    self._fill(f, sim, snapshots, schedule, None)
                    image = _image(f)
            else:
                with h5py.File(self.path, "r") as old, h5py.File(tmp, "w", **IN_MEMORY) as f:
                    f.attrs.update(old.attrs)
                    for name in old:
                        if name == CHECKPOINT:
                            _copy_compressed(old[name], f.create_group(name))
                        elif name != PREVIOUS:  # a finished run resumes from none
                            old.copy(old[name], f, name=name)
                    self._fill(f, sim, snapshots, schedule, summary)
                    image = _image(f)
            _write_image(tmp, image)
        _replace(tmp, self.path)

    def _fill(self, f, sim, snapshots, schedule, summary) -> None:
        if summary is None:
            _rotate(f)
        series = sim.series_array()
        g = f["series"]
        done = g[S.SERIES[0]].shape[0]
        columns = sim.series  # the recorded columns and time_s, lambda_mm
        columns["mobile_nodes"] = columns["nodes"] - columns["stagnant_nodes"]
        for name in S.SERIES + DERIVED:
            g[name].resize((series.shape[0],))
            chunked.write_rows(g[name], done, columns[name][done:])
        if snapshots:
            _append_snapshots(f["snapshots"], snapshots)
        if summary is None:
            _write_checkpoint(f, sim.state(), schedule)
        else:  # finished: nothing to resume, the last checkpoint is left as it was
            f.attrs["summary"] = json.dumps(summary)

    def roll_back(self) -> int:
        """Make the run file's previous checkpoint its last, as the file was
        when that checkpoint was written: the series and the snapshot tables
        cut back to the rows it records, the last checkpoint dropped. A run
        resumed from it then runs the lost stretch again, exactly as before.

        The file is built afresh in memory and replaces the old one whole, as
        every write does.

        Returns
        -------
        int
            The checkpoint's step.

        Raises
        ------
        RunFileError
            If the file keeps no previous checkpoint or its rows do not fit
            the tables.
        """
        h5py = _h5py()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with _writing(tmp, self.path):
            with _open(self.path) as old, h5py.File(tmp, "w", **IN_MEMORY) as f:
                if PREVIOUS not in old:
                    raise RunFileError(f"{self.path}: no previous checkpoint to resume from")
                previous = old[PREVIOUS]
                rows = _rows_of(old, previous, self.path)
                f.attrs.update(old.attrs)
                for name in old:
                    if name in ("series", "snapshots"):
                        _copy_cut(old[name], f.create_group(name), rows, name)
                    elif name not in (CHECKPOINT, PREVIOUS):
                        old.copy(old[name], f, name=name)
                old.copy(previous, f, name=CHECKPOINT)  # as it is stored: uncompressed
                step = int(previous.attrs["step"])
                image = _image(f)
            _write_image(tmp, image)
        _replace(tmp, self.path)
        self._last = None  # the last snapshot kept is read when the next is taken
        return step


@contextmanager
def _writing(tmp: Path, path: Path) -> Iterator[None]:
    """Writing ``tmp``, the next ``path``: a failure to write it (a full disk, a
    file size limit; h5py raises RuntimeError or OSError for them) removes it and
    is an OSError whose one line names it and says ``path`` is as it was."""
    try:
        yield
    except (OSError, RuntimeError) as err:
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        found = re.search(r"errno = (\d+)", text)
        code = getattr(err, "errno", None) or (int(found.group(1)) if found else None)
        reason = os.strerror(code) if code else text
        kept = f"{path} is as it was" if path.exists() else f"{path} was not written"
        raise OSError(code or errno.EIO, f"{tmp} could not be written ({reason}); {kept}") from None


# a run file is built in memory (HDF5's core driver, nothing written to disk by HDF5)
# and its image written by plain writes: HDF5 does not survive a failed write of its
# own (its next flush, at the latest as the process exits, crashes it), a plain write's
# failure is an OSError like any other
IN_MEMORY = {"driver": "core", "backing_store": False}


def _image(f) -> bytes:
    f.flush()
    return f.id.get_file_image()


def _write_image(tmp: Path, image: bytes) -> None:
    with open(tmp, "wb") as fh:
        fh.write(image)


def _checksum(value: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(value).tobytes())


def _append_snapshots(snaps, pending: list[_Pending]) -> None:
    """Append snapshots to the group's three tables (made on first use)."""
    if "index" not in snaps:
        for name, dtype in (
            ("index", INDEX_RECORD),
            ("chain", CHAIN_RECORD),
            ("cells", CELL_RECORD),
        ):
            chunk = 256 if name == "index" else 16384
            chunked.create(snaps, name, np.empty(0, dtype), chunks=(chunk,), maxshape=(None,))
    chains = np.empty(sum(len(p.chain_xy) for p in pending), CHAIN_RECORD)
    cells = np.empty(sum(len(p.cells) for p in pending), CELL_RECORD)
    index = np.empty(len(pending), INDEX_RECORD)
    chain0, cells0 = snaps["chain"].shape[0], snaps["cells"].shape[0]
    a = b = 0
    for row, p in zip(index, pending):
        n, m = len(p.chain_xy), len(p.cells)
        chains["x"][a : a + n], chains["y"][a : a + n] = p.chain_xy[:, 0], p.chain_xy[:, 1]
        chains["state"][a : a + n] = p.node_state
        cells["cell"][b : b + m], cells["change"][b : b + m] = p.cells, p.change
        cells["air"][b : b + m], cells["compact"][b : b + m] = p.air, p.compact
        row["step"], row["air_area_mm2"], row["time_s"] = p.step, p.air_area_mm2, p.time_s
        row["chain_start"], row["chain_count"] = chain0 + a, n
        row["cells_start"], row["cells_count"] = cells0 + b, m
        a, b = a + n, b + m
    chunked.append(snaps["chain"], chains)
    chunked.append(snaps["cells"], cells)
    chunked.append(snaps["index"], index)


def _v1_groups(snaps) -> list[str]:
    """The snapshot groups of format 1 (000000, 000001, ...), in order."""
    return sorted(name for name in snaps if name.isdigit())


def snapshot_infos(snaps) -> list[dict[str, float]]:
    """Step, air area and time of every snapshot in the group, in order: those
    of format 1 (a resumed file of 0.4 holds them first), then the table's."""
    infos = [dict(snaps[name].attrs) for name in _v1_groups(snaps)]
    if "index" in snaps:
        index = snaps["index"][()]
        infos += [
            {
                "step": int(r["step"]),
                "air_area_mm2": float(r["air_area_mm2"]),
                "time_s": float(r["time_s"]),
            }
            for r in index
        ]
    return infos


def _chain(snaps, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Snapshot ``k``'s chain: node coordinates (N, 2) mm and states (N,)."""
    groups = _v1_groups(snaps)
    if k < len(groups):
        g = snaps[groups[k]]
        return g["chain_xy"][()], g["node_state"][()]
    row = snaps["index"][k - len(groups)]
    chain = snaps["chain"][row["chain_start"] : row["chain_start"] + row["chain_count"]]
    return np.stack([chain["x"], chain["y"]], axis=1), chain["state"]


def _apply(snaps, k: int, fields: StoredFields) -> None:
    """Snapshot ``k`` applied to the fields of the one before it (in place):
    its changed cells, or in format 1 its window of whole fields."""
    groups = _v1_groups(snaps)
    if k >= len(groups):
        row = snaps["index"][k - len(groups)]
        cells = snaps["cells"][row["cells_start"] : row["cells_start"] + row["cells_count"]]
        fields.change.flat[cells["cell"]] = cells["change"]
        fields.air.flat[cells["cell"]] = cells["air"]
        fields.compact.flat[cells["cell"]] = cells["compact"]
        return
    g = snaps[groups[k]]
    j0, j1, i0, i1 = g["window"][()]
    fields.change[...] = 0.0
    fields.change[j0:j1, i0:i1] = g["concentration_change"][()]
    fields.air[...] = 0.0
    fields.air[j0:j1, i0:i1] = g["air_fraction"][()]
    fields.compact[...] = 0
    if "compact" in g:  # files written before it have f = 1 only to float32
        fields.compact[j0:j1, i0:i1] = g["compact"][()]


def _table_rows(f) -> dict[str, int]:
    """The rows the growing tables have now, by the checkpoint attribute holding them."""
    rows = {}
    for key, path in TABLE_ROWS.items():
        table = f[path][S.SERIES[0]] if path == "series" else f.get(path)
        rows[key] = 0 if table is None else int(table.shape[0])
    return rows


def _rows_of(f, checkpoint, path: Path) -> dict[str, int]:
    """The table rows the checkpoint group records; RunFileError if it records
    none or more than the tables hold."""
    have = _table_rows(f)
    try:
        rows = {key: int(checkpoint.attrs[key]) for key in TABLE_ROWS}
    except KeyError:
        raise RunFileError(
            f"{path}: damaged run file: {checkpoint.name} does not record its table rows"
        ) from None
    for key, n in rows.items():
        if not 0 <= n <= have[key]:
            raise RunFileError(
                f"{path}: damaged run file: {checkpoint.name} records {n} rows of "
                f"{TABLE_ROWS[key]}, which has {have[key]}"
            )
    return rows


def _copy_cut(source, target, rows: dict[str, int], name: str) -> None:
    """The group ``source`` (/series or /snapshots) into the empty group
    ``target`` with its growing tables cut to ``rows`` (those a checkpoint
    records); anything else in it (the snapshot groups of format 1) as it is."""
    cut = {path: rows[key] for key, path in TABLE_ROWS.items()}
    target.attrs.update(source.attrs)
    for child, data in source.items():
        n = cut[name] if name == "series" else cut.get(f"{name}/{child}")
        if n is None:
            source.copy(data, target, name=child)
            continue
        chunked.create(target, child, data[:n], chunks=data.chunks, maxshape=(None,))


def _rotate(f) -> None:
    """Keep the last checkpoint as the previous one: rename it
    ``checkpoint_previous`` and the previous one (if any) ``checkpoint``, for
    :func:`_write_checkpoint` to rewrite in place. A checkpoint that records
    no table rows (format 1, or written by 0.4.1) cannot be gone back to: it
    is rewritten in place instead."""
    last = f.get(CHECKPOINT)
    if last is None or "series_rows" not in last.attrs:
        return
    if PREVIOUS in f:
        f.move(PREVIOUS, SPARE)
    f.move(CHECKPOINT, PREVIOUS)
    if SPARE in f:
        f.move(SPARE, CHECKPOINT)


def _write_checkpoint(f, state: dict[str, Any], schedule: dict[str, float]) -> None:
    if CHECKPOINT not in f:
        f.create_group(CHECKPOINT)
    g = f[CHECKPOINT]
    for name in set(g) - set(state):  # a file of an older format, upgraded on its next write
        del g[name]
    g.attrs.pop("code", None)
    f.attrs["format_version"] = FORMAT_VERSION
    for name, value in state.items():
        if isinstance(value, np.ndarray):
            if name == "series":
                continue  # the series group holds it
            if name in g and g[name].shape == value.shape and g[name].dtype == value.dtype:
                g[name][...] = value  # same space reused: the file does not grow
            else:
                if name in g:
                    del g[name]
                g.create_dataset(name, data=value)
        else:
            g.attrs[name] = value
    g.attrs["step"] = int(state["counters"][S.C_STEP])
    # CRC-32 of each array, so that a damaged checkpoint is refused, not resumed
    g.attrs["checksums"] = json.dumps(
        {
            name: _checksum(value)
            for name, value in state.items()
            if isinstance(value, np.ndarray) and name != "series"
        }
    )
    for key, value in schedule.items():
        g.attrs[key] = value
    for key, value in _table_rows(f).items():
        g.attrs[key] = value


def _copy_compressed(source, target) -> None:
    """The checkpoint group ``source`` into the empty group ``target``, its
    arrays compressed (losslessly)."""
    target.attrs.update(source.attrs)
    for name, data in source.items():
        chunked.create(target, name, data[()])


def _replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


@dataclass
class RunData:
    """An opened run file: config, series, snapshots, and the way to resume."""

    path: Path
    config: Config
    attrs: dict[str, Any]
    series: dict[str, np.ndarray]
    snapshot_info: list[dict[str, float]] = field(default_factory=list)
    _reference: np.ndarray | None = field(default=None, repr=False)
    # the fields of the last snapshot read and its index, to read on from there
    _fields_cache: tuple[int, StoredFields | None] = field(default=(-1, None), repr=False)

    @property
    def summary(self) -> dict[str, Any] | None:
        text = self.attrs.get("summary")
        return json.loads(text) if text else None

    @property
    def finished(self) -> bool:
        return self.summary is not None

    def snapshot(self, k: int) -> Snapshot:
        """Snapshot ``k`` (negative counts from the end)."""
        k = self._index(k)
        fields = self.stored_fields(k)
        info = self.snapshot_info[k]
        with _open(self.path) as f:
            chain_xy, node_state = _chain(f["snapshots"], k)
        return Snapshot(
            int(info["step"]),
            float(info["air_area_mm2"]),
            float(info["time_s"]),
            chain_xy,
            node_state,
            fields.concentration(self.reference),
            fields.air.copy(),
        )

    @property
    def reference(self) -> np.ndarray:
        """The bead field at the start, which snapshots are stored against."""
        if self._reference is None:
            with _open(self.path) as f:
                self._reference = f["reference_concentration"][()]
        return self._reference

    def _index(self, k: int) -> int:
        n = len(self.snapshot_info)
        if not -n <= k < n:
            raise IndexError(f"snapshot {k}: the run file has {n} snapshots")
        return k % n

    def stored_fields(self, k: int) -> StoredFields:
        """Snapshot ``k``'s fields as stored (a copy). A snapshot holds its
        fields where they differ from the snapshot before it; files of format
        1 hold them whole in a window around the pattern (``window``)."""
        if not self.snapshot_info:
            return StoredFields.before_any(self.reference)
        k = self._index(k)
        start, fields = self._fields_cache
        if fields is None or start > k:
            start, fields = -1, StoredFields.before_any(self.reference)
        with _open(self.path) as f:
            snaps = f["snapshots"]
            for j in range(start + 1, k + 1):
                _apply(snaps, j, fields)
        self._fields_cache = (k, fields)
        return fields.copy()

    def snapshots(self):
        """All snapshots, in order (read one at a time)."""
        for k in range(len(self.snapshot_info)):
            yield self.snapshot(k)

    @property
    def has_previous_checkpoint(self) -> bool:
        """Does the file keep the checkpoint before the last (``checkpoint_previous``)?"""
        with _open(self.path) as f:
            return PREVIOUS in f

    def checkpoint(
        self, verify: bool = False, previous: bool = False
    ) -> tuple[dict[str, Any], dict[str, float]]:
        """(state for Simulation.from_state, snapshot schedule), migrated to
        the present format from the file's.

        Parameters
        ----------
        verify : bool
            The arrays must match the checksums stored with them (files
            written before they were stored have none), else
            :class:`DamagedCheckpoint`.
        previous : bool
            The checkpoint before the last (``checkpoint_previous``) instead
            of the last; RunFileError if the file keeps none.

        Returns
        -------
        state : dict
            For :meth:`.Simulation.from_state`. Its series is the run's up to
            the checkpoint (its ``series_rows``; a checkpoint written by 0.4.1
            or before records none: the whole series, which is the last
            checkpoint's in an unfinished file).
        schedule : dict
            The snapshot schedule: ``next_snapshot_air_mm2`` (mm^2) and
            ``next_snapshot_step``.
        """
        name = PREVIOUS if previous else CHECKPOINT
        which = "previous" if previous else "last"
        with _open(self.path) as f:
            if name not in f:
                raise RunFileError(
                    f"{self.path}: no {'previous ' if previous else ''}checkpoint to resume from"
                )
            g = f[name]
            state: dict[str, Any] = {key: g[key][()] for key in g}
            attrs = dict(g.attrs)
            rows = _rows_of(f, g, self.path)["series_rows"] if "series_rows" in attrs else None
            series = np.stack([f["series"][key][:rows] for key in S.SERIES], axis=1)
        if verify and "checksums" in attrs:
            for key, crc in json.loads(attrs.pop("checksums")).items():
                if key not in state or _checksum(state[key]) != crc:
                    raise DamagedCheckpoint(
                        f"{self.path}: damaged run file: the {which} checkpoint's "
                        f"{key} does not match its checksum",
                        key,
                    )
        for key in ("mass_initial", "air_initial_mm2", "wall_s"):
            state[key] = attrs[key]
        state["series"] = series
        version = int(self.attrs.get("format_version", 1))
        state = migrate_checkpoint(state, version, self.config, int(attrs.get("code", 0)))
        schedule = {k: float(attrs[k]) for k in attrs if k.startswith("next_snapshot")}
        return state, schedule

    def resume(self):
        """A Simulation continuing from the last checkpoint, and the snapshot
        schedule; :class:`DamagedCheckpoint` if that is damaged (to resume
        from the previous one, :meth:`RunWriter.roll_back` the file first)."""
        from .simulation import Simulation

        state, schedule = self.checkpoint(verify=True)
        return Simulation.from_state(self.config, state), schedule


def migrate_checkpoint(
    state: dict[str, Any], version: int, config: Config, code: int = 0
) -> dict[str, Any]:
    """A checkpoint of format ``version`` as the present format holds it.

    Format 1 named its arrays as the stepper's tuple did (:data:`V1_NAMES`)
    and kept the stop code apart (``code``); arrays shorter than today's get
    the run's config value for a parameter added since and zero for a counter
    or total (an entry added since starts unset). Returns a new dict.
    """
    out = dict(state)
    if version < 2:
        out = {V1_NAMES.get(name, name): value for name, value in out.items()}
        counters = out["counters"]
        if code != S.RUNNING and counters[S.C_STOP] == S.RUNNING:
            counters[S.C_STOP] = code
    switches = int_switches(config)
    switches[S.I_STOP_AT_AIR] = 0  # before it existed only the front's reaching a wall ended a run
    current = {
        "params": float_params(config),
        "switches": switches,
        "counters": np.zeros(S.N_CNT, np.int64),
        "totals": np.zeros(S.N_ACC),
    }
    for name, full in current.items():
        have = out[name]
        if len(have) < len(full):
            full[: len(have)] = have
            out[name] = full
    return out


def _open(path: Path):
    h5py = _h5py()
    try:
        return h5py.File(path, "r")
    except FileNotFoundError:
        raise RunFileError(f"{path}: no such run file") from None
    except OSError as err:
        raise RunFileError(
            f"{path}: cannot be read as a run file (truncated or corrupted?): {err}"
        ) from None


def open_run(path: str | os.PathLike) -> RunData:
    """Open a run file, or the run file of a run directory."""
    path = Path(path)
    if path.is_dir():
        path = path / RUN_FILE
    try:
        with _open(path) as f:
            attrs = dict(f.attrs)
            if attrs.get("format") != FORMAT:
                raise RunFileError(f"{path}: not a frictional-fingers run file")
            if int(attrs.get("format_version", -1)) > FORMAT_VERSION:
                raise RunFileError(
                    f"{path}: format version {attrs['format_version']} is newer "
                    f"than this package reads ({FORMAT_VERSION})"
                )
            data = {name: f["series"][name][()] for name in S.SERIES + DERIVED}
            info = snapshot_infos(f["snapshots"])
    except RunFileError:
        raise
    except (OSError, KeyError) as err:
        raise RunFileError(f"{path}: damaged run file: {err}") from None
    try:
        config = Config.from_written(attrs["config"])
    except ConfigError as err:
        raise RunFileError(f"{path}: stored config is invalid: {err}") from None
    return RunData(path, config, attrs, data, info)
