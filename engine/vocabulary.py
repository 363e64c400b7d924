"""The names the engine keeps for itself.

Every predicate the compiler and the meta-encoding (``encodings/fss.lp``) emit for their own
bookkeeping (``_do``, ``_cand``, ``_lss``, ``_act``, ...) starts with ``RESERVED_PREFIX``; the
norm language cannot write such a name (its names start with a lower-case letter), and no
state reader accepts one, so a state can never assert the engine's internal atoms.
``tests/test_hostile.py`` checks the compiler against this rule on every shipped norm file.
"""

from __future__ import annotations

import re

RESERVED_PREFIX = "_"

# A predicate a state may hold: clingo's identifier without the reserved prefix.
USER_PREDICATE = re.compile(r"[a-z][A-Za-z0-9_']*\Z")


def is_reserved(name: str) -> bool:
    """Is ``name`` (a predicate name) one the engine owns?"""
    return name.startswith(RESERVED_PREFIX)


def is_user_predicate(name: object) -> bool:
    return isinstance(name, str) and USER_PREDICATE.match(name) is not None
