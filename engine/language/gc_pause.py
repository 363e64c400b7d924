"""Python's cyclic garbage collector paused while a big syntax tree is built or walked."""

from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def no_cyclic_gc() -> Iterator[None]:
    """The cyclic collector off for the block (reference counting still frees everything),
    and what the block kept handed straight to the collector's oldest generation.

    Reading a norm file allocates a few objects per token and keeps most of them, so the
    collector's full passes over the growing tree made parsing superlinear (a 1 MB file took
    10.4 s with it, 5.7 s without) and doubled the static checks (1.15 s -> 0.55 s at 1 MB);
    the tree holds no cycles to collect. Turned back on, the collector would still walk the new
    objects three times (young, middle, then a full pass) in whatever runs next: 0.6 s of the
    number checks at 1 MB. ``freeze`` then ``unfreeze`` moves every tracked object to the oldest
    generation without walking it; skipped while someone else holds objects frozen."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            if gc.get_freeze_count() == 0:
                gc.freeze()
                gc.unfreeze()
            gc.enable()
