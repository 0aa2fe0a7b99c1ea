"""Coupling study: how the way the rig is cut into FMUs and the communication step change the result.

Layouts (cosim.rig.layouts): ``rig`` (DrillingRig with its speed loop inside + BitTorqueController), ``rig_pi``
(DrillingRig + external SpeedController + BitTorqueController), ``components`` (DrillString + 2 DCMotor +
SpeedController + BitTorqueController); Jacobi and Gauss-Seidel; steps 1e-4 .. 1e-2 s. Each run of the
baseline scenario (20 s: onset and six stick-slip cycles) is compared with the reference trace:
onset error, period error, peak bit speed error, and whether it stays stable at all.

``drillsim coupling --out docs`` writes docs/coupling.md and docs/coupling.png.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fmu_build.physics import metrics

from ..core.master import run
from ..core.system import ALGORITHMS, Bond, Ecco
from ..core.results import MemoryWriter, read_csv
from ..rig.compare import REFERENCE_DIR
from ..rig.fmus import ensure_fmus
from ..rig.layouts import COUPLING_LIMITS, LAYOUTS
from ..rig.runner import system_for
from ..rig.scenario import load

__all__ = ["coupling_study", "STEPS", "write_limits", "METHODS", "energy_study", "component_bonds"]

STEPS = (1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)


def _one(sc, layout, alg, h, build_dir, ref, t_end):
    s = system_for(sc, layout=layout, algorithm=alg, step=h, build_dir=build_dir)
    s.stop_time = t_end
    s.output_interval = max(1, round(1e-3 / h)) * h
    s.record = [r for r in s.record if r.endswith((".w_bit", ".w_td"))]
    mem = MemoryWriter()
    r = run(s, writers=[mem])
    row = {"layout": layout, "algorithm": alg, "step": h, "wall_s": r.wall_s, "ok": r.success}
    d = mem.data()
    t = d["time"]
    w_ref = sc.params.w_ref
    wb = next(v for k, v in d.items() if k.endswith(".w_bit"))
    wt = next(v for k, v in d.items() if k.endswith(".w_td"))
    stable = r.success and np.all(np.isfinite(wt)) and np.max(np.abs(wt[t > 1.0] - w_ref)) < 1.0   # after start-up
    row["stable"] = bool(stable)
    if stable:
        rt, rwb = ref["time"], ref["w_bit"]
        row["onset_err"] = metrics.onset_time(t, wb, w_ref) - metrics.onset_time(rt, rwb, w_ref)
        per, per_ref = metrics.period(t, wb, w_ref, 12, t_end), metrics.period(rt, rwb, w_ref, 12, t_end)
        row["period_err"] = (per - per_ref) / per_ref if math.isfinite(per) else math.nan
        m, mr = t >= 12, rt >= 12
        row["w_bit_max_err"] = float(wb[m].max() - rwb[mr][rt[mr] <= t_end].max())
        row["rtf"] = t_end / r.wall_s
    return row


def component_bonds(system):
    """The power bonds of the ``components`` layout: top-drive motor <-> string top, J1 motor <-> J1."""
    bonds = [Bond("td_motor.tau", "string.tau_td", "string.w_td", "td_motor.w", "top")]
    if "bit_motor" in system.instances:
        bonds.append(Bond("bit_motor.tau", "string.tau_bm", "string.w_bit", "bit_motor.w", "j1"))
    return bonds


# method -> (algorithm, energy correction, ecco settings or None); the step of a row is the fixed step, or ecco's
# largest step
METHODS = {"gauss-seidel": ("gauss-seidel", False, None), "jacobi": ("jacobi", False, None),
           "gs+correction": ("gauss-seidel", True, None), "jacobi+correction": ("jacobi", True, None),
           "ecco": ("ecco", False, {}), "ecco+correction": ("ecco", True, {})}


def _method_system(sc, method, h, build_dir, t_end, ecco=None):
    alg, corr, eco = METHODS[method]
    s = system_for(sc, layout="components", algorithm=alg, step=1e-4 if alg == "ecco" else h, build_dir=build_dir)
    s.stop_time, s.bonds, s.energy_correction = t_end, component_bonds(s), corr
    if eco is not None:
        s.ecco = Ecco(**{"h_max": h, **eco, **(ecco or {})})
        s.output_interval = h
    else:
        s.output_interval = max(1, round(1e-3 / h)) * h
    s.record = [r for r in s.record if r.endswith((".w_bit", ".w_td"))]
    return s


def method_row(sc, method, h, build_dir, ref, t_end, ecco=None):
    """One run of ``components`` with a coupling method (:data:`METHODS`) vs the reference: the coupling
    study's row plus the energy residual and the steps."""
    s = _method_system(sc, method, h, build_dir, t_end, ecco)
    mem = MemoryWriter()
    r = run(s, writers=[mem])
    row = _metrics(sc, mem.data(), r, ref, t_end)
    row.update(layout="components", algorithm=method, step=h, steps=r.steps,
               mean_step=r.step_stats.get("mean_step", h) if r.step_stats else h,
               residual=sum(abs(e["residual_J"]) for e in r.energy.values()),
               abs_residual=sum(e["abs_residual_J"] for e in r.energy.values()),
               received=sum(abs(e["received_J"]) for e in r.energy.values()), **(ecco or {}))
    return row


