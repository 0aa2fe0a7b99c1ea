"""A sampled, noisy, quantized and delayed measurement of one signal (the bit speed), and the presets of
real downhole sensing (sources in docs/sensing.md).

The sensor acts at the controller's communication points t_k = k h. A sample is taken at the first point at or
after each multiple of ``period`` (every point with ``period = 0``):

    m_j = q(w(t_j) + sigma * n_j),   q(x) = quantum * round(x / quantum)   (no rounding with quantum = 0)

n_j a standard normal number: entry j mod 1024 of the block numpy's ``default_rng([seed, j // 1024])`` draws, so
the j-th sample's noise depends on the seed and j only,
so a run repeats exactly and a restored state continues identically. The sample reaches the controller
``delay`` [s] later: the output y(t) is the latest sample with t_j + delay <= t (zero-order hold), and
``y0`` before the first one arrives. The controller acts at communication points, so a delay is effectively
rounded up to a whole number of steps.

Like the controllers, a sensor has ``peek(t, w)`` (the output at t for the true value w, state unchanged) and
``commit(t, w)`` (take the sample, advance); ``measure`` does both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Sensor", "SensorSpec", "SENSOR_PRESETS", "SensedController", "sensor_from"]

EPS = 1e-9      # s: a time within 1 ns of a sample or arrival time counts as at it
BLOCK = 1024    # noise numbers drawn at once


@dataclass(frozen=True)
class SensorSpec:
    """The parameters of a sensor: ``period`` [s] (0: every communication point), ``sigma`` [rad/s] of the
    Gaussian noise, ``quantum`` [rad/s] (0: no quantization), ``delay`` [s] and ``seed`` of the noise."""
    period: float = 0.0
    sigma: float = 0.0
    quantum: float = 0.0
    delay: float = 0.0
    seed: int = 0
    source: str = ""

    def problems(self):
        out = [f"sensor {k} must be a finite number >= 0, got {getattr(self, k)!r}"
               for k in ("period", "sigma", "quantum", "delay")
               if not (isinstance(getattr(self, k), (int, float)) and math.isfinite(getattr(self, k))
                       and getattr(self, k) >= 0)]
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0):
            out.append(f"sensor seed must be an integer >= 0, got {self.seed!r}")
        return out


# Presets (docs/sensing.md gives each number's source; sigma and quantum are chosen, with the reason there)
SENSOR_PRESETS = {
    "ideal": SensorSpec(source="the true bit speed at every communication point"),
    "downhole": SensorSpec(period=1e-3, sigma=0.01, quantum=0.001, delay=1e-3,
                           source="a controller in the BHA reads its own gyro at 1 kHz; no telemetry, 1 ms of "
                                  "processing"),
    "wired_pipe": SensorSpec(period=0.02, sigma=0.01, quantum=0.01, delay=0.005,
                             source="wired drill pipe (57.6 kbit/s): 50 Hz, 5 ms latency"),
    "mud_pulse": SensorSpec(period=10.0, sigma=0.05, quantum=0.1, delay=3.0,
                            source="mud-pulse telemetry (1-12 bit/s): one value every 10 s, 3 s of travel"),
}


def sensor_from(preset="ideal", **overrides) -> "Sensor":
    """A sensor from a preset name with any SensorSpec field overridden (e.g. ``seed``)."""
    if preset not in SENSOR_PRESETS:
        raise ValueError(f"unknown sensor preset {preset!r}; valid: {sorted(SENSOR_PRESETS)}")
    base = SENSOR_PRESETS[preset]
    bad = sorted(set(overrides) - set(SensorSpec.__dataclass_fields__))
    if bad:
        raise ValueError(f"unknown sensor parameter(s) {bad}; valid: {sorted(SensorSpec.__dataclass_fields__)}")
    spec = SensorSpec(**{**base.__dict__, **overrides})
    return Sensor(spec.period, spec.sigma, spec.quantum, spec.delay, spec.seed)


class Sensor:
    """See the module docstring. State: the next sample time, the sample counter, the samples in transit and
    the output held."""

    def __init__(self, period=0.0, sigma=0.0, quantum=0.0, delay=0.0, seed=0, y0=0.0):
        spec = SensorSpec(float(period), float(sigma), float(quantum), float(delay), seed)
        if spec.problems():
            raise ValueError("; ".join(spec.problems()))
        self.spec = spec
        self.period, self.sigma, self.quantum, self.delay, self.seed = (spec.period, spec.sigma, spec.quantum,
                                                                        spec.delay, spec.seed)
        self.j = 0                     # samples taken so far
        self.queue = []                # [(arrival time [s], value [rad/s])] in time order
        self.y = float(y0)
        self._block = (None, None)     # (block index, its noise numbers): a cache, not state
        self.ideal = spec.period == 0 and spec.sigma == 0 and spec.quantum == 0 and spec.delay == 0

    def _is_sample(self, t):
        return self.period == 0 or t >= self.j * self.period - EPS

    def _value(self, w, j):
        x = float(w)
        if self.sigma:
            b, i = divmod(j, BLOCK)
            if self._block[0] != b:
                self._block = (b, np.random.default_rng([self.seed, b]).standard_normal(BLOCK))
            x += self.sigma * float(self._block[1][i])
        if self.quantum:
            x = self.quantum * round(x / self.quantum)
        return x

    def _advance(self, t, w):
        """(new queue, new output, samples taken) at t, without changing self."""
        queue, j = self.queue, self.j
        if self._is_sample(t):
            if self.period:
                j = max(j, int(math.floor(t / self.period + EPS))) + 1   # a sample per period, however long h
            else:
                j += 1
            queue = queue + [(t + self.delay, self._value(w, j - 1))]
        y = self.y
        k = 0
        while k < len(queue) and queue[k][0] <= t + EPS:
            y = queue[k][1]
            k += 1
        return queue[k:], y, j

    def peek(self, t, w):
        """The measurement [rad/s] at t [s] for the true value w [rad/s]; the sensor's state is unchanged."""
        if self.ideal:
            return float(w)
        return self._advance(t, w)[1]

    def commit(self, t, w):
        """Take what the sensor sees at t: sample (if due), deliver what has arrived; returns the output."""
        if self.ideal:
            self.y = float(w)
            return self.y
        self.queue, self.y, self.j = self._advance(t, w)
        return self.y

    def measure(self, t, w):
        return self.commit(t, w)

    def get_state(self):
        return {"j": self.j, "queue": [list(q) for q in self.queue], "y": self.y}

    def set_state(self, s):
        self.j, self.y = int(s["j"]), float(s["y"])
        self.queue = [(float(a), float(b)) for a, b in s["queue"]]


class SensedController:
    """A bit controller that sees the bit speed through a sensor (or an estimate): ``peek``/``commit``/
    ``command`` with the true speeds, like the controllers in ``controllers.py``; ``w_meas`` is the last
    measurement it acted on [rad/s]."""

    def __init__(self, ctrl, sensor):
        self.ctrl, self.sensor = ctrl, sensor
        self.w_meas = 0.0

    @property
    def t_on(self):
        return getattr(self.ctrl, "t_on", None)

    def peek(self, t, w_bit, w_td):
        return self.ctrl.peek(t, self.sensor.peek(t, w_bit), w_td)

    def commit(self, t, w_bit, w_td):
        self.w_meas = self.sensor.commit(t, w_bit)
        self.ctrl.commit(t, self.w_meas, w_td)

    def command(self, t, w_bit, w_td):
        tau = self.peek(t, w_bit, w_td)
        self.commit(t, w_bit, w_td)
        return tau
