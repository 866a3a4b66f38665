import os

import numpy as np
import pytest
from hypothesis import settings

import pru_upr

# CI runs the property tests on hypothesis's fixed example sequence, so a landing never depends
# on a random draw; a developer's run (no CI variable) explores new examples each time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def params() -> pru_upr.Parameters:
    return pru_upr.Parameters.paper()


@pytest.fixture(scope="session")
def robot(params) -> pru_upr.Robot:
    return pru_upr.Robot(params)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20200423)


@pytest.fixture(scope="session")
def cl(robot):
    """The paper set's closed-loop Pinocchio model (one per test session; nothing mutates it)."""
    return robot.pinocchio
