"""What the studio's tests and ``benchmarks/studio_timings.py`` share: the served folder (a copy
of norms/ with a rule set that has objectives and Figure 5.1 with its CCTV placed), and
``guardian studio`` with Debian's chromium driven by Selenium. No pytest here: the benchmark
loads this file too."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

NORMS = Path(__file__).resolve().parents[2] / "norms"
OUTSIDE_TEXT = "norm secret: forbid a(x).\naction a(x).\n"
# Two objectives that pull apart: the Pareto front has a point per task, so a scatter shows two.
TASKS_NORMS = """# Two objectives that pull apart: the Pareto front has a point per task.
action work(A, T) for agent(A), task(T).
norm may_work "Any task may be worked": permit work(A, T) when agent(A), task(T).
constraint one_task "One task at a time": never do work(A, T1), do work(A, T2), T1 != T2.
objective money "Paid tasks done": maximize count { done work(A, T), paid(T) }.
objective fun "Fun tasks done": maximize count { done work(A, T), fun(T) }.
"""
# One rule and one action as no one would lay them out: the format tests give them fmt's layout.
BADLY_LAID_OUT = 'norm  no_fire "No fire" :forbid   fire( D ) when blue(D) ,not  armed( D ).\naction fire(D) for blue(D).\n'
TASKS_STATE = "agent(a). task(t1). task(t2). paid(t1). fun(t2).\n"
MAP_STATE = "scenarios/figure_5_1_map.lp"  # Figure 5.1 with its CCTV placed, as --save-state writes it
BROWSER_PACKAGES = ("chromium", "chromium-driver")
SERVER_START_SECONDS = 60
WAIT_SECONDS = 30  # an upper bound for the page to react, never a measured time


def prepare_folder(tmp_path: Path) -> Path:
    """``tmp_path/rules``: the copy the studio serves (saving must not touch norms/), beside a
    file outside it that no request may reach."""
    folder = tmp_path / "rules"
    shutil.copytree(NORMS, folder, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    (tmp_path / "outside.norms").write_text(OUTSIDE_TEXT, encoding="utf-8")
    (folder / "tasks.norms").write_text(TASKS_NORMS, encoding="utf-8")
    (folder / "tasks.lp").write_text(TASKS_STATE, encoding="utf-8")
    figure = (folder / "scenarios" / "figure_5_1.lp").read_text(encoding="utf-8")
    (folder / MAP_STATE).write_text(figure + "cctv_position(c1,4,4).\n", encoding="utf-8")
    return folder


class BrowserMissing(RuntimeError):
    pass


def chromedriver_path() -> str:
    """chromedriver's path, after apt-get installing chromium and its driver when they are
    absent (as root, CI's container); BrowserMissing when this user cannot."""
    if not (shutil.which("chromium") and shutil.which("chromedriver")):
        if os.geteuid() != 0 or not shutil.which("apt-get"):
            raise BrowserMissing("chromium/chromedriver are absent and this user cannot apt-get install them")
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        subprocess.run(["apt-get", "update", "-q"], check=True, env=env, capture_output=True, timeout=600)
        subprocess.run(["apt-get", "install", "-y", "-q", *BROWSER_PACKAGES], check=True, env=env,
                       capture_output=True, timeout=900)
    return shutil.which("chromedriver")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def serving(folder: Path, log_path: Path) -> Iterator[str]:
    """``guardian studio FOLDER --port P`` in a child process, as a user starts it; its URL."""
    port = free_port()
    with open(log_path, "w+") as log:
        server = subprocess.Popen([sys.executable, "-P", "-m", "engine", "studio", str(folder), "--port", str(port)],
                                  cwd=log_path.parent, stdout=log, stderr=subprocess.STDOUT)
        url = f"http://127.0.0.1:{port}/"
        try:
            _wait_until_serving(url, server, log)
            yield url
        finally:
            server.terminate()
            server.wait(timeout=30)


def _wait_until_serving(url: str, server: subprocess.Popen, log) -> None:
    deadline = time.monotonic() + SERVER_START_SECONDS
    while time.monotonic() < deadline:
        if server.poll() is not None:
            log.seek(0)
            raise RuntimeError(f"guardian studio exited with {server.returncode}: {log.read()}")
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError("guardian studio did not answer")


@contextmanager
def chromium(driver_path: str):
    """A headless chromium under Selenium, quit at the end."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,900",
                 "--disable-gpu"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def wait(driver, condition, what: str):
    from selenium.common.exceptions import StaleElementReferenceException
    from selenium.webdriver.support.ui import WebDriverWait

    # the page redraws lists while it is read: an element gone stale is read again at the next poll
    return WebDriverWait(driver, WAIT_SECONDS, poll_frequency=0.01,
                         ignored_exceptions=(StaleElementReferenceException,)).until(condition, message=what)


def error_lines(driver) -> list[int]:
    # one script, so a gutter redrawn between finding the marks and reading them cannot go stale
    return driver.execute_script(
        "return [...document.querySelectorAll('#gutter span.error')].map(e => Number(e.dataset.line));")


def put_cursor_at_line(driver, line: int) -> None:
    driver.execute_script("""
        const source = document.getElementById('source');
        const lines = source.value.split('\\n');
        let offset = 0;
        for (let i = 0; i < arguments[0] - 1; i++) offset += lines[i].length + 1;
        source.focus();
        source.setSelectionRange(offset, offset);""", line)
