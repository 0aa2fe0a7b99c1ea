"""``drillsim run``: scenario file -> system -> master -> result files (CSV, MAT, JSON summary) -> plots.

Data flows one way: the master writes files; the summary and the plots read them.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path


import numpy as np

from fmu_build.build import DEFAULT_DIR, FMU_NAMES
from fmu_build.physics import metrics

from . import results as res
from .master import run
from .scenario import Scenario, load
from .system import from_scenario, parse_system

__all__ = ["run_scenario", "system_for", "summarize", "ensure_fmus"]


def _timing(r, system):
    """Real-time factor of the run, and its split: loading/initializing the FMUs [s], the steps' factor."""
    span, steps = r.t_end - system.start_time, r.wall_s - r.init_s
    return {"real_time_factor": span / r.wall_s if r.wall_s else None, "init_s": round(r.init_s, 3),
            "steps_real_time_factor": span / steps if steps > 0 else None}


def ensure_fmus(build_dir=DEFAULT_DIR, log=print):
    """Build our FMUs into ``build_dir`` when any is missing or older than the sources."""
    from fmu_build.build import HERE, build_all
    build_dir = Path(build_dir)
    newest = max(p.stat().st_mtime for p in HERE.rglob("*.py"))
    missing = [n for n in FMU_NAMES if not (build_dir / f"{n}.fmu").exists()
               or (build_dir / f"{n}.fmu").stat().st_mtime < newest]
    if missing:
        log(f"building FMUs {missing} into {build_dir}")
        build_all(build_dir, names=missing)


# largest communication steps at which the coupling study (docs/coupling.md) found each cut stable [s]
STABLE_STEP = {("rig", "jacobi"): 1e-2, ("rig", "gauss-seidel"): 1e-2, ("rig_pi", "jacobi"): 1e-3,
               ("rig_pi", "gauss-seidel"): 1e-3, ("components", "jacobi"): 2.5e-4,
               ("components", "gauss-seidel"): 2e-3}


def stability_warning(layout, algorithm, step):
    """A sentence when the coupling study found this layout unstable at this step, else None."""
    lim = STABLE_STEP.get((layout, algorithm))
    if lim is not None and step > lim * (1 + 1e-9):
        return (f"layout {layout!r} with {algorithm} was unstable above {lim:g} s in the coupling study "
                f"(docs/coupling.md); step {step:g} s will likely diverge")
    return None


def system_for(sc: Scenario, layout=None, algorithm=None, step=None, build_dir=DEFAULT_DIR, step_multiples=None):
    if sc.system is not None:
        s = parse_system(sc.system, sc.stop_time, step or sc.step, sc.output_interval, build_dir,
                         base=Path(sc.source).parent)
        if algorithm:
            s.algorithm = algorithm
        for n, m in (step_multiples or {}).items():
            s.instances[n].step_multiple = m
        return s
    s = from_scenario(sc, layout or sc.layout, algorithm or sc.algorithm, step, build_dir, step_multiples)
    if step and not math.isclose(round(s.output_interval / step) * step, s.output_interval, rel_tol=1e-9):
        s.output_interval = max(1, math.ceil(s.output_interval / step - 1e-9)) * step   # record every step or so
    return s


