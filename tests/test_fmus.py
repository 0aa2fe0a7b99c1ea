"""The built FMUs, through FMPy: validation, model structure, state, errors, several instances, results."""
import resource
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.rig.compare import REFERENCE_DIR, compare
from cosim.core.fmi import FmuError, Instance, load_fmu
from cosim.interop.fmu_docs import variable_table
from cosim.core.results import read_csv
from cosim.rig.scenario import load
from fmu_build.build import FMU_NAMES, package_name
from fmu_build.physics import metrics
from fmu_build.physics.controllers import bit_motor_voltage


def start(inst, **values):
    inst.call("setupExperiment", inst.fmu.setupExperiment, startTime=0.0)
    inst.call("enterInitializationMode", inst.fmu.enterInitializationMode)
    for k, v in values.items():
        inst.set(k, v)
    inst.call("exitInitializationMode", inst.fmu.exitInitializationMode)
    return inst


def step(inst, k, h=1e-3):
    inst.time = k * h
    inst.call("doStep", inst.fmu.doStep, k * h, h)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_zero_problems(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmutool_check(fmus, name):
    out = subprocess.run([sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool", "-input", str(fmus[name]),
                          "-check"], capture_output=True, text=True)
    if out.returncode != 0 or "compliant" not in out.stdout + out.stderr:
        out = subprocess.run(["fmutool", "-input", str(fmus[name]), "-check"], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert "This FMU seems to be compliant with FMI-2.0" in text, text
    assert "No semantic error" in text, text


@pytest.mark.parametrize("name", FMU_NAMES)
def test_model_description_is_complete(fmus, name):
    md = read_model_description(str(fmus[name]))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool
    assert float(md.defaultExperiment.stopTime) == 40.0 and float(md.defaultExperiment.stepSize) == 1e-3
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real" and v.unit:
            assert f"[{v.unit}]" in v.description, v.name
        if v.causality in ("input", "parameter"):
            assert v.start is not None, v.name
    outputs = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert set(outputs) == {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.initialUnknowns} == set(outputs)
    if name in ("DrillingRig", "DrillString", "DCMotor"):
        assert all(d == [] for d in outputs.values()), "a plant output must not depend on an input directly"
    if name == "SpeedController":
        assert outputs == {"y": ["u_s", "u_m"]}


def test_requirements_shipped(fmus):
    import zipfile
    with zipfile.ZipFile(fmus["DrillingRig"]) as z:
        req = z.read("resources/requirements.txt").decode()
        assert "numpy" in req
        names = z.namelist()
    pkg = package_name("DrillingRig")
    assert f"resources/{pkg}/physics/integrator.py" in names and f"resources/{pkg}_slave.py" in names
    assert not [n for n in names if n.startswith("resources/fmu_build")], "the FMU's code has a name of its own"


def test_variable_table_in_docs_is_current(fmus):
    from pathlib import Path
    doc = Path(__file__).parents[1] / "docs" / "fmus.md"
    assert doc.read_text() == variable_table(fmus.values()), "run: drillsim build --docs docs/fmus.md"


def _run(inst, k0, k1, drive):
    out = []
    for k in range(k0, k1):
        for n, f in drive.items():
            inst.set(n, f(k))
        step(inst, k)
        out.append([inst.get(n) for n in ("w_bit", "w_td", "tau_fric", "i_td")])
    return out


def test_state_save_restore_and_serialize_bit_identical(fmus):
    info = load_fmu(fmus["DrillingRig"])
    drive = {"v_td": lambda k: 12.0 * min(1.0, k / 200)}
    a = start(Instance(info, "a"), speed_loop=False)
    _run(a, 0, 9000, drive)                       # into the first breakaway region
    s = a.call("get", a.fmu.getFMUstate)
    ref = _run(a, 9000, 9400, drive)
    a.call("set", a.fmu.setFMUstate, s)
    assert _run(a, 9000, 9400, drive) == ref      # restore in the same instance
    blob = a.call("ser", a.fmu.serializeFMUstate, s)
    a.call("free", a.fmu.freeFMUstate, s)
    b = start(Instance(info, "b"), speed_loop=False)
    st = b.call("deser", b.fmu.deSerializeFMUstate, blob)
    b.call("set", b.fmu.setFMUstate, st)
    assert _run(b, 9000, 9400, drive) == ref      # into a fresh instance
    a.free()
    b.free()


def test_memory_flat_when_state_saved_every_step(fmus):
    info = load_fmu(fmus["DrillingRig"])
    a = start(Instance(info, "mem"), speed_loop=True)

    def rss():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize()

    for k in range(2000):
        step(a, k)
        s = a.fmu.getFMUstate()
        a.fmu.freeFMUstate(s)
    r0 = rss()
    for k in range(2000, 22000):
        step(a, k)
        s = a.fmu.getFMUstate()
        a.fmu.freeFMUstate(s)
    growth = rss() - r0
    assert growth < 4e6, f"RSS grew by {growth / 1e6:.1f} MB over 20000 state saves"
    a.free()


@pytest.mark.parametrize("name, param, value, words", [
    ("DrillingRig", "J_bit", -1.0, ["J_bit must be > 0", "-1.0"]),
    ("DrillingRig", "R_arm", float("nan"), ["R_arm must be finite", "nan"]),
    ("DrillingRig", "n", 1, ["n must be an integer >= 2", "1"]),
    ("DrillString", "k_string", 0.0, ["k_string must be > 0", "0.0"]),
    ("DCMotor", "L_arm", -1e-3, ["L_arm must be > 0", "-0.001"]),
    ("SpeedController", "y_min", 30.0, ["y_max must be > y_min", "30.0"]),
    ("BitTorqueController", "mode", "sometimes", ["mode must be one of", "sometimes"]),
    # a '%' reaches the host intact (the adapter doubles it for hosts that treat messages as formats)
    ("BitTorqueController", "mode", "50%s%%", ["mode must be one of", "'50%s%%'"]),
])
def test_invalid_parameter_fails_initialization_with_message(fmus, name, param, value, words):
    inst = Instance(load_fmu(fmus[name]), f"bad_{name}")
    with pytest.raises(FmuError) as e:
        start(inst, **{param: value})
    assert e.value.call == "fmi2ExitInitializationMode" and e.value.status == "error"
    for w in words:
        assert w in str(e.value), str(e.value)
    # the host survives: a fresh instance of the same FMU still runs
    ok = start(Instance(load_fmu(fmus[name]), f"ok_{name}"))
    step(ok, 0)
    ok.free()


@pytest.mark.parametrize("name, inp", [("DrillingRig", "v_td"), ("DrillString", "tau_bm"), ("DCMotor", "w"),
                                       ("SpeedController", "u_m"), ("BitTorqueController", "w_bit")])
def test_nonfinite_input_fails_the_step_with_message(fmus, name, inp):
    inst = start(Instance(load_fmu(fmus[name]), f"nan_{name}"))
    step(inst, 0)
    saved = inst.fmu.getFMUstate()
    good = inst.get(inp)
    inst.set(inp, float("nan"))
    with pytest.raises(FmuError) as e:
        step(inst, 1)
    assert e.value.call == "fmi2DoStep" and e.value.status == "error"
    assert f"{inp} must be finite" in str(e.value) and "t = 0.001" in str(e.value)
    # FMI 2.0's way on after fmi2Error: restore a saved state; the instance then steps as before
    inst.fmu.setFMUstate(saved)
    inst.fmu.freeFMUstate(saved)
    assert inst.get(inp) == good
    step(inst, 1)
    inst.free()


def test_status_adapter_is_the_binary_and_pythonfmu_beside_it(fmus):
    import zipfile
    for name, path in fmus.items():
        names = zipfile.ZipFile(path).namelist()
        assert f"binaries/linux64/{name}.so" in names and f"binaries/linux64/{name}_pythonfmu.so" in names


def test_error_message_reaches_host_with_debug_logging_off(fmus):
    """FMI 2.0's loggingOn switches debug logging; an error and its reason must reach the host regardless."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
    md = read_model_description(fmus["DCMotor"])
    got = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: got.append((status, msg.decode())))
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmus["DCMotor"]),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="quiet")
    f.freeLibrary = lambda: None
    f.instantiate(loggingOn=False, callbacks=cb)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f.setReal([vr["R_arm"]], [-2.0])
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException) as e:
        f.exitInitializationMode()
    assert e.value.status == 3, f"status {e.value.status}, log {got}"
    assert any(s == 3 and "R_arm must be > 0" in m and "-2.0" in m for s, m in got), got
    assert not any("Fatal py exception" in m for _, m in got), got
    f.freeInstance()


def test_two_dc_motors_independent_and_all_fmus_together(fmus):
    insts = {n: start(Instance(load_fmu(p), n)) for n, p in fmus.items()}
    m1 = insts["DCMotor"]
    m2 = start(Instance(load_fmu(fmus["DCMotor"]), "DCMotor2"))
    m1.set("v", 3.0)
    m2.set("v", -1.0)
    for k in range(50):
        for i in (*insts.values(), m2):
            step(i, k)
    assert m1.get("i") > 0 > m2.get("i")
    assert m1.get("i") == pytest.approx(3.0 / 0.33 * (1 - np.exp(-0.33 * 0.05 / 1.1e-3)), rel=1e-12)
    assert m2.get("i") == pytest.approx(-1.0 / 0.33 * (1 - np.exp(-0.33 * 0.05 / 1.1e-3)), rel=1e-12)
    for i in (*insts.values(), m2):
        i.free()


def _rig_input(sc):
    if not sc.timed_windows():
        return None
    (a, b, lvl), = sc.timed_windows()
    if sc.params.bm_model == "dc":
        name, v = "v_bm", bit_motor_voltage(sc.params, lvl)
    else:
        name, v = "tau_ext", lvl
    return np.array([(0.0, 0.0), (a, 0.0), (a, v), (b, v), (b, 0.0), (sc.stop_time, 0.0)],
                    dtype=[("time", float), (name, float)])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["baseline", "bit_torque_15s", "bit_torque_accelerating", "baseline_ideal"])
def test_drilling_rig_alone_matches_reference(fmus, name):
    sc = load(name)
    start_values = {"speed_loop": True}
    if sc.params.bm_model != "dc":
        start_values["bm_model"] = sc.params.bm_model
    r = simulate_fmu(str(fmus["DrillingRig"]), start_values=start_values, stop_time=sc.stop_time, step_size=sc.step,
                     output_interval=sc.step, input=_rig_input(sc), output=["w_bit", "w_td", "tau_td", "tau_fric", "i_td"])
    res = {n: r[n] for n in r.dtype.names}
    failures = compare(res, read_csv(REFERENCE_DIR / f"{name}.csv"), w_ref=sc.params.w_ref, windows=sc.windows)
    assert not failures, "; ".join(map(str, failures))


def _component_run(fmus, H, T):
    """The component system by hand: two DCMotor, DrillString, SpeedController (Gauss-Seidel order)."""
    s = start(Instance(load_fmu(fmus["DrillString"]), "string"))
    mt = start(Instance(load_fmu(fmus["DCMotor"]), "td_motor"))
    mb = start(Instance(load_fmu(fmus["DCMotor"]), "bit_motor"))
    pi = start(Instance(load_fmu(fmus["SpeedController"]), "pi"))
    S, MT, MB, PI = s.fmu, mt.fmu, mb.fmu, pi.fmu
    so, si = [s.vr("w_td"), s.vr("w_bit")], [s.vr("tau_td"), s.vr("tau_bm")]
    n = int(round(T / H))
    wb, wt = np.empty(n + 1), np.empty(n + 1)
    for k in range(n + 1):
        wt[k], wb[k] = S.getReal(so)
        if k == n:
            break
        PI.setReal([pi.vr("u_m")], [wt[k]])
        MT.setReal([mt.vr("v"), mt.vr("w")], [PI.getReal([pi.vr("y")])[0], wt[k]])
        MB.setReal([mb.vr("v"), mb.vr("w")], [0.0, wb[k]])
        S.setReal(si, [MT.getReal([mt.vr("tau")])[0], MB.getReal([mb.vr("tau")])[0]])
        for F in (S, MT, MB, PI):
            F.doStep(k * H, H)
    for i in (s, mt, mb, pi):
        i.free()
    return np.arange(n + 1) * H, wb, wt


@pytest.mark.slow
def test_component_system_converges_to_the_reference(fmus, paper):
    from fmu_build.physics.reference import reference_simulate
    tq = np.round(np.arange(0, 10.0 + 1e-9, 1e-3) * 1e3) / 1e3
    ref, _ = reference_simulate(paper, 10.0, tq)
    on_ref = metrics.onset_time(tq, ref["w_bit"], 2.0)
    pre = tq < on_ref - 0.2
    errs = []
    for H in (2.5e-4, 1.25e-4):
        t, wb, wt = _component_run(fmus, H, 10.0)
        idx = np.round(tq / H).astype(int)
        errs.append((np.max(np.abs(wt[idx][pre] - ref["w_td"][pre])), abs(metrics.onset_time(t, wb, 2.0) - on_ref)))
    # first order in the communication step: halving it halves the error
    assert errs[1][0] < 0.6 * errs[0][0] and errs[1][1] < 0.6 * errs[0][1], errs
    assert errs[1][1] < 2e-4, errs


FAIL_AND_FREE = r'''
import gc, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
d = extract(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
failed = 0
for k in range(40):
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=f"bad{k}")
    f.freeLibrary = lambda: None
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["R_arm"]], [-2.0])
    try:
        f.exitInitializationMode()
    except FMICallException as e:
        failed += e.status == 3
    f.freeInstance()
    gc.collect()
    junk = [dict(a=i) for i in range(20000)]
print("cycles with fmi2Error:", failed, flush=True)
os._exit(0)
'''


def test_failed_initializations_do_not_corrupt_the_host(fmus, tmp_path):
    """40 instances failing at exitInitializationMode, each freed: the host's heap stays sound (pythonfmu 0.7's
    exception path broke it within 5 cycles, which is why the slaves fail by logging, not by raising)."""
    script = tmp_path / "fail_and_free.py"
    script.write_text(FAIL_AND_FREE)
    r = subprocess.run([sys.executable, str(script), str(fmus["DCMotor"])], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "cycles with fmi2Error: 40" in r.stdout, r.stdout + r.stderr


WITHOUT_ADAPTER = r'''
import os, sys
sys.path.insert(0, os.getcwd())
from cosim.core.fmi import FmuError, Instance, load_fmu
inst = Instance(load_fmu(sys.argv[1]), "plain")
inst.fmu.setupExperiment(startTime=0.0)
inst.fmu.enterInitializationMode()
inst.set("R_arm", -2.0)
try:
    inst.call("exitInitializationMode", inst.fmu.exitInitializationMode)
    print("no failure")
except FmuError as e:
    print("status", e.status, "|", str(e))
os._exit(0)
'''


def test_without_the_adapter_a_bad_parameter_still_fails_initialization(tmp_path):
    """A binary without the adapter (win64; a build without a C compiler): the slave raises after logging, so
    pythonfmu fails the call (fmi2Fatal) instead of accepting the parameter. In a subprocess: pythonfmu's
    exception path is the one that can damage the host's heap."""
    from fmu_build.build import build
    fmu = build("DCMotor", tmp_path / "plain", adapter=None)
    script = tmp_path / "plain.py"
    script.write_text(WITHOUT_ADAPTER)
    r = subprocess.run([sys.executable, str(script), str(fmu)], capture_output=True, text=True, timeout=300)
    assert "status fatal" in r.stdout and "R_arm must be > 0" in r.stdout, r.stdout + r.stderr


def test_reset_after_a_failed_initialization_gives_a_working_instance(fmus):
    """FMI 2.0's way on after fmi2Error at initialization: fmi2Reset, then initialize again with good values."""
    inst = Instance(load_fmu(fmus["DCMotor"]), "reset_me")
    with pytest.raises(FmuError) as e:
        start(inst, R_arm=-1.0)
    assert e.value.status == "error"
    inst.call("fmi2Reset", inst.fmu.reset)
    start(inst, v=3.0)
    for k in range(50):
        step(inst, k)
    assert inst.get("i") == pytest.approx(3.0 / 0.33 * (1 - np.exp(-0.33 * 0.05 / 1.1e-3)), rel=1e-12)
    inst.free()


def _raw_instance(path, name, logging_on, got):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
    md = read_model_description(path)
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: got.append(
        (status, (cat or b"").decode(), msg.decode())))
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    f.freeLibrary = lambda: None
    f.instantiate(loggingOn=logging_on, callbacks=cb)
    f._keep = cb                                   # the callbacks must outlive the instance
    return f, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("logging_on, categories, info_expected", [
    (False, None, False),                # debug logging off: no debug message, errors still (other test)
    (True, None, True),                  # on, all categories
    (True, ["logAll"], True),            # on, the category of the message
    (True, ["logStatusError"], False),   # on, another category: filtered, but errors pass (checked below)
])
def test_debug_log_follows_logging_on_and_categories(fmus, logging_on, categories, info_expected):
    got = []
    f, vr = _raw_instance(fmus["DrillingRig"], "dbg", logging_on, got)
    if categories is not None:
        f.setDebugLogging(True, categories)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    info = [m for s, c, m in got if s == 0 and "initialized" in m]
    assert bool(info) == info_expected, got
    if info_expected:
        assert "20 elements" in info[0] and "internal step <= 0.002 s" in info[0]
    f.setReal([vr["v_td"]], [float("nan")])
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException) as e:
        f.doStep(0.0, 1e-3)
    assert e.value.status == 3
    assert any(s == 3 and "v_td must be finite" in m for s, c, m in got), got   # errors always pass
    f.freeInstance()


