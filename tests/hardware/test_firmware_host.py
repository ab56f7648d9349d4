"""The firmware's parser and state machine, compiled for the host with g++, on the shared vectors."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# builds in the tree's firmware/build (and its core in build/core): one process at a time
pytestmark = pytest.mark.xdist_group("firmware-tree")


def test_host_compiled_firmware_tests() -> None:
    proc = subprocess.run(
        ["make", "-s", "-C", str(ROOT / "firmware"), "test"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failures" in proc.stdout and "sessions" in proc.stdout, proc.stdout


def test_firmware_builds_for_the_mega() -> None:
    proc = subprocess.run(
        ["make", "-s", "-C", str(ROOT / "firmware"), "firmware"], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    hexfile = ROOT / "firmware/build/arm5_servo.hex"
    assert hexfile.read_text().startswith(":") and hexfile.stat().st_size > 1000
