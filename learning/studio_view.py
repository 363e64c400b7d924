"""GUARDIAN's map in ``guardian studio``: the grid of a state (cell values as a heat map,
civilian areas, BLUE and RED drones, CCTVs) and, for a clicked BLUE drone, its action mask with
the engine's reason for every entry it leaves out.

Registered as the studio view ``guardian_map``: this module is the handler that the entry point
``guardian.studio_views`` in pyproject.toml names (engine/plugins.py). Only the studio loads it,
and it is light: the standard library at import, learning.masks (numpy) when a mask is asked
for, never torch or PettingZoo. engine/studio/views.py says what ``applies``/``scene``/``detail``
return.

**The state.** Any GUARDIAN state the engine solves: Figure 5.1's ``.lp``, or one written by
``guardian env run --save-state FILE`` (:func:`map_state_text`). The engine's facts give the
drones (``position``, ``blue``, ``red``) and the cells norms look at (``utility`` x 100,
``civilian_area``); a saved state adds the whole map under predicates no norm reads:
``grid_size(M, N)``, ``cell_value(I, J, V)`` (value x 100), ``civilian_cell(I, J)`` and
``cctv_position(C, I, J)``. Rows and columns count from 1, as in the engine's facts.

**The mask** is the catalogue's (learning/masks.py): no-op, the four moves, a shot at each
drone and CCTV in fire range, a shot at the drone's own cell; an entry is allowed iff its CAS
is a CAS of the drone under the rule set in the editor (``masks.cas_mask``), so an edit of the
rules changes it. A left-out entry's reason is ``engine.explain.why_not``'s.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Iterable

title = "GUARDIAN map"  # what the studio's view list shows
VALUE_SCALE = 100  # the engine's facts hold cell values x 100 (learning/facts.py)
KINDS = {"blue": {"color": "#1f5fbf", "shape": "circle", "label": "BLUE drone"},
         "red": {"color": "#c62828", "shape": "triangle", "label": "RED drone"},
         "cctv": {"color": "#333333", "shape": "square", "label": "CCTV"}}
MARKS = {"civilian": {"color": "#2e7d32", "label": "civilian area"}}
MOVES = ("up", "down", "left", "right")  # catalogue entries 1..4 (learning/masks.py)


def applies(facts: Iterable[Any]) -> bool:
    """A GUARDIAN state: drones with positions on a grid of cell values."""
    names = {symbol.name for symbol in facts}
    return "position" in names and bool(names & {"utility", "cell_value"})


def scene(program, state, facts: list[Any]) -> dict[str, Any]:
    by = _by_predicate(facts)
    values = {(i, j): v / VALUE_SCALE for i, j, v in by.get("cell_value") or by.get("utility", [])}
    civilian = {(i, j) for i, j in by.get("civilian_cell") or by.get("civilian_area", [])}
    markers = [_drone_marker(d, i, j, by) for d, i, j in by.get("position", [])]
    markers += [{"id": c, "row": i, "col": j, "kind": "cctv", "label": c, "clickable": False}
                for c, i, j in by.get("cctv_position", [])]
    rows, cols = _grid_size(by, values, civilian, markers)
    cells = [{"row": i, "col": j, "value": values.get((i, j)), "marks": ["civilian"] if (i, j) in civilian else []}
             for i in range(1, rows + 1) for j in range(1, cols + 1)]
    unplaced = sorted({c for (c,) in by.get("cctv", [])} - {m["id"] for m in markers})
    caption = f"{rows}x{cols} grid; cell values as a heat map" + (
        f"; CCTVs without a position in the state: {', '.join(unplaced)}" if unplaced else "")
    return {"rows": rows, "cols": cols, "cells": cells, "markers": markers, "kinds": KINDS, "marks": MARKS,
            "caption": caption}


def detail(program, state, facts: list[Any], item: str, why_not) -> dict[str, Any]:
    """The mask of BLUE drone ``item`` under ``program``: each catalogue entry, allowed or not,
    and for each left out the engine's reasons (``why_not``)."""
    from engine import RequestError
    from learning.masks import cas_mask

    by = _by_predicate(facts)
    if (item,) not in set(map(tuple, by.get("blue", []))):
        raise RequestError(f"{item} is not a BLUE drone of this state")
    entries = _catalogue(item, by)
    terms = {action: index for index, (_, action) in enumerate(entries) if action is not None}
    answer = program.solve(state, mode="cas", agents=[item])[item]
    mask = cas_mask(answer.cas, terms, len(entries)) if answer.feasible else [i == 0 for i in range(len(entries))]
    rows = []
    for (label, action), allowed in zip(entries, mask):
        why = "in a CAS of the drone" if allowed else (
            "; ".join(why_not(action or f"noop({item})")) or "in no CAS of the drone")
        rows.append({"label": label, "action": action or "", "allowed": bool(allowed), "why": why})
    title = f"{item}'s mask ({sum(r['allowed'] for r in rows)} of {len(rows)} allowed)"
    if not answer.feasible:
        title += f": no feasible status set ({answer.reason}), so the drone does a no-op"
    return {"title": title, "rows": rows}


