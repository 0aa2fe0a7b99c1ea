"""The status adapter (fmu_build/adapter/status_adapter.c) when an FMU cannot start: pythonfmu's library, the
slave script or slavemodule.txt missing, a slave that fails to load. Each time fmi2Instantiate returns NULL
and the host's logger gets the reason at error level with debug logging off, naming the file: no crash (a
missing slave script used to segfault the host, exit 139). In fresh processes: a failed slave import leaves
the interpreter in a state other tests should not share."""
import subprocess
import sys
import zipfile

import pytest

SIMULATE = r'''
import sys
from fmpy import simulate_fmu
try:
    simulate_fmu(sys.argv[1], stop_time=0.01, step_size=0.01)     # debug_logging off
    print("RAN")
except Exception as e:
    print("FAILED:", e)
'''


def _variant(src, dst, drop=None, append=None):
    """A copy of the FMU ``src`` without the entries whose name ends with ``drop``, ``append`` = (suffix, text)
    added to the entry ending with suffix."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as z:
        hit = []
        for it in zin.infolist():
            data = zin.read(it.filename)
            if drop and it.filename.endswith(drop):
                hit.append(it.filename)
                continue
            if append and it.filename.endswith(append[0]):
                hit.append(it.filename)
                data += append[1].encode()
            z.writestr(it, data)
    assert len(hit) == 1, hit
    return dst


CASES = {
    "no slave script": (dict(drop="_slave.py"), ["the slave script", "_slave.py is missing"]),
    "no slavemodule.txt": (dict(drop="resources/slavemodule.txt"), ["slavemodule.txt is missing"]),
    "no pythonfmu library": (dict(drop="DCMotor_pythonfmu.so"), ["pythonfmu's library", "DCMotor_pythonfmu.so is missing"]),
    "syntax error in the slave script": (dict(append=("_slave.py", "\ndef broken(:\n")),
                                         ["SyntaxError", "_slave.py", "could not load the slave"]),
    "syntax error in the slave's package": (dict(append=("slaves/DCMotor.py", "\ndef broken(:\n")),
                                            ["SyntaxError", "slaves/DCMotor.py", "could not load the slave"]),
    "exception at import": (dict(append=("_slave.py", "\nraise RuntimeError('no licence')\n")),
                            ["RuntimeError('no licence')", "could not load the slave"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_an_fmu_that_cannot_start_says_why_at_error_level(fmus, tmp_path, case):
    change, words = CASES[case]
    fmu = _variant(fmus["DCMotor"], tmp_path / "DCMotor.fmu", **change)
    r = subprocess.run([sys.executable, "-c", SIMULATE, str(fmu)], capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 0, (r.returncode, out[-2000:])           # not 139 (segfault) or an abort
    assert "FAILED: Failed to instantiate model" in r.stdout, out[-2000:]
    assert "[FATAL]" not in out, out[-2000:]                         # one instance's error, not fmi2Fatal
    for w in words:
        assert w in out, (w, out[-2000:])
    assert all(line.startswith("[ERROR]") for line in out.splitlines() if "drillsim adapter" in line), out
