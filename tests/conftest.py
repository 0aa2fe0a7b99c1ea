import pytest



@pytest.fixture(scope="session")
def paper():
    from fmu_build.physics.params import get_params
    return get_params("paper")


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
