"""The package's shape, read from the source with ``ast``: the layers import only downwards (cosim/__init__.py:
core <- rig <- interop <- studies <- cli), and no function grows past a screenful."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "cosim"
MODULES = sorted(PACKAGE.rglob("*.py"))


def module_name(path, root=ROOT):
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path, root=ROOT):
    """Every module an ``import`` or ``from ... import`` in ``path`` names (anywhere: also inside functions), as
    (absolute name, line). Relative imports are resolved against the module's package; ``from X import a``
    gives X and X.a (a may be a submodule)."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                assert node.level <= len(parts), f"{path}:{node.lineno}: relative import beyond the top package"
                base = ".".join(parts[:len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module
            out.append((base, node.lineno))
            out += [(f"{base}.{a.name}", node.lineno) for a in node.names if a.name != "*"]
    return out


def _within(name, prefix):
    return name == prefix or name.startswith(prefix + ".")


def test_import_resolution(tmp_path):
    """Relative imports (in a module, in a package's __init__, inside a function) come out absolute."""
    core = tmp_path / "cosim" / "core"
    core.mkdir(parents=True)
    (core / "x.py").write_text("import os.path\nfrom . import fmi\nfrom .. import rig\n"
                               "def f():\n    from ..rig.fmus import a as b\n    import fmu_build.build\n")
    (core / "__init__.py").write_text("from .system import System\nfrom ..cli import entry\n")
    assert {n for n, _ in imports(core / "x.py", tmp_path)} == {
        "os.path", "cosim.core", "cosim.core.fmi", "cosim", "cosim.rig", "cosim.rig.fmus", "cosim.rig.fmus.a",
        "fmu_build.build"}
    assert {n for n, _ in imports(core / "__init__.py", tmp_path)} == {
        "cosim.core.system", "cosim.core.system.System", "cosim.cli", "cosim.cli.entry"}
    assert module_name(core / "__init__.py", tmp_path) == "cosim.core"
    assert _within("fmu_build.build", "fmu_build") and not _within("cosim.rigs", "cosim.rig")


# (the modules under this folder, what they must not import)
RULES = [
    ("core", ["cosim.rig", "cosim.interop", "cosim.studies", "cosim.cli", "cosim.api", "fmu_build"]),
    ("rig", ["cosim.interop", "cosim.studies"]),
    ("interop", ["cosim.studies"]),
    ("", ["cosim.cli"]),
]


@pytest.mark.parametrize("folder, forbidden", RULES, ids=[f or "all" for f, _ in RULES])
def test_layers_import_downwards_only(folder, forbidden):
    checked = [p for p in MODULES if p.is_relative_to(PACKAGE / folder)]
    assert checked, folder
    bad = sorted({f"{p.relative_to(ROOT)}:{line} imports {name}"
                  for p in checked
                  for name, line in imports(p) for f in forbidden if _within(name, f)})
    assert not bad, "\n".join(bad)


LOOPS = PACKAGE / "core" / "loops.py"
MAX_LINES, MAX_LOOP_LINES = 80, 120


def functions():
    for p in MODULES:
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield p, node, node.end_lineno - node.lineno + 1


def test_loops_are_found():
    loops = {n.name for p, n, _ in functions() if p == LOOPS and n.name.endswith("_loop")}
    assert {"fast_loop", "gauss_seidel_loop", "jacobi_loop"} <= loops


def test_no_function_longer_than_a_screen():
    """At most 80 lines from ``def`` to the last line (a loop of cosim/core/loops.py: 120)."""
    long = []
    for p, node, n in functions():
        limit = MAX_LOOP_LINES if p == LOOPS and node.name.endswith("_loop") else MAX_LINES
        if n > limit:
            long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines (at most {limit})")
    assert not long, "\n".join(long)
