import numpy as np
import pytest

import pru_upr


@pytest.fixture(scope="session")
def params() -> pru_upr.Parameters:
    return pru_upr.Parameters.paper()


@pytest.fixture(scope="session")
def robot(params) -> pru_upr.Robot:
    return pru_upr.Robot(params)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20200423)