def test_wrong_variable_access_is_fmi2error_naming_it(fmus):
    """A host's wrong call (unknown value reference, wrong type, a fixed parameter after initialization) is an
    fmi2Error that says what was wrong; the instance still steps afterwards (nothing raised into pythonfmu)."""
    from fmpy.fmi1 import FMICallException
    inst = start(Instance(load_fmu(fmus["DrillingRig"]), "access"))
    f = inst.fmu
    cases = [
        (lambda: f.getReal([99999]), "fmi2GetReal: not a Real: value reference 99999 (no such variable)"),
        (lambda: f.setReal([99999], [1.0]), "fmi2SetReal: not a Real input or parameter: value reference 99999"),
        (lambda: f.getInteger([inst.vr("J_bit")]), "is not of type Integer"),
        (lambda: f.setReal([inst.vr("J_bit")], [1.0]), "fixed parameter(s) ['J_bit'] can be set only before"),
        (lambda: f.setString([inst.vr("friction")], ["karnopp"]), "fixed parameter(s) ['friction']"),
        (lambda: f.setInteger([inst.vr("n")], [5]), "fixed parameter(s) ['n']"),
    ]
    for call, words in cases:
        with pytest.raises(FMICallException) as e:
            call()
        assert e.value.status == 3, (words, inst.log[-2:])
        assert words in inst.log[-1][2], (words, inst.log[-1])
    f.setReal([inst.vr("mu_brk")], [0.5])          # a tunable one is fine
    for k in range(5):
        step(inst, k)
    assert inst.get("J_bit") == pytest.approx(0.01555819)   # the refused setReal changed nothing
    inst.free()


