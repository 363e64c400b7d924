"""The folder a studio serves: every path a request names stays inside it, and what the page
asks of the engine (diagnostics, a solve) comes back as plain data.

A request path is relative to the folder, ``/``-separated, with no ``..`` part; after the
symlinks are resolved it must still lie inside the (resolved) folder, so a link that points out
is refused like ``../``. :class:`Refused` (HTTP 403) and :class:`Missing` (404) say which.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from engine.atomic import write_atomically
from engine.diagnostics import GuardianError, NormError, NormSyntaxError, RequestError
from engine.limits import DEFAULT_MAX_FILE_BYTES, Limits, check_rule_text_size

NORMS_SUFFIX = ".norms"
STATE_SUFFIXES = (".lp", ".json")
LISTED_SUFFIXES = (NORMS_SUFFIX, ".test", *STATE_SUFFIXES)
MAX_LISTED_FILES = 2000  # a folder with more is not a rule-set folder; the list says it is cut
BACKUP_SUFFIX = ".bak"
WRITTEN_STATE = "written state"  # where errors of a state typed in the page point
MAX_READ_BYTES = DEFAULT_MAX_FILE_BYTES  # a larger file would not load as a rule set anyway


class Refused(GuardianError):
    """A path outside the served folder, or a file the studio does not write."""


class TooLarge(GuardianError):
    """A file or a request body over the studio's size bound (HTTP 413)."""


class Missing(GuardianError):
    """A path inside the folder that names no readable file."""


class NotFormatted(GuardianError):
    """A text the formatter refused (HTTP 422): its diagnostics, as /api/diagnostics gives them."""

    def __init__(self, message: str, diagnostics: list[dict[str, Any]]):
        super().__init__(message)
        self.diagnostics = diagnostics


