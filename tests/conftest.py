import numpy as np
import pytest

from app.gui.browser import wait_until
from dem.materials import load_material_card
from dem.simulation import threads_for


@pytest.fixture(scope="session")
def longgu31():
    """The embedded Longgu 31 material card with the paper's calibrated pair parameters."""
    return load_material_card()


def by_id(state, array):
    """Rows of `array` in particle-id order (the engine re-sorts rows spatially)."""
    return np.asarray(array)[np.argsort(state.ids)]


@pytest.fixture
def one_thread():
    """One numba thread for the test (a single particle gains nothing from threads, and a busy
    machine makes them wait on each other); the previous count restored after."""
    with threads_for(1):
        yield


def wait(predicate, timeout: float = 60.0, poll: float = 0.05) -> bool:
    """app.gui.browser.wait_until with the tests' longer default timeout."""
    return wait_until(predicate, timeout, poll)
