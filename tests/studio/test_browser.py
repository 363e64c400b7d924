"""The studio in a real browser: Debian's chromium driven by Selenium against ``guardian studio``
started as a user starts it. The session fixture installs chromium and its driver with apt when
they are absent (CI runs these tests; docs/studio.md). One page load serves the whole story, so
the module stays well under the two minutes the issue allows.

``GUARDIAN_STUDIO_SCREENSHOT=docs/studio.png`` saves the page, after the solve, for the docs.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

webdriver = pytest.importorskip("selenium.webdriver")
from selenium.common.exceptions import StaleElementReferenceException  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

BROWSER_PACKAGES = ("chromium", "chromium-driver")
WAIT_SECONDS = 30  # an upper bound for the page to react, never a measured time
SERVER_START_SECONDS = 60
BROKEN_LINE = 60  # a comment line of guardian.norms: two commas in front of it do not parse


def _install_browser() -> None:
    """apt-get install chromium and its driver, as root (CI's container) or not at all."""
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("chromium/chromedriver are absent and this user cannot apt-get install them")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    subprocess.run(["apt-get", "update", "-q"], check=True, env=env, capture_output=True, timeout=600)
    subprocess.run(["apt-get", "install", "-y", "-q", *BROWSER_PACKAGES], check=True, env=env,
                   capture_output=True, timeout=900)


@pytest.fixture(scope="session")
def chromedriver_path() -> str:
    if not (shutil.which("chromium") and shutil.which("chromedriver")):
        _install_browser()
    return shutil.which("chromedriver")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def studio_url(studio_folder: Path, tmp_path: Path):
    """``guardian studio FOLDER --port P`` in a child process, until the test ends."""
    port = _free_port()
    log = open(tmp_path / "studio.log", "w+")
    server = subprocess.Popen([sys.executable, "-P", "-m", "engine", "studio", str(studio_folder), "--port", str(port)],
                              cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/"
    try:
        _wait_until_serving(url, server, log)
        yield url
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()


def _wait_until_serving(url: str, server: subprocess.Popen, log) -> None:
    deadline = time.monotonic() + SERVER_START_SECONDS
    while time.monotonic() < deadline:
        if server.poll() is not None:
            log.seek(0)
            pytest.fail(f"guardian studio exited with {server.returncode}: {log.read()}")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.2)
    pytest.fail("guardian studio did not answer")


@pytest.fixture
def browser(chromedriver_path: str):
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,900",
                 "--disable-gpu"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(chromedriver_path), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def _wait(driver, condition, what: str):
    # the page redraws lists while it is read: an element gone stale is read again at the next poll
    return WebDriverWait(driver, WAIT_SECONDS, poll_frequency=0.05,
                         ignored_exceptions=(StaleElementReferenceException,)).until(condition, message=what)


def _error_lines(driver) -> list[int]:
    # one script, so a gutter redrawn between finding the marks and reading them cannot go stale
    return driver.execute_script(
        "return [...document.querySelectorAll('#gutter span.error')].map(e => Number(e.dataset.line));")


def _put_cursor_at_line(driver, line: int) -> None:
    driver.execute_script("""
        const source = document.getElementById('source');
        const lines = source.value.split('\\n');
        let offset = 0;
        for (let i = 0; i < arguments[0] - 1; i++) offset += lines[i].length + 1;
        source.focus();
        source.setSelectionRange(offset, offset);""", line)


def test_edit_diagnose_solve_and_refuse_in_chromium(browser, studio_url: str, outside_text: str) -> None:
    browser.get(studio_url + "#guardian.norms")
    source = browser.find_element(By.ID, "source")
    _wait(browser, lambda d: "opened guardian.norms" in d.find_element(By.ID, "status").text, "the rule set opens")
    assert _error_lines(browser) == []

    # a keystroke that breaks line BROKEN_LINE: the gutter marks that line, the list says why
    _put_cursor_at_line(browser, BROKEN_LINE)
    source.send_keys(",,")
    _wait(browser, lambda d: _error_lines(d) == [BROKEN_LINE], f"line {BROKEN_LINE} marked as an error")
    listed = browser.find_element(By.CSS_SELECTOR, "#diagnostics li.error").text
    assert f"guardian.norms:{BROKEN_LINE}:" in listed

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

    # a path out of the folder: refused, the editor keeps the rule set
    browser.find_element(By.ID, "open-path").send_keys("../outside.norms")
    browser.find_element(By.ID, "open-button").click()
    status = _wait(browser, lambda d: "refused" in d.find_element(By.ID, "status").text and
                   d.find_element(By.ID, "status"), "the traversal is refused")
    assert "403" in status.text
    assert outside_text not in source.get_attribute("value")