def _metrics(sc, d, r, ref, t_end):
    row = {"wall_s": r.wall_s, "ok": r.success}
    t = d["time"]
    w_ref = sc.params.w_ref
    wb = next(v for k, v in d.items() if k.endswith(".w_bit"))
    wt = next(v for k, v in d.items() if k.endswith(".w_td"))
    stable = r.success and np.all(np.isfinite(wt)) and np.max(np.abs(wt[t > 1.0] - w_ref)) < 1.0   # after start-up
    row["stable"] = bool(stable)
    if stable:
        rt, rwb = ref["time"], ref["w_bit"]
        row["onset_err"] = metrics.onset_time(t, wb, w_ref) - metrics.onset_time(rt, rwb, w_ref)
        per, per_ref = metrics.period(t, wb, w_ref, 12, t_end), metrics.period(rt, rwb, w_ref, 12, t_end)
        row["period_err"] = (per - per_ref) / per_ref if math.isfinite(per) else math.nan
        m, mr = t >= 12, rt >= 12
        row["w_bit_max_err"] = float(wb[m].max() - rwb[mr][rt[mr] <= t_end].max())
        row["rtf"] = t_end / r.wall_s
    return row


# the energy study's runs: (method, step or ecco's largest step [s], ecco settings)
ENERGY_RUNS = (("gauss-seidel", 1e-3, None), ("gauss-seidel", 2e-3, None), ("gauss-seidel", 2.5e-3, None),
               ("gauss-seidel", 5e-3, None), ("jacobi", 2.5e-4, None), ("jacobi", 5e-4, None),
               ("gs+correction", 1e-3, None), ("gs+correction", 2e-3, None),
               ("jacobi+correction", 2.5e-4, None), ("jacobi+correction", 5e-4, None),
               ("jacobi+correction", 1e-3, None), ("ecco", 2e-3, None), ("ecco", 5e-3, None), ("ecco", 1e-2, None),
               ("ecco", 1e-2, {"atol": 1e-3, "rtol": 1e-3}), ("ecco", 1e-2, {"atol": 1e-5, "rtol": 1e-5}),
               ("ecco+correction", 1e-2, None))


def energy_study(out="docs", build_dir=None, runs=ENERGY_RUNS, t_end=20.0, log=print):
    """Every coupling method (:data:`METHODS`) on ``components`` against the reference: stability, onset and
    period error, energy residual, steps, wall time; plus the fast fixed-step Gauss-Seidel at 2 ms without
    bonds (today's largest stable step, the wall time to beat). Writes ``out``/coupling_energy.md and .png."""
    ensure_fmus(build_dir, log)
    sc = load("baseline")
    ref = read_csv(REFERENCE_DIR / "baseline.csv")
    base = _one(sc, "components", "gauss-seidel", 2e-3, build_dir, ref, t_end)
    base.update(algorithm="gauss-seidel (fast loop, no bonds)", steps=round(t_end / 2e-3), mean_step=2e-3)
    rows = [base]
    log(_fmt(base))
    for method, h, eco in runs:
        rows.append(method_row(sc, method, h, build_dir, ref, t_end, eco))
        log(_fmt(rows[-1]) + f", mean step {rows[-1]['mean_step']:.3g} s, |residual| {rows[-1]['abs_residual']:.3g} J")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_energy(rows, out / "coupling_energy.md", t_end)
    _plot_energy(rows, out / "coupling_energy.png")
    return rows


