"""Stick-slip metrics of a bit-speed trace (numpy only).

- severity: (max - min) / (2 mean) of the bit speed over a window [1]; 0 for steady rotation, ~1 or more
  for stick-slip that reaches zero speed.
- stick fraction: share of the window's time with |w_bit| < w_stick [1].
- onset: first time the bit speed exceeds ``frac`` * set-point speed after rest [s] (the first breakaway).
- period: mean time between successive breakaways (upward crossings of ``frac`` * set-point) [s].
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["severity", "stick_fraction", "onset_time", "period", "breakaways", "window_metrics"]

W_STICK = 1e-3      # rad/s: 10 x w_th, above the creep speed on Eq. 8's linear branch


def _win(t, y, t0, t1):
    t = np.asarray(t)
    m = (t >= t0) & (t <= t1)
    return t[m], np.asarray(y)[m]


def severity(t, w_bit, t0=-math.inf, t1=math.inf):
    """(max - min) / (2 mean) of w_bit [rad/s] over [t0, t1] [s]."""
    _, y = _win(t, w_bit, t0, t1)
    if y.size == 0:
        raise ValueError(f"no samples in window [{t0}, {t1}] s")
    m = y.mean()
    return float((y.max() - y.min()) / (2 * m)) if m != 0 else math.inf


def stick_fraction(t, w_bit, t0=-math.inf, t1=math.inf, w_stick=W_STICK):
    """Fraction of samples in [t0, t1] with |w_bit| < w_stick [rad/s]."""
    _, y = _win(t, w_bit, t0, t1)
    return float(np.mean(np.abs(y) < w_stick))


def breakaways(t, w_bit, w_ref, frac=0.1):
    """Times [s] of upward crossings of frac * w_ref by w_bit, linearly interpolated."""
    t = np.asarray(t)
    y = np.asarray(w_bit) - frac * w_ref
    k = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    return t[k] + (t[k + 1] - t[k]) * (-y[k]) / (y[k + 1] - y[k])


def onset_time(t, w_bit, w_ref, frac=0.1):
    """Time [s] of the first breakaway, or nan when the bit never breaks away."""
    b = breakaways(t, w_bit, w_ref, frac)
    return float(b[0]) if b.size else math.nan


def period(t, w_bit, w_ref, t0=-math.inf, t1=math.inf, frac=0.1):
    """Mean stick-slip period [s] from breakaways inside [t0, t1]; nan with fewer than two."""
    b = breakaways(t, w_bit, w_ref, frac)
    b = b[(b >= t0) & (b <= t1)]
    return float(np.mean(np.diff(b))) if b.size >= 2 else math.nan


def window_metrics(t, w_bit, w_ref, t0, t1):
    """All metrics over [t0, t1] as a dict."""
    _, y = _win(t, w_bit, t0, t1)
    return {
        "t0": t0, "t1": t1,
        "severity": severity(t, w_bit, t0, t1),
        "stick_fraction": stick_fraction(t, w_bit, t0, t1),
        "period": period(t, w_bit, w_ref, t0, t1),
        "w_bit_min": float(y.min()), "w_bit_max": float(y.max()), "w_bit_mean": float(y.mean()),
        "stick_slip": bool(stick_fraction(t, w_bit, t0, t1) > 0.01 or severity(t, w_bit, t0, t1) > 0.5),
    }
