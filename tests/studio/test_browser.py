"""The studio in a real browser: Debian's chromium driven by Selenium against ``guardian studio``
started as a user starts it. The session fixture installs chromium and its driver with apt when
they are absent (CI runs these tests; docs/studio.md). One page load serves the whole story, so
the module stays well under the two minutes the issue allows.

``GUARDIAN_STUDIO_SCREENSHOT=docs/studio.png`` saves the page, after the solve, for the docs;
``GUARDIAN_STUDIO_SCREENSHOT_DIR=docs`` saves the new panels (the highlighted editor, verdicts,
Pareto scatter, map with a drone's mask, tests) as ``studio-*.png`` there.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from engine.fmt import format_text

webdriver = pytest.importorskip("selenium.webdriver")
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select  # noqa: E402
from studio.helpers import BADLY_LAID_OUT, MAP_STATE, NORMS, BrowserMissing, chromium, serving  # noqa: E402
from studio.helpers import chromedriver_path as find_chromedriver  # noqa: E402
from studio.helpers import error_lines as _error_lines  # noqa: E402
from studio.helpers import put_cursor_at_line as _put_cursor_at_line  # noqa: E402
from studio.helpers import wait as _wait  # noqa: E402

BROKEN_LINE = 60  # a comment line of guardian.norms: two commas in front of it do not parse


@pytest.fixture(scope="session")
def chromedriver_path() -> str:
    try:
        return find_chromedriver()
    except BrowserMissing as err:
        pytest.skip(str(err))


@pytest.fixture
def studio_url(studio_folder: Path, tmp_path: Path):
    with serving(studio_folder, tmp_path / "studio.log") as url:
        yield url


@pytest.fixture
def browser(chromedriver_path: str):
    with chromium(chromedriver_path) as driver:
        yield driver


def test_edit_diagnose_solve_and_refuse_in_chromium(browser, studio_url: str, outside_text: str) -> None:
    browser.get(studio_url + "#guardian.norms")
    source = browser.find_element(By.ID, "source")
    _wait(browser, lambda d: "opened guardian.norms" in d.find_element(By.ID, "status").text, "the rule set opens")
    assert _error_lines(browser) == []
    _assert_highlighted(browser)

    # a keystroke that breaks line BROKEN_LINE: the gutter marks that line, the list says why
    _put_cursor_at_line(browser, BROKEN_LINE)
    source.send_keys(",,")
    _wait(browser, lambda d: _error_lines(d) == [BROKEN_LINE], f"line {BROKEN_LINE} marked as an error")
    listed = browser.find_element(By.CSS_SELECTOR, "#diagnostics li.error").text
    assert f"guardian.norms:{BROKEN_LINE}:" in listed
    _shoot(browser.find_element(By.ID, "edit"), "editor", height=900)

    # fixed again: the mark stays until the engine's answer, then goes
    source.send_keys(Keys.BACKSPACE, Keys.BACKSPACE)
    _wait(browser, lambda d: _error_lines(d) == [] and not d.find_elements(By.CSS_SELECTOR, "#diagnostics li.error"),
          "the error mark goes once the line is fixed")
    assert browser.find_elements(By.CSS_SELECTOR, "#gutter span")

    # Figure 5.1: b1's seven CASs (norms/guardian.test)
    Select(browser.find_element(By.ID, "state-file")).select_by_value("scenarios/figure_5_1.lp")
    browser.find_element(By.ID, "solve-button").click()
    cas = _wait(browser, lambda d: d.find_elements(By.CSS_SELECTOR, '[data-agent="b1"] li.cas'), "b1's CASs")
    shown = sorted(item.text for item in cas)
    assert len(shown) == 7
    assert {"{move_to(b1,up)}", "{move_to(b1,down)}", "{move_to(b1,left)}", "{fire_at_drone(b1,r1)}"} <= set(shown)
    assert "b1: feasible" in browser.find_element(By.CSS_SELECTOR, '[data-agent="b1"] h3').text
    screenshot = os.environ.get("GUARDIAN_STUDIO_SCREENSHOT")
    if screenshot:
        browser.save_screenshot(screenshot)

    # the state written in the page instead of picked: Figure 5.1 with r1 out of b1's fire
    # range, so b1 keeps its moves and loses the shot
    figure = (NORMS / "scenarios" / "figure_5_1.lp").read_text()
    assert "in_fire_range(b1,r1). " in figure
    without_r1 = figure.replace("in_fire_range(b1,r1). ", "")
    Select(browser.find_element(By.ID, "state-file")).select_by_value("//written")
    written = browser.find_element(By.ID, "state-text")
    assert written.is_displayed()
    browser.execute_script("arguments[0].value = arguments[1];", written, without_r1)
    browser.find_element(By.ID, "solve-button").click()
    _wait(browser, lambda d: "the state written here" in d.find_element(By.ID, "status").text, "the written state solved")
    shown = sorted(item.text for item in browser.find_elements(By.CSS_SELECTOR, '[data-agent="b1"] li.cas'))
    assert "{move_to(b1,up)}" in shown and "{fire_at_drone(b1,r1)}" not in shown

    # a path out of the folder: refused, the editor keeps the rule set
    browser.find_element(By.ID, "open-path").send_keys("../outside.norms")
    browser.find_element(By.ID, "open-button").click()
    status = _wait(browser, lambda d: "refused" in d.find_element(By.ID, "status").text and
                   d.find_element(By.ID, "status"), "the traversal is refused")
    assert "403" in status.text
    assert outside_text not in source.get_attribute("value")

    # format: a badly laid-out rule takes fmt's layout in the editor, and is coloured again
    browser.execute_script("""
        const source = document.getElementById('source');
        source.value = arguments[0];
        source.dispatchEvent(new Event('input'));""", BADLY_LAID_OUT)
    browser.find_element(By.ID, "format-button").click()
    _wait(browser, lambda d: source.get_attribute("value") == format_text(BADLY_LAID_OUT), "the rule formatted")
    assert "not saved" in browser.find_element(By.ID, "status").text
    assert "forbid" in _highlighted(browser, "tok-keyword") and "D" in _highlighted(browser, "tok-variable")


def _highlighted(browser, token_class: str) -> list[str]:
    return browser.execute_script(f"return [...document.querySelectorAll('#highlight .{token_class}')]"
                                  ".map(e => e.textContent);")


def _assert_highlighted(browser) -> None:
    """The coloured copy under the editor holds the editor's text, its keywords and comments in spans."""
    copied, typed = browser.execute_script("return [document.getElementById('highlight-text').textContent,"
                                           " document.getElementById('source').value];")
    assert copied == typed + "\n"
    # line for line the same height as the text, so the last line still lies under its copy
    copy_height, text_height = browser.execute_script(
        "return [document.getElementById('highlight-text').getBoundingClientRect().height,"
        " document.getElementById('source').scrollHeight];")
    assert copy_height + 8 == text_height  # 8: the text area's padding, 4 px above and below
    assert {"norm", "forbid", "action", "when"} <= set(_highlighted(browser, "tok-keyword"))
    assert any(text.startswith("# ") for text in _highlighted(browser, "tok-comment"))
    # scrolled, the coloured copy moves with the text (the scroll event arrives asynchronously)
    browser.execute_script("const s = document.getElementById('source'); s.scrollTop = 120; s.scrollLeft = 40;")
    _wait(browser, lambda d: d.execute_script("return document.getElementById('highlight-text').style.transform;")
          == "translate(-40px, -120px)", "the highlighted copy follows the scroll")
    browser.execute_script("const s = document.getElementById('source'); s.scrollTop = 0; s.scrollLeft = 0;")


