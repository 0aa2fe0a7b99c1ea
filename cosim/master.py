"""The co-simulation master on ``fmpy.fmi2.FMU2Slave``: fixed base step with per-instance multiples, Jacobi or
Gauss-Seidel, proper initialization, time events, streamed results.

Time is ``start + k * h`` from an integer counter k. Multi-rate phase convention: an instance with step
multiple m steps at k = 0, m, 2m, ... over [t, t + m h]; its inputs are sampled at the start of its step and
its outputs are read at the end, t + m h (in between, the others see its previous outputs held).

Order: the instance graph has an edge u -> v when an output of u is connected to an input of v that v's
model structure declares as a direct dependency of one of its outputs. Its topological order is the order in
which outputs are refreshed at a communication point (and the Gauss-Seidel stepping order); a cycle in it is
an algebraic loop and is reported with its variables. Instances without feedthrough come first.

Each communication point: set every input of an instance in one ``fmi2SetReal`` call and read every output it
owns in one ``fmi2GetReal`` call, through preallocated ctypes arrays (no per-step allocation).
"""
from __future__ import annotations

import ctypes
import time as _time
from dataclasses import dataclass, field

from fmpy.fmi1 import FMICallException

from .fmi import STATUS, FmuError, Instance
from .system import System, SystemConfigError

__all__ = ["run", "RunResult", "order_instances"]


@dataclass
class RunResult:
    success: bool
    message: str
    t_end: float               # last communication point reached [s]
    steps: int
    wall_s: float              # the whole run: instantiation, initialization, steps [s]
    error: FmuError | None = None
    init_s: float = 0.0        # of which instantiation and initialization (an FMU's first import included) [s]
    outputs: dict = field(default_factory=dict)   # file kind -> path


def order_instances(system: System):
    """Topological order of the instances by feedthrough connections; SystemConfigError on an algebraic loop."""
    infos = system._infos
    feeds = {}
    for n, info in infos.items():
        s = set()
        for u in info.md.outputs:
            s.update(d.name for d in u.dependencies)
        feeds[n] = s
    edges = {n: set() for n in system.instances}
    why = {}
    for c in system.connections:
        a, av = c.src.split(".", 1)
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

    # a reversed depth-first post-order: every instance after those feeding it directly; where the edges leave
    # the order open, instances keep their declaration order (hence the visits in reverse declaration order)
    for n in reversed(list(system.instances)):
        visit(n, [n])
    order.reverse()
    return order


class _Slot:
    """One instance in the loop: its FMU, what it reads and writes, preallocated arrays."""

    def __init__(self, inst: Instance, m: int):
        self.inst, self.m = inst, m
        self.fmu = inst.fmu
        self.in_vr, self.in_src, self.in_fac, self.in_off, self.in_sig = [], [], [], [], []
        self.out_vr, self.rec_vr = [], []
        self.bool_vr, self.bool_slot = [], []
        self.last = None                         # the input values last set (None: set them at the next chance)

    def freeze(self):
        # the raw ctypes functions (FMPy's wrappers add ~3 us a call); statuses are checked by the caller
        dll = self.fmu.dll
        self.c_set, self.c_get, self.c_getb, self.c_step = (dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2GetBoolean,
                                                          dll.fmi2DoStep)
        self.comp = self.fmu.component
        n = len(self.in_vr)
        self.c_in_vr = (ctypes.c_uint * n)(*self.in_vr)
        self.c_in_val = (ctypes.c_double * n)()
        self.n_in = n
        k = len(self.out_vr)
        self.c_out_vr = (ctypes.c_uint * k)(*self.out_vr)
        self.c_out_val = (ctypes.c_double * k)()
        self.n_out = k
        r = len(self.rec_vr)
        self.c_rec_vr = (ctypes.c_uint * r)(*self.rec_vr)
        self.c_rec_val = (ctypes.c_double * r)()
        self.n_rec = r
        b = len(self.bool_vr)
        self.c_b_vr = (ctypes.c_uint * b)(*self.bool_vr)
        self.c_b_val = (ctypes.c_int * b)()
        self.n_b = b
        self.plain = all(f == 1.0 and o == 0.0 for f, o in zip(self.in_fac, self.in_off)) and \
            all(s is None for s in self.in_sig)
        if self.plain and n:
            import operator
            g = operator.itemgetter(*self.in_src)
            self.pick = (lambda v: (g(v),)) if n == 1 else g


