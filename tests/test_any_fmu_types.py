"""The master on FMUs that were not written here (issue 10): every FMI 2.0 type, every legal model structure, a
consistent start, an FMU that ends the run, the capability flags. The FMUs are one small C source
(tests/cfmu/typed/Typed.c) compiled here and packed with one model description per case
(tests/cfmu/typed/model.py). Results are compared value by value, the t = 0 row included, with hand-written
``fmpy.fmi2.FMU2Slave`` loops of the same system, and single FMUs with ``fmpy.simulate_fmu``."""
import importlib.util
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

from cosim.core.master import run
from cosim.core.plan import compile_plan
from cosim.core.results import CsvWriter, MatWriter, MemoryWriter
from cosim.core.system import Component, Connection, Event, Signal, System, SystemConfigError

HERE = Path(__file__).parent / "cfmu" / "typed"
spec = importlib.util.spec_from_file_location("typed_model", HERE / "model.py")
model = importlib.util.module_from_spec(spec)
spec.loader.exec_module(model)

OUTPUTS = ["r_out", "r_state", "i_out", "e_out", "b_out", "s_out"]


@pytest.fixture(scope="module")
def typed(compile_c_fmu):
    """{case: path of its .fmu}"""
    return compile_c_fmu(HERE / "Typed.c", {case: model.model_description(case) for case in model.CASES})


def test_the_test_fmus_are_valid(typed):
    for case, fmu in typed.items():
        assert validate_fmu(str(fmu)) == [], case


# --- a hand-written FMPy loop: the reference for systems of Typed instances ------------------------------------

class Hand:
    """One FMU2Slave per instance, driven as a careful master would: the set/get call per type."""

    def __init__(self, fmu, names, tmp):
        md = read_model_description(str(fmu))
        d = extract(str(fmu), str(tmp / f"hand_{fmu.stem}"))
        self.md, self.v = md, {v.name: v for v in md.modelVariables}
        self.s = {n: FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=n) for n in names}
        for f in self.s.values():
            f.instantiate()
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()

    def set(self, n, name, value):
        v, f = self.v[name], self.s[n]
        {"Real": f.setReal, "Integer": f.setInteger, "Enumeration": f.setInteger, "Boolean": f.setBoolean,
         "String": f.setString}[v.type]([v.valueReference], [value])

    def get(self, n, name):
        v, f = self.v[name], self.s[n]
        x = {"Real": f.getReal, "Integer": f.getInteger, "Enumeration": f.getInteger, "Boolean": f.getBoolean,
             "String": f.getString}[v.type]([v.valueReference])[0]
        return bool(x) if v.type == "Boolean" else x.decode() if isinstance(x, bytes) else x

    def free(self):
        for f in self.s.values():
            f.terminate()
            f.freeInstance()


def a_inputs(t):
    """The signals on a: a ramp, and steps of the other types."""
    return {"r_in": min(t, 0.5) * 2.0, "i_in": 1 if t < 0.3 - 1e-12 else 3, "e_in": 1 if t < 0.6 - 1e-12 else 3,
            "b_in": t >= 0.4 - 1e-12, "s_in": "x"}


A_SIGNALS = [Signal("a.r_in", "ramp", {"t0": 0.0, "t1": 0.5, "v0": 0.0, "v1": 1.0}),
             Signal("a.i_in", "step", {"time": 0.3, "before": 1, "after": 3}),
             Signal("a.e_in", "step", {"time": 0.6, "before": "low", "after": "high"}),
             Signal("a.b_in", "step", {"time": 0.4, "before": False, "after": True}),
             Signal("a.s_in", "constant", {"value": "x"})]
CHAIN = [Connection("a.r_out", "b.r_in", 2.0, 1.0), Connection("a.i_out", "b.i_in"),
         Connection("a.e_out", "b.e_in"), Connection("a.b_out", "b.b_in"), Connection("a.s_out", "b.s_in")]
PARAMS = {"a": {"gain": 3.0, "bias": 0.5, "x0": 2.0}, "b": {"gain": -1.5, "bias": 0.25}}


