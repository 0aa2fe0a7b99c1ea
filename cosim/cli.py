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


def _cmd_list(a):
    from .scenario import list_scenarios, load
    for n in list_scenarios():
        print(f"{n:28s} {load(n).title}")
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


if __name__ == "__main__":
    sys.exit(main())
