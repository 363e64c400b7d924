"""Fuzzing the DEWS model reader (issue 11): random bytes, truncated and bit-flipped real model
files, random headers and random skops schemas. The property: :func:`dews.persist.load_model`
returns a model or raises :class:`ModelFileError`, nothing else, and never runs anything (a
marker file that a payload could create stays absent). Quick profile: a few seconds in CI."""

import hashlib
import json
import struct
import zipfile
from io import BytesIO

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dews.models import make_model
from dews.persist import MAGIC, ModelFileError, SavedModel, _checksum, load_model, save_model

QUICK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def real_file(tmp_path_factory):
    """A real (small) model file: a fitted pipeline with its imputer, selectors and a tree."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 4))
    y = (X[:, 0] > 0).astype(int)
    pipe = make_model("decision_tree", k=3).fit(X, y)
    path = save_model(SavedModel(pipe, list("abcd"), "s", 8), tmp_path_factory.mktemp("real") / "m.dews")
    return path.read_bytes()


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _read(data, folder):
    """The property: a model or ModelFileError (anything else propagates and fails the test)."""
    path = folder / "fuzz.dews"
    path.write_bytes(data)
    try:
        return load_model(path)
    except ModelFileError as exc:
        assert str(exc) and "\n" not in str(exc)  # one line for the CLI
        return None
    finally:
        assert not (folder / "ran").exists()


@QUICK
@given(st.binary(max_size=300))
def test_random_bytes(scratch, data):
    _read(data, scratch)
    _read(MAGIC + data, scratch)


@QUICK
@given(st.data())
def test_truncated_real_files(scratch, real_file, data):
    cut = data.draw(st.integers(0, len(real_file) - 1))
    assert _read(real_file[:cut], scratch) is None  # every cut loses the checksum or the layout


@QUICK
@given(st.data())
def test_bit_flipped_real_files(scratch, real_file, data):
    flips = data.draw(st.lists(st.integers(0, len(real_file) * 8 - 1), min_size=1, max_size=4, unique=True))
    raw = bytearray(real_file)
    for bit in flips:
        raw[bit // 8] ^= 1 << (bit % 8)
    assert _read(bytes(raw), scratch) is None  # the checksum (or the layout) sees every flip


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12)
header_keys = st.sampled_from(["format_version", "payload_format", "features", "label", "threshold",
                               "time_column", "meta", "versions", "sha256", "payload_sha256"])


@QUICK
@given(st.dictionaries(header_keys, json_values, max_size=10), st.booleans(), st.booleans())
def test_random_headers_with_and_without_a_valid_checksum(scratch, real_file, header, valid_sum, trust):
    (n,) = struct.unpack(">I", real_file[len(MAGIC): len(MAGIC) + 4])
    payload = real_file[len(MAGIC) + 4 + n:]
    if valid_sum:  # as a forger would: the checksum only detects corruption
        header["sha256"] = _checksum(header, payload)
        header["payload_sha256"] = hashlib.sha256(payload).hexdigest()
    raw = json.dumps(header).encode()
    path = scratch / "fuzz.dews"
    path.write_bytes(MAGIC + struct.pack(">I", len(raw)) + raw + payload)
    try:
        load_model(path, trust=trust)
    except ModelFileError:
        pass


skops_nodes = st.sampled_from(["ObjectNode", "FunctionNode", "ReduceNode", "MethodNode", "OperatorFuncNode",
                               "TypeNode", "DictNode", "ListNode", "NdArrayNode", "BytesNode", "JsonNode"])
names = st.sampled_from(["builtins", "os", "posix", "subprocess", "io", "operator", "dews.models", "sklearn.utils",
                         "numpy", "eval", "system", "FileIO", "io.FileIO", "itemgetter", "attrgetter",
                         "ConstantColumnRemover", "Pipeline", "sklearn.pipeline", "ndarray", "dict"])


def _schema(draw_node):
    return st.fixed_dictionaries({"__class__": names, "__module__": names, "__loader__": skops_nodes,
                                  "content": draw_node}, optional={"__id__": st.integers(0, 5)})


skops_schemas = st.recursive(json_values, lambda inner: _schema(inner | st.lists(inner, max_size=3)), max_leaves=8)


@QUICK
@given(skops_schemas)
def test_random_skops_schemas_naming_callables(scratch, schema):
    buf = BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("schema.json", json.dumps({"protocol": 2, "_skops_version": "0.16.0", **schema}
                                             if isinstance(schema, dict) else schema))
    payload = buf.getvalue()
    header = {"format_version": 2, "payload_format": "skops", "features": ["a"], "label": "s", "threshold": 8}
    header["sha256"] = _checksum(header, payload)
    raw = json.dumps(header).encode()
    _read(MAGIC + struct.pack(">I", len(raw)) + raw + payload, scratch)
