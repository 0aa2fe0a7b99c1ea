"""Our FMU in a C++ host: the ecos command-line tool (from the ecospy package), with the environment that
``drillsim host-env`` prints. DrillingRig alone (default parameters: internal speed loop) runs the paper's
baseline; its onset matches the reference."""
import csv
import os
import stat
import subprocess
from pathlib import Path

import numpy as np

from cosim.interop.hostenv import host_env
from cosim.core.results import read_csv
from cosim.rig.compare import REFERENCE_DIR
from fmu_build.physics import metrics



def _ecos():
    import importlib.util
    spec = importlib.util.find_spec("ecospy")       # not imported: its in-process library needs libtbb loaded
    assert spec is not None, "ecospy (the ecos C++ host) is in the test extra: pip install -e '.[test]'"
    b = Path(spec.origin).parent / "binaries" / "ecos"
    b.chmod(b.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)   # the wheel ships it without +x
    return b


def _tbb_dir():
    import sys
    d = Path(sys.prefix) / "lib"
    assert list(d.glob("libtbb*.so*")), "ecos needs libtbb from the 'tbb' package (pip install tbb)"
    return d


def test_drilling_rig_in_ecos_cli(fmus, tmp_path):
    fmu = fmus["DrillingRig"]
    env = dict(os.environ)
    env.update(host_env(extra_ld_paths=[_tbb_dir()]))
    run = subprocess.run([str(_ecos()), "simulate", "--path", str(fmu), "--stopTime", "12", "--stepSize", "0.001",
                          "--noParallel"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    out = tmp_path / "DrillingRig.csv"
    with open(out) as f:
        rows = list(csv.reader(f))
    head = [h.strip() for h in rows[0]]
    col = {h.split("::")[-1].split("[")[0]: i for i, h in enumerate(head)}
    t = np.array([float(r[col["time"]]) for r in rows[1:]])
    wb = np.array([float(r[col["w_bit"]]) for r in rows[1:]])
    ref = read_csv(REFERENCE_DIR / "baseline.csv")
    on_ecos = metrics.onset_time(t, wb, 2.0)
    on_ref = metrics.onset_time(ref["time"], ref["w_bit"], 2.0)
    assert abs(on_ecos - on_ref) < 1e-3, (on_ecos, on_ref)
    assert wb.max() > 4.5          # the first slip reaches ~5 rad/s, as in the reference


def _c_host(tmp_path):
    import shutil
    import fmpy
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed to build the FMUs' status adapter and this test's host"
    exe = tmp_path / "chost"
    subprocess.run([cc, "-std=c99", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                    str(Path(__file__).parent / "chost" / "host.c"), "-o", str(exe), "-ldl"], check=True)
    return exe


def test_plain_c_host_without_and_with_libpython(fmus, tmp_path):
    """A plain C host: without libpython in the process the FMU refuses to instantiate and says what is
    missing (instead of a crash); with the environment of ``drillsim host-env`` it initializes and steps."""
    import zipfile
    from fmpy import read_model_description
    fmu = fmus["DCMotor"]
    d = tmp_path / "DCMotor"
    zipfile.ZipFile(fmu).extractall(d)
    guid = read_model_description(str(fmu)).guid
    args = [str(_c_host(tmp_path)), str(d / "binaries" / "linux64" / "DCMotor.so"), guid, (d / "resources").as_uri()]
    bare = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    r = subprocess.run(args, env=bare, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "libpython is not loaded" in r.stdout and "drillsim host-env" in r.stdout, r.stdout
    assert "LOG chost [3] logStatusError: drillsim adapter: cannot load pythonfmu's library" in r.stdout   # fmi2Error
    r = subprocess.run(args + ["nologger"], env=bare, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "LOG" not in r.stdout, r.stdout + r.stderr      # no logger: the reason on stderr
    assert "[ERROR] chost: drillsim adapter: cannot load pythonfmu's library" in r.stderr, r.stderr
    assert "libpython is not loaded" in r.stderr, r.stderr
    env = dict(bare)
    env.update(host_env())
    r = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "10 steps: ok" in r.stdout, r.stdout + r.stderr
    assert "doStep on a NULL instance: status 3" in r.stdout          # fmi2Error, not a crash
