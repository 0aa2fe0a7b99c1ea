import pytest


@pytest.fixture(scope="session")
def compile_c_fmu(tmp_path_factory):
    """compile(source, {model name: model description text}) -> {name: .fmu path}: one C source compiled with
    the FMI 2.0 headers FMPy ships, packed once per model description (the binary named after each)."""
    import shutil
    import subprocess
    import zipfile
    from pathlib import Path

    import fmpy

    def compile(source, models):
        cc = shutil.which("cc") or shutil.which("gcc")
        assert cc, "a C compiler (cc/gcc) is needed to build the C test FMUs"
        d = tmp_path_factory.mktemp(Path(source).stem)
        lib = d / f"{Path(source).stem}.so"
        inc = Path(fmpy.__file__).parent / "c-code"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", f"-I{inc}", str(source), "-o", str(lib)], check=True,
                       capture_output=True, text=True)
        out = {}
        for name, xml in models.items():
            out[name] = d / f"{name}.fmu"
            with zipfile.ZipFile(out[name], "w") as z:
                z.writestr("modelDescription.xml", xml)
                z.write(lib, f"binaries/{fmpy.platform}/{name}.so")
        return out
    return compile



@pytest.fixture(scope="session")
def paper():
    from fmu_build.physics.params import get_params
    return get_params("paper")


@pytest.fixture(scope="session")
def fmudir(tmp_path_factory):
    """The five FMUs, built once for the whole test run into one folder (returned). Tests that need a variant
    (without the adapter, one FMU on its own) build it themselves."""
    from fmu_build.build import build_all
    d = tmp_path_factory.mktemp("fmus")
    build_all(d)
    return d


@pytest.fixture(scope="session")
def fmus(fmudir):
    """The same FMUs as a dict: name -> path."""
    from fmu_build.build import FMU_NAMES
    paths = {n: fmudir / f"{n}.fmu" for n in FMU_NAMES}
    missing = [n for n, p in paths.items() if not p.exists()]
    assert not missing, f"build_all wrote no {missing} into {fmudir}"
    return paths


# pythonfmu 0.7's shared library can corrupt the heap while the interpreter shuts down after FMUs ran in the
# process (upstream issue NTNU-IHB/PythonFMU#228: "free(): corrupted ... Aborted" after the run finished). The
# results are complete by then; leave without the interpreter's final teardown so the exit code stays the
# test session's own.
_exit = {}


def pytest_sessionfinish(session, exitstatus):
    _exit["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import os
    import sys
    if "status" in _exit and "cosim.core.fmi" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit["status"])
