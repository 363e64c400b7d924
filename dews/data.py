"""Loading and validating DEWS feature tables, starting with the real Hague table.

The real table (``data/dews-hague/features.csv``, Apache-2.0, see the README there) is found
relative to the repository, or wherever ``GUARDIAN_DEWS_DATA`` or an explicit path points.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from .config import CONFIG

__all__ = [
    "DewsDataError",
    "HAGUE_SHA256",
    "hague_path",
    "load_hague",
    "load_table",
    "feature_columns",
    "feature_category",
    "FEATURE_CATEGORIES",
    "NON_FEATURE_COLUMNS",
    "as_feature_matrix",
    "labels",
]

HAGUE_SHA256 = "58a9abea3c4c0a4378050d27b71de37a8a67b4d8ae5f9b6243eb4a413a209a35"
_ENV = "GUARDIAN_DEWS_DATA"

#: Columns of a feature table that identify or label a flight and are never model inputs.
NON_FEATURE_COLUMNS = ("threat_score", "id", "t_start", "vehicle_model", "serial", "drone_id")

CAPABILITY_COLUMNS = (
    "Weight", "L", "w", "h", "MaxPayload", "MaximumAscentSpeed", "MaximumDescentSpeed",
    "MaximumHorizontalSpeed", "MaxTakeoffAltitude", "MaxFlightTime", "MaxHoveringTime",
    "MaxFlightDistance", "MaxWindSpeedResistance", "MaxPitchAngle", "Battery",
)
BASIC_COLUMNS = ("n_records", "duration", "distance", "communication_channel")

#: Feature category names used by the ablation and the relevance analysis.
FEATURE_CATEGORIES = (
    "basic", "capability", "altitude", "speed", "nofly", "history", "asset", "norm",
)


class DewsDataError(ValueError):
    """A feature table or trajectory file that DEWS cannot use, with the reason in words."""


def feature_category(column: str) -> str:
    """Category of a feature column (Tables A.1-A.2, plus ``norm`` for airspace-rule features).

    >>> feature_category("h_b3"), feature_category("cross_threat_k0"), feature_category("Weight")
    ('altitude', 'history', 'capability')
    """
    if column in BASIC_COLUMNS:
        return "basic"
    if column in CAPABILITY_COLUMNS:
        return "capability"
    if column.startswith("h_"):
        return "altitude"
    if column.startswith("sp_"):
        return "speed"
    if column.startswith("nf_") or column in ("enter_noflyzone", "perc_noflyzone"):
        return "nofly"
    if column.startswith(("self_", "cross_")):
        return "history"
    if column.startswith("av_"):
        return "asset"
    if column.startswith("norm_"):
        return "norm"
    return "other"


def _repo_root() -> Path:
    return Path(__file__).resolve().parent.parent


def hague_path(path: str | os.PathLike[str] | None = None) -> Path:
    """Resolve the real table: explicit ``path``, else ``$GUARDIAN_DEWS_DATA``, else the repo copy."""
    candidate = path if path is not None else os.environ.get(_ENV)
    if candidate is None:
        p = _repo_root() / "data" / "dews-hague" / "features.csv"
    else:
        p = Path(candidate)
        if p.is_dir():
            p = p / "features.csv"
    if not p.is_file():
        raise DewsDataError(
            f"real DEWS table not found at {p}; pass a path or set {_ENV} to the file "
            "or to a folder holding features.csv"
        )
    return p


def load_hague(path: str | os.PathLike[str] | None = None, *, verify: bool = False) -> pd.DataFrame:
    """Load the real Hague feature table (241 flights, sorted by ``t_start``).

    Parameters
    ----------
    path:
        File or folder; defaults to ``$GUARDIAN_DEWS_DATA`` or ``data/dews-hague/`` in the repo.
    verify:
        Check the SHA-256 of the file against the released table.
    """
    p = hague_path(path)
    if verify:
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
        if digest != HAGUE_SHA256:
            raise DewsDataError(f"{p} is not the released Hague table (sha256 {digest[:12]}...)")
    return load_table(p, label="threat_score", time_column="t_start")


def load_table(
    path: str | os.PathLike[str],
    *,
    label: str | None = None,
    time_column: str | None = None,
    sort: bool = True,
) -> pd.DataFrame:
    """Read a feature table (CSV or Parquet) and validate it.

    Raises :class:`DewsDataError` with a clear message for a missing file, an empty table, a
    missing label or time column, a non-numeric label, or unparsable timestamps. Rows are sorted
    by ``time_column`` (stable) when it is given.
    """
    p = Path(path)
    if not p.is_file():
        raise DewsDataError(f"table {p} does not exist")
    try:
        if p.suffix.lower() in (".parquet", ".pq"):
            df = pd.read_parquet(p)
        else:
            df = pd.read_csv(p)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        raise DewsDataError(f"cannot read table {p}: {exc}") from None
    except Exception as exc:  # pyarrow raises its own error classes
        raise DewsDataError(f"cannot read table {p}: {exc}") from None
    if len(df) == 0:
        raise DewsDataError(f"table {p} has no rows")
    if label is not None:
        if label not in df.columns:
            raise DewsDataError(f"label column {label!r} not in table {p} (columns: {_short(df.columns)})")
        if not pd.api.types.is_numeric_dtype(df[label]):
            raise DewsDataError(f"label column {label!r} must be numeric threat scores")
        if df[label].isna().any():
            raise DewsDataError(f"label column {label!r} has {int(df[label].isna().sum())} missing values")
    if time_column is not None:
        if time_column not in df.columns:
            raise DewsDataError(
                f"time column {time_column!r} not in table {p} (columns: {_short(df.columns)})"
            )
        t = df[time_column]
        if not pd.api.types.is_numeric_dtype(t):
            t = pd.to_datetime(t, errors="coerce")
            if t.isna().any():
                raise DewsDataError(
                    f"time column {time_column!r} has {int(t.isna().sum())} unparsable timestamps"
                )
        if sort:
            order = np.argsort(t.to_numpy(), kind="stable")
            df = df.iloc[order].reset_index(drop=True)
    return df


def _short(cols: Iterable[str], n: int = 8) -> str:
    cols = list(cols)
    text = ", ".join(map(str, cols[:n]))
    return text + (f", ... ({len(cols)} in all)" if len(cols) > n else "")


def feature_columns(df: pd.DataFrame, exclude: Sequence[str] = ()) -> list[str]:
    """Model-input columns of a table: numeric or boolean, minus identity/label columns."""
    skip = set(NON_FEATURE_COLUMNS) | set(exclude)
    cols = []
    for c in df.columns:
        if c in skip:
            continue
        s = df[c]
        if pd.api.types.is_bool_dtype(s) or pd.api.types.is_numeric_dtype(s):
            cols.append(c)
    return cols


#: Largest feature magnitude accepted. The tree models compare in float32 and scikit-learn sums
#: whole columns in float32 (its missing-value check): below 1e30, sums over a million rows stay
#: finite, and squares and products in float64 too. Real features are below 1e5.
MAX_FEATURE_MAGNITUDE = 1e30


def as_feature_matrix(df: pd.DataFrame, columns: Sequence[str]) -> np.ndarray:
    """Float matrix of ``columns`` (booleans as 0/1, missing values as NaN), validated."""
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise DewsDataError(
            f"table lacks {len(missing)} feature column(s) the model needs: {_short(missing)}"
        )
    out = np.empty((len(df), len(columns)), dtype=np.float64)
    for j, c in enumerate(columns):
        s = df[c]
        if pd.api.types.is_bool_dtype(s):
            out[:, j] = s.to_numpy(dtype=np.float64)
        elif pd.api.types.is_numeric_dtype(s):
            out[:, j] = pd.to_numeric(s, errors="coerce").to_numpy(dtype=np.float64)
        elif s.dropna().isin([True, False, "True", "False", "true", "false"]).all():
            out[:, j] = s.map({True: 1.0, False: 0.0, "True": 1.0, "False": 0.0,
                               "true": 1.0, "false": 0.0}).to_numpy(dtype=np.float64)
        else:
            raise DewsDataError(f"feature column {c!r} is not numeric (e.g. {s.dropna().iloc[0]!r})")
    if np.isinf(out).any():
        raise DewsDataError("feature table contains infinite values")
    return check_feature_magnitudes(out, columns)


def check_feature_magnitudes(X: np.ndarray, columns: Sequence[str]) -> np.ndarray:
    """``X`` itself; :class:`DewsDataError` if a value exceeds :data:`MAX_FEATURE_MAGNITUDE` (or is infinite)."""
    too_large = np.abs(np.nan_to_num(X)) > MAX_FEATURE_MAGNITUDE
    if too_large.any():
        row, col = (int(i[0]) for i in np.nonzero(too_large))
        raise DewsDataError(f"feature column {columns[col]!r} has a value beyond +-{MAX_FEATURE_MAGNITUDE:.4g} "
                            f"(row {row + 1}: {X[row, col]:.4g}); larger values overflow the models' float32 arithmetic")
    return X


def labels(scores: pd.Series | np.ndarray, threshold: int) -> np.ndarray:
    """Binary labels: a flight is positive iff its threat score >= ``threshold``."""
    return (np.asarray(scores, dtype=float) >= threshold).astype(int)


def train_test_split_chrono(n: int, train_fraction: float = CONFIG.train_fraction) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the chronological hold-out: earliest ``train_fraction`` / the rest."""
    cut = int(round(n * train_fraction))
    idx = np.arange(n)
    return idx[:cut], idx[cut:]
