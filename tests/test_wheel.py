"""The project as a user installs it: a wheel, installed (not editable) into a fresh virtual environment with its
dependencies from the package registry, then ``drillsim validate`` and ``drillsim list`` from folders outside the
checkout, with no ``$DRILLSIM_FMU_DIR``: the installed package builds its FMUs into ``$XDG_CACHE_HOME/drillsim/fmus``."""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PACKAGES = ("cosim", "fmu_build")
NOT_SHIPPED = (".venv", ".git", "build", "dist", "out", "*.egg-info", "__pycache__", "*.pyc", "*.fmu",
               ".pytest_cache")

pytestmark = pytest.mark.slow


def _run(cmd, cwd, env=None, timeout=900):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    return r, r.stdout + r.stderr


def _user_env(home):
    """The environment of a user of the installed package: a home and cache of their own, nothing pointing at
    the checkout or at the test run's FMUs."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("DRILLSIM_FMU_DIR", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "XDG_CACHE_HOME")}
    env.update(HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"))
    return env


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """A wheel of the working tree. Built from a copy (without the git-ignored outputs), so that the build's
    own build/ folder neither lands in the checkout nor feeds stale files into the wheel."""
    d = tmp_path_factory.mktemp("wheel")
    src = d / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*NOT_SHIPPED))
    r, out = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", d / "dist", src], cwd=d)
    assert r.returncode == 0, out[-3000:]
    wheels = list((d / "dist").glob("drillsim-*.whl"))
    assert len(wheels) == 1, (wheels, out[-2000:])
    return wheels[0]


def test_wheel_holds_every_file_of_the_packages(wheel):
    """Every file under cosim/ and fmu_build/ (sources and package data) is in the wheel."""
    names = set(zipfile.ZipFile(wheel).namelist())
    ignore = shutil.ignore_patterns(*NOT_SHIPPED)
    want = set()
    for pkg in PACKAGES:
        for dirpath, dirs, files in os.walk(ROOT / pkg):
            dirs[:] = [x for x in dirs if x not in ignore(dirpath, dirs)]
            want |= {(Path(dirpath) / f).relative_to(ROOT).as_posix() for f in files if f not in ignore(dirpath, files)}
    assert any(n.endswith(".toml") for n in want) and any(n.endswith(".c") for n in want)
    assert not want - names, f"not in the wheel: {sorted(want - names)}"


def test_installed_wheel_validates_and_lists_its_fmus(wheel, tmp_path):
    venv = tmp_path / "venv"
    r, out = _run([sys.executable, "-m", "venv", venv], cwd=tmp_path)
    assert r.returncode == 0, out[-2000:]
    py, drillsim = venv / "bin" / "python", venv / "bin" / "drillsim"
    r, out = _run([py, "-m", "pip", "install", wheel], cwd=tmp_path)         # numpy, scipy, fmpy, ... as well
    assert r.returncode == 0, out[-3000:]
    home, work, elsewhere = tmp_path / "home", tmp_path / "work", tmp_path / "elsewhere"
    for d in (home, work, elsewhere):
        d.mkdir()
    env = _user_env(home)

    r, out = _run([py, "-c", "import cosim, fmu_build; print(cosim.__file__); print(fmu_build.__file__)"], work, env)
    assert r.returncode == 0, out
    for f in r.stdout.split():
        assert Path(f).is_relative_to(venv) and not Path(f).is_relative_to(ROOT), f   # the installed copy

    r, out = _run([drillsim, "validate"], work, env)
    assert r.returncode == 0, out[-3000:]
    assert "scenarios match their reference traces" in r.stdout, out[-3000:]
    assert "FAILED" not in r.stdout, out[-3000:]
    cache = home / ".cache" / "drillsim" / "fmus"
    assert str(cache) in out, out[-3000:]                                      # built there, and said so

    r, out = _run([drillsim, "list"], elsewhere, env)
    assert r.returncode == 0, out[-3000:]
    assert f"drillsim build -> {cache}" in r.stdout, r.stdout
    from fmu_build.build import FMU_NAMES
    fmu_lines = {line.split()[0]: line.split()[1:] for line in r.stdout.splitlines()
                 if line.split() and line.split()[0] in FMU_NAMES}
    assert set(fmu_lines) == set(FMU_NAMES) and all(v == ["built"] for v in fmu_lines.values()), r.stdout
    assert sorted(p.name for p in cache.glob("*.fmu")) == sorted(f"{n}.fmu" for n in fmu_lines)
    assert not (elsewhere / "build").exists() and not (work / "build").exists()