def _catalogue(drone: str, by: dict[str, list[tuple]]) -> list[tuple[str, str | None]]:
    """(label, action term) of the drone's catalogue entries, in learning/masks.py's order
    (entry 0, the no-op, is the empty CAS: its term is None)."""
    entries: list[tuple[str, str | None]] = [("no-op", None)]
    entries += [(f"move {m}", f"move_to({drone},{m})") for m in MOVES]
    entries += [(f"fire at drone {e}", f"fire_at_drone({drone},{e})") for d, e in by.get("in_fire_range", [])
                if d == drone]
    entries += [(f"fire at CCTV {c}", f"fire_at_cctv({drone},{c})") for d, c in by.get("cctv_in_fire_range", [])
                if d == drone]
    entries += [(f"fire at own cell ({i},{j})", f"fire_at_cell({drone},{i},{j})") for d, i, j in by.get("position", [])
                if d == drone]
    return entries


def _drone_marker(drone: str, row: int, col: int, by: dict[str, list[tuple]]) -> dict[str, Any]:
    kind = "blue" if (drone,) in set(map(tuple, by.get("blue", []))) else "red"
    return {"id": drone, "row": row, "col": col, "kind": kind, "label": drone, "clickable": kind == "blue"}


def _grid_size(by, values, civilian, markers) -> tuple[int, int]:
    if by.get("grid_size"):
        rows, cols = by["grid_size"][0]
        return int(rows), int(cols)
    cells = list(values) + list(civilian) + [(m["row"], m["col"]) for m in markers]
    return max(i for i, _ in cells), max(j for _, j in cells)


def _by_predicate(facts: Iterable[Any]) -> dict[str, list[tuple]]:
    """Facts as plain tuples by predicate (numbers as int, constants as their text)."""
    by: dict[str, list[tuple]] = defaultdict(list)
    for symbol in facts:
        by[symbol.name].append(tuple(a.number if a.type.name == "Number" else str(a) for a in symbol.arguments))
    return by


# ---------------------------------------------------------------- saving an environment state


def map_state_text(world, suggestions=None) -> str:
    """The engine's state of ``world`` (what BLUE's masks are computed from) plus the whole
    map, for the studio (``guardian env run --save-state``)."""
    from learning.facts import facts_to_text, state_facts

    m, n = world.config.grid
    lines = [f"grid_size({m},{n})."]
    lines += [f"cell_value({i + 1},{j + 1},{round(float(world.values[i, j]) * VALUE_SCALE)})."
              for i in range(m) for j in range(n)]
    lines += [f"civilian_cell({i + 1},{j + 1})." for i in range(m) for j in range(n) if world.civilian[i, j]]
    lines += [f"cctv_position({c.id},{c.pos[0] + 1},{c.pos[1] + 1})." for c in world.cctvs if c.alive]
    header = ("% A GUARDIAN state saved by `guardian env run --save-state`: the engine's facts, then the\n"
              "% whole map for `guardian studio` (grid_size, cell_value x 100, civilian_cell, cctv_position).\n")
    return header + facts_to_text(state_facts(world, suggestions)) + "\n".join(lines) + "\n"
