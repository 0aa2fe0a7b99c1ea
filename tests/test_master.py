"""The co-simulation master: scenarios through FMUs vs the reference, algorithms, multi-rate, events, signals,
transforms, validation of systems, failures and interrupts, result files."""
import json

import numpy as np
import pytest
import scipy.io

from cosim.core.master import order_instances, run
from cosim.studies.reference_traces import reference_scenarios
from cosim.core.results import CsvWriter, MemoryWriter, read_csv
from cosim.rig.runner import run_scenario, system_for
from cosim.rig.scenario import load
from cosim.core.system import Component, Connection, Event, Signal, System, SystemConfigError, parse_system
from cosim.studies.validate import validate_all


@pytest.mark.slow
def test_validate_every_reference_scenario_through_the_master(fmudir, tmp_path):
    """What CI proves on every change: the FMUs, run by the master, still give the reference traces."""
    rep = validate_all(tmp_path, fmudir, log=lambda *a: None)
    assert set(rep) == set(reference_scenarios())
    assert all(not v for v in rep.values()), {k: v for k, v in rep.items() if v}


def _pi_system(fmudir, **kw):
    inst = {"a": Component("a", fmudir / "SpeedController.fmu", 1, {"kp": 1.0, "ki": 0.0}),
            "b": Component("b", fmudir / "SpeedController.fmu", 1, {"kp": 1.0, "ki": 0.0})}
    return System(inst, kw.pop("connections", []), **kw)


def test_signals_transform_and_feedthrough(fmudir):
    s = _pi_system(fmudir, connections=[Connection("a.y", "b.u_s", factor=2.0, offset=1.0)],
                   signals=[Signal("a.u_s", "ramp", {"t0": 0.0, "t1": 1.0, "v0": 0.0, "v1": 1.0}),
                            Signal("a.u_m", "step", {"time": 0.5, "before": 0.0, "after": 0.25}),
                            Signal("b.u_m", "constant", {"value": 0.5})],
                   record=["a.y", "b.y"], step=0.1, stop_time=1.0, output_interval=0.1)
    m = MemoryWriter()
    r = run(s, writers=[m])
    assert r.success, r.message
    t = m.col("time")
    a_expect = np.interp(t, [0, 1], [0, 1]) - np.where(t >= 0.5 - 1e-12, 0.25, 0.0)
    np.testing.assert_allclose(m.col("a.y"), a_expect, atol=1e-12)
    np.testing.assert_allclose(m.col("b.y"), 2 * a_expect + 1 - 0.5, atol=1e-12)   # y_b = u_s - u_m


def test_algebraic_loop_reported_with_variables(fmudir):
    s = _pi_system(fmudir, connections=[Connection("a.y", "b.u_m"), Connection("b.y", "a.u_m")])
    infos = s.validate()
    with pytest.raises(SystemConfigError) as e:
        order_instances(s, infos)
    assert "algebraic loop" in str(e.value) and "a.y -> b.u_m" in str(e.value) and "b.y -> a.u_m" in str(e.value)


def test_system_validation_lists_every_problem_with_valid_names(fmudir):
    s = System({"rig": Component("rig", fmudir / "DrillingRig.fmu", 3, {"J_bitt": 1.0}),
                "pi": Component("pi", fmudir / "SpeedController.fmu", 1, {})},
               [Connection("rig.w_tdd", "pi.u_m"), Connection("pi.u_s", "rig.v_td"), Connection("pid.y", "rig.v_bm")],
               events=[Event(5.0, "rig.J_bit", 1.0)], step=0.3, stop_time=1.0)
    with pytest.raises(SystemConfigError) as e:
        s.validate()
    msg = str(e.value)
    for part in ("whole multiple of the step", "J_bitt", "w_tdd", "'w_td'", "causality is 'input', must be output",
                 "unknown instance 'pid'", "'pi', 'rig'", "only tunable parameters", "does not divide"):
        assert part in msg, part
    assert len(e.value.problems) >= 7


def test_scenario_system_table_unknown_keys(fmudir):
    with pytest.raises(SystemConfigError, match="unknown key"):
        parse_system({"instances": {"x": {"fmu": "DCMotor", "colour": 1}}}, 1.0, 0.1, 0.1)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_event_sets_tunable_parameter(fmudir, algorithm):
    """The paper's torque on at 15 s and off at 30 s as master time events on bit.level gives the timed run."""
    sc = load("bit_torque_15s")
    s = system_for(sc, algorithm=algorithm, build_dir=fmudir)
    s.stop_time = 20.0
    base = MemoryWriter()
    run(s, writers=[base])
    s.instances["bit"].parameters.update(t_on=0.0, t_off=40.0, level=0.0)
    s.events = [Event(15.0, "bit.level", 0.29)]
    ev = MemoryWriter()
    r = run(s, writers=[ev])
    assert r.success, r.message
    np.testing.assert_array_equal(ev.col("string.w_bit" if "string.w_bit" in ev.names else "rig.w_bit"),
                                  base.col("rig.w_bit"))


