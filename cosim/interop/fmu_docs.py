"""The table of every FMU's variables, generated from the model descriptions (so the docs never drift)."""
from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

__all__ = ["variable_table", "write_variable_table"]


def variable_table(fmu_paths) -> str:
    lines = ["# FMU variables", "", "Generated from the model descriptions by `drillsim build --docs docs/fmus.md`; "
         "a test checks it is current.", ""]
    for path in sorted(map(Path, fmu_paths), key=lambda p: p.stem):
        md = read_model_description(str(path))
        lines += [f"## {md.modelName}", "", md.description or "", "",
              "| name | causality | variability | unit | start | description |", "|---|---|---|---|---|---|"]
        for v in md.modelVariables:
            lines.append(f"| `{v.name}` | {v.causality} | {v.variability} | {v.unit or ''} | "
                     f"{'' if v.start is None else v.start} | {v.description or ''} |")
        deps = [f"`{u.variable.name}` <- " + (", ".join(f"`{d.name}`" for d in u.dependencies) or "(none)")
                for u in md.outputs]
        lines += ["", "Output dependencies (direct feedthrough): " + "; ".join(deps) + ".", ""]
    return "\n".join(lines)


def write_variable_table(fmu_paths, out) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(variable_table(fmu_paths))
    return out
