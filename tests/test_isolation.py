"""Our FMUs in one host process, in any combination and order: each FMU's Python code is a package of its own
(``drillsim_<model>_<hash8>``, fmu_build/build.py), so no FMU ever runs another one's code. Every check runs in a
fresh subprocess: pythonfmu runs the slaves in the host's interpreter, whose module table this test process
must not share."""
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_build.build import FMU_NAMES, package_name

ROOT = Path(__file__).parents[1]


def _py(code, *args, timeout=300):
    """Run ``code`` in a fresh interpreter; its last stdout line as JSON."""
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, (r.returncode, r.stdout[-1500:], r.stderr[-3000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def circuit(names):
    """A sequence of ``names`` whose consecutive pairs are every ordered pair of two different names once
    (an Euler circuit of the complete directed graph, Hierholzer's walk)."""
    out_edges = {a: [b for b in names if b != a] for a in names}
    stack, walk = [names[0]], []
    while stack:
        v = stack[-1]
        if out_edges[v]:
            stack.append(out_edges[v].pop())
        else:
            walk.append(stack.pop())
    return walk[::-1]


SIMULATE_IN_TURN = r'''
import json, os, sys
import numpy as np
from fmpy import simulate_fmu
out = []
for p in sys.argv[1:]:       # simulate_fmu extracts each into a fresh temporary folder and deletes it after
    r = simulate_fmu(p, stop_time=0.2, step_size=0.01, start_values={"i_start": 1.5} if "DCMotor" in p else {})
    out.append([os.path.basename(p), [float(np.sum(np.abs(r[n]))) for n in r.dtype.names[1:]]])
pkgs = sorted(m for m in sys.modules if m.startswith("drillsim_") and "." not in m and not m.endswith("_slave"))
print(json.dumps({"runs": out, "packages": pkgs}), flush=True)
os._exit(0)
'''


def test_circuit_covers_every_ordered_pair():
    seq = circuit(list(FMU_NAMES))
    pairs = list(zip(seq, seq[1:]))
    n = len(FMU_NAMES) * (len(FMU_NAMES) - 1)
    assert len(pairs) == n and len(set(pairs)) == n and all(a != b for a, b in pairs)


def test_every_ordered_pair_with_fmpy_simulate_fmu_in_one_process(fmus):
    """fmpy.simulate_fmu on each FMU after each other one (fresh extractions, one process): every run works and
    gives the result of that FMU's first run (before: ImportError from the first FMU's deleted folder)."""
    seq = circuit(list(FMU_NAMES))
    got = _py(SIMULATE_IN_TURN, *[fmus[n] for n in seq])
    first = {}
    for name, values in got["runs"]:
        assert all(v == v for v in values), name
        assert first.setdefault(name, values) == values, f"{name}: a later run differs from its first"
    assert set(first) == {f"{n}.fmu" for n in FMU_NAMES}
    assert first["DCMotor.fmu"][0] > 0            # tau from i_start = 1.5 A: the FMU's own code ran
    assert got["packages"] == sorted(package_name(n) for n in FMU_NAMES)


ALL_TOGETHER = r'''
import json, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
insts, dirs = [], {}
for p in sys.argv[1:]:
    md = read_model_description(p)
    d = extract(p)
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=md.modelName)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    insts.append(f)
    dirs[md.modelName] = str(d)
for k in range(20):
    for f in insts:
        f.doStep(k * 1e-3, 1e-3)
where = {}
for m, mod in sys.modules.items():
    if m.startswith("drillsim_") and "." not in m and not m.endswith("_slave"):
        model = m.split("_")[1]
        where[m] = os.path.commonpath([mod.__path__[0], dirs[model]]) == dirs[model]
print(json.dumps(where), flush=True)
os._exit(0)
'''


def test_all_five_loaded_together_each_from_its_own_folder(fmus):
    where = _py(ALL_TOGETHER, *fmus.values())
    assert sorted(where) == sorted(package_name(n) for n in FMU_NAMES)
    assert all(where.values()), where      # each package was imported from its own FMU's resources


LIBCOSIM_TWICE = r'''
import json, os, sys
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from fmpy import simulate_fmu
simulate_fmu(sys.argv[1], stop_time=0.05, step_size=0.01)   # FMPy first: it deletes its extraction after
out = []
for ssp in sys.argv[2:]:
    ex = CosimExecution.from_ssp_file(ssp_path=ssp, step_size=10_000_000)
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    vr = next(v.reference for v in ex.slave_variables(idx["rig"]) if v.name.decode() == "w_td")
    for _ in range(100):
        assert ex.step()
    out.append(obs.last_real_values(slave_index=idx["rig"], variable_references=[vr])[0])
    del obs, ex
print(json.dumps(out), flush=True)
os._exit(0)
'''


def test_two_libcosim_executions_in_one_process(fmudir, tmp_path):
    """fmpy.simulate_fmu on DrillingRig, then two libcosim executions of the exported SSP (DrillingRig and
    BitTorqueController), one after the other in one process: both run and give the same trace (before, the
    bit controller's code was looked up in DrillingRig's folder, which FMPy had deleted)."""
    from cosim.interop.ssp import export_ssp
    from cosim.rig.runner import system_for
    from cosim.rig.scenario import load
    s = system_for(load("bit_torque_15s"), algorithm="jacobi", build_dir=fmudir)
    s.stop_time = 1.0
    ssp = export_ssp(s, tmp_path / "a.ssp", name="a")
    shutil.copy(ssp, tmp_path / "b.ssp")
    w = _py(LIBCOSIM_TWICE, fmudir / "DrillingRig.fmu", ssp, tmp_path / "b.ssp")
    assert len(w) == 2 and w[0] == w[1] and w[0] > 0.1   # the top drive spins up


BUILD_FROM = r'''
import sys
sys.path.insert(0, sys.argv[1])
from fmu_build.build import build
print('"%s"' % build("DCMotor", sys.argv[2]))
'''


def test_two_builds_with_different_code_side_by_side(fmus, tmp_path):
    """A DCMotor built from changed code (torque 2 k_t i) and ours, in one process in either order: each runs
    its own code (before: whichever loaded first ran for both)."""
    src = tmp_path / "src"
    shutil.copytree(ROOT / "fmu_build", src / "fmu_build", ignore=shutil.ignore_patterns("__pycache__"))
    motor = src / "fmu_build" / "physics" / "dc_motor.py"
    text = motor.read_text()
    assert "    return k_t * i\n" in text
    motor.write_text(text.replace("    return k_t * i\n", "    return 2.0 * k_t * i\n"))
    other = Path(_py(BUILD_FROM, src, tmp_path / "changed"))
    pkgs = [[n for n in zipfile.ZipFile(p).namelist() if n.endswith("_slave.py")] for p in (fmus["DCMotor"], other)]
    assert pkgs[0] != pkgs[1], "different code must give a different package name"
    got = _py(SIMULATE_IN_TURN, fmus["DCMotor"], other, fmus["DCMotor"], other)
    tau = [values[0] for _, values in got["runs"]]    # sum |tau| over the run
    assert tau[1] == pytest.approx(2 * tau[0], rel=1e-12) and tau[3] == tau[1] and tau[2] == tau[0]
    assert len(got["packages"]) == 2


def test_one_fmu_instantiated_30_times_in_one_process(fmus):
    """pythonfmu 0.7 releases a reference to the slave script's namespace at every instantiation; the script
    gives it back (fmu_build/build.py SLAVE_SCRIPT): 30 runs of one FMU in one process all work alike."""
    got = _py(SIMULATE_IN_TURN, *[fmus["DCMotor"]] * 30)
    assert len(got["runs"]) == 30 and all(r == got["runs"][0] for r in got["runs"])


LAZY_AFTER_DELETED = r'''
import json, sys
from fmpy import simulate_fmu
from cosim.core.master import run
from cosim.core.results import MemoryWriter
from cosim.core.system import Component, System
fmu = sys.argv[1]
simulate_fmu(fmu, stop_time=0.05, step_size=0.01)     # loads the package from a folder FMPy then deletes
s = System({"rig": Component("rig", fmu, 1, {"start": "slip"})}, [], [], [], ["rig.w_bit"], "gauss-seidel",
           0.01, 0.1, 0.01)
r = run(s, writers=[MemoryWriter()])                  # the slip start imports physics.initial lazily
print(json.dumps({"ok": r.success, "message": r.message}), flush=True)
'''


def test_a_module_imported_later_is_found_after_the_first_extraction_is_deleted(fmus):
    """The same FMU again after FMPy deleted its first folder: the package already in the process (same name,
    same code) is pointed at the new folder, so a module it imports only now is found (it was:
    ModuleNotFoundError ... physics.initial)."""
    got = _py(LAZY_AFTER_DELETED, fmus["DrillingRigN"])
    assert got["ok"], got["message"]
