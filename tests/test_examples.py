"""The examples run and return what they say."""
import importlib.util
from pathlib import Path

import pytest

EX = Path(__file__).parents[1] / "examples"


@pytest.fixture(autouse=True)
def _fmus_of_the_test_run(fmudir, monkeypatch):
    """The examples find our FMUs in the test run's build, not in the checkout's: in this process through the
    build folder the runner reads, in a subprocess through ``$DRILLSIM_FMU_DIR``."""
    import cosim.rig.fmus
    monkeypatch.setattr(cosim.rig.fmus, "BUILD_DIR", fmudir)
    monkeypatch.setenv("DRILLSIM_FMU_DIR", str(fmudir))


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EX / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_paper_scenario_example(tmp_path):
    r = _load("paper_scenario").run(out=tmp_path)
    s = r.summary
    assert s["windows"]["on"]["stick_slip"] is False and s["windows"]["before"]["stick_slip"] is True
    assert r.data["time"][-1] == 40.0 and r.files["csv"].exists()


def test_paper_scenario_example_honours_stop_time(tmp_path):
    r = _load("paper_scenario").run(out=tmp_path, stop_time=16.0)
    assert r.data["time"][-1] == 16.0 and r.summary["t_end"] == 16.0
    assert set(r.summary["windows"]) == {"before"}          # only the windows that ended by 16 s


def test_own_system_example():
    d = _load("own_system").run(stop_time=8.0)
    assert abs(d["rig.w_td"][-1] - 2.5) < 0.3       # follows the stepped set-point
    assert d["rig.w_bit"].max() > 0.2               # the bit broke away


@pytest.mark.slow
def test_examples_run_as_scripts_and_exit_normally(tmp_path):
    """As a user runs them: `python examples/x.py`, ending with the interpreter's normal teardown."""
    import subprocess
    import sys
    for name, words in (("paper_scenario", "severity"), ("own_system", "w_td at the end")):
        r = subprocess.run([sys.executable, str(EX / f"{name}.py")], cwd=tmp_path, capture_output=True, text=True,
                           timeout=600, env={**__import__("os").environ,
                                             "PYTHONPATH": str(Path(__file__).parents[1])})
        assert r.returncode == 0 and words in r.stdout, (name, r.returncode, r.stdout[-500:], r.stderr[-1000:])
