"""The paper's findings, asserted claim by claim (the report's own numbers)."""
import pytest

from cosim.studies.paper import report
from cosim.rig.scenario import list_scenarios


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    C, m, sweep = report(out, n_phases=24, with_sensitivity=True, log=lambda *a: None)
    return out, {c.id: c for c in C}, m, sweep


REPRODUCED = ["onset", "15s", "14s", "literal", "accelerating", "decelerating-returns", "ideal-source", "karnopp",
              "sweep-sign", "sweep-gap", "sweep-return", "fragility"]


@pytest.mark.parametrize("cid", REPRODUCED)
def test_claim_holds(study, cid):
    _, C, _, _ = study
    assert C[cid].holds, f"{cid}: {C[cid].claim}: {C[cid].ours}"


def test_unreproduced_claim_is_reported_with_reason(study):
    _, C, _, _ = study
    c = C["13.25s"]
    assert c.holds or c.note, "a claim that does not hold must say why"


def test_numbers_in_range(study):
    _, _, m, sweep = study
    b = m["baseline"]
    assert 8.5 < b["onset"] < 9.0
    w = b["windows"]["stick_slip"]
    assert 1.7 < w["period"] < 1.9 and 1.0 < w["severity"] < 1.5 and 4.5 < w["w_bit_max"] < 5.5
    assert abs(sweep["period"] - w["period"]) < 0.01   # the sweep cycle is the baseline limit cycle


def test_report_files(study):
    out, _, _, _ = study
    text = (out / "report.md").read_text()
    assert "| claim | paper | ours | holds |" in text and "Phase sweep" in text
    for n in list_scenarios():
        assert (out / f"{n}_speed.png").stat().st_size > 10_000
        assert (out / f"{n}_torque.png").exists() and (out / f"{n}.csv").exists()
    assert (out / "phase_sweep.png").exists() and (out / "summary.json").exists()
