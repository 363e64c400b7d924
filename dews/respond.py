"""Adapter from DEWS's assessment to the response norms (``norms/response.norms``).

An assessment becomes state facts (``threat_level(Drone, high)``, ``threat_score(Drone, S)``);
the engine then gives each operator its feasible concurrent action sets (alert, track, jam,
intercept) under the rules of who may do what, when.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

__all__ = ["RESPONSE_RULES", "Operator", "threat_level", "assessment_facts", "feasible_responses"]

RESPONSE_RULES = Path(str(resources.files("norms").joinpath("response.norms")))
#: Probability cut-offs of the threat levels reported to the norms.
LEVEL_CUTOFFS = (("high", 0.5), ("medium", 0.25))


@dataclass(frozen=True)
class Operator:
    name: str
    role: str = "police"
    jammer: bool = False
    interceptor: bool = False


def threat_level(probability: float) -> str:
    """``high`` (p >= 0.5), ``medium`` (p >= 0.25) or ``low``."""
    for name, cut in LEVEL_CUTOFFS:
        if probability >= cut:
            return name
    return "low"


def _atom(text: str) -> str:
    safe = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in str(text).lower())
    return safe if safe and safe[0].isalpha() else f"d_{safe}"


def assessment_facts(drone: str, probability: float, operators: list[Operator], *, over_crowd: bool = False) -> dict:
    """State facts (engine JSON shape) of one assessed drone and the responding operators."""
    d = _atom(drone)
    facts: dict[str, list[list]] = {
        "drone": [[d]],
        "threat_level": [[d, threat_level(probability)]],
        "threat_score": [[d, int(round(100 * probability))]],
        "operator": [[_atom(o.name)] for o in operators],
        "role": [[_atom(o.name), _atom(o.role)] for o in operators],
        "jammer": [[_atom(o.name)] for o in operators if o.jammer],
        "interceptor": [[_atom(o.name)] for o in operators if o.interceptor],
        "over_crowd": [[d]] if over_crowd else [],
    }
    return facts


@lru_cache(maxsize=4)
def _program(path: str):
    import engine

    return engine.load(path)


def feasible_responses(drone: str, probability: float, operators: list[Operator], *, over_crowd: bool = False,
                       rules: str | Path = RESPONSE_RULES) -> dict[str, dict]:
    """Per operator: whether a feasible status set exists, its concurrent action sets and why not."""
    prog = _program(str(rules))
    ans = prog.solve(assessment_facts(drone, probability, operators, over_crowd=over_crowd), mode="cas")
    out = {}
    for o in operators:
        a = ans.agents.get(_atom(o.name))
        out[o.name] = {"feasible": bool(a.feasible) if a else True, "cas": a.cas if a else [[]],
                       "reason": a.reason if a else None}
    return out
