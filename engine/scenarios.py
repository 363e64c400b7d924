"""Scenario tests of a rule set: ``*.test`` files run by ``guardian norms test``.

A test file names its rule set and holds scenarios; each scenario is a state and expectations
about the agents' feasible status sets, CASs and POSS (docs/norm-language.md, "Scenario
tests")::

    rules airspace.norms                  # default: the .norms file of the same stem; several
                                          # files: every scenario runs on each

    scenario nofly "A point in a no-fly zone may not fly"
      state point(p1). in_nofly(p1).      # facts; or a .lp / .json path, relative to this file
      drop in_nofly(p1)                   # remove a fact of the states above (variants)
      param max_altitude = 100            # override a param
      joint                               # solve all agents at once (the agent is `joint`)
      expect p1 feasible
      expect p1 unavailable fly(p1)
      expect all cas of p1 exclude fly(p1)
      expect exactly 1 status sets of p1 contain F fly(p1)
      expect p1 lss contains F fly(p1)
      expect p1 poss safety = 3, speed = 2

Every line error is ``file:line:col: message`` (a :class:`ScenarioError`, exit 2).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Callable, Iterable

from engine.diagnostics import GuardianError

TEST_SUFFIX = ".test"
MAX_TEST_FILES = 1_000
MAX_STATUS_SETS = 10_000  # `status sets` expectations enumerate them; past this a scenario errs

QUANTIFIERS = ("all", "some", "none", "exactly")
STATUS_OPS = ("F", "P", "O", "Do")


class ScenarioError(GuardianError):
    """A test file that cannot be read as scenarios (its words carry file:line:col)."""


@dataclass(frozen=True)
class Expectation:
    line: int
    text: str  # as written, for the report
    agent: str
    kind: str  # feasible | infeasible | available | unavailable | quantified | count | poss
    quantifier: str | None = None
    count: int | None = None
    over: str | None = None  # cas | status sets
    contains: bool = True
    atom: str | None = None
    objectives: tuple[tuple[str, Fraction], ...] = ()


@dataclass
class Scenario:
    name: str
    title: str | None
    line: int
    facts: list[str] = field(default_factory=list)
    params: dict[str, str] = field(default_factory=dict)
    joint: bool = False
    expectations: list[Expectation] = field(default_factory=list)


@dataclass
class TestFile:
    path: Path
    rules: list[Path]  # every scenario runs on each of them
    scenarios: list[Scenario]


@dataclass(frozen=True)
class Outcome:
    file: str
    scenario: str
    line: int
    passed: bool
    failures: tuple[str, ...] = ()  # "line N: expect ...: why"
    error: str | None = None  # the scenario could not be run (an unknown agent, a bad state)

    def to_dict(self) -> dict:
        return {"file": self.file, "scenario": self.scenario, "line": self.line, "passed": self.passed,
                "failures": list(self.failures), "error": self.error}


# ---------------------------------------------------------------- reading test files


_SCENARIO = re.compile(r'scenario\s+([a-z][A-Za-z0-9_]*)\s*(?:"([^"\n]*)")?\s*:?\s*$')
_RULES = re.compile(r"rules((?:\s+\S+\.norms)+)\s*$")
_PARAM = re.compile(r"param\s+([a-z][A-Za-z0-9_]*)\s*=\s*(\S+)\s*$")
_AGENT = r"([a-z][A-Za-z0-9_']*|\S+\(.*?\))"
_EXPECT_SIMPLE = re.compile(rf"expect\s+{_AGENT}\s+(feasible|infeasible)\s*$")
_EXPECT_AVAILABLE = re.compile(rf"expect\s+{_AGENT}\s+(available|unavailable)\s+(.+?)\s*$")
_EXPECT_QUANTIFIED = re.compile(
    rf"expect\s+(all|some|none|exactly\s+\d+)\s+(cas|status\s+sets)\s+of\s+{_AGENT}"
    r"(?:\s+(contain|contains|exclude|excludes)\s+(.+?))?\s*$")
_EXPECT_LSS = re.compile(rf"expect\s+{_AGENT}\s+lss\s+(contains|excludes)\s+(.+?)\s*$")
_EXPECT_POSS = re.compile(rf"expect\s+{_AGENT}\s+poss\s+(.+?)\s*$")


def read_test_file(path: Path) -> TestFile:
    from engine.facts import read_text_file
    from engine.limits import check_rule_file_size

    check_rule_file_size(path)  # a test file is bounded like a rule file (--max-file-bytes' default)
    text = read_text_file(path, "test file", ScenarioError)
    rules = [path.with_suffix(".norms")]
    scenarios: list[Scenario] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw)
        if not line.strip():
            continue
        column = len(line) - len(line.lstrip()) + 1
        where = f"{path}:{number}:{column}"
        body = line.strip()
        if match := _RULES.fullmatch(body):
            if scenarios:
                raise ScenarioError(f"{where}: `rules` comes before the first scenario")
            rules = [path.parent / name for name in match.group(1).split()]
            continue
        if body.startswith("rules"):
            raise ScenarioError(f"{where}: expected `rules FILE.norms [FILE.norms ...]`")
        if body.startswith("scenario"):
            match = _SCENARIO.fullmatch(body)
            if match is None:
                raise ScenarioError(f"{where}: expected `scenario NAME [\"title\"]`")
            scenarios.append(Scenario(match.group(1), match.group(2), number))
            continue
        if not scenarios:
            raise ScenarioError(f"{where}: {_first_word(body)!r} outside a scenario: start one with `scenario NAME`")
        _read_line(scenarios[-1], body, path, number, where)
    if not scenarios:
        raise ScenarioError(f"{path}:1:1: no scenario in the file: start one with `scenario NAME`")
    for scenario in scenarios:
        if not scenario.expectations:
            raise ScenarioError(f"{path}:{scenario.line}:1: scenario '{scenario.name}' expects nothing: "
                                "add `expect ...` lines")
    return TestFile(path, rules, scenarios)


def _strip_comment(line: str) -> str:
    """The line without a `#` comment (a `#` inside a quoted string stays)."""
    quoted = False
    for index, char in enumerate(line):
        if char == '"':
            quoted = not quoted
        elif char == "#" and not quoted:
            return line[:index]
    return line


def _first_word(body: str) -> str:
    return body.split()[0] if body.split() else body


def _read_line(scenario: Scenario, body: str, path: Path, number: int, where: str) -> None:
    word = _first_word(body)
    rest = body[len(word):].strip()
    if word == "state":
        scenario.facts.extend(_state_facts(rest, path, where))
    elif word == "drop":
        for fact in _fact_texts(rest, where):
            if fact not in scenario.facts:
                raise ScenarioError(f"{where}: drop {fact[:-1]}: no such fact in the states above")
            scenario.facts.remove(fact)
    elif word == "param":
        match = _PARAM.fullmatch(body)
        if match is None:
            raise ScenarioError(f"{where}: expected `param NAME = VALUE`")
        try:
            Fraction(match.group(2))
        except (ValueError, ZeroDivisionError):
            raise ScenarioError(f"{where}: param '{match.group(1)}' needs a number, got {match.group(2)!r}") from None
        scenario.params[match.group(1)] = match.group(2)
    elif word == "joint" and not rest:
        scenario.joint = True
    elif word == "expect":
        scenario.expectations.append(_expectation(body, number, where))
    else:
        import difflib

        close = difflib.get_close_matches(word, ["state", "drop", "param", "joint", "expect", "scenario"], n=1)
        hint = f": did you mean '{close[0]}'?" if close else \
            ": a scenario line starts with state, drop, param, joint or expect"
        raise ScenarioError(f"{where}: unknown word {word!r}{hint}")


def _state_facts(rest: str, path: Path, where: str) -> list[str]:
    """A path (``.lp``/``.json``, relative to the test file) or facts written inline."""
    from engine.facts import state_to_text

    if re.fullmatch(r"\S+\.(lp|json)", rest):
        target = path.parent / rest
        try:
            return _fact_texts(state_to_text(target), where)
        except GuardianError as err:
            raise ScenarioError(f"{where}: {err}") from None
    return _fact_texts(rest, where)


def _fact_texts(text: str, where: str) -> list[str]:
    from engine.facts import read_facts

    try:
        return [f"{symbol}." for symbol in read_facts(text, where)]
    except GuardianError as err:
        raise ScenarioError(str(err).replace(f"{where}:1:", f"{where}, column ") if where in str(err)
                            else f"{where}: {err}") from None


def _expectation(body: str, number: int, where: str) -> Expectation:
    if match := _EXPECT_SIMPLE.fullmatch(body):
        return Expectation(number, body, _term(match.group(1), where), match.group(2))
    if match := _EXPECT_AVAILABLE.fullmatch(body):
        return Expectation(number, body, _term(match.group(1), where), match.group(2),
                           atom=_term(match.group(3), where))
    if match := _EXPECT_QUANTIFIED.fullmatch(body):
        quantifier, count = match.group(1).split()[0], None
        if quantifier == "exactly":
            count = int(match.group(1).split()[1])
        over = "cas" if match.group(2) == "cas" else "status sets"
        agent = _term(match.group(3), where)
        if match.group(4) is None:
            if quantifier != "exactly":
                raise ScenarioError(f"{where}: `{quantifier} {over} of {agent}` needs `contain ATOM` "
                                    "(only `exactly N` counts them)")
            return Expectation(number, body, agent, "count", "exactly", count, over)
        atom = match.group(5)
        atom = _status_atom(atom, where) if over == "status sets" else _term(atom, where)
        return Expectation(number, body, agent, "quantified", quantifier, count, over,
                           contains=match.group(4).startswith("contain"), atom=atom)
    if match := _EXPECT_LSS.fullmatch(body):
        return Expectation(number, body, _term(match.group(1), where), "lss",
                           contains=match.group(2) == "contains", atom=_status_atom(match.group(3), where))
    if match := _EXPECT_POSS.fullmatch(body):
        return Expectation(number, body, _term(match.group(1), where), "poss",
                           objectives=_objectives(match.group(2), where))
    raise ScenarioError(f"{where}: cannot read this expectation; write one of: `expect AGENT feasible|infeasible`, "
                        "`expect AGENT available|unavailable ACTION`, `expect AGENT lss contains|excludes STATUS_ATOM`, `expect all|some|none|exactly N cas|status "
                        "sets of AGENT contain|exclude ATOM`, `expect exactly N cas of AGENT`, "
                        "`expect AGENT poss NAME = VALUE, ...`")


def _term(text: str, where: str) -> str:
    from engine.facts import read_term

    symbol = read_term(text.strip(), where)
    if symbol is None:
        raise ScenarioError(f"{where}: {text.strip()!r} is not a ground term such as fly(p1)")
    return str(symbol)


def _status_atom(text: str, where: str) -> str:
    op, _, atom = text.strip().partition(" ")
    if op not in STATUS_OPS:
        raise ScenarioError(f"{where}: a status atom starts with {', '.join(STATUS_OPS)}: `F fly(p1)`, not {text!r}")
    return f"{op} {_term(atom, where)}"


def _objectives(text: str, where: str) -> tuple[tuple[str, Fraction], ...]:
    pairs = []
    for part in text.split(","):
        name, sep, value = part.partition("=")
        try:
            pairs.append((name.strip(), Fraction(value.strip())))
        except (ValueError, ZeroDivisionError):
            sep = ""
        if not sep or not name.strip():
            raise ScenarioError(f"{where}: expected `poss NAME = NUMBER, ...`, got {part.strip()!r}")
    return tuple(pairs)


# ---------------------------------------------------------------- running


def test_files(paths: Iterable[str | Path]) -> list[Path]:
    """The ``.test`` files of the paths: files as given, folders searched recursively (sorted)."""
    found: list[Path] = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            found.extend(sorted(path.rglob(f"*{TEST_SUFFIX}")))
        elif path.suffix == TEST_SUFFIX and path.is_file():
            found.append(path)
        else:
            raise ScenarioError(f"{path}: not a folder or a `{TEST_SUFFIX}` file")
        if len(found) > MAX_TEST_FILES:
            raise ScenarioError(f"more than {MAX_TEST_FILES} test files under {path}")
    return found


def run_file(test: TestFile, on_outcome: Callable[[Outcome], None] = lambda outcome: None) -> list[Outcome]:
    """Run every scenario of one file against its rule set (loaded once per param setting)."""
    from engine.program import load

    for rules in test.rules:
        if not rules.is_file():
            raise ScenarioError(f"{test.path}:1:1: its rule set {rules} does not exist "
                                "(name it with `rules FILE.norms`)")
    programs: dict[tuple, object] = {}
    outcomes = []
    for rules in test.rules:
        for scenario in test.scenarios:
            key = (rules, tuple(sorted(scenario.params.items())))
            if key not in programs:
                programs[key] = load(rules, params=scenario.params)
            name = scenario.name if len(test.rules) == 1 else f"{scenario.name}[{rules.name}]"
            outcome = run_scenario(programs[key], scenario, str(test.path), name)
            on_outcome(outcome)
            outcomes.append(outcome)
    return outcomes


def run_scenario(program, scenario: Scenario, filename: str = "<test>", name: str | None = None) -> Outcome:
    from engine.state_vocabulary import check_state

    try:
        state = "\n".join(scenario.facts)
        check_state(program.table.facts, state, f"{filename}:{scenario.line}: the state of '{scenario.name}'")
        answers = _Answers(program, state, scenario.joint)
        failures = tuple(f"line {e.line}: {e.text}: {why}" for e in scenario.expectations
                         if (why := _failure(answers, e)) is not None)
    except GuardianError as err:
        return Outcome(filename, name or scenario.name, scenario.line, False, error=str(err).splitlines()[0])
    return Outcome(filename, name or scenario.name, scenario.line, not failures, failures)


class _Answers:
    """The program's answers for one state, each mode solved once and only when asked for."""

    def __init__(self, program, state: str, joint: bool) -> None:
        self.program, self.state, self.joint = program, state, joint
        self.cache: dict[tuple[str, str], object] = {}

    def get(self, mode: str, agent: str):
        key = (mode, agent)
        if key not in self.cache:
            agents = None if self.joint else [agent]
            answer = self.program.solve(self.state, mode=mode, agents=agents, joint=self.joint,
                                        max_status_sets=MAX_STATUS_SETS)
            self.cache[key] = answer.agents[next(iter(answer.agents))] if self.joint else answer[agent]
        return self.cache[key]


