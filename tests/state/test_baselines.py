"""The baselines under one interface: shapes, seeding, and what each must preserve."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from state.baselines import BASELINES, DiffusionBaseline, MonteCarlo, RandomWalk, make_baseline
from state.baselines.diffusion import linear_betas
from state.baselines.trajgan import polyline_image, resample_path
from state.reconstruct import largest_component

QUICK = {"LSTM": {"epochs": 1, "max_len": 60, "hidden": 16}, "VAE": {"epochs": 1, "width": 4},
         "Traj-GAN": {"epochs": 1, "hidden": 8}}


@pytest.fixture(scope="module")
def few(shapes):
    rows = shapes.train[:40]
    return shapes.images[rows], shapes.label[rows]


@pytest.mark.parametrize("name", list(BASELINES))
def test_every_baseline_samples_seeded_projections_per_label(name, few):
    images, labels = few
    model = make_baseline(name, **QUICK.get(name, {})).fit(images, labels, None, seed=0)
    want = np.array([0, 1, 1])
    a, b = model.sample(want, None, seed=3), model.sample(want, None, seed=3)
    assert a.shape == (3, 128, 128) and a.dtype == bool
    np.testing.assert_array_equal(a, b)


def test_random_walk_draws_one_connected_walk(few):
    out = RandomWalk().fit(*few).sample(np.zeros(5, int), seed=1)
    for im in out:
        assert largest_component(im).sum() == im.sum()


def test_monte_carlo_follows_the_class_headings():
    # safe shapes: horizontal lines; threatening ones: vertical lines
    images = np.zeros((4, 128, 128), bool)
    images[0, 10, 5:90] = images[1, 60, 20:120] = True
    images[2, 5:90, 10] = images[3, 20:120, 60] = True
    mc = MonteCarlo().fit(images, np.array([0, 0, 1, 1]))
    out = mc.sample(np.array([0, 1]), seed=0)
    rows0, rows1 = np.argwhere(out[0])[:, 0], np.argwhere(out[1])[:, 0]
    assert np.ptp(rows0) <= 1 and np.ptp(rows1) > 20  # safe stays on one row, threatening moves along rows


def test_unknown_baseline_is_refused_in_words():
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("GPT")


def test_diffusion_uses_the_seeds_schedule_and_samples_conditioned_projections(few):
    betas = linear_betas()
    assert len(betas) == 500 and float(betas[0]) == pytest.approx(1e-4) and float(betas[-1]) == pytest.approx(0.02)
    images, labels = few
    tensors = np.zeros((len(images), 5, 128, 128), np.float32)
    model = DiffusionBaseline(epochs=1, width=4, steps=5).fit(images[:8], labels[:8], tensors[:8], seed=0)
    a = model.sample(np.array([0, 1]), tensors[:2], seed=2)
    assert a.shape == (2, 128, 128) and a.dtype == bool
    np.testing.assert_array_equal(a, model.sample(np.array([0, 1]), tensors[:2], seed=2))


def test_trajgan_resampling_keeps_the_ends_and_redraws_a_straight_path_exactly():
    path = np.stack([np.full(50, 7), np.arange(20, 70)], axis=1)
    seq = resample_path(path, 32)
    assert seq.shape == (32, 2) and seq[0] * 127 == pytest.approx([7, 20]) and seq[-1] * 127 == pytest.approx([7, 69])
    want = np.zeros((128, 128), bool)
    want[7, 20:70] = True
    np.testing.assert_array_equal(polyline_image(seq), want)


@given(arrays(np.float64, st.tuples(st.integers(1, 12), st.just(2)), elements=st.floats(0, 1)))
def test_trajgan_polyline_is_one_connected_stroke_through_every_waypoint(seq):
    im = polyline_image(seq)
    px = np.rint(seq * 127).astype(int)
    assert im[px[:, 0], px[:, 1]].all()
    assert largest_component(im).sum() == im.sum()
