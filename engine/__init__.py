"""guardian's norm engine: deontic agent programs compiled to ASP and solved with clingo.

>>> import engine
>>> program = engine.load("norm n: forbid a(x).\\naction a(x).")
>>> program.solve(mode="cas")["x"].cas
[[]]
"""

from engine.diagnostics import (
    GuardianError,
    LimitExceeded,
    NormError,
    NormSemanticError,
    NormSyntaxError,
    RequestError,
    SolveLimitError,
    StateError,
    StatusSetError,
    UnknownAgentError,
)
from engine.limits import Limits
from engine.program import Answer, AgentAnswer, CheckResult, Program, Violation, load

__all__ = [
    "load",
    "Program",
    "Answer",
    "AgentAnswer",
    "CheckResult",
    "Violation",
    "GuardianError",
    "NormError",
    "NormSyntaxError",
    "NormSemanticError",
    "StateError",
    "StatusSetError",
    "SolveLimitError",
    "LimitExceeded",
    "Limits",
    "RequestError",
    "UnknownAgentError",
]
