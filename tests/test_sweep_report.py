"""report.html in a real browser: Debian's headless Chromium, driven over the W3C
WebDriver protocol by its chromedriver (plain HTTP, no client library). The page is
opened from disk; the figures must have decoded (natural size > 0) and show, the
tables must have their rows, and a click on a heading must sort the table."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.sweep import plan_sweep, run_sweep

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="needs Debian's chromium and chromium-driver (scripts/dev test installs them as root)",
)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,1000"]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Browser:
    """One WebDriver session of headless Chromium."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.session = ""

    def call(self, method: str, path: str, body: dict[str, Any] | None = None) -> Any:
        data = json.dumps(body or {}).encode() if method == "POST" else None
        request = urllib.request.Request(
            f"{self.url}{path}", data=data, method=method,
            headers={"Content-Type": "application/json"},
        )  # fmt: skip
        with urllib.request.urlopen(request, timeout=60) as response:
            return json.loads(response.read())["value"]

    def run(self, script: str) -> Any:
        return self.call("POST", f"/session/{self.session}/execute/sync",
                         {"script": script, "args": []})  # fmt: skip


@pytest.fixture
def browser() -> Iterator[Browser]:
    port = _free_port()
    assert DRIVER is not None
    driver = subprocess.Popen([DRIVER, f"--port={port}"], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)  # fmt: skip
    assert driver.stdout is not None
    driver.stdout.readline()  # "Starting ChromeDriver ..." : it is up
    profile = tempfile.mkdtemp(prefix="posectl-chromium-")
    client = Browser(f"http://127.0.0.1:{port}")
    try:
        deadline = time.monotonic() + 30
        while True:  # the port answers a moment after the first line
            try:
                client.call("GET", "/status")
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        options = {"binary": CHROMIUM, "args": [*FLAGS, f"--user-data-dir={profile}"]}
        session = client.call("POST", "/session", {"capabilities": {"alwaysMatch": {
            "browserName": "chrome", "goog:chromeOptions": options}}})  # fmt: skip
        client.session = session["sessionId"]
        yield client
        client.call("DELETE", f"/session/{client.session}")
    finally:
        driver.terminate()
        driver.wait(timeout=30)
        shutil.rmtree(profile, ignore_errors=True)


def test_report_html_renders_its_figures_and_sortable_tables(
    tmp_path: Path, browser: Browser
) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    plan = plan_sweep(config, resolve_suite("random:3:1"), grid=["k1=0.3:1.2:3", "k3=1:4:2"])
    run_sweep(plan, tmp_path, jobs=1, command_line="posectl sweep --grid k1=0.3:1.2:3 ...")
    report = tmp_path / "report.html"
    browser.call("POST", f"/session/{browser.session}/url", {"url": report.as_uri()})
    state = browser.run("""
        var images = Array.prototype.slice.call(document.querySelectorAll("#figures img"));
        return {
          ready: document.readyState,
          images: images.map(function (i) {
            var box = i.getBoundingClientRect();
            return [i.alt, i.complete, i.naturalWidth, i.naturalHeight, box.width, box.height];
          }),
          best: document.querySelectorAll("#best tbody tr").length,
          points: document.querySelectorAll("#points tbody tr").length,
          command: document.getElementById("command").textContent,
          measured: document.getElementById("measured").textContent,
          versions: document.getElementById("versions").textContent,
        };""")
    assert state["ready"] == "complete"
    shown = {image[0]: image for image in state["images"]}
    assert set(shown) == {"heatmap-success.png", "heatmap-time.png", "heatmap-path.png"}
    for alt, complete, width, height, box_width, box_height in shown.values():
        assert complete and width > 400 and height > 300, alt  # decoded
        assert box_width > 100 and box_height > 100, alt  # laid out on the page
    assert state["best"] == 6 and state["points"] == 6
    assert state["command"].startswith("posectl sweep --grid k1=0.3:1.2:3")
    assert "numpy" in state["versions"] and "posectl" in state["versions"]
    # k1 = 1.2 >= 1 (k2 0.5): the spiral regime, measured against the rest in numbers
    assert state["measured"].startswith(
        "The gain check predicts a spiral approach (K = max(k1, k2) ≥ 1) at 2 of 6 points; "
        "there 100.0 % of the runs reach, against 100.0 % at the 4 points without a warning."
    )
    assert "The p90 path over the straight line is " in state["measured"]
    order = """return Array.prototype.map.call(document.querySelectorAll("#points tbody tr"),
                 function (r) { return parseFloat(r.cells[1].dataset.value); });"""
    browser.run('document.querySelectorAll("#points th")[1].click(); return 0;')
    ascending = browser.run(order)
    browser.run('document.querySelectorAll("#points th")[1].click(); return 0;')
    descending = browser.run(order)
    assert ascending == sorted(ascending) and descending == sorted(ascending, reverse=True)
    assert ascending[0] < ascending[-1]


def test_one_axis_report_shows_its_lines(tmp_path: Path, browser: Browser) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    plan = plan_sweep(config, resolve_suite("random:3:1"), grid=["k1,k2=0.5:1.7:3"])
    run_sweep(plan, tmp_path, jobs=1)
    browser.call("POST", f"/session/{browser.session}/url",
                 {"url": (tmp_path / "report.html").as_uri()})  # fmt: skip
    images = browser.run("""
        return Array.prototype.map.call(document.querySelectorAll("#figures img"),
          function (i) { var box = i.getBoundingClientRect();
            return [i.alt, i.complete, i.naturalWidth, i.naturalHeight, box.height]; });""")
    [(alt, complete, width, height, box_height)] = images
    assert alt == "line-metrics.png" and complete and width > 400 and height > 1000
    assert box_height > 100
    regimes = browser.run("""
        return Array.prototype.map.call(document.querySelectorAll("#points tbody tr"),
          function (r) { return r.cells[r.cells.length - 1].textContent; });""")
    assert regimes == ["ok", "spiral", "orbit"]  # K = 0.5, 1.1, 1.7
