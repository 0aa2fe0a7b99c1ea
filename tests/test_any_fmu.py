"""The master runs any FMI 2.0 co-simulation FMU, not only pythonfmu ones: a plain C FMU (compiled here with the
FMI 2.0 headers FMPy ships) in a feedback loop with our SpeedController, against the closed-form answer."""
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosim.core.master import run
from cosim.core.results import MemoryWriter
from cosim.core.system import Component, Connection, Event, Signal, System

HERE = Path(__file__).parent / "cfmu"


@pytest.fixture(scope="module")
def c_fmu(compile_c_fmu):
    return compile_c_fmu(HERE / "Integrator.c", {"Integrator": (HERE / "modelDescription.xml").read_text()})[
        "Integrator"]


def test_c_fmu_is_valid(c_fmu):
    assert validate_fmu(str(c_fmu)) == []


def test_c_fmu_in_a_loop_with_our_pi(c_fmu, fmus):
    """pi: y = kp (u_s - u_m) with ki = 0 and kp = 2; integ: x' = y. Closed loop x' = 2 (1 - x): x = 1 - e^{-2t}
    (explicit Euler per step of 1 ms in Gauss-Seidel order: x_{k+1} = x_k + h 2 (1 - x_k))."""
    pi = fmus["SpeedController"]
    s = System({"integ": Component("integ", c_fmu), "pi": Component("pi", pi, 1, {"kp": 2.0, "ki": 0.0})},
               [Connection("pi.y", "integ.u"), Connection("integ.y", "pi.u_m")],
               [Signal("pi.u_s", "constant", {"value": 1.0})], [], ["integ.y", "pi.y"],
               "gauss-seidel", 1e-3, 2.0, 1e-3)
    m = MemoryWriter()
    r = run(s, writers=[m])
    assert r.success, r.message
    x = m.col("integ.y")
    h = 1e-3
    expect = 1 - (1 - 2 * h) ** np.arange(x.size)
    np.testing.assert_allclose(x, expect, atol=1e-12)
    assert x[-1] == pytest.approx(1 - np.exp(-4.0), abs=3e-3)


def test_c_fmu_error_named(c_fmu):
    """The C FMU returns fmi2Error on a NaN input: the master stops and names it with its log."""
    s = System({"integ": Component("integ", c_fmu)}, [], [Signal("integ.u", "constant", {"value": 1.0})],
               [Event(0.5, "integ.u", float("nan"))], ["integ.y"], "jacobi", 0.01, 1.0, 0.01)
    r = run(s, writers=[MemoryWriter()])
    assert not r.success and r.error.instance == "integ" and r.error.status == "error"
    assert "input u is not a number" in r.message and r.error.time == pytest.approx(0.5)
