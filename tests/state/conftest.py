import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def city():
    from dews.city import synthetic_city

    return synthetic_city(0)


@pytest.fixture(scope="session")
def shapes():
    from state.data import load_shapes

    return load_shapes()
