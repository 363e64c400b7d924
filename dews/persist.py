"""DEWS model files: a fitted late fusion plus its feature schema and versions.

Layout (format 2): the magic line ``GUARDIAN-DEWS-MODEL``, a 4-byte big-endian header length, a
UTF-8 JSON header (format version, feature schema, label, threshold, library versions, SHA-256),
then the estimator in the `skops <https://skops.readthedocs.io>`_ format (a zip of JSON and
``.npy`` arrays). skops cannot name a function: every object is rebuilt from its class name and
its attributes, and a class is built only when its exact name is in :data:`TRUSTED_TYPES` (the
classes a DEWS model is made of) or in skops' own list of safe scikit-learn/numpy types. The
header and the arrays are checked before anything is built.

The SHA-256 covers the header (canonical JSON without the ``sha256`` key) and the payload, so a
flipped bit or a reordered ``features`` list is seen. It detects **corruption, not tampering**:
whoever writes a file can write its checksum too. Safety against a hostile file comes from the
format, not from the checksum.

Format 1 files (the estimator as a Python pickle) can run code while they are read; they are
read only with ``load_model(path, trust=True)`` (``--trust`` on the command line), and then
still through :class:`_ModelUnpickler`, which resolves only classes defined in scikit-learn or
dews and a handful of numpy reconstructors.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import struct
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine import write_atomically

__all__ = ["MODEL_FORMAT_VERSION", "TRUSTED_TYPES", "ModelFileError", "SavedModel", "check_writable",
           "save_model", "load_model", "read_header"]

MAGIC = b"GUARDIAN-DEWS-MODEL\n"
MODEL_FORMAT_VERSION = 2
PICKLE_FORMAT_VERSION = 1  # read only with trust=True
_LENGTH = struct.Struct(">I")
#: Bound on a payload's unpacked size (the full 11-model fusion of the real table unpacks to 21 MB).
MAX_UNPACKED_BYTES = 1 << 30

#: The classes, besides skops' default safe types, that a DEWS model file may contain.
TRUSTED_TYPES = frozenset({
    "dews.fusion.LateFusionClassifier",
    "dews.models.ConstantColumnRemover",
    "dews.models.CorrelationFilter",
    "dews.models.MutualInfoSelector",
    "dews.models.RebalancedClassifier",
    "dews.models.WideAndDeepClassifier",
    "dews.models.ThreatScoreClassifier",
    "dews.models.FastRandomForestClassifier",
    "dews.models.FastExtraTreesClassifier",
    "dews.models.FastAdaBoostClassifier",
    "numpy.dtype",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.neighbors._ball_tree.BallTree",
    "sklearn.tree._tree.Tree",
})


class ModelFileError(ValueError):
    """A model file that cannot be used (not ours, corrupt, other version, wrong schema, unsafe).

    The only exception :func:`load_model` and :func:`read_header` raise for a bad file.
    """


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
    import skops

    from . import __version__

    out = {"dews": __version__, "scikit-learn": sklearn.__version__, "numpy": numpy.__version__,
           "skops": skops.__version__}
    try:
        import torch

        out["torch"] = torch.__version__
    except ImportError:  # pragma: no cover
        pass
    return out


def _canonical(header: dict[str, Any]) -> bytes:
    """The header as the checksum sees it: sorted keys, no whitespace, no ``sha256``."""
    body = {k: v for k, v in header.items() if k != "sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def _checksum(header: dict[str, Any], payload: bytes) -> str:
    digest = hashlib.sha256(_canonical(header))
    digest.update(payload)
    return digest.hexdigest()


# --------------------------------------------------------------------------- writing


def check_writable(path: str | Path) -> Path:
    """Raise :class:`ModelFileError` unless a model file can be written at ``path``.

    Called before a fit, so that minutes of training are not lost to a bad ``--out``.
    """
    p = Path(path)
    if p.is_dir():
        raise ModelFileError(f"cannot write the model to {p}: it is a folder")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p.parent):
            pass
    except OSError as exc:
        raise ModelFileError(f"cannot write the model to {p}: {exc.strerror or exc}") from None
    return p


def save_model(model: SavedModel, path: str | Path) -> Path:
    """Write ``model`` in format 2 (skops payload), atomically; :class:`ModelFileError` if it cannot."""
    import skops.io as sio

    payload = sio.dumps(model.estimator, compression=zipfile.ZIP_DEFLATED)
    header = {
        "format_version": MODEL_FORMAT_VERSION,
        "payload_format": "skops",
        "features": [str(c) for c in model.features],
        "label": str(model.label),
        "threshold": int(model.threshold),
        "time_column": model.time_column,
        "meta": model.meta,
        "versions": _versions(),
    }
    try:
        header["sha256"] = _checksum(header, payload)
    except ValueError as exc:  # NaN or infinity in meta: not JSON
        raise ModelFileError(f"model metadata is not valid JSON: {exc}") from None
    raw = json.dumps(header, allow_nan=False).encode()
    p = check_writable(path)
    try:
        write_atomically(p, MAGIC + _LENGTH.pack(len(raw)) + raw + payload)
    except OSError as exc:
        raise ModelFileError(f"cannot write the model to {p}: {exc.strerror or exc}") from None
    return p


# --------------------------------------------------------------------------- reading


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def _parse_header(raw: bytes, p: Path) -> dict[str, Any]:
    try:
        header = json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise ModelFileError(f"{p}: corrupt model header") from None
    if not isinstance(header, dict):
        raise ModelFileError(f"{p}: corrupt model header (not a JSON object)")
    return header


def _check_version(header: dict[str, Any], p: Path) -> int:
    version = header.get("format_version")
    if type(version) is not int or version not in (PICKLE_FORMAT_VERSION, MODEL_FORMAT_VERSION):
        shown = version if type(version) is int else "?"
        raise ModelFileError(f"{p}: model format version {shown} is not supported (this DEWS reads version "
                             f"{MODEL_FORMAT_VERSION}, and version {PICKLE_FORMAT_VERSION} with --trust); refit the model")
    return version


def _is_optional_str(v) -> bool:
    return v is None or isinstance(v, str)


_FIELD_RULES = (
    ("features", "a list of distinct column names",
     lambda v: isinstance(v, list) and all(isinstance(c, str) for c in v) and len(set(v)) == len(v)),
    ("label", "a string", lambda v: isinstance(v, str)),
    ("threshold", "a whole number", lambda v: type(v) is int),
    ("time_column", "a string or null", _is_optional_str),
    ("meta", "an object", lambda v: v is None or isinstance(v, dict)),
    ("versions", "an object", lambda v: v is None or isinstance(v, dict)),
)


def _check_fields(header: dict[str, Any], version: int, p: Path) -> None:
    digest_key = "payload_sha256" if version == PICKLE_FORMAT_VERSION else "sha256"
    if not isinstance(header.get(digest_key), str):
        raise ModelFileError(f"{p}: model header lacks a valid {digest_key!r} (a string)")
    if version == MODEL_FORMAT_VERSION and header.get("payload_format") != "skops":
        raise ModelFileError(f"{p}: model header's 'payload_format' must be \"skops\"")
    for key, what, ok in _FIELD_RULES:
        required = key in ("features", "label", "threshold")
        if (required or key in header) and not ok(header.get(key)):
            raise ModelFileError(f"{p}: model header's {key!r} must be {what}")


def _split_file(data: bytes, p: Path) -> tuple[bytes, bytes]:
    start = len(MAGIC) + _LENGTH.size
    if not data.startswith(MAGIC) or len(data) < start:
        raise ModelFileError(f"{p} is not a DEWS model file (written by `guardian dews fit`)")
    (n,) = _LENGTH.unpack(data[len(MAGIC): start])
    if n > len(data) - start:
        raise ModelFileError(f"{p}: corrupt model header (truncated file)")
    return data[start: start + n], data[start + n:]


def _read_bytes(path: str | Path) -> tuple[bytes, Path]:
    p = Path(path)
    if not p.is_file():  # pathlib answers False for a name with a NUL byte too
        raise ModelFileError(f"model file {p} does not exist (or is not a file)")
    try:
        return p.read_bytes(), p
    except OSError as exc:
        raise ModelFileError(f"cannot read model file {p}: {exc.strerror or exc}") from None


def read_header(path: str | Path) -> tuple[dict[str, Any], bytes]:
    """The validated header and the raw payload of a model file (nothing is built yet)."""
    data, p = _read_bytes(path)
    raw, payload = _split_file(data, p)
    header = _parse_header(raw, p)
    version = _check_version(header, p)
    _check_fields(header, version, p)
    if version == PICKLE_FORMAT_VERSION:
        ok = hashlib.sha256(payload).hexdigest() == header["payload_sha256"]
    else:
        ok = _checksum(header, payload) == header["sha256"]
    if not ok:
        raise ModelFileError(f"{p}: model file is corrupt (checksum mismatch)")
    return header, payload


def _load_skops(payload: bytes, p: Path) -> Any:
    import skops.io as sio
    from skops.io.exceptions import UntrustedTypesFoundException

    _check_unpacked_size(payload, p)
    try:
        # skops audits the whole tree against the trusted list before it builds anything
        # (the check get_untrusted_types makes, without parsing the payload twice)
        estimator = sio.loads(payload, trusted=sorted(TRUSTED_TYPES))
        _check_compiled_parts(estimator)
        return estimator
    except UntrustedTypesFoundException as exc:
        unsafe = sorted(exc.args[0]) if exc.args and isinstance(exc.args[0], (set, list)) else [str(exc)]
        shown = ", ".join(unsafe[:5]) + (", ..." if len(unsafe) > 5 else "")
        raise ModelFileError(f"{p}: the model names types that are not part of a DEWS model: {shown}") from None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{p}: corrupt model payload ({type(exc).__name__})") from None
    except Exception as exc:
        raise ModelFileError(_cannot_restore(p, exc)) from None


def _check_unpacked_size(payload: bytes, p: Path) -> None:
    """Refuse a zip that would unpack past :data:`MAX_UNPACKED_BYTES` (a zip bomb) before reading it.

    zipfile reads a member only up to its declared size, so the declared sizes bound the memory.
    """
    try:
        with zipfile.ZipFile(io.BytesIO(payload)) as z:
            total = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, ValueError, OSError) as exc:
        raise ModelFileError(f"{p}: corrupt model payload ({type(exc).__name__})") from None
    if total > MAX_UNPACKED_BYTES:
        raise ModelFileError(f"{p}: the model payload unpacks to {total} bytes, more than the {MAX_UNPACKED_BYTES} "
                             "this reader accepts")


def _parts(obj: Any, seen: set[int]):
    """Every scikit-learn/dews object reachable from ``obj`` (through attributes and containers)."""
    import numpy as np

    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, (list, tuple)):
        items = obj
    elif isinstance(obj, dict):
        items = obj.values()
    elif isinstance(obj, np.ndarray):
        items = obj.ravel().tolist() if obj.dtype == object else ()
    elif type(obj).__module__.split(".")[0] in _MODEL_PACKAGES and hasattr(obj, "__dict__"):
        yield obj
        items = vars(obj).values()
    else:
        items = ()
    for item in items:
        yield from _parts(item, seen)


def _check_compiled_parts(estimator: Any) -> None:
    """Make the compiled (unchecked) code safe to run on what skops rebuilt from the file.

    scikit-learn's tree walker and neighbour search index arrays without bounds checks, so a
    crafted file with node indices out of range could read outside memory (skops does not trust
    ``Tree`` by default for this reason). Every tree's children must lie inside it and after
    their parent (no cycles), its features inside the estimator's inputs; k-d and ball trees are
    rebuilt from the training points they index (the same build gives the same tree); an SVM's
    arrays must have the shapes libsvm reads them with.
    """
    from sklearn.neighbors._base import NeighborsBase
    from sklearn.svm._base import BaseLibSVM
    from sklearn.tree._tree import Tree

    for part in _parts(estimator, set()):
        tree = vars(part).get("tree_")
        if isinstance(tree, Tree):
            _check_tree(tree, part)
        if isinstance(part, NeighborsBase) and vars(part).get("_tree") is not None:
            _rebuild_neighbour_index(part)
        if isinstance(part, BaseLibSVM) and "support_vectors_" in vars(part):
            _check_libsvm_arrays(part)


def _check_tree(tree: Any, owner: Any) -> None:
    import numpy as np

    n = int(tree.node_count)
    left, right, feature = (np.asarray(a) for a in (tree.children_left, tree.children_right, tree.feature))
    node = np.arange(n)
    leaf = left == -1
    width = int(getattr(owner, "n_features_in_", -1))
    inner = ~leaf
    ok = (n >= 1 and left.shape == right.shape == feature.shape == (n,) and np.array_equal(leaf, right == -1)
          and bool(np.all((left[inner] > node[inner]) & (left[inner] < n)))
          and bool(np.all((right[inner] > node[inner]) & (right[inner] < n)))
          and int(tree.n_features) == width and bool(np.all((feature[inner] >= 0) & (feature[inner] < width))))
    if not ok:
        raise ValueError(f"inconsistent decision tree in {type(owner).__name__}")


def _check_libsvm_arrays(svm: Any) -> None:
    """libsvm reads the support vectors, coefficients and intercepts by the counts it is given."""
    import numpy as np

    sv, n_support = np.asarray(svm.support_vectors_), np.asarray(svm._n_support)
    n_classes = len(n_support)
    pairs = n_classes * (n_classes - 1) // 2
    ok = (sv.ndim == 2 and sv.dtype == np.float64 and sv.shape[1] == svm.n_features_in_
          and n_support.dtype.kind == "i" and bool((n_support >= 0).all()) and int(n_support.sum()) == sv.shape[0]
          and n_classes == len(svm.classes_) and np.shape(svm.support_) == (sv.shape[0],)
          and np.shape(svm._dual_coef_) == (n_classes - 1, sv.shape[0]) and np.shape(svm._intercept_) == (pairs,)
          and all(np.size(getattr(svm, k, ())) in (0, pairs) for k in ("_probA", "_probB")))
    if not ok:
        raise ValueError(f"inconsistent support vectors in {type(svm).__name__}")


def _rebuild_neighbour_index(knn: Any) -> None:
    import numpy as np

    points = knn._fit_X
    if not (isinstance(points, np.ndarray) and points.ndim == 2 and points.dtype == np.float64
            and points.shape[1] == knn.n_features_in_ and np.isfinite(points).all()):
        raise ValueError(f"inconsistent training points in {type(knn).__name__}")
    index = type(knn._tree)
    knn._tree = index(points, knn.leaf_size, metric=knn.effective_metric_, **(knn.effective_metric_params_ or {}))


def _cannot_restore(p: Path, exc: Exception) -> str:
    """One line, of bounded length, whatever the library's message holds."""
    return " ".join(f"{p}: cannot restore the model ({type(exc).__name__}: {exc})".split())[:500]


