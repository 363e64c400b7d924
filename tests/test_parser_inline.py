"""The fast reading (AST built while the LALR tables run, engine/language/parser.py) against the
reference reading (Lark's parse tree with positions, then the builder): the same AST with the
same spans on every text the fast reading accepts, and every error still the reference's.

Texts: every shipped rule file, random programs (tests/strategies.py), the fuzz corpus's
generator (benchmarks/fuzz.py: token soup and mutated shipped rules) and hand-made edge cases.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from engine.diagnostics import NormError
from engine.language import parser
from strategies import cases, render_text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
try:
    import fuzz as harness  # benchmarks/fuzz.py: the fuzz corpus's strategies
    import norms_check_size  # its generated rule files
finally:
    sys.path.remove(str(ROOT / "benchmarks"))

SHIPPED = sorted(path for path in ROOT.glob("**/*.norms") if ".venv" not in path.parts)
QUICK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def with_spans(node):
    """The AST as nested tuples, spans included (the AST's own equality ignores spans)."""
    if isinstance(node, (list, tuple)):
        return type(node).__name__, tuple(with_spans(child) for child in node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return type(node).__name__, tuple((f.name, with_spans(getattr(node, f.name)))
                                          for f in dataclasses.fields(node))
    return node


def reference(text: str, filename: str = "<string>"):
    """The reference reading's items, or its error as (message, span, hint)."""
    try:
        return with_spans(parser._parse_with_tree(text, filename))
    except NormError as err:
        return ("error", err.message, err.span, err.hint)


def read(text: str, filename: str = "<string>"):
    """What ``parse_text`` gives, in the same shape as :func:`reference`."""
    try:
        return with_spans(parser.parse_text(text, filename))
    except NormError as err:
        return ("error", err.message, err.span, err.hint)


def test_the_fast_reading_drops_the_anonymous_tokens_only() -> None:
    _, drop = parser._machine()
    assert {"DOT", "COLON", "LPAR", "RPAR", "COMMA", "NORM", "WHEN"} <= drop
    assert not drop & {"NAME", "VARIABLE", "NUMBER", "STRING", "CMP", "STATUS", "DO", "NOT", "CLOSED", "SENSE"}


def test_the_tight_loop_drives_the_reference_parsers_tables() -> None:
    """engine/language/lalr_driver.py reads this Lark version's tables (else every text is read
    by the reference reading), and a token's position is Lark's own."""
    machine, _ = parser._machine()
    assert machine is not None
    text = "action a(X) for p(X).\r\n\tnorm n: forbid a(X) when p(X), X > 1 + 2 * 3.\n"
    assert with_spans(parser._parse_inline(text, "t")) == reference(text, "t")
    tokens = list(parser._parser().lex(text))
    entries = []
    reductions = [lambda children: entries.extend(e for e in children if len(e) == 5) or (None, 0, 0, 0)
                  for _ in machine.rules]
    parser.lalr_driver.parse(machine, text, reductions)
    line, column = parser.lalr_driver.LINE, parser.lalr_driver.COLUMN
    seen = {(t[0], t[1] >> line, t[1] & column, t[2] >> line, t[2] & column) for t in entries}
    assert seen <= {(str(t), t.line, t.column, t.end_line, t.end_column) for t in tokens}
    assert len(seen) > 10


def test_a_generated_megabyte_scale_file_reads_the_same_both_ways() -> None:
    """benchmarks/norms_check_size.py's generated rule file (shipped rules + numbered items)."""
    text = "".join([(ROOT / "norms" / "guardian.norms").read_text(encoding="utf-8")]
                   + [norms_check_size.generated_item(k) for k in range(1, 120)])
    assert with_spans(parser._parse_inline(text, "big.norms")) == reference(text, "big.norms")


def test_some_rule_files_are_shipped() -> None:
    assert len(SHIPPED) >= 5


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_rule_file_reads_inline_the_same(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    expected = reference(text, path.name)
    if expected[0] == "error":  # a file made to fail (a test fixture): the error is the reference's
        assert read(text, path.name) == expected
    else:
        assert with_spans(parser._parse_inline(text, path.name)) == expected  # inline, no fallback


EDGE_CASES = [
    "",
    "# only a comment\n",
    "param x = -3.\nparam y = 2.5.\n",
    "action a(X) for p(X).\nnorm n: forbid a(X) when p(X), X != ((1 + 2) * (3)), Y = -(X), q(Y).\n",
    "action a(X) for p(X).\nnorm n \"t\" with article \"4(2)\", valid_from \"2027-01-01\": permit a(X).\n",
    "action a(X) for p(X).\nnorm n: oblige a(X) when p(X).\nnorm m overrides n: forbid a(X) when p(X), r(f(X, \"s\\n\")).\n",
    "closed action a(X) for p(X) requires q(X) adds r(X) deletes q(X) when s(X) adds t(X).\n",
    "action a(X) for p(X).\ninvariant i: never p(X), not q(X).\ninvariant j \"t\": X > 0 when p(X).\n"
    "constraint c: never do a(X), p(X).\nconstraint d: do a(X) when p(X).\n",
    "action a(X) for p(X).\nobjective o: maximize sum { 2 * X: do a(X), p(X); permitted a(X) }.\n",
    "fact p(X: int, Y).\nfact q.\ndefine r(X) when p(X, _).\ninclude \"other.norms\".\n",
    "define d(X) when p(X), X = (((((((1))))))).\n",
    "action a(X) for p(X).\r\nnorm n \"é\":\tforbid a(X)\r\n  when p(X). # é, no newline at the end",
    "\n\n   # a comment\n\taction a(X)\n for p(X)\n .",
    # the contextual lexer: keywords where only a name fits are names, a keyword's prefix of a word
    "define when when for.\n",
    "define p whenever.\n",
    "define do'x when p.\n",
    "define p(X) when q(X), X = maximize, count(X).\n",
    "define p#c\n(X)#d\nwhen\fq(X)\t.#e",
    "define norm(action, define) when include(param), fact(objective).\n",
    "action a(X) for p(X) adds q(X) deletes r(X) when s(X).\nnorm n: permit a(X) when not never(X), closed(X).\n",
    "objective o: minimize count { done a(X); permitted a(Y), p(Y) }.\n",
    "define p(X) when q(X), X = 1-2-3*4/5\\6, X != -(-1).\n",
    "define forbidden(X) when permitted(X).\n",
    "action act(A) for agent(A).\nnorm n: forbid act(A) when done act(A), not done(A), do(A).\n",
    # errors, syntactic and semantic, alone and one after the other
    "norm n: forbid a(X) when p(X)",
    "nrom n: forbid a(X).",
    "action a(X) for p(X).\nnorm n with artcle \"x\": forbid a(X).\n",
    "action a(X) for p(X).\nnorm n with artcle \"x\": forbid a(X).\nnorm m forbid a(X).\n",
    "param x = 1.\nnorm n: forbid a(X) when p(\"\\q\").\n",
    "fact p(X: integer).\n",
    "action a(X) for p(X).\nnorm n: forbid a(X) when not forbidden a(X).\n",
    "norm n: forbid a(X when p(X).",
    "define d(X) when p(X), X = " + "(" * 150 + "1" + ")" * 150 + ".\n",
    "define d(X) when p(X), X = " + " + ".join(["1"] * 150) + ".\n",
    "define d(X) when p(X), X = " + "-" * (parser.MAX_NESTING - 10) + "1.\n",
]


@pytest.mark.parametrize("text", EDGE_CASES)
def test_edge_cases_read_as_the_reference_reads_them(text: str) -> None:
    expected = reference(text)
    assert read(text) == expected
    if expected[0] != "error":  # and a text without errors is read inline, not by the fallback
        assert with_spans(parser._parse_inline(text, "<string>")) == expected


@QUICK
@given(case=cases())
def test_random_programs_read_inline_the_same(case) -> None:
    text = render_text(case)
    assert with_spans(parser._parse_inline(text, "<case>")) == reference(text, "<case>")


@QUICK
@given(text=harness.NORM_TEXT)
def test_the_fuzz_corpus_reads_as_the_reference_reads_it(text: str) -> None:
    if "\x00" not in text:
        assert read(text) == reference(text)


def test_the_collector_pause_leaves_the_collector_as_it_found_it() -> None:
    import gc

    from engine.language.gc_pause import no_cyclic_gc

    was = gc.isenabled()
    try:
        gc.enable()
        with no_cyclic_gc():
            assert not gc.isenabled()
            kept = [[n] for n in range(1000)]
        assert gc.isenabled() and gc.get_freeze_count() == 0 and len(kept) == 1000
        gc.disable()
        with no_cyclic_gc():
            pass
        assert not gc.isenabled()
        gc.enable()
        gc.freeze()  # someone else's frozen objects stay frozen
        frozen = gc.get_freeze_count()
        with no_cyclic_gc():
            pass
        # still frozen (a freeze + unfreeze would leave 0); a few may have been freed meanwhile
        assert 0 < gc.get_freeze_count() <= frozen
    finally:
        gc.unfreeze()
        (gc.enable if was else gc.disable)()


@pytest.mark.parametrize("shape", ["negations", "negated parentheses", "sum"])
def test_the_nesting_bound_is_where_the_reference_puts_it(shape: str) -> None:
    def text(n: int) -> str:
        term = {"negations": "-" * n + "1", "negated parentheses": "-(" * n + "1" + ")" * n,
                "sum": " + ".join(["1"] * n)}[shape]
        return f"define d(X) when p(X), X = {term}.\n"

    deepest = max(n for n in range(parser.MAX_NESTING - 20, parser.MAX_NESTING + 20)
                  if reference(text(n))[0] != "error")
    assert reference(text(deepest + 1))[0] == "error"
    parser._parse_inline(text(deepest), "<string>")
    with pytest.raises(parser._TooDeep):
        parser._parse_inline(text(deepest + 1), "<string>")
    assert read(text(deepest + 1)) == reference(text(deepest + 1))


def test_the_fast_constructors_make_what_the_dataclasses_make() -> None:
    """reductions._maker fills __dict__ directly: the same fields, in the same order, as the
    dataclass's own __init__ (equal, same hash, same repr)."""
    from engine.diagnostics import Span
    from engine.language import reductions

    for cls, make in [(Span, reductions._SPAN), *reductions._NODE.items()]:
        assert make is not cls  # each one is made the fast way
        args = [f"{field.name}-value" for field in dataclasses.fields(cls)]
        made, expected = make(*args), cls(*args)
        assert type(made) is cls and list(vars(made).items()) == list(vars(expected).items())
        assert made == expected and hash(made) == hash(expected) and repr(made) == repr(expected)
        with pytest.raises(dataclasses.FrozenInstanceError):
            made.span = None
