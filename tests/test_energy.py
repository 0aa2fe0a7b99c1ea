"""Power bonds, the energy residual, ecco step control and the energy correction (cosim.core.bonds, ecco)."""
import numpy as np
import pytest

from cosim.core.ecco import Ecco, fit, ladder
from cosim.core.master import run
from cosim.core.results import MemoryWriter
from cosim.core.system import Bond, Component, System, SystemConfigError, parse_system
from cosim.rig.runner import system_for
from cosim.rig.scenario import load
from cosim.studies.coupling import component_bonds


def _components(fmudir, algorithm="gauss-seidel", step=1e-3, t_end=2.0, bonds=True, **kw):
    s = system_for(load("baseline"), layout="components", algorithm=algorithm, step=step, build_dir=fmudir)
    s.stop_time, s.output_interval = t_end, 1e-2
    s.record = ["string.w_td", "string.w_bit", "td_motor.tau"]
    if bonds:
        s.bonds = component_bonds(s)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _run(s):
    m = MemoryWriter()
    r = run(s, writers=[m])
    assert r.success, r.message
    return r, m.data()


def test_bond_table_implies_its_connections_and_is_validated(fmudir):
    d = {"instances": {"m": {"fmu": str(fmudir / "DCMotor.fmu")}, "s": {"fmu": str(fmudir / "DrillString.fmu")}},
         "bonds": [{"effort_from": "m.tau", "effort_to": "s.tau_td", "flow_from": "s.w_td", "flow_to": "m.w"}]}
    s = parse_system(d, 0.1, 1e-3, 1e-3)
    assert [(c.src, c.dst) for c in s.connections] == [("m.tau", "s.tau_td"), ("s.w_td", "m.w")]
    assert s.bonds[0].name == "m-s"
    s.validate()
    bad = System({"m": Component("m", fmudir / "DCMotor.fmu"), "s": Component("s", fmudir / "DrillString.fmu")},
                 [], bonds=[Bond("m.v", "s.tau_td", "s.w_td", "m.w", "a"), Bond("m.tau", "s.tau_td", "s.stuck",
                                                                                 "m.w", "a")], stop_time=0.1)
    with pytest.raises(SystemConfigError) as e:
        bad.validate()
    msg = str(e.value)
    for part in ("'m.v' must be a Real output, is a Real input", "'s.stuck' must be a Real output, is a Boolean",
                 "already in bond 'a'", "the name is taken", "no connection m.tau -> s.tau_td"):
        assert part in msg, part
    with pytest.raises(SystemConfigError, match="declare at least one"):
        System(bad.instances, [], algorithm="ecco", stop_time=0.1).validate()


def test_bonds_do_not_change_results_and_account_the_energy(fmudir):
    """With bonds the loop is the general Gauss-Seidel one, which gives the fast loop's numbers exactly; the
    energy the string receives at its top is the motor's torque times its speed, integrated."""
    _, plain = _run(_components(fmudir, bonds=False))
    s = _components(fmudir)
    s.record += ["top.P_received", "top.E_residual", "top.E_received"]
    r, d = _run(s)
    for k in ("string.w_td", "string.w_bit", "td_motor.tau"):
        np.testing.assert_array_equal(d[k], plain[k], err_msg=k)
    e = r.energy["top"]
    np.testing.assert_allclose(np.trapezoid(d["top.P_received"], d["time"]), e["received_J"], rtol=2e-2)
    assert abs(e["residual_J"]) < 1e-2 * abs(e["received_J"])
    assert d["top.E_residual"][-1] == pytest.approx(e["residual_J"])


def test_energy_correction_puts_the_residual_back(fmudir):
    r0, _ = _run(_components(fmudir, "jacobi", 2.5e-4))
    r1, _ = _run(_components(fmudir, "jacobi", 2.5e-4, energy_correction=True))
    assert abs(r1.energy["top"]["residual_J"]) < 1e-2 * abs(r0.energy["top"]["residual_J"])


def test_ecco_varies_the_step_and_records_on_the_output_grid(fmudir):
    s = _components(fmudir, "ecco", ecco=Ecco(h_max=5e-3))
    r, d = _run(s)
    np.testing.assert_allclose(d["time"], np.arange(201) * 1e-2, atol=1e-12)
    st = r.step_stats
    assert st["min_step"] >= 1e-4 - 1e-15 and st["max_step"] <= 5e-3 + 1e-15 and st["min_step"] < st["max_step"]
    assert st["steps"] == r.steps < 2.0 / 1e-3 and r.t_end == pytest.approx(2.0)
    _, ref = _run(_components(fmudir, "gauss-seidel", 2.5e-4))
    # bounded, not close: the step grows to the edge of the speed loop's stability and the residual pulls it back
    np.testing.assert_allclose(d["string.w_td"], ref["string.w_td"], atol=0.15)


def test_ecco_refuses_an_fmu_with_fixed_steps_and_step_multiples(fmudir, monkeypatch):
    s = _components(fmudir, "ecco")
    s.instances["pi"].step_multiple = 2
    infos = {}
    from cosim.core import system as system_mod
    real = system_mod.load_fmu

    def load(path):
        info = infos.setdefault(path, real(path))
        if "SpeedController" in str(path):
            monkeypatch.setattr(info.md.coSimulation, "canHandleVariableCommunicationStepSize", False)
        return info
    monkeypatch.setattr(system_mod, "load_fmu", load)
    with pytest.raises(SystemConfigError) as e:
        s.validate()
    assert "step_multiple must be 1" in str(e.value) and "canHandleVariableCommunicationStepSize" in str(e.value)


def test_ladder_and_fit():
    u = ladder(100)
    assert u[:8] == list(range(1, 9)) and u[-1] == 100 and all(b > a for a, b in zip(u, u[1:]))
    assert len(u) < 30
    assert fit(u, 12.7) == 11 and fit(u, 50, room=7) == 7 and fit(u, 0.3) == 1


def test_bonds_round_trip_through_ssp_as_an_annotation(fmudir, tmp_path):
    """Exported as a system annotation that the SSP 1.0 schema accepts (other tools skip it), read back."""
    import zipfile
    from cosim.interop.ssp import export_ssp, import_ssp, schema_problems
    s = _components(fmudir, t_end=0.1)
    path = export_ssp(s, tmp_path / "c.ssp")
    with zipfile.ZipFile(path) as z:
        z.extract("SystemStructure.ssd", tmp_path)
    assert not schema_problems(tmp_path / "SystemStructure.ssd")
    back = import_ssp(path)
    assert [b.names + (b.name,) for b in back.bonds] == [b.names + (b.name,) for b in s.bonds]
    back.validate()


def test_ecco_interpolated_rows_on_a_finer_grid(fmudir):
    """record = "interpolate": steps are not cut for the output grid; its rows lie on the grid, between the
    communication points."""
    s = _components(fmudir, "ecco", ecco=Ecco(h_max=5e-3, record="interpolate"))
    s.output_interval = 1e-3
    r, d = _run(s)
    np.testing.assert_allclose(d["time"], np.arange(2001) * 1e-3, atol=1e-12)
    assert r.step_stats["mean_step"] > 1e-3
    _, ref = _run(_components(fmudir, "gauss-seidel", 2.5e-4))
    np.testing.assert_allclose(d["string.w_td"][::10], ref["string.w_td"], atol=0.15)