@dataclass(frozen=True)
class Workspace:
    root: Path  # resolved
    start_file: str | None = None  # the file `guardian studio FILE` was started on

    @classmethod
    def open(cls, target: str | Path) -> "Workspace":
        """The workspace of a folder, or of a file's folder with that file selected."""
        path = Path(target).resolve()
        if path.is_dir():
            return cls(path)
        if path.is_file():
            return cls(path.parent, path.name)
        raise Missing(f"{target}: no such folder or file")

    # ------------------------------------------------------------ paths
    def resolve(self, relative: Any, must_exist: bool = True) -> Path:
        """The file a request names, or Refused/Missing."""
        if not isinstance(relative, str) or not relative or "\x00" in relative or "\\" in relative:
            raise Refused(f"not a path inside the studio's folder: {relative!r}")
        parts = PurePosixPath(relative)
        if parts.is_absolute() or ".." in parts.parts:
            raise Refused(f"{relative}: outside the studio's folder")
        path = (self.root / parts).resolve()
        if path != self.root and self.root not in path.parents:
            raise Refused(f"{relative}: outside the studio's folder (a link that points out)")
        if must_exist and not path.is_file():
            raise Missing(f"{relative}: no such file in the studio's folder")
        return path

    def shown(self, path: Path) -> str:
        return path.relative_to(self.root).as_posix()

    def files(self) -> dict[str, Any]:
        """The rule sets, tests and states under the folder (links out of it left out)."""
        found: list[str] = []
        for folder, subfolders, names in os.walk(self.root):
            subfolders[:] = sorted(d for d in subfolders if not d.startswith("."))
            for name in sorted(names):
                if name.endswith(LISTED_SUFFIXES) and self._inside(Path(folder) / name):
                    found.append(self.shown(Path(folder) / name))
                    if len(found) >= MAX_LISTED_FILES:
                        return {"files": found, "complete": False, "start": self.start_file}
        return {"files": found, "complete": True, "start": self.start_file}

    def _inside(self, path: Path) -> bool:
        try:
            self.resolve(self.shown(path))
            return True
        except GuardianError:
            return False

    # ------------------------------------------------------------ reading and saving
    def read(self, relative: Any) -> str:
        path = self.resolve(relative)
        try:
            if path.stat().st_size > MAX_READ_BYTES:
                raise TooLarge(f"{relative}: more than {MAX_READ_BYTES:,} bytes, the engine's rule-file bound")
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise Missing(f"{relative}: cannot be read ({err.__class__.__name__})") from None

    def save(self, relative: Any, text: str) -> dict[str, Any]:
        """Write a rule set atomically, the previous version kept as ``NAME.norms.bak``."""
        path = self.resolve(relative, must_exist=False)
        if path.suffix != NORMS_SUFFIX:
            raise Refused(f"{relative}: the studio saves only {NORMS_SUFFIX} files")
        if not path.parent.is_dir():
            raise Missing(f"{relative}: no such folder in the studio's folder")
        backup = None
        if path.is_file():
            backup = path.with_name(path.name + BACKUP_SUFFIX)
            write_atomically(backup, path.read_text(encoding="utf-8"))
        write_atomically(path, text)
        return {"saved": self.shown(path), "backup": self.shown(backup) if backup else None}

    # ------------------------------------------------------------ the engine
    def diagnostics(self, relative: Any, text: str, quick: bool = False) -> dict[str, Any]:
        """The engine's errors and lint findings for the editor's text of ``relative``:
        ``{"diagnostics": [...], "complete": bool}``. With ``quick``, a text that does not parse
        gets only the parser's first error (one parse; finding every broken item parses each
        again, several times longer), and ``complete`` False says the page should ask again."""
        from engine import lint

        path = self.resolve(relative, must_exist=False)
        name = self.shown(path)
        try:
            normfile = _parse(text, name, path.parent)
        except NormSyntaxError as err:
            if quick:
                return {"diagnostics": [_error_dict(err, name)], "complete": False}
            findings = lint.syntax_findings(text, name) if err.span else []
            return {"diagnostics": [f.to_dict() for f in findings] or [_error_dict(err, name)], "complete": True}
        except NormError as err:
            return {"diagnostics": [_error_dict(err, name)], "complete": True}
        return {"diagnostics": [f.to_dict() for f in lint.lint_normfile(normfile).findings], "complete": True}

    def format(self, relative: Any, text: str) -> dict[str, Any]:
        """``guardian norms fmt``'s layout of the editor's text: ``{"text", "changed"}``. A text
        that does not parse raises :class:`NotFormatted` with the engine's diagnostic. No time
        limit of its own: fmt is a parse and a print, linear in the text, which is size-bounded."""
        from engine.fmt import format_text

        name = self.shown(self.resolve(relative, must_exist=False))
        check_rule_text_size(text)
        try:
            formatted = format_text(text, name)
        except NormError as err:
            raise NotFormatted(err.message, [_error_dict(err, name)]) from None
        return {"text": formatted, "changed": formatted != text}

    def program(self, relative: Any, text: str, time_limit: float, overrides=None):
        """The checked program of the editor's text of ``relative``; each of its engine calls
        (a solve, an explanation's solves) stops past ``time_limit`` seconds."""
        from engine.program import program_of

        path = self.resolve(relative, must_exist=False)
        name = self.shown(path)
        return program_of(_parse(text, name, path.parent), name, overrides, limits=Limits(time_limit=time_limit))

    def state(self, state: Any, program) -> tuple[dict[str, list[tuple]], list]:
        """The state file a request names, checked against the program's declared vocabulary
        and read once: (the mapping the engine's calls of the request take, which they read
        fast, where a path would be parsed again by each; the facts as clingo symbols)."""
        from engine.state_vocabulary import check_state

        if isinstance(state, dict):  # a state written in the page: {"text": facts of an .lp file}
            text = state.get("text")
            if not isinstance(text, str) or set(state) != {"text"}:
                raise RequestError('a written state is {"text": "p(1). q(a)."} (the facts of an .lp file)')
            check_state(program.table.facts, text, WRITTEN_STATE)
            return _read_written_state(text)
        state_path = self.resolve(state)
        if state_path.suffix not in STATE_SUFFIXES:
            raise Refused(f"{state}: a state is a {' or '.join(STATE_SUFFIXES)} file")
        check_state(program.table.facts, state_path)
        try:
            stat = state_path.stat()
        except OSError as err:
            raise Missing(f"{state}: cannot be read ({err.__class__.__name__})") from None
        return _read_state(str(state_path), self.shown(state_path), stat.st_mtime_ns, stat.st_size)

    def solve(self, relative: Any, text: str, state: Any, time_limit: float, choose: Any = None) -> dict[str, Any]:
        """Per agent: feasible or not (why), the least status set with provenance, the CASs,
        each action's verdict; with objectives, the Pareto front and the chosen POSS."""
        from engine.studio.verdicts import verdicts

        program = self.program(relative, text, time_limit)
        read, _ = self.state(state, program)
        answer = program.solve(read, mode="cas", explain=True)
        result = answer.to_dict()
        result["verdicts"] = verdicts(program, read, answer)
        if program.objective_kinds():
            result["pareto"] = _pareto(program, read, choose)
        return result

    def explain(self, relative: Any, text: str, state: Any, action: Any, time_limit: float) -> dict[str, Any]:
        """An action's verdict and the engine's explanation of it (engine.explain)."""
        from engine.studio.verdicts import explain_action

        program = self.program(relative, text, time_limit)
        return explain_action(program, self.state(state, program)[0], action)

    def view(self, relative: Any, text: str, state: Any, view: Any, item: Any, time_limit: float) -> dict[str, Any]:
        """A registered view's picture of the state (``item`` None) or what it shows for one
        clicked ``item``, under the rule set in the editor."""
        from engine.studio import views

        program = self.program(relative, text, time_limit)
        read, facts = self.state(state, program)
        if item is None:
            return views.scene(view, program, read, facts)
        return views.detail(view, program, read, facts, item)

