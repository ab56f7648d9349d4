"""The README says what the package does: its examples run and do what their comments say, its
layout tree and tour name the real modules, its commands parse, and its numbers are measured."""

from __future__ import annotations

import importlib
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

import arm5_pin
from arm5_pin import Arm, ArmParams, paper
from arm5_pin.cli import build_parser, demo, main
from arm5_pin.kinematics.crosscheck import cross_validate
from arm5_pin.kinematics.dh import paper_jacobian
from arm5_pin.trajectory import CubicProfile, QuinticProfile, compute_metrics

ROOT = Path(__file__).parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)
SH_BLOCKS = re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def section(title: str) -> str:
    """The text of the ``## title`` section, up to the next ``## `` heading."""
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 3)
    return README[start : end if end > 0 else None]


# -- the examples ------------------------------------------------------------------------------


def test_readme_has_examples() -> None:
    assert BLOCKS


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_example_runs(code: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - the README's own examples


def test_the_ten_lines_do_what_their_comments_say(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code = BLOCKS[0]
    assert "## The library in ten lines" in README and "solve_ik" in code
    assert len([line for line in code.splitlines() if line.strip()]) <= 12
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102
    arm, q, T, r, traj, t, Q = (ns[k] for k in ("arm", "q", "T", "r", "traj", "t", "Q"))
    assert arm.params == ArmParams.default()
    assert T.shape == (4, 4) and np.allclose(T, arm.fk(q))  # pose of tool0 (m)
    qd = np.radians([20] * 5)
    twist = paper_jacobian(q) @ qd  # Eq. 11 with the paper's Jacobian
    np.testing.assert_allclose(np.r_[ns["v"], ns["w"]], twist, atol=1e-14)
    assert r.success and r.position_error <= 1e-6 and arm.within_limits(r.q)
    np.testing.assert_allclose(arm.fk(r.q), T, atol=1e-6)
    m = traj.metrics()  # within speed/acceleration limits
    assert m.within(arm.velocity_limit, arm.acceleration_limit)
    np.testing.assert_allclose(np.diff(t[:-1]), 1 / 50.0, atol=1e-12)  # 50 Hz, and the end point
    assert 0 < t[-1] - t[-2] <= 1 / 50.0
    assert t[-1] == pytest.approx(traj.duration) and Q.shape == (len(t), 5)
    np.testing.assert_allclose(Q[-1], r.q, atol=1e-12)


# -- the layout and the tour ------------------------------------------------------------------


def _tree() -> list[str]:
    block = re.search(r"```\nsrc/arm5_pin/\n(.*?)```", section("A tour"), flags=re.S)
    assert block, "the layout tree"
    return [line.split()[0] for line in block[1].splitlines() if line.startswith("  ") and line.split()]


def test_the_tree_shows_every_subpackage_and_only_those() -> None:
    package = Path(arm5_pin.__file__).parent
    named = _tree()
    folders = {n.rstrip("/") for n in named if n.endswith("/")}
    subpackages = {p.parent.name for p in package.glob("*/__init__.py")}
    assert subpackages <= folders, f"missing from the tree: {subpackages - folders}"
    for name in folders:
        assert (package / name).is_dir(), name
    assert {"description", "kinematics", "ik", "motion", "trajectory", "viz", "hardware", "paper", "cli"} <= folders
    tour = section("A tour")
    for f in ("exceptions.py", "_validate.py"):
        assert f in tour and (package / f).is_file()


def test_the_tour_names_real_modules() -> None:
    rows = [line for line in section("A tour").splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) >= 8
    names = [n for row in rows for n in re.findall(r"`([a-z_.]+)`", row.split("|")[2])]
    assert "paper.conclusions" in names and "viz.render" in names and "ik.solve" in names
    for name in names:
        importlib.import_module(f"arm5_pin.{name}")


def test_the_paths_it_names_exist() -> None:
    paths = set(re.findall(r"`((?:src|tests|docs|notebooks|benchmarks|firmware|scripts|urdf)/[^`\s]*)`", README))
    paths |= set(re.findall(r"\]\(((?:docs)/[^)#]+)\)", README))
    assert len(paths) >= 10
    missing = [p for p in sorted(paths) if not (ROOT / p).exists()]
    assert not missing, missing


# -- the commands ------------------------------------------------------------------------------


def _command_lines() -> list[str]:
    lines = []
    for block in SH_BLOCKS:
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("arm5 "):
                lines.append(line)
    return lines


def _concrete(line: str) -> list[str]:
    """The command line with ``[optional]`` groups dropped and the first of ``a|b`` taken."""
    line = re.sub(r"\[[^\]]*\]", "", line)
    return [tok.split("|")[0] for tok in shlex.split(line)[1:]]


def test_there_are_commands() -> None:
    assert len(_command_lines()) >= 15


@pytest.mark.parametrize("line", _command_lines())
def test_every_command_shown_parses(line: str) -> None:
    args = build_parser().parse_args(_concrete(line))  # SystemExit (exit code 2) if not
    assert callable(args.func)


def test_bad_arguments_give_a_one_line_error_and_exit_code_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert "Bad arguments give a one-line error and exit code 2" in README
    with pytest.raises(SystemExit) as exit_:
        main(["fk", "not-a-number"])
    assert exit_.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["fk", "1", "2"]) == 2  # a wrong joint count: the command's own error
    assert capsys.readouterr().err.strip() == "arm5 fk: error: q: expected 5 joint values, got 2"


# -- the numbers -------------------------------------------------------------------------------


def test_make_demo_has_the_steps_it_lists() -> None:
    steps = re.findall(r"^(\d)\. ", section("What `make demo` does"), flags=re.M)
    assert [int(s) for s in steps] == list(range(1, demo.STEPS + 1))


def test_the_cross_validation_numbers() -> None:
    said = re.search(r"\((\d+) comparisons, all within (1e-\d+)\)", README)
    report = cross_validate(Arm.default(), samples=1000)
    assert said and len(report.comparisons) == int(said[1]) and report.success
    assert max(c.tolerance for c in report.comparisons) == float(said[2])
    # "Every comparison agrees to about 1e-15 (finite differences: 2e-11)"
    assert "about 1e-15 (finite differences: 2e-11)" in README
    fd = [c.error for c in report.comparisons if "central differences" in c.name]
    rest = [c.error for c in report.comparisons if "central differences" not in c.name]
    assert len(fd) == 1 and 1e-12 < fd[0] < 5e-11 and max(rest) < 1e-14


def test_the_default_limits() -> None:
    said = re.search(
        r"Default limits \(180-degree\s+hobby servos\):\s+(.*?);\s+([\d.]+) rad/s;\s+([\d.]+) rad/s\^2", README, re.S
    )
    assert said
    ranges = [tuple(map(float, m)) for m in re.findall(r"\[(-?\d+), (-?\d+)\]", said[1])]
    joints = ArmParams.default().joints
    assert ranges == [(round(math.degrees(j.limits.lower)), round(math.degrees(j.limits.upper))) for j in joints]
    assert all(j.limits.velocity == float(said[2]) and j.limits.acceleration == float(said[3]) for j in joints)


def test_the_firmware_pin_table() -> None:
    rows = re.findall(
        r"^\| (joint\d) [^|]*\| D(\d+) \| [^|]*\| (-?\d+) \.\. (-?\d+) \| (\d+) \.\. (\d+) \|$", README, re.M
    )
    joints = ArmParams.default().joints
    assert len(rows) == len(joints)
    for (name, pin, lo, hi, p0, p1), j in zip(rows, joints, strict=True):
        assert name == j.name and int(pin) == j.servo.pin
        assert (int(lo), int(hi)) == (round(math.degrees(j.limits.lower)), round(math.degrees(j.limits.upper)))
        assert (float(p0), float(p1)) == j.servo.pulse_us


def test_the_paper_numbers() -> None:
    text = section("The paper reproduced")
    angles = [tuple(map(float, m.split(", "))) for m in re.findall(r"\((-?\d+\.\d{3}(?:, -?\d+\.\d{3}){3})\)", text)]
    np.testing.assert_array_equal(np.array(angles), paper.RECOVERED_CASES_DEG[:, :4])
    v = Arm.default().velocity(paper.recovered_cases()[0], np.full(5, math.radians(20))).linear
    said = re.search(r"case 1 moves at\s+\((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\) m/s", text)
    assert said and np.array_equal(np.round(v, 4), np.array(said.groups(), dtype=float))
    # "a 25 % higher peak velocity (15/8 against 3/2 of (qf - q0) / tf)"
    q0, qf, tf = np.zeros(5), np.full(5, 1.0), 2.0
    cubic, quintic = compute_metrics(CubicProfile(q0, qf, tf)), compute_metrics(QuinticProfile(q0, qf, tf))
    np.testing.assert_allclose(cubic.peak_velocity, 3 / 2 * (qf - q0) / tf, rtol=1e-6)
    np.testing.assert_allclose(quintic.peak_velocity, 15 / 8 * (qf - q0) / tf, rtol=1e-6)
    assert "25 % higher peak velocity" in text


@pytest.mark.slow
def test_the_units_numbers() -> None:
    """ "worst residual 0.81 of the printing precision; the rate fitted from the numbers is 19.98-20.12" """
    text = section("The paper reproduced")
    said = re.search(
        r"worst residual ([\d.]+) of the printing precision; the\s+rate fitted from the numbers is ([\d.]+)-([\d.]+)",
        text,
    )
    assert said
    report = paper.table2(starts=16)
    fitting = next(i for i in report.interpretations if i.interpretation.key == "rate_number")
    assert round(float(fitting.max_ratio.max()), 2) == float(said[1])
    assert (round(min(report.rates), 2), round(max(report.rates), 2)) == (float(said[2]), float(said[3]))


def test_angles_outside_the_range_warn_or_are_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """ "`fk`, `jacobian`, `velocity` and `view` answer with a warning ...; `animate`, `send` and
    `stream` refuse the motion." (view and animate: tests/cli/test_errors.py)"""
    assert "`animate`, `send` and `stream` refuse the motion" in " ".join(README.split())
    far = ["9", "1", "0", "0", "0"]
    assert main(["fk", *far]) == 0 and capsys.readouterr().err.startswith("warning: q: joint1 = 9 rad")
    assert main(["send", "--port", "/dev/null-not-opened", *far]) == 2  # refused before the port is opened
    assert "outside the joint range" in capsys.readouterr().err
    csv = tmp_path / "far.csv"
    csv.write_text("t,joint1,joint2,joint3,joint4,joint5\n0,0.5,1,0,0,0\n0.1,9,1,0,0,0\n")
    assert main(["stream", "--port", "/dev/null-not-opened", str(csv)]) == 2
    assert "outside the joint range" in capsys.readouterr().err


# -- first steps -------------------------------------------------------------------------------


def test_the_numba_cache_folder_is_the_one_the_makefile_and_the_package_use(monkeypatch: pytest.MonkeyPatch) -> None:
    from arm5_pin import _numba

    assert "`~/.cache/arm5-pin/numba`" in README
    makefile = (ROOT / "Makefile").read_text()
    line = next(ln for ln in makefile.splitlines() if ln.startswith("export NUMBA_CACHE_DIR"))
    assert line.endswith("$(or $(XDG_CACHE_HOME),$(HOME)/.cache)/arm5-pin/numba")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert _numba.default_cache_dir() == Path.home() / ".cache/arm5-pin/numba"


def test_the_robots_extra_installs_example_robot_data() -> None:
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert '`pip install "arm5-pin[robots]"`' in README
    assert any(r.startswith("example-robot-data") for r in extras["robots"])
    assert any(r.startswith("example-robot-data") for r in extras["dev"])
    assert any(r.startswith("fast-simplification") for r in extras["viewer"] + extras["dev"])


def test_arm5_init_and_info_are_described() -> None:
    text = section("One description of the arm")
    assert "`arm5 init my_arm.toml`" in text and "`--force`" in text and "arm5 info --arm" in text