def run(system: System, writers=(), progress=None) -> RunResult:
    """Run ``system``; each writer gets ``open(names)``, ``row(values)`` per recorded point, ``close()``;
    ``progress(t, t_end, wall_s)`` is called about every 0.2 s of wall time.

    On an FMU failure or Ctrl-C the run stops at the last good communication point, the writers are
    closed (so the files hold everything up to then) and the result says which instance failed, when, why.
    """
    system.validate()
    order = order_instances(system)
    h, t0 = system.step, system.start_time
    n_steps = int(round((system.stop_time - t0) / h))
    every = int(round(system.output_interval / h))
    insts, slots = {}, {}
    values = []                                  # the value store: one float per (instance, output) slot
    index = {}                                   # "inst.var" -> slot in values
    t_wall0 = _time.perf_counter()
    res = RunResult(False, "", t0, 0, 0.0)
    k = 0
    opened = []
    cur = [None]                                 # the slot being called (to name it when a call fails)
    try:
        for n in order:
            spec = system.instances[n]
            inst = Instance(system._infos[n], n)
            insts[n] = inst
            inst.time = t0
            inst.call("fmi2SetupExperiment", inst.fmu.setupExperiment, startTime=t0, stopTime=system.stop_time)
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
            for var, val in spec.parameters.items():
                inst.set(var, val)
        # value store for every output that is connected or recorded
        rec = system.record or [f"{n}.{v.name}" for n in order for v in system._infos[n].md.modelVariables
                                if v.causality == "output"]
        connected = {c.src for c in system.connections}
        needed = connected | set(rec)
        for n in order:
            sl = _Slot(insts[n], system.instances[n].step_multiple)
            outs = [v for v in system._infos[n].md.modelVariables
                    if f"{n}.{v.name}" in needed and v.causality == "output"]
            # Real outputs used by connections are read after every step; the rest only when recording
            conn = [v for v in outs if v.type == "Real" and f"{n}.{v.name}" in connected]
            rest = [v for v in outs if v not in conn]
            sl.out_start = len(values)          # this instance's connected outputs are values[out_start:out_end]
            for v in conn:
                index[f"{n}.{v.name}"] = len(values)
                values.append(0.0)
                sl.out_vr.append(v.valueReference)
            sl.out_end = len(values)
            sl.rec_start = len(values)
            for v in [v for v in rest if v.type == "Real"]:
                index[f"{n}.{v.name}"] = len(values)
                values.append(0.0)
                sl.rec_vr.append(v.valueReference)
            sl.rec_end = len(values)
            for v in [v for v in rest if v.type != "Real"]:
                index[f"{n}.{v.name}"] = len(values)
                values.append(0.0)
                sl.bool_vr.append(v.valueReference)
                sl.bool_slot.append(index[f"{n}.{v.name}"])
            sl.feed = any(u.dependencies for u in system._infos[n].md.outputs)
            slots[n] = sl
        for c in system.connections:
            b, bv = c.dst.split(".", 1)
            sl = slots[b]
            sl.in_vr.append(system._infos[b].var(bv).valueReference)
            sl.in_src.append(index[c.src])
            sl.in_fac.append(c.factor)
            sl.in_off.append(c.offset)
            sl.in_sig.append(None)
        constants = [s for s in system.signals if s.kind == "constant"]
        for s in system.signals:
            if s.kind == "constant":
                continue
            b, bv = s.dst.split(".", 1)
            sl = slots[b]
            sl.in_vr.append(system._infos[b].var(bv).valueReference)
            sl.in_src.append(None)
            sl.in_fac.append(1.0)
            sl.in_off.append(0.0)
            sl.in_sig.append(s)
        for sl in slots.values():
            sl.freeze()
        events = sorted(system.events, key=lambda e: e.time)
        ev_steps = [(int(round((e.time - t0) / h)), e) for e in events]
        ei = 0
        rec_cols = []
        for r in rec:
            if r in index:
                rec_cols.append(("v", index[r]))
            else:
                rec_cols.append(("get", r))
        seq = [slots[n] for n in order]

        def set_inputs(sl, t):
            if not sl.n_in:
                return
            cur[0] = sl
            if sl.plain:
                new = sl.pick(values)
            else:
                new = tuple(sl.in_fac[j] * (s.value(t) if s is not None else values[sl.in_src[j]]) + sl.in_off[j]
                            for j, s in enumerate(sl.in_sig))
            if new == sl.last:                   # unchanged: an FMU input keeps its value until set
                return
            sl.c_in_val[:] = sl.last = new
            st = sl.c_set(sl.comp, sl.c_in_vr, sl.n_in, sl.c_in_val)
            if st > 1:
                raise FMICallException("fmi2SetReal", st)

        def get_outputs(sl):
            """The outputs other instances read (after every step)."""
            if sl.n_out:
                cur[0] = sl
                st = sl.c_get(sl.comp, sl.c_out_vr, sl.n_out, sl.c_out_val)
                if st > 1:
                    raise FMICallException("fmi2GetReal", st)
                values[sl.out_start:sl.out_end] = sl.c_out_val[:]

        def get_recorded(sl):
            """The outputs only recorded (at output points)."""
            cur[0] = sl
            if sl.n_rec:
                st = sl.c_get(sl.comp, sl.c_rec_vr, sl.n_rec, sl.c_rec_val)
                if st > 1:
                    raise FMICallException("fmi2GetReal", st)
                values[sl.rec_start:sl.rec_end] = sl.c_rec_val[:]
            if sl.n_b:
                st = sl.c_getb(sl.comp, sl.c_b_vr, sl.n_b, sl.c_b_val)
                if st > 1:
                    raise FMICallException("fmi2GetBoolean", st)
                for j, s in enumerate(sl.bool_slot):
                    values[s] = float(sl.c_b_val[j])

        def apply_events(kk):
            nonlocal ei
            hit = False
            while ei < len(ev_steps) and ev_steps[ei][0] <= kk:
                e = ev_steps[ei][1]
                n, var = e.dst.split(".", 1)
                insts[n].set(var, e.value)
                slots[n].last = None             # set this instance's inputs again at the next chance
                ei += 1
                hit = True
            return hit

        # initialization: inputs (events at t0 included) set in initialization mode, in topological order
        for s in constants:
            n, var = s.dst.split(".", 1)
            insts[n].set(var, s.args["value"])
        apply_events(0)
        for sl in seq:
            sl.inst.time = t0
            set_inputs(sl, t0)
        for sl in seq:
            sl.inst.call("fmi2ExitInitializationMode", sl.fmu.exitInitializationMode)
        # propagate outputs through the connections before the first step (feedthrough ones in order first)
        for sl in seq:
            if sl.feed:
                set_inputs(sl, t0)
                get_outputs(sl)
        for sl in seq:
            if not sl.feed:
                set_inputs(sl, t0)
            get_outputs(sl)

        res.init_s = _time.perf_counter() - t_wall0
        names = ["time"] + rec
        for w in writers:
            w.open(names)
            opened.append(w)

        import operator
        plain_rec = all(kind == "v" for kind, _ in rec_cols)
        pick_rec = operator.itemgetter(*[x for _, x in rec_cols]) if plain_rec and len(rec_cols) > 1 else None
        to_read = [sl for sl in seq if sl.n_rec or sl.n_b]

        def record(t, kk=0):
            for sl in to_read:
                if kk % sl.m == 0:                 # a slow instance's outputs held between its steps
                    get_recorded(sl)
            if pick_rec is not None:
                row = (t, *pick_rec(values))
            else:
                row = [t] + [float(values[x]) if kind == "v" else
                             float(insts[x.split(".", 1)[0]].get(x.split(".", 1)[1])) for kind, x in rec_cols]
            for w in writers:
                w.row(row)

        record(t0)
        gs = system.algorithm == "gauss-seidel"
        pos = {sl.inst.name: i for i, sl in enumerate(seq)}
        for sl in seq:
            sl.gs_refresh = False
        for i, sl in enumerate(seq):
            # after a Gauss-Seidel pass a feedthrough instance's outputs are already those of t + h unless one
            # of its inputs comes from a time-varying signal, a later or slower instance
            srcs = [c.src.split(".", 1)[0] for c in system.connections if c.dst.split(".", 1)[0] == sl.inst.name]
            sl.gs_refresh = sl.feed and (any(x is not None for x in sl.in_sig) or sl.m > 1 or
                                         any(pos[a] >= i or slots[a].m > 1 or slots[a].gs_refresh
                                             for a in srcs))
        t_prog = [t_wall0]

        def tick(k):
            """The progress callback, about every 0.2 s of wall time (checked every 256 steps)."""
            now = _time.perf_counter()
            if now - t_prog[0] > 0.2:
                progress(t0 + (k + 1) * h, system.stop_time, now - t_wall0)
                t_prog[0] = now

        def step_done(k):
            """Bookkeeping after step k: the time reached, the recorded point, the progress callback."""
            res.t_end = t0 + (k + 1) * h
            res.steps = k + 1
            if (k + 1) % every == 0:
                record(res.t_end, k + 1)
            if progress is not None and (k & 255) == 0:
                tick(k)

        def fast_loop(plan, n_steps, done):
            """The common case (single rate, Gauss-Seidel, no time events, inputs only from connections): the
            same pass as the general loop below with everything bound to locals; ``done[0]``: steps completed.
            An instance's inputs are set only when they changed (FMI: an input keeps its value until set)."""
            for k in range(n_steps):
                t = t0 + k * h
                for sl, cset, cstep, cget, comp, ivr, nin, ival, pick, ovr, nout, oval, a, b in plan:
                    cur[0] = sl
                    if nin:
                        new = pick(values)
                        if new != sl.last:
                            ival[:] = sl.last = new
                            st = cset(comp, ivr, nin, ival)
                            if st > 1:
                                raise FMICallException("fmi2SetReal", st)
                    st = cstep(comp, t, h, 1)
                    if st > 1:
                        raise FMICallException("fmi2DoStep", st)
                    if nout:
                        st = cget(comp, ovr, nout, oval)
                        if st > 1:
                            raise FMICallException("fmi2GetReal", st)
                        values[a:b] = oval[:]
                done[0] = k + 1
                if not (k + 1) % every:
                    record(t0 + (k + 1) * h, k + 1)
                if progress is not None and not k & 255:
                    tick(k)

        fast = gs and not ev_steps and all(sl.m == 1 and not sl.gs_refresh and sl.plain for sl in seq)
        if fast:
            plan = [(sl, sl.c_set, sl.c_step, sl.c_get, sl.comp, sl.c_in_vr, sl.n_in, sl.c_in_val,
                     sl.pick if sl.n_in else None, sl.c_out_vr, sl.n_out, sl.c_out_val, sl.out_start, sl.out_end)
                    for sl in seq]
            done = [0]
            try:
                fast_loop(plan, n_steps, done)
            finally:                          # also on a failure: the steps completed before it
                res.steps = done[0]
                res.t_end = t0 + done[0] * h
            n_steps = 0                       # done: skip the general loop
        for k in range(n_steps):
            t = t0 + k * h
            t1 = t0 + (k + 1) * h
            if gs:
                # in order: each instance takes the newest outputs of those before it (at t + h)
                for sl in seq:
                    if k % sl.m == 0:
                        sl.inst.time = t
                        set_inputs(sl, t)
                        cur[0] = sl
                        st = sl.c_step(sl.comp, t, sl.m * h, 1)
                        if st > 1:
                            raise FMICallException("fmi2DoStep", st)
                    if (k + 1) % sl.m == 0:     # a slow instance's outputs appear at the end of its step
                        get_outputs(sl)
                # time events at t + h act before the outputs at t + h are refreshed
                hit = ei < len(ev_steps) and apply_events(k + 1)
                # feedthrough outputs at t + h from the inputs at t + h
                for sl in seq:
                    if (sl.gs_refresh or (hit and sl.feed)) and (k + 1) % sl.m == 0:
                        set_inputs(sl, t1)
                        get_outputs(sl)
            else:
                # all due instances step from the outputs at t (their inputs were set at the last point)
                for sl in seq:
                    if k % sl.m == 0:
                        sl.inst.time = t
                        cur[0] = sl
                        st = sl.c_step(sl.comp, t, sl.m * h, 1)
                        if st > 1:
                            raise FMICallException("fmi2DoStep", st)
                for sl in seq:
                    if (k + 1) % sl.m == 0:     # a slow instance's outputs appear at the end of its step
                        get_outputs(sl)
                if ei < len(ev_steps):
                    apply_events(k + 1)
                # inputs for the next step: first the feedthrough instances in topological order (their outputs
                # at t + h follow), then the others, which then see those refreshed outputs
                for sl in seq:
                    if sl.feed and (k + 1) % sl.m == 0:
                        set_inputs(sl, t1)
                        get_outputs(sl)
                for sl in seq:
                    if not sl.feed and (k + 1) % sl.m == 0:
                        set_inputs(sl, t1)
            step_done(k)
        res.success = True
        res.message = f"reached t = {res.t_end:g} s in {res.steps} steps"
    except FmuError as e:
        res.error = e
        res.message = str(e)
    except FMICallException as e:
        # raised by a call in the loop: cur[0] is the instance that was called, at the start of step res.steps
        inst = cur[0].inst
        inst.time = t0 + res.steps * h
        res.error = FmuError(inst.name, e.function, inst.time, STATUS[e.status] if 0 <= e.status < 6 else e.status,
                             inst.log)
        res.message = str(res.error)
    except KeyboardInterrupt:
        res.message = f"interrupted by the user at t = {res.t_end:g} s; results up to then are written"
    finally:
        for w in opened:
            w.close()
        for inst in insts.values():
            if res.success:
                try:
                    inst.fmu.terminate()
                except Exception:
                    pass
            inst.free()
        res.wall_s = _time.perf_counter() - t_wall0
    return res
