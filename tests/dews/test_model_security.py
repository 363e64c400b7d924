"""Model files cannot run code (issue 11, item 1); the header is checked and checksummed (item 8).

The two hostile payloads below ran a command and truncated a file through the restricted
unpickler that format-1 model files were read with (checked against that loader before it was
replaced). They are built opcode by opcode, so the test owns every byte of them.
"""

import hashlib
import json
import pickle
import struct
import zipfile

import numpy as np
import pytest

from dews.cli import main
from dews.models import MODEL_NAMES, make_model
from dews.persist import MAGIC, ModelFileError, SavedModel, load_model, read_header, save_model

# ----------------------------------------------------------------------------- payloads

PROTO_2, PROTO_4 = b"\x80\x02", b"\x80\x04"
TUPLE1, TUPLE2, REDUCE, POP, STOP, STACK_GLOBAL = b"\x85", b"\x86", b"R", b"0", b".", b"\x93"


def _global(module, name):
    return b"c" + module.encode() + b"\n" + name.encode() + b"\n"


def _text(s):
    raw = s.encode()
    return b"X" + struct.pack("<I", len(raw)) + raw


def _call1(callable_ops, arg):
    return callable_ops + _text(arg) + TUPLE1 + REDUCE


def eval_payload(marker):
    """``eval`` reached from ``LogisticRegression.__init__.__globals__`` through the
    ``operator`` getters that sklearn modules re-export; the evaluated code creates ``marker``."""
    attrgetter = _global("sklearn.feature_selection._base", "attrgetter")
    itemgetter = _global("sklearn.utils.discovery", "itemgetter")
    put0, get0, put1, get1 = b"q\x00", b"h\x00", b"q\x01", b"h\x01"
    return (PROTO_2
            + _call1(attrgetter, "__init__.__globals__")
            + _global("sklearn.linear_model", "LogisticRegression") + TUPLE1 + REDUCE + put0 + POP
            + _call1(itemgetter, "__builtins__") + get0 + TUPLE1 + REDUCE + put1 + POP
            + _call1(itemgetter, "eval") + get1 + TUPLE1 + REDUCE
            + _call1(b"", f"open({str(marker)!r}, 'w').close()") + STOP)


def truncate_payload(victim):
    """Protocol 4 resolves dotted names: ``dews.models`` + ``io.FileIO`` is ``io.FileIO``,
    opened for writing on ``victim`` (which truncates it)."""
    return (PROTO_4 + _text("dews.models") + _text("io.FileIO") + STACK_GLOBAL
            + _text(str(victim)) + _text("w") + TUPLE2 + REDUCE + STOP)


def format1_file(path, payload):
    """A format-1 (pickle) model file around ``payload``, header and checksum valid."""
    header = json.dumps({"format_version": 1, "features": ["a"], "label": "threat_score", "threshold": 8,
                         "payload_sha256": hashlib.sha256(payload).hexdigest()}).encode()
    path.write_bytes(MAGIC + struct.pack(">I", len(header)) + header + payload)
    return path


def format2_file(path, payload, **fields):
    """A format-2 model file around ``payload`` with a correct checksum (as a forger would write it)."""
    from dews.persist import _checksum

    header = {"format_version": 2, "payload_format": "skops", "features": ["a"], "label": "threat_score",
              "threshold": 8, **fields}
    header["sha256"] = _checksum(header, payload)
    raw = json.dumps(header).encode()
    path.write_bytes(MAGIC + struct.pack(">I", len(raw)) + raw + payload)
    return path


@pytest.fixture
def bait(tmp_path):
    marker, victim = tmp_path / "ran", tmp_path / "victim.txt"
    victim.write_text("precious")
    return marker, victim


def _unharmed(bait):
    marker, victim = bait
    return not marker.exists() and victim.read_text() == "precious"


# ----------------------------------------------------------------------------- refused unrun


def _payload(kind, bait):
    marker, victim = bait
    return eval_payload(marker) if kind == "eval chain" else truncate_payload(victim)


