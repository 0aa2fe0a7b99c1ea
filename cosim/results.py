"""Result files: CSV in the FMI cross-check layout (``"time"`` first, quoted exact names, 17 significant
digits), readable by ``fmpy.util.read_csv``; and a JSON summary of stick-slip metrics per window.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "read_csv", "write_summary"]


def write_csv(path, data: dict, columns=None, header_comment=None):
    """Write ``data`` (name -> 1-D array, ``"time"`` among them) as CSV; ``columns`` picks and orders them."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = ["time"] + [c for c in (columns or data) if c != "time" and not c.startswith("_")]
    arr = np.column_stack([np.asarray(data[c], dtype=float) for c in cols])
    with open(path, "w", newline="\n") as f:
        f.write(",".join(f'"{c}"' for c in cols) + "\n")
        np.savetxt(f, arr, fmt="%.17g", delimiter=",")
    return path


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