def _load_trusted_pickle(payload: bytes, p: Path) -> Any:
    from .models import legacy_torch_weights

    try:
        with legacy_torch_weights():
            return _ModelUnpickler(io.BytesIO(payload)).load()
    except Exception as exc:
        raise ModelFileError(_cannot_restore(p, exc)) from None


def _check_estimator(estimator: Any, header: dict[str, Any], p: Path) -> None:
    if not (hasattr(estimator, "predict_proba") and hasattr(estimator, "predict")):
        raise ModelFileError(f"{p}: the model is not a classifier ({type(estimator).__name__})")
    width = getattr(estimator, "n_features_in_", None)
    if width is not None and width != len(header["features"]):
        raise ModelFileError(f"{p}: the model takes {width} features but its header lists {len(header['features'])}")


def load_model(path: str | Path, *, trust: bool = False) -> SavedModel:
    """Read a model file written by :func:`save_model`.

    Every problem is a :class:`ModelFileError`. A format-1 (pickle) file is refused unless
    ``trust=True``: pickle can run code, so only read one you wrote yourself.
    """
    header, payload = read_header(path)
    p = Path(path)
    if header["format_version"] == PICKLE_FORMAT_VERSION:
        if not trust:
            raise ModelFileError(
                f"{p} is a format-1 model file (a Python pickle, which can run code when it is read); "
                "refit it with `guardian dews fit`, or, only if you wrote it yourself, read it with --trust")
        estimator = _load_trusted_pickle(payload, p)
    else:
        estimator = _load_skops(payload, p)
    _check_estimator(estimator, header, p)
    meta = dict(header.get("meta") or {})
    meta["versions"] = header.get("versions") or {}
    return SavedModel(estimator, header["features"], header["label"], header["threshold"],
                      header.get("time_column"), meta)


