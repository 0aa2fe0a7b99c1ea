"""The paper's findings, asserted claim by claim (the report's own numbers)."""
import pytest

from cosim.studies.paper import report
from cosim.rig.scenario import list_scenarios

pytestmark = pytest.mark.slow      # the report runs every scenario, the phase sweep and the sensitivity study


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    C, m, sweep = report(out, n_phases=24, with_sensitivity=True, log=lambda *a: None)
    return out, {c.id: c for c in C}, m, sweep


# claim id -> the outcome we expect (``holds``): any change of a claim's outcome, either way, fails a test.
EXPECTED = {
    "onset": True,
    "15s": True,
    "14s": True,
    "13.25s": False,     # "better from 13.25 s than from 15 s": in our cycle the two transients are within 2 %
    "literal": True,
    "accelerating": True,
    "decelerating-returns": True,
    "ideal-source": True,
    "karnopp": True,
    "sweep-sign": True,
    "sweep-gap": True,
    "sweep-return": True,
    "fragility": True,
}


def test_claim_ids_are_the_expected_ones(study):
    _, C, _, _ = study
    assert set(C) == set(EXPECTED)


@pytest.mark.parametrize("cid", sorted(EXPECTED))
def test_claim_has_its_expected_outcome(study, cid):
    _, C, _, _ = study
    assert cid in C, f"the report has no claim {cid!r} (claims: {sorted(C)})"
    c = C[cid]
    assert bool(c.holds) is EXPECTED[cid], f"{cid}: holds {c.holds}, expected {EXPECTED[cid]}: {c.claim}: {c.ours}"
    if not EXPECTED[cid]:
        assert c.note, f"{cid}: a claim that does not hold must say why"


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
    from cosim.rig.scenario import load
    from cosim.rig.strategies import uses_strategy_models
    mine = [n for n in list_scenarios() if not uses_strategy_models(load(n))]
    assert "baseline" in mine and "bit_torque_15s" in mine and "td_soft_torque" not in mine
    for n in list_scenarios():
        if n in mine:
            assert (out / f"{n}_speed.png").stat().st_size > 10_000
            assert (out / f"{n}_torque.png").exists() and (out / f"{n}.csv").exists()
        else:                     # the mitigation models' scenarios are drillsim mitigation's, not this runner's
            assert not (out / f"{n}.csv").exists() and f"| {n} |" not in text
    assert (out / "phase_sweep.png").exists() and (out / "summary.json").exists()