def test_foreign_or_corrupt_state_is_refused_and_changes_nothing(fmus):
    """fmi2SetFMUstate with a state of another FMU, or fmi2DeSerializeFMUstate of bytes that are no state:
    fmi2Error at the set, naming the reason; the instance goes on from its own state."""
    from fmpy.fmi1 import FMICallException
    rig = start(Instance(load_fmu(fmus["DrillingRig"]), "state_rig"))
    motor = start(Instance(load_fmu(fmus["DCMotor"]), "state_motor"))
    for k in range(20):
        step(rig, k)
    step(motor, 0)
    w = rig.get("w_td")
    with pytest.raises(FMICallException) as e:
        rig.fmu.setFMUstate(rig.fmu.deSerializeFMUstate(motor.fmu.serializeFMUstate(motor.fmu.getFMUstate())))
    assert e.value.status == 3 and "a state of 'DCMotor', not of DrillingRig" in rig.log[-1][2], rig.log[-1]
    junk = rig.fmu.deSerializeFMUstate(b"\x00 not json")
    with pytest.raises(FMICallException) as e:
        rig.fmu.setFMUstate(junk)
    assert e.value.status == 3 and "not one of drillsim" in rig.log[-1][2], rig.log[-1]
    assert rig.get("w_td") == w
    step(rig, 20)
    assert rig.get("w_td") != w                  # still stepping from its own state
    rig.free()
    motor.free()


