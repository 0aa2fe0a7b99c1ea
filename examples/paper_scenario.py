"""Example: the paper's scenario through the co-simulation master, from Python.

    .venv/bin/python examples/paper_scenario.py
"""
from __future__ import annotations

from pathlib import Path


def run(out="out/examples", stop_time=None, show_plot=False):
    """Run bit_torque_15s (DrillingRig + BitTorqueController, 10 ms); return the JSON summary as a dict."""
    from cosim.runner import run_scenario
    result, summary = run_scenario("bit_torque_15s", out=out, plots=show_plot, progress=False, log=lambda *a: None)
    if not result.success:
        raise RuntimeError(result.message)
    return summary


if __name__ == "__main__":
    s = run(show_plot=True)
    for name, w in s["windows"].items():
        print(f"{name:8s} severity {w['severity']:.3f}  stick-slip {w['stick_slip']}")
    print("figures in", Path("out/examples").resolve())
