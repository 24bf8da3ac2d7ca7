"""Outputs never destroy what the user had: each data-loss case found by hand, as a test.

Single files are written through the path (symlinks followed, devices and pipes streamed, never
replaced); output directories are owned through a manifest; a killed ``aeroride report`` leaves
the old or the new report complete.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import stat
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import aeroride as ar
from aeroride.cli.main import main
from aeroride.errors import OutputError
from aeroride.io import outputs
from aeroride.io.outputs import MANIFEST, OutputDir, Pending, clean_stale, write_file

pytest.importorskip("matplotlib")
from aeroride import report
from aeroride.report import analysis as report_analysis

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(scope="module")
def res():
    return ar.analyze(ar.load_car(), (), speeds=np.arange(0.0, 201.0, 50.0) / 3.6)


@pytest.fixture
def few_figures(monkeypatch):
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce"])


# --- single files -----------------------------------------------------------------------------


def test_symlink_is_written_through(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_file(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "sub" / "target.json")
    with pytest.raises(OutputError, match="does not exist"):  # a single file makes no folder
        write_file(dangling, "x")
    (tmp_path / "sub").mkdir()
    write_file(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "sub" / "target.json").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "dangling.json",
        "link.json",
        "real.json",
        "sub",
    ]


def test_dev_null_and_fifo_are_streamed_not_replaced(tmp_path):
    write_file("/dev/null", "{}")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_file(fifo, "through the pipe")
    reader.join(10)
    assert got == ["through the pipe"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_cli_json_to_dev_null_keeps_the_device(capsys):
    assert main(["static", "--json", "/dev/null"]) == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_file_mode_is_kept_and_directory_refused(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("old")
    p.chmod(0o640)
    write_file(p, "new")
    assert stat.S_IMODE(p.stat().st_mode) == 0o640 and p.read_text() == "new"
    with pytest.raises(OutputError, match="is a directory"):
        write_file(tmp_path, "x")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.csv"]  # no temporary file left


def test_stale_temporary_files_are_cleaned_but_live_ones_kept(tmp_path):
    dead = tmp_path / ".a.json.aeroride-tmp-dead"
    dead.write_text("partial")
    live = tmp_path / ".a.json.aeroride-tmp-live"
    live.write_text("being written")
    other = tmp_path / ".a.json.tmp-users"
    other.write_text("not ours")
    fd = os.open(live, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # a live writer holds the lock
    try:
        write_file(tmp_path / "a.json", "{}")
    finally:
        os.close(fd)
    assert not dead.exists() and live.exists() and other.exists()


def test_pending_writes_only_after_success(tmp_path):
    """A command that fails after computing its outputs (no RHPI, exit 1) keeps the old file."""
    good = tmp_path / "analysis.json"
    good.write_text("previous good result")
    pending = Pending()
    pending.add(good, "new result")

    def command(ok: bool) -> int:
        if not ok:
            return 1  # exits before writing: the pending file is dropped
        pending.write()
        return 0

    assert command(False) == 1 and good.read_text() == "previous good result"
    assert command(True) == 0 and good.read_text() == "new result"


# --- directories ------------------------------------------------------------------------------


def _thesis(folder: Path) -> dict[str, str]:
    (folder / "data").mkdir(parents=True)
    files = {
        "report.html": "<p>my own page</p>",
        "thesis.tex": "\\chapter{x}",
        "data/laps.csv": "1,2",
    }
    for name, text in files.items():
        (folder / name).write_text(text)
    return files


def _unchanged(folder: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        assert (folder / name).read_text() == text, name


def test_folder_with_a_thesis_is_refused_and_force_never_overwrites(tmp_path, capsys, few_figures):
    folder = tmp_path / "work"
    files = _thesis(folder)
    argv = ["report", "--out", str(folder), "--speeds", "0:100:50", "--circuit", "x=10-90"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert str(folder) in err and "--force" in err and err.count("\n") == 1
    _unchanged(folder, files)
    # --force: the user's report.html is not ours, so the run is refused rather than overwrite it
    assert main([*argv, "--force"]) == 1
    assert "report.html" in capsys.readouterr().err
    _unchanged(folder, files)
    assert sorted(p.name for p in folder.iterdir()) == ["data", "report.html", "thesis.tex"]
    # without the clash, --force adds the report beside the thesis and the data
    (folder / "report.html").rename(folder / "mine.html")
    files["mine.html"] = files.pop("report.html")
    assert main([*argv, "--force"]) == 0
    _unchanged(folder, files)
    assert (folder / "report.html").read_text().endswith("</html>\n")
    # a rerun needs no --force and still leaves the other files alone
    assert main(argv) == 0
    _unchanged(folder, files)


def test_out_dot_never_wipes_the_working_directory(tmp_path, monkeypatch, capsys, few_figures):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("keep me")
    inode = os.stat(tmp_path).st_ino
    argv = ["report", "--out", ".", "--speeds", "0:100:50", "--circuit", "x=10-90"]
    assert main(argv) == 1
    assert main([*argv, "--force"]) == 0
    assert main(argv) == 0  # a previous report here now
    assert (tmp_path / "notes.txt").read_text() == "keep me"
    assert os.stat(tmp_path).st_ino == inode  # the directory itself was never swapped
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        ["notes.txt", MANIFEST, "downforce.png", "downforce.svg", *report.REPORT_FILES]
    )


def test_rerun_removes_only_files_no_longer_written(res, tmp_path, monkeypatch):
    out = tmp_path / "rep"
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce", "axle_rates"])
    report.write_report(res, out)
    (out / "mine.txt").write_text("added by the user")
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce"])
    report.write_report(res, out)
    assert not (out / "axle_rates.png").exists() and (out / "downforce.png").exists()
    assert (out / "mine.txt").read_text() == "added by the user"
    assert json.loads((out / MANIFEST).read_text())["files"] == sorted(
        ["downforce.png", "downforce.svg", *report.REPORT_FILES]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # nothing left beside it


def test_other_commands_output_is_refused_even_with_force(tmp_path):
    with OutputDir(tmp_path / "o", "study") as od:
        od.write("study.json", "{}")
    with pytest.raises(OutputError, match="aeroride study"):
        OutputDir(tmp_path / "o", "report", force=True).check()


def test_failed_build_leaves_the_old_output(tmp_path):
    with OutputDir(tmp_path / "o", "report") as od:
        od.write("a.txt", "old")
    with pytest.raises(KeyboardInterrupt), OutputDir(tmp_path / "o", "report") as od:
        od.write("a.txt", "new")
        raise KeyboardInterrupt
    assert (tmp_path / "o" / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_stale_staging_is_cleaned_only_with_our_marker(tmp_path):
    out = tmp_path / "o"
    with OutputDir(out, "report") as od:
        od.write("a.txt", "1")
    ours = tmp_path / ".o.tmp-dead"
    ours.mkdir()
    (ours / MANIFEST).write_text(json.dumps({"tool": "aeroride", "command": "report", "files": []}))
    foreign = tmp_path / ".o.tmp-mine"
    foreign.mkdir()
    (foreign / "x").write_text("a user's")
    locked = tmp_path / ".o.old-live"
    locked.mkdir()
    (locked / MANIFEST).write_text((ours / MANIFEST).read_text())
    fd = os.open(locked, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        clean_stale(out)
    finally:
        os.close(fd)
    assert not ours.exists() and foreign.exists() and locked.exists()


# --- a real process killed at every stage -----------------------------------------------------


# The real command in a child process, drawing one figure instead of all of them: what is under
# test is the staging and the swap, which do not depend on how many files are staged. Starting
# Python and importing the command costs more than the run itself, so one launcher process (a
# fresh interpreter, started once per module) imports it and then forks one child per run: each
# run is its own process, executing ``main(argv)`` from a state no run has touched, and the test
# kills that process with SIGKILL exactly as it would kill a freshly started one.
_LAUNCHER = r"""
import json, os, sys
import aeroride.report.analysis as r
r.figure_names = lambda res: ['downforce']
from aeroride.cli.main import main
import aeroride.cli.report, aeroride.cli.fullcar  # what the report command's parser imports
for line in sys.stdin:
    argv, pause = json.loads(line)
    pid = os.fork()
    if pid == 0:
        print('aeroride-child', os.getpid(), flush=True)  # before anything it may print
        if pause:
            os.environ[HOOK] = pause
        try:
            code = main(argv)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    print('aeroride-exit', status, flush=True)
