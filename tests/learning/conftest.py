from __future__ import annotations

import numpy as np
import pytest

from learning.world import World, WorldConfig


def make_world(positions: dict[str, tuple[int, int]], grid=(8, 8), n_blue=None, n_red=None,
               cctvs: dict[str, tuple[int, int]] | None = None, **kw) -> World:
    """A world with drones placed by hand (ids b1.., r1..) and uniform cell values 50."""
    nb = n_blue if n_blue is not None else sum(1 for k in positions if k.startswith("b"))
    nr = n_red if n_red is not None else sum(1 for k in positions if k.startswith("r"))
    cfg = WorldConfig(grid=grid, n_blue=nb, n_red=nr, n_cctv=len(cctvs or {}),
                      civilian_fraction=0.0, p_comm_blue=1.0, **kw)
    w = World(cfg, seed=0)
    w.values[:] = 50.0
    w.values0[:] = 50.0
    for did, pos in positions.items():
        w.by_id[did].pos = pos
    for cid, pos in (cctvs or {}).items():
        w.cctv_by_id[cid].pos = pos
        w.cctv_by_id[cid].alive = True
    w.invalidate()
    return w


@pytest.fixture
def world_factory():
    return make_world


@pytest.fixture
def rng():
    return np.random.default_rng(0)
