"""Run folders: ``config.json`` (format, version, configuration) and torch weights, written
atomically (a reader never sees half a file) and read back with ``torch.load(weights_only=True)``."""

from __future__ import annotations

import io
import json
import pickle
from pathlib import Path

import torch

from engine import write_atomically

from .data import StateDataError

__all__ = ["FORMAT", "VERSION", "load_weights", "read_config", "save_weights", "write_json", "write_text"]

FORMAT = "guardian-state-model"
VERSION = 1


def write_text(path: Path, text: str) -> None:
    write_atomically(Path(path), text.encode())


def write_json(path: Path, value) -> None:
    write_text(path, json.dumps(value, indent=2, sort_keys=True) + "\n")


def save_weights(path: Path, state: dict) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    write_atomically(Path(path), buf.getvalue())


def load_weights(path: Path) -> dict:
    try:
        return torch.load(Path(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise StateDataError(f"{path} does not exist (train first: guardian state train --out ...)") from None
    except Exception as exc:  # a truncated or foreign file: torch raises several kinds
        raise StateDataError(f"{path} is not a readable STATE weights file ({unreadable_reason(exc)})") from None


def unreadable_reason(exc: Exception) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, without torch's advice to retry with
    weights_only=False (the unsafe load these readers exist to avoid)."""
    if isinstance(exc, pickle.UnpicklingError):
        return "not a torch file of tensors only"
    return f"{type(exc).__name__}: {str(exc)[:200]}"


def read_config(run: Path) -> dict:
    """The configuration of a trained run, refused in words when it is not this version's."""
    path = Path(run) / "config.json"
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise StateDataError(f"{run} is not a STATE run folder (no config.json)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StateDataError(f"cannot read {path}: {exc}") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise StateDataError(f"{path} is not a STATE model configuration")
    if raw.get("version") != VERSION:
        raise StateDataError(f"{path} is a STATE model of version {raw.get('version')!r}; this guardian reads "
                             f"version {VERSION} (retrain with guardian state train)")
    if not isinstance(raw.get("config"), dict):
        raise StateDataError(f"{path} lacks its configuration")
    return raw


def write_atomically_figure(fig, path: Path) -> None:
    """Save a matplotlib figure as PNG atomically, then close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    write_atomically(Path(path), buf.getvalue())
