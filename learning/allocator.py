"""Keep freed memory in the process for the next update (glibc's ``mallopt``).

Every update of the learners allocates the same few large arrays again: the sampled batch
(``EpisodeBuffer.sample``: 450 MB of float32 observations for 32 episodes of 16 drones) and
the networks' activations (tens of MB each).  glibc serves blocks that large with a fresh
``mmap`` and returns them on ``free``, so each update pays a page fault per 4 KiB page
touched (about a third of a second of system time per update at 16 BLUE).  Raising the mmap
and trim thresholds makes those blocks come from the heap and stay there once freed: the
next update reuses the pages.  Numbers are untouched (only where memory lives changes); the
cost is that the process keeps its peak heap.  Elsewhere than glibc this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1  # mallopt parameters of glibc's malloc.h
_M_MMAP_THRESHOLD = -3
_LARGEST = 2**31 - 1  # mallopt takes an int


def keep_freed_memory() -> bool:
    """Ask glibc to keep large freed blocks; whether it agreed (False off glibc)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_MMAP_THRESHOLD, _LARGEST)) and \
        bool(mallopt(_M_TRIM_THRESHOLD, _LARGEST))
