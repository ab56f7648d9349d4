"""What the command line says when something is wrong: file errors in words, output checked
before the work, a closed pipe ends quietly, empty file names refused, angles outside the
joint limits warned about (and a motion outside them refused)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arm5_pin.cli import EXIT_BROKEN_PIPE, main
from arm5_pin.cli._common import describe_os_error

ROOT = Path(__file__).parents[2]
Q_OK = ["0.5", "1.0", "-0.5", "0.2", "0.0"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = int(exc.code)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    """A plain file, where a command expects a folder."""
    path = tmp_path / "a_file"
    path.write_text("not a folder\n")
    return path


# -- write errors in words -------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["urdf", "-o", "{file}/arm5.urdf"],
        ["firmware-config", "-o", "{file}/config.h"],
        ["plan", "--from", *Q_OK, "--to", "0.6", "1.1", "-0.4", "0.3", "0.1", "--out", "{file}"],
        ["plan", "--from", *Q_OK, "--to", "0.6", "1.1", "-0.4", "0.3", "0.1", "--out", "{file}/deeper"],
        ["paper", "equations", "--out", "{file}"],
        ["animate", "--from", *Q_OK, "--to", *Q_OK, "--out", "{file}/motion.html"],
        ["view", "--png", "{file}/arm.png", "--exit-after", "0"],
        ["demo", "--out", "{file}"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_write_errors_say_what_failed_in_words(
    capsys: pytest.CaptureFixture[str], a_file: Path, argv: list[str]
) -> None:
    code, out, err = run(capsys, *(a.replace("{file}", str(a_file)) for a in argv))
    assert code == 2
    assert out == ""
    line = err.strip()
    assert len(err.strip().splitlines()) == 1, err
    assert "Errno" not in line and "Traceback" not in line
    assert "cannot" in line and str(a_file) in line
    assert "is a file, not a folder" in line


def test_a_folder_is_no_output_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "urdf", "-o", str(tmp_path))
    assert code == 2
    assert err.strip() == f"arm5 urdf: error: --output: cannot write {str(tmp_path)!r}: it is a folder, not a file"


def test_unexpected_os_errors_are_described_in_words(tmp_path: Path) -> None:
    with pytest.raises(OSError) as info:
        os.mkdir(tmp_path)  # a real FileExistsError: "[Errno 17] File exists: ..."
    assert info.value.errno == errno.EEXIST and "Errno" in str(info.value)
    expected = f"file operation on {str(tmp_path)!r} failed: a file of that name is in the way"
    assert describe_os_error(info.value) == expected


def test_paper_workspace_checks_its_output_before_sampling(capsys: pytest.CaptureFixture[str]) -> None:
    start = time.perf_counter()
    code, out, err = run(capsys, "paper", "workspace", "--out", "/proc/arm5-cannot-be-here")
    took = time.perf_counter() - start
    assert code == 2
    assert "sampling" not in err  # failed before the 200,000 configurations
    assert err.strip() == (
        "arm5 paper: error: --out: cannot use '/proc/arm5-cannot-be-here' as the output folder: "
        "no folder can be created there"
    )
    assert took < 2.0, took


@pytest.mark.parametrize("what", ["equations", "table2", "conclusions", "figure4", "workspace"])
def test_every_paper_command_checks_out_first(capsys: pytest.CaptureFixture[str], a_file: Path, what: str) -> None:
    code, out, err = run(capsys, "paper", what, "--out", str(a_file))
    assert code == 2 and out == ""
    assert "fitting" not in err and "sampling" not in err
    assert "as the output folder: it is a file, not a folder" in err


# -- a closed pipe -----------------------------------------------------------------------------


def test_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    """`arm5 plan ... | head` (here: a reader that has gone before anything is written)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    argv = [sys.executable, "-m", "arm5_pin.cli", "plan", "--from", *Q_OK, "--to", "1", "1", "1", "1", "1"]
    proc = subprocess.Popen(
        [*argv, "--out", str(tmp_path), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    proc.stdout.close()  # the reader is gone: every write to stdout fails with EPIPE
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_BROKEN_PIPE == 141
    assert "[3/3] wrote" in err  # the command ran
    assert "Broken pipe" not in err and "error" not in err and "Exception" not in err, err


# -- empty file names ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["fk", *Q_OK, "--params", ""], "--params"),
        (["check", "--params", "  "], "--params"),
        (["plan", "--from", *Q_OK, "--to", *Q_OK, "--out", ""], "--out"),
        (["urdf", "-o", ""], "--output"),
        (["animate", "", "--out", "x.html"], "CSV"),
    ],
)
def test_empty_file_names_are_errors(capsys: pytest.CaptureFixture[str], argv: list[str], flag: str) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.strip() == f"arm5 {argv[0]}: error: {flag}: an empty file name; give a path or leave the option out"


# -- joint limits ----------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["fk", "jacobian"])
def test_angles_outside_the_limits_are_warned_about(capsys: pytest.CaptureFixture[str], command: str) -> None:
    code, out, err = run(capsys, command, "9", "1", "-0.5", "0.2", "0")
    assert code == 0 and out  # the kinematics still answer
    assert err.startswith("warning: q: joint1 = 9 rad (515.66 deg) is outside its range [0, 3.142] rad")
    code, out, err = run(capsys, command, *Q_OK)
    assert code == 0 and err == ""


def test_velocity_warns_too(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "velocity", "0", "1", "4", "0.2", "0", "--qd", "0.1", "0", "0", "0", "0")
    assert code == 0
    assert "warning: q: joint1 = 0 rad" not in err and "warning: q: joint3 = 4 rad" in err


def test_view_warns_about_angles_outside_the_limits(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "view", "0.5", "1", "-0.5", "0.2", "7", "--exit-after", "0")
    assert code == 0 and out.startswith("http://127.0.0.1:")
    assert "warning: q: joint5 = 7 rad" in err


def test_animate_refuses_a_csv_outside_the_limits(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    csv = tmp_path / "far.csv"
    csv.write_text("t,joint1,joint2,joint3,joint4,joint5\n0,0.5,1,0,0,0\n0.5,9,1,0,0,0\n1,0.5,1,0,0,0\n")
    html = tmp_path / "far.html"
    code, out, err = run(capsys, "animate", str(csv), "--out", str(html))
    assert code == 2 and out == ""
    assert err.strip() == (
        f"arm5 animate: error: {csv}: joint1 = 9 rad at sample 2 is outside its range [0, 3.142] rad "
        "(1 of 3 samples outside); the arm cannot follow this motion"
    )
    assert not html.exists()