def b_inputs(h, n="a"):
    return {"r_in": 2.0 * h.get(n, "r_out") + 1.0, "i_in": h.get(n, "i_out"), "e_in": h.get(n, "e_out"),
            "b_in": h.get(n, "b_out"), "s_in": h.get(n, "s_out")}


def hand_chain(fmu, tmp, algorithm, h=0.1, n=10):
    """a (signals) -> b (every type), recorded at every step."""
    x = Hand(fmu, ["a", "b"], tmp)
    for name, ps in PARAMS.items():
        for k, v in ps.items():
            x.set(name, k, v)

    def settle(t):                      # inputs at t, outputs in order a then b
        for k, v in a_inputs(t).items():
            x.set("a", k, v)
        for k, v in b_inputs(x).items():
            x.set("b", k, v)

    def row(t):
        return (t, *[x.get(i, o) for i in ("a", "b") for o in OUTPUTS])
    settle(0.0)
    for f in x.s.values():
        f.exitInitializationMode()
    settle(0.0)
    rows = [row(0.0)]
    for k in range(n):
        t = k * h
        x.s["a"].doStep(t, h)
        if algorithm == "gauss-seidel":       # b steps with a's outputs after a's step
            for kk, v in b_inputs(x).items():
                x.set("b", kk, v)
        x.s["b"].doStep(t, h)
        settle((k + 1) * h)             # time on the grid k h, as the master's
        rows.append(row((k + 1) * h))
    x.free()
    return rows


def chain_system(fmu, algorithm, **kw):
    return System({"a": Component("a", fmu, 1, dict(PARAMS["a"])), "b": Component("b", fmu, 1, dict(PARAMS["b"]))},
                  list(CHAIN), list(A_SIGNALS), [], [f"{i}.{o}" for i in ("a", "b") for o in OUTPUTS],
                  algorithm, 0.1, 1.0, 0.1, **kw)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_every_type_through_connections_equals_a_hand_loop(typed, tmp_path, algorithm):
    m = MemoryWriter()
    r = run(chain_system(typed["Typed"], algorithm), writers=[m])
    assert r.success, r.message
    ref = hand_chain(typed["Typed"], tmp_path, algorithm)
    assert len(m.rows) == len(ref) == 11
    for got, want in zip(m.rows, ref):
        assert list(got) == list(want), (got, want)
    assert {type(v) for v in m.rows[-1][1:]} == {float, int, bool, str}


def test_first_point_is_consistent(typed):
    """t = 0: b's feedthrough output is computed from a's initial output through the connection's transform
    (before, b showed 0 x 2 + 1)."""
    m = MemoryWriter()
    r = run(chain_system(typed["Typed"], "jacobi"), writers=[m])
    assert r.success, r.message
    row = dict(zip(m.names, m.rows[0]))
    a_out = 3.0 * 0.0 + 0.5                      # a.r_in = ramp(0) = 0
    assert row["a.r_out"] == a_out
    assert row["b.r_out"] == -1.5 * (2.0 * a_out + 1.0) + 0.25
    assert row["a.r_state"] == 2.0               # x0
    assert row["b.s_out"] == "x/1/1" and row["b.i_out"] == 1 and row["b.b_out"] is False and row["b.e_out"] == 1


def test_single_fmu_equals_simulate_fmu(typed):
    start = {"r_in": 1.5, "gain": 2.0, "bias": -1.0, "x0": 0.5, "i_in": 4, "e_in": 2, "b_in": True}
    ref = simulate_fmu(str(typed["Typed"]), start_values=start, output=OUTPUTS[:-1], step_size=0.1,
                       stop_time=1.0, output_interval=0.1, fmi_type="CoSimulation")
    m = MemoryWriter()
    s = System({"u": Component("u", typed["Typed"], 1, start)}, [], [], [], [f"u.{o}" for o in OUTPUTS[:-1]],
               "gauss-seidel", 0.1, 1.0, 0.1)
    r = run(s, writers=[m])
    assert r.success, r.message
    got = m.array()
    assert len(got) == len(ref) == 11
    np.testing.assert_allclose(got["time"], ref["time"], rtol=1e-15)   # FMPy sums its steps, we take k h
    for o in OUTPUTS[:-1]:
        if o in ("r_out", "r_state"):
            np.testing.assert_allclose(got[f"u.{o}"], ref[o], rtol=1e-15, err_msg=o)
        else:
            np.testing.assert_array_equal(got[f"u.{o}"], ref[o], err_msg=o)
        assert got[f"u.{o}"].dtype == ref[o].dtype, o


