"""The unseen-region protocol: flights split by place, the map autoencoder blind to held-out maps."""

import numpy as np
import pytest

from state import model, train
from state.cli import main
from state.data import StateDataError
from state.geo import sub_region_names


@pytest.fixture(scope="module")
def ctx():
    return train.load_context(model.preset("test"))


def test_held_out_regions_test_and_every_other_labelled_flight_trains(ctx):
    held = train.east_column(4)
    assert held == ["r0-3", "r1-3", "r2-3", "r3-3"]
    split = train.unseen_region_context(ctx, held)
    names = np.array([r.name for r in ctx.regions])
    assert set(names[split.flight_region[split.shapes.test]]) == set(held)
    assert not set(names[split.flight_region[split.shapes.train]]) & set(held)
    labelled = np.concatenate([ctx.shapes.train, ctx.shapes.test])
    assert sorted(np.concatenate([split.shapes.train, split.shapes.test])) == sorted(labelled)
    for rows in (split.shapes.train, split.shapes.test):  # both classes on both sides (10 threats held out)
        assert set(split.shapes.label[rows]) == {0, 1}


def test_the_autoencoder_sees_only_the_training_regions_maps(ctx):
    np.testing.assert_array_equal(ctx.training_tensors(), ctx.tensors)  # by time: every region trains
    split = train.unseen_region_context(ctx, ["r1-1", "r2-2"])
    seen = split.training_tensors()
    assert len(seen) == 14
    for k in (sub_region_names(4).index("r1-1"), sub_region_names(4).index("r2-2")):
        assert not any(np.array_equal(ctx.tensors[k], t) for t in seen)


@pytest.mark.parametrize("held", [[], ["r9-9"], sub_region_names(4)])
def test_a_held_out_set_of_none_all_or_unknown_regions_is_refused(ctx, held):
    with pytest.raises(StateDataError, match="bad held-out regions"):
        train.unseen_region_context(ctx, held)


def test_bad_held_out_options_are_worded_errors_that_write_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["evaluate", "--preset", "test", "--protocol", "unseen-region", "--held-out", "r0-0,r7-7",
                 "--out", str(out)]) == 2
    assert "bad held-out regions" in capsys.readouterr().err and not out.exists()
    assert main(["evaluate", "--preset", "test", "--held-out", "r0-0", "--out", str(out)]) == 2
    assert "needs --protocol unseen-region" in capsys.readouterr().err and not out.exists()


@pytest.mark.slow
def test_evaluate_under_the_unseen_region_protocol_writes_its_table(tmp_path, capsys):
    import pandas as pd

    out = tmp_path / "report"
    assert main(["evaluate", "--preset", "test", "--protocol", "unseen-region", "--out", str(out),
                 "--no-progress"]) == 0
    table = pd.read_csv(out / "table.csv")
    assert (table["threatening n"] == 10).all() and (table["safe n"] == 49).all()
    assert (out / "runs-unseen-region" / "state" / "model.pt").is_file()
    assert "protocol unseen-region, held out r0-3, r1-3, r2-3, r3-3" in (out / "table.md").read_text()
