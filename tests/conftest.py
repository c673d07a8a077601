import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

import origami_haptics as oh

# No deadline: the suite must never depend on wall-clock time (a loaded CI machine is slow, not wrong).
settings.register_profile(
    "default", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.filter_too_much]
)
settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True,
                          suppress_health_check=[HealthCheck.filter_too_much])
settings.load_profile("ci" if os.environ.get("CI") else "default")


@pytest.fixture(scope="session")
def model() -> oh.DeviceModel:
    return oh.default_model()


def mm_deg(x, y, z, th):
    """Pose from mm and degrees to SI."""
    return np.array([x * 1e-3, y * 1e-3, z * 1e-3, np.radians(th)])


# Working region of the paper's device (docs/device-facts.md §1: z roughly -31 to -12 mm; the authors' task box).
working_poses = st.tuples(
    st.floats(-4.0, 4.0), st.floats(-5.0, 5.0), st.floats(-29.0, -14.0), st.floats(-20.0, 20.0)
).map(lambda t: mm_deg(*t))


def pytest_collection_modifyitems(config, items):
    """The longest tests first (``@pytest.mark.heavy``, stable order otherwise): with ``-n auto`` each worker takes
    the next test when it finishes one, so long ones started early share the cores and the run does not end with one
    worker still busy on a 60 s test while the other is idle (longest processing time first)."""
    items.sort(key=lambda it: it.get_closest_marker("heavy") is None)
