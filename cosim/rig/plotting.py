"""The paper's figure pairs from a results file: speeds (top drive and bit) and torques (top drive and J1 motor),
with the windows where the J1 torque was on shaded. Reads result files only; needs no rerun.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["plot_pair", "on_windows"]

# same colours as the paper: top drive green, J1 blue
C_TD, C_BIT = "tab:green", "tab:blue"


# where each plotted quantity lives: physics-level results, the rig layouts, the component layout
ROLES = {
    "time": ("time",),
    "w_td": ("w_td", "rig.w_td", "string.w_td"),
    "w_bit": ("w_bit", "rig.w_bit", "string.w_bit"),
    "tau_td": ("tau_td", "rig.tau_td", "td_motor.tau"),
    "tau_bm": ("tau_bm", "rig.tau_bm", "bit_motor.tau", "bit.tau"),
    "tau_cmd": ("tau_cmd", "bit.tau"),
}


def _col(data, name):
    for k in ROLES.get(name, (name,)):
        if k in data:
            return np.asarray(data[k])
    matches = [k for k in data if k.endswith("." + name)]
    if matches:
        return np.asarray(data[matches[0]])
    raise KeyError(f"result has no column for {name!r} (looked for {ROLES.get(name, (name,))}); "
                   f"columns: {sorted(data)}")


def on_windows(t, cmd):
    """[(t0, t1)] where the J1 command is non-zero."""
    on = np.asarray(cmd) != 0
    if not on.any():
        return []
    edges = np.flatnonzero(np.diff(on.astype(int)))
    starts = [t[0]] if on[0] else []
    ends = []
    for e in edges:
        (starts if not on[e] else ends).append(t[e + 1])
    if on[-1]:
        ends.append(t[-1])
    return list(zip(starts, ends))


MAX_LINE_POINTS = 10000  # longer traces are drawn as the band they sweep (1000 bins): a zigzag line of tens of
BINS = 1000              # thousands of points costs matplotlib's renderer tens of MB, a band a fixed amount


def _band(t, lo, hi, bins=BINS):
    """Per bin of the trace: its first time, minimum and maximum."""
    starts = np.linspace(0, len(t), bins + 1).astype(int)[:-1]
    return t[starts], np.minimum.reduceat(lo, starts), np.maximum.reduceat(hi, starts)


def plot_pair(data, out_prefix, title="", windows=None, envelope=None):
    """Write ``<out_prefix>_speed.png`` and ``<out_prefix>_torque.png`` (a figure whose signals were not
    recorded is left out); return the paths written. ``envelope``: (lo, hi) dicts like ``data`` holding each
    sample's minimum and maximum over the rows it stands for (cosim.core.results.DecimatedBuffer)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = _col(data, "time")
    if windows is None:
        try:
            windows = on_windows(t, _col(data, "tau_cmd"))
        except KeyError:
            windows = []
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, sigs, ylabel in (("speed", (("w_td", "top drive w_td", C_TD), ("w_bit", "bit J1 w_bit", C_BIT)),
                                "angular speed [rad/s]"),
                               ("torque", (("tau_td", "top-drive motor tau_td", C_TD),
                                           ("tau_bm", "J1 motor tau_bm", C_BIT)), "torque [N m]")):
        present = []
        for name, label, c in sigs:
            try:
                y = _col(data, name)
                lo, hi = (_col(envelope[0], name), _col(envelope[1], name)) if envelope else (y, y)
                present.append((y, lo, hi, label, c))
            except KeyError:                 # not recorded (a run with its own --record list)
                pass
        if not present:
            continue
        fig, ax = plt.subplots(figsize=(9, 3.6), dpi=110)
        for a, b in windows:
            ax.axvspan(a, b, color="0.85", lw=0, label="J1 torque on" if (a, b) == windows[0] else None)
        for y, lo, hi, label, c in present:
            if len(t) > MAX_LINE_POINTS or envelope is not None:
                ax.fill_between(*_band(t, lo, hi), color=c, edgecolor=c, lw=0.6, alpha=0.75,
                                label=label + " (range per bin)")
            else:
                ax.plot(t, y, color=c, lw=0.9, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_xlim(t[0], t[-1])
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncol=3)
        ax.set_title(title, fontsize=9)
        fig.tight_layout()
        p = Path(f"{out_prefix}_{kind}.png")
        part = p.with_name(f".{p.name}.part")           # complete or absent, never half-written
        fig.savefig(part, format="png")
        plt.close(fig)
        os.replace(part, p)
        paths.append(p)
    return paths
