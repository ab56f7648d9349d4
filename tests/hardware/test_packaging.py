"""The firmware sources travel with the package, builds go to a per-user cache, and a missing
toolchain is a typed error that names the Debian packages; the built wheel works from a fresh
virtual environment outside the repository."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from arm5_pin.hardware import emulator
from arm5_pin.hardware.bridge import ServoBridge

ROOT = Path(__file__).resolve().parents[2]


def test_the_package_carries_the_firmware_sources() -> None:
    src = emulator.firmware_sources()
    assert src.parent == Path(emulator.__file__).resolve().parent
    for name in ("Makefile", "arm5_servo/arm5_servo.ino", "arm5_servo/arm5_controller.cpp", "sim/arm5_sim.c"):
        assert (src / name).read_bytes() == (ROOT / "firmware" / name).read_bytes()


def test_the_cache_follows_xdg(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert emulator.cache_root() == tmp_path / "arm5-pin"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert emulator.cache_root() == Path.home() / ".cache/arm5-pin"


def test_sources_are_copied_to_the_cache_keyed_by_content(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    dest = emulator.build_dir()
    assert dest.parent == tmp_path / "arm5-pin" and dest.name.startswith("firmware-")
    assert (dest / "arm5_servo/arm5_controller.h").read_bytes() == (
        ROOT / "firmware/arm5_servo/arm5_controller.h"
    ).read_bytes()
    assert emulator.build_dir() == dest


def test_a_missing_toolchain_names_the_debian_packages(monkeypatch, tmp_path, capsys) -> None:
    bin_dir = tmp_path / "bin"  # a PATH with make and gcc but no AVR toolchain
    bin_dir.mkdir()
    for tool in ("make", "gcc"):
        (bin_dir / tool).symlink_to(shutil.which(tool))
    monkeypatch.setenv("PATH", str(bin_dir))
    with pytest.raises(emulator.ToolchainMissingError) as info:
        emulator.build_for()
    assert info.value.missing == ["avr-gcc", "avr-g++", "avr-objcopy"]
    assert info.value.packages == ["binutils-avr", "gcc-avr"]
    assert "sudo apt-get install binutils-avr gcc-avr" in str(info.value)
    with pytest.raises(emulator.ToolchainMissingError):
        ServoBridge("sim")
    from arm5_pin.cli import main

    assert main(["sim", "--seconds", "1"]) == 2
    assert "apt-get install binutils-avr gcc-avr" in capsys.readouterr().err


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(cmd)}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.mark.slow
@pytest.mark.firmware
def test_the_wheel_in_a_fresh_venv_builds_and_runs_the_emulated_board(tmp_path, built_wheel) -> None:
    """pip wheel, a fresh venv outside the repository (dependencies from PyPI or pip's cache),
    then `arm5 fk`, `arm5 sim` + `arm5 status --port PTY` from a folder outside the repository."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env["PIP_CACHE_DIR"] = os.environ.get("PIP_CACHE_DIR", str(Path.home() / ".cache/pip"))
    wheel = built_wheel
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path, env)
    _run([str(venv / "bin/python"), "-m", "pip", "install", "-q", str(wheel)], tmp_path, env, timeout=1200)
    work = tmp_path / "work"
    work.mkdir()
    arm5 = str(venv / "bin/arm5")
    where = _run([str(venv / "bin/python"), "-c", "import arm5_pin; print(arm5_pin.__file__)"], work, env)
    site = Path(where.stdout.strip()).parent
    assert site.is_relative_to(venv) and (site / "hardware/firmware/arm5_servo/arm5_servo.ino").is_file()

    fk = _run([arm5, "fk", "90", "60", "-30", "45", "90", "--deg", "--json"], work, env)
    assert json.loads(fk.stdout)["position_m"] == pytest.approx([0.0, 0.28399141, 0.20710981], abs=1e-8)

    sim = subprocess.Popen(
        [arm5, "sim", "--seconds", "300"], cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert sim.stdout is not None
        port = sim.stdout.readline().strip()
        assert port.startswith("/dev/pts/"), (port, sim.stderr.read() if sim.poll() is not None else "")
        st = _run([arm5, "status", "--port", port, "--json"], work, env)
        assert '"state": "DISABLED"' in st.stdout
    finally:
        sim.terminate()
        sim.wait(timeout=30)
    # the builds went to the cache, not into the installed package or the current folder
    assert list(work.iterdir()) == []
    assert not (site / "hardware/firmware/build").exists()
    (build,) = (tmp_path / "cache/arm5-pin").glob("firmware-*")
    assert (build / "build/arm5_servo.elf").is_file() and (build / "sim/build/arm5_sim").is_file()
