"""Episode replay buffer (PyMARL's ``EpisodeBatch`` idea, in numpy), stored compactly.

Whole episodes are stored, because QMIX and TD(lambda) learn from episode slices and PyMARL2
samples 32 episodes per update.  An episode is a dict of arrays with a leading time axis:

=============  ==========================  ================================================
key            shape                       meaning
=============  ==========================  ================================================
``obs``        (T + 1, n, obs_dim) f16     each BLUE drone's observation (zeros once down)
``state``      (T + 1, state_dim) f16      the HQ state ``env.state()`` (pooled, see train)
``avail``      (T + 1, n, A) bool          the drone's own norm mask (the TD target's max)
``acted``      (T, n, A) bool              the mask the action was chosen under (after HQ)
``actions``    (T, n) int                  executed catalogue index
``reward``     (T, n) f32                  the drone's own reward (5.4.3)
``comply``     (T, n) f32                  the drone's compliance reward (see iql.py)
``alive``      (T, n) bool                 the drone acted at t
``done``       (T, n) bool                 the drone's own termination at t (downed, or end)
``team_comply`` (T,) f32                  the team's compliance reward (adds rejected HQ
                                           suggestions)
``terminated`` (T,) bool                   the episode ended at t by termination
=============  ==========================  ================================================

**Compact form** (:func:`compact` / :func:`expand`, exact round trip): the two masks are
bit-packed along the action axis (``np.packbits``: 17 actions in 3 bytes instead of 17),
actions are ``uint8`` (``uint16`` past 255 catalogue entries), observations and states stay
float16 (the recorder's dtype: values in [0, 1]), rewards float32.  The ring holds the compact
form in preallocated arrays of ``capacity`` slots x the longest episode (allocated lazily:
untouched pages of a large ``capacity`` cost no memory), so sampling slices arrays instead of
stacking dicts.  A 16-drone 64 x 64 episode of 200 steps is about 7.6 MB in the ring (7.7 MB
as recorded); on disk (:func:`write_shard`, zlib) about a tenth of that, because
observations are mostly zeros.

**On disk** a training run keeps one shard per episode (``replay/ep0000123.npz``, written once,
atomically) instead of the whole buffer in every checkpoint: the buffer after episode ``E``
is episodes ``E - capacity + 1 .. E`` in slots ``(k - 1) % capacity``, so a checkpoint needs
only ``E`` to rebuild it exactly (:meth:`EpisodeBuffer.put`).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import engine
import numpy as np

KEYS = ("obs", "state", "avail", "acted", "actions", "reward", "comply", "alive", "done",
        "team_comply", "terminated")
PER_STATE = ("obs", "state", "avail")  # T + 1 entries; the rest have T
MASKS = ("avail", "acted")  # bit-packed along the last (action) axis


# ------------------------------------------------------------------ compact form
def compact(episode: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The episode with packed masks and small action integers (see the module docstring);
    ``n_actions`` records the unpacked width."""
    missing = [k for k in KEYS if k not in episode]
    if missing:
        raise ValueError(f"episode lacks {missing}")
    n_actions = episode["avail"].shape[-1]
    out = {k: np.asarray(episode[k]) for k in KEYS}
    for key in MASKS:
        out[key] = np.packbits(out[key].astype(bool), axis=-1)
    out["actions"] = out["actions"].astype(np.uint8 if n_actions <= 256 else np.uint16)
    out["obs"] = out["obs"].astype(np.float16)
    out["state"] = out["state"].astype(np.float16)
    out["n_actions"] = np.array(n_actions, dtype=np.int64)
    return out


def expand(packed: dict[str, np.ndarray], n_actions: int | None = None) -> dict[str, np.ndarray]:
    """The inverse of :func:`compact` (masks bool, actions int64)."""
    width = int(packed["n_actions"]) if n_actions is None else n_actions
    out = {k: packed[k] for k in KEYS}
    for key in MASKS:
        out[key] = np.unpackbits(packed[key], axis=-1, count=width).astype(bool)
    out["actions"] = packed["actions"].astype(np.int64)
    return out


def write_shard(path: Path, episode: dict[str, np.ndarray]) -> int:
    """One episode's compact form as a compressed ``.npz``, written atomically; returns the
    bytes written."""
    data = io.BytesIO()
    np.savez_compressed(data, **compact(episode))
    engine.write_atomically(path, data.getvalue())
    return len(data.getvalue())


def read_shard(path: Path) -> dict[str, np.ndarray]:
    """An episode from :func:`write_shard` (``allow_pickle=False``); ``ValueError`` when the
    file is missing, truncated or not a shard."""
    try:
        with np.load(path, allow_pickle=False) as data:
            packed = {k: data[k] for k in (*KEYS, "n_actions")}
        return expand(packed)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"replay shard {path} is unreadable ({type(exc).__name__})") from None


