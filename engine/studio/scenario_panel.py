"""The studio's tests and diff panels: the scenario tests (``guardian norms test``, engine/scenarios.py)
of the rule set in the editor, and the scenarios whose answers changed since the saved previous
version (``NAME.norms.bak``), found by the semantic diff (engine/semantic_diff.py) on each
scenario's state.

A rule set's tests are the ``.test`` files of its folder whose rules name it (by default the
``.test`` of the same stem); a ``rules`` line naming a file outside the studio's folder is refused.
Every scenario runs on the editor's text, saved or not, with its own ``param`` lines.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

from engine.diagnostics import GuardianError, RequestError
from engine.studio.workspace import BACKUP_SUFFIX, Missing, Refused, Workspace

MAX_TEST_FILES = 50  # the test files of one folder looked at for a rule set


def run_tests(workspace: Workspace, relative: Any, text: str, time_limit: float) -> dict[str, Any]:
    """{"tests": [test file names], "outcomes": [Outcome dicts], "passed", "failed"}; each
    engine call stops past ``time_limit`` seconds (its scenario then fails with the reason)."""
    from engine.scenarios import run_scenario

    path = workspace.resolve(relative, must_exist=False)
    tests = _test_files(workspace, path)
    outcomes = []
    programs: dict[tuple, Any] = {}  # one program per param setting, as `norms test` loads them
    for test in tests:
        shown = workspace.shown(test.path)
        for scenario in test.scenarios:
            key = tuple(sorted(scenario.params.items()))
            try:
                if key not in programs:
                    programs[key] = workspace.program(relative, text, time_limit, _overrides(scenario.params))
                program = programs[key]
            except GuardianError as err:  # the editor's text does not load: every scenario says so
                outcomes.append({"file": shown, "scenario": scenario.name, "line": scenario.line, "passed": False,
                                 "failures": [], "error": str(err).splitlines()[0]})
                continue
            outcomes.append(run_scenario(program, scenario, shown).to_dict())
    passed = sum(o["passed"] for o in outcomes)
    return {"tests": [workspace.shown(t.path) for t in tests], "outcomes": outcomes, "passed": passed,
            "failed": len(outcomes) - passed}


def diff_against_backup(workspace: Workspace, relative: Any, text: str, time_limit: float) -> dict[str, Any]:
    """The scenarios (of the rule set's tests) on whose states the editor's text and the saved
    previous version let some agent do different things, with each difference's reasons."""
    from engine.semantic_diff import compare

    path = workspace.resolve(relative, must_exist=False)
    backup = path.with_name(path.name + BACKUP_SUFFIX)
    if not backup.is_file():
        raise Missing(f"{workspace.shown(backup)}: no previous version yet (saving the rule set keeps one)")
    shown_backup = workspace.shown(backup)
    old_text = workspace.read(shown_backup)
    programs: dict[tuple, tuple] = {}  # one pair per param setting, as `norms test` loads them
    changed, searched = [], 0
    for test in _test_files(workspace, path):
        for scenario in test.scenarios:
            key = tuple(sorted(scenario.params.items()))
            if key not in programs:
                overrides = _overrides(scenario.params)
                programs[key] = (workspace.program(shown_backup, old_text, time_limit, overrides),
                                 workspace.program(relative, text, time_limit, overrides))
            old, new = programs[key]
            state = [fact.rstrip(".") for fact in scenario.facts]
            differences, _ = compare(old, new, iter([state]))
            searched += 1
            if differences:
                changed.append({"file": workspace.shown(test.path), "scenario": scenario.name, "line": scenario.line,
                                "differences": [_difference(d) for d in differences]})
    return {"backup": shown_backup, "scenarios": searched, "changed": changed}


def _difference(difference) -> str:
    """The semantic diff's words for one difference, without the state (the scenario's own)."""
    head, *rest = difference.text("the previous version", "the editor's text").splitlines()
    return "\n".join([head] + [line for line in rest if not line.lstrip().startswith("smallest state:")])


def _test_files(workspace: Workspace, rules: Path) -> list:
    from engine.scenarios import read_test_file

    found = []
    for candidate in sorted(rules.parent.glob("*.test"))[:MAX_TEST_FILES]:
        test = read_test_file(workspace.resolve(workspace.shown(candidate)))
        outside = [named for named in test.rules if not named.resolve().is_relative_to(workspace.root)]
        if outside:
            raise Refused(f"{workspace.shown(candidate)}: its rules {outside[0]} lie outside the studio's folder")
        if any(named.resolve() == rules for named in test.rules):
            found.append(test)
    return found


def _overrides(params: dict[str, str]) -> dict[str, Fraction]:
    try:
        return {name: Fraction(value) for name, value in params.items()}
    except (ValueError, ZeroDivisionError) as err:
        raise RequestError(f"a scenario's param is not a number: {err}") from None