@pytest.mark.parametrize("kind,trusted_error", [("eval chain", "attrgetter is not part of a DEWS model"),
                                                ("dotted name", "io.FileIO is not part of a DEWS model")])
def test_both_payloads_are_refused_unrun_without_and_with_trust(tmp_path, bait, kind, trusted_error):
    path = format1_file(tmp_path / "evil.dews", _payload(kind, bait))
    with pytest.raises(ModelFileError, match="format-1 model file .* --trust"):
        load_model(path)
    assert _unharmed(bait)
    with pytest.raises(ModelFileError, match=trusted_error):  # --trust keeps the restricted unpickler
        load_model(path, trust=True)
    assert _unharmed(bait)


def test_the_cli_refuses_both_payloads_and_names_trust(tmp_path, bait, capsys):
    table = tmp_path / "t.csv"
    table.write_text("id,a\n1,0.5\n")
    for kind in ("eval chain", "dotted name"):
        path = format1_file(tmp_path / "evil.dews", _payload(kind, bait))
        assert main(["predict", "--model", str(path), "--table", str(table)]) == 2
        err = capsys.readouterr().err
        assert "--trust" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert _unharmed(bait)


@pytest.mark.parametrize("kind", ["eval chain", "dotted name"])
def test_the_new_format_refuses_a_pickle_payload(tmp_path, bait, kind):
    path = format2_file(tmp_path / "evil.dews", _payload(kind, bait))
    with pytest.raises(ModelFileError, match="corrupt model payload"):
        load_model(path, trust=True)
    assert _unharmed(bait)


def skops_naming(module, name):
    """A real skops payload (an empty ``ConstantColumnRemover``) whose object claims to be ``module.name``."""
    import io

    import skops.io as sio

    from dews.models import ConstantColumnRemover

    with zipfile.ZipFile(io.BytesIO(sio.dumps(ConstantColumnRemover()))) as z:
        schema = json.loads(z.read("schema.json"))
    schema.update({"__module__": module, "__class__": name})
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("schema.json", json.dumps(schema))
    return buf.getvalue()


@pytest.mark.parametrize("module,name", [("dews.models", "io.FileIO"), ("builtins", "eval"), ("posix", "system"),
                                         ("sklearn.utils.discovery", "itemgetter"), ("io", "FileIO")])
def test_the_new_format_refuses_types_outside_the_allow_list(tmp_path, bait, module, name):
    """skops payloads naming callables (or a dotted name under dews) are refused before anything is built."""
    import skops.io as sio

    payload = skops_naming(module, name)
    path = format2_file(tmp_path / "evil.dews", payload)
    with pytest.raises(ModelFileError, match="not part of a DEWS model"):
        load_model(path)
    real = sio.dumps({"f": __import__("os").system})  # skops's own encoding of a function
    with pytest.raises(ModelFileError, match="not part of a DEWS model"):
        load_model(format2_file(tmp_path / "fn.dews", real))
    assert _unharmed(bait)


def test_a_trusted_format1_file_still_loads(tmp_path):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(60, 4))
    y = (X[:, 0] > 0).astype(int)
    pipe = make_model("logistic_regression", k=3).fit(X, y)
    payload = pickle.dumps(pipe, protocol=pickle.HIGHEST_PROTOCOL)
    header = json.dumps({"format_version": 1, "features": ["a", "b", "c", "d"], "label": "s", "threshold": 8,
                         "payload_sha256": hashlib.sha256(payload).hexdigest()}).encode()
    path = tmp_path / "old.dews"
    path.write_bytes(MAGIC + struct.pack(">I", len(header)) + header + payload)
    with pytest.raises(ModelFileError, match="--trust"):
        load_model(path)
    np.testing.assert_array_equal(load_model(path, trust=True).estimator.predict_proba(X), pipe.predict_proba(X))
    table = tmp_path / "t.csv"
    table.write_text("a,b,c,d\n" + "\n".join(",".join(map(str, r)) for r in X[:3]) + "\n")
    assert main(["predict", "--model", str(path), "--table", str(table), "--trust"]) == 0


# ----------------------------------------------------------------------------- round trip