""".replace("HOOK", repr(outputs._HOOK))


@pytest.fixture(scope="module")
def launcher():
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}
    env.pop(outputs._HOOK, None)
    proc = subprocess.Popen(
        [sys.executable, "-c", _LAUNCHER],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    yield proc
    assert proc.stdin is not None
    proc.stdin.close()  # the launcher ends when its input does
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:  # a test failed before it killed its child
        proc.kill()
        proc.wait()


def _run_report(launcher, out: Path, speeds: str, stage: str | None = None) -> None:
    """``aeroride report`` in a child process; with ``stage``, SIGKILL it at that stage."""
    argv = ["report", "--out", str(out), "--speeds", speeds, "--circuit", "x=10-90"]
    launcher.stdin.write(json.dumps([argv, None if stage is None else f"{stage}:60"]) + "\n")
    launcher.stdin.flush()
    pid = None
    for line in launcher.stdout:
        word, _, value = line.strip().partition(" ")
        if word == "aeroride-child":
            pid = int(value)
        elif stage is not None and line.strip() == f"aeroride-stage {stage}":
            os.kill(pid, signal.SIGKILL)
        elif word == "aeroride-exit":
            status = int(value)
            break
    else:
        pytest.fail("the launcher process ended")
    if stage is None:
        assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, status
    else:  # killed at the stage, not ended by itself before reaching it
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, (
            f"the report never reached the stage {stage}"
        )


def _speeds_of(out: Path) -> list[float]:
    """The speeds of a complete report; every file present, whole and of the same run."""
    doc = json.loads((out / MANIFEST).read_text())
    for name in doc["files"]:
        assert (out / name).stat().st_size > 0, name
    html = (out / "report.html").read_text()
    assert html.rstrip().endswith("</html>")
    speeds = json.loads((out / "analysis.json").read_text())["speed_kph"]
    rows = (out / "sweep.csv").read_text().splitlines()[1:]
    assert [float(r.split(",")[0]) for r in rows] == speeds  # the JSON and CSV of one run
    assert f"{speeds[0]:.0f}–{speeds[-1]:.0f} km/h" in html
    return speeds


def _leftovers(tmp_path: Path, out: Path) -> list[str]:
    names = [p.name for p in tmp_path.iterdir() if p.name != out.name]
    return names + [p.name for p in out.iterdir() if p.name.startswith(".aeroride-tmp-")]


@pytest.mark.slow(6)
def test_sigkill_at_each_stage_leaves_the_old_or_the_new_report(tmp_path, few_figures, launcher):
    """A report replacing a previous one, killed while building, before and after the swap."""
    out = tmp_path / "rep"
    speeds = np.arange(0.0, 101.0, 50.0) / 3.6
    report.write_report(ar.analyze(ar.load_car(), (), speeds=speeds), out)
    for stage, want in (
        ("staged", [0, 50, 100]),  # the new report half built: the old one is in place
        ("before-swap", [0, 50, 100]),  # the new one complete beside it
        ("after-swap", [0, 50, 100, 150]),  # swapped, the old one not yet removed
    ):
        _run_report(launcher, out, "0:150:50", stage)
        assert _speeds_of(out) == want, stage
    # the next run cleans what the killed ones left and writes a complete report
    _run_report(launcher, out, "0:200:50")
    assert _speeds_of(out) == [0, 50, 100, 150, 200]
    assert _leftovers(tmp_path, out) == []


@pytest.mark.slow
def test_sigkill_while_moving_into_a_shared_directory_is_rolled_forward(
    tmp_path, few_figures, launcher
):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    speeds = np.arange(0.0, 101.0, 50.0) / 3.6
    report.write_report(ar.analyze(ar.load_car(), (), speeds=speeds), out, force=True)
    _run_report(launcher, out, "0:150:50", "moving")  # one file moved in, the others still staged
    owned = json.loads((out / MANIFEST).read_text())["files"]  # the old and the new files
    assert {"report.html", "analysis.json", "sweep.csv", "downforce.png"} <= set(owned)
    for name in owned:
        if (out / name).exists():
            assert (out / name).stat().st_size > 0, name  # every file whole, the old or the new
    assert (out / "report.html").read_text().rstrip().endswith("</html>")
    clean_stale(out)  # what the next run does first
    assert _speeds_of(out) == [0, 50, 100, 150]
    assert _leftovers(tmp_path, out) == []
    assert (out / "notes.txt").read_text() == "mine"


def test_out_symlink_to_a_directory_stays_a_link(tmp_path):
    real = tmp_path / "real"
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    for text in ("first", "second"):
        with OutputDir(link, "report") as od:
            od.write("a.txt", text)
        assert link.is_symlink() and (real / "a.txt").read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_dev_stdout_redirected_to_a_file_is_streamed(tmp_path):
    """``--json /dev/stdout > file``: the shell's file gets the text, it is not replaced."""
    log = tmp_path / "log.json"
    code = "from aeroride.io.outputs import write_file; write_file('/dev/stdout', '{}')"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    with log.open("w") as f:
        inode = os.fstat(f.fileno()).st_ino
        subprocess.run([sys.executable, "-c", code], stdout=f, env=env, check=True)
    assert log.read_text() == "{}" and log.stat().st_ino == inode