def test_typed_results_in_csv_and_mat(typed, tmp_path):
    """CSV: Integers as numbers, Booleans 0/1, Strings quoted (the csv module and pandas read them; fmpy.util's
    reader takes numbers only, so it reads a CSV without String columns); MAT: the numeric columns, the String
    ones left out and named."""
    import csv as csvmod
    from fmpy.util import read_csv
    from scipy.io import loadmat
    csv, mat = CsvWriter(tmp_path / "r.csv"), MatWriter(tmp_path / "r.mat")
    m = MemoryWriter()
    assert run(chain_system(typed["Typed"], "gauss-seidel"), writers=[csv, mat, m]).success
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csvmod.DictReader(f))
    assert [r["b.s_out"] for r in rows] == list(m.col("b.s_out")) and rows[1]["b.s_out"] == "x/1/2"
    assert [int(r["b.i_out"]) for r in rows] == list(m.col("b.i_out"))
    assert [r["a.b_out"] == "1" for r in rows] == list(m.col("a.b_out"))
    s = chain_system(typed["Typed"], "gauss-seidel")
    s.record = [r for r in s.record if not r.endswith("s_out")]
    assert run(s, writers=[CsvWriter(tmp_path / "n.csv")]).success
    back = read_csv(str(tmp_path / "n.csv"))
    np.testing.assert_array_equal(back["b.i_out"], m.col("b.i_out"))
    np.testing.assert_array_equal(back["a.b_out"].astype(bool), m.col("a.b_out"))
    assert mat.skipped == ["a.s_out", "b.s_out"]
    d = loadmat(str(tmp_path / "r.mat"))
    names = ["".join(c).strip() for c in zip(*d["name"])]        # Atrajectory layout: one name per column
    assert "b.s_out" not in names and "b.i_out" in names and len(names) == 1 + 2 * 5
    assert d["data_2"].shape == (len(names), 11)
    np.testing.assert_array_equal(d["data_2"][names.index("b.i_out")], m.col("b.i_out"))


# --- validation: nothing converted silently ------------------------------------------------------------------

@pytest.mark.parametrize("where, value, words", [
    ("i_in", 2.7, "i_in (Integer) takes a whole number, got 2.7"),
    ("b_in", "yes", "b_in (Boolean) takes true or false, got 'yes'"),
    ("b_in", 1, "b_in (Boolean) takes true or false, got 1"),
    ("e_in", 7, "e_in (Enumeration) takes one of the values [1, 2, 3]"),
    ("e_in", "top", "e_in (Enumeration) takes one of ['high', 'low', 'mid']"),
    ("s_in", 3, "s_in (String) takes a text, got 3"),
    ("r_in", True, "r_in (Real) takes a number, got True"),
    ("gain", 20.0, "gain (Real) must lie in [-10, 10], got 20.0"),
])
def test_wrong_values_are_refused_naming_variable_type_value(typed, where, value, words):
    s = System({"u": Component("u", typed["Typed"], 1, {where: value})}, [], [], [], None, "jacobi", 0.1, 1.0,
               0.1)
    with pytest.raises(SystemConfigError) as e:
        s.validate()
    assert words in str(e.value)


def test_wrong_signals_and_events_are_refused(typed):
    s = System({"u": Component("u", typed["Typed"])}, [],
               [Signal("u.i_in", "ramp", {"t0": 0, "t1": 1, "v0": 0, "v1": 2}),
                Signal("u.b_in", "step", {"time": 0.5, "before": 0, "after": 1})],
               [Event(0.5, "u.e_in", 2.5)], None, "jacobi", 0.1, 1.0, 0.1)
    with pytest.raises(SystemConfigError) as e:
        s.validate()
    msg = str(e.value)
    assert "a ramp signal drives Real inputs, i_in is Integer" in msg
    assert "before: b_in (Boolean) takes true or false, got 0" in msg
    assert "event on 'u.e_in' at 0.5 s: e_in (Enumeration) takes a whole number, got 2.5" in msg


