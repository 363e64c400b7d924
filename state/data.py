"""The real shapes: 349 planar projections of real Hague flights (128x128, packed bits in
``data/state-hague/planar.npz``), their threat labels joined by flight id with the DEWS table, and
a chronological hold-out of the labelled flights (as DEWS evaluates).

Threatening means ``threat_score >= 7`` (seed section 3.5.1.1). Flights that the DEWS table does
not list keep the label ``UNLABELLED`` (-1): they are never given a guessed class.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["GRID", "THREAT_SCORE", "UNLABELLED", "AltitudeProfiles", "Shapes", "StateDataError",
           "load_altitude_profiles", "load_shapes", "pack", "unpack"]

GRID = 128                 # the seed's planar resolution (section 3.5.1.2)
THREAT_SCORE = 7           # threatening iff threat_score >= 7 (section 3.5.1.1)
UNLABELLED = -1
_ENV = "GUARDIAN_STATE_DATA"


class StateDataError(ValueError):
    """Bad or missing STATE input, worded for the user (the CLI exits 2 on it)."""


def data_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """The folder holding ``planar.npz`` and ``altitude_profiles.json``: explicit, else
    ``$GUARDIAN_STATE_DATA``, else ``data/state-hague`` of the repository."""
    candidate = path if path is not None else os.environ.get(_ENV)
    folder = Path(candidate) if candidate is not None else Path(__file__).resolve().parent.parent / "data" / "state-hague"
    if not folder.is_dir():
        raise StateDataError(f"STATE data folder {folder} does not exist (set {_ENV} or pass a folder)")
    return folder


def pack(images: np.ndarray) -> np.ndarray:
    """(n, H, W) booleans -> (n, H*W/8) uint8, row-major bits (``np.packbits``)."""
    images = np.asarray(images, bool)
    return np.packbits(images.reshape(images.shape[0], -1), axis=1)


def unpack(bits: np.ndarray, side: int = GRID) -> np.ndarray:
    """Inverse of :func:`pack`: (n, side*side/8) uint8 -> (n, side, side) booleans."""
    bits = np.asarray(bits, np.uint8)
    if bits.ndim != 2 or bits.shape[1] * 8 != side * side:
        raise StateDataError(f"packed planar projections must have shape (n, {side * side // 8}), not {bits.shape}")
    return np.unpackbits(bits, axis=1).reshape(-1, side, side).astype(bool)


@dataclass(frozen=True)
class Shapes:
    """The real planar projections with their labels, ordered by flight id.

    ``label`` is 1 (threatening), 0 (safe) or ``UNLABELLED``; ``t_start`` is the flight's start
    (numpy datetime64, NaT when unlabelled); ``train``/``test`` index the labelled flights of the
    chronological hold-out (earliest fraction trains)."""

    ids: np.ndarray
    images: np.ndarray       # (n, 128, 128) bool
    label: np.ndarray        # (n,) int
    t_start: np.ndarray
    train: np.ndarray
    test: np.ndarray

    @property
    def labelled(self) -> np.ndarray:
        return np.flatnonzero(self.label != UNLABELLED)


def _read_planar(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    path = folder / "planar.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            ids, bits = np.asarray(z["ids"]), np.asarray(z["bits"])
    except (OSError, KeyError, ValueError) as exc:
        raise StateDataError(f"cannot read the planar projections {path}: {exc}") from None
    if ids.ndim != 1 or len(ids) != len(bits) or len(np.unique(ids)) != len(ids):
        raise StateDataError(f"{path}: ids must be unique, one per packed image")
    return ids.astype(np.int64), unpack(bits)


def load_shapes(folder: str | os.PathLike[str] | None = None, *, table=None,
                train_fraction: float | None = None) -> Shapes:
    """The 349 real shapes joined by flight id with the DEWS table (``dews.data.load_hague``)."""
    from dews.config import CONFIG
    from dews.data import load_hague

    ids, images = _read_planar(data_dir(folder))
    df = load_hague() if table is None else table
    scores = dict(zip(df["id"].astype(int), df["threat_score"].astype(float)))
    starts = dict(zip(df["id"].astype(int), np.asarray(df["t_start"], "datetime64[ns]")))
    label = np.array([UNLABELLED if i not in scores else int(scores[i] >= THREAT_SCORE) for i in ids])
    t_start = np.array([starts.get(int(i), np.datetime64("NaT")) for i in ids], "datetime64[ns]")
    labelled = np.flatnonzero(label != UNLABELLED)
    order = labelled[np.argsort(t_start[labelled], kind="stable")]
    cut = int(round(len(order) * (CONFIG.train_fraction if train_fraction is None else train_fraction)))
    return Shapes(ids, images, label, t_start, np.sort(order[:cut]), np.sort(order[cut:]))


@dataclass(frozen=True)
class AltitudeProfiles:
    """Per-class altitude mean and std (metres) at positions ``x`` (0..100 % of a trajectory)."""

    x: np.ndarray
    mean: dict[int, np.ndarray]
    std: dict[int, np.ndarray]


def load_altitude_profiles(folder: str | os.PathLike[str] | None = None) -> AltitudeProfiles:
    path = data_dir(folder) / "altitude_profiles.json"
    try:
        raw = json.loads(path.read_text())
        x = np.asarray(raw["threat"]["x"], float)
        mean = {1: np.asarray(raw["threat"]["mean"], float), 0: np.asarray(raw["non_threat"]["mean"], float)}
        std = {1: np.asarray(raw["threat"]["std"], float), 0: np.asarray(raw["non_threat"]["std"], float)}
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise StateDataError(f"cannot read the altitude profiles {path}: {exc}") from None
    if any(a.shape != x.shape or not np.isfinite(a).all() for a in (*mean.values(), *std.values())):
        raise StateDataError(f"{path}: every profile needs finite mean and std at each of the {len(x)} positions")
    return AltitudeProfiles(x, mean, std)