def test_single_file_refuses_a_missing_directory(tmp_path):
    """A typo in a --json/--csv path is not a new folder: one line naming the directory."""
    from aeroride.errors import OutputError
    from aeroride.io.outputs import write_file

    target = tmp_path / "no" / "such" / "a.json"
    with pytest.raises(OutputError) as e:
        write_file(target, "{}")
    assert str(tmp_path / "no" / "such") in str(e.value) and "does not exist" in str(e.value)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "no").exists()
    with pytest.raises(OutputError, match="empty output path"):
        write_file("", "{}")


def test_cli_single_file_outputs_refuse_missing_directory_and_empty_path(tmp_path, capsys):
    from aeroride.cli.main import main

    missing = tmp_path / "nodir" / "a.json"
    assert main(["static", "--speeds", "0:100:50 km/h", "--json", str(missing)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0] and str(missing.parent) in err[0]
    assert not missing.parent.exists()
    with pytest.raises(SystemExit) as e:
        main(["static", "--csv", ""])
    assert e.value.code == 2
    assert "--csv: an empty path" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["analyze", "--json", "{dir}"],
        ["analyze", "--json", "{missing}/a.json"],
        ["static", "--csv", "{dir}"],
        ["report", "--out", "{file}"],
        ["rig", "--out", "{file}"],
        ["lap", "--circuit", "Spa", "--out", "{file}"],
        ["lap", "--circuit", "Spa", "--json", "{dir}"],
    ],
)
def test_bad_output_paths_are_refused_when_the_command_line_is_read(tmp_path, argv):
    """The path is checked while parsing, so nothing is computed for an output that would fail."""
    from aeroride.cli.main import build_parser

    (tmp_path / "f.txt").write_text("a user's")
    names = {"dir": tmp_path, "missing": tmp_path / "nodir", "file": tmp_path / "f.txt"}
    argv = [a.format(**names) for a in argv]
    with pytest.raises(OutputError):
        build_parser(argv).parse_args(argv)
    assert (tmp_path / "f.txt").read_text() == "a user's"