def _failure(answers: _Answers, expectation: Expectation) -> str | None:
    """Why ``expectation`` does not hold, or None when it does."""
    e = expectation
    if e.kind in ("feasible", "infeasible"):
        result = answers.get("lss", e.agent)
        if result.feasible == (e.kind == "feasible"):
            return None
        return f"the agent is {'feasible' if result.feasible else 'infeasible'}" + \
            (f" ({result.reason})" if result.reason else "")
    if e.kind == "lss":
        result = answers.get("lss", e.agent)
        if not result.feasible:
            return "the agent is infeasible: it has no least status set"
        if (e.atom in result.lss) == e.contains:
            return None
        return f"{e.atom} is {'not ' if e.contains else ''}in the least status set {{{', '.join(result.lss)}}}"
    if e.kind == "poss":
        return _poss_failure(answers.get("poss", e.agent), e)
    over_cas = e.over == "cas" or e.kind in ("available", "unavailable")
    result = answers.get("cas" if over_cas else "full", e.agent)
    if not result.feasible:
        return "the agent is infeasible: it has no CAS and no feasible status set"
    sets = [set(s) for s in (result.cas if over_cas else result.status_sets)]
    shown = _sets_text(result.cas if over_cas else result.status_sets)
    if e.kind == "available":
        return None if any(e.atom in s for s in sets) else f"{e.atom} is in no CAS; the CASs are {shown}"
    if e.kind == "unavailable":
        return None if not any(e.atom in s for s in sets) else f"{e.atom} is in a CAS; the CASs are {shown}"
    what = "CASs" if over_cas else "feasible status sets"
    if e.kind == "count":
        return None if len(sets) == e.count else f"there are {len(sets)} {what}: {shown}"
    matching = sum((e.atom in s) == e.contains for s in sets)
    holds = {"all": matching == len(sets), "some": matching > 0, "none": matching == 0,
             "exactly": matching == e.count}[e.quantifier]
    verb = "contain" if e.contains else "exclude"
    return None if holds else f"{matching} of the {len(sets)} {what} {verb} {e.atom}: {shown}"


