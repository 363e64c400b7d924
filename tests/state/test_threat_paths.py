"""``ThreatOverMap`` (M^T's sparse pass over one map) against M^T's dense forward."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from state.model import ThreatAlignment, preset
from state.reconstruct import path_image
from state.threat_paths import ThreatOverMap


@pytest.fixture(scope="module")
def net_and_map():
    torch.manual_seed(1)
    net = ThreatAlignment(preset("test", width=4)).eval()
    for p in net.parameters():   # trained-like weights: nothing sits near 0 by luck
        p.data.normal_(0, 0.3)
    f1 = torch.rand(1, 5, 128, 128)
    return net, f1, ThreatOverMap(net, f1)


def _dense(net, f1, paths):
    tau = torch.as_tensor(np.stack([path_image(p) for p in paths]), dtype=torch.float32)[:, None]
    with torch.no_grad():
        return torch.sigmoid(net(tau, f1.expand(len(paths), -1, -1, -1))).numpy()


paths_strategy = st.lists(st.lists(st.tuples(st.integers(0, 127), st.integers(0, 127)), max_size=40), min_size=1,
                          max_size=6)


@settings(max_examples=30, deadline=None)
@given(paths_strategy)
def test_the_sparse_pass_gives_the_dense_forward_probabilities(net_and_map, raw):
    net, f1, over_map = net_and_map
    paths = [np.asarray(p, int).reshape(-1, 2) for p in raw]
    np.testing.assert_allclose(over_map.probability(paths), _dense(net, f1, paths), atol=2e-6)


def test_corners_repeats_walks_and_a_full_image_match_the_dense_forward(net_and_map):
    net, f1, over_map = net_and_map
    rng = np.random.default_rng(0)
    walk = np.cumsum(rng.integers(-1, 2, (300, 2)), axis=0) % 128
    corners = np.array([[0, 0], [0, 127], [127, 0], [127, 127], [0, 0]])   # (0, 0) twice: on once
    full = np.argwhere(np.ones((128, 128), bool))
    paths = [walk, corners, full, np.zeros((0, 2), int)]
    np.testing.assert_allclose(over_map.probability(paths), _dense(net, f1, paths), atol=2e-6)
    assert over_map.probability([]).shape == (0,)


def test_empty_images_alone_and_pixels_off_the_grid(net_and_map):
    net, f1, over_map = net_and_map
    empty = [np.zeros((0, 2), int)] * 2
    np.testing.assert_allclose(over_map.probability(empty), _dense(net, f1, empty), atol=2e-6)
    with pytest.raises(ValueError, match="grid"):
        over_map.probability([np.array([[0, 128]])])


def test_a_network_of_another_shape_is_refused():
    net = ThreatAlignment(preset("test"))
    net.body[0] = torch.nn.Conv2d(6, 4, 3, 1, 1)
    with pytest.raises(ValueError, match="Conv2d"):
        ThreatOverMap(net, torch.zeros(1, 5, 128, 128))
