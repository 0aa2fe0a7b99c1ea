"""SSP: export a scenario, import it back, run it in ecos; unsupported content is reported by name."""
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from cosim.core.master import run
from cosim.core.results import CsvWriter, read_csv
from cosim.rig.runner import system_for
from cosim.rig.scenario import load
from cosim.interop.ssp import export_ssp, import_ssp
from cosim.core.system import Event, SystemConfigError


@pytest.fixture(scope="module")
def exported(fmudir, tmp_path_factory):
    d = tmp_path_factory.mktemp("ssp")
    sc = load("bit_torque_15s")
    s = system_for(sc, algorithm="jacobi", build_dir=fmudir)
    s.stop_time = 20.0
    ssp = export_ssp(s, d / "bit_torque_15s.ssp", name="bit_torque_15s")
    direct = d / "direct.csv"
    assert run(s, writers=[CsvWriter(direct)]).success
    return ssp, read_csv(direct), d


def test_archive_layout(exported):
    ssp, _, _ = exported
    with zipfile.ZipFile(ssp) as z:
        names = z.namelist()
        ssd = z.read("SystemStructure.ssd").decode()
    assert {"SystemStructure.ssd", "resources/rig.ssv", "resources/bit.ssv", "resources/DrillingRig.fmu",
            "resources/BitTorqueController.fmu"} <= set(names)
    for part in ("ssd:Connection", "ssd:ParameterBinding", "osp:StepSizeHint", 'unit="rad/s"', "ssd:DefaultExperiment",
                 "ssd:Units"):
        assert part in ssd, part


def test_import_runs_the_same_system(exported, tmp_path):
    ssp, direct, _ = exported
    s = import_ssp(ssp, stop_time=20.0)
    s.record = [k for k in direct if k != "time"]
    out = tmp_path / "imported.csv"
    r = run(s, writers=[CsvWriter(out)])
    assert r.success, r.message
    got = read_csv(out)
    for k in direct:
        np.testing.assert_array_equal(got[k], direct[k], err_msg=k)


def _tool_run(tool, ssp, stop, signals, out):
    """Run ``python -m cosim.<tool>`` on an SSP (in its own process) and read its full-precision CSV."""
    p = subprocess.run([sys.executable, "-m", f"cosim.interop.{tool}", str(ssp), "0.01", str(stop), str(out), *signals],
                       capture_output=True, text=True, timeout=600)
    assert out.exists() and p.returncode == 0, p.stdout[-1500:] + p.stderr[-1500:]
    return read_csv(out)


SIGNALS = ("rig.w_bit", "rig.w_td", "rig.tau_td", "bit.tau")


def test_ecos_runs_our_ssp_and_agrees(exported):
    """ecos (C++ master, in-process through ecospy) on the exported SSP vs our master, Jacobi, same step."""
    ssp, direct, d = exported
    e = _tool_run("ecos_run", ssp, 20, [k.replace(".", "::") for k in SIGNALS], d / "ecos.csv")
    for k in SIGNALS:
        scale = max(np.max(np.abs(direct[k])), 1e-12)
        assert np.max(np.abs(e[k] - direct[k])) <= 1e-9 * scale, k


def test_export_refuses_what_ssp_cannot_hold(fmudir, tmp_path):
    s = system_for(load("baseline"), build_dir=fmudir)
    s.events = [Event(5.0, "bit.level", 0.1)]
    with pytest.raises(SystemConfigError, match="event on bit.level"):
        export_ssp(s, tmp_path / "x.ssp")


def test_libcosim_runs_our_ssp_and_agrees(exported):
    """libcosim (OSP, through libcosimpy) on the exported SSP vs our master, Jacobi, same step: 1e-9 relative."""
    ssp, direct, d = exported
    e = _tool_run("libcosim_run", ssp, 20, SIGNALS, d / "libcosim.csv")
    n = e["time"].size
    np.testing.assert_allclose(e["time"], direct["time"][1:n + 1], rtol=1e-12)
    for k in SIGNALS:
        scale = max(np.max(np.abs(direct[k])), 1e-12)
        assert np.max(np.abs(e[k] - direct[k][1:n + 1])) <= 1e-9 * scale, k


