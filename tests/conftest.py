import pytest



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
