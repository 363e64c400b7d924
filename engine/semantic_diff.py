"""``guardian norms diff OLD NEW``: states where two rule sets let the agents do different things.

The states searched are either the files of a folder (``--states DIR``), or every subset of a
bounded domain of candidate facts (``--domain FILE``, an ``.lp`` or ``.json`` state), smallest
first, at most ``max_states`` of them. A difference is an action that is in some CAS of one rule
set and in none of the other's (for its agent, in that state), or an agent feasible under one
and infeasible under the other. Each difference is reported once, with the first, so smallest,
state that shows it and the reasons (norms with bindings, failed preconditions, constraints)
from ``engine.explain.why_not`` in the rule set that refuses the action.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from engine.diagnostics import RequestError

DEFAULT_MAX_STATES = 512
MAX_DOMAIN_FACTS = 24  # 2^24 subsets is far beyond any max_states; the bound keeps the words honest


@dataclass
class Difference:
    kind: str  # only-old | only-new | feasible-old | feasible-new
    agent: str
    action: str | None
    state: list[str]
    reasons: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "agent": self.agent, "action": self.action, "state": self.state,
                "reasons": self.reasons}

    def text(self, old: str, new: str) -> str:
        where = "{" + " ".join(f"{fact}." for fact in self.state) + "}"
        if self.kind.startswith("feasible"):
            which, other = (old, new) if self.kind == "feasible-old" else (new, old)
            head = f"agent {self.agent} is feasible under {which}, infeasible under {other}"
        else:
            which, other = (old, new) if self.kind == "only-old" else (new, old)
            head = f"{self.action} is available under {which}, not under {other}"
        return "\n".join([f"{head}", f"  smallest state: {where}"] + [f"  - {r}" for r in self.reasons])


def domain_states(path: Path, max_states: int) -> Iterator[list[str]]:
    """Subsets of the domain's facts, by size then in file order (the empty state first)."""
    from engine.facts import read_facts, state_to_text

    facts = list(dict.fromkeys(f"{symbol}" for symbol in read_facts(state_to_text(path), str(path))))
    if len(facts) > MAX_DOMAIN_FACTS:
        raise RequestError(f"--domain {path}: {len(facts)} facts; at most {MAX_DOMAIN_FACTS} (its subsets are "
                           "the states searched)")
    produced = 0
    for size in range(len(facts) + 1):
        for subset in itertools.combinations(facts, size):
            if produced >= max_states:
                return
            produced += 1
            yield list(subset)


def folder_states(folder: Path, max_states: int) -> Iterator[list[str]]:
    from engine.facts import read_facts, state_to_text

    files = sorted(p for p in folder.iterdir() if p.suffix in (".lp", ".json"))
    if not files:
        raise RequestError(f"--states {folder}: no .lp or .json state in the folder")
    for path in files[:max_states]:
        yield [f"{symbol}" for symbol in read_facts(state_to_text(path), str(path))]


def compare(old, new, states: Iterator[list[str]], progress: Callable[[int], None] = lambda n: None
            ) -> tuple[list[Difference], int]:
    """(the differences, the number of states searched)."""
    found: dict[tuple, Difference] = {}
    searched = 0
    for state in states:
        searched += 1
        progress(searched)
        text = "\n".join(f"{fact}." for fact in state)
        before, after = _answers(old, text), _answers(new, text)
        for agent in sorted(set(before) | set(after)):
            for key, difference in _differences(agent, before.get(agent), after.get(agent), state):
                if key not in found:
                    difference.reasons = _reasons(old, new, text, difference)
                    found[key] = difference
    return list(found.values()), searched


def _answers(program, text: str) -> dict[str, tuple[bool, set[str]]]:
    """Agent -> (feasible, the actions in some CAS)."""
    answer = program.solve(text, mode="cas")
    return {agent: (result.feasible, {a for cas in result.cas for a in cas}) for agent, result in answer.agents.items()}


def _differences(agent: str, before, after, state: list[str]) -> Iterator[tuple[tuple, Difference]]:
    before = before or (True, set())
    after = after or (True, set())
    if before[0] != after[0]:
        kind = "feasible-old" if before[0] else "feasible-new"
        yield (kind, agent), Difference(kind, agent, None, state)
        return
    for action in sorted(before[1] - after[1]):
        yield ("only-old", action), Difference("only-old", agent, action, state)
    for action in sorted(after[1] - before[1]):
        yield ("only-new", action), Difference("only-new", agent, action, state)


def _reasons(old, new, text: str, difference: Difference) -> list[str]:
    from engine import explain

    if difference.action is None:
        refusing = new if difference.kind == "feasible-old" else old
        result = explain.why_infeasible(refusing, text, difference.agent, repairs=False)  # clashes only
        return [r["text"] for r in result.reasons if r["kind"] == "clash"]
    refusing = new if difference.kind == "only-old" else old
    try:
        return [r["text"] for r in explain.why_not(refusing, text, difference.action).reasons]
    except RequestError as err:  # the other rule set does not declare the action at all
        return [str(err).removeprefix("--why-not: ")]