# ------------------------------------------------------------------------ ring
class EpisodeBuffer:
    """A ring of at most ``capacity`` episodes in compact preallocated arrays; sampling draws
    from a seeded generator. ``added`` counts every episode ever added (slot ``added %
    capacity`` is the next one written)."""

    def __init__(self, capacity: int = 5000, horizon: int = 0) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be at least 1, got {capacity}")
        self.capacity = int(capacity)
        self.horizon = int(horizon)  # longest episode the arrays hold (grows on demand)
        self.arrays: dict[str, np.ndarray] = {}
        self.lengths = np.zeros(self.capacity, dtype=np.int64)
        self.added = 0
        self.n_actions = 0

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    @property
    def next_slot(self) -> int:
        return self.added % self.capacity

    def add(self, episode: dict[str, np.ndarray]) -> None:
        self.put(self.next_slot, episode)
        self.added += 1

    def put(self, slot: int, episode: dict[str, np.ndarray]) -> None:
        """Write ``episode`` into ``slot`` (``add`` without moving the ring; resume uses it
        to rebuild the ring exactly)."""
        packed = compact(episode)
        length = len(packed["actions"])
        self._allocate(packed, length)
        for key in KEYS:
            size = length + 1 if key in PER_STATE else length
            store = self.arrays[key][slot]
            store[:size] = packed[key]
            store[size:] = 0
            if key in MASKS:  # padded steps allow the no-op only (a finite masked max)
                store[size:, ..., 0] = 0x80
        self.lengths[slot] = length

    def _allocate(self, packed: dict[str, np.ndarray], length: int) -> None:
        n_actions = int(packed["n_actions"])
        if self.arrays and n_actions != self.n_actions:
            raise ValueError(f"episode has {n_actions} actions, the buffer {self.n_actions}")
        self.n_actions = n_actions
        if self.arrays and length <= self.horizon:
            return
        old, self.horizon = self.arrays, max(self.horizon, length)
        self.arrays = {}
        for key in KEYS:
            size = self.horizon + 1 if key in PER_STATE else self.horizon
            shape = (self.capacity, size) + packed[key].shape[1:]
            self.arrays[key] = np.zeros(shape, dtype=packed[key].dtype)  # lazily committed
            if key in MASKS:
                self.arrays[key][..., 0] = 0x80
            if key in old:
                self.arrays[key][:, :old[key].shape[1]] = old[key]

    def episode(self, slot: int) -> dict[str, np.ndarray]:
        """The episode in ``slot``, expanded, without padding."""
        length = int(self.lengths[slot])
        packed = {k: self.arrays[k][slot, :length + 1 if k in PER_STATE else length]
                  for k in KEYS}
        packed["n_actions"] = np.array(self.n_actions)
        return expand(packed)

    def sample(self, batch_size: int, rng: np.random.Generator,
               window: int = 0) -> dict[str, np.ndarray]:
        """``batch_size`` distinct episodes (all of them when fewer are stored), padded to the
        longest with ``alive = False`` steps (masks: no-op only), on a leading batch axis,
        plus ``filled`` (a real step); observations and states come as float32. ``window > 0`` cuts each to a random run of at most
        ``window`` consecutive steps (bootstrapping at its end), for cheaper updates."""
        k = min(batch_size, len(self))
        picks = np.sort(rng.choice(len(self), size=k, replace=False))
        lengths = self.lengths[picks]
        if window > 0 and lengths.max() > window:
            starts = rng.integers(0, np.maximum(lengths - window, 0) + 1)
            span = window
        else:
            starts, span = np.zeros(k, dtype=np.int64), int(lengths.max())
        steps = starts[:, None] + np.arange(span + 1)[None, :]  # (k, span + 1)
        rows = picks[:, None]
        out = {}
        for key in KEYS:
            idx = steps if key in PER_STATE else steps[:, :-1]
            if self.arrays[key].dtype == np.float16:  # observations and states: the bulk
                out[key] = self._widened(key, picks, starts, idx.shape[1])
            else:
                out[key] = self.arrays[key][rows, idx]
        for key in MASKS:
            out[key] = np.unpackbits(out[key], axis=-1, count=self.n_actions).astype(bool)
        out["actions"] = out["actions"].astype(np.int64)
        out["filled"] = steps[:, :-1] < lengths[:, None]
        return out

    def _widened(self, key: str, picks: np.ndarray, starts: np.ndarray, span: int
                 ) -> np.ndarray:
        """``arrays[key][pick, start:start + span]`` of every picked episode as float32,
        copied and widened in one pass per episode (float16 to float32 is exact), instead
        of a float16 gather the learner widens afterwards: half the memory traffic of the
        update's biggest input (torch's conversion is about 3x numpy's)."""
        import torch

        ring = torch.from_numpy(self.arrays[key])
        out = torch.empty((len(picks), span) + tuple(ring.shape[2:]), dtype=torch.float32)
        for row, (slot, start) in enumerate(zip(picks.tolist(), starts.tolist())):
            out[row].copy_(ring[slot, start:start + span])
        return out.numpy()

    def nbytes(self) -> int:
        """Bytes the stored episodes occupy in the ring (their slots up to the horizon)."""
        if not self.arrays:
            return 0
        per_slot = sum(a[0].nbytes for a in self.arrays.values())
        return per_slot * len(self)


def pad_and_stack(episodes: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack episodes of different lengths like :meth:`EpisodeBuffer.sample` does (padded
    steps ``alive = False``, masks no-op only, ``filled`` marks real steps)."""
    buf = EpisodeBuffer(len(episodes), max(len(e["actions"]) for e in episodes))
    for e in episodes:
        buf.add(e)
    return buf.sample(len(episodes), np.random.default_rng(0))
