"""What a run's recorded points go to: writers with ``open(names)``, ``row(values)``, ``close()``.

- :class:`CsvWriter`: CSV in the FMI cross-check layout (``"time"`` first, quoted exact names, every float
  written exactly by ``repr``), readable by ``fmpy.util.read_csv``; the one CSV writer of the project
  (:func:`write_csv` writes whole arrays through it).
- :class:`MatWriter`: MAT v4 in the Modelica result layout, streamed.
- :class:`MemoryWriter`: every row in memory; ``array()`` gives a numpy structured array like
  ``fmpy.simulate_fmu``.
- :class:`DecimatedBuffer`: at most ``max_points`` rows, evenly thinned as the run grows (memory stays flat in
  the length of a run): what plots are drawn from.
"""
from __future__ import annotations

import json
import math
import operator
import os
import struct
import time as _time
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "read_csv", "write_summary", "CsvWriter", "MatWriter", "MemoryWriter", "DecimatedBuffer",
           "columns_of", "repair_mat", "repair_csv"]


def write_csv(path, data: dict, columns=None):
    """Write ``data`` (name -> 1-D array, ``"time"`` among them) as CSV; ``columns`` picks and orders them."""
    cols = ["time"] + [c for c in (columns or data) if c != "time" and not c.startswith("_")]
    w = CsvWriter(path)
    w.open(cols)
    for row in zip(*[np.asarray(data[c], dtype=float).tolist() for c in cols]):
        w.row(row)
    w.close()
    return Path(path)


def read_csv(path) -> dict:
    """Read a CSV written by :func:`write_csv` (or any cross-check CSV) into name -> array."""
    path = Path(path)
    with open(path) as f:
        header = f.readline().strip()
    names = [h.strip().strip('"') for h in header.split(",")]
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if arr.shape[1] != len(names):
        raise ValueError(f"{path}: header has {len(names)} columns, rows have {arr.shape[1]}")
    return {n: arr[:, i] for i, n in enumerate(names)}


