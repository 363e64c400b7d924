"""The studio's response times in headless chromium against ``guardian studio`` (issue 16).

Each round loads the page with guardian.norms open, then times, from the user's action to the
page showing its result: a keystroke that breaks line 60 until the line is marked (and the fix
until the mark goes); solving Figure 5.1 until b1's CASs and the action verdicts are shown; one
verdict's explanation; drawing the GUARDIAN map; clicking B1 until its mask is listed; the
scenario-test panel; solving the two-objective rule set until the Pareto scatter is drawn.
Every figure is the median (and min) over the rounds, after one warm-up round; the targets are
the issue's. Needs Selenium and Debian's chromium (as the browser tests do). A second table
times the diagnostics request alone (no browser), the quick answer (the parser's first error)
against the full one (every broken item, lint's per-item parse), interleaved in the same run.

    python benchmarks/studio_timings.py              # 5 rounds
    python benchmarks/studio_timings.py --quick      # 1 round (CI size)
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BROKEN_LINE = 60
TARGETS = {"page load": 1.0, "keystroke to marked line": 0.3, "fix to mark gone": 0.3, "solve Figure 5.1": 1.0}


def _helpers():
    """tests/studio/helpers.py (the browser tests' own set-up), loaded by path: the repository
    root never goes on sys.path (its encodings/ folder would shadow the standard library's)."""
    spec = importlib.util.spec_from_file_location("studio_helpers", ROOT / "tests" / "studio" / "helpers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _timed(action, until) -> float:
    start = time.perf_counter()
    action()
    until()
    return time.perf_counter() - start


def one_round(driver, url: str, h) -> dict[str, float]:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import Select

    def find(css):
        return driver.find_element(By.CSS_SELECTOR, css)

    def shown(css, what):
        return lambda: h.wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, css), what)

    times = {}
    driver.get("about:blank")
    times["page load"] = _timed(lambda: driver.get(url + "#guardian.norms"), lambda: h.wait(
        driver, lambda d: "opened guardian.norms" in d.find_element(By.ID, "status").text, "the page"))
    h.put_cursor_at_line(driver, BROKEN_LINE)
    source = driver.find_element(By.ID, "source")
    times["keystroke to marked line"] = _timed(lambda: source.send_keys(",,"), lambda: h.wait(
        driver, lambda d: h.error_lines(d) == [BROKEN_LINE], "the mark"))
    times["fix to mark gone"] = _timed(lambda: source.send_keys(Keys.BACKSPACE, Keys.BACKSPACE), lambda: h.wait(
        driver, lambda d: h.error_lines(d) == [], "the mark gone"))
    Select(driver.find_element(By.ID, "state-file")).select_by_value(h.MAP_STATE)
    times["solve Figure 5.1"] = _timed(lambda: driver.find_element(By.ID, "solve-button").click(),
                                       shown('[data-agent="b2"] li.verdict', "the verdicts"))
    verdict = '[data-agent="b1"] li.verdict[data-action="fire_at_drone(b1,b2)"]'
    times["one explanation"] = _timed(lambda: find(verdict).click(), shown(verdict + " .why[data-verdict]", "the explanation"))
    Select(driver.find_element(By.ID, "view-name")).select_by_value("guardian_map")
    times["draw the map"] = _timed(lambda: driver.find_element(By.ID, "view-button").click(),
                                   shown('#view-picture g.marker[data-id="b1"]', "the map"))
    times["click B1: its mask"] = _timed(lambda: find('#view-picture g.marker[data-id="b1"]').click(),
                                         shown("#view-detail li.refused", "the mask"))
    times["scenario tests"] = _timed(lambda: driver.find_element(By.ID, "tests-button").click(),
                                     shown("#tests p.summary", "the tests"))
    Select(driver.find_element(By.ID, "norms-file")).select_by_value("tasks.norms")
    h.wait(driver, lambda d: "opened tasks.norms" in d.find_element(By.ID, "status").text, "tasks.norms")
    Select(driver.find_element(By.ID, "state-file")).select_by_value("tasks.lp")
    times["solve with a Pareto scatter"] = _timed(lambda: driver.find_element(By.ID, "solve-button").click(),
                                                  shown("svg.scatter circle.poss", "the scatter"))
    return times


def diagnostics_side_by_side(folder: Path, rounds: int) -> dict[str, list[float]]:
    from engine.studio.workspace import Workspace

    workspace = Workspace.open(folder)
    lines = (folder / "guardian.norms").read_text(encoding="utf-8").split("\n")
    lines[BROKEN_LINE - 1] = ",," + lines[BROKEN_LINE - 1]
    broken = "\n".join(lines)
    found: dict[str, list[float]] = {"quick (first error)": [], "full (every broken item)": []}
    for _ in range(rounds + 1):  # the first round warms up
        for name, quick in (("quick (first error)", True), ("full (every broken item)", False)):
            start = time.perf_counter()
            workspace.diagnostics("guardian.norms", broken, quick)
            found[name].append(time.perf_counter() - start)
    return {name: values[1:] for name, values in found.items()}


def _table(title: str, measured: dict[str, list[float]]) -> None:
    print(f"| {title} | min s | median s | target s |")
    print("| --- | --- | --- | --- |")
    for name, values in measured.items():
        target = TARGETS.get(name)
        print(f"| {name} | {min(values):.3f} | {statistics.median(values):.3f} | "
              f"{'<= ' + str(target) if target else '-'} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds after a warm-up (default 5)")
    parser.add_argument("--quick", action="store_true", help="one timed round (CI size)")
    args = parser.parse_args(argv)
    if not 1 <= args.rounds <= 100:
        parser.error("--rounds is 1..100")
    h = _helpers()
    try:
        driver_path = h.chromedriver_path()
    except h.BrowserMissing as err:
        print(f"studio_timings: {err}", file=sys.stderr)
        return 2
    rounds = 1 if args.quick else args.rounds
    with tempfile.TemporaryDirectory() as tmp:
        folder = h.prepare_folder(Path(tmp))
        with h.serving(folder, Path(tmp) / "studio.log") as url, h.chromium(driver_path) as driver:
            one_round(driver, url, h)  # warm-up: the server's first compile, the browser's caches
            measured = [one_round(driver, url, h) for _ in range(rounds)]
        side_by_side = diagnostics_side_by_side(folder, rounds)
    print(f"{rounds} rounds in headless chromium against guardian studio, then the API alone")
    _table("in the page: action until shown", {name: [m[name] for m in measured] for name in measured[0]})
    print()
    _table("diagnostics of guardian.norms broken on line 60", side_by_side)
    return 0


if __name__ == "__main__":
    sys.exit(main())