# --------------------------------------------------------------------------- format 1 (pickle, --trust)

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


def _defined_in_model_package(found: Any) -> bool:
    # a class *defined* there, not one re-exported (operator.itemgetter in sklearn.utils.discovery)
    home = getattr(found, "__module__", None) or ""
    return isinstance(found, type) and home.split(".")[0] in _MODEL_PACKAGES and not home.startswith(_NOT_MODEL_PARTS)


class _ModelUnpickler(pickle.Unpickler):
    """Defence in depth for ``trust=True``: resolves only what a DEWS model is made of.

    It is not a sandbox (pickle never is); it refuses the known ways out: dotted names
    (protocol 4's ``dews.models`` + ``io.FileIO``) and classes merely imported by a
    scikit-learn module (``operator.itemgetter`` through ``sklearn.utils.discovery``).
    """

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _RECONSTRUCTORS or (module, name) in _NUMPY_CLASSES or \
                (module == "builtins" and name in _BUILTINS):
            return super().find_class(module, name)
        if "." not in name and module.split(".")[0] in _MODEL_PACKAGES and not module.startswith(_NOT_MODEL_PARTS):
            found = super().find_class(module, name)
            if _defined_in_model_package(found):  # a class: calling it builds an object, runs nothing else
                return found
        raise pickle.UnpicklingError(f"{module}.{name} is not part of a DEWS model")
