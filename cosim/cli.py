"""The ``drillsim`` command line. Each subcommand is defined next to the function it calls."""
from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _cmd_report(a):
    from .paper import report
    C, _, _ = report(a.out, n_phases=a.phases, with_sensitivity=not a.no_sensitivity)
    bad = [c for c in C if not c.holds]
    print(f"\nwrote {a.out}/report.md: {len(C) - len(bad)}/{len(C)} claims hold")
    for c in bad:
        print(f"  NOT reproduced: {c.id}: {c.claim}: {c.ours}")
    return 0


def _cmd_build(a):
    from fmu_build.build import build_all, FMU_NAMES
    from .fmu_docs import write_variable_table
    paths = build_all(a.dest, names=a.names or FMU_NAMES)
    for p in paths:
        print(f"built {p}")
    if a.docs:
        print(f"wrote {write_variable_table(paths, a.docs)}")
    return 0


def _cmd_host_env(a):
    from .hostenv import shell_exports
    print(shell_exports())
    return 0


def _cmd_run(a):
    from .runner import run_scenario
    mult = {}
    for spec in a.multiple or []:
        name, _, m = spec.partition("=")
        if not m.isdigit():
            raise ValueError(f"--multiple must be INSTANCE=M with M a whole number >= 1, got {spec!r}")
        mult[name] = int(m)
    from .runner import stability_warning
    from .scenario import load
    from pathlib import Path
    if Path(a.scenario).suffix != ".ssp" and not Path(a.scenario).is_dir():
        sc = load(a.scenario)
        if sc.system is None:
            w = stability_warning(a.layout or sc.layout, a.algorithm or sc.algorithm, a.step or sc.step)
            if w:
                print(f"drillsim run: warning: {w}", file=sys.stderr)
    record = [x.strip() for x in a.record.split(",") if x.strip()] if a.record else None
    r, summary = run_scenario(a.scenario, out=a.out, layout=a.layout, algorithm=a.algorithm, step=a.step,
                              build_dir=a.build_dir, plots=not a.no_plot, step_multiples=mult,
                              output_interval=a.output_interval, record=record)
    if summary.get("diverged"):
        print("drillsim run: warning: the top-drive speed left w_ref +- 1 rad/s: the co-simulation diverged "
              "(smaller step, or another layout; docs/coupling.md)", file=sys.stderr)
    rt = summary.get("real_time_factor")
    srt = summary.get("steps_real_time_factor")
    if rt:
        print(f"{summary.get('scenario') or summary.get('ssp')}: {r.message} ({r.wall_s:.2f} s wall, {rt:.0f}x real "
              f"time" + (f"; {r.init_s:.2f} s of it loading and initializing the FMUs, the steps {srt:.0f}x)"
                         if srt else ")"))
    else:
        print(r.message)
    if "onset" in summary:
        print(f"  onset {summary['onset']:.3f} s")
    for k, w in summary.get("windows", {}).items():
        print(f"  {k:12s} [{w['t0']:g}, {w['t1']:g}] s: severity {w['severity']:.3f}, stick fraction "
              f"{w['stick_fraction']:.2f}, period {w['period']:.3f} s, stick-slip {w['stick_slip']}")
    for kind, p in r.outputs.items():
        for q in (p if isinstance(p, list) else [p]):
            print(f"  wrote {q}")
    if not r.success:
        print(f"drillsim run: {r.message}", file=sys.stderr)
        return 1
    return 0


def _cmd_plot(a):
    from pathlib import Path
    from .plotting import plot_pair
    from .results import read_csv
    d = read_csv(a.result)
    stem = Path(a.result).with_suffix("")
    for p in plot_pair(d, a.out or stem, title=Path(a.result).stem):
        print(f"wrote {p}")
    return 0


def _cmd_validate(a):
    from .validate import validate_all
    rep = validate_all(a.out, a.build_dir, a.scenarios or None, a.layout)
    bad = {k: v for k, v in rep.items() if v}
    print(f"{len(rep) - len(bad)}/{len(rep)} scenarios match their reference traces")
    return 1 if bad else 0


def _cmd_coupling(a):
    from .coupling import coupling_study
    coupling_study(a.out, a.build_dir)
    print(f"wrote {a.out}/coupling.md, {a.out}/coupling.png")
    return 0


def _cmd_modelica(a):
    from .modelica import write_paper_record
    print(f"wrote {write_paper_record()}")
    return 0


def _cmd_crosscheck(a):
    from pathlib import Path
    from fmu_build.build import FMU_NAMES
    from .crosscheck import write_crosscheck
    from .runner import ensure_fmus
    ensure_fmus(a.build_dir)
    for d in write_crosscheck(a.root, {n: Path(a.build_dir) / f"{n}.fmu" for n in FMU_NAMES}):
        print(f"wrote {d}")
    return 0


def _cmd_export_ssp(a):
    from .runner import ensure_fmus, system_for
    from .scenario import load
    from .ssp import export_ssp
    sc = load(a.scenario)
    ensure_fmus(a.build_dir)
    s = system_for(sc, layout=a.layout, step=a.step, build_dir=a.build_dir)
    print(f"wrote {export_ssp(s, a.out, name=sc.name, proxyfmu=a.proxyfmu)}")
    return 0


