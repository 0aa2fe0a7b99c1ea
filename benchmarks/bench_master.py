"""Benchmark: the master's overhead per communication step, and the paper scenario end to end.

    .venv/bin/python benchmarks/bench_master.py [--steps 20000] [--rounds 3] [--hour]

1. A two-FMU feedback system (SpeedController <-> DCMotor, both ours, cheap to step) run N steps by
   - our master (cosim.core.master.run),
   - a plain FMPy FMU2Slave loop (FMPy's wrappers, one call per variable group),
   - the same loop on the raw ctypes functions (the floor for a Python master),
   - libcosim (libcosimpy, fixed-step algorithm, in-process),
   - ecos (ecospy, in-process),
   with a constant set-point (the loop settles: our master then stops setting inputs that did not change),
   and ours and the raw loop again with the set-point ramped over the run (every input changes every step;
   ours then takes its general path, with the ramp as an external signal).
   Prints microseconds per step and the ratio to our master. The FMUs' own cost is in every figure.
2. The 40 s paper scenario (bit_torque_15s, layout rig: DrillingRig + BitTorqueController) at 1 ms and at the
   default step, as real-time factor (the whole run: the FMUs' start-up included; the very first run of this
   process starts them cold, later ones find their Python modules loaded).
3. With --hour: one simulated hour of the baseline at the default step, RSS before and after (results
   streamed to CSV, not held).
Numbers go in the README; nothing here is asserted.
"""
from __future__ import annotations

import argparse
import ctypes
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu_build.build import build_all  # noqa: E402

from cosim.core.fmi import Instance, load_fmu  # noqa: E402
from cosim.core.master import run  # noqa: E402
from cosim.core.results import CsvWriter  # noqa: E402
from cosim.rig.runner import system_for  # noqa: E402
from cosim.rig.scenario import load  # noqa: E402
from cosim.core.system import Component as SysInst, Connection, Signal, System  # noqa: E402

H = 1e-3


def rss_mb():
    import resource
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 1e6


def ours(d, n, ramp=False):
    """Our master on the loop; ``ramp``: the set-point ramps over the run, so inputs change every step (the
    constant set-point loop settles, and our master then stops setting inputs that did not change)."""
    sp = Signal("pi.u_s", "ramp", {"t0": 0.0, "t1": n * H, "v0": 0.0, "v1": 2.0}) if ramp else \
        Signal("pi.u_s", "constant", {"value": 2.0})
    s = System({"pi": SysInst("pi", d / "SpeedController.fmu"), "m": SysInst("m", d / "DCMotor.fmu")},
               [Connection("pi.y", "m.v"), Connection("m.i", "pi.u_m", factor=0.01)],
               [sp], record=["m.i"], step=H, stop_time=n * H, output_interval=n * H)
    r = run(s)
    assert r.success, r.message
    return r.wall_s


def ours_ramp(d, n):
    return ours(d, n, ramp=True)


def _start(i):
    i.call("s", i.fmu.setupExperiment, startTime=0.0)
    i.call("e", i.fmu.enterInitializationMode)
    i.call("x", i.fmu.exitInitializationMode)
    return i


def plain_fmpy_ramp(d, n):
    return plain_fmpy(d, n, raw=True, ramp=True)


def plain_fmpy(d, n, raw=False, ramp=False):
    pi = _start(Instance(load_fmu(d / "SpeedController.fmu"), "pi_p"))
    m = _start(Instance(load_fmu(d / "DCMotor.fmu"), "m_p"))
    P, M = pi.fmu, m.fmu
    y, um, us = pi.vr("y"), pi.vr("u_m"), pi.vr("u_s")
    v, i_ = m.vr("v"), m.vr("i")
    P.setReal([us], [2.0])
    t0 = time.perf_counter()
    if not raw:
        for k in range(n):
            t = k * H
            M.setReal([v], P.getReal([y]))
            P.setReal([um], [0.01 * M.getReal([i_])[0]])
            P.doStep(t, H)
            M.doStep(t, H)
    else:
        dp, dm, cp, cm = P.dll, M.dll, P.component, M.component
        vy, vv, vum, vi = ((ctypes.c_uint * 1)(x) for x in (y, v, um, i_))
        a, b = (ctypes.c_double * 1)(), (ctypes.c_double * 1)()
        vus, c = (ctypes.c_uint * 1)(us), (ctypes.c_double * 1)()
        for k in range(n):
            t = k * H
            if ramp:                        # the same set-point ramp as ours_ramp, set every step
                c[0] = 2.0 * t / (n * H)
                dp.fmi2SetReal(cp, vus, 1, c)
            dp.fmi2GetReal(cp, vy, 1, a)
            dm.fmi2SetReal(cm, vv, 1, a)
            dm.fmi2GetReal(cm, vi, 1, b)
            b[0] *= 0.01
            dp.fmi2SetReal(cp, vum, 1, b)
            dp.fmi2DoStep(cp, t, H, 1)
            dm.fmi2DoStep(cm, t, H, 1)
    w = time.perf_counter() - t0
    pi.free()
    m.free()
    return w


