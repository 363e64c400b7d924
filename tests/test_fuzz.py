"""Fuzzing the readers (quick profile; ``benchmarks/fuzz.py`` runs the long one).

Property: a reader answers or raises a documented error (the ``engine.GuardianError`` family),
never any other exception. The readers below that never call clingo's parser run here, in
process; everything that reaches clingo runs through ``benchmarks/fuzz.py --quick`` in a
subprocess (tests/test_benchmarks.py), where a clingo abort fails the test instead of killing
the test run, and any failure makes the script exit 1.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine.facts import facts_text, mapping_to_text, read_term
from engine.ground import parse_status
from engine.language.parser import parse_text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
try:
    import fuzz as harness  # benchmarks/fuzz.py: the strategies are shared with the long profile
finally:
    sys.path.remove(str(ROOT / "benchmarks"))

QUICK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TEXTS = st.one_of(st.binary(max_size=120).map(lambda b: b.decode("utf-8", "replace")), st.text(max_size=80))


def _lp_round_trip(text):
    out = facts_text(text)
    assert facts_text(out) == out  # what it hands clingo reads back the same


def _status_atom(text):
    op, action = parse_status(text)
    assert op in ("F", "P", "O", "Do") and read_term(action) is not None


# reader, inputs, the documented errors it may raise
READERS = {
    "rules": (parse_text, st.one_of(harness.NORM_TEXT, TEXTS), engine.NormError),
    "lp": (_lp_round_trip, st.one_of(harness.LP_TEXT, TEXTS), engine.StateError),
    "mapping": (mapping_to_text, st.dictionaries(st.text(max_size=6), harness.JSON_VALUE, max_size=4),
                engine.StateError),
    # parse_status is the ground-program helper: a ValueError there, a StatusSetError in check()
    "status": (_status_atom, st.one_of(harness.STATUS_LINE, TEXTS), (ValueError, engine.GuardianError)),
    "term": (read_term, st.one_of(harness.LP_TEXT, TEXTS), engine.StateError),
}


@pytest.mark.parametrize("name", sorted(READERS))
@QUICK
@given(data=st.data())
def test_readers_raise_only_their_documented_errors(name, data):
    read, inputs, documented = READERS[name]
    try:
        read(data.draw(inputs))
    except documented:
        pass
