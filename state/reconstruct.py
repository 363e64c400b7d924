"""Trajectory reconstruction (seed section 3.4.3.1): from a planar projection to an ordered
sequence of waypoints.

The largest 8-connected component of the projection; its contour ``Omega`` (component pixels
with a neighbour outside it); waypoint pairs ``(w_s, w_e)`` of the contour within Manhattan
distance ``xi``; for each pair a stochastic random walk inside the component from ``w_s`` to
``w_e``; the candidate the scorer (``M^T``) rates highest for the target class wins.
``longest_path`` is the STATE authors' released variant: the longest shortest path (two BFS
sweeps) through the component, deterministic.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

__all__ = ["candidates", "contour", "largest_component", "longest_path", "path_image", "random_walk", "reconstruct"]

_EIGHT = np.ones((3, 3), bool)
_STEPS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
#: Probability that a walk step goes nearer its end (otherwise to any neighbour).
GREED = 0.6


def largest_component(tau: np.ndarray) -> np.ndarray:
    """Mask of the largest 8-connected component (ties: the first in row-major order); empty stays empty."""
    labels, n = ndimage.label(np.asarray(tau, bool), structure=_EIGHT)
    if n == 0:
        return np.zeros_like(tau, bool)
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (int(np.argmax(sizes)) + 1)


def _largest_component_box(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``largest_component`` cut to its bounding box, and the box's (row, col) corner: the steps
    after it work on a few hundred pixels instead of 16,384 (nothing outside the box is on, so the
    contour, the walks and the longest path come out the same, shifted)."""
    labels, n = ndimage.label(np.asarray(tau, bool), structure=_EIGHT)
    if n == 0:
        return np.zeros((0, 0), bool), np.zeros(2, int)
    keep = int(np.argmax(np.bincount(labels.ravel())[1:])) + 1
    box = ndimage.find_objects(labels, max_label=keep)[keep - 1]
    return labels[box] == keep, np.array([box[0].start, box[1].start])


def contour(mask: np.ndarray) -> np.ndarray:
    """(l, 2) row/col of the component's boundary pixels, row-major."""
    edge = mask & ~ndimage.binary_erosion(mask, structure=_EIGHT, border_value=0)
    return np.argwhere(edge)


def _neighbours(mask: np.ndarray, r: int, c: int):
    h, w = mask.shape
    for dr, dc in _STEPS:
        rr, cc = r + dr, c + dc
        if 0 <= rr < h and 0 <= cc < w and mask[rr, cc]:
            yield rr, cc


def _bfs(mask: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, dict]:
    """Steps from ``start`` to every component pixel (-1 elsewhere) and the BFS parents."""
    dist = np.full(mask.shape, -1, int)
    dist[start] = 0
    parent = {start: None}
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        for nb in _neighbours(mask, r, c):
            if dist[nb] < 0:
                dist[nb] = dist[r, c] + 1
                parent[nb] = (r, c)
                queue.append(nb)
    return dist, parent


class _Graph:
    """A mask's pixels as an 8-connected graph: ``pixels`` (k, 2) row-major, ``neighbours[i]`` the
    indices of pixel i's neighbours in the mask in ``_STEPS`` order (the order the walk draws from)."""

    def __init__(self, mask: np.ndarray):
        self.pixels = np.argwhere(mask)
        h, w = mask.shape
        index = np.full((h + 2, w + 2), -1)   # padded, so border pixels look up -1 outside
        index[self.pixels[:, 0] + 1, self.pixels[:, 1] + 1] = np.arange(len(self.pixels))
        table = np.stack([index[self.pixels[:, 0] + 1 + dr, self.pixels[:, 1] + 1 + dc] for dr, dc in _STEPS], axis=1)
        self.neighbours = [[n for n in row if n >= 0] for row in table.tolist()]
        on = table >= 0   # row-major, so table[on] lists each pixel's neighbours in turn: CSR as it is
        indptr = np.concatenate([[0], np.cumsum(on.sum(axis=1))])
        self.matrix = csr_matrix((np.ones(int(indptr[-1])), table[on], indptr), shape=(len(self.pixels),) * 2)
        self.index = index[1:-1, 1:-1]

    def steps_to(self, ends: np.ndarray) -> np.ndarray:
        """(len(ends), k) steps from each end pixel (row/col) to every pixel (inf: not connected)."""
        return shortest_path(self.matrix, unweighted=True, directed=True, indices=self.index[ends[:, 0], ends[:, 1]])


