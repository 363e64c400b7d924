"""DEWS model files: a fitted late fusion plus its feature schema and versions.

Layout: the magic line ``GUARDIAN-DEWS-MODEL``, a 4-byte big-endian header length, a UTF-8 JSON
header (format version, feature schema, label, threshold, library versions, SHA-256 of the
payload), then the pickled estimator. The header is read and checked *before* anything is
unpickled; a file without the magic line or with a wrong checksum is refused. A plain unpickler
calls whatever the file names, so the payload is read by :class:`_ModelUnpickler`, which
resolves only the classes a DEWS model is made of (scikit-learn's and dews's) and the handful of
numpy/scikit-learn reconstructors their pickles use; anything else (``os.system``,
``builtins.eval``, ...) is refused before it is called. The torch weights inside the
wide-and-deep model are restored with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["MODEL_FORMAT_VERSION", "ModelFileError", "SavedModel", "save_model", "load_model"]

MAGIC = b"GUARDIAN-DEWS-MODEL\n"
MODEL_FORMAT_VERSION = 1


class ModelFileError(ValueError):
    """A model file that cannot be used (not ours, corrupt, other version, wrong schema)."""


# Functions (not classes) that numpy's and scikit-learn's pickles call to rebuild objects.
_RECONSTRUCTORS = {
    *((core, name) for core in ("numpy._core.multiarray", "numpy.core.multiarray")
      for name in ("_reconstruct", "scalar")),
    ("numpy._core.numeric", "_frombuffer"), ("numpy.core.numeric", "_frombuffer"),
    *(("numpy.random._pickle", name) for name in ("__bit_generator_ctor", "__randomstate_ctor",
                                                   "__generator_ctor")),
    *((module, "newObj") for module in ("sklearn.metrics._dist_metrics", "sklearn.neighbors._kd_tree",
                                        "sklearn.neighbors._ball_tree")),
    ("copyreg", "_reconstructor"),
}
_NUMPY_CLASSES = {("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.random._mt19937", "MT19937"),
                  ("numpy.random._pcg64", "PCG64"), ("numpy.random._generator", "Generator"),
                  ("numpy.random.mtrand", "RandomState")}
_BUILTINS = {"set", "frozenset", "slice", "complex", "bytearray", "object"}
_MODEL_PACKAGES = ("sklearn", "dews")
_NOT_MODEL_PARTS = ("sklearn.utils._testing", "sklearn.externals")


class _ModelUnpickler(pickle.Unpickler):
    """Resolves only what a DEWS model is made of (see the module docstring)."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _RECONSTRUCTORS or (module, name) in _NUMPY_CLASSES or \
                (module == "builtins" and name in _BUILTINS):
            return super().find_class(module, name)
        if module.split(".")[0] in _MODEL_PACKAGES and not module.startswith(_NOT_MODEL_PARTS):
            found = super().find_class(module, name)
            if isinstance(found, type):  # a class: calling it builds an object, runs nothing else
                return found
        raise pickle.UnpicklingError(f"{module}.{name} is not part of a DEWS model")


@dataclass
class SavedModel:
    """A fitted estimator with the schema it expects."""

    estimator: Any
    features: list[str]
    label: str
    threshold: int
    time_column: str | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def check_columns(self, columns) -> None:
        """Raise :class:`ModelFileError` when a table lacks any of the model's features."""
        have = set(columns)
        missing = [c for c in self.features if c not in have]
        if missing:
            shown = ", ".join(missing[:10]) + (f", ... ({len(missing)} in all)" if len(missing) > 10 else "")
            raise ModelFileError(
                f"feature schema mismatch: the table lacks {len(missing)} of the model's "
                f"{len(self.features)} feature columns: {shown}"
            )


def _versions() -> dict[str, str]:
    import numpy
    import sklearn

    from . import __version__

    out = {"dews": __version__, "scikit-learn": sklearn.__version__, "numpy": numpy.__version__}
    try:
        import torch

        out["torch"] = torch.__version__
    except ImportError:  # pragma: no cover
        pass
    return out


def save_model(model: SavedModel, path: str | Path) -> Path:
    payload = pickle.dumps(model.estimator, protocol=pickle.HIGHEST_PROTOCOL)
    header = {
        "format_version": MODEL_FORMAT_VERSION,
        "features": list(model.features),
        "label": model.label,
        "threshold": int(model.threshold),
        "time_column": model.time_column,
        "meta": model.meta,
        "versions": _versions(),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
    }
    raw = json.dumps(header).encode()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(MAGIC + struct.pack(">I", len(raw)) + raw + payload)
    return p


def read_header(path: str | Path) -> tuple[dict[str, Any], bytes]:
    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"model file {p} does not exist")
    data = p.read_bytes()
    if not data.startswith(MAGIC) or len(data) < len(MAGIC) + 4:
        raise ModelFileError(f"{p} is not a DEWS model file (written by `guardian dews fit`)")
    (n,) = struct.unpack(">I", data[len(MAGIC): len(MAGIC) + 4])
    start = len(MAGIC) + 4
    try:
        header = json.loads(data[start: start + n].decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ModelFileError(f"{p}: corrupt model header") from None
    if not isinstance(header, dict) or header.get("format_version") != MODEL_FORMAT_VERSION:
        raise ModelFileError(
            f"{p}: model format version {header.get('format_version') if isinstance(header, dict) else '?'} "
            f"is not supported (this DEWS reads version {MODEL_FORMAT_VERSION}); refit the model"
        )
    for key, typ in (("features", list), ("label", str), ("threshold", int), ("payload_sha256", str)):
        if not isinstance(header.get(key), typ):
            raise ModelFileError(f"{p}: model header lacks a valid {key!r}")
    payload = data[start + n:]
    if hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise ModelFileError(f"{p}: model payload is corrupt (checksum mismatch)")
    return header, payload


def load_model(path: str | Path) -> SavedModel:
    """Read a model file written by :func:`save_model` (validated before unpickling)."""
    header, payload = read_header(path)
    try:
        estimator = _ModelUnpickler(io.BytesIO(payload)).load()
    except Exception as exc:
        raise ModelFileError(f"{path}: cannot restore the model ({type(exc).__name__}: {exc})") from None
    meta = dict(header.get("meta") or {})
    meta["versions"] = header.get("versions", {})
    return SavedModel(estimator, header["features"], header["label"], header["threshold"],
                      header.get("time_column"), meta)
