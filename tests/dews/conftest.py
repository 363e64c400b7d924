import pytest
import torch
from threadpoolctl import threadpool_limits

torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def _single_thread_blas():
    # DEWS's matrices are tiny: threaded BLAS is 10x slower on shared cores
    with threadpool_limits(limits=1):
        yield