def _cmd_list(a):
    from pathlib import Path
    from fmu_build.build import FMU_NAMES, DEFAULT_DIR
    from .scenario import list_scenarios, load
    print("scenarios:")
    for n in list_scenarios():
        print(f"  {n:28s} {load(n).title}")
    print(f"FMUs (drillsim build -> {DEFAULT_DIR}):")
    for n in FMU_NAMES:
        p = Path(DEFAULT_DIR) / f"{n}.fmu"
        print(f"  {n:28s} {'built' if p.exists() else 'not built'}")
    return 0


def _cmd_reference(a):
    from .reference_traces import regenerate
    for p in regenerate(a.dir, names=a.scenarios or None, rtol=a.rtol):
        print(f"wrote {p}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="drillsim", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("report", help="run the paper's scenarios and studies at physics level; write report.md, "
                                      "CSV and PNG")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--phases", type=int, default=60, help="phases of the phase sweep (0: skip)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the element-damping sensitivity study")
    p.set_defaults(fn=_cmd_report)
    p = sub.add_parser("build", help="build the FMUs with pythonfmu")
    p.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    p.add_argument("--dest", default="build/fmus", help="output folder (default: build/fmus, git-ignored)")
    p.add_argument("--docs", default=None, help="also write the variable table (markdown) to this file")
    p.set_defaults(fn=_cmd_build)
    p = sub.add_parser("host-env", help="print the environment a C/C++ host needs to run our pythonfmu FMUs")
    p.set_defaults(fn=_cmd_host_env)
    p = sub.add_parser("run", help="run a scenario through the co-simulation master")
    p.add_argument("scenario", help="shipped scenario name, a .toml file, an .ssp archive or an unpacked SSP folder")
    p.add_argument("--layout", choices=("rig", "rig_pi", "components"), default=None,
                   help="how the rig is cut into FMUs (default: the scenario's, else rig)")
    p.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default=None)
    p.add_argument("--step", type=float, default=None, help="base communication step [s]")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--build-dir", default="build/fmus", help="where our FMUs are (built if missing)")
    p.add_argument("--multiple", action="append", metavar="INSTANCE=M",
                   help="step INSTANCE every M base steps (repeatable)")
    p.add_argument("--output-interval", type=float, metavar="DT",
                   help="record every DT seconds (a whole multiple of the step; default: the scenario's)")
    p.add_argument("--record", metavar="NAMES",
                   help="comma-separated instance.variable names to record (default: the layout's set)")
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(fn=_cmd_run)
    p = sub.add_parser("plot", help="replot a result CSV (the paper's figure pairs) without rerunning")
    p.add_argument("result")
    p.add_argument("--out", default=None, help="output prefix (default: next to the CSV)")
    p.set_defaults(fn=_cmd_plot)
    p = sub.add_parser("validate", help="build the FMUs, run every scenario with a reference trace through the "
                                        "master and compare (exit code 1 on any failure)")
    p.add_argument("scenarios", nargs="*")
    p.add_argument("--out", default="out/validate")
    p.add_argument("--build-dir", default="build/fmus")
    p.add_argument("--layout", default="rig", choices=("rig", "rig_pi", "components"))
    p.set_defaults(fn=_cmd_validate)
    p = sub.add_parser("coupling", help="coupling study: layouts x algorithms x steps vs the reference")
    p.add_argument("--out", default="docs")
    p.add_argument("--build-dir", default="build/fmus")
    p.set_defaults(fn=_cmd_coupling)
    p = sub.add_parser("modelica", help="regenerate modelica/DrillString/Parameters/Paper.mo from the paper set")
    p.set_defaults(fn=_cmd_modelica)
    p = sub.add_parser("crosscheck", help="write FMI cross-check folders (FMU, _in.csv, _ref.csv, _ref.opt)")
    p.add_argument("root", help="folder to write fmus/2.0/cs/<platform>/drillsim/<version>/<Model>/ into")
    p.add_argument("--build-dir", default="build/fmus")
    p.set_defaults(fn=_cmd_crosscheck)
    p = sub.add_parser("export-ssp", help="write a scenario's system as an SSP 1.0 archive (with the FMUs)")
    p.add_argument("scenario")
    p.add_argument("out")
    p.add_argument("--layout", default=None, choices=("rig", "rig_pi", "components"))
    p.add_argument("--step", type=float, default=None)
    p.add_argument("--build-dir", default="build/fmus")
    p.add_argument("--proxyfmu", action="store_true", help="sources as proxyfmu:// (ecos: one process per instance)")
    p.set_defaults(fn=_cmd_export_ssp)
    p = sub.add_parser("list", help="list the shipped scenarios")
    p.set_defaults(fn=_cmd_list)
    p = sub.add_parser("reference", help="regenerate the reference traces (tight-tolerance stiff solver)")
    p.add_argument("scenarios", nargs="*", help="scenario names (default: all with a reference)")
    p.add_argument("--dir", default="tests/reference")
    p.add_argument("--rtol", type=float, default=1e-10)
    p.set_defaults(fn=_cmd_reference)
    a = ap.parse_args(argv)
    try:
        return a.fn(a)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as e:
        print(f"drillsim {a.cmd}: error: {e}", file=sys.stderr)
        return 2


def entry():
    """Console-script entry point. Once pythonfmu FMUs ran in this process, leave without the interpreter's
    final teardown: pythonfmu 0.7's library can corrupt the heap there (NTNU-IHB/PythonFMU#228) after all
    results are written, which would turn a good run into an abort."""
    rc = main()
    if "cosim.fmi" in sys.modules:
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc or 0)
    sys.exit(rc)


if __name__ == "__main__":
    entry()
