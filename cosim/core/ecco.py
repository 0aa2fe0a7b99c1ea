"""Energy-conservation-based step control (ECCO): Sadjina, Kyllingstad, Skjong & Pedersen, "Energy conservation
and power bonds in co-simulations: non-iterative adaptive step size control and error estimation", Engineering
with Computers 33 (2017) 607-620; libcosim's ``ecco_algorithm``.

After each step the energy residual dE_i of every power bond i (cosim.core.bonds) is scaled by a tolerance and
the step's energy level E_i = max(|P_A|, |P_B|) h, and the bonds' errors are combined in a root mean square:

    eps_k = sqrt( 1/N sum_i ( |dE_i| / (atol + rtol |E_i|) )^2 )

A PI controller (Gustafsson's) sets the next step from the last two errors, with a safety factor and limits on
how fast it may change, then within the bounds:

    h_k+1 = clamp( h_k clamp( s eps_k^-(kI + kP) eps_k-1^kP, r_min, r_max ), h_min, h_max )

Defaults are libcosim's (s 0.8, r_min 0.2, r_max 1.5, atol = rtol 1e-4, kP 0.2, kI 0.15). Non-iterative: a
step is never repeated. Steps here are whole multiples of h_min on a ladder of about four values an octave
(1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 13, 16, 19, 23, 27, 32, ... x h_min): time stays an integer count of h_min
(t = t0 + n h_min) and an FMU that caches its discretisation per step (ours) sees few distinct steps. A step
is cut to the largest ladder value that lands on the next time event and the stop time; for the output grid,
``record = "cut"`` (default) cuts steps to land on every output point too (rows are the FMUs' own values), and
``record = "interpolate"`` leaves the steps alone and interpolates the grid's rows linearly between the two
communication points around them (for an output grid finer than the steps).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .schema import Key, one_of, positive

__all__ = ["Ecco", "ECCO_SPEC", "ladder"]


@dataclass
class Ecco:
    """The ECCO controller's settings ([system.ecco]) and state."""
    h_min: float = 1e-4          # smallest step [s] (and the time quantum)
    h_max: float = 1e-2          # largest step [s]
    h_start: float = 1e-4        # first step [s]
    atol: float = 1e-4           # absolute energy tolerance [J]
    rtol: float = 1e-4           # relative to the step's energy level [1]
    safety: float = 0.8
    r_min: float = 0.2           # the step shrinks at most to r_min and grows at most to r_max of the last one
    r_max: float = 1.5
    kp: float = 0.2
    ki: float = 0.15
    record: str = "cut"          # "cut": steps land on output points; "interpolate": rows interpolated in a step

    def problems(self):
        out = []
        if not 0 < self.h_min <= self.h_start <= self.h_max:
            out.append(f"[system.ecco]: needs 0 < h_min <= h_start <= h_max, got {self.h_min}, {self.h_start}, "
                       f"{self.h_max}")
        if self.record not in RECORD_MODES:
            out.append(f"[system.ecco]: record must be one of {list(RECORD_MODES)}, got {self.record!r}")
        if not 0 < self.r_min <= 1 <= self.r_max:
            out.append(f"[system.ecco]: needs 0 < r_min <= 1 <= r_max, got {self.r_min}, {self.r_max}")
        return out

    def start(self):
        self.prev = 0.0
        self.units = ladder(max(1, round(self.h_max / self.h_min)))
        return max(1.0, self.h_start / self.h_min)

    def error(self, accounts):
        """eps_k over the bonds."""
        s = 0.0
        for a in accounts:
            s += (abs(a.dE) / (self.atol + self.rtol * a.level)) ** 2
        return math.sqrt(s / len(accounts))

    def next(self, n, eps):
        """The next step in units of h_min (a float: the loop takes the ladder value at or below it) from the
        last one (n units) and its error eps."""
        if eps == 0.0 or self.prev == 0.0:            # libcosim: hold the step until two errors are known
            self.prev = eps
            gain = self.r_max if eps == 0.0 else 1.0
        else:
            gain = self.safety * eps ** -(self.ki + self.kp) * self.prev ** self.kp
            gain = min(max(gain, self.r_min), self.r_max)
            self.prev = eps
        return min(max(n * gain, 1.0), float(self.units[-1]))


def ladder(n_max):
    """Step multiples: every whole number to 8, then about four an octave (2^(j/4) rounded), up to n_max."""
    out = list(range(1, min(8, n_max) + 1))
    j = 13
    while (v := round(2 ** (j / 4))) <= n_max:
        if v > out[-1]:
            out.append(v)
        j += 1
    if out[-1] != n_max:
        out.append(n_max)
    return out


def fit(units, x, room=None):
    """The largest ladder value <= x (at least 1), and <= room when given."""
    lim = x if room is None else min(x, room)
    best = 1
    for u in units:
        if u <= lim + 1e-9:
            best = u
        else:
            break
    return best


RECORD_MODES = ("cut", "interpolate")
ECCO_SPEC = {**{k: Key("number", getattr(Ecco, k), positive) for k in
                ("h_min", "h_max", "h_start", "atol", "rtol", "safety", "r_min", "r_max", "kp", "ki")},
             "record": Key("string", "cut", one_of(RECORD_MODES))}
