"""``drillsim validate``: build the FMUs, run every shipped scenario that has a reference trace through the
master, and compare with ``tests/reference/`` using the tolerances in ``tests/reference/tolerances.toml``.
Every failure names the scenario, the signal, the time and the error."""
from __future__ import annotations

from pathlib import Path

from fmu_build.build import DEFAULT_DIR

from .compare import compare
from .master import run
from .reference_traces import REFERENCE_DIR, REFERENCE_SCENARIOS
from .results import CsvWriter, read_csv
from .runner import ensure_fmus, system_for
from .scenario import load

__all__ = ["validate_all"]


def validate_all(out="out/validate", build_dir=DEFAULT_DIR, names=None, layout="rig", log=print):
    """Return {scenario: [failure strings]} (empty lists when everything passes)."""
    ensure_fmus(build_dir, log)
    out = Path(out)
    report = {}
    for name in names or REFERENCE_SCENARIOS():
        sc = load(name)
        system = system_for(sc, layout=layout, build_dir=build_dir)
        csv = out / f"{name}.csv"
        r = run(system, writers=[CsvWriter(csv)])
        if not r.success:
            report[name] = [f"run failed: {r.message}"]
        else:
            res = read_csv(csv)
            report[name] = [str(f) for f in compare(res, read_csv(REFERENCE_DIR / f"{name}.csv"),
                                                   w_ref=sc.params.w_ref, windows=sc.windows)]
        log(f"{name:28s} {'ok' if not report[name] else 'FAILED'}  ({r.wall_s:.2f} s wall, "
            f"{(system.stop_time - system.start_time) / r.wall_s:.0f}x real time)")
        for f in report[name]:
            log(f"    {name}: {f}")
    return report
