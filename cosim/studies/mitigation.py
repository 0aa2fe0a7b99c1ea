"""``drillsim mitigation``: every stick-slip mitigation strategy over the same rig and the same stick-slip, at
physics level (the fast stepper, ``fmu_build.physics.closed_loop``), side by side. Two rigs (:data:`RIGS`): the
paper's (times below) and the field-scale Well A (switch at 20 s, window 35-50 s).

Each strategy is a shipped scenario (``cosim/rig/scenarios``): the rig starts from rest, falls into stick-slip
with the stiff PI (onset ~9 s), and the mitigation acts from ``T_SWITCH`` = 12 s (the bit torque's arm time,
the top-drive controller's switch-on time; the paper's timed torque from 15 s). The measures are taken over
the common window ``WINDOW`` = [20, 30] s, while every strategy acts (the bit torque holds until ~30.4 s):

- severity (max - min) / (2 mean) of the bit speed [1], stick fraction [1], mean bit speed [rad/s];
- time to suppress [s]: from the switch-on (T_SWITCH, or a timed window's start) to the last time before the window's end that the bit speed leaves
  w_ref +- 50 % (nan: not suppressed, the bit speed still leaves the band in the window's last second);
- peak top-drive motor torque over [T_SWITCH, 30] s and peak J1 motor torque over the run [N m];
- energy of the J1 motor over the run: mechanical work on J1, int tau_bm w_bit dt, and the electrical energy
  into its armature, int v_bm i_bm dt [J].

``report(out)`` writes ``out/mitigation.md``, ``out/mitigation.json`` (every number the report quotes),
``out/mitigation_speed.png`` and, with ``sensing_map``, ``out/sensing_map.png``.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmu_build.physics import metrics
from fmu_build.physics.closed_loop import run_strategy

from ..rig.scenario import load, parse
from ..rig.strategies import observer, top_drive_controller

__all__ = ["STRATEGIES", "FIELD_STRATEGIES", "RIGS", "RigStudy", "run_physics", "measures", "run_all", "combined",
           "report", "T_SWITCH", "WINDOW"]

T_SWITCH = 12.0            # s
WINDOW = (20.0, 30.0)      # s
BAND = 0.5                 # 1: the bit speed band w_ref (1 +- BAND) of 'suppressed'

# (strategy, group, scenario) in the order of the report
STRATEGIES = [
    ("none", "reference", "baseline"),
    ("timed torque (paper, 15-30 s)", "bit torque", "bit_torque_15s"),
    ("triggered, ideal sensing", "bit torque", "triggered_rising"),
    ("triggered, downhole controller (1 kHz)", "bit torque", "triggered_rising_downhole"),
    ("triggered, wired drill pipe (50 Hz)", "bit torque", "triggered_rising_wired_pipe"),
    ("triggered, mud pulse (1 per 10 s)", "bit torque", "triggered_rising_mud_pulse"),
    ("triggered, surface estimate (Kalman)", "bit torque", "triggered_rising_estimate"),
    ("triggered, estimate from noisy surface sensors", "bit torque", "triggered_rising_estimate_noisy"),
    ("stiff PI (TopDriveController, 1 ms)", "top drive", "td_stiff_pi"),
    ("SoftTorque, Z of the string", "top drive", "td_soft_torque"),
    ("SoftSpeed, Z of the string", "top drive", "td_soft_speed"),
    ("Z-Torque, Z of the string", "top drive", "td_z_torque"),
    ("SoftTorque, pendulum Z", "top drive", "td_soft_torque_pendulum"),
    ("SoftSpeed, pendulum Z", "top drive", "td_soft_speed_pendulum"),
    ("Z-Torque, pendulum Z", "top drive", "td_z_torque_pendulum"),
]

FIELD_STRATEGIES = [
    ("none", "reference", "field_baseline"),
    ("timed torque 2400 N m, 25-50 s", "bit torque", "field_bit_torque_25s"),
    ("triggered 300 N m (the paper's 7 %), ideal", "bit torque", "field_triggered_rising_300_ideal"),
    ("triggered 2400 N m, ideal sensing", "bit torque", "field_triggered_rising_2400_ideal"),
    ("triggered 2400 N m, downhole (1 kHz)", "bit torque", "field_triggered_rising_2400_downhole"),
    ("triggered 2400 N m, wired drill pipe", "bit torque", "field_triggered_rising_2400_wired_pipe"),
    ("triggered 2400 N m, mud pulse", "bit torque", "field_triggered_rising_2400_mud_pulse"),
    ("triggered 2400 N m, surface estimate", "bit torque", "field_triggered_rising_2400_estimate"),
    ("stiff PI (TopDriveController)", "top drive", "field_td_stiff_pi"),
    ("SoftTorque", "top drive", "field_td_soft_torque"),
    ("SoftSpeed, K_p = Z", "top drive", "field_td_soft_speed"),
    ("SoftSpeed, K_p = 4 Z (NORCE)", "top drive", "field_td_soft_speed_4z"),
    ("Z-Torque", "top drive", "field_td_z_torque"),
]


@dataclass(frozen=True)
class RigStudy:
    """One rig's study: its strategies, when the mitigation switches on [s], the measuring window [s], and the
    triggered scenario the combination and the success map start from."""
    strategies: list
    t_switch: float
    window: tuple
    trigger: str
    title: str


RIGS = {
    "paper": RigStudy(STRATEGIES, T_SWITCH, WINDOW, "triggered_rising", "the paper's rig"),
    "field": RigStudy(FIELD_STRATEGIES, 20.0, (35.0, 50.0), "field_triggered_rising_2400_ideal",
                      "a field-scale string (Aarsnes & Shor's Well A)"),
}


def run_physics(sc):
    """Run a scenario's strategy with the fast stepper; (result dict, the J1 controller)."""
    bit = sc.bit_controller()
    td = top_drive_controller(sc.top_drive, sc.params)
    r = run_strategy(sc.params, sc.stop_time, sc.step, bit=bit, top_drive=td, observer=observer(sc),
                     friction=sc.friction, h_max=sc.h_max, every=sc.every, start=sc.start)
    return r, bit


