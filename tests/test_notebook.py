"""Results show themselves in a notebook: Jupyter calls ``_repr_html_``, which must give
HTML with the key numbers and the figure as a PNG that opens."""

from __future__ import annotations

import base64
import io
import re
from dataclasses import replace
from pathlib import Path

import pytest
from _viz_fixtures import SavedRun, saved_run
from PIL import Image

from posectl.bench import parse_settings, resolve_suite, run_bench
from posectl.config import load_config
from posectl.views.notebook import NOTEBOOK_DPI, run_html

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _pngs(html: str) -> list[Image.Image]:
    """The images embedded in ``html``, opened (so they are real PNGs)."""
    images = []
    for data in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html):
        raw = base64.b64decode(data)
        assert raw.startswith(PNG_MAGIC)
        image = Image.open(io.BytesIO(raw))
        image.load()
        images.append(image)
    return images


@pytest.fixture(scope="module")
def reached(tmp_path_factory: pytest.TempPathFactory) -> SavedRun:
    return saved_run(tmp_path_factory.mktemp("nb"), (-1.0, 0.5, 30.0))


def test_a_run_shows_its_numbers_and_its_figure(reached: SavedRun) -> None:
    html = run_html(reached.trace, reached.summary)
    assert html.startswith('<div class="posectl">') and html.endswith("</div>")
    assert "reached the goal in" in html and "goal check" in html
    assert "bound 42.4 mm = √2·(e_tol + hysteresis)" in html
    (figure,) = _pngs(html)
    assert figure.size == (14 * NOTEBOOK_DPI, round(8.5 * NOTEBOOK_DPI))


def test_user_text_is_escaped(reached: SavedRun) -> None:
    summary = replace(reached.summary, reached=False, reason="error", detail="<script>x</script>")
    html = run_html(reached.trace, summary)
    assert "<script>" not in html and "&lt;script&gt;x&lt;/script&gt;" in html
    assert "not reached: error" in html


def test_a_bench_shows_its_settings_side_by_side(tmp_path: Path) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    bench = run_bench(resolve_suite("reference"), parse_settings(["pinv", "ik"], config), jobs=1)
    html = bench._repr_html_()
    assert "28/28 runs reached" in html
    assert "pinv: median (p90)" in html and "ik: median (p90)" in html
    assert "time to goal [s]" in html
    (histograms,) = _pngs(html)
    assert histograms.size == (11 * NOTEBOOK_DPI, round(7.5 * NOTEBOOK_DPI))


def test_what_run_returns_shows_itself_with_its_own_settings() -> None:
    from posectl import run

    config = load_config(
        overrides={
            "run": {"backend": "kinematic", "goal": [1, 1, 45]},
            "control": {"e_tol": 0.05, "tolerance": "square"},
        }
    )
    html = run(config)._repr_html_()
    # The bound of this run's own square (e_tol 50 mm), not the default one.
    assert "bound 70.7 mm = √2·e_tol" in html and "|e_x|, |e_y| ≤ 50 mm" in html
    assert "reached the goal in" in html
    assert len(_pngs(html)) == 1


def test_a_run_folder_job_shows_itself(tmp_path: Path) -> None:
    from posectl.jobs import run_to_folder

    job = run_to_folder(load_config(overrides={"run": {"backend": "kinematic"}}), tmp_path / "r")
    html = job._repr_html_()
    assert "reached the goal in" in html and len(_pngs(html)) == 1


def test_a_batch_shows_its_end_reasons_and_times() -> None:
    import numpy as np

    from posectl.jobs import run_batch

    config = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 20.0}})
    rng = np.random.default_rng(3)
    goals = np.column_stack([rng.uniform(-2, 2, (6, 2)), rng.uniform(-3, 3, 6)])
    batch = run_batch(config, np.zeros((6, 3)), goals)
    html = batch._repr_html_()
    assert html.startswith('<div class="posectl">') and html.endswith("</div>")
    reached = int(batch.reached.sum())
    assert f"posectl batch: {reached} of 6 robots reached" in html
    assert f'<td style="text-align:left;padding-right:1em">{reached}</td>' in html
    median = float(np.median(batch.time_s[batch.reached]))
    assert f"{median:.2f} / " in html and "time at the end, reached [s]" in html
    assert _pngs(html) == []


def test_a_batchs_backend_text_is_escaped() -> None:
    import numpy as np

    from posectl.jobs import run_batch

    config = load_config(overrides={"run": {"backend": "kinematic"}})
    batch = run_batch(config, np.zeros((2, 3)), np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    odd = replace(batch, reason=np.array(["reached", "<b>lost</b>"]),
                  detail=["", "<script>alert(1)</script>"], backend="<i>sim</i>")  # fmt: skip
    html = odd._repr_html_()
    assert "<script>" not in html and "<b>lost" not in html and "<i>sim" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html and "&lt;b&gt;lost&lt;/b&gt;" in html
    assert "1 of 2 robots reached (50.0 %) on &lt;i&gt;sim&lt;/i&gt;" in html


def test_a_sweep_shows_its_numbers_best_settings_and_maps(tmp_path: Path) -> None:
    from posectl.evaluate.suites import Suite
    from posectl.sweep import plan_sweep, run_sweep

    config = load_config(overrides={"run": {"backend": "kinematic"}})
    cases = resolve_suite("random:3:1").cases
    suite = Suite("<script>cases</script>", cases)  # a cases file's name is the user's
    plan = plan_sweep(config, suite, grid=["k1=0.4:1.2:2", "k3=1:3:2"], jobs=1)
    result = run_sweep(plan, tmp_path / "two", jobs=1)
    html = result._repr_html_()
    assert html.startswith('<div class="posectl">')
    reached = sum(a.reached for a in result.aggregates)
    assert f"posectl sweep: 12 of 12 runs, {reached} reached" in html
    assert "success rate" in html and "Best settings" in html and "p90 path / straight line" in html
    assert "spiral" in html and "a spiral approach (K = max(k1, k2) ≥ 1) at 2 of 4 points" in html
    assert "<script>" not in html and "&lt;script&gt;cases&lt;/script&gt;" in html
    maps = _pngs(html)
    assert len(maps) == 3 and all(m.size[0] > 400 for m in maps)  # success, time, path
    one = run_sweep(plan_sweep(config, suite, grid=["k1=0.4:1.2:2"], jobs=1), tmp_path / "one",
                    jobs=1)  # fmt: skip
    assert len(_pngs(one._repr_html_())) == 1  # line-metrics.png
    bare = run_sweep(plan, tmp_path / "bare", jobs=1, plots=False)
    assert _pngs(bare._repr_html_()) == [] and "Best settings" in bare._repr_html_()