def test_every_model_and_the_fusion_round_trip_bit_identically(tmp_path, hague, htp):
    from dews._fast import FastPipeline

    _, cols, X = hague
    _, fusion, _, _ = htp
    path = save_model(SavedModel(fusion, cols, "threat_score", 8, "t_start"), tmp_path / "htp.dews")
    back = load_model(path).estimator
    assert back.names_ == list(MODEL_NAMES)
    np.testing.assert_array_equal(back.model_scores(X, used_only=False), fusion.model_scores(X, used_only=False))
    np.testing.assert_array_equal(back.predict_proba(X), fusion.predict_proba(X))
    np.testing.assert_array_equal(back.predict(X), fusion.predict(X))
    assert [type(f) for f in back._fast] == [FastPipeline] * len(MODEL_NAMES)  # compiled from the loaded model
    for before, after in zip(fusion.estimators_, back.estimators_):  # the plain pipelines too
        np.testing.assert_array_equal(after.predict_proba(X), before.predict_proba(X))
    for i in range(0, len(X), 40):
        assert back.predict_proba(X[i: i + 1])[0, 1] == fusion.predict_proba(X[i: i + 1])[0, 1]


def test_the_payload_holds_no_pickle_and_torch_weights_are_arrays(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 4))
    y = (X[:, 1] > 0).astype(int)
    pipe = make_model("wide_and_deep", k=3).fit(X, y)
    path = save_model(SavedModel(pipe, list("abcd"), "s", 8), tmp_path / "w.dews")
    _, payload = read_header(path)
    with zipfile.ZipFile(__import__("io").BytesIO(payload)) as z:
        schema = z.read("schema.json").decode()
        assert all(name == "schema.json" or name.endswith(".npy") for name in z.namelist())
    assert "BytesNode" not in schema and "torch" not in schema
    np.testing.assert_array_equal(load_model(path).estimator.predict_proba(X), pipe.predict_proba(X))


# ----------------------------------------------------------------------------- header


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    rng = np.random.default_rng(2)
    X = rng.normal(size=(60, 3))
    y = (X[:, 0] - X[:, 2] > 0).astype(int)
    pipe = make_model("logistic_regression", k=3).fit(X, y)
    path = save_model(SavedModel(pipe, ["x0", "x1", "x2"], "s", 8), tmp_path_factory.mktemp("m") / "m.dews")
    return path, X


def _rewrite_header(path, out, change):
    header, payload = read_header(path)
    change(header)
    raw = json.dumps(header).encode()
    out.write_bytes(MAGIC + struct.pack(">I", len(raw)) + raw + payload)
    return out


def test_a_reordered_feature_list_fails_the_checksum(small_model, tmp_path):
    path, _ = small_model
    evil = _rewrite_header(path, tmp_path / "rev.dews", lambda h: h["features"].reverse())
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        load_model(evil)