def time_to_suppress(t, w_bit, w_ref, t_sw=T_SWITCH, t_end=WINDOW[1]):
    """Seconds from t_sw until the bit speed stays in w_ref (1 +- BAND) up to t_end; nan if it still leaves the
    band in the last second before t_end, or if it never left it."""
    m = (t >= t_sw) & (t <= t_end)
    out = m & (np.abs(w_bit - w_ref) > BAND * w_ref)
    if not out.any():
        return 0.0
    last = float(t[out][-1])
    return math.nan if last > t_end - 1.0 else last - t_sw


def _integral(t, y):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def measures(sc, r, cfg=RIGS["paper"]):
    """The report's measures of one run (see the module docstring) for the rig study ``cfg``."""
    t, wb, w_ref = r["time"], r["w_bit"], sc.params.w_ref
    timed = sc.bit_kind.windows(sc.bit_torque)
    t_sw = timed[0][0] if timed else cfg.t_switch
    win = metrics.window_metrics(t, wb, w_ref, *cfg.window)
    act = (t >= cfg.t_switch) & (t <= cfg.window[1])
    i_bm = r["i_bm"]
    return {"severity": win["severity"], "stick_fraction": win["stick_fraction"], "w_bit_mean": win["w_bit_mean"],
            "w_bit_min": win["w_bit_min"], "w_bit_max": win["w_bit_max"],
            "t_switch": t_sw, "time_to_suppress": time_to_suppress(t, wb, w_ref, t_sw, cfg.window[1]),
            "peak_tau_td": float(np.max(np.abs(r["tau_td"][act]))), "peak_tau_bm": float(np.max(np.abs(r["tau_bm"]))),
            "work_bm": _integral(t, r["tau_bm"] * wb), "energy_bm": _integral(t, r["v_bm"] * i_bm),
            "suppressed": bool(win["stick_fraction"] == 0 and win["severity"] < metrics.STICK_SLIP_SEVERITY
                               and abs(win["w_bit_mean"] - w_ref) < BAND * w_ref)}


def combined(best_td: str, trigger="triggered_rising"):
    """The triggered bit torque of scenario ``trigger`` with the top-drive controller of scenario ``best_td``."""
    import tomllib
    from ..rig.scenario import scenario_path
    d = tomllib.loads(scenario_path(best_td).read_text())
    bit = tomllib.loads(scenario_path(trigger).read_text())["bit_torque"]
    d.update(name=f"{best_td}_with_bit_torque", bit_torque=bit,
             title=f"{d['title']}, with the triggered J1 torque (ideal sensing)")
    return parse(d, f"<{best_td} + triggered_rising>")


def _best_top_drive(rows):
    """The top-drive strategy that suppressed with the lowest severity (the first if none did)."""
    td = [r for r in rows if r["group"] == "top drive" and not r["scenario"].endswith("td_stiff_pi")]
    ok = [r for r in td if r["suppressed"]] or td
    return min(ok, key=lambda r: r["severity"])


def run_all(log=print, cfg=RIGS["paper"], keep=False):
    """Every strategy of the rig study ``cfg``, then its triggered bit torque combined with the best top-drive
    controller; rows of measures (and with ``keep`` the traces by scenario name)."""
    rows, traces = [], {}
    for name, group, scen in cfg.strategies:
        rows.append(_row(name, group, load(scen), traces, log, cfg))
    best = _best_top_drive(rows)
    sc = combined(best["scenario"], cfg.trigger)
    rows.append(_row(f"triggered + {best['strategy']}", "combined", sc, traces, log, cfg))
    return (rows, traces) if keep else rows


def _row(name, group, sc, traces, log, cfg):
    t0 = time.perf_counter()
    r, bit = run_physics(sc)
    m = measures(sc, r, cfg)
    on = getattr(bit, "t_on", None) if bit is not None else None
    row = {"strategy": name, "group": group, "scenario": sc.name, **m, "t_on": on,
           "wall_s": round(time.perf_counter() - t0, 3)}
    if "w_bit_hat" in r and np.isfinite(r["w_bit_hat"]).any():
        e = (r["w_bit_hat"] - r["w_bit"])[r["time"] >= 1.0]
        row["estimate_rms"], row["estimate_max"] = float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e)))
    traces[sc.name] = r
    log(f"  {name:45s} severity {m['severity']:9.4f}  stick {m['stick_fraction']:.3f}  "
        f"suppressed {m['suppressed']}")
    return row


def report(out, log=print, sensing_map=True, rig="paper"):
    """Run everything for ``rig`` (a key of RIGS) and write mitigation.md, mitigation.json and the figures into
    ``out``; returns the rows."""
    from .mitigation_report import success_map, write_report
    if rig not in RIGS:
        raise ValueError(f"unknown rig {rig!r}; valid: {sorted(RIGS)}")
    cfg, out = RIGS[rig], Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, traces = run_all(log, cfg, keep=True)
    smap = success_map(base=cfg.trigger, cfg=cfg, log=log) if sensing_map else None
    (out / "mitigation.json").write_text(json.dumps({"rig": rig, "rows": rows, "sensing_map": smap}, indent=1,
                                                    default=str))
    write_report(out, rows, traces, smap, cfg, rig)
    return rows
