"""The master's stepping loops, one function each, registered by name in :data:`LOOPS`. Each takes the running
:class:`~cosim.core.master.Execution` and binds what it uses to locals on entry (Python looks locals up fastest);
``done`` counts the steps completed, and is handed back even when a call fails or the user interrupts.

Time is ``t0 + k * h`` from the integer k. Multi-rate: an instance with step multiple m steps at k = 0, m, 2m, ...
over [t, t + m h]; its inputs are sampled at the start of its step and its outputs read at the end (held in
between for the others).
"""
from __future__ import annotations

from .ecco import fit

__all__ = ["LOOPS", "CallFailed", "Interrupted", "fast_loop", "gauss_seidel_loop", "jacobi_loop", "ecco_loop"]


class Interrupted(Exception):
    """A signal asked the run to stop (seen between two steps)."""

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


class CallFailed(Exception):
    """An FMI call in a loop returned fmi2Discard or worse: which slot, which function, which status."""

    def __init__(self, slot, function, status):
        super().__init__(function)
        self.slot, self.function, self.status = slot, function, status


def fast_loop(x):
    """The common case: single rate, Gauss-Seidel, no time events, inputs only from plain connections. The same
    pass as :func:`gauss_seidel_loop` with every attribute bound to a local. An instance's inputs are set only
    when they changed (FMI: an input keeps its value until it is set). Long for a reason: everything per step
    is inline (a helper call per instance and step would cost more than the raw FMI call)."""
    plan, values, record, tick = x.plan, x.values, x.record, x.tick
    t0, h, every, progress, stop = plan.t0, plan.h, plan.every, x.progress, x.stop
    rows = [(sl, sl.c_set, sl.c_step, sl.c_get, sl.comp, sl.c_in_vr, sl.n_in, sl.c_in_val, sl.pick, sl.c_out_vr,
             sl.n_out, sl.c_out_val, sl.out_start, sl.out_end) for sl in plan.slots]
    done = 0
    try:
        for k in range(plan.n_steps):
            t = t0 + k * h
            for sl, cset, cstep, cget, comp, ivr, nin, ival, pick, ovr, nout, oval, a, b in rows:
                if nin:
                    new = pick(values)
                    if new != sl.last:
                        ival[:] = sl.last = new
                        st = cset(comp, ivr, nin, ival)
                        if st > 1:
                            raise CallFailed(sl, "fmi2SetReal", st)
                st = cstep(comp, t, h, 1)
                if st > 1:
                    raise CallFailed(sl, "fmi2DoStep", st)
                if nout:
                    st = cget(comp, ovr, nout, oval)
                    if st > 1:
                        raise CallFailed(sl, "fmi2GetReal", st)
                    values[a:b] = oval[:]
            done = k + 1
            if not done % every:
                record(t0 + done * h, done)
            if not k & 255:
                if stop[0]:
                    raise Interrupted(stop[0])
                if progress is not None:
                    tick(k)
    finally:
        x.steps = done


def gauss_seidel_loop(x):
    """In order, each instance takes the newest outputs of those before it (at t + h); time events at t + h act
    before the outputs at t + h are refreshed; then the feedthrough instances that need it refresh their
    outputs from the inputs at t + h."""
    plan, seq, set_inputs, get_outputs = x.plan, x.plan.slots, x.set_inputs, x.get_outputs
    t0, h, every, progress, record, tick = plan.t0, plan.h, plan.every, x.progress, x.record, x.tick
    stop, bonds = x.stop, bool(x.accounts)
    pending = bool(plan.events)
    done = 0
    try:
        for k in range(plan.n_steps):
            t, t1 = t0 + k * h, t0 + (k + 1) * h
            for sl in seq:
                if k % sl.m == 0:
                    set_inputs(sl, t)
                    st = sl.c_step(sl.comp, t, sl.m * h, 1)
                    if st > 1:
                        raise CallFailed(sl, "fmi2DoStep", st)
                if (k + 1) % sl.m == 0:       # a slow instance's outputs appear at the end of its step
                    get_outputs(sl)
            if bonds:
                x.account(h, h)
            hit = pending and x.apply_events(k + 1)
            pending = x.event_pos < len(plan.events)
            for sl in seq:
                if (sl.gs_refresh or (hit and sl.feed)) and (k + 1) % sl.m == 0:
                    set_inputs(sl, t1)
                    get_outputs(sl)
            done = k + 1
            if not done % every:
                record(t1, done)
            if not k & 255:
                if stop[0]:
                    raise Interrupted(stop[0])
                if progress is not None:
                    tick(k)
    finally:
        x.steps = done


