"""``arm5 sim --bus feetech``: prints the port, serves the vendor SDK, stops by itself, keeps its EEPROM."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import scservo_sdk as scs

from .conftest import Sdk

SO100 = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots/so_arm_description/urdf/so100.urdf"
)


def _start(*args: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin.cli", "sim", "--bus", "feetech", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), proc.stderr.read() if proc.stderr else port
    return proc, port


@pytest.mark.slow
def test_sim_serves_one_servo_per_joint_of_a_urdf_arm_and_stops_by_itself() -> None:
    proc, port = _start("--arm", str(SO100), "--seconds", "4")
    sdk = Sdk(port)
    try:
        found = [i for i in range(1, 9) if sdk.packet.ping(sdk.port, i)[1] == scs.COMM_SUCCESS]
        assert found == [1, 2, 3, 4, 5, 6]  # shoulder_pan .. gripper
        assert sdk.packet.read2ByteTxRx(sdk.port, 2, 3) == (777, scs.COMM_SUCCESS, 0)
    finally:
        sdk.close()
    assert proc.wait(timeout=60) == 0
    err = proc.stderr.read() if proc.stderr else ""
    assert "shoulder_pan=1" in err and "gripper=6" in err


@pytest.mark.slow
def test_sim_keeps_the_servos_eeprom_between_runs(tmp_path) -> None:
    eeprom = tmp_path / "bus.json"
    proc, port = _start("--eeprom", str(eeprom), "--seconds", "60")
    sdk = Sdk(port)
    try:
        assert sdk.packet.write1ByteTxRx(sdk.port, 5, 55, 0) == (scs.COMM_SUCCESS, 0)
        assert sdk.packet.write1ByteTxRx(sdk.port, 5, 5, 12) == (scs.COMM_SUCCESS, 0)  # ID 5 -> 12
        assert sdk.packet.ping(sdk.port, 12)[1] == scs.COMM_SUCCESS
    finally:
        sdk.close()
        proc.terminate()  # the file was written when the servo stored its new ID
        proc.wait(timeout=30)
    proc, port = _start("--eeprom", str(eeprom), "--seconds", "60")
    sdk = Sdk(port)
    try:
        assert sdk.packet.ping(sdk.port, 12)[:2] == (777, scs.COMM_SUCCESS)
        assert sdk.packet.ping(sdk.port, 5)[1] == scs.COMM_RX_TIMEOUT
    finally:
        sdk.close()
        proc.terminate()
        proc.wait(timeout=30)
