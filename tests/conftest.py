import numpy as np
import pytest

from dem.materials import load_material_card


@pytest.fixture(scope="session")
def longgu31():
    """The embedded Longgu 31 material card with the paper's calibrated pair parameters."""
    return load_material_card()


def by_id(state, array):
    """Rows of `array` in particle-id order (the engine re-sorts rows spatially)."""
    return np.asarray(array)[np.argsort(state.ids)]
