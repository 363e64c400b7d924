"""DEWS: early threat prediction from drone trajectories (dissertation chapter 2).

Public face: the real Hague table (:func:`load_hague`), the classifier suite
(:func:`make_suite`, :func:`make_model`), late fusion (:class:`LateFusionClassifier`), the
protocols (:func:`evaluate_table`), model files (:func:`save_model`, :func:`load_model`) and
the constants (:data:`CONFIG`). The CLI is ``guardian dews ...`` / ``python -m dews``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from engine import lazy_exports

if TYPE_CHECKING:
    from .config import CONFIG, THREAT_LEVELS, DewsConfig, threat_threshold
    from .data import DewsDataError, feature_columns, load_hague, load_table
    from .evaluate import evaluate_table
    from .fusion import LateFusionClassifier
    from .models import MODEL_NAMES, WideAndDeepClassifier, make_model, make_suite
    from .persist import ModelFileError, SavedModel, load_model, save_model

# Imported on first use (PEP 562): ``dews.commands``, what ``guardian --help`` reads, must not pull
# in scikit-learn, pandas and torch.
_LAZY = {
    "CONFIG": ".config", "THREAT_LEVELS": ".config", "DewsConfig": ".config", "threat_threshold": ".config",
    "DewsDataError": ".data", "feature_columns": ".data", "load_hague": ".data", "load_table": ".data",
    "evaluate_table": ".evaluate",
    "LateFusionClassifier": ".fusion",
    "MODEL_NAMES": ".models", "WideAndDeepClassifier": ".models", "make_model": ".models", "make_suite": ".models",
    "ModelFileError": ".persist", "SavedModel": ".persist", "load_model": ".persist", "save_model": ".persist",
}

__version__ = "0.1.0"

__all__ = [
    "CONFIG",
    "THREAT_LEVELS",
    "DewsConfig",
    "threat_threshold",
    "DewsDataError",
    "feature_columns",
    "load_hague",
    "load_table",
    "evaluate_table",
    "LateFusionClassifier",
    "MODEL_NAMES",
    "WideAndDeepClassifier",
    "make_model",
    "make_suite",
    "ModelFileError",
    "SavedModel",
    "load_model",
    "save_model",
    "__version__",
]


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
