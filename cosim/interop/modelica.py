"""The Modelica package ``modelica/DrillString`` takes every value from the record ``Parameters.Paper``, which
is generated here from the Python ``paper`` set: one source of truth. ``drillsim modelica`` regenerates it;
a test checks the committed file is current and parses the whole package with an independent Modelica
grammar (modelica-builder).
"""
from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

from fmu_build.physics.params import PARAMETER_SETS

__all__ = ["paper_record", "write_paper_record", "choice_code", "examples", "PACKAGE", "SI_TYPES"]

PACKAGE = Path("modelica") / "DrillString"     # in a source checkout, relative to its root

SI_TYPES = {"kg.m2": "SI.Inertia", "m": "SI.Length", "kg/m3": "SI.Density", "Pa": "SI.ModulusOfElasticity",
            "N.m/rad": "SI.RotationalSpringConstant", "N.m.s/rad": "SI.RotationalDampingConstant",
            "H": "SI.Inductance", "Ohm": "SI.Resistance", "N.m/A": "SI.ElectricalTorqueConstant", "N": "SI.Force",
            "rad/s": "SI.AngularVelocity", "V": "SI.Voltage", "N.m": "SI.Torque"}


def _mo(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def choice_code(f, value) -> int:
    """The Modelica Integer standing for a String parameter's value: its 1-based position among the field's
    ``choices`` (``bm_model``: 1 = 'dc', 2 = 'ideal'). An Integer with a ``choices`` annotation, not a String,
    because a String parameter cannot drive a conditional component in every tool (docs/modelica.md)."""
    return list(f.metadata["choices"]).index(value) + 1


def _choice_line(f, v, desc):
    codes = [f"{k + 1} = '{c}'" for k, c in enumerate(f.metadata["choices"])]
    ann = ", ".join(f'choice={k + 1} "{c}"' for k, c in enumerate(f.metadata["choices"]))
    return (f'  parameter Integer {f.name}(min=1, max={len(codes)}) = {choice_code(f, v)} "{desc} '
            f'[Integer: {", ".join(codes)}]" annotation (choices({ann}));')


def paper_record(name="paper") -> str:
    p = PARAMETER_SETS[name]
    lines = ["within DrillString.Parameters;",
         'record Paper "The paper parameter set (generated from fmu_build/physics/params.py by drillsim modelica; '
         'do not edit)"',
         "  extends Modelica.Icons.Record;",
         "  import SI = Modelica.Units.SI;"]
    for f in fields(p):
        v = getattr(p, f.name)
        if v is None:
            continue           # per-element overrides: none in the paper set
        unit = f.metadata["unit"]
        desc = f"{f.metadata['reason']} [{f.metadata['source']}]".replace('"', "'")
        if isinstance(v, str):
            lines.append(_choice_line(f, v, desc))
            continue
        if isinstance(v, int):
            typ = "Integer"
        elif unit in SI_TYPES:
            typ = SI_TYPES[unit]
        else:
            typ = f'Real(unit="{unit}")' if unit else "Real"
        if typ.startswith("Real("):
            lines.append(f'  parameter Real {f.name}(unit="{unit}") = {_mo(v)} "{desc}";')
        else:
            lines.append(f'  parameter {typ} {f.name} = {_mo(v)} "{desc}";')
    lines += ["end Paper;", ""]
    return "\n".join(lines)


def write_paper_record(package=PACKAGE) -> Path:
    """Write ``<package>/Parameters/Paper.mo`` (and its package.mo, package.order) into an existing Modelica
    package folder (the repository's ``modelica/DrillString`` by default, from its root)."""
    if not (Path(package) / "package.mo").exists():
        raise ValueError(f"{package} is not a Modelica package folder (no package.mo): run drillsim modelica "
                         "from the repository root, or give --package modelica/DrillString")
    d = Path(package) / "Parameters"
    d.mkdir(parents=True, exist_ok=True)
    (d / "package.mo").write_text('within DrillString;\npackage Parameters "Named parameter sets"\n'
                                  "  extends Modelica.Icons.Package;\nend Parameters;\n")
    (d / "package.order").write_text("Paper\n")
    out = d / "Paper.mo"
    out.write_text(paper_record())
    return out


def examples(package=PACKAGE) -> dict:
    """The package's examples in ``Examples/package.order`` order (partial models left out): name -> the Python
    scenario its documentation names ("Python scenario: <name>.", None when it names none) and the values of its
    ``experiment`` annotation (StartTime, StopTime, Interval, Tolerance [s, s, s, 1])."""
    d = Path(package) / "Examples"
    out = {}
    for name in (d / "package.order").read_text().split():
        text = (d / f"{name}.mo").read_text()
        if re.search(rf"^partial model {name}\b", text, re.M):
            continue
        scenario = re.search(r"Python scenario: (\w+)\.", text)
        experiment = re.findall(r"(StartTime|StopTime|Interval|Tolerance)=([-+\d.eE]+)", text)
        out[name] = {"scenario": scenario and scenario.group(1), **{k: float(v) for k, v in experiment}}
    return out
