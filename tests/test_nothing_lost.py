"""Nothing lost, nothing half-written (issue 13): one test per situation of the issue's
table, each asserting the exit status, the one line, and the files left behind.

Permissions are tested as an ordinary user: the command runs without any capability
(``setpriv --bounding-set -all``, so root's bypass of file permissions is gone; the
user ``nobody`` cannot run this interpreter, which lives under /root). A full disk is
a real one where the test may mount a small tmpfs in a private mount namespace
(``unshare -m``), and a real write limit (``RLIMIT_FSIZE``) everywhere.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from posectl.cli import main
from posectl.record.outdir import LOCK, MANIFEST, OutputFolder

POSECTL = [sys.executable, "-m", "posectl.cli"]
KINEMATIC = ["--backend", "kinematic"]


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def one_error(err: str) -> str:
    """The one error line of ``err`` (anything else there is a warning or a note)."""
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("posectl: error:")]
    assert len(errors) == 1, err
    others = [line for line in err.splitlines() if line and not line.startswith("posectl:")]
    assert not others, err  # no library warning, no raw encoder output
    return errors[0]


def files_in(folder: Path) -> dict[str, int]:
    """Every file under ``folder`` (relative name: size), posectl's lock excluded."""
    return {
        p.relative_to(folder).as_posix(): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def assert_whole(folder: Path) -> None:
    """No 0-byte file, no temporary file left."""
    for name, size in files_in(folder).items():
        assert size > 0, name
        assert "posectl-tmp" not in name, name
    assert not (folder / LOCK).exists()


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A good kinematic run folder, with its animation (do not change it: copy it)."""
    out = tmp_path_factory.mktemp("saved") / "run"
    assert main(["run", *KINEMATIC, "--out", str(out), "--quiet", "--animate"]) == 0
    return out


def copy_of(run: Path, tmp_path: Path, name: str = "copy") -> Path:
    target = tmp_path / name
    shutil.copytree(run, target)
    return target


# -- a folder that is not writable -------------------------------------------------


def _unprivileged(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``args`` run as an ordinary user: no capability, so permissions apply."""
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) is not installed: cannot drop privileges")
    return subprocess.run(
        ["setpriv", "--bounding-set", "-all", "--inh-caps", "-all", "--", *args],
        cwd=cwd, capture_output=True, text=True, timeout=120,
        env={**os.environ, "MPLCONFIGDIR": str(cwd / ".mpl")},
    )  # fmt: skip


@pytest.mark.parametrize("command", ["run", "bench"])
def test_a_folder_that_is_not_writable_is_refused_before_any_work(
    tmp_path: Path, command: str
) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    extra = ["--suite", "random:50:0"] if command == "bench" else []
    begin = time.perf_counter()
    result = _unprivileged([*POSECTL, command, *KINEMATIC, *extra, "--out", str(ro)], tmp_path)
    took = time.perf_counter() - begin
    if (
        result.returncode != 2
        and "Permission denied" not in result.stderr
        and os.access(ro, os.W_OK)
    ):  # pragma: no cover - privileges could not be dropped here
        pytest.skip("could not drop the privilege to bypass file permissions")
    assert result.returncode == 2, result.stderr
    line = one_error(result.stderr)
    assert line == f"posectl: error: --out {str(ro)!r}: not writable (permission denied)"
    assert files_in(ro) == {}
    assert result.stdout == ""  # nothing ran: no summary, no table
    assert took < 60  # (refused before the 50 runs; the figure is generous for CI)


