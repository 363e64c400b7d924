import pytest
import torch
from threadpoolctl import threadpool_limits

torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def _single_thread_blas():
    # DEWS's matrices are tiny: threaded BLAS is 10x slower on shared cores
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="session")
def hague():
    """The real Hague table: (frame, feature columns, feature matrix)."""
    from dews.data import as_feature_matrix, feature_columns, load_hague

    df = load_hague()
    cols = feature_columns(df)
    return df, cols, as_feature_matrix(df, cols)


@pytest.fixture(scope="session")
def htp(hague):
    """The HTP chronological hold-out with all 11 models: (table, fusion, test scores, y)."""
    from dews.config import THREAT_LEVELS
    from dews.data import labels
    from dews.evaluate import holdout

    df, _, X = hague
    y = labels(df.threat_score, THREAT_LEVELS["HTP"])
    table, fusion, scores = holdout(X, y)
    return table, fusion, scores, y