ONE_SIMULATION = r'''
import sys
from fmpy import simulate_fmu
simulate_fmu(sys.argv[1], stop_time=0.05, step_size=0.01)
print("done", flush=True)
'''


@pytest.mark.slow
@pytest.mark.skipif(__import__("shutil").which("valgrind") is None,
                    reason="valgrind is not installed: the exit-time use-after-free check needs it")
def test_no_use_after_free_at_exit_under_valgrind(fmus, tmp_path):
    """pythonfmu 0.7 releases its interpreter state twice at exit (its library destructor
    finalizePythonInterpreter works on a destroyed static): valgrind reports an invalid read there with
    pythonfmu's own binary; the adapter's exit handler releases it once, first, and valgrind reports nothing."""
    import os
    from fmu_build.build import build
    script = tmp_path / "one.py"
    script.write_text(ONE_SIMULATION)
    plain = build("DCMotor", tmp_path / "plain", adapter=None)
    env = dict(os.environ, PYTHONMALLOC="malloc")
    reports = {}
    for name, fmu in (("adapter", fmus["DCMotor"]), ("plain", plain)):
        r = subprocess.run(["valgrind", "--error-limit=no", sys.executable, str(script), str(fmu)], env=env,
                           capture_output=True, text=True, timeout=600)
        assert "done" in r.stdout, (name, r.stdout[-500:], r.stderr[-2000:])
        reports[name] = r.stderr
    assert "finalizePythonInterpreter" in reports["plain"]        # the check can see the bug ...
    assert "finalizePythonInterpreter" not in reports["adapter"]  # ... and it is gone with the adapter