def random_walk(mask: np.ndarray, start, end, rng: np.random.Generator, *, greed: float = GREED,
                max_steps: int | None = None) -> np.ndarray:
    """A stochastic walk inside ``mask`` from ``start`` to ``end`` ((m, 2) row/col). Each step goes
    to a random neighbour, or (with probability ``greed``) to one nearer ``end`` along the
    component; past ``max_steps`` it descends straight to ``end``, so it always arrives (both
    ends lie in one component, footnote 5)."""
    graph = _Graph(np.asarray(mask, bool))
    start, end = np.asarray(start, int), np.asarray(end, int)
    if graph.index[tuple(start)] < 0 or graph.index[tuple(end)] < 0:
        raise ValueError("start and end must lie in the mask")
    return _walk(graph, graph.steps_to(end[None])[0], start, end, rng, greed, max_steps)


def _walk(graph: _Graph, to_end: np.ndarray, start, end, rng: np.random.Generator, greed: float,
          max_steps: int | None) -> np.ndarray:
    """``random_walk`` on a built graph with the steps to ``end`` known; Python lists, as a walk
    is a few dozen steps and each draws from ``rng`` in the reference order (random, then integers)."""
    here, goal = int(graph.index[tuple(start)]), int(graph.index[tuple(end)])
    if not np.isfinite(to_end[here]):
        raise ValueError("start and end lie in different components")
    limit = max_steps if max_steps is not None else 4 * len(graph.pixels)
    steps, nbrs, path = to_end.tolist(), graph.neighbours, [here]
    while here != goal:
        nbs = nbrs[here]
        if len(path) > limit or rng.random() < greed:
            nbs = [n for n in nbs if steps[n] < steps[here]]
        # integers(1) draws nothing from numpy's generator: a lone choice skips the call (~3 us)
        here = nbs[int(rng.integers(len(nbs)))] if len(nbs) > 1 else nbs[0]
        path.append(here)
    return graph.pixels[path]


def longest_path(mask: np.ndarray) -> np.ndarray:
    """The authors' variant: BFS from a pixel to the farthest one ``a``, BFS from ``a`` to the
    farthest ``b``, the BFS path ``a -> b``."""
    pixels = np.argwhere(mask)
    if len(pixels) == 0:
        return np.zeros((0, 2), int)
    dist, _ = _bfs(mask, tuple(pixels[0]))
    a = np.unravel_index(int(np.argmax(dist)), mask.shape)
    dist, parent = _bfs(mask, a)
    node = np.unravel_index(int(np.argmax(dist)), mask.shape)
    path = []
    while node is not None:
        path.append(node)
        node = parent[node]
    return np.asarray(path[::-1], int)


def candidates(tau: np.ndarray, rng: np.random.Generator, *, xi: int = 64, max_candidates: int = 4) -> list[np.ndarray]:
    """Random-walk candidates over pairs of contour waypoints within Manhattan distance ``xi``
    (at most ``max_candidates`` pairs, drawn without replacement)."""
    mask, corner = _largest_component_box(tau)
    omega = contour(mask)
    if len(omega) == 0:
        return []
    if len(omega) == 1:
        return [omega + corner]
    i, j = np.triu_indices(len(omega), k=1)
    close = np.abs(omega[i] - omega[j]).sum(axis=1) < xi
    i, j = i[close], j[close]
    if len(i) == 0:
        return [longest_path(mask) + corner]
    pick = rng.choice(len(i), min(max_candidates, len(i)), replace=False)
    graph = _Graph(mask)   # one graph and one BFS call for all the walks of this projection
    to_ends = graph.steps_to(omega[j[pick]])
    return [_walk(graph, to_end, omega[i[p]], omega[j[p]], rng, GREED, None) + corner
            for p, to_end in zip(pick, to_ends)]


def path_image(path: np.ndarray, shape=(128, 128)) -> np.ndarray:
    out = np.zeros(shape, bool)
    if len(path):
        out[path[:, 0], path[:, 1]] = True
    return out


def reconstruct(tau: np.ndarray, rng: np.random.Generator, *, score: Callable[[np.ndarray], np.ndarray] | None = None,
                xi: int = 64, max_candidates: int = 4, longest: bool = False) -> np.ndarray:
    """The ordered waypoints (m, 2) of one projection: the candidate ``score`` (P(target class) of
    candidate images, batched) rates highest, or the longest-BFS path when ``longest``."""
    if longest:
        return longest_path(largest_component(tau))
    cands = candidates(tau, rng, xi=xi, max_candidates=max_candidates)
    if not cands:
        return np.zeros((0, 2), int)
    if score is None or len(cands) == 1:
        return cands[0]
    probs = score(np.stack([path_image(c, tau.shape) for c in cands]))
    return cands[int(np.argmax(probs))]
