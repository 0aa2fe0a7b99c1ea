"""The co-simulation master on ``fmpy.fmi2.FMU2Slave``: a validated :class:`~cosim.core.system.System` is compiled
once into a :class:`~cosim.core.plan.Plan`, its instances are initialized, and the plan's loop
(:data:`~cosim.core.loops.LOOPS`) steps them; every recorded point goes to the writers.

Each communication point: an instance's inputs are set in one ``fmi2SetReal`` call (only when one changed), it
steps in one ``fmi2DoStep``, and its connected outputs are read in one ``fmi2GetReal``, on the raw ctypes
functions with preallocated arrays; recorded-only outputs are read at output points.

On an FMU failure or Ctrl-C the run stops at the last good communication point, the writers are closed (the
files hold everything up to then) and the result says which instance failed, when and what it logged.
"""
from __future__ import annotations

import operator
import time as _time
from dataclasses import dataclass, field

from .fmi import STATUS, FmuError, Instance
from .loops import LOOPS, CallFailed
from .plan import Plan, compile_plan, order_instances
from .system import System

__all__ = ["run", "RunResult", "Execution", "order_instances"]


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


class Execution:
    """One run of a plan: the instances, the value store, the writers. The loops call its methods."""

    def __init__(self, plan: Plan, infos: dict, system: System, writers=(), progress=None):
        self.plan, self.infos, self.system = plan, infos, system
        self.writers, self.progress = list(writers), progress
        self.values = [0.0] * plan.n_values
        self.instances = {}
        self.steps = 0
        self.event_pos = 0
        self.t_wall0 = self.t_progress = _time.perf_counter()

    # --- calls the loops make -------------------------------------------------------------------------------
    def set_inputs(self, sl, t):
        """Set an instance's inputs at time t when one of them changed (FMI: an input keeps its value)."""
        if not sl.n_in:
            return
        if sl.pick is not None:
            new = sl.pick(self.values)
        else:
            values = self.values
            new = tuple(sl.in_fac[j] * (s(t) if s is not None else values[sl.in_src[j]]) + sl.in_off[j]
                        for j, s in enumerate(sl.in_sig))
        if new == sl.last:
            return
        sl.c_in_val[:] = sl.last = new
        st = sl.c_set(sl.comp, sl.c_in_vr, sl.n_in, sl.c_in_val)
        if st > 1:
            raise CallFailed(sl, "fmi2SetReal", st)

    def get_outputs(self, sl):
        """The outputs other instances read (after every step)."""
        if sl.n_out:
            st = sl.c_get(sl.comp, sl.c_out_vr, sl.n_out, sl.c_out_val)
            if st > 1:
                raise CallFailed(sl, "fmi2GetReal", st)
            self.values[sl.out_start:sl.out_end] = sl.c_out_val[:]

    def get_recorded(self, sl):
        """The outputs that are only recorded (at output points)."""
        if sl.n_rec:
            st = sl.c_get(sl.comp, sl.c_rec_vr, sl.n_rec, sl.c_rec_val)
            if st > 1:
                raise CallFailed(sl, "fmi2GetReal", st)
            self.values[sl.rec_start:sl.rec_end] = sl.c_rec_val[:]
        if sl.n_b:
            st = sl.c_getb(sl.comp, sl.c_b_vr, sl.n_b, sl.c_b_val)
            if st > 1:
                raise CallFailed(sl, "fmi2GetBoolean", st)
            for j, pos in enumerate(sl.bool_pos):
                self.values[pos] = float(sl.c_b_val[j])

    def apply_events(self, k):
        """Apply the time events due at step k; True when any was."""
        events, hit = self.plan.events, False
        while self.event_pos < len(events) and events[self.event_pos][0] <= k:
            e = events[self.event_pos][1]
            n, var = e.dst.split(".", 1)
            self.instances[n].set(var, e.value)
            self.plan.slot(n).last = None         # set this instance's inputs again at the next chance
            self.event_pos += 1
            hit = True
        return hit

    def record(self, t, k=0):
        """One recorded point at time t (step k); replaced by a closure over its locals once initialized."""
        raise RuntimeError("record() before initialize()")

    def tick(self, k):
        """The progress callback, about every 0.2 s of wall time (the loops ask every 256 steps)."""
        now = _time.perf_counter()
        if now - self.t_progress > 0.2:
            self.progress(self.plan.t0 + (k + 1) * self.plan.h, self.plan.stop_time, now - self.t_wall0)
            self.t_progress = now

    # --- the phases of a run ------------------------------------------------------------------------------
    def instantiate(self):
        """Instantiate in order, set up the experiment, enter initialization, set the parameter values."""
        t0 = self.plan.t0
        for sl in self.plan.slots:
            inst = Instance(self.infos[sl.name], sl.name)
            self.instances[sl.name] = inst
            inst.time = t0
            inst.call("fmi2SetupExperiment", inst.fmu.setupExperiment, startTime=t0, stopTime=self.plan.stop_time)
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode)
            for var, val in self.system.instances[sl.name].parameters.items():
                inst.set(var, val)
            sl.bind(inst)

    def initialize(self):
        """Constant signals and events at t0 in initialization mode, every input at t0, exit initialization, then
        the outputs through the connections before the first step (feedthrough instances first, in order)."""
        plan, t0 = self.plan, self.plan.t0
        for s in plan.constants:
            n, var = s.dst.split(".", 1)
            self.instances[n].set(var, s.args["value"])
        self.apply_events(0)
        for sl in plan.slots:
            self.set_inputs(sl, t0)
        for sl in plan.slots:
            sl.inst.call("fmi2ExitInitializationMode", sl.inst.fmu.exitInitializationMode)
        for sl in plan.slots:
            if sl.feed:
                self.set_inputs(sl, t0)
                self.get_outputs(sl)
        for sl in plan.slots:
            if not sl.feed:
                self.set_inputs(sl, t0)
            self.get_outputs(sl)
        self._prepare_record()

    def _prepare_record(self):
        """Bind :meth:`record` to a closure: the recorded point runs every output interval, so its lookups are
        resolved once here. A slow instance's recorded outputs are read at its own steps and held between."""
        plan, values, writers, get_recorded = self.plan, self.values, self.writers, self.get_recorded
        to_read = [sl for sl in plan.slots if sl.n_rec or sl.n_b]
        if all(kind == "v" for kind, _ in plan.record_cols):
            pos = [p for _, p in plan.record_cols]
            if len(pos) > 1:
                pick = operator.itemgetter(*pos)
            else:
                pick = (lambda v: (v[pos[0]],)) if pos else (lambda v: ())
        else:
            def pick(values):
                return [float(values[x]) if kind == "v" else float(self.instances[x.split(".", 1)[0]].get(
                    x.split(".", 1)[1])) for kind, x in plan.record_cols]

        def record(t, k=0):
            for sl in to_read:
                if k % sl.m == 0:
                    get_recorded(sl)
            row = (t, *pick(values))
            for w in writers:
                w.row(row)
        self.record = record

    def terminate(self, success):
        for inst in self.instances.values():
            if success:
                try:
                    inst.fmu.terminate()
                except Exception:
                    pass
            inst.free()


