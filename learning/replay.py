"""Episode replay buffer (PyMARL's ``EpisodeBatch`` idea, in numpy).

Whole episodes are stored, because QMIX and TD(lambda) learn from episode slices and PyMARL2
samples 32 episodes per update.  An episode is a dict of arrays with a leading time axis:

=============  ==========================  ================================================
key            shape                       meaning
=============  ==========================  ================================================
``obs``        (T + 1, n, obs_dim) f16     each BLUE drone's observation (zeros once down)
``state``      (T + 1, state_dim) f16      the HQ state ``env.state()`` (pooled, see train)
``avail``      (T + 1, n, A) bool          the drone's own norm mask (the TD target's max)
``acted``      (T, n, A) bool              the mask the action was chosen under (after HQ)
``actions``    (T, n) i64                  executed catalogue index
``reward``     (T, n) f32                  the drone's own reward (5.4.3)
``comply``     (T, n) f32                  the drone's compliance reward (see iql.py)
``alive``      (T, n) bool                 the drone acted at t
``done``       (T, n) bool                 the drone's own termination at t (downed, or end)
``team_comply`` (T,) f32                  the team's compliance reward (adds rejected HQ
                                           suggestions)
``terminated`` (T,) bool                   the episode ended at t by termination
=============  ==========================  ================================================

Observations are kept in float16 (values in [0, 1]; a 16-drone 64x64 episode is about 14 MB).
Memory grows with the episodes actually stored, not with the capacity.
"""

from __future__ import annotations

from typing import Any

import numpy as np

KEYS = ("obs", "state", "avail", "acted", "actions", "reward", "comply", "alive", "done",
        "team_comply", "terminated")


class EpisodeBuffer:
    """A ring of at most ``capacity`` episodes; sampling draws from a seeded generator."""

    def __init__(self, capacity: int = 5000) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be at least 1, got {capacity}")
        self.capacity = int(capacity)
        self.episodes: list[dict[str, np.ndarray]] = []
        self.next_slot = 0  # where the next episode goes once the ring is full

    def __len__(self) -> int:
        return len(self.episodes)

    def add(self, episode: dict[str, np.ndarray]) -> None:
        missing = [k for k in KEYS if k not in episode]
        if missing:
            raise ValueError(f"episode lacks {missing}")
        if len(self.episodes) < self.capacity:
            self.episodes.append(episode)
        else:
            self.episodes[self.next_slot] = episode
        self.next_slot = (self.next_slot + 1) % self.capacity

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch_size`` distinct episodes (all of them when fewer are stored), padded to the
        longest with ``alive = False`` steps, stacked on a new leading batch axis."""
        k = min(batch_size, len(self.episodes))
        picks = np.sort(rng.choice(len(self.episodes), size=k, replace=False))
        return pad_and_stack([self.episodes[i] for i in picks])

    # -------------------------------------------------------- checkpoint form
    def to_arrays(self) -> dict[str, Any]:
        """The buffer as flat arrays (episodes concatenated on the time axis) and lengths: a
        form ``torch.save`` writes and ``torch.load(weights_only=True)`` reads back."""
        lengths = np.array([len(e["actions"]) for e in self.episodes], dtype=np.int64)
        out: dict[str, Any] = {"capacity": self.capacity, "next_slot": self.next_slot,
                               "lengths": lengths}
        for key in KEYS:
            out[key] = (np.concatenate([e[key] for e in self.episodes])
                        if self.episodes else np.zeros(0))
        return out

    @classmethod
    def from_arrays(cls, data: dict[str, Any]) -> EpisodeBuffer:
        buf = cls(int(data["capacity"]))
        buf.next_slot = int(data["next_slot"])
        lengths = np.asarray(data["lengths"], dtype=np.int64)
        t0 = t1 = 0  # offsets in the per-step arrays (T) and per-state arrays (T + 1)
        for length in lengths:
            ep = {}
            for key in KEYS:
                plus_one = key in ("obs", "state", "avail")
                size = length + 1 if plus_one else length
                start = t1 if plus_one else t0
                ep[key] = np.asarray(data[key][start:start + size])
            buf.episodes.append(ep)
            t0 += length
            t1 += length + 1
        if len(buf.episodes) > buf.capacity or not 0 <= buf.next_slot < buf.capacity:
            raise ValueError("buffer arrays do not fit the buffer's capacity")
        return buf


def pad_and_stack(episodes: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack episodes of different lengths; padded steps have ``alive = False``, padded
    masks allow the no-op only (so a masked max over them stays finite)."""
    horizon = max(len(e["actions"]) for e in episodes)
    out: dict[str, np.ndarray] = {}
    for key in KEYS:
        size = horizon + 1 if key in ("obs", "state", "avail") else horizon
        arrays = []
        for e in episodes:
            a = e[key]
            pad = np.zeros((size - len(a),) + a.shape[1:], dtype=a.dtype)
            if key in ("avail", "acted") and len(pad):
                pad[..., 0] = True
            arrays.append(np.concatenate([a, pad]) if len(pad) else a)
        out[key] = np.stack(arrays)
    out["filled"] = np.stack([np.arange(horizon) < len(e["actions"]) for e in episodes])
    return out
