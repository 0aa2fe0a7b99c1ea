"""Our FMU in a C++ host: the ecos command-line tool (from the ecospy package), with the environment that
``drillsim host-env`` prints. DrillingRig alone (default parameters: internal speed loop) runs the paper's
baseline; its onset matches the reference."""
import csv
import os
import stat
import subprocess
from pathlib import Path

import numpy as np

from cosim.hostenv import host_env
from cosim.results import read_csv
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


def test_drilling_rig_in_ecos_cli(tmp_path):
    from fmu_build.build import build
    fmu = build("DrillingRig", tmp_path)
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
    ref = read_csv(Path(__file__).parent / "reference" / "baseline.csv")
    on_ecos = metrics.onset_time(t, wb, 2.0)
    on_ref = metrics.onset_time(ref["time"], ref["w_bit"], 2.0)
    assert abs(on_ecos - on_ref) < 1e-3, (on_ecos, on_ref)
    assert wb.max() > 4.5          # the first slip reaches ~5 rad/s, as in the reference
