"""ecos' cost per step with our Python FMUs under two load conditions, side by side in one run.

    .venv/bin/python benchmarks/bench_ecos_load.py [--rounds 4] [--steps 20000] [--burners 2]

The two-FMU loop of benchmarks/bench_master.py (SpeedController <-> DCMotor, 1 ms) in ecos (ecospy,
in-process), each measurement in its own process, alternating round by round between
- "as is": the machine as it is (the 1-minute load average is printed with each figure), and
- "busy": with ``--burners`` CPU-bound processes of our own running beside it.
ecos' worker threads hand the Python interpreter lock back and forth with pythonfmu's calls, so its per-step
cost depends on how busy the machine is: the wake-up latency of the thread waiting for the lock is the figure.
Our master and a plain FMPy loop are measured the same way for comparison. Nothing is asserted.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_master as b  # noqa: E402


def _burn(stop):
    x = 0
    while not stop.is_set():
        for _ in range(100000):
            x += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--burners", type=int, default=2)
    a = ap.parse_args()
    d = ROOT / "build" / "bench_fmus"
    b.build_all(d)
    tools = {"ecos (ecospy, in-process)": "ecos", "drillsim master": "ours", "plain FMPy loop": "plain_fmpy"}
    res = {(t, c): [] for t in tools for c in ("as is", "busy")}
    for rnd in range(a.rounds):
        for cond in (("as is", "busy") if rnd % 2 == 0 else ("busy", "as is")):
            stop = multiprocessing.Event()
            burners = [multiprocessing.Process(target=_burn, args=(stop,)) for _ in
                       range(a.burners if cond == "busy" else 0)]
            for p in burners:
                p.start()
            for t, f in tools.items():
                us = b._in_subprocess(f, d, a.steps)
                res[(t, cond)].append((us, os.getloadavg()[0]))
            stop.set()
            for p in burners:
                p.join()
    print(f"two-FMU loop, {a.steps} steps of 1 ms, {a.rounds} rounds alternating; per step [us] (1-min load)")
    for t in tools:
        for cond in ("as is", "busy"):
            vals = [x for x in res[(t, cond)] if isinstance(x[0], float)]
            shown = ", ".join(f"{us:.1f} ({load:.1f})" for us, load in vals)
            extra = f" +{a.burners} burners" if cond == "busy" else ""
            print(f"  {t:28s} {cond}{extra}: " + (f"{min(v for v, _ in vals):.1f}-{max(v for v, _ in vals):.1f}"
                                                   f"   [{shown}]" if vals else f"FAILED {res[(t, cond)]}"))


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)   # skip pythonfmu's interpreter-teardown crash (see cosim/core/fmi.py)
