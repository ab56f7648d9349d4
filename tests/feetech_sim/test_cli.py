"""``arm5 sim --bus feetech``: prints the port, serves the vendor SDK, stops by itself, keeps its EEPROM."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
import scservo_sdk as scs

from .conftest import Sdk

SO100 = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots/so_arm_description/urdf/so100.urdf"
)


def _start(*args: str, env: dict[str, str] | None = None) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin.cli", "sim", "--bus", "feetech", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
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


SO101 = SO100.with_name("so101.urdf")


def _so101_toml(ids: tuple[int, ...], zeros: tuple[int, ...], offsets: tuple[int, ...]) -> str:
    """An SO-101 on the Feetech bus with the given IDs, zero ticks and homing offsets (calibrated)."""
    from arm5_pin.description import ArmParams

    chain = ArmParams.from_urdf(SO101, tip="moving_jaw_so101_v1_link")
    out = [
        '[arm]\nname = "so101"\n',
        f'[urdf]\nfile = "{SO101}"\ntip = "moving_jaw_so101_v1_link"\n',
        "[bus]\nbaud = 1000000\ntimeout_ms = 300\n",
    ]
    for j, sid, z, off in zip(chain.joints, ids, zeros, offsets, strict=True):
        lo = math.floor(z + j.limits.lower * 4096 / (2 * math.pi)) - 4
        hi = math.ceil(z + j.limits.upper * 4096 / (2 * math.pi)) + 4
        out.append(
            f'[servos.{j.name}]\nbus = "feetech"\nid = {sid}\nmodel = "STS3215"\nzero_tick = {z}\n'
            f"homing_offset = {off}\nmin_tick = {lo}\nmax_tick = {hi}\n"
        )
    return "\n".join(out)


@pytest.mark.slow
def test_sim_answers_as_the_servos_of_a_bus_arm_description(tmp_path, monkeypatch) -> None:
    from arm5_pin.description import ArmParams
    from arm5_pin.hardware.drivers import bus_port
    from arm5_pin.hardware.feetech.driver import FeetechDriver
    from arm5_pin.hardware.ports import PortError, resolve_port

    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # only this test's emulated ports are registered

    ids, zeros, offsets = (11, 12, 13, 14, 15, 16), (2048, 1900, 2200, 2000, 2100, 1800), (0, 120, -300, 0, 45, 0)
    desc = tmp_path / "so101.toml"
    desc.write_text(_so101_toml(ids, zeros, offsets))
    params = ArmParams.load(desc)
    proc, port = _start("--arm", str(desc), "--seconds", "60", env=dict(os.environ))
    try:
        assert bus_port(params, "auto") == port  # the running emulated bus registered itself as one
        with pytest.raises(PortError, match="no Arduino Mega"):
            resolve_port("auto")  # a Mega arm never picks it
        sdk = Sdk(port)
        try:
            found = [i for i in range(1, 20) if sdk.packet.ping(sdk.port, i)[1] == scs.COMM_SUCCESS]
            assert found == list(ids)
            got = [sdk.packet.read2ByteTxRx(sdk.port, i, 31)[0] for i in ids]  # homing offset (sign-magnitude)
            assert got == [abs(o) | (0x800 if o < 0 else 0) for o in offsets]
        finally:
            sdk.close()
        # the project's driver checks each servo's ID, model and homing offset, and reads the joints
        with FeetechDriver(port, params) as drv:
            q = drv.joint_state().q
        lower = np.array([j.limits.lower for j in params.joints])
        upper = np.array([j.limits.upper for j in params.joints])
        np.testing.assert_allclose(q, np.clip(0.0, lower, upper), atol=2 * 2 * math.pi / 4096)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    err = proc.stderr.read() if proc.stderr else ""
    assert "shoulder_pan=11" in err and "gripper=16" in err