def test_connections_of_other_types_keep_their_rules(typed):
    fmu = typed["Typed"]
    s = System({"a": Component("a", fmu), "b": Component("b", fmu)},
               [Connection("a.i_out", "b.r_in"), Connection("a.b_out", "b.b_in", 2.0, 0.0)], [], [], None,
               "jacobi", 0.1, 1.0, 0.1)
    with pytest.raises(SystemConfigError) as e:
        s.validate()
    assert "types differ (Integer -> Real)" in str(e.value)
    assert "a factor or offset needs Real variables, a.b_out is Boolean" in str(e.value)


def test_table_signal_on_integer_holds_values(typed, tmp_path):
    (tmp_path / "tab.csv").write_text('"time","n"\n0,1\n0.25,5\n0.55,2\n')
    from cosim.core.system import parse_system
    s = parse_system({"instances": {"u": {"fmu": str(typed["Typed"])}},
                      "signals": [{"to": "u.i_in", "kind": "table", "file": "tab.csv", "column": "n"}],
                      "record": {"signals": ["u.i_out"]}}, 1.0, 0.1, 0.1, base=tmp_path)
    m = MemoryWriter()
    assert run(s, writers=[m]).success
    # i_out = i_in + steps done; i_in held: 1 until 0.25, 5 until 0.55, then 2 (set at the start of each step)
    # and the row at t_j is recorded after the inputs at t_j are set (i_out feeds through): held(t_j) + j
    held = [1, 1, 1, 5, 5, 5, 2, 2, 2, 2, 2]
    assert list(m.col("u.i_out")) == [held[j] + j for j in range(11)]


# --- model structure ------------------------------------------------------------------------------------------

def test_outputs_without_dependencies_mean_every_input(typed, tmp_path):
    """NoDeps declares no dependencies attribute: every output depends on every input. b is declared before a
    but fed by it, so a is refreshed first; the results equal the hand loop of the fully declared FMU."""
    fmu = typed["NoDeps"]
    s = chain_system(fmu, "gauss-seidel")
    s.instances = {"b": s.instances["b"], "a": s.instances["a"]}
    plan = compile_plan(s, s.validate())
    assert plan.order == ["a", "b"] and all(sl.feed for sl in plan.slots)
    m = MemoryWriter()
    assert run(s, writers=[m]).success
    ref = hand_chain(fmu, tmp_path, "gauss-seidel")
    names = m.names
    for got, want in zip(m.rows, ref):
        g = dict(zip(names, got))
        assert [g["time"]] + [g[f"{i}.{o}"] for i in ("a", "b") for o in OUTPUTS] == list(want)
    loop = System({"a": Component("a", fmu), "b": Component("b", fmu)},
                  [Connection("a.r_out", "b.r_in"), Connection("b.r_state", "a.r_in")], [], [], None,
                  "jacobi", 0.1, 1.0, 0.1)
    with pytest.raises(SystemConfigError, match="algebraic loop through instances"):
        compile_plan(loop, loop.validate())
    ok = System({"a": Component("a", typed["Typed"]), "b": Component("b", typed["Typed"])},
                loop.connections, [], [], None, "jacobi", 0.1, 1.0, 0.1)
    assert compile_plan(ok, ok.validate()).order == ["a", "b"]     # r_state has no feedthrough: no loop


def _init_loop(fmu, gain_a, gain_b):
    return System({"a": Component("a", fmu, 1, {"gain": gain_a, "bias": 1.0}),
                   "b": Component("b", fmu, 1, {"gain": gain_b, "bias": 2.0})},
                  [Connection("a.r_out", "b.r_in"), Connection("b.r_out", "a.r_in")], [], [],
                  ["a.r_out", "b.r_out"], "jacobi", 0.1, 0.2, 0.1)


