"""The fast stepper against the independent reference solver and the stored reference traces."""
import json
from pathlib import Path

import numpy as np
import pytest

from cosim.rig.compare import compare, load_tolerances
from cosim.studies.reference_traces import reference_scenarios, SIGNALS, reference_for
from cosim.core.results import read_csv
from cosim.rig.scenario import load
from fmu_build.physics import metrics
from fmu_build.physics.simulate import simulate

from cosim.rig.compare import REFERENCE_DIR as REF


def test_every_reference_scenario_has_a_trace():
    names = reference_scenarios()
    assert {"baseline", "bit_torque_15s", "bit_torque_14s", "bit_torque_13_25s", "bit_torque_accelerating"} <= set(names)
    for n in names:
        d = read_csv(REF / f"{n}.csv")
        assert list(d) == ["time", *SIGNALS]
        meta = json.loads((REF / f"{n}.json").read_text())
        assert meta["rtol"] == 1e-10 and meta["signals"] == list(SIGNALS)
        # the reference's own convergence: 10x looser rtol moves nothing that matters
        c = meta["convergence"]
        assert abs(c["onset_shift_s"]) < 1e-5 and c["breakaway_max_shift_s"] < 1e-4
        assert c["max_abs_diff_before_onset"]["w_bit"] < 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("name", reference_scenarios())
def test_fast_stepper_matches_reference(name):
    sc = load(name)
    ref = read_csv(REF / f"{name}.csv")
    r = simulate(sc.params, sc.stop_time, sc.step, bit=sc.bit_controller(), h_max=sc.h_max)
    failures = compare(r, ref, w_ref=sc.params.w_ref, windows=sc.windows)
    assert not failures, f"{name}: " + "; ".join(map(str, failures))


@pytest.mark.slow
def test_compare_catches_a_coarse_step():
    """The comparison is not toothless: a 5 ms internal step in the ideal-source baseline fails it."""
    sc = load("baseline_ideal")
    ref = read_csv(REF / "baseline_ideal.csv")
    r = simulate(sc.params, sc.stop_time, 5e-3, h_max=5e-3)
    failures = compare(r, ref, w_ref=sc.params.w_ref, windows=sc.windows)
    assert any("breakaway" in f.what or "period" in f.what for f in failures)


@pytest.mark.slow
def test_stored_trace_is_what_the_reference_solver_gives():
    """Regenerating (here on a shorter span) reproduces the stored trace: the traces are not stale."""
    sig, _ = reference_for("baseline")
    ref = read_csv(REF / "baseline.csv")
    for s in ("w_bit", "w_td", "tau_td"):
        np.testing.assert_allclose(sig[s], ref[s], rtol=1e-7, atol=1e-7, err_msg=f"{s} differs from the stored trace")


@pytest.mark.slow
def test_fast_stepper_second_order_in_slip():
    """Halving the internal step cuts the onset and period error vs the reference by about 4x (2nd order)."""
    sc = load("baseline")
    sig, _ = reference_for("baseline", interval=1e-3)
    on_ref = metrics.onset_time(sig["time"], sig["w_bit"], 2.0)
    errs = []
    for h in (4e-3, 2e-3):
        r = simulate(sc.params, 12.0, h, h_max=h)
        errs.append(abs(metrics.onset_time(r["time"], r["w_bit"], 2.0) - on_ref))
    assert errs[1] < errs[0] / 2.5, errs


def _tolerance_lines(path):
    """(table, key) -> the text of the line that sets it, in the tolerances file (top-level keys: table "")."""
    import re
    table, lines = "", {}
    for line in Path(path).read_text().splitlines():
        s = line.strip()
        head = re.fullmatch(r"\[([\w.]+)\]\s*(#.*)?", s)
        if head:
            table = head.group(1)
        elif s and not s.startswith("#"):
            key = re.match(r"([\w-]+)\s*=", s)
            assert key, f"unexpected line in the tolerances file: {line!r}"
            lines[table, key.group(1)] = line
    return lines


def _comment_reason(line):
    """The reason written after a scalar tolerance: ``value  # unit: reason``; '' when there is none."""
    import re
    if "#" not in line:
        return ""
    m = re.fullmatch(r"\s*[^:]*?:\s*(.*)", line.split("#", 1)[1])       # strip the unit before the first ':'
    return m.group(1).strip() if m else ""


def test_tolerances_have_reasons():
    """Every entry of every table of tolerances.toml (and each top-level one) says why it is what it is: an
    inline table by its ``reason``, a number by its comment ``# unit: reason``."""
    from cosim.rig.compare import TOLERANCES
    tol = load_tolerances()
    lines = _tolerance_lines(TOLERANCES)
    entries, missing = [], []

    def walk(table, d):
        for key, v in d.items():
            where = f"{table}.{key}" if table else key
            if isinstance(v, dict) and (table, key) not in lines:      # a [table] of its own: its entries
                walk(where, v)
                continue
            assert (table, key) in lines, f"{where}: not found on a line of its own in {TOLERANCES}"
            entries.append(where)
            if isinstance(v, dict):
                reason = v.get("reason")
                ok = isinstance(reason, str) and len(reason.split()) >= 3
            else:
                reason = _comment_reason(lines[table, key])
                ok = len(reason.split()) >= 3 and any(c.isalpha() for c in reason)
            if not ok:
                missing.append(f"{where} (reason: {reason!r})")

    walk("", tol)
    assert set(tol) >= {"pointwise", "features", "band"} and len(entries) >= 15, entries
    assert not missing, "tolerances without a reason: " + "; ".join(missing)
