"""report.html in a real browser: Debian's headless Chromium, driven over the W3C
WebDriver protocol by its chromedriver (plain HTTP, no client library). The page is
opened from disk; the figures must have decoded (natural size > 0) and show, the
tables must have their rows, and a click on a heading must sort the table."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from _browser import Browser, needs_chromium, open_browser

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.sweep import plan_sweep, run_sweep

pytestmark = needs_chromium


@pytest.fixture
def browser() -> Iterator[Browser]:
    with open_browser() as session:
        yield session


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