def libcosim(d, n):
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))   # libcosimpy takes nanoseconds
    ip = ex.add_local_slave(CosimLocalSlave(fmu_path=str(d / "SpeedController.fmu"), instance_name="pi"))
    im = ex.add_local_slave(CosimLocalSlave(fmu_path=str(d / "DCMotor.fmu"), instance_name="m"))
    vr = {(s, v.name.decode()): v.reference for s in (ip, im) for v in ex.slave_variables(s)}
    ex.connect_real_variables(ip, vr[(ip, "y")], im, vr[(im, "v")])
    ex.connect_real_variables(im, vr[(im, "i")], ip, vr[(ip, "u_m")])
    ex.real_initial_value(ip, vr[(ip, "u_s")], 2.0)
    t0 = time.perf_counter()
    ok = ex.simulate_until(target_time=int(round(n * H * 1e9)))
    w = time.perf_counter() - t0
    reached = ex.status().current_time * 1e-9
    if not ok or abs(reached - n * H) > H / 2:     # a run that stopped early must not pose as a fast one
        raise RuntimeError(f"libcosim stopped at t = {reached} s of {n * H} s")
    return w


def ecos(d, n):
    import glob
    for lib in sorted(glob.glob(str(Path(sys.prefix) / "lib" / "libtbb*.so*"))):
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
        except OSError:
            pass
    from ecospy import EcosSimulation, EcosSimulationStructure
    ss = EcosSimulationStructure()
    ss.add_model("pi", str(d / "SpeedController.fmu"))
    ss.add_model("m", str(d / "DCMotor.fmu"))
    ss.make_real_connection("pi::y", "m::v")
    ss.make_real_connection("m::i", "pi::u_m")
    sim = EcosSimulation(structure=ss, step_size=H)
    sim.init()
    sim.set_real("pi::u_s", 2.0)
    t0 = time.perf_counter()
    sim.step(n)
    w = time.perf_counter() - t0
    reached = sim.get_time()
    sim.terminate()
    if abs(reached - n * H) > H / 2:                 # a run that stopped early must not pose as a fast one
        raise RuntimeError(f"ecos stopped at t = {reached} s of {n * H} s")
    return w


