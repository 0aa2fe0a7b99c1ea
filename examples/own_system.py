"""Example: wire FMUs yourself. DrillingRig with its speed loop outside in a SpeedController FMU, a step in
the speed set-point at 5 s, and the weight on bit raised at 8 s by a time event.

    .venv/bin/python examples/own_system.py
"""
from __future__ import annotations


def run(stop_time=12.0, step=1e-3, show_plot=False):
    """Return {signal: numpy array} of the run (a sampled PI needs a step <= 1 ms with the paper's gains)."""
    from cosim.master import run as run_master
    from cosim.results import CsvWriter, read_csv
    from cosim.runner import ensure_fmus
    from cosim.system import Component, Connection, Event, Signal, System, fmu_path
    import tempfile
    from pathlib import Path
    ensure_fmus(log=lambda *a: None)
    system = System(
        instances={"rig": Component("rig", fmu_path("DrillingRig"), 1, {"speed_loop": False}),
                   "pi": Component("pi", fmu_path("SpeedController"), 1, {})},
        connections=[Connection("rig.w_td", "pi.u_m"), Connection("pi.y", "rig.v_td")],
        signals=[Signal("pi.u_s", "step", {"time": 5.0, "before": 2.0, "after": 2.5})],
        events=[Event(8.0, "rig.N_f", 30.0)],
        record=["rig.w_td", "rig.w_bit", "rig.tau_fric", "pi.y"],
        algorithm="gauss-seidel", step=step, stop_time=stop_time, output_interval=0.01)
    csv = Path(tempfile.mkdtemp()) / "own.csv"
    r = run_master(system, writers=[CsvWriter(csv)])
    if not r.success:
        raise RuntimeError(r.message)
    data = read_csv(csv)
    if show_plot:
        from cosim.plotting import plot_pair
        print(plot_pair(data, csv.with_suffix(""), title="own system"))
    return data


if __name__ == "__main__":
    d = run(show_plot=True)
    print(f"w_td at the end: {d['rig.w_td'][-1]:.3f} rad/s (set-point 2.5)")
