import json
import struct

import numpy as np
import pytest

from dews.models import make_model
from dews.persist import MAGIC, ModelFileError, SavedModel, load_model, save_model


def test_model_file_round_trip_with_torch_weights(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 5))
    y = (X[:, 0] > 0).astype(int)
    pipe = make_model("wide_and_deep", k=3).fit(X, y)
    p = save_model(SavedModel(pipe, [f"f{i}" for i in range(5)], "threat_score", 8, "t_start"), tmp_path / "m.dews")
    back = load_model(p)
    np.testing.assert_array_equal(back.estimator.predict_proba(X), pipe.predict_proba(X))
    assert back.features == [f"f{i}" for i in range(5)] and back.threshold == 8
    assert back.meta["versions"]["torch"].startswith("2.")
    back.check_columns(["f0", "f1", "f2", "f3", "f4", "extra"])
    with pytest.raises(ModelFileError, match="lacks 1 of the model's 5"):
        back.check_columns(["f0", "f1", "f2", "f3"])


def test_other_format_versions_are_refused_before_unpickling(tmp_path):
    header = json.dumps({"format_version": 99, "features": [], "label": "x", "threshold": 8,
                         "payload_sha256": "0"}).encode()
    p = tmp_path / "future.dews"
    p.write_bytes(MAGIC + struct.pack(">I", len(header)) + header + b"not a pickle")
    with pytest.raises(ModelFileError, match="format version 99 is not supported"):
        load_model(p)
    (tmp_path / "junk.dews").write_bytes(MAGIC + b"\x00\x00\x00\x05{oops")
    with pytest.raises(ModelFileError, match="corrupt model header"):
        load_model(tmp_path / "junk.dews")


def test_a_model_file_cannot_run_code(tmp_path):
    """A format-1 payload naming os.system (valid header and checksum) is refused unrun, trusted or not."""
    import hashlib
    import os
    import pickle

    marker = tmp_path / "ran"

    class Exploit:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    payload = pickle.dumps(Exploit())
    header = json.dumps({"format_version": 1, "features": [], "label": "x", "threshold": 8,
                         "payload_sha256": hashlib.sha256(payload).hexdigest()}).encode()
    p = tmp_path / "evil.dews"
    p.write_bytes(MAGIC + struct.pack(">I", len(header)) + header + payload)
    with pytest.raises(ModelFileError, match="format-1 model file .* --trust"):
        load_model(p)
    with pytest.raises(ModelFileError, match="system is not part of a DEWS model"):
        load_model(p, trust=True)
    assert not marker.exists()


def test_writes_are_atomic_renames_and_leave_no_temporary_files(tmp_path):
    """save_model writes a temporary file beside the target and renames it over the target:
    a reader sees the old file or the new one, never half of one (a new inode, not a rewrite)."""
    import os

    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 3))
    pipe = make_model("naive_bayes", k=2).fit(X, (X[:, 0] > 0).astype(int))
    target = tmp_path / "m.dews"
    save_model(SavedModel(pipe, ["a", "b", "c"], "s", 8), target)
    first = os.stat(target).st_ino
    keep_open = target.open("rb")  # a reader holding the old file keeps reading the old bytes
    old_bytes = target.read_bytes()
    save_model(SavedModel(pipe, ["a", "b", "c"], "s", 3), target)
    assert os.stat(target).st_ino != first and keep_open.read() == old_bytes
    keep_open.close()
    assert load_model(target).threshold == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.dews"]


def test_metadata_that_is_not_json_is_refused_before_writing(tmp_path):
    rng = np.random.default_rng(4)
    X = rng.normal(size=(40, 3))
    pipe = make_model("naive_bayes", k=2).fit(X, (X[:, 0] > 0).astype(int))
    with pytest.raises(ModelFileError, match="not valid JSON"):
        save_model(SavedModel(pipe, ["a", "b", "c"], "s", 8, meta={"f1": float("nan")}), tmp_path / "m.dews")
    assert not any(tmp_path.iterdir())


def test_a_payload_that_would_unpack_past_the_bound_is_refused_before_reading(tmp_path, monkeypatch):
    import dews.persist as persist

    rng = np.random.default_rng(5)
    X = rng.normal(size=(40, 3))
    pipe = make_model("naive_bayes", k=2).fit(X, (X[:, 0] > 0).astype(int))
    path = save_model(SavedModel(pipe, ["a", "b", "c"], "s", 8), tmp_path / "m.dews")
    load_model(path)
    monkeypatch.setattr(persist, "MAX_UNPACKED_BYTES", 1000)  # a small model then counts as a zip bomb
    with pytest.raises(ModelFileError, match="unpacks to .* more than the 1000"):
        load_model(path)


def test_a_missing_model_file_is_said_to_be_missing(tmp_path):
    # ModelFileError is a ValueError: raised inside the reader's NUL-name clause it was reported
    # as "bad model file name"
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "absent.skops")
