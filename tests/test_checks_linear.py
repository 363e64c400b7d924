"""The checks' linear parts against the readings they replaced: the strongly connected
components (networkx), the stratification error (networkx's, word for word) and the predicates
that change with an action (the fixpoint over every definition), on random definition graphs."""

from __future__ import annotations

import networkx as nx
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.diagnostics import NormSemanticError
from engine.language import ast
from engine.language.checks import _components, check
from engine.language.parser import parse_source

QUICK = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
EDGES = st.lists(st.tuples(st.integers(0, 7), st.integers(0, 7)), max_size=25)


@QUICK
@given(edges=EDGES)
def test_the_components_are_networkx_components(edges) -> None:
    graph = nx.DiGraph(edges)
    expected = {frozenset(c) for c in nx.strongly_connected_components(graph)}
    members: dict[int, set] = {}
    for node, number in _components(edges).items():
        members.setdefault(number, set()).add(node)
    assert {frozenset(m) for m in members.values()} == expected


def test_a_long_chain_of_definitions_needs_no_recursion() -> None:
    edges = [(k + 1, k) for k in range(20_000)] + [(0, 20_000)]
    assert len(set(_components(edges).values())) == 1


@st.composite
def programs(draw) -> str:
    """Definitions p0..p5 over each other (one literal in five through `not`) and an action
    changing some of p6..p8."""
    lines = ["action act(A) for agent(A)" + "".join(f" adds p{k}" if i == 0 else f", p{k}"
                                                  for i, k in enumerate(draw(st.sets(st.integers(6, 8))))) + "."]
    for _ in range(draw(st.integers(0, 9))):
        head = draw(st.integers(0, 5))
        body = [("not " if draw(st.integers(0, 4)) == 0 else "") + f"p{draw(st.integers(0, 8))}"
                for _ in range(draw(st.integers(1, 3)))]
        lines.append(f"define p{head} when agent(X), {', '.join(body)}.")
    return "\n".join(lines) + "\n"


def _fixpoint_changed(normfile: ast.NormFile, affected: set) -> set:
    """The former reading: add a definition's head while it reads something changed."""
    changed, grew = set(affected), True
    while grew:
        grew = False
        for define in normfile.of_type(ast.Define):
            reads = {lit.atom.signature for lit in define.body if isinstance(lit, ast.StateLiteral)}
            if define.head.signature not in changed and reads & changed:
                changed.add(define.head.signature)
                grew = True
    return changed


def _networkx_stratification_error(normfile: ast.NormFile) -> str | None:
    """The former check: the first unstratified component networkx lists, in words."""
    graph = nx.DiGraph()
    for define in normfile.of_type(ast.Define):
        for literal in define.body:
            if isinstance(literal, ast.StateLiteral):
                edge = (define.head.signature, literal.atom.signature)
                graph.add_edge(*edge, negative=graph.edges[edge]["negative"] | literal.negated
                               if graph.has_edge(*edge) else literal.negated)
    components = list(nx.strongly_connected_components(graph))
    component_of = {node: k for k, component in enumerate(components) for node in component}
    for k, component in enumerate(components):
        if any(negative and component_of[u] == k == component_of[v]
               for u, v, negative in graph.edges(data="negative")):
            names = ", ".join(f"{n}/{a}" for n, a in sorted(component))
            return f"definitions of {names} depend on each other through `not`"
    return None


@QUICK
@given(text=programs())
def test_stratification_and_change_read_as_before(text: str) -> None:
    normfile = parse_source(text)
    expected_error = _networkx_stratification_error(normfile)
    try:
        table = check(normfile)
    except NormSemanticError as err:
        assert err.message == expected_error
        return
    assert expected_error is None
    assert table.changed == _fixpoint_changed(normfile, table.affected)
