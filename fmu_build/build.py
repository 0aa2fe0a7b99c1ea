"""Build every FMU of the project with pythonfmu into one folder (:data:`DEFAULT_DIR`).

Each FMU ships its slave script (unique module name = model name) and the ``fmu_build`` package under the
same import name it has in the repo, plus ``requirements.txt`` (numpy, scipy) in ``resources/``.

On Linux the FMU's binary ``binaries/linux64/<name>.so`` is drillsim's status adapter
(``fmu_build/adapter/status_adapter.c``, compiled here with the C compiler ``$CC`` or ``cc``), and pythonfmu's
library sits beside it as ``<name>_pythonfmu.so``: the adapter turns the slave's reported failures into
fmi2Error (pythonfmu 0.7 would say fmi2Fatal or fmi2Discard) and passes error messages to the host even with
debug logging off. Without a C compiler the build keeps pythonfmu's binary and warns.
"""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import tempfile
import warnings
import zipfile
from pathlib import Path

__all__ = ["FMU_NAMES", "build", "build_all", "DEFAULT_DIR", "compile_adapter"]

HERE = Path(__file__).resolve().parent
SLAVES = HERE / "slaves"


def _default_dir() -> Path:
    """Where ``drillsim build`` puts the FMUs and every command looks for them, from any working directory:
    ``$DRILLSIM_FMU_DIR`` if set; in a source checkout (``pyproject.toml`` beside this package) its git-ignored
    ``build/fmus``; for an installed package a per-user cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    env = os.environ.get("DRILLSIM_FMU_DIR")
    if env:
        return Path(env).expanduser().resolve()
    if (HERE.parent / "pyproject.toml").exists():
        return HERE.parent / "build" / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "drillsim" / "fmus"


DEFAULT_DIR = _default_dir()
FMU_NAMES = ("DrillingRig", "DrillString", "DCMotor", "SpeedController", "BitTorqueController")
FMU_NAMES += ("TopDriveController", "BitSpeedObserver", "DrillingRigN")   # issue 13: mitigation, field rig


def _package_copy(tmp: Path) -> Path:
    """A clean copy of the fmu_build package (no caches, no build outputs) to ship in resources/."""
    dst = tmp / "fmu_build"
    shutil.copytree(HERE, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "build", "*.fmu"))
    return dst


ADAPTER_SRC = HERE / "adapter" / "status_adapter.c"


def compile_adapter(out_dir) -> Path | None:
    """Compile the status adapter into ``out_dir``; ``None`` (with a warning) when no C compiler works."""
    import fmpy
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    out = Path(out_dir) / "status_adapter.so"
    if not cc:
        warnings.warn("no C compiler (cc, gcc or $CC) found: the FMUs keep pythonfmu's binary, which reports an "
                      "invalid parameter or input as fmi2Fatal/fmi2Discard instead of fmi2Error", stacklevel=2)
        return None
    cmd = [*shlex.split(cc), "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-std=c99", "-D_GNU_SOURCE",
           "-pthread", "-I", str(Path(fmpy.__file__).parent / "c-code"), str(ADAPTER_SRC), "-o", str(out), "-ldl"]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True)
        problem = r.stderr if r.returncode != 0 else None
    except OSError as e:                         # $CC names no program
        problem = str(e)
    if problem is not None:
        warnings.warn(f"compiling the status adapter failed ({' '.join(cmd)}):\n{problem}\nthe FMUs keep "
                      "pythonfmu's binary (fmi2Fatal/fmi2Discard instead of fmi2Error)", stacklevel=2)
        return None
    return out


def _install_adapter(fmu: Path, adapter: Path, model_identifier: str):
    """Put the adapter in as ``binaries/linux64/<id>.so``, pythonfmu's library beside it as ``<id>_pythonfmu.so``."""
    own = f"binaries/linux64/{model_identifier}.so"
    tmp = fmu.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        names = src.namelist()
        if own not in names:
            raise RuntimeError(f"{fmu.name}: pythonfmu wrote no {own}; entries: {names}")
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == own:
                item.filename = f"binaries/linux64/{model_identifier}_pythonfmu.so"
            dst.writestr(item, data)
        dst.write(adapter, own)
        # tells the slaves which platforms' binaries carry the adapter (elsewhere they fail by raising)
        dst.writestr("resources/drillsim_status_adapter.txt", "linux64\n")
    tmp.replace(fmu)


def build(name: str, dest=DEFAULT_DIR, adapter="compile") -> Path:
    """Build one FMU; return its path. ``adapter``: ``"compile"``, a compiled adapter's path, or ``None``."""
    from pythonfmu.builder import FmuBuilder
    from .slaves.base import MODEL_OPTIONS
    if name not in FMU_NAMES:
        raise ValueError(f"unknown FMU {name!r}; valid: {list(FMU_NAMES)}")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="drillsim_build_") as td:
        pkg = _package_copy(Path(td))
        script = pkg / "slaves" / f"{name}.py"
        fmu = Path(FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg, HERE / "requirements.txt"],
                                        **MODEL_OPTIONS))
        if adapter == "compile":
            adapter = compile_adapter(td)
        if adapter is not None:
            _install_adapter(fmu, Path(adapter), name)
        return fmu


def build_all(dest=DEFAULT_DIR, names=FMU_NAMES):
    with tempfile.TemporaryDirectory(prefix="drillsim_adapter_") as td:
        adapter = compile_adapter(td)
        return [build(n, dest, adapter=adapter) for n in names]


if __name__ == "__main__":
    for p in build_all():
        print(p)