def test_a_folder_that_cannot_be_created_is_refused(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    result = _unprivileged([*POSECTL, "run", *KINEMATIC, "--out", str(ro / "a" / "b")], tmp_path)
    assert result.returncode == 2, result.stderr
    assert "cannot create the folder (permission denied)" in one_error(result.stderr)


# -- a full disk ----------------------------------------------------------------


def _in_small_tmpfs(size: str, script: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``script`` (sh) run in a private mount namespace with a tmpfs of ``size`` on
    ``$DISK``; the files left are listed before the namespace goes."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if shutil.which("unshare") is None:
        pytest.skip("unshare (util-linux) is not installed")
    probe = subprocess.run(
        ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {disk}"],
        capture_output=True, text=True,
    )  # fmt: skip
    if probe.returncode != 0:
        pytest.skip(f"no private mount namespace here: {probe.stderr.strip()}")
    full = (
        f"mount -t tmpfs -o size={size} tmpfs {disk} && cd {tmp_path} && ( {script} ); "
        f'echo "STATUS $?"; find {disk} -type f -printf "FILE %s %P\\n"; '
        f"cat {disk}/run/summary.json 2>/dev/null"
    )
    return subprocess.run(
        ["unshare", "-m", "sh", "-c", full], capture_output=True, text=True, timeout=300,
        env={**os.environ, "DISK": str(disk), "POSECTL": " ".join(POSECTL)},
    )  # fmt: skip


def _report(result: subprocess.CompletedProcess[str]) -> tuple[int, dict[str, int], str]:
    status, files, rest = -1, {}, []
    for line in result.stdout.splitlines():
        if line.startswith("STATUS "):
            status = int(line.split()[1])
        elif line.startswith("FILE "):
            _, size, name = line.split(" ", 2)
            files[name] = int(size)
        else:
            rest.append(line)
    text = "\n".join(rest)
    return status, files, text[text.find("{") :] if "{" in text else ""


def test_a_full_disk_keeps_the_numbers_and_names_the_missing_plot(tmp_path: Path) -> None:
    # 128 KiB: the trace (~75 KB) and the summary fit, the figure (~180 KB) does not.
    result = _in_small_tmpfs(
        "128k", "$POSECTL run --backend kinematic --quiet --out $DISK/run", tmp_path
    )
    status, files, summary_text = _report(result)
    assert status == 2, result.stderr
    line = one_error(result.stderr)
    assert "/run/plot.png': disk full (no space left on device)" in line
    assert "files written in" in line and "trace.csv, summary.json" in line
    assert set(files) == {"run/trace.csv", "run/summary.json", f"run/{MANIFEST}"}
    assert all(size > 0 for size in files.values())
    summary = json.loads(summary_text)
    assert summary["reached"] is True
    assert summary["missing_files"] == {"plot.png": "disk full (no space left on device)"}


def test_a_full_disk_never_replaces_a_good_animation(tmp_path: Path, saved_run: Path) -> None:
    # The run folder (with its animation, ~1.3 MB) fills most of a 1.6 MB disk; a new,
    # slower animation (twice the frames) does not fit: the old one must stay whole.
    script = (
        f"cp -r {saved_run} $DISK/run && $POSECTL animate $DISK/run --speed 0.5; "
        "S=$?; sha256sum $DISK/run/animation.gif $DISK/run/animation.mp4; exit $S"
    )
    result = _in_small_tmpfs("1600k", script, tmp_path)
    status, files, _ = _report(result)
    assert status == 2, result.stderr
    line = one_error(result.stderr)
    assert "animation.gif': disk full (no space left on device)" in line
    # the earlier animation.gif and .mp4 are untouched
    for name in ("animation.gif", "animation.mp4"):
        assert f"{digest(saved_run / name)}  " in result.stdout
    assert all(size > 0 for size in files.values()) and not any(
        "posectl-tmp" in name for name in files
    )


def _limited(size_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (size_bytes, size_bytes))


def test_a_write_limit_during_a_bench_leaves_whole_files_and_exit_2(tmp_path: Path) -> None:
    # RLIMIT_FSIZE makes every write past 20 kB fail (EFBIG), as a full disk would: the
    # tables (< 6 kB) fit, the figures (~60 kB) do not; with an empty numba cache, the
    # compiled executor's cannot be written either, and the bench goes on from memory.
    out = tmp_path / "bench"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    result = subprocess.run(
        [*POSECTL, "bench", *KINEMATIC, "--suite", "random:4:0", "--jobs", "1", "--quiet",
         "--out", str(out)],
        capture_output=True, text=True, timeout=600, env=env,
        preexec_fn=lambda: _limited(20_000),
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    line = one_error(result.stderr)
    assert "paths-defaults.png': file too large" in line and "(and 1 more file)" in line
    assert_whole(out)
    left = files_in(out)
    assert {"cases.csv", "cases.json", "aggregates.csv", "aggregates.json", "report.md"} <= set(
        left
    )
    assert "paths-defaults.png" not in left and "histograms.png" not in left
    manifest = json.loads((out / MANIFEST).read_text())
    assert set(manifest["missing"]) == {"paths-defaults.png", "histograms.png"}


def test_a_failing_write_in_process_is_one_line_and_listed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # ENOSPC simulated at the one place every result file goes through: its rename.
    import errno

    from posectl.record import outdir

    real = outdir.commit

    def full(temp: Path, path: Path, *, sync: bool = True) -> None:
        if path.name == "trace.csv":
            temp.unlink()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(temp))
        real(temp, path, sync=sync)

    monkeypatch.setattr(outdir, "commit", full)
    out = tmp_path / "run"
    status, _, err = run_cli(["run", *KINEMATIC, "--quiet", "--out", str(out)], capsys)
    assert status == 2
    assert one_error(err).startswith(
        f"posectl: error: cannot write {str(out / 'trace.csv')!r}: disk full"
    )
    assert_whole(out)
    assert set(files_in(out)) == {"summary.json", "plot.png", MANIFEST}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["missing_files"] == {"trace.csv": "disk full (no space left on device)"}


# -- re-using a results folder --------------------------------------------------


def test_an_earlier_run_is_refused_and_overwrite_clears_only_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["run", *KINEMATIC, "--quiet", "--animate", "--out", str(out)]) == 0
    capsys.readouterr()
    summary_before = digest(out / "summary.json")
    status, _, err = run_cli(["run", *KINEMATIC, "--goal", "-1,2,0", "--out", str(out)], capsys)
    assert status == 2
    assert "holds an earlier posectl run result" in one_error(err)
    assert "give --overwrite" in err
    assert digest(out / "summary.json") == summary_before
    status, _, err = run_cli(
        ["run", *KINEMATIC, "--goal", "-1,2,0", "--quiet", "--overwrite", "--out", str(out)],
        capsys,
    )
    assert status == 0, err
    # the old run's animation (another goal) is gone, not left beside the new results
    assert set(files_in(out)) == {"summary.json", "trace.csv", "plot.png", MANIFEST}
    assert json.loads((out / "summary.json").read_text())["goal"]["x"] == -1.0


def test_a_folder_with_other_files_is_refused_even_with_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    for extra in ([], ["--overwrite"]):
        status, _, err = run_cli(["run", *KINEMATIC, "--out", str(out), *extra], capsys)
        assert status == 2
        assert "holds other files than a posectl result (notes.txt)" in one_error(err)
    assert files_in(out) == {"notes.txt": 9}


def test_an_earlier_bench_is_replaced_whole_with_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench"
    args = ["bench", *KINEMATIC, "--jobs", "1", "--quiet", "--out", str(out)]
    assert main([*args, "--suite", "random:3:0", "--setting", "ik", "--traces"]) == 0
    first = set(files_in(out))
    assert "paths-ik.png" in first and any(name.startswith("runs/ik/") for name in first)
    status, _, err = run_cli([*args, "--suite", "random:2:0"], capsys)
    assert status == 2 and "holds an earlier posectl bench result" in one_error(err)
    assert main([*args, "--suite", "random:2:0", "--overwrite"]) == 0
    left = set(files_in(out))
    # the previous bench's figures, settings and traces are gone
    assert not any("ik" in name for name in left) and not (out / "runs").exists()
    assert "paths-defaults.png" in left and "settings/defaults.toml" in left


def test_two_commands_cannot_use_one_folder_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    first = subprocess.Popen(
        [*POSECTL, "run", *KINEMATIC, "--goal", "8,4,-90", "--realtime", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert first.stderr is not None
    try:
        line = first.stderr.readline()  # the first progress line: the run holds the folder
        assert line.startswith("posectl: kinematic t "), line
        status, _, err = run_cli(["run", *KINEMATIC, "--out", str(out)], capsys)
        assert status == 2
        assert one_error(err) == (
            f"posectl: error: --out {str(out)!r}: in use by another posectl command "
            f"(pid {first.pid}); wait for it to finish or choose another folder"
        )
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=30)
    assert first.returncode == 130
    assert json.loads((out / "summary.json").read_text())["reason"] == "interrupted"
    assert not (out / LOCK).exists()


def test_a_lock_left_by_a_killed_command_does_not_block(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK).write_text("999999\n")  # the holder was killed: its flock went with it
    with OutputFolder.claim(out, kind="run") as folder:
        assert folder.folder == out
    assert not (out / LOCK).exists()


# -- a killed bench -------------------------------------------------------------


def _descendants(pid: int) -> list[int]:
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents.setdefault(int(stat.rsplit(")", 1)[1].split()[1]), []).append(int(entry))
    found, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        found += children
        todo += children
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the workers")
@pytest.mark.parametrize(
    ("command", "first"),
    [
        (["bench", "--backend", "mujoco", "--suite", "random:40:0"], "posectl bench: 1/40 runs"),
        (["sweep", "--backend", "mujoco", "--grid", "k1=0.3:0.6:4", "--suite", "random:40:0"],
         "posectl sweep: "),
    ],
)  # fmt: skip
def test_no_worker_outlives_a_killed_command(
    tmp_path: Path, command: list[str], first: str
) -> None:
    killed = subprocess.Popen(
        [*POSECTL, *command, "--jobs", "2", "--out", str(tmp_path / "out")],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert killed.stderr is not None
    try:
        line = killed.stderr.readline()  # the first result in: the workers are running
        assert line.startswith(first), line
        # resource tracker, forkserver and its two workers
        helpers = _descendants(killed.pid)
        assert len(helpers) >= 3, helpers
    finally:
        killed.kill()
        killed.wait()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(_alive(pid) for pid in helpers):
        time.sleep(0.05)
    assert [pid for pid in helpers if _alive(pid)] == []


def test_jobs_are_capped_at_the_cpus_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from posectl.evaluate.runs import available_cores

    out = tmp_path / "bench"
    status, _, err = run_cli(
        ["bench", *KINEMATIC, "--suite", "random:4:0", "--jobs", "1000", "--out", str(out)],
        capsys,
    )
    assert status == 0, err
    cores = available_cores()
    assert (
        f"posectl: note: --jobs 1000: capped at {cores}, the number of CPUs this process may use"
        in err
    )
    jobs = json.loads((out / "aggregates.json").read_text())["jobs"]
    assert jobs <= cores


# -- damaged run folders and -o ---------------------------------------------------


def _cut_mid_row(folder: Path) -> str:
    text = (folder / "trace.csv").read_text()
    (folder / "trace.csv").write_text(text[: len(text) // 2])
    lines = text[: len(text) // 2].count("\n") + 1
    return f"trace.csv' line {lines}: "


def _nan(folder: Path) -> str:
    lines = (folder / "trace.csv").read_text().splitlines(keepends=True)
    cells = lines[5].split(",")
    cells[1] = "nan"
    lines[5] = ",".join(cells)
    (folder / "trace.csv").write_text("".join(lines))
    return "trace.csv' line 6: x = 'nan' is not finite"


def _summary_list(folder: Path) -> str:
    (folder / "summary.json").write_text("[1,2]\n")
    return "summary.json': expected a JSON object of run results, found list"


def _summary_goal(folder: Path) -> str:
    summary = json.loads((folder / "summary.json").read_text())
    summary["goal"] = {"x": "far"}
    (folder / "summary.json").write_text(json.dumps(summary))
    return "summary.json': 'goal' must be {x, y, yaw_deg} with finite numbers"


def _bad_mode(folder: Path) -> str:
    text = (folder / "trace.csv").read_text().replace(",translate", ",transl", 1)
    (folder / "trace.csv").write_text(text)
    return "trace.csv' line 2: mode 'transl' is not one of"


@pytest.mark.parametrize("damage", [_cut_mid_row, _nan, _summary_list, _summary_goal, _bad_mode])
@pytest.mark.parametrize("command", ["plot", "animate"])
def test_a_damaged_run_folder_is_one_line_naming_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], saved_run: Path, damage: object,
    command: str,
) -> None:  # fmt: skip
    folder = copy_of(saved_run, tmp_path)
    expected = damage(folder)  # type: ignore[operator]
    before = files_in(folder)
    status, stdout, err = run_cli([command, str(folder)], capsys)
    assert status == 2 and stdout == ""
    assert expected in one_error(err)
    assert files_in(folder) == before  # nothing written, nothing removed


@pytest.mark.parametrize(
    ("output", "expected"),
    [
        ("/nonexistent/dir/x.png", "--output '/nonexistent/dir/x.png': no such folder"),
        ("out.xyz", "--output 'out.xyz': '.xyz' is not an image format; expected one of"),
        ("noext", "--output 'noext': no suffix is not an image format"),
    ],
)
def test_plot_output_is_checked_before_drawing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], saved_run: Path, output: str,
    expected: str, monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    status, _, err = run_cli(["plot", str(saved_run), "-o", output], capsys)
    assert status == 2
    assert expected in one_error(err)
    assert list(tmp_path.iterdir()) == []


def test_plot_into_a_folder_writes_plot_png_inside(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], saved_run: Path
) -> None:
    folder = copy_of(saved_run, tmp_path)
    (folder / "plot.png").unlink()
    status, stdout, _ = run_cli(["plot", str(folder), "-o", str(folder)], capsys)
    assert status == 0
    assert stdout.strip() == f"posectl: wrote {folder / 'plot.png'}"
    assert (folder / "plot.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "copy.png").exists()
    assert "plot.png" in json.loads((folder / MANIFEST).read_text())["files"]


# -- extreme values ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--goal", "1e308,0,0"], "--goal '1e308,0,0': x = 1e+308 is out of range; expected"),
        (["--goal", "1e20,0,0"], "--goal '1e20,0,0': x = 1e+20 is out of range"),
        (["--start", "0,-2e6,0"], "--start '0,-2e6,0': y = -2e+06 is out of range"),
        (["--k1", "1e308", "--k2", "1e308"], "--k1 '1e308': out of range; expected a finite "
         "number > 0 and <= 1e+06"),
        (["--time-limit", "1e9"], "--time-limit '1e9': out of range"),
    ],
)  # fmt: skip
def test_extreme_values_are_refused_with_the_allowed_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    out = tmp_path / "run"
    status, _, err = run_cli(["run", *KINEMATIC, *args, "--out", str(out)], capsys)
    assert status == 2
    assert expected in one_error(err)
    assert not out.exists()


def test_values_at_the_bounds_run_without_a_library_warning(tmp_path: Path) -> None:
    # the largest gains, and a goal at the coordinate bound: posectl's own warnings only
    result = subprocess.run(
        [*POSECTL, "run", *KINEMATIC, "--k1", "1e6", "--k2", "1e6", "--k3", "1e6",
         "--start", "1e6,-1e6,0", "--goal", "-1e6,1e6,45", "--time-limit", "2",
         "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONWARNINGS": "always"},
    )  # fmt: skip
    assert result.returncode == 1, result.stderr  # not reached: diverged or timeout
    lines = [line for line in result.stderr.splitlines() if line]
    progress = "posectl: kinematic t "  # the plain progress line of a non-terminal stderr
    assert lines and all(line.startswith(("posectl: warning:", progress)) for line in lines)
    assert (tmp_path / "run" / "plot.png").stat().st_size > 0


def test_a_tolerance_below_the_resolution_is_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run_cli(
        ["run", *KINEMATIC, "--e-tol", "1e-9", "--out", str(tmp_path / "a")], capsys
    )
    assert status == 1
    assert (
        "posectl: warning: e_tol = 1e-09 m is below what the kinematic backend resolves "
        "(about 1e-07 m, measured)" in err
    )


def test_a_tolerance_beyond_the_distance_is_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run_cli(
        ["run", *KINEMATIC, "--e-tol", "100", "--out", str(tmp_path / "a")], capsys
    )
    assert status == 0
    assert (
        "posectl: warning: e_tol = 100 m is not smaller than the distance to the goal (2.24 m)"
        in err
    )
    status, _, err = run_cli(
        ["run", *KINEMATIC, "--e-tol", "100", "--strict", "--out", str(tmp_path / "b")], capsys
    )
    assert status == 2 and "refused (--strict)" in one_error(err)


# -- an animation encoder that is missing or fails ---------------------------------


def test_a_missing_encoder_writes_the_gif_only(
    tmp_path: Path, saved_run: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    folder = copy_of(saved_run, tmp_path)
    mp4_before = digest(folder / "animation.mp4")
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", "/nonexistent")
    status, stdout, err = run_cli(["animate", str(folder), "--format", "both"], capsys)
    assert status == 0, err
    assert "no MP4 encoder found" in err
    assert f"wrote {folder / 'animation.gif'}" in stdout
    assert (folder / "animation.gif").read_bytes()[:6] == b"GIF89a"
    assert (folder / "animation.gif").read_bytes()[-1:] == b";"  # complete
    assert digest(folder / "animation.mp4") == mp4_before
    assert_whole(folder)


def test_a_failing_encoder_keeps_the_gif_and_the_earlier_mp4(
    tmp_path: Path, saved_run: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    folder = copy_of(saved_run, tmp_path)
    mp4_before = digest(folder / "animation.mp4")
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", shutil.which("false") or "/bin/false")
    status, stdout, err = run_cli(["animate", str(folder), "--format", "both"], capsys)
    assert status == 2
    line = one_error(err)
    assert f"cannot write {str(folder / 'animation.mp4')!r}" in line
    assert "animation.gif" in line  # listed as written
    assert f"wrote {folder / 'animation.gif'}" in stdout
    assert (folder / "animation.gif").read_bytes()[-1:] == b";"
    assert digest(folder / "animation.mp4") == mp4_before
    assert_whole(folder)


# -- plain text --------------------------------------------------------------------


def test_emoji_codes_in_user_text_are_printed_as_typed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / ":smile:"
    status, stdout, _ = run_cli(["run", *KINEMATIC, "--out", str(out)], capsys)
    assert status == 0 and f"results          {out}" in stdout
    status, _, err = run_cli(["bench", "--suite", "random:-1:0"], capsys)
    assert status == 2 and "'random:-1:0'" in one_error(err)
    cases = tmp_path / "cases.csv"
    cases.write_text(
        "name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg\n:warning:,0,0,0,3,0,0\n"
    )
    status, stdout, _ = run_cli(
        ["bench", *KINEMATIC, "--cases", str(cases), "--time-limit", "1", "--no-plots",
         "--out", str(tmp_path / "bench")],
        capsys,
    )  # fmt: skip
    assert status == 1 and "not reached: :warning: (timeout)" in stdout
    assert "⚠" not in stdout and "😄" not in stdout


def test_case_names_stay_apart_after_making_them_folder_safe(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = tmp_path / "cases.csv"
    cases.write_text(
        "name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg\n"
        "a/b,0,0,0,1,0,0\na_b,0,0,0,-1,0,0\n"
    )
    out = tmp_path / "bench"
    status, _, err = run_cli(
        ["bench", *KINEMATIC, "--cases", str(cases), "--traces", "--quiet", "--out", str(out)],
        capsys,
    )
    assert status == 0, err
    goals = {
        folder.name: json.loads((folder / "summary.json").read_text())["goal"]["x"]
        for folder in (out / "runs" / "defaults").iterdir()
    }
    assert goals == {"a_b": 1.0, "a_b-2": -1.0}


def test_an_empty_out_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for command in (["run", *KINEMATIC], ["bench", *KINEMATIC]):
        status, _, err = run_cli([*command, "--out", ""], capsys)
        assert status == 2
        assert one_error(err) == "posectl: error: --out '': empty; expected a folder path"
    assert list(tmp_path.iterdir()) == []


# -- small truths -------------------------------------------------------------------


def test_a_toml_file_with_a_byte_order_mark_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bom.toml"
    config.write_bytes(b"\xef\xbb\xbf[control]\nk1 = 0.4\n")
    status, stdout, err = run_cli(["config", "--config", str(config)], capsys)
    assert status == 0, err
    assert "\nk1 = 0.4 " in stdout


def test_options_the_backend_does_not_use_are_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run_cli(
        ["run", *KINEMATIC, "--goal-object", "/Goal", "--out", str(tmp_path / "a")], capsys
    )
    assert status == 0
    assert (
        "posectl: warning: --goal-object is only used on the coppeliasim backend; ignored on "
        "kinematic" in err
    )
    status, _, err = run_cli(
        ["bench", *KINEMATIC, "--setting", "run.goal=[1,2,3]", "--out", str(tmp_path / "b")],
        capsys,
    )
    assert status == 2
    assert one_error(err) == (
        "posectl: error: --setting 'run.goal=[1,2,3]': [run] goal is set by each case of the "
        "suite, so it would do nothing; give the cases with --cases FILE instead"
    )
    assert not (tmp_path / "b").exists()


# -- bounded work -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--time-limit", "1e6"], "time limit 1e+06 s at a control period of 0.05 s is "
         "20,000,000 control steps, more than the 1,000,000 allowed ([run] max_steps); "
         "shorten --time-limit, lengthen the period, or give --max-steps 20000000"),
        (["--config", "DT"], "time limit 120 s at a control period of 1e-06 s is "
         "120,000,000 control steps"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("command", ["run", "bench"])
def test_a_run_longer_than_the_step_cap_is_refused_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], expected: str,
    command: str,
) -> None:  # fmt: skip
    dt = tmp_path / "dt.toml"
    dt.write_text("[kinematic]\ndt = 1e-6\n")
    args = [str(dt) if arg == "DT" else arg for arg in args]
    out = tmp_path / "out"
    status, _, err = run_cli([command, *KINEMATIC, *args, "--out", str(out)], capsys)
    assert status == 2
    assert expected in one_error(err)
    assert not out.exists()


def test_max_steps_lets_a_long_run_go(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dt = tmp_path / "dt.toml"
    dt.write_text("[kinematic]\ndt = 1e-4\n")
    out = tmp_path / "run"
    args = ["run", *KINEMATIC, "--config", str(dt), "--time-limit", "200", "--quiet"]
    status, _, err = run_cli([*args, "--out", str(out)], capsys)
    assert status == 2 and "give --max-steps 2000000" in one_error(err)
    status, _, err = run_cli([*args, "--max-steps", "2000000", "--out", str(out)], capsys)
    assert status == 0, err
    assert json.loads((out / "summary.json").read_text())["steps"] > 100_000


def test_a_run_folder_from_before_manifests_counts_as_an_earlier_result(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], saved_run: Path
) -> None:
    folder = copy_of(saved_run, tmp_path)
    (folder / MANIFEST).unlink()
    status, _, err = run_cli(["run", *KINEMATIC, "--out", str(folder)], capsys)
    assert status == 2 and "holds an earlier posectl run result" in one_error(err)
    assert main(["run", *KINEMATIC, "--quiet", "--overwrite", "--out", str(folder)]) == 0
    assert set(files_in(folder)) == {"summary.json", "trace.csv", "plot.png", MANIFEST}


@pytest.mark.parametrize(
    ("stop", "said"), [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated (SIGTERM)")]
)
def test_an_interrupted_bench_lists_the_traces_it_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], stop: signal.Signals, said: str
) -> None:
    out = tmp_path / "bench"
    bench = subprocess.Popen(
        [*POSECTL, "bench", "--backend", "mujoco", "--suite", "random:40:0", "--jobs", "1",
         "--traces", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert bench.stderr is not None
    line = bench.stderr.readline()
    assert line.startswith("posectl bench: 1/40 runs"), line
    bench.send_signal(stop)
    _, err = bench.communicate(timeout=60)
    assert bench.returncode == 130, err
    assert "Traceback" not in err and f"posectl: {said}" in err
    kept = {name for name in files_in(out) if name.startswith("runs/")}
    assert kept and kept <= set(json.loads((out / MANIFEST).read_text())["files"])
    assert_whole(out)
    # what it kept is an earlier result: replaced with --overwrite, refused without
    args = ["bench", *KINEMATIC, "--suite", "random:2:0", "--quiet", "--out", str(out)]
    status, _, err = run_cli(args, capsys)
    assert status == 2 and "holds an earlier posectl bench result" in one_error(err)
    assert main([*args, "--overwrite"]) == 0
    assert not (out / "runs").exists()


def test_overwrite_keeps_the_earlier_result_when_the_run_cannot_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], saved_run: Path
) -> None:
    folder = copy_of(saved_run, tmp_path)
    before = {name: digest(folder / name) for name in files_in(folder) if name != MANIFEST}
    status, _, err = run_cli(
        ["run", "--backend", "coppeliasim", "--port", "1", "--connect-timeout", "0.2",
         "--overwrite", "--out", str(folder)],
        capsys,
    )  # fmt: skip
    assert status == 2, err
    one_error(err)
    assert {name: digest(folder / name) for name in before} == before
    status, _, err = run_cli(["run", *KINEMATIC, "--out", str(folder)], capsys)
    assert status == 2 and "holds an earlier posectl run result" in one_error(err)


def test_a_long_run_streams_its_trace_and_keeps_a_thinned_copy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 2 ms steps: ~5 800 rows, two chunks; a small KEEP makes the copy in memory thin
    from posectl import load_config
    from posectl.jobs import run, run_to_folder
    from posectl.record import spool

    monkeypatch.setattr(spool, "KEEP", 1000)
    config = load_config(overrides={"run": {"backend": "kinematic"}, "kinematic": {"dt": 0.002}})
    job = run_to_folder(config, tmp_path / "run")
    plain = run(config)  # the same run, its trace kept whole in memory
    plain.trace.write_csv(tmp_path / "plain.csv")
    assert job.result.steps == plain.steps > spool.CHUNK
    assert (tmp_path / "run" / "trace.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()
    kept = job.result.trace
    assert len(kept) < len(plain.trace) / 2
    assert kept["t"][-1] == plain.trace["t"][-1]  # the end in full
    assert job.summary.path_length_m == pytest.approx(plain.trace.path_length(), rel=1e-12)
    assert job.summary.max_wheel_speed_rad_s == plain.trace.max_wheel_speed()
    assert (tmp_path / "run" / "plot.png").stat().st_size > 0
    assert_whole(tmp_path / "run")


def test_sigterm_on_a_long_run_keeps_the_streamed_trace(tmp_path: Path) -> None:
    out = tmp_path / "run"
    process = subprocess.Popen(
        [*POSECTL, "run", *KINEMATIC, "--goal", "100000,0,0", "--time-limit", "50000",
         "--max-steps", "1000001", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert process.stderr is not None
    # Progress lines (one every 5 s) until the run is past the first chunk of the spooled
    # trace (4096 rows of 50 ms: 204.8 s simulated), however slow the machine is today.
    simulated = 0.0
    while simulated <= 4200 * 0.05:
        line = process.stderr.readline()
        assert line.startswith("posectl: kinematic t "), line
        simulated = float(line.split()[3].split("/")[0])
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "posectl: terminated (SIGTERM); wheels stopped" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["detail"] == "terminated (SIGTERM)"
    rows = (out / "trace.csv").read_text().count("\n") - 1
    assert summary["steps"] <= rows <= summary["steps"] + 1  # every step recorded
    assert rows > 4096  # more than one chunk
    assert_whole(out)
