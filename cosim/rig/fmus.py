"""Our five FMUs: their names, the one folder they are built into (:data:`BUILD_DIR`), and building them when
one is missing or older than its sources."""
from __future__ import annotations

from pathlib import Path

from fmu_build.build import DEFAULT_DIR, FMU_NAMES, HERE, build_all

__all__ = ["BUILD_DIR", "FMU_NAMES", "fmu_path", "ensure_fmus", "missing_fmus"]

BUILD_DIR = DEFAULT_DIR


def fmu_path(ref, build_dir=None) -> Path:
    """One of ours by name (in the build folder), or a path to any .fmu."""
    if ref in FMU_NAMES:
        return Path(build_dir or BUILD_DIR) / f"{ref}.fmu"
    return Path(ref)


def missing_fmus(build_dir=None):
    """Names of our FMUs that are missing from ``build_dir`` or older than their sources."""
    build_dir = Path(build_dir or BUILD_DIR)
    newest = max(p.stat().st_mtime for p in HERE.rglob("*.py"))
    return [n for n in FMU_NAMES if not (build_dir / f"{n}.fmu").exists()
            or (build_dir / f"{n}.fmu").stat().st_mtime < newest]


def ensure_fmus(build_dir=None, log=print):
    """Build our FMUs into ``build_dir`` (default :data:`BUILD_DIR`) when any is missing or out of date."""
    build_dir = Path(build_dir or BUILD_DIR)
    missing = missing_fmus(build_dir)
    if missing:
        log(f"building FMUs {missing} into {build_dir}")
        build_all(build_dir, names=missing)
