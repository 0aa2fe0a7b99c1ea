"""Scenario files (TOML) -> :class:`Scenario`, validated before anything runs.

A scenario states the physics intent of a run: the parameter set and overrides, the stop time and steps, the
J1 torque schedule, and the windows over which stick-slip metrics are reported. The same file runs at physics
level (``fmu_build.physics.simulate``), through the reference solver, and through the FMU master.

    name = "bit_torque_15s"
    title = "..."                      # one line for tables and plots
    paper = "Figs. 5-6"                # which figures of the paper it reproduces ("" if none)
    stop_time = 40.0                   # [s]
    step = 1e-3                        # communication step [s]
    output_interval = 1e-3             # [s], a whole multiple of step
    parameter_set = "paper"
    friction = "sampaio_weber"         # a key of FRICTION_LAWS
    [parameters]                       # overrides of the parameter set (RigParams field names)
    [bit_torque]                       # kind = "none" | "timed" | "triggered"
    kind = "timed"
    windows = [[15.0, 30.0]]           # timed: [t_on, t_off) pairs [s]
    level = 0.29                       # [N m], positive accelerates the bit (docs/conventions.md)
    # triggered: t_arm [s], hold [s], level [N m], direction = "falling" | "rising", threshold [rad/s]
    [windows]                          # named metric windows [t0, t1] [s]
    stick_slip = [12.0, 40.0]

Every problem in a file is reported at once, with the names that would have been valid.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from fmu_build.physics.controllers import TimedBitTorque, TriggeredBitTorque
from fmu_build.physics.friction import FRICTION_LAWS
from fmu_build.physics.params import PARAMETER_SETS, ParameterError, RigParams, get_params

__all__ = ["Scenario", "ScenarioError", "load", "list_scenarios", "scenario_path"]

SCENARIO_DIR = Path(__file__).with_name("scenarios")

TOP_KEYS = {"name", "title", "paper", "stop_time", "step", "output_interval", "parameter_set", "friction",
            "parameters", "bit_torque", "windows", "h_max", "layout", "algorithm", "system"}
BIT_KEYS = {"none": {"kind"}, "timed": {"kind", "windows", "level"},
            "triggered": {"kind", "t_arm", "hold", "level", "direction", "threshold"}}


class ScenarioError(ValueError):
    """A scenario file breaks one or more rules; ``problems`` lists each one."""

    def __init__(self, source, problems):
        self.source, self.problems = source, list(problems)
        super().__init__(f"{source}: {len(self.problems)} problem(s):\n  - " + "\n  - ".join(self.problems))


@dataclass
class Scenario:
    name: str
    title: str
    stop_time: float
    step: float
    output_interval: float
    params: RigParams
    friction: str = "sampaio_weber"
    paper: str = ""
    bit_torque: dict = field(default_factory=lambda: {"kind": "none"})
    windows: dict = field(default_factory=dict)
    h_max: float = 2e-3
    source: str = ""
    layout: str = "rig"           # how the master cuts it into FMUs (cosim.system.LAYOUTS)
    algorithm: str = "gauss-seidel"
    system: dict | None = None    # an explicit [system] table (any FMUs); overrides layout

    def bit_controller(self):
        """A fresh J1 torque controller object (stateful), or None."""
        b = self.bit_torque
        if b["kind"] == "timed":
            return TimedBitTorque(b["windows"], b["level"])
        if b["kind"] == "triggered":
            return TriggeredBitTorque(b["t_arm"], b["hold"], b["level"], b.get("direction", "falling"),
                                      b.get("threshold", 0.0))
        return None

    def timed_windows(self):
        """[(t_on, t_off, tau)] for a timed schedule (what the reference solver needs), else []."""
        b = self.bit_torque
        if b["kind"] == "timed":
            return [(a, c, b["level"]) for a, c in b["windows"]]
        return []

    @property
    def every(self) -> int:
        return int(round(self.output_interval / self.step))


def _num(d, key, problems, where, positive=True):
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        problems.append(f"{where}{key} must be a finite number, got {v!r}")
        return None
    if positive and not v > 0:
        problems.append(f"{where}{key} must be > 0, got {v!r}")
        return None
    return float(v)


def _whole(a, b):
    n = round(a / b)
    return n >= 1 and math.isclose(n * b, a, rel_tol=1e-9)


def parse(data: dict, source="<scenario>") -> Scenario:
    """Validate a scenario dict (as read from TOML); raise ScenarioError listing every problem."""
    P = []
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        P.append(f"unknown key(s) {unknown}; valid: {sorted(TOP_KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.isidentifier():
        P.append(f"name must be an identifier-like string, got {name!r}")
    stop = _num(data, "stop_time", P, "")
    step = _num(data, "step", P, "")
    oi = data.get("output_interval", step)
    if "output_interval" in data:
        oi = _num(data, "output_interval", P, "")
    h_max = data.get("h_max", 2e-3)   # s: largest internal step (2nd-order slip; passes every reference at 2 ms)
    if step and stop and not _whole(stop, step):
        P.append(f"stop_time {stop} s must be a whole multiple of step {step} s")
    if step and oi and not _whole(oi, step):
        P.append(f"output_interval {oi} s must be a whole multiple of step {step} s")
    pset = data.get("parameter_set", "paper")
    if pset not in PARAMETER_SETS:
        P.append(f"parameter_set {pset!r} unknown; valid: {sorted(PARAMETER_SETS)}")
    fr = data.get("friction", "sampaio_weber")
    if fr not in FRICTION_LAWS:
        P.append(f"friction {fr!r} unknown; valid: {sorted(FRICTION_LAWS)}")
    params = None
    over = data.get("parameters", {})
    valid_params = {f.name for f in fields(RigParams)}
    if not isinstance(over, dict):
        P.append(f"[parameters] must be a table, got {over!r}")
    else:
        bad = sorted(set(over) - valid_params)
        if bad:
            P.append(f"[parameters] unknown parameter(s) {bad}; valid: {sorted(valid_params)}")
        elif pset in PARAMETER_SETS:
            try:
                params = get_params(pset, **{k: (tuple(v) if isinstance(v, list) else v) for k, v in over.items()})
            except ParameterError as e:
                P.append(str(e))
    bit = data.get("bit_torque", {"kind": "none"})
    kind = bit.get("kind") if isinstance(bit, dict) else None
    if kind not in BIT_KEYS:
        P.append(f"bit_torque.kind must be one of {sorted(BIT_KEYS)}, got {kind!r}")
    else:
        bad = sorted(set(bit) - BIT_KEYS[kind])
        if bad:
            P.append(f"bit_torque: unknown key(s) {bad} for kind {kind!r}; valid: {sorted(BIT_KEYS[kind])}")
        if kind != "none":
            _num(bit, "level", P, "bit_torque.", positive=False)
        if kind == "timed":
            ws = bit.get("windows")
            if not (isinstance(ws, list) and ws and all(isinstance(w, list) and len(w) == 2 for w in ws)):
                P.append(f"bit_torque.windows must be a list of [t_on, t_off] pairs, got {ws!r}")
            else:
                for a, b in ws:
                    if not (isinstance(a, (int, float)) and isinstance(b, (int, float)) and 0 <= a < b):
                        P.append(f"bit_torque.windows entry [{a}, {b}] must have 0 <= t_on < t_off [s]")
        if kind == "triggered":
            _num(bit, "t_arm", P, "bit_torque.", positive=False)
            _num(bit, "hold", P, "bit_torque.")
            if bit.get("direction", "falling") not in ("falling", "rising"):
                P.append(f"bit_torque.direction must be 'falling' or 'rising', got {bit.get('direction')!r}")
    wins = data.get("windows", {})
    if not isinstance(wins, dict):
        P.append(f"[windows] must be a table of name = [t0, t1], got {wins!r}")
    else:
        for k, w in wins.items():
            if not (isinstance(w, list) and len(w) == 2 and all(isinstance(x, (int, float)) for x in w)
                    and w[0] < w[1] and (stop is None or w[1] <= stop + 1e-12)):
                P.append(f"windows.{k} must be [t0, t1] with t0 < t1 <= stop_time, got {w!r}")
    layout = data.get("layout", "rig")
    if layout not in ("rig", "rig_pi", "components"):
        P.append(f"layout must be one of ['rig', 'rig_pi', 'components'], got {layout!r}")
    algorithm = data.get("algorithm", "gauss-seidel")
    if algorithm not in ("jacobi", "gauss-seidel"):
        P.append(f"algorithm must be 'jacobi' or 'gauss-seidel', got {algorithm!r}")
    system = data.get("system")
    if system is not None and not isinstance(system, dict):
        P.append("[system] must be a table")
    if P:
        raise ScenarioError(source, P)
    return Scenario(layout=layout, algorithm=algorithm, system=system,
                    name=name, title=data.get("title", name), stop_time=stop, step=step, output_interval=oi,
                    params=params, friction=fr, paper=data.get("paper", ""), bit_torque=dict(bit),
                    windows={k: tuple(map(float, w)) for k, w in wins.items()}, h_max=float(h_max),
                    source=str(source))


def scenario_path(name_or_path) -> Path:
    """Path of a shipped scenario by name, or the given path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    q = SCENARIO_DIR / f"{name_or_path}.toml"
    if q.exists():
        return q
    raise ScenarioError(str(name_or_path), [f"no scenario file or shipped scenario named {str(name_or_path)!r}; "
                                            f"shipped: {list_scenarios()}"])


def load(name_or_path) -> Scenario:
    """Load and validate a scenario by shipped name or file path."""
    path = scenario_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(path), [f"not valid TOML: {e}"]) from None
    return parse(data, path)


def list_scenarios():
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
