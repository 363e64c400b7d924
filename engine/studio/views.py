"""The studio's plugin views: pictures of a state that a consumer registers (``learning``'s
GUARDIAN map), found through the ``guardian.studio_views`` entry points (engine/plugins.py), so
the studio itself knows no drones.

A handler (the module or object an entry point names) has a ``title`` (the name the page shows)
and three functions, each given the rule set in the editor (an :class:`engine.Program`), the state as the engine takes it
(a mapping predicate -> argument tuples, read once per request) and its facts (``clingo.Symbol``
list):

``applies(facts) -> bool``
    whether the view can draw this state (the page offers it only then);
``scene(program, state, facts) -> dict``
    a grid the page draws as SVG: ``{"rows", "cols", "cells": [{"row", "col", "value",
    "marks"}], "markers": [{"id", "row", "col", "kind", "label"}], "kinds": {kind: {"color",
    "shape"}}, "marks": {mark: {"color", "label"}}, "caption"}`` (rows and columns from 1; a
    cell's ``value`` colours it as a heat map; ``shape`` is circle, square or triangle);
``detail(program, state, facts, item, why_not) -> dict``
    what the page lists when marker ``item`` is clicked: ``{"title", "rows": [{"label",
    "action", "allowed", "why"}]}``; ``why_not(action)`` gives the engine's reasons (texts) that
    an action is in no CAS (``engine.explain.why_not``), so a handler needs no engine internals.

A handler refuses a request it cannot answer with ``engine.RequestError`` (HTTP 422). Every
text it returns is put in the page as text, never as HTML.
"""

from __future__ import annotations

import functools
from typing import Any

from engine.diagnostics import GuardianError

MAX_SCENE_CELLS = 250_000  # a 500x500 grid; a larger picture would not be readable in a page anyway


class UnknownView(GuardianError):
    """A view name that no installed package registers (HTTP 404)."""


@functools.lru_cache(maxsize=1)
def installed() -> dict[str, Any]:
    """The registered views, found once per process (each request would scan the entry points)."""
    from engine.plugins import discover_views

    return discover_views()


def available() -> list[dict[str, str]]:
    return [{"name": name, "title": view.title} for name, view in installed().items()]


def handler(name: Any) -> Any:
    views = installed()
    if not isinstance(name, str) or name not in views:
        raise UnknownView(f"no studio view named {name!r}; installed: {', '.join(views) or 'none'}")
    return views[name]


def scene(name: Any, program, state: dict[str, list[tuple]], facts: list) -> dict[str, Any]:
    view = handler(name)
    if not view.applies(facts):
        return {"applies": False}
    drawn = view.scene(program, state, facts)
    if drawn["rows"] * drawn["cols"] > MAX_SCENE_CELLS:
        raise ViewError(f"the view's grid of {drawn['rows']}x{drawn['cols']} cells is over {MAX_SCENE_CELLS:,}")
    return {"applies": True, "scene": drawn}


def detail(name: Any, program, state: dict[str, list[tuple]], facts: list, item: Any) -> dict[str, Any]:
    if not isinstance(item, str) or not item:
        raise ViewError('the request needs "item": the id of the marker clicked')
    view = handler(name)
    if not view.applies(facts):
        raise ViewError(f"the view {name!r} does not apply to this state")
    return view.detail(program, state, facts, item, lambda action: _why_not(program, state, action))


def _why_not(program, state, action: str) -> list[str]:
    from engine import explain

    try:
        return [reason["text"] for reason in explain.why_not(program, state, action).reasons]
    except GuardianError as err:  # e.g. the rule set declares no such action
        return [str(err).removeprefix("--why-not: ")]


class ViewError(GuardianError):
    """A view request the studio cannot pass to the handler (HTTP 422)."""
