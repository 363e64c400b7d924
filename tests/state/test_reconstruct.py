"""Reconstruction (3.4.3.1) and altitude profiling (3.4.3.2)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from state import reconstruct as rc
from state.altitude import sample_altitudes
from state.data import AltitudeProfiles


def test_largest_component_uses_eight_connectivity():
    im = np.zeros((8, 8), bool)
    im[0, 0] = im[1, 1] = im[2, 2] = True  # diagonal: one component of 3
    im[5, 5:7] = True                       # two pixels
    mask = rc.largest_component(im)
    assert mask.sum() == 3 and mask[1, 1]


def test_contour_of_a_filled_square_is_its_border():
    im = np.zeros((10, 10), bool)
    im[2:7, 2:7] = True
    assert len(rc.contour(im)) == 16


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_random_walk_stays_inside_steps_to_neighbours_and_arrives(seed):
    rng = np.random.default_rng(seed)
    im = rng.random((20, 20)) < 0.55
    mask = rc.largest_component(im)
    pix = np.argwhere(mask)
    start, end = pix[rng.integers(len(pix))], pix[rng.integers(len(pix))]
    path = rc.random_walk(mask, start, end, rng)
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(end)
    assert mask[path[:, 0], path[:, 1]].all()
    assert (np.abs(np.diff(path, axis=0)).max(initial=0)) <= 1


def test_longest_path_walks_an_l_shaped_line_end_to_end():
    im = np.zeros((10, 10), bool)
    im[1, 1:8] = True
    im[1:9, 7] = True
    path = rc.longest_path(im)
    assert len(path) == im.sum() - 1  # 8-connected: the diagonal step cuts the corner (1, 7)
    assert {tuple(path[0]), tuple(path[-1])} == {(1, 1), (8, 7)}


def test_reconstruct_picks_the_candidate_the_scorer_likes_best():
    im = np.zeros((16, 16), bool)
    im[2:14, 2:14] = True
    seen = []

    def score(images):
        seen.append(images)
        return images.sum(axis=(1, 2)).astype(float)  # prefer the longest cover

    path = rc.reconstruct(im, np.random.default_rng(0), score=score, max_candidates=5)
    candidates = seen[0]
    assert len(candidates) == 5
    assert rc.path_image(path, im.shape).sum() == candidates.sum(axis=(1, 2)).max()


def test_reconstruct_of_an_empty_projection_is_empty():
    assert rc.reconstruct(np.zeros((8, 8), bool), np.random.default_rng(0)).shape == (0, 2)


def test_altitudes_follow_the_class_profile():
    x = np.array([0.0, 100.0])
    prof = AltitudeProfiles(x, {0: np.array([10.0, 30.0]), 1: np.array([100.0, 300.0])},
                            {0: np.zeros(2), 1: np.zeros(2)})
    np.testing.assert_allclose(sample_altitudes(prof, 1, 3, np.random.default_rng(0)), [100, 200, 300])
    np.testing.assert_allclose(sample_altitudes(prof, 0, 1, np.random.default_rng(0)), [10])


def test_altitudes_from_the_real_profiles_match_their_spread():
    from state.data import load_altitude_profiles

    prof = load_altitude_profiles()
    draws = np.stack([sample_altitudes(prof, 1, 100, np.random.default_rng(s)) for s in range(400)])
    np.testing.assert_allclose(draws.mean(axis=0)[50], prof.mean[1][50], rtol=0.1)


def _reference_walk(mask, start, end, rng, greed=rc.GREED, max_steps=None):
    """The walk as first written (a BFS per call over ``_neighbours``): the oracle of the graph walk."""
    start, end = tuple(int(v) for v in start), tuple(int(v) for v in end)
    to_end, _ = rc._bfs(mask, end)
    limit = max_steps if max_steps is not None else 4 * int(mask.sum())
    path, here = [start], start
    while here != end:
        nbs = list(rc._neighbours(mask, *here))
        nearer = [n for n in nbs if to_end[n] < to_end[here]]
        if len(path) > limit or rng.random() < greed:
            here = nearer[int(rng.integers(len(nearer)))]
        else:
            here = nbs[int(rng.integers(len(nbs)))]
        path.append(here)
    return np.asarray(path, int)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([None, 0, 3]), st.sampled_from([0.0, 0.6, 1.0]))
def test_the_graph_walk_takes_the_reference_walks_steps_and_draws(seed, max_steps, greed):
    rng = np.random.default_rng(seed)
    mask = rc.largest_component(rng.random((24, 24)) < 0.55)
    pix = np.argwhere(mask)
    start, end = pix[rng.integers(len(pix))], pix[rng.integers(len(pix))]
    ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
    path = rc.random_walk(mask, start, end, ours, greed=greed, max_steps=max_steps)
    np.testing.assert_array_equal(path, _reference_walk(mask, start, end, theirs, greed, max_steps))
    assert ours.random() == theirs.random()  # the same number of draws taken


def test_a_walk_between_components_or_off_the_mask_is_refused():
    import pytest

    im = np.zeros((8, 8), bool)
    im[0, 0:2] = im[5, 5:7] = True
    with pytest.raises(ValueError, match="different components"):
        rc.random_walk(im, (0, 0), (5, 5), np.random.default_rng(0))
    with pytest.raises(ValueError, match="in the mask"):
        rc.random_walk(im, (0, 0), (3, 3), np.random.default_rng(0))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_candidates_stay_in_the_component_step_to_neighbours_and_join_contour_pixels(seed):
    rng = np.random.default_rng(seed)
    tau = rc.largest_component(rng.random((32, 32)) < 0.5)
    mask = rc.largest_component(tau)
    on_contour = {tuple(p) for p in rc.contour(mask)}
    for path in rc.candidates(tau, rng, xi=16):
        assert mask[path[:, 0], path[:, 1]].all()
        assert np.abs(np.diff(path, axis=0)).max(initial=0) <= 1
        assert tuple(path[0]) in on_contour and tuple(path[-1]) in on_contour