class _Progress:
    """A one-line progress bar on stderr, shown once a run is longer than ~2 s."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.shown = stream, False

    def __call__(self, t, t_end, wall):
        frac = t / t_end if t_end else 1.0
        eta = wall / max(frac, 1e-9) * (1 - frac)
        if not self.shown and (wall < 0.5 or wall + eta < 2.0):
            return
        self.shown = True
        n = int(30 * frac)
        self.stream.write(f"\r  [{'#' * n}{'.' * (30 - n)}] t = {t:8.3f} / {t_end:g} s  {t / max(wall, 1e-9):6.1f}x "
                          f"real time  ETA {eta:5.1f} s")
        self.stream.flush()

    def done(self):
        if self.shown:
            self.stream.write("\n")


def summarize(csv_path, sc: Scenario, result, system):
    """Stick-slip metrics per scenario window from the result file (read back: the master holds no history)."""
    d = res.read_csv(csv_path)
    t = d["time"]
    wb_key = next((k for k in d if k.endswith(".w_bit")), None)
    out = {"scenario": sc.name, "success": result.success, "message": result.message, "t_end": result.t_end,
           "steps": result.steps, "wall_s": round(result.wall_s, 3),
           **_timing(result, system),
           "algorithm": system.algorithm, "step": system.step,
           "instances": {n: {"fmu": str(i.fmu), "step_multiple": i.step_multiple} for n, i in system.instances.items()},
           "failed_instance": result.error.instance if result.error else None,
           "failed_at": result.error.time if result.error else None,
           "log": [m for _, _, m in result.error.log][-10:] if result.error else []}
    wt_key = next((k for k in d if k.endswith(".w_td")), None)
    if wt_key is not None and t.size > 2:
        late = t > min(1.0, t[-1] / 2)
        dev = float(np.nanmax(np.abs(d[wt_key][late] - sc.params.w_ref))) if late.any() else 0.0
        out["diverged"] = bool(not np.isfinite(dev) or dev > 1.0)   # the top drive left w_ref +- 1 rad/s
    if wb_key is not None and t.size > 2:
        w_ref = sc.params.w_ref
        wb = d[wb_key]
        out["onset"] = metrics.onset_time(t, wb, w_ref)
        out["windows"] = {k: metrics.window_metrics(t, wb, w_ref, a, b) for k, (a, b) in sc.windows.items()
                          if b <= t[-1] + 1e-9}
    return out


def run_scenario(name_or_path, out="out", layout=None, algorithm=None, step=None, build_dir=DEFAULT_DIR,
                 plots=True, log=print, progress=True, step_multiples=None, output_interval=None, record=None):
    """Run a scenario (or an SSP archive / unpacked SSP folder) through the master; write <out>/<name>.csv,
    .mat, _summary.json and the PNG pair. ``output_interval`` [s] (a whole multiple of the step) and ``record``
    (``instance.variable`` names) replace the scenario's."""
    p = Path(str(name_or_path))
    if p.suffix == ".ssp" or (p.is_dir() and (p / "SystemStructure.ssd").exists()):
        return _run_ssp(p, out, step, algorithm, plots, progress)
    sc = load(name_or_path)
    if sc.system is None:
        ensure_fmus(build_dir, log)
    system = system_for(sc, layout, algorithm, step, build_dir, step_multiples)
    if output_interval is not None:
        system.output_interval = float(output_interval)
    if record:
        system.record = list(record)
    stem = Path(out) / sc.name
    r, csv_path = _run_to_files(system, stem, progress)
    summary = summarize(csv_path, sc, r, system)
    r.outputs["summary"] = res.write_summary(Path(f"{stem}_summary.json"), summary)
    if plots:
        from .plotting import plot_pair
        d = res.read_csv(csv_path)
        r.outputs["plots"] = plot_pair(d, stem, title=f"{sc.name} ({system.algorithm}, h = {system.step:g} s): "
                                                      f"{sc.title}", windows=_windows(d, system))
    return r, summary


def _run_to_files(system, stem, progress):
    """Run with the CSV and MAT writers (and the progress bar); return (result, csv path)."""
    csv_path, mat_path = Path(f"{stem}.csv"), Path(f"{stem}.mat")
    bar = _Progress() if progress else None
    r = run(system, writers=[res.CsvWriter(csv_path), res.MatWriter(mat_path)], progress=bar)
    if bar:
        bar.done()
    r.outputs = {"csv": csv_path, "mat": mat_path}
    return r, csv_path


def _run_ssp(path, out, step, algorithm, plots, progress):
    from .ssp import import_ssp
    system = import_ssp(path, step=step)
    if algorithm:
        system.algorithm = algorithm
    stem = Path(out) / path.stem
    r, csv_path = _run_to_files(system, stem, progress)
    summary = {"ssp": str(path), "success": r.success, "message": r.message, "t_end": r.t_end, "steps": r.steps,
               "wall_s": round(r.wall_s, 3), "algorithm": system.algorithm, "step": system.step,
               **_timing(r, system)}
    r.outputs["summary"] = res.write_summary(Path(f"{stem}_summary.json"), summary)
    if plots:
        from .plotting import plot_pair
        try:
            r.outputs["plots"] = plot_pair(res.read_csv(csv_path), stem, title=path.name)
        except KeyError:
            pass                       # not our rig: no paper figure pair to draw
    return r, summary


def _windows(d, system):
    key = next((k for k in ("bit.active", "bit.tau") if k in d), None)
    if key is None:
        return [(a, b) for a, b in system.bit_windows]
    from .plotting import on_windows
    return on_windows(d["time"], d[key])
