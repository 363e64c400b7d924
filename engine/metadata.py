"""Norm metadata (``with article "...", jurisdiction "...", valid_from "...", valid_to "..."``):
its words in explanations, and the selection of the norms in force on a date (``--valid-on``)."""

from __future__ import annotations

from dataclasses import replace
from datetime import date

from engine.diagnostics import RequestError
from engine.language import ast


def parse_day(text: str, what: str = "--valid-on") -> date:
    try:
        if len(text) != 10:  # fromisoformat takes 20270101 too; the language writes YYYY-MM-DD
            raise ValueError(text)
        return date.fromisoformat(text)
    except ValueError:
        raise RequestError(f"{what}: expected a date YYYY-MM-DD, got {text!r}") from None


def in_force(norm: ast.Norm, day: date) -> bool:
    """valid_from <= day <= valid_to, a missing bound being open."""
    start, end = norm.meta("valid_from"), norm.meta("valid_to")
    return (start is None or date.fromisoformat(start) <= day) and (end is None or day <= date.fromisoformat(end))


def valid_on(normfile: ast.NormFile, day: date | None) -> ast.NormFile:
    """The file with only the norms in force on ``day`` (every norm when None); an exception to a
    norm no longer in force stops naming it."""
    if day is None:
        return normfile
    kept = {n.name for n in normfile.of_type(ast.Norm) if in_force(n, day)}
    items = []
    for item in normfile.items:
        if isinstance(item, ast.Norm):
            if item.name not in kept:
                continue
            item = replace(item, overrides=tuple(name for name in item.overrides if name in kept))
        items.append(item)
    return replace(normfile, items=tuple(items))


def describe(norm: ast.Norm | None) -> str:
    """`` [article 4(2), jurisdiction NL, valid 2027-01-01 to 2030-12-31]`` or ''."""
    if norm is None or not norm.metadata:
        return ""
    parts = [f"{key} {value}" for key, value in norm.metadata if key not in ast.DATE_KEYS]
    start, end = norm.meta("valid_from"), norm.meta("valid_to")
    if start or end:
        parts.append(f"valid {start or '...'} to {end or '...'}")
    return " [" + ", ".join(parts) + "]"