def _in_subprocess(fname, d, n):
    import subprocess
    code = (f"import sys, os; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import bench_master as b; "
            f"from pathlib import Path; d = Path({str(d)!r}); "
            f"f = b.plain_fmpy if {fname!r} == 'raw' else getattr(b, {fname!r}); "
            f"kw = dict(raw=True) if {fname!r} == 'raw' else {{}}; f(d, 500, **kw); "
            f"w = min(f(d, {n}, **kw) for _ in range(2)); print('RESULT', w / {n} * 1e6, flush=True); os._exit(0)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT"):
            return float(line.split()[1])
    return f"exit code {p.returncode}; {(p.stderr or p.stdout).strip().splitlines()[-1:] or ''}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--hour", action="store_true")
    ap.add_argument("--default-step", type=float, default=1e-2)
    ap.add_argument("--rounds", type=int, default=3, help="turns each tool takes in part 1 (best kept)")
    a = ap.parse_args()
    d = ROOT / "build" / "bench_fmus"
    build_all(d)
    n = a.steps
    print(f"1. two-FMU feedback loop (SpeedController <-> DCMotor), {n} steps of {H:g} s")
    rows = [("drillsim master", ours), ("plain FMPy FMU2Slave loop", plain_fmpy),
            ("raw ctypes loop (floor)", lambda d, n: plain_fmpy(d, n, raw=True)), ("libcosim (libcosimpy)", libcosim),
            ("ecos (ecospy, in-process)", ecos),
            ("drillsim, ramped set-point", ours_ramp), ("raw ctypes, ramped set-point", plain_fmpy_ramp)]
    res = {}
    # each tool in its own process: a tool that crashes (libcosim on a second execution in one process with
    # pythonfmu FMUs) must not take the others with it; the tools take turns over --rounds rounds and each keeps
    # its best, so a slow spell of a shared machine hits them alike
    for rnd in range(a.rounds):
        for name, f in rows:
            r = _in_subprocess(f.__name__ if name != "raw ctypes loop (floor)" else "raw", d, n)
            if isinstance(r, str):
                print(f"   (round {rnd + 1}: {name} failed: {r})")
                res.setdefault(name, r)
            elif not isinstance(res.get(name), float) or r < res[name]:
                res[name] = r
    for name, _ in rows:
        if isinstance(res[name], str):
            print(f"   {name:28s} FAILED: {res[name]}")
            res[name] = None
    base = res["drillsim master"]
    for name, us in res.items():
        if us is not None:
            print(f"   {name:28s} {us:7.1f} us/step   ({us / base:5.2f} x drillsim)")
    print("\n2. the 40 s paper scenario bit_torque_15s, layout rig (DrillingRig + BitTorqueController)")
    sc = load("bit_torque_15s")
    for h, oi in ((1e-3, 1e-2), (1e-3, 1e-3), (a.default_step, a.default_step)):
        sc.output_interval = oi
        s = system_for(sc, step=h, build_dir=d)
        walls = [run(s, writers=[CsvWriter(ROOT / "out" / "bench" / f"paper_{h:g}.csv")]).wall_s for _ in range(5)]
        print(f"   step {h:g} s, recorded every {oi:g} s: {min(walls):.2f} s wall (best of 5), "
              f"{40 / min(walls):.0f}x real time; first of the 5: {walls[0]:.2f} s, {40 / walls[0]:.0f}x")
    # the triggered controller measures both speeds: two FMI calls a step more than the timed one
    sc = load("triggered_falling")
    sc.output_interval = 1e-2
    s = system_for(sc, step=1e-3, build_dir=d)
    walls = [run(s, writers=[CsvWriter(ROOT / "out" / "bench" / "paper_trig.csv")]).wall_s for _ in range(5)]
    print(f"   triggered_falling ({sc.stop_time:g} s; the controller reads w_bit and w_td), step 1 ms, recorded every "
          f"0.01 s: {min(walls):.2f} s wall (best of 5), {sc.stop_time / min(walls):.0f}x real time")
    sc = load("bit_torque_15s")
    # multi-rate: the plant at 1 ms, the (timed) bit controller at its natural 10 ms; identical results
    sc.output_interval = 1e-2
    s = system_for(sc, step=1e-3, build_dir=d, step_multiples={"bit": 10})
    walls = [run(s, writers=[CsvWriter(ROOT / "out" / "bench" / "paper_mr.csv")]).wall_s for _ in range(5)]
    print(f"   step 1 ms for the plant, 10 ms for the bit controller, recorded every 0.01 s: {min(walls):.2f} s "
          f"wall (best of 5), {40 / min(walls):.0f}x real time")
    # the same scenario as an SSP in fmpy.ssp (FMPy's own SSP runner), 10 ms
    from cosim.interop.ssp import export_ssp
    sc = load("bit_torque_15s")
    ssp = export_ssp(system_for(sc, build_dir=d), ROOT / "out" / "bench" / "paper.ssp", name="paper")
    import subprocess
    code = ("import os, sys, time; from fmpy.ssp.simulation import simulate_ssp; t0 = time.perf_counter(); "
            f"simulate_ssp({str(ssp)!r}, stop_time=40.0, step_size=0.01); "
            "print('RESULT', time.perf_counter() - t0, flush=True); os._exit(0)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    w = [float(x.split()[1]) for x in p.stdout.splitlines() if x.startswith("RESULT")]
    print(f"   fmpy.ssp (simulate_ssp) on the exported SSP, 10 ms: " +
          (f"{w[0]:.2f} s wall, {40 / w[0]:.0f}x real time" if w else f"FAILED: {p.stderr[-300:]}"))
    if a.hour:
        print("\n3. one simulated hour of the baseline at the default step, results streamed")
        sc = load("baseline")
        sc.stop_time, sc.output_interval = 3600.0, a.default_step
        s = system_for(sc, step=a.default_step, build_dir=d)
        m0 = rss_mb()
        peak = [m0]

        def progress(t, t_end, wall):
            peak.append(rss_mb())

        r = run(s, writers=[CsvWriter(ROOT / "out" / "bench" / "hour.csv")], progress=progress)
        print(f"   {r.message}; {r.wall_s:.1f} s wall; RSS {m0:.1f} MB at start, {max(peak):.1f} MB peak, "
              f"{rss_mb():.1f} MB at the end")


if __name__ == "__main__":
    main()
    import os
    sys.stdout.flush()
    os._exit(0)   # skip pythonfmu's interpreter-teardown crash (see cosim/fmi.py)
