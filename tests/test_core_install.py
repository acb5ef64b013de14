"""The core install (``scripts/dev run``: no extra) runs the main job: every extra's
modules are made unimportable in real subprocesses (a ``sitecustomize`` on their
PYTHONPATH sets ``sys.modules[name] = None``, which is what Python sees of a package that
is not installed: ``import`` raises ImportError and ``importlib.util.find_spec`` answers
None), then the commands of the quick start and a command that needs an extra run.

The suite itself runs with the ``dev`` extra, so without this a module that imports an
extra at its top (``posectl.export`` importing rosbags once did) breaks the quick start
on a fresh clone while every other test passes.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXTRAS = (
    "numba",  # fast
    "imageio_ffmpeg",  # video
    "PySide6",  # gui
    "dask",  # dask
    "distributed",
    "pyarrow",  # parquet
    "gymnasium",  # gym
    "rosbags",  # ros
    "mcap",
    "mcap_ros2",  # dev only
    "rerun",
)
"""The top-level modules of every optional dependency."""

SHIM = f"""
import sys
for name in {EXTRAS!r}:
    sys.modules[name] = None
"""


def posectl(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``posectl ARGS`` in a process where no extra can be imported."""
    shim = tmp_path / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(SHIM)
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"), MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(shim), *filter(None, [env.get("PYTHONPATH")])])
    command = [
        sys.executable,
        "-c",
        "import sys; from posectl._entry import main; sys.exit(main())",
        *args,
    ]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=600,
                          check=False, cwd=tmp_path)  # fmt: skip


def test_the_shim_hides_the_extras(tmp_path: Path) -> None:
    shim = tmp_path / "shim"
    shim.mkdir()
    (shim / "sitecustomize.py").write_text(SHIM)
    code = "import importlib.util as u; print([u.find_spec(n) for n in ('rosbags', 'numba')])"
    process = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True, env=dict(os.environ, PYTHONPATH=str(shim)))  # fmt: skip
    assert process.stdout.strip() == "[None, None]"


@pytest.mark.parametrize("backend", ["mujoco", "kinematic"])
def test_the_main_job_runs_without_any_extra(tmp_path: Path, backend: str) -> None:
    out = tmp_path / "run"
    process = posectl(tmp_path, "run", "--backend", backend, "--out", str(out))
    assert process.returncode == 0, process.stderr
    assert "Traceback" not in process.stdout + process.stderr
    assert (out / "summary.json").is_file() and (out / "plot.png").is_file()
    again = posectl(tmp_path, "plot", str(out))  # the views read it back, no extra either
    assert again.returncode == 0, again.stderr


def test_a_command_that_needs_an_extra_says_which(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert posectl(tmp_path, "run", "--backend", "kinematic", "--out", str(out)).returncode == 0
    process = posectl(tmp_path, "export", str(out))
    assert process.returncode == 2
    assert "Traceback" not in process.stderr
    assert process.stderr.strip().splitlines() == [
        "posectl: error: posectl export needs the ros extra (rosbags, mcap not installed): "
        "pip install 'posectl[ros]'"
    ]
