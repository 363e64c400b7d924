"""guardian's norm engine: deontic agent programs compiled to ASP and solved with clingo.

>>> import engine
>>> program = engine.load("norm n: forbid a(x).\\naction a(x).")
>>> program.solve(mode="cas")["x"].cas
[[]]

The public API is ``__all__``: consumers (``learning``, ``dews``, ``state``, ``highway``) use
these names and no other engine module (tests/test_layering.py checks it). The names are
imported on first use, so ``import engine`` (and ``guardian --help``) loads neither clingo nor
the parser until a program is loaded.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from engine.diagnostics import (
    GuardianError,
    LimitExceeded,
    NormError,
    NormSemanticError,
    NormSyntaxError,
    OutsideFragment,
    RequestError,
    SolveLimitError,
    StateError,
    StatusSetError,
    UnknownAgentError,
)
from engine.lazy import lazy_exports

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and IDEs
    from engine.cli import format_answer
    from engine.ground import GroundActionConstraint, GroundInvariant, GroundObjective, GroundProgram, GroundRule
    from engine.plugins import Command
    from engine.limits import Limits
    from engine.atomic import write_atomically
    from engine.output import json_dumps
    from engine.program import AgentAnswer, Answer, CheckResult, NormInfo, Program, Violation, load
    from engine.vectorised import Vectorised

# public name -> the module that defines it, imported on first access (PEP 562)
_LAZY = {
    "load": "engine.program",
    "Program": "engine.program",
    "Answer": "engine.program",
    "AgentAnswer": "engine.program",
    "CheckResult": "engine.program",
    "Violation": "engine.program",
    "NormInfo": "engine.program",
    "Vectorised": "engine.vectorised",
    "format_answer": "engine.cli",
    "Command": "engine.plugins",
    # the plain data of Program.ground (the reference algorithms' input)
    "GroundProgram": "engine.ground",
    "GroundRule": "engine.ground",
    "GroundActionConstraint": "engine.ground",
    "GroundInvariant": "engine.ground",
    "GroundObjective": "engine.ground",
    "Limits": "engine.limits",
    "json_dumps": "engine.output",
    "write_atomically": "engine.atomic",
}

__all__ = [
    "load",
    "Program",
    "Answer",
    "AgentAnswer",
    "CheckResult",
    "Violation",
    "NormInfo",
    "Vectorised",
    "OutsideFragment",
    "format_answer",
    "Command",
    "lazy_exports",
    "GroundProgram",
    "GroundRule",
    "GroundActionConstraint",
    "GroundInvariant",
    "GroundObjective",
    "GuardianError",
    "NormError",
    "NormSyntaxError",
    "NormSemanticError",
    "StateError",
    "StatusSetError",
    "SolveLimitError",
    "__version__",
    "LimitExceeded",
    "Limits",
    "json_dumps",
    "write_atomically",
    "RequestError",
    "UnknownAgentError",
    "syntax",
]


_lazy_getattr, __dir__ = lazy_exports(__name__, _LAZY)


def __getattr__(name: str) -> Any:
    if name == "syntax":  # a module, not a name of one: the public syntax tree (engine/syntax.py)
        import importlib

        return importlib.import_module("engine.syntax")
    if name == "__version__":
        from importlib.metadata import version

        return version("guardian")
    return _lazy_getattr(name)
