"""Grading (posectl.bench.grading): controllers against references on a teacher's cases,
ranked in one table, with a report card in report.md and report.html (the latter read
in a real browser)."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from _browser import Browser, needs_chromium, open_browser

from posectl import load_config
from posectl.bench import aggregate_bench, resolve_suite, run_bench
from posectl.bench.grading import RANKING_RULE, grades, grading_settings, write_report_card
from posectl.errors import ConfigError

HIDDEN = """name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg
near,0,0,0,0.6,0.2,0
far,0,0,0,3,2.5,90
behind,0,0,0,-1,0.3,180
"""

BASE = load_config(overrides={"run": {"backend": "kinematic"}})


@pytest.fixture
def browser() -> Iterator[Browser]:
    with open_browser() as session:
        yield session


def test_laws_and_references_become_settings_labelled_as_written() -> None:
    settings = grading_settings(
        ["lecture", "polar"], ["fastest,lecture+k1=0.8", "rtr"], BASE, {"run": {"seed": 3}}
    )
    assert [s.label for s in settings] == ["lecture", "polar", "fastest", "lecture+k1=0.8", "rtr"]
    assert [s.config.control.law for s in settings] == [
        "lecture", "polar", "fastest", "lecture", "rtr"
    ]  # fmt: skip
    assert settings[3].config.control.k1 == 0.8 and settings[0].config.control.k1 == 0.5
    assert all(s.config.run.seed == 3 for s in settings)  # the options apply to every one


@pytest.mark.parametrize(
    ("laws", "against", "said"),
    [(["lecture"], ["fastest,,rtr"], "--against 'fastest,,rtr': an empty entry"),
     (["lecture"], ["polar,lecture"], "--law/--against 'lecture': given twice"),
     (["lecture"], ["nosuch"], "nosuch")],
)  # fmt: skip
def test_bad_entries_are_one_line(laws: list[str], against: list[str], said: str) -> None:
    with pytest.raises(ConfigError) as caught:
        grading_settings(laws, against, BASE)
    assert said in str(caught.value) and "\n" not in str(caught.value)


def test_the_card_ranks_by_success_then_mean_time_over_tlb(tmp_path: Path) -> None:
    cases = tmp_path / "hidden.csv"
    cases.write_text(HIDDEN)
    short = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 6.0}})
    settings = grading_settings(["lecture", "polar"], ["fastest,rtr"], short)
    bench = run_bench(resolve_suite(None, cases), settings, jobs=1)
    ranked = grades(bench, ["lecture", "polar"])
    assert sorted(g.label for g in ranked) == ["fastest", "lecture", "polar", "rtr"]
    assert [g.rank for g in ranked] == [1, 2, 3, 4]
    for grade in ranked:
        results = bench.of(grade.label)
        assert grade.reached == sum(r.metrics.reached for r in results)
        times = [r.metrics.time_over_tlb for r in results if r.metrics.reached]
        if times:
            assert math.isclose(grade.mean_time_over_tlb, sum(times) / len(times))
        else:  # none reached: ranked after every setting that reached one
            assert math.isnan(grade.mean_time_over_tlb)
        assert grade.graded == (grade.label in ("lecture", "polar"))
    keys = [(-g.success_rate, g.mean_time_over_tlb if g.reached else math.inf) for g in ranked]
    assert keys == sorted(keys)
    assert ranked[-1].success_rate < ranked[0].success_rate  # the short limit told them apart


def _bench_cli(tmp_path: Path) -> tuple[subprocess.CompletedProcess[str], Path]:
    cases = tmp_path / "hidden.csv"
    cases.write_text(HIDDEN)
    out = tmp_path / "card"
    command = [sys.executable, "-m", "posectl.cli", "bench", "--law", "lecture", "--law", "polar",
               "--against", "fastest", "--cases", str(cases), "--backend", "kinematic",
               "--time-limit", "6", "-j", "1", "--out", str(out)]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True, timeout=600), out


@needs_chromium
def test_the_report_card_in_markdown_and_in_a_browser(tmp_path: Path, browser: Browser) -> None:
    done, out = _bench_cli(tmp_path)
    assert done.returncode == 1, done.stderr  # lecture misses the far case in 6 s
    assert "Traceback" not in done.stderr
    assert "report card" in done.stdout
    markdown = (out / "report.md").read_text()
    card = markdown.split("## Report card")[1].split("## Settings")[0]
    assert RANKING_RULE in card.replace("\n", " ")
    rows = [line for line in card.splitlines() if line.startswith("| ") and "rank" not in line]
    assert len(rows) == 3 and rows[0].startswith("| 1 | ")
    failed = (out / "cases.csv").read_text().splitlines()
    lecture_failed = [line for line in failed[1:] if line.startswith("lecture,") and
                      ",False," in line]  # fmt: skip
    assert lecture_failed, "the suite should make the lecture's law miss a case"
    figures = sorted((out / "card").glob("*.png"))
    assert figures and all(f"(card/{f.name})" in markdown for f in figures)
    browser.call("POST", f"/session/{browser.session}/url",
                 {"url": (out / "report.html").as_uri()})  # fmt: skip
    state = browser.run("""
        var images = Array.prototype.slice.call(document.querySelectorAll("figure img"));
        return {
          card: Array.prototype.map.call(document.querySelectorAll("#card + table tbody tr"),
            function (r) { return [r.cells[0].textContent, r.cells[1].textContent,
                                   r.className]; }),
          failures: document.querySelectorAll("h3").length,
          images: images.map(function (i) {
            var box = i.getBoundingClientRect();
            return [i.alt, i.complete, i.naturalWidth, box.width]; }),
        };""")
    assert [row[0] for row in state["card"]] == ["1", "2", "3"]
    assert {row[1] for row in state["card"]} == {"lecture", "polar", "fastest"}
    assert {row[1] for row in state["card"] if row[2] == "graded"} == {"lecture", "polar"}
    assert state["failures"] == len(figures)
    shown = [image for image in state["images"] if " · " in image[0]]  # the failing cases'
    assert len(shown) == len(figures)
    for alt, complete, width, box_width in state["images"]:
        assert complete and width > 300 and box_width > 100, alt


def test_one_law_alone_is_the_ordinary_bench(tmp_path: Path) -> None:
    cases = tmp_path / "hidden.csv"
    cases.write_text(HIDDEN)
    settings = grading_settings(["polar"], [], BASE)
    bench = run_bench(resolve_suite(None, cases), settings, jobs=1)
    written = write_report_card(tmp_path / "out", bench, aggregate_bench(bench), ["polar"])
    assert [g.label for g in written] == ["polar"]
    assert (tmp_path / "out" / "report.html").is_file()


@pytest.mark.parametrize(
    ("args", "said"),
    [(["--law", "nosuch"], "posectl: error: --law 'nosuch': unknown; expected one of lecture"),
     (["--law", "polar", "--against", "lecture", "--setting", "k1=0.8"],
      "posectl: error: --setting with --against or several --law: give every controller")],
)  # fmt: skip
def test_bad_grading_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], said: str
) -> None:
    from posectl.cli import main

    status = main(["bench", *args, "--backend", "kinematic", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith(said) and len(err.splitlines()) == 1, err
    assert not (tmp_path / "b").exists()  # refused before the folder was claimed
