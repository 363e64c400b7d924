"""scikit-learn conformance of DEWS's own transformers and estimators."""

import torch
from sklearn.linear_model import LogisticRegression
from sklearn.naive_bayes import GaussianNB
from sklearn.utils.estimator_checks import parametrize_with_checks

from dews.fusion import LateFusionClassifier
from dews.models import (
    ConstantColumnRemover,
    CorrelationFilter,
    MutualInfoSelector,
    RebalancedClassifier,
    WideAndDeepClassifier,
)

torch.set_num_threads(1)


@parametrize_with_checks(
    [
        ConstantColumnRemover(),
        CorrelationFilter(),
        MutualInfoSelector(k=2),
        RebalancedClassifier(LogisticRegression()),
        WideAndDeepClassifier(epochs=60, hidden=(8,)),
        LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())], n_splits=2),
        LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())], n_splits=2, combine="stack",
                             threshold=0.5),  # at 0.5 predict is the argmax of predict_proba (a check)
        LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())], n_splits=2, combine="select",
                             threshold=0.5),
    ]
)
def test_sklearn_compatible(estimator, check):
    check(estimator)
