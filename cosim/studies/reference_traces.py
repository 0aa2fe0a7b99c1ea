"""Reference traces: every scenario with a timed J1 schedule, integrated by the independent stiff reference
solver (``fmu_build.physics.reference``, LSODA, rtol 1e-10) and written to ``cosim/rig/reference/<name>.csv`` (package data)
(``time`` first, 17 digits), with ``<name>.json`` beside it: solver, tolerance, compared signals, and the
reference's own convergence (the same run at 10x looser rtol: max difference before onset, onset and
period shifts).

Regenerate with ``drillsim reference``; a change shows as a normal diff.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from fmu_build.physics import metrics
from fmu_build.physics.reference import reference_simulate

from ..core import results as res
from ..rig.compare import REFERENCE_DIR
from ..rig.scenario import list_scenarios, load

__all__ = ["reference_scenarios", "SIGNALS", "OUTPUT_INTERVAL", "regenerate", "reference_for"]

SIGNALS = ("w_bit", "w_td", "tau_td", "tau_bm", "tau_fric", "i_td", "twist", "tau_cmd")
OUTPUT_INTERVAL = 0.01  # s: keeps a 40 s trace under 1 MB; features are computed on it with interpolation


def reference_scenarios():
    """Shipped scenarios the reference solver can integrate (smooth friction law, timed or no J1 torque, the
    rig's own continuous PI: not a sampled [top_drive] controller)."""
    out = []
    for n in list_scenarios():
        sc = load(n)
        if sc.friction == "sampaio_weber" and sc.bit_torque["kind"] in ("none", "timed") and sc.top_drive is None \
                and sc.parameter_set == "paper":
            out.append(n)
    return out


def reference_for(name, rtol=1e-10, interval=OUTPUT_INTERVAL):
    sc = load(name)
    t = np.round(np.arange(0, sc.stop_time + interval / 2, interval) / interval) * interval
    return reference_simulate(sc.params, sc.stop_time, t, bit_windows=sc.timed_windows(), rtol=rtol)


def regenerate(directory=REFERENCE_DIR, names=None, rtol=1e-10):
    directory = Path(directory)
    paths = []
    for name in names or reference_scenarios():
        sc = load(name)
        t0 = time.perf_counter()
        sig, stats = reference_for(name, rtol)
        wall = time.perf_counter() - t0
        loose, _ = reference_for(name, rtol * 10)
        w_ref = sc.params.w_ref
        on = metrics.onset_time(sig["time"], sig["w_bit"], w_ref)
        pre = sig["time"] < on - 0.2
        conv = {"compared_rtol": rtol * 10,
                "max_abs_diff_before_onset": {s: float(np.max(np.abs(sig[s][pre] - loose[s][pre])))
                                              for s in SIGNALS},
                "onset_shift_s": float(metrics.onset_time(loose["time"], loose["w_bit"], w_ref) - on),
                "breakaway_max_shift_s": _shift(sig, loose, w_ref)}
        p = res.write_csv(directory / f"{name}.csv", sig, columns=SIGNALS)
        meta = {"scenario": name, "solver": "scipy.integrate.solve_ivp LSODA, analytic Jacobian, restarted at "
                "each J1 switch", "rtol": rtol, "atol": "rtol x (1 for angles and speeds, 10 for currents and "
                "the PI state)", "output_interval_s": OUTPUT_INTERVAL, "signals": list(SIGNALS),
                "onset_s": on, "nfev": int(stats["nfev"]), "wall_s": round(wall, 3), "convergence": conv}
        (directory / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
        paths.append(p)
    return paths


def _shift(a, b, w_ref):
    ba = metrics.breakaways(a["time"], a["w_bit"], w_ref)
    bb = metrics.breakaways(b["time"], b["w_bit"], w_ref)
    n = min(ba.size, bb.size)
    return float(np.max(np.abs(ba[:n] - bb[:n]))) if n else 0.0
