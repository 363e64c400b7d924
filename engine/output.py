"""JSON for tools: never ``NaN`` or ``Infinity`` (not JSON; most parsers reject them).

A value that is not a finite number is written as ``null``: an objective value or a metric that
has no finite value is *unknown*, and ``null`` says so in every JSON reader.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, +-inf) replaced by None, recursively."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {key: finite(value) for key, value in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite(value) for value in data]
    return data


def json_dumps(data: Any, **options: Any) -> str:
    """``json.dumps`` of :func:`finite` data, with ``allow_nan=False`` as the guarantee."""
    return json.dumps(finite(data), allow_nan=False, **options)