def run(system: System, writers=(), progress=None) -> RunResult:
    """Run ``system``; each writer gets ``open(names)``, ``row(values)`` per recorded point, ``close()``;
    ``progress(t, t_end, wall_s)`` is called about every 0.2 s of wall time. Raises SystemConfigError (every
    problem at once) before anything runs; everything after that is in the result."""
    infos = system.validate()
    plan = compile_plan(system, infos)
    x = Execution(plan, infos, system, writers, progress)
    res = RunResult(False, "", plan.t0, 0, 0.0)
    opened = []
    try:
        x.instantiate()
        x.initialize()
        res.init_s = _time.perf_counter() - x.t_wall0
        for w in x.writers:
            w.open(["time"] + plan.record)
            opened.append(w)
        x.record(plan.t0)
        try:
            LOOPS[plan.loop](x)
        finally:
            res.steps, res.t_end = x.steps, plan.t0 + x.steps * plan.h
        res.success = True
        res.message = f"reached t = {res.t_end:g} s in {res.steps} steps"
    except FmuError as e:
        res.error, res.message = e, str(e)
    except CallFailed as e:
        inst = e.slot.inst
        inst.time = plan.t0 + res.steps * plan.h
        res.error = FmuError(inst.name, e.function, inst.time, STATUS[e.status] if 0 <= e.status < 6 else e.status,
                             inst.log)
        res.message = str(res.error)
    except KeyboardInterrupt:
        res.message = f"interrupted by the user at t = {res.t_end:g} s; results up to then are written"
    finally:
        for w in opened:
            w.close()
        x.terminate(res.success)
        res.wall_s = _time.perf_counter() - x.t_wall0
    return res
