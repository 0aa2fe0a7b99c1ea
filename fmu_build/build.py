"""Build every FMU of the project with pythonfmu into a git-ignored folder (default ``build/fmus``).

Each FMU ships its slave script (unique module name = model name) and the ``fmu_build`` package under the
same import name it has in the repo, plus ``requirements.txt`` (numpy, scipy) in ``resources/``.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

__all__ = ["FMU_NAMES", "build", "build_all", "DEFAULT_DIR"]

HERE = Path(__file__).resolve().parent
SLAVES = HERE / "slaves"
DEFAULT_DIR = HERE.parent / "build" / "fmus"
FMU_NAMES = ("DrillingRig", "DrillString", "DCMotor", "SpeedController", "BitTorqueController")


def _package_copy(tmp: Path) -> Path:
    """A clean copy of the fmu_build package (no caches, no build outputs) to ship in resources/."""
    dst = tmp / "fmu_build"
    shutil.copytree(HERE, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "build", "*.fmu"))
    return dst


def build(name: str, dest=DEFAULT_DIR) -> Path:
    """Build one FMU; return its path."""
    from pythonfmu.builder import FmuBuilder
    from .slaves.base import MODEL_OPTIONS
    if name not in FMU_NAMES:
        raise ValueError(f"unknown FMU {name!r}; valid: {list(FMU_NAMES)}")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="drillsim_build_") as td:
        pkg = _package_copy(Path(td))
        script = pkg / "slaves" / f"{name}.py"
        return Path(FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg, HERE / "requirements.txt"],
                                         **MODEL_OPTIONS))


def build_all(dest=DEFAULT_DIR, names=FMU_NAMES):
    return [build(n, dest) for n in names]


if __name__ == "__main__":
    for p in build_all():
        print(p)
