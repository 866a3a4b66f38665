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


#: The files of ``make test-fast`` (the inner loop: under 2 minutes with lint on an idle 2-core
#: machine). Their tests get the ``fast`` marker unless marked slow; the rest of the suite
#: (``make test``) adds the solvers' long comparisons, the compiled loops, planning, the viewer
#: and browser, the notebooks and the CLI.
FAST_FILES = frozenset({
    "test_topology.py", "test_parameters.py", "test_kinematics.py", "test_trajectory.py", "test_drives.py",
    "test_screw.py", "test_screw_reactions.py", "test_screw_serial.py", "test_input_refusal.py",
    "test_csv_reader.py", "test_standalone_description.py", "test_agreement.py", "test_singularities.py",
    "test_tree_kernel.py", "test_readme.py", "test_layers.py", "test_extras.py", "test_facade.py",
})  # fmt: skip


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in FAST_FILES and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.fast)