def _shoot(element, name: str, height: int = 2400) -> None:
    folder = os.environ.get("GUARDIAN_STUDIO_SCREENSHOT_DIR")
    if folder:
        element.parent.set_window_size(1400, height)  # a panel taller than the window is cut at its edge
        element.screenshot(str(Path(folder) / f"studio-{name}.png"))
        element.parent.set_window_size(1400, 900)


def _solve(browser, state: str) -> None:
    Select(browser.find_element(By.ID, "state-file")).select_by_value(state)
    browser.find_element(By.ID, "solve-button").click()


def test_verdicts_pareto_map_and_tests_in_chromium(browser, studio_url: str) -> None:
    browser.get(studio_url + "#guardian.norms")
    _wait(browser, lambda d: "opened guardian.norms" in d.find_element(By.ID, "status").text, "the rule set opens")

    # per-action verdicts of Figure 5.1, and one explanation asked for from the page
    _solve(browser, MAP_STATE)
    verdict = '[data-agent="b1"] li.verdict[data-action="fire_at_drone(b1,b2)"]'
    row = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, verdict), "b1's verdicts")
    assert row.find_element(By.CSS_SELECTOR, ".word").text == "forbidden"
    words = browser.execute_script("return Object.fromEntries([...document.querySelectorAll("
                                   "'[data-agent=\"b2\"] li.verdict')].map(e => [e.dataset.action, e.dataset.verdict]));")
    assert words["execute_assigned_action(b2,move_to(b2,up))"] == "obliged"
    assert words["move_to(b2,left)"] == "impossible" and words["fire_at_drone(b2,r1)"] == "not in any CAS"
    row.click()
    _wait(browser, lambda d: "dr4" in d.find_element(By.CSS_SELECTOR, verdict + " .why").text, "dr4 explains it")
    _shoot(browser.find_element(By.CSS_SELECTOR, '[data-agent="b1"]'), "verdicts")

    # the map: click B1, read its mask; an edit (norm 4 removed) re-draws it
    Select(browser.find_element(By.ID, "view-name")).select_by_value("guardian_map")
    browser.find_element(By.ID, "view-button").click()
    b1 = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, '#view-picture g.marker[data-id="b1"]'), "the map")
    assert len(browser.find_elements(By.CSS_SELECTOR, "#view-picture rect.cell")) == 25
    assert len(browser.find_elements(By.CSS_SELECTOR, "#view-picture rect.mark.civilian")) == 7
    assert browser.find_elements(By.CSS_SELECTOR, '#view-picture g.marker.cctv[data-id="c1"]')
    b1.click()
    refused = '#view-detail li.refused[data-action="fire_at_drone(b1,b2)"]'
    line = _wait(browser, lambda d: d.find_element(By.CSS_SELECTOR, refused), "b1's mask")
    assert "dr4" in line.text
    allowed = {e.get_attribute("data-action") for e in browser.find_elements(By.CSS_SELECTOR, "#view-detail li.allowed")}
    assert allowed == {"", "move_to(b1,up)", "move_to(b1,down)", "move_to(b1,left)", "fire_at_drone(b1,r1)"}
    _shoot(browser.find_element(By.ID, "views"), "map")
    browser.execute_script("""
        const source = document.getElementById('source');
        source.value = source.value.replace(/norm dr4 [^\\n]*\\n[^\\n]*\\n/, '');
        source.dispatchEvent(new Event('input'));""")
    _wait(browser, lambda d: d.find_elements(By.CSS_SELECTOR, '#view-detail li.allowed[data-action="fire_at_drone(b1,b2)"]'),
          "the mask re-drawn without norm 4")

    # the scenario tests of the edited rule set: figure_5_1 fails (it expects norm 4's F)
    browser.find_element(By.ID, "tests-button").click()
    _wait(browser, lambda d: d.find_elements(By.CSS_SELECTOR, "#tests li.fail"), "the tests ran")
    failed = [e.get_attribute("data-scenario") for e in browser.find_elements(By.CSS_SELECTOR, "#tests li.fail")]
    assert failed == ["figure_5_1"] and len(browser.find_elements(By.CSS_SELECTOR, "#tests li.pass")) == 4

    # saved (the previous version kept as .bak), then the diff lists the scenarios that changed
    browser.find_element(By.ID, "save-button").click()
    _wait(browser, lambda d: "guardian.norms.bak" in d.find_element(By.ID, "status").text, "saved with a backup")
    browser.find_element(By.ID, "diff-button").click()
    _wait(browser, lambda d: "scenarios answer differently" in d.find_element(By.ID, "diff").text, "the diff ran")
    changed = {e.get_attribute("data-scenario") for e in browser.find_elements(By.CSS_SELECTOR, "#diff li.changed")}
    assert changed == {"figure_5_1", "b2_follows_hq", "r1_disarmed"}  # the .bak still has norm 4
    _shoot(browser.find_element(By.ID, "checks"), "tests")

    # objectives: the Pareto scatter with the chosen POSS highlighted
    Select(browser.find_element(By.ID, "norms-file")).select_by_value("tasks.norms")
    _wait(browser, lambda d: "opened tasks.norms" in d.find_element(By.ID, "status").text, "tasks.norms opens")
    _solve(browser, "tasks.lp")
    points = _wait(browser, lambda d: d.find_elements(By.CSS_SELECTOR, '[data-agent="a"] svg.scatter circle.front-point'),
                   "the Pareto scatter")
    assert len(points) == 2
    chosen = browser.find_elements(By.CSS_SELECTOR, '[data-agent="a"] svg.scatter circle.poss')
    assert len(chosen) == 1 and chosen[0].get_attribute("data-objectives") in ('{"money":0,"fun":1}', '{"money":1,"fun":0}')
    _shoot(browser.find_element(By.CSS_SELECTOR, '[data-agent="a"]'), "pareto")
