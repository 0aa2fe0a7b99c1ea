"""A co-simulation system: FMU instances, connections, external signals, time events, recording, master
settings; validated against the FMUs' model descriptions before anything runs.

A system comes either from a ``[system]`` table in a scenario file (any FMI 2.0 co-simulation FMUs):

    [system]
    algorithm = "gauss-seidel"          # or "jacobi"
    [system.instances.rig]
    fmu = "DrillingRig"                 # one of ours (from the build folder) or a path to an .fmu
    step_multiple = 1                   # this instance steps every step_multiple base steps
    parameters = { speed_loop = false }
    [[system.connections]]
    from = "rig.w_td"
    to = "pi.u_m"
    factor = 1.0                        # optional linear transform: to = factor * from + offset
    offset = 0.0
    [[system.signals]]                  # external inputs: constant | step | ramp | table
    to = "pi.u_s"
    kind = "step"
    time = 0.0
    before = 0.0
    after = 2.0
    [[system.events]]                   # set an input or a tunable parameter at a time
    time = 15.0
    set = "bit.level"
    value = 0.29
    [system.record]
    signals = ["rig.w_bit", "rig.w_td"] # default: every output of every instance

or from the scenario's physics intent through a named layout (``layout = "rig" | "rig_pi" | "components"``),
see :func:`from_scenario`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fmu_build.build import DEFAULT_DIR, FMU_NAMES

from .fmi import load_fmu

__all__ = ["System", "Component", "Connection", "Signal", "Event", "SystemConfigError", "parse_system", "from_scenario", "LAYOUTS",
           "fmu_path"]

LAYOUTS = ("rig", "rig_pi", "components")
ALGORITHMS = ("jacobi", "gauss-seidel")


class SystemConfigError(ValueError):
    """A system breaks one or more rules; ``problems`` lists each one."""

    def __init__(self, problems, source="system"):
        self.problems = list(problems)
        super().__init__(f"{source}: {len(self.problems)} problem(s):\n  - " + "\n  - ".join(self.problems))


@dataclass
class Connection:
    src: str          # "instance.variable"
    dst: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class Signal:
    dst: str
    kind: str         # constant | step | ramp | table
    args: dict = field(default_factory=dict)

    def value(self, t):
        a = self.args
        if self.kind == "constant":
            return a["value"]
        if self.kind == "step":
            return a["after"] if t >= a["time"] - 1e-12 else a["before"]
        if self.kind == "ramp":
            t0, t1 = a["t0"], a["t1"]
            if t <= t0:
                return a["v0"]
            if t >= t1:
                return a["v1"]
            return a["v0"] + (a["v1"] - a["v0"]) * (t - t0) / (t1 - t0)
        tt, vv = a["_t"], a["_v"]
        import numpy as np
        return float(np.interp(t, tt, vv))


@dataclass
class Event:
    time: float
    dst: str
    value: object


@dataclass
class Component:
    """One FMU instance of a system: its name, FMU file, step multiple and parameter (or input) values."""
    name: str
    fmu: Path
    step_multiple: int = 1
    parameters: dict = field(default_factory=dict)


@dataclass
class System:
    instances: dict
    connections: list
    signals: list = field(default_factory=list)
    events: list = field(default_factory=list)
    record: list | None = None
    algorithm: str = "gauss-seidel"
    step: float = 1e-3
    stop_time: float = 1.0
    output_interval: float = 1e-3
    start_time: float = 0.0
    bit_windows: list = field(default_factory=list)   # for plots: where the J1 torque was commanded on

    def validate(self):
        """Check everything against the model descriptions; raise SystemConfigError listing every problem."""
        P = []
        if self.algorithm not in ALGORITHMS:
            P.append(f"algorithm must be one of {list(ALGORITHMS)}, got {self.algorithm!r}")
        for name, v in (("step", self.step), ("stop_time", self.stop_time), ("output_interval", self.output_interval)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                P.append(f"{name} must be a finite number > 0 s, got {v!r}")
        if not P:
            if not _whole(self.stop_time - self.start_time, self.step):
                P.append(f"stop_time {self.stop_time} s must be a whole multiple of the step {self.step} s")
            if not _whole(self.output_interval, self.step):
                P.append(f"output_interval {self.output_interval} s must be a whole multiple of the step {self.step} s")
        infos = {}
        for n, inst in self.instances.items():
            try:
                infos[n] = load_fmu(inst.fmu)
            except FileNotFoundError:
                P.append(f"instance {n}: FMU file not found: {inst.fmu} (run 'drillsim build' for ours)")
                continue
            except Exception as e:
                P.append(f"instance {n}: cannot read FMU {inst.fmu}: {e}")
                continue
            if not (isinstance(inst.step_multiple, int) and inst.step_multiple >= 1):
                P.append(f"instance {n}: step_multiple must be an integer >= 1, got {inst.step_multiple!r}")
            elif not _whole(self.stop_time - self.start_time, self.step * inst.step_multiple):
                P.append(f"instance {n}: its step {inst.step_multiple} x {self.step} s does not divide the run "
                         f"length {self.stop_time - self.start_time} s")
            for k in inst.parameters:
                v = infos[n].variables.get(k)
                if v is None:
                    P.append(f"instance {n}: unknown variable {k!r} in parameters; valid: "
                             f"{sorted(x.name for x in infos[n].md.modelVariables if x.causality in ('parameter', 'input'))}")
                elif v.causality not in ("parameter", "input"):
                    P.append(f"instance {n}: {k} has causality {v.causality!r}; only parameters and inputs can be set")

        def ref(s, want, what):
            inst, _, var = s.partition(".")
            if inst not in self.instances:
                P.append(f"{what} {s!r}: unknown instance {inst!r}; valid: {sorted(self.instances)}")
                return None
            if inst not in infos:
                return None
            v = infos[inst].variables.get(var)
            if v is None:
                valid = sorted(x.name for x in infos[inst].md.modelVariables if x.causality in want)
                P.append(f"{what} {s!r}: {inst} has no variable {var!r}; valid: {valid}")
                return None
            if v.causality not in want:
                P.append(f"{what} {s!r}: causality is {v.causality!r}, must be {' or '.join(want)}")
                return None
            return v

        targets = {}
        for c in self.connections:
            a = ref(c.src, ("output",), "connection from")
            b = ref(c.dst, ("input",), "connection to")
            if a is not None and b is not None and a.type != b.type:
                P.append(f"connection {c.src} -> {c.dst}: types differ ({a.type} -> {b.type})")
            if a is not None and a.type != "Real" and (c.factor != 1.0 or c.offset != 0.0):
                P.append(f"connection {c.src} -> {c.dst}: a linear transform needs Real variables")
            targets.setdefault(c.dst, []).append(f"connection from {c.src}")
        for s in self.signals:
            ref(s.dst, ("input",), "signal to")
            targets.setdefault(s.dst, []).append(f"signal ({s.kind})")
        for d, srcs in targets.items():
            if len(srcs) > 1:
                P.append(f"input {d} is driven more than once: {srcs}")
        for e in self.events:
            v = ref(e.dst, ("input", "parameter"), "event on")
            if v is not None and v.causality == "parameter" and v.variability != "tunable":
                P.append(f"event on {e.dst!r}: parameter variability is {v.variability!r}; only tunable "
                         "parameters can change during a run")
            if not (self.start_time <= e.time <= self.stop_time):
                P.append(f"event on {e.dst!r} at {e.time} s is outside [{self.start_time}, {self.stop_time}] s")
        for r in self.record or []:
            ref(r, ("output", "input", "parameter", "local"), "record")
        if P:
            raise SystemConfigError(P)
        self._infos = infos
        return self


def _whole(a, b):
    n = round(a / b)
    return n >= 1 and math.isclose(n * b, a, rel_tol=1e-9, abs_tol=1e-12)


def fmu_path(ref, build_dir=DEFAULT_DIR) -> Path:
    """One of ours by name (in the build folder), or a path."""
    if ref in FMU_NAMES:
        return Path(build_dir) / f"{ref}.fmu"
    return Path(ref)


SYSTEM_KEYS = {"algorithm", "instances", "connections", "signals", "events", "record"}
INSTANCE_KEYS = {"fmu", "step_multiple", "parameters"}
SIGNAL_ARGS = {"constant": {"value"}, "step": {"time", "before", "after"}, "ramp": {"t0", "t1", "v0", "v1"},
               "table": {"file", "column"}}


def parse_system(d: dict, stop_time, step, output_interval, build_dir=DEFAULT_DIR, base=Path(".")) -> System:
    """The ``[system]`` table of a scenario file -> System (structure checked here, names at validate())."""
    P = []
    bad = sorted(set(d) - SYSTEM_KEYS)
    if bad:
        P.append(f"[system] unknown key(s) {bad}; valid: {sorted(SYSTEM_KEYS)}")
    insts = {}
    for n, spec in (d.get("instances") or {}).items():
        bad = sorted(set(spec) - INSTANCE_KEYS)
        if bad:
            P.append(f"[system.instances.{n}] unknown key(s) {bad}; valid: {sorted(INSTANCE_KEYS)}")
        if "fmu" not in spec:
            P.append(f"[system.instances.{n}] needs fmu = <name of ours or path>")
            continue
        insts[n] = Component(n, fmu_path(spec["fmu"], build_dir), spec.get("step_multiple", 1),
                            dict(spec.get("parameters", {})))
    if not insts:
        P.append("[system] needs at least one instance")
    conns = []
    for c in d.get("connections", []):
        bad = sorted(set(c) - {"from", "to", "factor", "offset"})
        if bad or "from" not in c or "to" not in c:
            P.append(f"connection {c}: needs from and to; optional factor, offset; unknown {bad}")
            continue
        conns.append(Connection(c["from"], c["to"], float(c.get("factor", 1.0)), float(c.get("offset", 0.0))))
    sigs = []
    for s in d.get("signals", []):
        kind = s.get("kind")
        if kind not in SIGNAL_ARGS:
            P.append(f"signal {s}: kind must be one of {sorted(SIGNAL_ARGS)}")
            continue
        args = {k: v for k, v in s.items() if k not in ("to", "kind")}
        if set(args) != SIGNAL_ARGS[kind] or "to" not in s:
            P.append(f"signal to {s.get('to')!r} of kind {kind!r} needs exactly {sorted(SIGNAL_ARGS[kind])} "
                     f"and to; got {sorted(args)}")
            continue
        if kind == "table":
            from .results import read_csv
            try:
                tab = read_csv(base / args["file"])
                args["_t"], args["_v"] = tab["time"], tab[args["column"]]
            except (OSError, KeyError, ValueError) as e:
                P.append(f"signal to {s['to']}: cannot read column {args['column']!r} of {args['file']}: {e}")
                continue
        sigs.append(Signal(s["to"], kind, args))
    evs = []
    for e in d.get("events", []):
        if set(e) != {"time", "set", "value"}:
            P.append(f"event {e}: needs exactly time, set, value")
            continue
        evs.append(Event(float(e["time"]), e["set"], e["value"]))
    rec = (d.get("record") or {}).get("signals")
    if P:
        raise SystemConfigError(P)
    return System(insts, conns, sigs, evs, rec, d.get("algorithm", "gauss-seidel"), step, stop_time,
                  output_interval)


def from_scenario(sc, layout="rig", algorithm="gauss-seidel", step=None, build_dir=DEFAULT_DIR,
                  step_multiples=None) -> System:
    """The system that runs a physics-level scenario with our FMUs.

    - ``rig``: DrillingRig (internal speed loop) + BitTorqueController.

    The BitTorqueController gets the bit and top-drive speeds only in its triggered form (the timed form
    measures nothing; unconnected, its inputs keep their start values).
    - ``rig_pi``: DrillingRig (speed_loop false) + SpeedController + BitTorqueController.
    - ``components``: DrillString + DCMotor (top drive) + DCMotor (J1 motor) + SpeedController +
      BitTorqueController.
    """
    if layout not in LAYOUTS:
        raise SystemConfigError([f"layout must be one of {list(LAYOUTS)}, got {layout!r}"])
    p = sc.params
    h = step or sc.step
    fr = {k: getattr(p, k) for k in ("mu_brk", "mu_c", "f_visc", "r_eff", "c_v", "w_th")}
    mech = {k: getattr(p, k) for k in ("J_bit", "J_td", "L_string", "d_string", "rho_string", "k_string",
                                       "b_element", "b_td")}
    motor = {k: getattr(p, k) for k in ("L_arm", "R_arm", "k_t", "k_e")}
    common = {"n": p.n, "friction": sc.friction, "h_max": sc.h_max, **mech, **fr}
    b = sc.bit_torque
    bit = {"R_arm": p.R_arm, "k_t": p.k_t, "k_e": p.k_e, "w_ref": p.w_ref}
    if b["kind"] == "timed":
        if len(b["windows"]) != 1:
            raise SystemConfigError([f"layout {layout!r} runs one J1 torque window; scenario {sc.name} has "
                                f"{len(b['windows'])}"])
        (t_on, t_off), = b["windows"]
        bit.update(mode="timed", t_on=t_on, t_off=t_off, level=b["level"])
    elif b["kind"] == "triggered":
        bit.update(mode="triggered", t_arm=b["t_arm"], hold=b["hold"], level=b["level"],
                   direction=b.get("direction", "falling"), threshold=b.get("threshold", 0.0))
    else:
        bit.update(mode="timed", t_on=0.0, t_off=sc.stop_time, level=0.0)
    I = {}
    C = []
    S = []
    ideal = p.bm_model == "ideal"
    pi_par = {"kp": p.kp, "ki": p.ki, "y_max": p.v_max, "y_min": -p.v_max}
    if layout in ("rig", "rig_pi"):
        I["rig"] = Component("rig", fmu_path("DrillingRig", build_dir), 1,
                            {**common, **motor, "bm_model": p.bm_model, "speed_loop": layout == "rig",
                             "kp": p.kp, "ki": p.ki, "v_max": p.v_max})
        plant = "rig"
        S.append(Signal("rig.w_ref", "constant", {"value": p.w_ref}))
        C.append(Connection("bit.tau", "rig.tau_ext") if ideal else Connection("bit.v", "rig.v_bm"))
        if layout == "rig_pi":
            I["pi"] = Component("pi", fmu_path("SpeedController", build_dir), 1, pi_par)
            C += [Connection("rig.w_td", "pi.u_m"), Connection("pi.y", "rig.v_td")]
            S.append(Signal("pi.u_s", "constant", {"value": p.w_ref}))
    else:
        I["string"] = Component("string", fmu_path("DrillString", build_dir), 1, common)
        I["td_motor"] = Component("td_motor", fmu_path("DCMotor", build_dir), 1, dict(motor))
        I["pi"] = Component("pi", fmu_path("SpeedController", build_dir), 1, pi_par)
        plant = "string"
        C += [Connection("string.w_td", "pi.u_m"), Connection("pi.y", "td_motor.v"),
              Connection("string.w_td", "td_motor.w"), Connection("td_motor.tau", "string.tau_td")]
        S.append(Signal("pi.u_s", "constant", {"value": p.w_ref}))
        if ideal:
            C.append(Connection("bit.tau", "string.tau_bm"))
        else:
            I["bit_motor"] = Component("bit_motor", fmu_path("DCMotor", build_dir), 1, dict(motor))
            C += [Connection("bit.v", "bit_motor.v"), Connection("string.w_bit", "bit_motor.w"),
                  Connection("bit_motor.tau", "string.tau_bm")]
    I["bit"] = Component("bit", fmu_path("BitTorqueController", build_dir), 1, bit)
    if bit["mode"] == "triggered":              # the timed form measures nothing: no connections to feed it
        C += [Connection(f"{plant}.w_bit", "bit.w_bit"), Connection(f"{plant}.w_td", "bit.w_td")]
    if p.N_f != 26.0:
        S.append(Signal(f"{plant}.N_f", "constant", {"value": p.N_f}))
    # declared in the Gauss-Seidel order the coupling study used (the motors, the string, the controllers); the
    # master keeps declaration order wherever the output dependencies leave the order open
    I = {n: I[n] for n in ("bit_motor", "td_motor", "string", "rig", "pi", "bit") if n in I}
    for n, m in (step_multiples or {}).items():
        if n not in I:
            raise SystemConfigError([f"step multiple for unknown instance {n!r}; instances: {sorted(I)}"])
        I[n].step_multiple = m
    rec = [f"{plant}.{v}" for v in ("w_td", "w_bit", "twist", "tau_fric", "stuck")]
    if layout in ("rig", "rig_pi"):
        rec += ["rig.tau_td", "rig.tau_bm", "rig.i_td", "rig.i_bm"]
    else:
        rec += ["td_motor.tau", "td_motor.i"] + ([] if ideal else ["bit_motor.tau", "bit_motor.i"])
    rec += ["bit.tau", "bit.active"] + (["pi.y"] if "pi" in I else [])
    return System(I, C, S, [], rec, algorithm, h, sc.stop_time, sc.output_interval,
                  bit_windows=[tuple(w) for w in b.get("windows", [])])