def jacobi_loop(x):
    """All due instances step from the outputs at t (their inputs were set at the last point); then the inputs
    for the next step: first the feedthrough instances in order (their outputs at t + h follow), then the
    others, which see those refreshed outputs."""
    plan, seq, set_inputs, get_outputs = x.plan, x.plan.slots, x.set_inputs, x.get_outputs
    t0, h, every, progress, record, tick = plan.t0, plan.h, plan.every, x.progress, x.record, x.tick
    stop, bonds = x.stop, bool(x.accounts)
    done = 0
    try:
        for k in range(plan.n_steps):
            t, t1 = t0 + k * h, t0 + (k + 1) * h
            for sl in seq:
                if k % sl.m == 0:
                    st = sl.c_step(sl.comp, t, sl.m * h, 1)
                    if st > 1:
                        raise CallFailed(sl, "fmi2DoStep", st)
            for sl in seq:
                if (k + 1) % sl.m == 0:
                    get_outputs(sl)
            if bonds:
                x.account(h, h)
            if x.event_pos < len(plan.events):
                x.apply_events(k + 1)
            for sl in seq:
                if sl.feed and (k + 1) % sl.m == 0:
                    set_inputs(sl, t1)
                    get_outputs(sl)
            for sl in seq:
                if not sl.feed and (k + 1) % sl.m == 0:
                    set_inputs(sl, t1)
            done = k + 1
            if not done % every:
                record(t1, done)
            if not k & 255:
                if stop[0]:
                    raise Interrupted(stop[0])
                if progress is not None:
                    tick(k)
    finally:
        x.steps = done


def ecco_loop(x):
    """Energy-conservation-based step control (cosim.core.ecco): one Gauss-Seidel pass per step, as
    :func:`gauss_seidel_loop` with every step multiple 1, at a step that the controller sets after each step
    from the bonds' energy residuals. Time is ``t0 + K q`` with K a whole number of quanta q = h_min; a step is
    cut to land on the next output point, time event or the stop time."""
    plan, seq, set_inputs, get_outputs = x.plan, x.plan.slots, x.set_inputs, x.get_outputs
    t0, q, every, progress, record, tick = plan.t0, plan.h, plan.every, x.progress, x.record, x.tick
    stop, accounts, end = x.stop, x.accounts, plan.n_steps
    ctl = type(plan.ecco)(**{k: getattr(plan.ecco, k) for k in plan.ecco.__dataclass_fields__})
    n = ctl.start()                          # the step the controller asks for, in quanta
    units, events, at_h = ctl.units, plan.events, plan.index["ecco.h"]
    K = done = 0
    h_sum, h_lo, h_hi = 0.0, float("inf"), 0.0
    interp = plan.ecco.record == "interpolate"
    if interp:
        last, due = x.point(t0, 0), every          # the row at t0, the next output point (quanta)
    try:
        while K < end:
            goal = end if interp else min((K // every + 1) * every, end)
            if x.event_pos < len(events):
                goal = min(goal, max(events[x.event_pos][0], K + 1))
            m = fit(units, n, goal - K)
            t, h = t0 + K * q, m * q
            for sl in seq:
                set_inputs(sl, t)
                st = sl.c_step(sl.comp, t, h, 1)
                if st > 1:
                    raise CallFailed(sl, "fmi2DoStep", st)
                get_outputs(sl)
            K += m
            x.units = K
            x.account(h, h)
            n = ctl.next(n, ctl.error(accounts))
            x.values[at_h] = n * q
            if plan.energy_correction:
                x.correct(n * q)
            hit = x.event_pos < len(events) and x.apply_events(K)
            t1 = t0 + K * q
            for sl in seq:
                if sl.gs_refresh or (hit and sl.feed):
                    set_inputs(sl, t1)
                    get_outputs(sl)
            done += 1
            h_sum, h_lo, h_hi = h_sum + h, min(h_lo, h), max(h_hi, h)
            if interp:
                now = x.point(t1, K)
                while due <= K:
                    x.emit(last, now, t0 + due * q)
                    due += every
                last = now
            elif not K % every:
                record(t1, K)
            if not done & 255:
                if stop[0]:
                    raise Interrupted(stop[0])
                if progress is not None:
                    tick(K - 1)
    finally:
        x.steps = done
        x.step_stats = {"steps": done, "mean_step": h_sum / done if done else 0.0, "min_step": h_lo if done else 0.0,
                        "max_step": h_hi}


LOOPS = {"fast": fast_loop, "gauss-seidel": gauss_seidel_loop, "jacobi": jacobi_loop, "ecco": ecco_loop}