REPEATED_SIMULATE = r'''
import sys
from fmpy import simulate_fmu
for k in range(3):      # FMPy frees the instance and unloads the FMU's library after each run
    r = simulate_fmu(sys.argv[1], stop_time=0.5, step_size=0.01)
print("w_td", r["w_td"][-1], flush=True)
'''


def test_fmpy_simulate_fmu_repeatedly_then_a_normal_exit(fmus, tmp_path):
    """Three fmpy.simulate_fmu runs in one process, then the interpreter's normal teardown, five times: with
    pythonfmu's own binary such processes aborted at exit ("corrupted double-linked list", the double release
    the valgrind test shows; 6 of 6 runs of this test failed before the adapter's exit handler)."""
    script = tmp_path / "repeat.py"
    script.write_text(REPEATED_SIMULATE)
    for _ in range(5):
        r = subprocess.run([sys.executable, str(script), str(fmus["DrillingRig"])], capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0 and "w_td" in r.stdout, (r.returncode, r.stdout[-500:], r.stderr[-500:])


def test_build_without_a_working_c_compiler_warns_and_keeps_pythonfmus_binary(tmp_path, monkeypatch):
    import zipfile
    from fmu_build.build import build, compile_adapter
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.warns(UserWarning, match="compiling the status adapter failed|no C compiler"):
        assert compile_adapter(tmp_path) is None
    with pytest.warns(UserWarning, match="fmi2Fatal/fmi2Discard instead of fmi2Error"):
        fmu = build("DCMotor", tmp_path / "fmus")
    names = zipfile.ZipFile(fmu).namelist()
    assert "binaries/linux64/DCMotor.so" in names and "binaries/linux64/DCMotor_pythonfmu.so" not in names
    assert "resources/drillsim_status_adapter.txt" not in names
