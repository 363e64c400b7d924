"""Errors a user can cause, rendered as ``file:line:col: error: message`` with context.

Every mistake in a norm file, a state file or a command-line argument ends up as one of these
classes: the CLI prints ``str(error)`` and exits 2, never a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Span:
    """Where a construct sits in its source (1-based line and column)."""

    filename: str
    line: int
    column: int
    end_line: int | None = None
    end_column: int | None = None


class GuardianError(Exception):
    """Root of every error the engine reports to users."""


class NormError(GuardianError):
    """A mistake in a norm file, with its position, the source line and a hint."""

    kind = "error"

    def __init__(
        self,
        message: str,
        span: Span | None = None,
        *,
        hint: str | None = None,
        source: str | None = None,
        notes: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.message = message
        self.span = span
        self.hint = hint
        self.source = source
        self.notes = notes

    @property
    def filename(self) -> str | None:
        return self.span.filename if self.span else None

    @property
    def line(self) -> int | None:
        return self.span.line if self.span else None

    @property
    def column(self) -> int | None:
        return self.span.column if self.span else None

    def __str__(self) -> str:
        return render(self.message, self.span, self.source, self.hint, self.notes, self.kind)


class NormSyntaxError(NormError):
    """The text does not follow the grammar."""


class NormSemanticError(NormError):
    """The text parses but breaks a static rule (safety, arity, undeclared names, ...)."""


class StateError(GuardianError):
    """A state (``.lp``, JSON or Python mapping) that cannot be turned into facts."""


class StatusSetError(GuardianError):
    """A status set given for checking that is not well formed."""


class UnknownAgentError(StateError):
    """An agent asked for by name that the state does not know (no action, no fact names it)."""


class OutsideFragment(GuardianError):
    """A program (or a request) outside the fragment a backend compiles, e.g. the vectorised
    backend's (``Program.vectorised``); the clingo backend answers it."""


class RequestError(GuardianError, ValueError):
    """An argument of an API call that cannot be used (a ValueError too, as it always was)."""


class SolveLimitError(GuardianError):
    """A request that would exceed a configured limit (e.g. too many status sets)."""


class LimitExceeded(SolveLimitError):
    """A request stopped at one of its bounds (engine.limits.Limits): time, ground rules,
    rule-file size. The CLI exits 3. ``bound`` names the bound, ``limit`` its value."""

    def __init__(self, message: str, *, bound: str, limit: float | int | None) -> None:
        super().__init__(message)
        self.bound = bound
        self.limit = limit


# Default limits, here rather than in engine.program so that the CLI can show them in --help
# without importing clingo and the parser.
DEFAULT_MAX_FRONT = 1_000
DEFAULT_MAX_STATUS_SETS = 10_000


def render(
    message: str,
    span: Span | None,
    source: str | None,
    hint: str | None = None,
    notes: tuple[str, ...] = (),
    kind: str = "error",
) -> str:
    """Compiler-style diagnostic: location, message, source line with a caret, hint."""
    if span is None:
        lines = [f"{kind}: {message}"]
    else:
        lines = [f"{span.filename}:{span.line}:{span.column}: {kind}: {message}"]
        text = _source_line(source, span.line)
        if text is not None:
            width = 1
            if span.end_line == span.line and span.end_column and span.end_column > span.column:
                width = span.end_column - span.column
            lines.append(f"    {text}")
            lines.append("    " + " " * (span.column - 1) + "^" + "~" * (width - 1))
    lines.extend(f"note: {note}" for note in notes)
    if hint:
        lines.append(f"hint: {hint}")
    return "\n".join(lines)


def _source_line(source: str | None, line: int) -> str | None:
    if source is None:
        return None
    rows = source.splitlines()
    if 1 <= line <= len(rows):
        return rows[line - 1].expandtabs(4)
    return None
