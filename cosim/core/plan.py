"""A :class:`~cosim.core.system.System` compiled once into a :class:`Plan`: the refresh order, a slot per instance
(what it reads and writes, as value references and positions in one value store), the record columns, the time
events by step, and which loop applies. Pure data: no FMU is instantiated here.

Order: the instance graph has an edge u -> v when an output of u is connected to an input of v that v's model
structure declares as a direct dependency of one of its outputs (an output without a ``dependencies`` attribute
depends on every input, FMI 2.0 section 2.2.8). Its topological order is the order in which outputs are
refreshed at a communication point (and the Gauss-Seidel stepping order); a cycle in it is an algebraic loop
and is reported with its variables. Where the edges leave the order open, instances keep their declaration
order.
"""
from __future__ import annotations

import ctypes
import operator
from dataclasses import dataclass, field

from .system import System, SystemConfigError

__all__ = ["Plan", "Slot", "compile_plan", "order_instances"]


def _direct_inputs(info):
    """Names of the inputs some output of the FMU depends on directly."""
    inputs = {v.name for v in info.md.modelVariables if v.causality == "input"}
    out = set()
    for u in info.md.outputs:
        out |= inputs if u.dependencies is None else {d.name for d in u.dependencies}
    return out


def _has_feedthrough(info):
    return any(u.dependencies is None or u.dependencies for u in info.md.outputs)


def order_instances(system: System, infos: dict):
    """Topological order of the instances by feedthrough connections; SystemConfigError on an algebraic loop."""
    feeds = {n: _direct_inputs(info) for n, info in infos.items()}
    edges = {n: set() for n in system.instances}
    why = {}
    for c in system.connections:
        a = c.src.split(".", 1)[0]
        b, bv = c.dst.split(".", 1)
        if bv in feeds[b]:
            edges[a].add(b)
            why.setdefault((a, b), []).append(f"{c.src} -> {c.dst}")
    order, state = [], {}

    def visit(n, stack):
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cyc = stack[stack.index(n):]          # ends with n again: the loop closed
            vars_ = [v for x, y in zip(cyc, cyc[1:]) for v in why[(x, y)]]
            raise SystemConfigError([f"algebraic loop through instances {' -> '.join(cyc)}: connections {vars_} "
                                     "each feed an output directly (declared output dependencies)"])
        state[n] = 1
        for m in sorted(edges[n]):
            visit(m, stack + [m])
        state[n] = 2
        order.append(n)

    # a reversed depth-first post-order: every instance after those feeding it directly; visiting in reverse
    # declaration order keeps the declaration order wherever the edges leave it open
    for n in reversed(list(system.instances)):
        visit(n, [n])
    order.reverse()
    return order


@dataclass
class Slot:
    """One instance in the loops: its inputs (value reference, and where each value comes from: a position in
    the value store or a signal, with the connection's factor and offset) and its outputs (value references and
    the range of the value store they fill). ``bind`` attaches the running FMU instance."""
    name: str
    m: int                                  # step multiple
    feed: bool                              # some output depends directly on an input
    in_vr: list = field(default_factory=list)
    in_src: list = field(default_factory=list)      # value-store position, or None for a signal
    in_fac: list = field(default_factory=list)
    in_off: list = field(default_factory=list)
    in_sig: list = field(default_factory=list)      # a signal's value(t), or None for a connection
    out_vr: list = field(default_factory=list)      # connected Real outputs: read after every step
    out_start: int = 0
    out_end: int = 0
    rec_vr: list = field(default_factory=list)      # recorded-only Real outputs: read at output points
    rec_start: int = 0
    rec_end: int = 0
    bool_vr: list = field(default_factory=list)     # recorded non-Real outputs
    bool_pos: list = field(default_factory=list)
    gs_refresh: bool = False                # Gauss-Seidel: refresh its outputs at t + h after the pass
    last: tuple | None = None               # the input values last set (None: set them at the next chance)

    @property
    def plain(self):
        """Inputs only from connections without a transform: one itemgetter picks them."""
        return all(f == 1.0 and o == 0.0 for f, o in zip(self.in_fac, self.in_off)) and \
            all(s is None for s in self.in_sig)

    def bind(self, inst):
        """Attach the running instance: its raw ctypes FMI functions (FMPy's wrappers add ~3 us a call; the
        loops check the statuses) and preallocated argument arrays, so the loops allocate nothing per step."""
        self.inst = inst
        dll = inst.fmu.dll
        self.c_set, self.c_get, self.c_getb, self.c_step = (dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2GetBoolean,
                                                          dll.fmi2DoStep)
        self.comp = inst.fmu.component
        self.n_in, self.c_in_vr, self.c_in_val = _arrays(self.in_vr, ctypes.c_double)
        self.n_out, self.c_out_vr, self.c_out_val = _arrays(self.out_vr, ctypes.c_double)
        self.n_rec, self.c_rec_vr, self.c_rec_val = _arrays(self.rec_vr, ctypes.c_double)
        self.n_b, self.c_b_vr, self.c_b_val = _arrays(self.bool_vr, ctypes.c_int)
        self.pick = None
        if self.plain and self.n_in:
            g = operator.itemgetter(*self.in_src)
            self.pick = (lambda v: (g(v),)) if self.n_in == 1 else g
        self.last = None
        return self


