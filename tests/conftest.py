import pytest

from cosim.scenario import load


@pytest.fixture(scope="session")
def paper():
    from fmu_build.physics.params import get_params
    return get_params("paper")
