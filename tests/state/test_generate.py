"""``state.generate``: seeded flights whose waypoints are M^T's pick among the random-walk
candidates (against the dense forward), inside the component, 8-adjacent, contour to contour."""

import numpy as np
import pytest
import torch

from state import reconstruct as rc
from state.generate import generate
from state.geo import city_region, region_tensor
from state.model import preset
from state.train import build


@pytest.fixture(scope="module")
def trained():
    # test-size nets with random weights: G's last layer scaled up and unbiased draws components of
    # a few hundred pixels (4 candidates each), and M^T's weights scaled up rank them clearly
    t = build(preset("test", seed=3))
    torch.manual_seed(0)
    for p in t.generator.decode[-1].parameters():
        p.data.normal_(0, 0.5)
    t.generator.decode[-1].bias.data.zero_()
    for p in t.threat.parameters():   # M^T's probabilities spread over (0.4, 0.9), none saturated
        p.data.normal_(0, 0.2)
    return t


@pytest.mark.parametrize("theta", [0, 1])
def test_each_path_is_the_dense_m_t_argmax_of_its_candidates(trained, city, theta):
    region = city_region(city)
    flights = generate(trained, city, region, theta, 12, seed=4)
    rng = np.random.default_rng(4)   # generate's draws: the candidates first, in flight order
    f1 = torch.as_tensor(region_tensor(city, region))[None]
    picked_other_ways = 0
    for g in flights:
        cands = rc.candidates(g.planar, rng)
        images = np.stack([rc.path_image(c) for c in cands])
        p = trained.threat_probability(images, f1.expand(len(cands), -1, -1, -1))
        p = p if theta else 1 - p
        chosen = [k for k, c in enumerate(cands) if np.array_equal(c, g.path)]
        assert len(cands) == 4 and chosen and p[chosen[0]] >= p.max() - 1e-5
        picked_other_ways += p[chosen[0]] > p.min() + 1e-3
    assert picked_other_ways   # the candidates differ, so the check could fail


def test_paths_stay_in_the_component_step_to_neighbours_and_join_contour_pixels(trained, city):
    for g in generate(trained, city, city_region(city), 1, 12, seed=1):
        mask = rc.largest_component(g.planar)
        assert len(g.path) >= 1 and mask[g.path[:, 0], g.path[:, 1]].all()
        assert np.abs(np.diff(g.path, axis=0)).max(initial=0) <= 1
        if len(g.path) > 1:
            on_contour = {tuple(p) for p in rc.contour(mask)}
            assert tuple(g.path[0]) in on_contour and tuple(g.path[-1]) in on_contour
        assert len(g.trajectory.t) == len(g.path)


def test_the_same_seed_gives_the_same_flights(trained, city):
    region = city_region(city)
    a, b = (generate(trained, city, region, 1, 8, seed=7) for _ in range(2))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.planar, y.planar)
        np.testing.assert_array_equal(x.path, y.path)
        np.testing.assert_array_equal(x.trajectory.alt, y.trajectory.alt)
    other = generate(trained, city, region, 1, 8, seed=8)
    assert any(not np.array_equal(x.planar, y.planar) for x, y in zip(a, other))