def _arrays(vrs, ctype):
    return len(vrs), (ctypes.c_uint * len(vrs))(*vrs), (ctype * len(vrs))()


@dataclass
class Plan:
    order: list                 # instance names in refresh order
    slots: list                 # Slot per instance, in that order
    n_values: int               # size of the value store
    index: dict                 # "instance.variable" -> position in the value store
    record: list                # recorded names (after "time")
    record_cols: list           # per recorded name: ("v", position) or ("get", name)
    constants: list             # constant signals (set once, in initialization)
    events: list                # [(step k, Event)] sorted by time
    t0: float
    h: float
    n_steps: int
    every: int                  # record every this many base steps
    stop_time: float
    algorithm: str
    loop: str                   # "fast" or the algorithm's name

    def slot(self, name):
        return self.slots[self.order.index(name)]


def compile_plan(system: System, infos: dict) -> Plan:
    """Compile a validated system (``infos`` from ``system.validate()``)."""
    order = order_instances(system, infos)
    record = system.record or [f"{n}.{v.name}" for n in order for v in infos[n].md.modelVariables
                               if v.causality == "output"]
    slots, index = _value_store(system, infos, order, record)
    by_name = dict(zip(order, slots))
    for c in system.connections:
        b, bv = c.dst.split(".", 1)
        _add_input(by_name[b], infos[b].var(bv).valueReference, index[c.src], c.factor, c.offset, None)
    constants = [s for s in system.signals if s.kind == "constant"]
    for s in system.signals:
        if s.kind != "constant":
            b, bv = s.dst.split(".", 1)
            _add_input(by_name[b], infos[b].var(bv).valueReference, None, 1.0, 0.0, s.function())
    h, t0 = system.step, system.start_time
    events = [(int(round((e.time - t0) / h)), e) for e in sorted(system.events, key=lambda e: e.time)]
    _mark_gs_refresh(system, slots)
    gs = system.algorithm == "gauss-seidel"
    fast = gs and not events and all(sl.m == 1 and not sl.gs_refresh and sl.plain for sl in slots)
    return Plan(order, slots, sum(1 for _ in index), index, record,
                [("v", index[r]) if r in index else ("get", r) for r in record], constants, events, t0, h,
                int(round((system.stop_time - t0) / h)), int(round(system.output_interval / h)), system.stop_time,
                system.algorithm, "fast" if fast else system.algorithm)


def _value_store(system, infos, order, record):
    """A slot per instance and the value store's layout: per instance its connected Real outputs (read after
    every step), then its recorded-only Real outputs, then its recorded non-Real outputs (both read at output
    points)."""
    connected = {c.src for c in system.connections}
    needed = connected | set(record)
    slots, index = [], {}

    def take(name):
        index[name] = len(index)
        return index[name]

    for n in order:
        info = infos[n]
        sl = Slot(n, system.instances[n].step_multiple, _has_feedthrough(info))
        outs = [v for v in info.md.modelVariables if v.causality == "output" and f"{n}.{v.name}" in needed]
        conn = [v for v in outs if v.type == "Real" and f"{n}.{v.name}" in connected]
        rest = [v for v in outs if v not in conn]
        sl.out_start = len(index)
        for v in conn:
            take(f"{n}.{v.name}")
            sl.out_vr.append(v.valueReference)
        sl.out_end = sl.rec_start = len(index)
        for v in (v for v in rest if v.type == "Real"):
            take(f"{n}.{v.name}")
            sl.rec_vr.append(v.valueReference)
        sl.rec_end = len(index)
        for v in (v for v in rest if v.type != "Real"):
            sl.bool_pos.append(take(f"{n}.{v.name}"))
            sl.bool_vr.append(v.valueReference)
        slots.append(sl)
    return slots, index


def _add_input(sl, vr, src, factor, offset, signal):
    sl.in_vr.append(vr)
    sl.in_src.append(src)
    sl.in_fac.append(factor)
    sl.in_off.append(offset)
    sl.in_sig.append(signal)


def _mark_gs_refresh(system, slots):
    """After a Gauss-Seidel pass a feedthrough instance's outputs are already those of t + h, unless one of its
    inputs comes from a time-varying signal, a later or slower instance, or one that is itself refreshed."""
    pos = {sl.name: i for i, sl in enumerate(slots)}
    by_name = {sl.name: sl for sl in slots}
    for i, sl in enumerate(slots):
        srcs = [c.src.split(".", 1)[0] for c in system.connections if c.dst.split(".", 1)[0] == sl.name]
        sl.gs_refresh = sl.feed and (any(x is not None for x in sl.in_sig) or sl.m > 1 or
                                     any(pos[a] >= i or by_name[a].m > 1 or by_name[a].gs_refresh for a in srcs))