@pytest.mark.parametrize("proxy", [False, True], ids=["in-process", "proxyfmu"])
def test_ecos_cli_cpp_host_runs_our_ssp(fmudir, exported, tmp_path, proxy):
    """The ecos command-line tool (a C++ host) with the environment of `drillsim host-env`; with proxyfmu://
    sources it runs each instance in its own process."""
    import csv
    import importlib.util
    import os
    import stat
    from pathlib import Path
    from cosim.interop.hostenv import host_env
    _, direct, _ = exported
    sc = load("bit_torque_15s")
    s = system_for(sc, algorithm="jacobi", build_dir=fmudir)
    s.stop_time = 20.0
    ssp = export_ssp(s, tmp_path / "p.ssp", name="p", proxyfmu=proxy)
    bindir = Path(importlib.util.find_spec("ecospy").origin).parent / "binaries"
    for b in ("ecos", "proxyfmu"):
        (bindir / b).chmod((bindir / b).stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    env = dict(os.environ)
    env.update(host_env(extra_ld_paths=[Path(sys.prefix) / "lib"]))
    r = subprocess.run([str(bindir / "ecos"), "simulate", "--path", str(ssp), "--stopTime", "20", "--stepSize", "0.01",
                        "--noParallel"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    if proxy:
        assert "External process for instance 'rig' returned with status 0" in r.stdout + r.stderr
    rows = list(csv.reader(open(tmp_path / "p.csv")))
    head = [h.strip().split("[")[0].replace("::", ".") for h in rows[0]]
    wb = np.array([float(x[head.index("rig.w_bit")]) for x in rows[1:]])
    n = wb.size
    assert np.max(np.abs(wb - direct["rig.w_bit"][:n])) < 1e-5      # ecos' CSV prints 6 decimals


def test_multi_rate_phase_libcosim_same_ecos_one_macro_step_early(fmudir, tmp_path):
    """Bit controller at 10x the base step. libcosim shows a slow instance's outputs at the end of its step,
    like our master (agreement to 1e-9); ecos shows them right after it stepped, one macro step early: the
    J1 torque appears at 14.91 s instead of 15.0 s (documented in the README)."""
    sc = load("bit_torque_15s")
    s = system_for(sc, algorithm="jacobi", step=0.01, build_dir=fmudir, step_multiples={"bit": 10})
    s.stop_time = 16.0
    ssp = export_ssp(s, tmp_path / "mr.ssp", name="mr")
    ours = tmp_path / "ours.csv"
    assert run(s, writers=[CsvWriter(ours)]).success
    a = read_csv(ours)
    res = {}
    for tool, sep in (("libcosim_run", "."), ("ecos_run", "::")):
        out = tmp_path / f"{tool}.csv"
        p = subprocess.run([sys.executable, "-m", f"cosim.interop.{tool}", str(ssp), "0.01", "16", str(out), f"rig{sep}w_bit",
                            f"bit{sep}tau"], capture_output=True, text=True, timeout=600)
        assert out.exists(), p.stderr[-1500:]
        res[tool] = read_csv(out)
    lc = res["libcosim_run"]
    n = lc["time"].size
    assert np.max(np.abs(lc["rig.w_bit"] - a["rig.w_bit"][1:n + 1])) <= 1e-9 * np.max(np.abs(a["rig.w_bit"]))
    on = {k: v["time"][np.argmax(v["bit.tau"] > 0)] for k, v in res.items()}
    assert on["libcosim_run"] == pytest.approx(15.0) and a["time"][np.argmax(a["bit.tau"] > 0)] == pytest.approx(15.0)
    assert on["ecos_run"] == pytest.approx(14.91)


def test_conflicting_parameter_bindings_refused(exported, tmp_path):
    """Two .ssv bindings give bit.level different values: libcosim and ecos silently apply the first; our
    importer refuses and says where each value came from."""
    ssp, _, _ = exported
    d = tmp_path / "u"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(d)
    ssd = (d / "SystemStructure.ssd").read_text().replace(
        '<ssd:ParameterBinding source="resources/bit.ssv" />',
        '<ssd:ParameterBinding source="resources/bit.ssv" /><ssd:ParameterBinding source="resources/bit2.ssv" />')
    (d / "SystemStructure.ssd").write_text(ssd)
    ssv = (d / "resources" / "bit.ssv").read_text()
    import re
    (d / "resources" / "bit2.ssv").write_text(re.sub(r'(name="level"><ssv:Real value=")[^"]+', r"\g<1>0.5", ssv))
    with pytest.raises(SystemConfigError) as e:
        import_ssp(d)
    assert "level is bound more than once" in str(e.value) and "bit2.ssv" in str(e.value)


def test_fmpy_ssp_runs_our_ssp_and_agrees(exported):
    """fmpy.ssp.simulate_ssp on the exported SSP (it needs every listed input wired, so unconnected inputs are
    set by the .ssv only). It labels each sample with the time at the start of the step that produced it, so its
    row i is our row i + 1; the values agree to round-off."""
    ssp, direct, d = exported
    p = subprocess.run([sys.executable, "-c",
                        "import os, sys, numpy as np\n"
                        "from fmpy.ssp.simulation import simulate_ssp\n"
                        f"r = simulate_ssp({str(ssp)!r}, stop_time=20.0, step_size=0.01)\n"
                        f"np.save({str(d / 'fmpy_ssp.npy')!r}, np.c_[r['time'], r['rig.w_bit'], r['rig.w_td']])\n"
                        "sys.stdout.flush(); os._exit(0)"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-1500:]
    r = np.load(d / "fmpy_ssp.npy")
    n = r.shape[0]
    for j, k in ((1, "rig.w_bit"), (2, "rig.w_td")):
        assert np.max(np.abs(r[:, j] - direct[k][1:n + 1])) <= 1e-9 * np.max(np.abs(direct[k])), k
