"""Example: the paper's scenario through the co-simulation master, from Python.

    .venv/bin/python examples/paper_scenario.py
"""
from __future__ import annotations


def run(out="out/examples", stop_time=None, show_plot=False):
    """Run bit_torque_15s (DrillingRig + BitTorqueController, 10 ms), to ``stop_time`` [s] if given (default: the
    scenario's 40 s); return the result (``.summary``: metrics per window that ended by then; ``.data``: the
    recorded signals; ``.files``: CSV, MAT, JSON and, with ``show_plot``, the PNG pair in ``out``)."""
    import cosim
    result = cosim.run("bit_torque_15s", out=out, plots=show_plot, stop_time=stop_time)
    if not result.success:
        raise RuntimeError(result.message)
    return result


if __name__ == "__main__":
    r = run(show_plot=True)
    for name, w in r.summary["windows"].items():
        print(f"{name:8s} severity {w['severity']:.3f}  stick-slip {w['stick_slip']}")
    print("files:", *r.files.values())
