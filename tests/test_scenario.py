"""Scenario files: every shipped one loads; a bad one reports every problem at once, with valid names."""
import pytest

from cosim.rig.scenario import ScenarioError, list_scenarios, load, parse


def test_shipped_scenarios_load():
    names = list_scenarios()
    assert len(names) >= 10
    for n in names:
        sc = load(n)
        assert sc.name == n and sc.stop_time > 0 and sc.windows


def test_all_problems_at_once():
    bad = {"name": "x", "stop_time": 1.0, "step": 0.3, "colour": "red", "friction": "glue",
           "parameters": {"J_bitt": 1.0}, "bit_torque": {"kind": "timed", "windows": [[2, 1]], "level": "a"},
           "windows": {"w": [0.5, 9.0]}}
    with pytest.raises(ScenarioError) as e:
        parse(bad)
    msg = str(e.value)
    for part in ("colour", "valid:", "whole multiple", "glue", "karnopp", "J_bitt", "J_bit", "t_on < t_off",
                 "level", "windows.w"):
        assert part in msg, part
    assert len(e.value.problems) >= 7


def test_parameter_rule_reported_through_scenario():
    with pytest.raises(ScenarioError, match="R_arm must be > 0"):
        parse({"name": "x", "stop_time": 1.0, "step": 0.1, "parameters": {"R_arm": -1.0}})


def test_unknown_scenario_lists_shipped():
    with pytest.raises(ScenarioError, match="baseline"):
        load("no_such_scenario")
