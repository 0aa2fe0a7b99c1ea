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
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "read_csv", "write_summary", "CsvWriter", "MatWriter", "MemoryWriter", "DecimatedBuffer",
           "columns_of"]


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
    """Write a JSON summary (non-finite numbers become null)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(summary), indent=2) + "\n")
    return path


# numpy types of the FMI types, as fmpy.simulate_fmu gives them
NUMPY_TYPES = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_,
               "String": object}


class MemoryWriter:
    """Keeps every recorded row in memory; ``col(name)`` -> array, ``array()`` -> structured array."""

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


class CsvWriter:
    """Streams rows to a CSV in the cross-check layout (quoted names, ``time`` first, 17 digits)."""

    def __init__(self, path):
        self.path = Path(path)

    def open(self, names, types=None):
        """Reals and Integers as numbers (``repr``: the shortest exact form), Booleans as 0 or 1, Strings quoted
        (a quote inside doubled), as FMPy writes them."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.f = open(self.path, "w", newline="\n", buffering=1 << 20)
        self.f.write(",".join(f'"{n}"' for n in names) + "\n")
        self.n = 0
        if any(t in ("Boolean", "String") for t in types or ()):
            fmt = [_FORMATS.get(t, repr) for t in types]
            write = self.f.write

            def row(values):
                write(",".join([f(v) for f, v in zip(fmt, values)]) + "\n")
                self.n += 1
            self.row = row

    def row(self, values):
        self.f.write(",".join(map(repr, values)) + "\n")
        self.n += 1

    def close(self):
        self.f.close()


class MatWriter:
    """Streams a MAT v4 file in the Modelica result layout (``Aclass`` = Atrajectory / 1.1 / binTrans, ``name``,
    ``description``, ``dataInfo``, ``data_1``, ``data_2``) that Dymola, OpenModelica and scipy.io.loadmat read.

    With binTrans, ``data_2`` is stored as (variables x time points), column-major: each time point is one
    contiguous record, so rows are appended as they come and the column count is patched at the end.
    """

    def __init__(self, path, descriptions=None):
        self.path = Path(path)
        self.descriptions = descriptions or {}

    @staticmethod
    def _header(f, mopt, mrows, ncols, name):
        import struct
        nb = name.encode() + b"\0"
        f.write(struct.pack("<5i", mopt, mrows, ncols, 0, len(nb)))
        f.write(nb)

    def _text(self, f, name, strings):
        import numpy as np
        width = max(1, max(len(s) for s in strings))
        a = np.zeros((width, len(strings)), dtype=np.uint8)   # transposed: one string per column
        for j, s in enumerate(strings):
            b = s.encode("ascii", "replace")
            a[:len(b), j] = np.frombuffer(b, dtype=np.uint8)
            a[len(b):, j] = ord(" ")
        self._header(f, 51, a.shape[0], a.shape[1], name)
        f.write(a.T.tobytes())     # column-major of (width x n): each column is one string

    def open(self, names, types=None):
        """A MAT file holds numbers: String columns are left out (``skipped`` names them); Integers and
        Booleans are stored as doubles."""
        import numpy as np
        self.path.parent.mkdir(parents=True, exist_ok=True)
        types = list(types or ["Real"] * len(names))
        keep = [j for j, t in enumerate(types) if t != "String"]
        self.skipped = [names[j] for j, t in enumerate(types) if t == "String"]
        if self.skipped:
            pick, plain = operator.itemgetter(*keep), self.row
            self.row = (lambda values: plain((values[0],))) if len(keep) == 1 else \
                (lambda values: plain(pick(values)))
        names = [names[j] for j in keep]
        self.names = list(names)
        f = self.f = open(self.path, "wb")
        self._text(f, "Aclass", ["Atrajectory", "1.1", "", "binTrans"])
        self._text(f, "name", self.names)
        self._text(f, "description", [self.descriptions.get(n, "Time in [s]" if n == "time" else "")
                                      for n in self.names])
        info = np.zeros((4, len(self.names)), dtype=np.int32)
        info[:, 0] = (0, 1, 0, -1)
        for j in range(1, len(self.names)):
            info[:, j] = (2, j + 1, 0, -1)
        self._header(f, 20, 4, len(self.names), "dataInfo")
        f.write(info.T.astype("<i4").tobytes())
        self._d1_pos = f.tell()
        self._header(f, 0, 1, 2, "data_1")
        f.write(np.zeros(2, dtype="<f8").tobytes())
        self._d2_pos = f.tell()
        self._header(f, 0, len(self.names), 0, "data_2")
        self.n = 0
        self.t0 = self.t1 = 0.0
        import struct
        self._pack = struct.Struct(f"<{len(self.names)}d").pack

    def row(self, values):
        if self.n == 0:
            self.t0 = float(values[0])
        self.t1 = float(values[0])
        self.f.write(self._pack(*values))
        self.n += 1

    def close(self):
        import struct
        f = self.f
        f.seek(self._d1_pos)
        self._header(f, 0, 1, 2, "data_1")
        f.write(struct.pack("<2d", self.t0, self.t1))
        f.seek(self._d2_pos)
        self._header(f, 0, len(self.names), self.n, "data_2")
        f.close()