def _poss_failure(result, expectation: Expectation) -> str | None:
    if not result.feasible or result.poss is None:
        return "the agent has no Pareto-optimal status set (it is infeasible)"
    got = {name: Fraction(str(value)) for name, value in result.poss["objectives"].items()}
    for name, value in expectation.objectives:
        if name not in got:
            return f"no objective named {name!r}; the objectives are {', '.join(got) or '(none)'}"
        if got[name] != value:
            vector = ", ".join(f"{n} = {v}" for n, v in got.items())
            return f"the POSS has {vector}"
    return None


def _sets_text(sets: list[list[str]], most: int = 8) -> str:
    shown = ", ".join("{" + ", ".join(s) + "}" for s in sets[:most])
    return shown + (f", ... ({len(sets)} in all)" if len(sets) > most else "") if sets else "(none)"


# ---------------------------------------------------------------- the report


def run_paths(paths: Iterable[str | Path], report: Callable[[str], None] = print) -> tuple[list[Outcome], float]:
    """Run every test file under ``paths``, reporting as pytest does; (outcomes, seconds)."""
    started = time.perf_counter()
    outcomes: list[Outcome] = []
    for path in test_files(paths):
        test = read_test_file(path)
        outcomes.extend(run_file(test, lambda o: report(f"{o.file}::{o.scenario} "
                                                        f"{'PASSED' if o.passed else 'ERROR' if o.error else 'FAILED'}")))
    return outcomes, time.perf_counter() - started


def summary_lines(outcomes: list[Outcome], seconds: float) -> list[str]:
    lines = []
    for outcome in outcomes:
        if outcome.passed:
            continue
        lines.append(f"{'ERROR' if outcome.error else 'FAILED'} {outcome.file}:{outcome.line}::{outcome.scenario}")
        lines.extend(f"    {text}" for text in ((outcome.error,) if outcome.error else outcome.failures))
    passed = sum(o.passed for o in outcomes)
    errors = sum(bool(o.error) for o in outcomes)
    failed = len(outcomes) - passed - errors
    parts = [f"{passed} passed"] + ([f"{failed} failed"] if failed else []) + ([f"{errors} errors"] if errors else [])
    lines.append(f"==== {', '.join(parts)} in {seconds:.2f}s ====")
    return lines
