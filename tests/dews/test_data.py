import hashlib

import numpy as np
import pandas as pd
import pytest

import dews
from dews.config import CONFIG, THREAT_LEVELS, threat_threshold
from dews.data import (
    HAGUE_SHA256,
    DewsDataError,
    as_feature_matrix,
    feature_category,
    feature_columns,
    hague_path,
    labels,
    load_hague,
    load_table,
)


def test_real_table_is_in_the_repo_with_its_licence():
    p = hague_path()
    assert p.parts[-3:] == ("data", "dews-hague", "features.csv")
    assert hashlib.sha256(p.read_bytes()).hexdigest() == HAGUE_SHA256
    assert "Apache License" in (p.parent / "LICENSE").read_text()
    assert "nsail-lab/DEWS-DroneEarlyWarningSystem" in (p.parent / "README.md").read_text()


def test_load_hague_shape_order_and_positives():
    df = load_hague(verify=True)
    assert df.shape == (241, 88)
    assert pd.to_datetime(df.t_start).is_monotonic_increasing
    counts = {lv: int(labels(df.threat_score, thr).sum()) for lv, thr in THREAT_LEVELS.items()}
    assert counts == {"LTP": 126, "MTP": 93, "HTP": 22}


def test_path_override(tmp_path, monkeypatch):
    df = load_hague()
    df.head(20).to_csv(tmp_path / "features.csv", index=False)
    monkeypatch.setenv("GUARDIAN_DEWS_DATA", str(tmp_path))
    assert len(load_hague()) == 20
    assert len(load_hague(tmp_path / "features.csv")) == 20
    with pytest.raises(DewsDataError, match="not found"):
        load_hague(tmp_path / "nope.csv")
    with pytest.raises(DewsDataError, match="not the released"):
        load_hague(verify=True)


def test_thresholds_live_in_one_place():
    assert dict(THREAT_LEVELS) == {"LTP": 3, "MTP": 4, "HTP": 8}
    assert CONFIG.threat_levels is THREAT_LEVELS
    assert threat_threshold("htp") == 8 and threat_threshold("5") == 5
    for bad in ("11", "0", "2.5", "high", None):
        with pytest.raises(ValueError):
            threat_threshold(bad)


def test_feature_columns_and_categories():
    df = load_hague()
    cols = feature_columns(df)
    assert len(cols) == 83
    assert not {"threat_score", "id", "t_start", "vehicle_model", "serial"} & set(cols)
    cats = {feature_category(c) for c in cols}
    assert cats == {"basic", "capability", "altitude", "speed", "nofly", "history"}
    X = as_feature_matrix(df, cols)
    assert X.dtype == np.float64 and np.isfinite(X).all()
    assert set(np.unique(X[:, cols.index("enter_noflyzone")])) == {0.0, 1.0}


def test_table_validation(tmp_path):
    with pytest.raises(DewsDataError, match="does not exist"):
        load_table(tmp_path / "x.csv")
    (tmp_path / "empty.csv").write_text("a,b\n")
    with pytest.raises(DewsDataError, match="no rows"):
        load_table(tmp_path / "empty.csv")
    (tmp_path / "blank.csv").write_text("")
    with pytest.raises(DewsDataError, match="cannot read"):
        load_table(tmp_path / "blank.csv")
    pd.DataFrame({"s": ["a", "b"], "t": ["2024-01-01", "bad"]}).to_csv(tmp_path / "t.csv", index=False)
    with pytest.raises(DewsDataError, match="numeric"):
        load_table(tmp_path / "t.csv", label="s")
    with pytest.raises(DewsDataError, match="unparsable"):
        load_table(tmp_path / "t.csv", time_column="t")
    with pytest.raises(DewsDataError, match="not numeric"):
        as_feature_matrix(pd.DataFrame({"s": ["a"]}), ["s"])
    with pytest.raises(DewsDataError, match="lacks 1"):
        as_feature_matrix(pd.DataFrame({"s": [1]}), ["s", "q"])


def test_every_module_imports():
    import importlib
    import pkgutil

    for info in pkgutil.walk_packages(dews.__path__, "dews."):
        if info.name != "dews.__main__":
            importlib.import_module(info.name)
