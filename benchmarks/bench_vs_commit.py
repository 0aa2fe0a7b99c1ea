"""Benchmark this tree's master against another commit's, side by side in one run.

    .venv/bin/python benchmarks/bench_vs_commit.py OTHER_TREE [--rounds 5] [--hour]

OTHER_TREE is a checkout of the commit to compare with (``git worktree add /tmp/prev <commit>``). Each
measurement runs in its own process, alternating between the two trees round by round (a slow spell of a shared
machine then hits both alike); each keeps its best. Measured, per tree, with that tree's own FMUs:

1. the two-FMU loop (SpeedController <-> DCMotor), 20000 steps of 1 ms, per step [us]: constant set-point
   (the loop settles) and ramped set-point (every input changes every step);
2. the 40 s paper scenario bit_torque_15s (rig layout) at 10 ms, and at 1 ms recorded every 10 ms [s wall]:
   best of three runs in one process, and the first run of a fresh process (the FMUs' start-up cold);
3. with ``--hour``: ``drillsim run`` of one simulated hour of the baseline at 10 ms vs 6 minutes, peak RSS [MB]
   (CSV, MAT, summary, plots: the whole command).
Nothing is asserted; the figures go to docs/performance.md as ranges.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

# run inside the child: import the tree's master whichever layout it has (flat cosim/ or cosim/core/)
_PRELUDE = """
import os, sys, time
sys.path.insert(0, {tree!r})
try:
    from cosim.core.master import run
    from cosim.core.system import Component, Connection, Signal, System
    from cosim.rig.runner import system_for
    from cosim.rig.scenario import load
except ImportError:
    from cosim.master import run
    from cosim.system import Component, Connection, Signal, System
    from cosim.runner import system_for
    from cosim.scenario import load
from pathlib import Path
d = Path({fmus!r})
"""

_LOOP = """
n, H = 20000, 1e-3
sp = Signal("pi.u_s", "ramp", {{"t0": 0.0, "t1": n * H, "v0": 0.0, "v1": 2.0}}) if {ramp} else \\
    Signal("pi.u_s", "constant", {{"value": 2.0}})
def once(n):
    s = System({{"pi": Component("pi", d / "SpeedController.fmu"), "m": Component("m", d / "DCMotor.fmu")}},
               [Connection("pi.y", "m.v"), Connection("m.i", "pi.u_m", factor=0.01)],
               [sp], record=["m.i"], step=H, stop_time=n * H, output_interval=n * H)
    r = run(s)
    assert r.success, r.message
    return r.wall_s - r.init_s
once(500)
print("RESULT", min(once(n) for _ in range(2)) / n * 1e6, flush=True)
os._exit(0)
"""

_PAPER = """
sc = load("bit_torque_15s")
sc.output_interval = 1e-2
s = system_for(sc, step={h}, build_dir=d)
walls = [run(s).wall_s for _ in range(3)]
print("RESULT", min(walls), flush=True)
os._exit(0)
"""


# the first run in a fresh process: FMU start-up (imports in the FMUs' Python, instantiation) included cold
_PAPER_COLD = """
sc = load("bit_torque_15s")
sc.output_interval = 1e-2
s = system_for(sc, step={h}, build_dir=d)
print("RESULT", run(s).wall_s, flush=True)
os._exit(0)
"""


def _child(tree, fmus, body, **kw):
    code = _PRELUDE.format(tree=str(tree), fmus=str(fmus)) + body.format(**kw)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=tree)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT"):
            return float(line.split()[1])
    raise RuntimeError(f"{tree}: {p.stderr[-800:]}")


def _build(tree, dest):
    code = f"import sys; sys.path.insert(0, {str(tree)!r}); from fmu_build.build import build_all; build_all({str(dest)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=tree)


def _rss_run(tree, fmus, stop, out):
    """Peak RSS [MB] of `drillsim run` for the baseline lengthened to ``stop`` seconds (GNU time's max RSS)."""
    src = next(p for rel in ("cosim/rig/scenarios/baseline.toml", "cosim/scenarios/baseline.toml")
               if (p := Path(tree) / rel).exists())
    text = src.read_text().replace("stop_time = 40.0", f"stop_time = {stop!r}")
    f = Path(out) / f"baseline_{int(stop)}.toml"
    f.write_text(text.replace('name = "baseline"', f'name = "baseline_{int(stop)}"'))
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); sys.argv = ['drillsim', 'run', {str(f)!r}, '--out', "
            f"{str(out)!r}, '--build-dir', {str(fmus)!r}]; from cosim.cli import entry; entry()")
    p = subprocess.run(["/usr/bin/time", "-f", "MAXRSS %M", sys.executable, "-c", code], capture_output=True,
                       text=True, timeout=1800, cwd=tree)
    line = [x for x in p.stderr.splitlines() if x.startswith("MAXRSS")]
    if p.returncode != 0 or not line:
        raise RuntimeError(f"{tree}: drillsim run failed: {p.stderr[-800:]}")
    return int(line[-1].split()[1]) / 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("other", help="a checkout of the commit to compare with")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--hour", action="store_true")
    ap.add_argument("--only", default=None, help="run only the cases whose name contains this text")
    a = ap.parse_args()
    trees = {"this tree": HERE, "other": Path(a.other).resolve()}
    tmp = Path(tempfile.mkdtemp(prefix="drillsim_bench_"))
    fmus = {k: tmp / f"fmus_{i}" for i, k in enumerate(trees)}
    for k, t in trees.items():
        _build(t, fmus[k])
    cases = {"2-FMU loop, constant set-point [us/step]": (_LOOP, {"ramp": False}),
             "2-FMU loop, ramped set-point [us/step]": (_LOOP, {"ramp": True}),
             "bit_torque_15s, 10 ms [s wall]": (_PAPER, {"h": 1e-2}),
             "bit_torque_15s, 1 ms, recorded every 10 ms [s wall]": (_PAPER, {"h": 1e-3}),
             "bit_torque_15s, 10 ms, first run of a process [s wall]": (_PAPER_COLD, {"h": 1e-2}),
             "bit_torque_15s, 1 ms, rec. 10 ms, first run of a process [s wall]": (_PAPER_COLD, {"h": 1e-3})}
    if a.only:
        cases = {c: v for c, v in cases.items() if a.only in c}
    best = {(c, k): [] for c in cases for k in trees}
    for rnd in range(a.rounds):
        for c, (body, kw) in cases.items():
            for k, t in (trees.items() if rnd % 2 == 0 else reversed(trees.items())):
                best[(c, k)].append(_child(t, fmus[k], body, **kw))
    print(f"side by side, {a.rounds} rounds, alternating; best and median per tree:")
    for c in cases:
        mine, other = sorted(best[(c, "this tree")]), sorted(best[(c, "other")])
        print(f"  {c:52s} this tree {mine[0]:8.3f} (median {mine[len(mine) // 2]:8.3f})   other {other[0]:8.3f} "
              f"(median {other[len(other) // 2]:8.3f})   ratio of bests {mine[0] / other[0]:5.2f}")
    if a.hour:
        for k, t in trees.items():
            out = tmp / f"run_{k.replace(' ', '_')}"
            out.mkdir()
            short, long_ = _rss_run(t, fmus[k], 360.0, out), _rss_run(t, fmus[k], 3600.0, out)
            print(f"  drillsim run peak RSS, {k}: 6 min {short:.1f} MB, 1 hour {long_:.1f} MB")


if __name__ == "__main__":
    main()
