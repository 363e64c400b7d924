"""The real shapes and their labels: join by flight id, no guessed labels, chronological hold-out."""

import numpy as np
import pytest

from state import data


@pytest.fixture(scope="module")
def shapes():
    return data.load_shapes()


def test_the_349_real_shapes_match_the_release(shapes):
    assert len(shapes.ids) == 349 and 1340 not in shapes.ids
    on = shapes.images.sum(axis=(1, 2))
    assert (on.min(), int(np.median(on)), on.max()) == (11, 167, 1401)  # the release README's figures


def test_labels_join_the_dews_table_and_unlabelled_stay_unlabelled(shapes):
    from dews.data import load_hague

    df = load_hague()
    score = dict(zip(df["id"], df["threat_score"]))
    for i, lab in zip(shapes.ids, shapes.label):
        assert lab == (data.UNLABELLED if i not in score else int(score[i] >= 7))
    assert len(shapes.labelled) == 241 and shapes.label[shapes.labelled].sum() == 35


def test_hold_out_is_chronological_and_labelled_only(shapes):
    assert set(shapes.train).isdisjoint(shapes.test)
    assert len(shapes.train) + len(shapes.test) == 241
    assert (shapes.label[np.r_[shapes.train, shapes.test]] != data.UNLABELLED).all()
    assert shapes.t_start[shapes.train].max() <= shapes.t_start[shapes.test].min()


def test_pack_round_trips_and_refuses_a_wrong_shape():
    rng = np.random.default_rng(1)
    im = rng.random((3, 128, 128)) < 0.1
    np.testing.assert_array_equal(data.unpack(data.pack(im)), im)
    with pytest.raises(data.StateDataError, match="shape"):
        data.unpack(np.zeros((2, 10), np.uint8))


def test_a_corrupt_planar_file_is_a_worded_error(tmp_path):
    (tmp_path / "planar.npz").write_bytes(b"not a zip")
    with pytest.raises(data.StateDataError, match="cannot read the planar projections"):
        data.load_shapes(tmp_path)


def test_altitude_profiles_are_the_real_per_class_ones():
    prof = data.load_altitude_profiles()
    assert len(prof.x) == 100
    assert prof.mean[1][0] == pytest.approx(107.4407)  # first threat waypoint, as released
    assert prof.mean[1].mean() > prof.mean[0].mean()   # threatening flights fly higher (Table 3.1)