@functools.lru_cache(maxsize=8)
def _read_state(path: str, shown: str, mtime_ns: int, size: int) -> tuple[dict[str, list[tuple]], list]:
    """(mapping, symbols) of a state file, parsed once per version of the file (its modification
    time and size are part of the key): the page asks for a solve, a view and each of its details
    of one state, and the engine's safe reader takes seconds on thousands of facts. Callers must not
    change what it returns."""
    from engine.facts import read_facts, read_text_file, state_to_text

    state_path = Path(path)
    text = read_text_file(state_path, "state file", Missing) if state_path.suffix == ".lp" else state_to_text(state_path)
    return _mapping_of(read_facts(text, shown))


@functools.lru_cache(maxsize=8)
def _read_written_state(text: str) -> tuple[dict[str, list[tuple]], list]:
    """(mapping, symbols) of a state written in the page, read by the engine's safe facts reader
    (facts only: a ``#script`` or any other directive is a syntax error at its line)."""
    from engine.facts import read_facts

    return _mapping_of(read_facts(text, WRITTEN_STATE))


def _mapping_of(symbols: list) -> tuple[dict[str, list[tuple]], list]:
    mapping: dict[str, list[tuple]] = {}
    for symbol in symbols:
        mapping.setdefault(symbol.name, []).append(tuple(map(_argument, symbol.arguments)))
    return mapping, symbols


def _argument(symbol):
    """A fact's argument as the engine's mapping reader takes it fastest: a number as int, a
    constant or function term as its text (the reader caches each text's term), a string as the
    symbol (its text would read as a term)."""
    kind = symbol.type.name
    return symbol.number if kind == "Number" else symbol if kind == "String" else str(symbol)


def _pareto(program, state: dict[str, list[tuple]], choose: Any) -> dict[str, Any]:
    """agent -> the objectives' names, the front's points and the chosen POSS (mode poss, with
    ``choose`` when given: section 4.8's choice among the front)."""
    from engine.pareto import check_choice

    if choose is not None and not isinstance(choose, str):
        raise RequestError('"choose" is a string such as random:1 or weighted:lsp=1')
    if choose:
        check_choice(choose)
    front = program.solve(state, mode="front")
    chosen = program.solve(state, mode="poss", choose=choose or None)
    return {agent: {"objectives": list(program.objective_kinds()), "front": result.front or [],
                    "complete": result.complete, "poss": chosen.agents[agent].poss,
                    "feasible": result.feasible, "reason": result.reason}
            for agent, result in front.agents.items()}


def _parse(text: str, name: str, folder: Path):
    """The rule set of an editor text; its includes resolve inside its own folder's tree."""
    from engine.language.parser import parse_source

    check_rule_text_size(text)
    return parse_source(text, name, base=folder)


def _error_dict(err: NormError, name: str) -> dict[str, Any]:
    span = err.span
    return {"code": "check" if not isinstance(err, NormSyntaxError) else "syntax", "severity": "error",
            "message": err.message, "hint": err.hint, "file": span.filename if span else name,
            "line": span.line if span else None, "column": span.column if span else None}