def _write_energy(rows, path, t_end):
    lines = ["| method | step [s] (ecco: h_max) | tolerances | stable | onset error [s] | period error [1] | "
             "sum abs(dE) [J] | steps | mean step [s] | wall [s] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tol = f"{r['atol']:g}" if "atol" in r else ("1e-4" if r["algorithm"].startswith("ecco") else "")
        res = f"{r['abs_residual']:.3g}" if "abs_residual" in r and r["stable"] else ""
        err = (f"{r['onset_err']:+.2e} | {r['period_err']:+.2e}") if r["stable"] else " | "
        lines.append(f"| {r['algorithm']} | {r['step']:g} | {tol} | {'yes' if r['stable'] else '**no**'} | {err} | "
                     f"{res} | {r['steps']} | {r['mean_step']:.3g} | {r['wall_s']:.2f} |")
    Path(path).write_text(f"Baseline scenario, components layout, 0-{t_end:g} s (`energy_study`).\n\n" +
                          "\n".join(lines) + "\n")


def _plot_energy(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    for r in rows:
        c = "tab:green" if r["stable"] else "tab:red"
        mk = "s" if r["algorithm"].startswith("ecco") else "o"
        ax[0].semilogx(r["mean_step"], r["wall_s"], mk, color=c)
        ax[0].annotate(r["algorithm"].split(" ")[0], (r["mean_step"], r["wall_s"]), fontsize=6)
        if r["stable"]:
            ax[1].loglog(r["mean_step"], max(abs(r["period_err"]), 1e-7), mk, color=c)
            ax[1].annotate(r["algorithm"].split(" ")[0], (r["mean_step"], max(abs(r["period_err"]), 1e-7)),
                           fontsize=6)
    ax[0].axvline(5e-3, ls=":", color="k")
    ax[0].set_xlabel("mean communication step [s]")
    ax[0].set_ylabel("wall time [s] (red: unstable)")
    ax[1].axhline(5e-3, ls=":", color="k")
    ax[1].set_xlabel("mean communication step [s]")
    ax[1].set_ylabel("|period error| [1]")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle("components: coupling methods (squares: ecco); dotted: the goal's 5 ms and 0.5 %", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def coupling_study(out="docs", build_dir=None, steps=STEPS, layouts=tuple(LAYOUTS),
                   algorithms=ALGORITHMS, t_end=20.0, log=print, limits=COUPLING_LIMITS):
    """Run every layout x algorithm x step; write ``out``/coupling.md and .png, and the largest stable step of
    each layout and algorithm to ``limits`` (what ``drillsim run`` warns from)."""
    ensure_fmus(build_dir, log)
    sc = load("baseline")
    ref = read_csv(REFERENCE_DIR / "baseline.csv")
    rows = []
    for layout in layouts:
        for alg in algorithms:
            for h in steps:
                row = _one(sc, layout, alg, h, build_dir, ref, t_end)
                rows.append(row)
                log(_fmt(row))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write(rows, out / "coupling.md", t_end)
    _plot(rows, out / "coupling.png")
    if limits is not None:
        write_limits(rows, limits)
    return rows


def write_limits(rows, path):
    """The largest step at which each layout and algorithm was stable (with every smaller step stable too)."""
    lines = ["# Written by `drillsim coupling` (cosim/studies/coupling.py) from its runs of the baseline, 0-20 s;",
         "# the largest communication step [s] at which each layout and algorithm stayed stable (docs/coupling.md).",
         "[stable_step]"]
    for layout in dict.fromkeys(r["layout"] for r in rows):
        parts = []
        for alg in dict.fromkeys(r["algorithm"] for r in rows):
            ok = None
            for r in sorted((r for r in rows if r["layout"] == layout and r["algorithm"] == alg),
                            key=lambda r: r["step"]):
                if not r["stable"]:
                    break
                ok = r["step"]
            if ok is not None:
                parts.append(f'"{alg}" = {ok!r}')
        lines.append(f"{layout} = {{ {', '.join(parts)} }}")
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def _fmt(r):
    if not r["stable"]:
        return f"{r['layout']:10s} {r['algorithm']:12s} h={r['step']:<7g} UNSTABLE ({r['wall_s']:.1f} s wall)"
    return (f"{r['layout']:10s} {r['algorithm']:12s} h={r['step']:<7g} onset {r['onset_err']:+.2e} s, period "
            f"{r['period_err']:+.2e}, peak w_bit {r['w_bit_max_err']:+.3f} rad/s, {r['rtf']:.0f}x real time")


def _write(rows, path, t_end):
    lines = ["# Coupling study", "",
         f"Baseline scenario, 0-{t_end:g} s, against the reference trace (LSODA, rtol 1e-10). Generated by "
         "`drillsim coupling --out docs`. Errors: onset time [s], mean period in [12, "
         f"{t_end:g}] s [relative], peak bit speed after 12 s [rad/s]; 'unstable' = the top-drive speed left "
         "2 +- 1 rad/s.", "",
         "| layout | algorithm | step [s] | stable | onset error [s] | period error [1] | peak w_bit error [rad/s] "
         "| real-time factor |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["stable"]:
            lines.append(f"| {r['layout']} | {r['algorithm']} | {r['step']:g} | yes | {r['onset_err']:+.2e} | "
                     f"{r['period_err']:+.2e} | {r['w_bit_max_err']:+.3f} | {r['rtf']:.0f} |")
        else:
            lines.append(f"| {r['layout']} | {r['algorithm']} | {r['step']:g} | **no** | | | | |")
    lines += ["", "![coupling](coupling.png)", "",
          "## Reading it, and the default step", "",
          "- `rig` (the speed loop inside DrillingRig, only the J1 torque controller outside) is stable at every "
          "step and its error does not grow with the step: the plant integrates itself (internal step <= 2 ms) "
          "and the bit controller only switches a level. **The shipped scenarios use it with a 10 ms step** "
          "(the fastest here, errors at the reference's own resolution).",
          "- `rig_pi` (the sampled PI outside the plant) is unstable above 1 ms: with the paper's gains the speed "
          "loop crosses over near 120 Hz with ~20 deg of phase margin, and sampling plus the zero-order hold eat "
          "it. Use <= 1 ms, or lower kp (the findings move with kp; see docs/calibration.md).",
          "- `components` (the motor/shaft cut of the Modelica Standard Library) adds a step of delay in the "
          "torque path: Gauss-Seidel is stable to 2 ms, Jacobi only to 0.25 ms. Both converge to the reference "
          "as the step shrinks (first order; tests/test_fmus.py).", ""]
    Path(path).write_text("\n".join(lines))


def _plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    for layout, c in zip(dict.fromkeys(r["layout"] for r in rows), ("tab:blue", "tab:orange", "tab:green", "tab:red")):
        for alg, ls in (("jacobi", "--"), ("gauss-seidel", "-")):
            rr = [r for r in rows if r["layout"] == layout and r["algorithm"] == alg and r["stable"]]
            if not rr:
                continue
            h = [r["step"] for r in rr]
            ax[0].loglog(h, [max(abs(r["onset_err"]), 1e-7) for r in rr], ls, color=c, marker="o", ms=3,
                         label=f"{layout}, {alg}")
            ax[1].loglog(h, [max(abs(r["period_err"]), 1e-8) for r in rr], ls, color=c, marker="o", ms=3)
    ax[0].set_xlabel("communication step [s]")
    ax[0].set_ylabel("|onset error| [s]")
    ax[1].set_xlabel("communication step [s]")
    ax[1].set_ylabel("|period error| [1]")
    ax[0].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle("Coupling study: baseline vs reference (missing points: unstable)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