@pytest.mark.parametrize("key,value,match", [
    ("features", "x0", "'features' must be a list"), ("features", ["x0", "x0", "x1"], "distinct"),
    ("features", [1, 2, 3], "'features' must be"), ("threshold", "8", "'threshold' must be a whole number"),
    ("threshold", True, "'threshold'"), ("label", None, "'label' must be a string"),
    ("time_column", 3, "'time_column'"), ("meta", [1], "'meta' must be an object"),
    ("format_version", "2", r"format version \? is not supported"), ("sha256", 5, "'sha256'"),
    ("payload_format", "pickle", "payload_format"),
])
def test_header_fields_of_the_wrong_type_are_refused_in_one_line(small_model, tmp_path, capsys, key, value, match):
    path, _ = small_model
    bad = _rewrite_header(path, tmp_path / "bad.dews", lambda h: h.__setitem__(key, value))
    with pytest.raises(ModelFileError, match=match):
        load_model(bad)
    table = tmp_path / "t.csv"
    table.write_text("x0,x1,x2\n1,2,3\n")
    assert main(["predict", "--model", str(bad), "--table", str(table)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_header_that_lists_other_features_than_the_model_takes_is_refused(small_model, tmp_path):
    from dews.persist import _checksum

    path, _ = small_model

    def two_features(h):
        h["features"] = ["x0", "x1"]
        h["sha256"] = _checksum(h, read_header(path)[1])

    with pytest.raises(ModelFileError, match="takes 3 features but its header lists 2"):
        load_model(_rewrite_header(path, tmp_path / "w.dews", two_features))


# ----------------------------------------------------------------------------- compiled parts


def _tree_pipeline_with(edit):
    """A fitted decision-tree pipeline whose tree's node array was edited by ``edit(nodes)``."""
    from sklearn.tree._tree import Tree

    rng = np.random.default_rng(5)
    X = rng.normal(size=(80, 3))
    pipe = make_model("decision_tree", k=3).fit(X, (X[:, 0] * X[:, 1] > 0).astype(int))
    tree = pipe[-1].tree_
    state = tree.__getstate__()
    state["nodes"] = state["nodes"].copy()
    edit(state["nodes"])
    bad = Tree(tree.n_features, tree.n_classes, tree.n_outputs)
    bad.__setstate__(state)
    pipe[-1].tree_ = bad
    return pipe


@pytest.mark.parametrize("name,edit", [
    ("child out of range", lambda nodes: nodes["left_child"].__setitem__(0, 10**6)),
    ("cycle", lambda nodes: nodes["right_child"].__setitem__(0, 0)),
    ("feature out of range", lambda nodes: nodes["feature"].__setitem__(0, 7)),
])
def test_trees_whose_node_indices_would_read_outside_memory_are_refused(tmp_path, name, edit):
    """scikit-learn walks trees without bounds checks; skops does not trust Tree by default for
    that reason, so the reader checks every tree it rebuilds."""
    path = save_model(SavedModel(_tree_pipeline_with(edit), ["a", "b", "c"], "s", 8), tmp_path / "t.dews")
    with pytest.raises(ModelFileError, match="inconsistent decision tree"):
        load_model(path)


def test_neighbour_indices_are_rebuilt_from_the_training_points(tmp_path):
    """A k-d tree whose point indices lie outside the training points (as a crafted file could
    hold) is not used: the reader rebuilds the index, and predictions are the fitted model's."""
    from sklearn.neighbors import KDTree

    rng = np.random.default_rng(6)
    X = rng.normal(size=(70, 3))
    pipe = make_model("knn", k=3).fit(X, (X[:, 0] > 0).astype(int))
    expected = pipe.predict_proba(X)
    knn = pipe[-1].estimator_
    assert knn._fit_method == "kd_tree"
    state = list(knn._tree.__getstate__())
    state[1] = np.full_like(state[1], 10**9)  # idx_array: every index out of range
    forged = KDTree.__new__(KDTree)
    forged.__setstate__(tuple(state))
    knn._tree = forged
    path = save_model(SavedModel(pipe, ["a", "b", "c"], "s", 8), tmp_path / "k.dews")
    back = load_model(path).estimator
    assert int(np.asarray(back[-1].estimator_._tree.get_arrays()[1]).max()) < len(knn._fit_X)
    np.testing.assert_array_equal(back.predict_proba(X), expected)


@pytest.mark.parametrize("attr,shape_change", [("_dual_coef_", lambda a: a[:, :-1]), ("_intercept_", lambda a: a[:0]),
                                               ("_n_support", lambda a: a + 1)])
def test_svms_whose_arrays_libsvm_would_overread_are_refused(tmp_path, attr, shape_change):
    rng = np.random.default_rng(7)
    X = rng.normal(size=(60, 3))
    pipe = make_model("svm", k=3).fit(X, (X[:, 0] > 0).astype(int))
    svc = pipe[-1].calibrated_classifiers_[0].estimator
    setattr(svc, attr, shape_change(getattr(svc, attr)))
    path = save_model(SavedModel(pipe, ["a", "b", "c"], "s", 8), tmp_path / "svm.dews")
    with pytest.raises(ModelFileError, match="inconsistent support vectors"):
        load_model(path)
