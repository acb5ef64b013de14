"""The README opens with pictures of a real run that docs/figures/readme.py draws: they
exist, stay small, and show what the code does now (the run's numbers match a fresh run)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path
from types import ModuleType

import pytest
from PIL import Image

from posectl import load_config, run

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("readme_figures", FIGURES / "readme.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _images(markdown: Path) -> list[Path]:
    text = markdown.read_text()
    return [
        (markdown.parent / target).resolve()
        for target in re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    ]


def test_the_readme_opens_with_the_animation_and_the_figure() -> None:
    readme = ROOT / "README.md"
    lines = readme.read_text().splitlines()
    assert lines[0] == "# posectl"
    first = _images(readme)[:2]
    assert first == [FIGURES / "run.gif", FIGURES / "run.png"]
    # Right under the title: nothing but the pictures before them.
    assert lines[2].startswith("![")


@pytest.mark.parametrize("page", ["README.md", "docs/gallery.md"])
def test_every_picture_shown_exists(page: str) -> None:
    images = _images(ROOT / page)
    assert images
    missing = [str(path) for path in images if not path.is_file()]
    assert missing == []


def test_the_readme_pictures_stay_small_and_move() -> None:
    script = _script()
    size = sum((FIGURES / name).stat().st_size for name in script.README_PICTURES)
    assert size <= script.README_LIMIT_BYTES
    with Image.open(FIGURES / "run.gif") as gif:
        assert gif.size == (960, 540)
        assert getattr(gif, "n_frames", 1) > 100  # 11.7 s at 20 frames/s


def test_the_pictures_show_what_the_code_does_now() -> None:
    drawn = json.loads((FIGURES / "run.json").read_text())
    config = load_config()
    result = run(config)
    # Redraw the pictures (.venv/bin/python docs/figures/readme.py) when this fails.
    assert drawn["backend"] == config.run.backend
    assert drawn["reached"] == result.reached
    assert drawn["time_s"] == pytest.approx(result.time_s, abs=0.051)  # one control step
    assert drawn["position_error_m"] == pytest.approx(result.position_error, abs=1e-3)


def test_the_script_draws_the_run_pictures(tmp_path: Path) -> None:
    numbers = _script().run_pictures(tmp_path)
    assert numbers["reached"] is True
    assert {path.name for path in tmp_path.iterdir()} == {"run.gif", "run.png", "run.json"}
    assert json.loads((tmp_path / "run.json").read_text()) == numbers