def test_jacobi_and_gauss_seidel_agree_closely(fmudir):
    sc = load("baseline")
    out = {}
    for alg in ("jacobi", "gauss-seidel"):
        s = system_for(sc, algorithm=alg, build_dir=fmudir)
        s.stop_time = 12.0
        m = MemoryWriter()
        assert run(s, writers=[m]).success
        out[alg] = m
    # the rig's outputs do not feed through, so only the bit controller's sampling differs: identical here
    np.testing.assert_allclose(out["jacobi"].col("rig.w_bit"), out["gauss-seidel"].col("rig.w_bit"), atol=1e-9)


def test_multi_rate_phase_convention(fmudir):
    """A controller at 10x the base step samples its inputs at the start of its step and holds its output."""
    sc = load("bit_torque_15s")
    s = system_for(sc, build_dir=fmudir, step_multiples={"bit": 10})
    s.stop_time = 16.0
    m = MemoryWriter()
    assert run(s, writers=[m]).success
    t, tau = m.col("time"), m.col("bit.tau")
    on = t[np.argmax(tau > 0)]
    assert on == pytest.approx(15.0, abs=1e-9)     # 15 s is a multiple of 10 ms: switches exactly on time
    with pytest.raises(SystemConfigError, match="does not divide"):
        s.instances["bit"].step_multiple = 7
        s.stop_time = 1.0
        s.validate()


def test_failing_fmu_stops_cleanly_and_names_instance_time_reason(fmudir, tmp_path):
    sc = load("baseline")
    s = system_for(sc, build_dir=fmudir)
    s.stop_time = 8.0
    s.events = [Event(5.0, "rig.mu_brk", -1.0)]
    csv = tmp_path / "r.csv"
    r = run(s, writers=[CsvWriter(csv)])
    assert not r.success
    assert r.error.instance == "rig" and r.error.time == pytest.approx(5.0) and r.error.status == "error"
    assert "mu_brk must be >= 0" in r.message and "-1.0" in r.message
    d = read_csv(csv)
    assert d["time"][-1] == pytest.approx(5.0)      # everything up to the failure is written
    assert d["time"].size == round(5.0 / s.output_interval) + 1


def test_interrupt_writes_results_so_far(fmudir, tmp_path):
    sc = load("baseline")
    s = system_for(sc, build_dir=fmudir)
    s.stop_time = 3600.0                 # long enough for the progress callback (every ~0.2 s of wall time)

    def progress(t, t_end, wall):
        raise KeyboardInterrupt          # Ctrl-C at the first progress report

    csv = tmp_path / "r.csv"
    r = run(s, writers=[CsvWriter(csv)], progress=progress)
    assert not r.success and "interrupted" in r.message
    d = read_csv(csv)
    assert 0.0 < d["time"][-1] < 3600.0 and d["time"][-1] == pytest.approx(r.t_end)
    assert d["time"].size == r.steps + 1          # every step up to the interrupt recorded (output = step)


@pytest.mark.slow
def test_run_scenario_writes_csv_mat_summary_plots(fmudir, tmp_path):
    from fmpy.util import read_csv as fmpy_read_csv
    r, summary = run_scenario("bit_torque_15s", out=tmp_path, build_dir=fmudir, log=lambda *a: None,
                              progress=False)
    assert r.success
    csv = fmpy_read_csv(str(r.outputs["csv"]))
    assert csv.dtype.names[0] == "time" and "rig.w_bit" in csv.dtype.names
    m = scipy.io.loadmat(str(r.outputs["mat"]))
    names = ["".join(c).strip() for c in np.array([list(s) for s in m["name"]]).T]
    assert names[0] == "time" and "rig.w_bit" in names
    k = names.index("rig.w_bit")
    np.testing.assert_array_equal(m["data_2"][k], csv["rig.w_bit"])
    js = json.loads(r.outputs["summary"].read_text())
    assert js["windows"]["on"]["stick_slip"] is False and js["windows"]["before"]["stick_slip"] is True
    assert all(p.stat().st_size > 10_000 for p in r.outputs["plots"])
    # the wall time split: loading/initializing the FMUs, and the steps alone (faster than the whole run)
    assert 0 < js["init_s"] < r.wall_s and js["steps_real_time_factor"] > js["real_time_factor"]


def test_scenario_file_with_explicit_system(fmudir, tmp_path):
    """A scenario file that wires FMUs itself (here: DrillingRig with the external SpeedController)."""
    text = f"""
name = "own"
stop_time = 2.0
step = 1e-3
[windows]
all = [0.0, 2.0]
[system]
algorithm = "jacobi"
[system.instances.rig]
fmu = "{(fmudir / 'DrillingRig.fmu').as_posix()}"
parameters = {{ speed_loop = false }}
[system.instances.pi]
fmu = "{(fmudir / 'SpeedController.fmu').as_posix()}"
[[system.connections]]
from = "rig.w_td"
to = "pi.u_m"
[[system.connections]]
from = "pi.y"
to = "rig.v_td"
[[system.signals]]
to = "pi.u_s"
kind = "constant"
value = 2.0
[system.record]
signals = ["rig.w_td", "pi.y"]
"""
    f = tmp_path / "own.toml"
    f.write_text(text)
    r, summary = run_scenario(str(f), out=tmp_path, build_dir=fmudir, plots=False, log=lambda *a: None,
                              progress=False)
    assert r.success, r.message
    d = read_csv(r.outputs["csv"])
    assert list(d) == ["time", "rig.w_td", "pi.y"]
    assert abs(d["rig.w_td"][-1] - 2.0) < 0.05
