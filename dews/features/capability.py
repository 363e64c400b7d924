"""Capability features (Table A.1): the drone model's specs from the catalogue."""

from __future__ import annotations

from ..data import CAPABILITY_COLUMNS
from ._common import NAN

COLUMNS = CAPABILITY_COLUMNS


def capability_features(model: str, catalogue: dict[str, dict[str, float]]) -> dict[str, float]:
    """Specs of ``model``; an unknown model gives missing values."""
    spec = catalogue.get(model)
    return {c: (spec[c] if spec else NAN) for c in CAPABILITY_COLUMNS}