def test_initial_values_in_a_loop_settle_to_the_fixed_point(typed):
    """InitLoop's outputs declare no feedthrough but its initial unknowns do: a and b form a loop only in
    initialization mode. r_a = 0.5 r_b + 1, r_b = 0.5 r_a + 2: r_a = 8/3, r_b = 10/3."""
    m = MemoryWriter()
    r = run(_init_loop(typed["InitLoop"], 0.5, 0.5), writers=[m])
    assert r.success, r.message
    t0 = dict(zip(m.names, m.rows[0]))
    assert t0["a.r_out"] == pytest.approx(8 / 3, rel=1e-9) and t0["b.r_out"] == pytest.approx(10 / 3, rel=1e-9)


def test_initial_loop_that_does_not_settle_is_named(typed):
    r = run(_init_loop(typed["InitLoop"], 1.0, 1.0), writers=[MemoryWriter()])
    assert not r.success
    assert "instances ['a', 'b'] depend on each other" in r.message and "did not settle in 100" in r.message


# --- an FMU that ends the run, or fails ----------------------------------------------------------------------

def test_fmu_that_ends_the_run_ends_it_normally(typed):
    s = System({"u": Component("u", typed["Typed"], 1, {"stop_at": 0.55, "r_in": 1.0})}, [], [], [],
               ["u.r_state", "u.i_out"], "gauss-seidel", 0.1, 1.0, 0.1)
    m = MemoryWriter()
    r = run(s, writers=[m])
    assert r.success, r.message
    assert r.ended_by == {"instance": "u", "time": pytest.approx(0.55)} and r.t_end == pytest.approx(0.55)
    assert "instance 'u' ended the run at t = 0.55 s" in r.message
    ref = simulate_fmu(str(typed["Typed"]), start_values={"stop_at": 0.55, "r_in": 1.0},
                       output=["r_state", "i_out"], step_size=0.1, stop_time=1.0, output_interval=0.1,
                       fmi_type="CoSimulation")
    got = m.array()
    np.testing.assert_allclose(got["time"], ref["time"], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(got["u.r_state"], ref["r_state"])
    assert got["time"][-1] == pytest.approx(0.55) and got["u.r_state"][-1] == pytest.approx(0.55)


def test_discard_without_terminated_stays_a_failure(typed):
    s = System({"u": Component("u", typed["Typed"], 1, {"fail_at": 0.35})}, [], [], [], ["u.r_state"],
               "gauss-seidel", 0.1, 1.0, 0.1)
    r = run(s, writers=[MemoryWriter()])
    assert not r.success and r.error.status == "discard" and r.error.call == "fmi2DoStep"
    assert "cannot step past fail_at" in r.message and r.t_end == pytest.approx(0.3)


# --- capability flags ----------------------------------------------------------------------------------------

def test_once_per_process_and_execution_tool_are_refused(typed):
    s = System({"a": Component("a", typed["Once"]), "b": Component("b", typed["Once"])}, [], [], [], None,
               "jacobi", 0.1, 1.0, 0.1)
    with pytest.raises(SystemConfigError, match=r"can be instantiated only once per process"):
        s.validate()
    one = System({"a": Component("a", typed["Once"])}, [], [], [], None, "jacobi", 0.1, 1.0, 0.1)
    assert run(one, writers=[MemoryWriter()]).success
    tool = System({"a": Component("a", typed["NeedsTool"])}, [], [], [], None, "jacobi", 0.1, 1.0, 0.1)
    with pytest.raises(SystemConfigError, match=r"needs its execution tool \(needsExecutionTool\)"):
        tool.validate()


def test_input_derivatives_extrapolate_connected_inputs(typed):
    """a.r_out ramps (a.r_in is a ramp signal); b integrates it. With input derivatives b sees the first-order
    extrapolation of its input over each step: exact for a ramp from the second step on."""
    fmu = typed["Typed"]

    def system(on):
        return System({"a": Component("a", fmu), "b": Component("b", fmu)}, [Connection("a.r_out", "b.r_in")],
                      [Signal("a.r_in", "ramp", {"t0": 0.0, "t1": 10.0, "v0": 0.0, "v1": 10.0})], [],
                      ["b.r_state"], "jacobi", 0.1, 1.0, 0.1, input_derivatives=on)
    exact = 0.5 * 1.0 ** 2                     # integral of t over [0, 1]
    off, on = MemoryWriter(), MemoryWriter()
    assert run(system(False), writers=[off]).success and run(system(True), writers=[on]).success
    err_off, err_on = abs(off.col("b.r_state")[-1] - exact), abs(on.col("b.r_state")[-1] - exact)
    assert err_off == pytest.approx(0.05, rel=1e-6)         # held input: the lagging rectangle rule
    assert err_on == pytest.approx(0.5 * 0.1 ** 2, rel=1e-6)   # only the first step, before two points exist


# --- broken FMUs ---------------------------------------------------------------------------------------------

def _repack(src, dst, binaries):
    with zipfile.ZipFile(src) as z:
        md = z.read("modelDescription.xml")
    with zipfile.ZipFile(dst, "w") as z:
        z.writestr("modelDescription.xml", md)
        for name, data in binaries.items():
            z.writestr(name, data)
    return dst


def test_missing_wrong_platform_or_corrupt_binary_is_named(typed, tmp_path):
    import fmpy
    nobin = _repack(typed["Typed"], tmp_path / "nobin.fmu", {})
    win = _repack(typed["Typed"], tmp_path / "win.fmu", {"binaries/win64/Typed.dll": b"MZ"})
    bad = _repack(typed["Typed"], tmp_path / "bad.fmu", {f"binaries/{fmpy.platform}/Typed.so": b"not an ELF file" * 100})
    for fmu, words in ((nobin, "has binaries for: none"), (win, "has binaries for: ['win64']")):
        s = System({"u": Component("u", fmu)}, [], [], [], None, "jacobi", 0.1, 1.0, 0.1)
        with pytest.raises(SystemConfigError) as e:
            s.validate()
        assert f"no binary for this platform (binaries/{fmpy.platform}/Typed.so)" in str(e.value)
        assert words in str(e.value)
    r = run(System({"u": Component("u", bad)}, [], [], [], None, "jacobi", 0.1, 1.0, 0.1), writers=[MemoryWriter()])
    assert not r.success and r.error.instance == "u"
    assert f"bad.fmu: cannot load binaries/{fmpy.platform}/Typed.so" in r.message and "ELF" in r.message


def test_typed_system_through_ssp_equals_the_system(typed, tmp_path):
    """Typed connectors, typed parameter bindings and typed constant inputs survive an SSP export and import:
    the imported system's run equals the original's value by value."""
    from cosim.interop.ssp import export_ssp, import_ssp
    sig = [Signal("a.r_in", "constant", {"value": 0.75}), Signal("a.i_in", "constant", {"value": 4}),
           Signal("a.e_in", "constant", {"value": "mid"}), Signal("a.b_in", "constant", {"value": True}),
           Signal("a.s_in", "constant", {"value": "y"})]
    s = System({"a": Component("a", typed["Typed"], 1, {"gain": 3.0, "x0": 2.0}),
                "b": Component("b", typed["Typed"], 1, {"bias": 0.25})}, list(CHAIN), sig, [],
               [f"{i}.{o}" for i in ("a", "b") for o in OUTPUTS], "jacobi", 0.1, 1.0, 0.1)
    p = export_ssp(s, tmp_path / "typed.ssp", name="typed")
    with zipfile.ZipFile(p) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    for t in ("Integer", "Boolean", "String"):
        assert f"<ssc:{t}" in ssd, t
    back = import_ssp(p)
    back.record = list(s.record)
    assert {c.dst: c.src for c in back.connections} == {c.dst: c.src for c in s.connections}
    got, want = MemoryWriter(), MemoryWriter()
    assert run(back, writers=[got]).success and run(s, writers=[want]).success
    assert got.rows == want.rows and got.rows[-1][-1] == "y/4/14"
