"""One word per action of each agent, from one solve, and its explanation from engine.explain.

=================  ===================================================================
``obliged``        ``O a`` is in the agent's least status set
``forbidden``      ``F a`` is in it
``impossible``     ``a`` is an action of this state, but its precondition fails
``permitted``      ``a`` is in some CAS of the agent
``not in any CAS`` none of these: the agent is infeasible, or every CAS with ``a`` breaks
                   an action constraint or an invariant
=================  ===================================================================

The words come first in that order (an obliged action the agent cannot do is still obliged).
The actions are those of the ground program (the declared actions whose ``for`` holds); when
the engine cannot build it for a rule set, those that occur in the answer. Explanations cost a
solve each, so the page asks for one when it is opened (:func:`explain_action`).
"""

from __future__ import annotations

from typing import Any

from engine.diagnostics import GuardianError

OBLIGED, FORBIDDEN, IMPOSSIBLE, PERMITTED, NOT_IN_ANY_CAS = (
    "obliged", "forbidden", "impossible", "permitted", "not in any CAS")


def verdicts(program, state, answer) -> dict[str, list[dict[str, str]]]:
    """agent -> [{"action", "verdict"}] for the agents of ``answer`` (a cas-mode Answer)."""
    from engine.ground import agent_of

    actions, possible = _actions(program, state, answer)
    by_agent: dict[str, list[str]] = {agent: [] for agent in answer.agents}
    for action in sorted(actions):
        agent = agent_of(action)
        if agent in by_agent:
            by_agent[agent].append(action)
    found = {}
    for agent, listed in by_agent.items():
        result = answer.agents[agent]
        lss, in_cas = set(result.lss or []), {a for cas in result.cas for a in cas}
        found[agent] = [{"action": a, "verdict": verdict(a, lss, in_cas, possible)} for a in listed]
    return found


def verdict(action: str, lss: set[str], in_cas: set[str], possible: set[str] | None) -> str:
    """The word for ``action`` given its agent's least status set, the actions of its CASs and
    the actions whose precondition holds (None: not known, never "impossible")."""
    if f"O {action}" in lss:
        return OBLIGED
    if f"F {action}" in lss:
        return FORBIDDEN
    if possible is not None and action not in possible:
        return IMPOSSIBLE
    if action in in_cas:
        return PERMITTED
    return NOT_IN_ANY_CAS


def _actions(program, state, answer) -> tuple[set[str], set[str] | None]:
    """(the action instances, those whose precondition holds; None when unknown)."""
    try:
        ground = program.ground(state)
        return set(ground.actions), set(ground.pre)
    except GuardianError:  # a rule set the reference ground program cannot represent
        found = {a for r in answer.agents.values() for cas in r.cas for a in cas}
        found |= {atom.partition(" ")[2] for r in answer.agents.values() for atom in (r.lss or [])}
        return found, None


def explain_action(program, state, action: Any) -> dict[str, Any]:
    """The action's verdict and the explanation behind it: ``why`` for a status atom of the
    least status set (obliged, forbidden, or permitted with ``P a`` derived), ``why_not`` else
    (which says the CAS it is in, or every reason it is in none)."""
    from engine import explain
    from engine.diagnostics import RequestError
    from engine.facts import read_term

    symbol = read_term(action, "action") if isinstance(action, str) and action.strip() else None
    if symbol is None or symbol.type.name != "Function" or not symbol.arguments:
        raise RequestError(f'"action" must be a ground action such as move_to(b1,up), not {action!r}')
    action, agent = str(symbol), str(symbol.arguments[0])
    answer = program.solve(state, mode="cas", agents=[agent], explain=True)
    _, possible = _actions(program, state, answer)
    lss = set(answer[agent].lss or [])
    word = verdict(action, lss, {a for cas in answer[agent].cas for a in cas}, possible)
    op = {OBLIGED: "O", FORBIDDEN: "F"}.get(word) or ("P" if word == PERMITTED and f"P {action}" in lss else None)
    found = explain.why(program, state, f"{op} {action}") if op else explain.why_not(program, state, action)
    return {"action": action, "verdict": word, "explanation": found.to_dict()}
