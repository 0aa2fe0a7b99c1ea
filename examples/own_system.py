"""Example: wire FMUs yourself. DrillingRig with its speed loop outside in a SpeedController FMU, a step in
the speed set-point at 5 s, and the weight on bit raised at 8 s by a time event.

    .venv/bin/python examples/own_system.py
"""
from __future__ import annotations


def run(stop_time=12.0, step=1e-3, show_plot=False):
    """Return the run's recorded signals (a numpy structured array; a sampled PI needs a step <= 1 ms with the
    paper's gains)."""
    import cosim
    from cosim import Component, Connection, Event, Signal, System
    from cosim.rig.fmus import ensure_fmus, fmu_path
    ensure_fmus(log=lambda *a: None)
    system = System(
        instances={"rig": Component("rig", fmu_path("DrillingRig"), 1, {"speed_loop": False}),
                   "pi": Component("pi", fmu_path("SpeedController"), 1, {})},
        connections=[Connection("rig.w_td", "pi.u_m"), Connection("pi.y", "rig.v_td")],
        signals=[Signal("pi.u_s", "step", {"time": 5.0, "before": 2.0, "after": 2.5})],
        events=[Event(8.0, "rig.N_f", 30.0)],
        record=["rig.w_td", "rig.w_bit", "rig.tau_fric", "pi.y"],
        algorithm="gauss-seidel", step=step, stop_time=stop_time, output_interval=0.01)
    result = cosim.run(system)
    if not result.success:
        raise RuntimeError(result.message)
    if show_plot:
        from cosim.rig.plotting import plot_pair
        print(plot_pair({n: result.data[n] for n in result.data.dtype.names}, "out/examples/own_system",
                        title="own system"))
    return result.data


if __name__ == "__main__":
    d = run(show_plot=True)
    print(f"w_td at the end: {d['rig.w_td'][-1]:.3f} rad/s (set-point 2.5)")