def _clean(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return _clean(o.item())
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_summary(path, summary: dict):
    """Write a JSON summary (non-finite numbers become null), atomically: under a temporary name, then renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(json.dumps(_clean(summary), indent=2) + "\n")
    os.replace(tmp, path)
    return path


def repair_csv(path):
    """Cut a CSV of :class:`CsvWriter` back to its last complete row (a run killed while writing). Returns the
    number of data rows."""
    path = Path(path)
    with open(path, "r+b") as f:
        data = f.read()
        end = data.rfind(b"\n") + 1
        f.truncate(end)
    return max(data[:end].count(b"\n") - 1, 0)


# numpy types of the FMI types, as fmpy.simulate_fmu gives them
NUMPY_TYPES = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_,
               "String": object}


class MemoryWriter:
    """Keeps every recorded row in memory; ``col(name)`` -> array, ``array()`` -> structured array (empty, with
    no fields, for a run that failed before its first point)."""

    def __init__(self):
        self.names, self.rows, self.types = [], [], []

    def open(self, names, types=None):
        self.names, self.rows = list(names), []
        self.types = list(types or ["Real"] * len(self.names))

    def row(self, values):
        self.rows.append(tuple(values))

    def close(self):
        pass

    def col(self, name):
        j = self.names.index(name)
        return np.array([r[j] for r in self.rows], dtype=NUMPY_TYPES[self.types[j]])

    def array(self):
        """The rows as a numpy structured array, a field per name of its type (as ``fmpy.simulate_fmu``)."""
        return np.array(self.rows, dtype=[(n, NUMPY_TYPES[t]) for n, t in zip(self.names, self.types)])

    def data(self):
        """{name: array}, the form the plots and comparisons take (numeric columns)."""
        if all(t == "Real" for t in self.types):
            return columns_of(self.names, self.rows)
        return {n: self.col(n) for n, t in zip(self.names, self.types) if t != "String"}


def columns_of(names, rows):
    arr = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {n: arr[:, j] for j, n in enumerate(names)}


class DecimatedBuffer:
    """At most ``max_points`` buckets of rows, however long the run (memory stays flat): while it has room each
    row is a bucket; when full, neighbouring buckets merge pairwise and each new bucket takes twice as many rows.
    A bucket keeps its first row, and the minimum and maximum of every column over its rows, so a plot of a
    long run can draw the band each signal swept (``envelope()``) and loses no peak."""

    def __init__(self, max_points=2000):
        self.max_points = max(4, int(max_points) // 2 * 2)

    def open(self, names, types=None):
        """String columns are not kept (they hold NaN)."""
        self.names, k = list(names), len(names)
        self.first, self.lo, self.hi = (np.empty((self.max_points, k)) for _ in range(3))
        self.n, self.stride, self.pending = 0, 1, []
        self.text = [j for j, t in enumerate(types or ()) if t == "String"]
        if self.text:
            plain, text = self.row, set(self.text)
            self.row = lambda values: plain([math.nan if j in text else v for j, v in enumerate(values)])

    def row(self, values):
        if self.stride == 1:
            self.first[self.n] = self.lo[self.n] = self.hi[self.n] = values
            self.n += 1
            if self.n == self.max_points:
                self._merge()
            return
        self.pending.append(values)
        if len(self.pending) == self.stride:
            self._flush()

    def _flush(self):
        a = np.array(self.pending, dtype=float)
        self.first[self.n], self.lo[self.n], self.hi[self.n] = a[0], a.min(axis=0), a.max(axis=0)
        self.n += 1
        self.pending = []
        if self.n == self.max_points:
            self._merge()

    def _merge(self):
        h = self.n // 2
        self.first[:h] = self.first[:self.n:2]
        self.lo[:h] = np.minimum(self.lo[:self.n:2], self.lo[1:self.n:2])
        self.hi[:h] = np.maximum(self.hi[:self.n:2], self.hi[1:self.n:2])
        self.n, self.stride = h, self.stride * 2

    def close(self):
        if self.pending:
            self._flush()

    def data(self):
        """{name: array} of each bucket's first row (every row while the run fits)."""
        return {nm: self.first[:self.n, j].copy() for j, nm in enumerate(self.names)}

    def envelope(self):
        """(lo, hi): {name: array} of each bucket's minimum and maximum; None while every row is its own bucket."""
        if self.stride == 1:
            return None
        return ({nm: self.lo[:self.n, j].copy() for j, nm in enumerate(self.names)},
                {nm: self.hi[:self.n, j].copy() for j, nm in enumerate(self.names)})


_FORMATS = {"Boolean": lambda v: "1" if v else "0", "String": lambda v: '"' + v.replace('"', '""') + '"'}


class _Chunked:
    """Rows gather in memory and reach the file in whole-row chunks, one ``write`` call each (unbuffered), at
    least every ``FLUSH_S`` of wall time and every ``CHUNK`` rows: a killed run's file ends at a row boundary,
    at most about a second behind."""
    FLUSH_S = 0.5
    CHUNK = 4096

    def _start(self, f):
        self.f, self.parts, self.t_flush = f, [], _time.perf_counter()

    def _due(self):
        return len(self.parts) >= self.CHUNK or _time.perf_counter() - self.t_flush > self.FLUSH_S

    def _write(self, data):
        view = memoryview(data)
        while view:
            view = view[self.f.write(view):]


class CsvWriter(_Chunked):
    """Streams rows to a CSV in the cross-check layout (quoted names, ``time`` first, 17 digits)."""

    def __init__(self, path):
        self.path = Path(path)

    def open(self, names, types=None):
        """Reals and Integers as numbers (``repr``: the shortest exact form), Booleans as 0 or 1, Strings quoted
        (a quote inside doubled)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._start(open(self.path, "wb", buffering=0))
        self._write((",".join(f'"{n}"' for n in names) + "\n").encode())
        self.n = 0
        if any(t in ("Boolean", "String") for t in types or ()):
            fmt, parts = [_FORMATS.get(t, repr) for t in types], self.parts

            def row(values):
                parts.append(",".join([f(v) for f, v in zip(fmt, values)]))
                self.n += 1
                if self._due():
                    self.flush()
            self.row = row

    def row(self, values):
        self.parts.append(",".join(map(repr, values)))
        self.n += 1
        if self._due():
            self.flush()

    def flush(self):
        if self.parts:
            self._write(("\n".join(self.parts) + "\n").encode())
            self.parts.clear()
        self.t_flush = _time.perf_counter()

    def close(self):
        self.flush()
        self.f.close()


class MatWriter(_Chunked):
    """Streams a MAT v4 file in the Modelica result layout (``Aclass`` = Atrajectory / 1.1 / binTrans, ``name``,
    ``description``, ``dataInfo``, ``data_1``, ``data_2``) that Dymola, OpenModelica and scipy.io.loadmat read.

    With binTrans, ``data_2`` is stored as (variables x time points), column-major: each time point is one
    contiguous record, so rows are appended as they come. After each chunk of rows the headers of ``data_1``
    (first and last time) and ``data_2`` (its column count) are rewritten in place: the file on disk is a
    complete MAT file after every chunk (a kill between the two writes leaves rows past the header's count,
    which :func:`repair_mat` trims).
    """

    def __init__(self, path, descriptions=None):
        self.path = Path(path)
        self.descriptions = descriptions or {}

    @staticmethod
    def _header(mopt, mrows, ncols, name):
        nb = name.encode() + b"\0"
        return struct.pack("<5i", mopt, mrows, ncols, 0, len(nb)) + nb

    def _text(self, name, strings):
        width = max(1, max(len(s) for s in strings))
        a = np.zeros((width, len(strings)), dtype=np.uint8)   # transposed: one string per column
        for j, s in enumerate(strings):
            b = s.encode("ascii", "replace")
            a[:len(b), j] = np.frombuffer(b, dtype=np.uint8)
            a[len(b):, j] = ord(" ")
        return self._header(51, a.shape[0], a.shape[1], name) + a.T.tobytes()  # each column one string

    def open(self, names, types=None):
        """A MAT file holds numbers: String columns are left out (``skipped`` names them); Integers and
        Booleans are stored as doubles."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        types = list(types or ["Real"] * len(names))
        keep = [j for j, t in enumerate(types) if t != "String"]
        self.skipped = [names[j] for j, t in enumerate(types) if t == "String"]
        if self.skipped:
            pick, plain = operator.itemgetter(*keep), self.row
            self.row = (lambda values: plain((values[0],))) if len(keep) == 1 else \
                (lambda values: plain(pick(values)))
        self.names = [names[j] for j in keep]
        info = np.zeros((4, len(self.names)), dtype=np.int32)
        info[:, 0] = (0, 1, 0, -1)
        for j in range(1, len(self.names)):
            info[:, j] = (2, j + 1, 0, -1)
        head = (self._text("Aclass", ["Atrajectory", "1.1", "", "binTrans"]) + self._text("name", self.names) +
                self._text("description", [self.descriptions.get(n, "Time in [s]" if n == "time" else "")
                                           for n in self.names]) +
                self._header(20, 4, len(self.names), "dataInfo") + info.T.astype("<i4").tobytes())
        self._d1_pos = len(head)
        self._d2_pos = self._d1_pos + len(self._header(0, 1, 2, "data_1")) + 16
        self._start(open(self.path, "wb", buffering=0))
        self.n = 0
        self.t0 = self.t1 = 0.0
        self._write(head + self._heads())
        self._pack = struct.Struct(f"<{len(self.names)}d").pack

    def _heads(self):
        return (self._header(0, 1, 2, "data_1") + struct.pack("<2d", self.t0, self.t1) +
                self._header(0, len(self.names), self.n, "data_2"))

    def row(self, values):
        if self.n == 0:
            self.t0 = float(values[0])
        self.t1 = float(values[0])
        self.parts.append(self._pack(*values))
        self.n += 1
        if self._due():
            self.flush()

    def flush(self):
        if self.parts:
            self._write(b"".join(self.parts))
            self.parts.clear()
            os.pwrite(self.f.fileno(), self._heads(), self._d1_pos)
        self.t_flush = _time.perf_counter()

    def close(self):
        self.flush()
        self.f.close()


def repair_mat(path):
    """Make a MAT file of :class:`MatWriter` whole again after its writer was killed: the column count of
    ``data_2`` set to the complete rows on disk, a torn last row cut, the times of ``data_1`` from the first and
    last row. Returns the number of rows."""
    path = Path(path)
    with open(path, "r+b") as f:
        data = f.read()
        pos = 0
        while pos < len(data):
            mopt, mrows, ncols, _, nlen = struct.unpack_from("<5i", data, pos)
            name = data[pos + 20:pos + 20 + nlen - 1].decode()
            body = pos + 20 + nlen
            size = {0: 8, 20: 4, 51: 1}[mopt]
            if name == "data_1":
                d1 = pos
            if name == "data_2":
                n = (len(data) - body) // (8 * mrows)
                f.truncate(body + n * 8 * mrows)
                rows = np.frombuffer(data, "<f8", count=n * mrows, offset=body).reshape(n, mrows)
                t0, t1 = (rows[0, 0], rows[-1, 0]) if n else (0.0, 0.0)
                os.pwrite(f.fileno(), MatWriter._header(0, 1, 2, "data_1") + struct.pack("<2d", t0, t1), d1)
                os.pwrite(f.fileno(), MatWriter._header(0, mrows, n, "data_2"), pos)
                return n
            pos = body + mrows * ncols * size
    raise ValueError(f"{path}: no data_2 matrix: not a result file of drillsim")
