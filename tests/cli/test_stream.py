"""``arm5 stream``: one command for every driver, with the same options and the same report, run
against the emulated Mega2560 board and the emulated Feetech STS3215 bus."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin.cli import main
from arm5_pin.description import ArmParams

#: The report line, the same on every driver.
STREAMED = re.compile(
    r"streamed (\d+) of (\d+) setpoints at ([\d.]+) Hz by the (board|host)'s clock \(requested ([\d.]+) Hz\), "
    r"(\d+) retries, longest round trip [\d.]+ ms(; largest measured tracking error ([\d.]+) deg)?; "
    r"board: .*(\d+) faults$",
    re.M,
)


def _csv(path: Path, params: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """A 1 s wave of the first joint around the middle of every range, at 50 Hz."""
    t = np.arange(50) / 50.0
    q = np.tile(0.5 * (params.lower + params.upper), (len(t), 1))
    q[:, 0] += 0.2 * np.sin(np.pi * t)
    rows = ["t," + ",".join(params.joint_names)]
    rows += [",".join(f"{v:.9g}" for v in (tk, *qk)) for tk, qk in zip(t, q, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return t, q


@pytest.fixture(params=[pytest.param("mega", marks=pytest.mark.firmware), "feetech"])
def hardware(request, tmp_path):
    """``(kind, arm file, port, final pose)``: an emulated board or bus started for the test, and
    a function giving the pose it ends in (the board's commanded pose, the bus's shafts)."""
    if request.param == "mega":
        from arm5_pin.hardware.bridge import ServoBridge
        from arm5_pin.hardware.emulator import EmulatedBoard

        arm = None  # the paper's arm
        params = ArmParams.default()
        board = EmulatedBoard(params, max_seconds=600)
        port = board.start()

        def pose() -> np.ndarray:
            with ServoBridge(port, params) as br:
                return br.joint_state().q_command

        yield "mega", arm, port, pose
        board.close()
    else:
        from arm5_pin.hardware.feetech.driver import emulated_bus

        arm = tmp_path / "so101.toml"
        arm.write_text(so101_toml())
        bus = emulated_bus(ArmParams.load(arm))
        port = bus.start()
        yield "feetech", arm, port, bus.joint_positions
        bus.close()


def test_one_stream_command_drives_the_board_and_the_bus(hardware, tmp_path, capsys) -> None:
    kind, arm, port, pose = hardware
    params = ArmParams.default() if arm is None else ArmParams.load(arm)
    csv = tmp_path / "wave.csv"
    t, q = _csv(csv, params)
    described = [] if arm is None else ["--arm", str(arm)]
    assert main(["stream", str(csv), *described, "--port", port, "--yes"]) == 0
    out = capsys.readouterr().out
    m = STREAMED.search(out)
    assert m, out
    assert int(m[1]) == int(m[2]) == len(t) and float(m[5]) == pytest.approx(50.0)
    assert float(m[3]) > 0.0 and int(m[9]) == 0  # the achieved rate depends on the machine's load
    if kind == "mega":  # hobby servos measure nothing; the board counts what it applied
        assert m[7] is None
        assert f"board: {len(t)} setpoints, 0 gaps, 0 watchdog trips" in out
    else:  # bus servos measure their position: the lag behind the setpoints
        assert m[4] == "host" and 0.0 < float(m[8]) < 10.0
    end = pose()
    np.testing.assert_allclose(end, q[-1], atol=math.radians(0.5))


def test_a_sample_outside_the_limits_is_refused_before_a_port_opens(tmp_path, capsys) -> None:
    arm = tmp_path / "so101.toml"
    arm.write_text(so101_toml())
    params = ArmParams.load(arm)
    csv = tmp_path / "far.csv"
    t, q = _csv(csv, params)
    q[10, 5] = params.upper[5] + 0.5
    rows = ["t," + ",".join(params.joint_names)] + [",".join(map(str, (a, *b))) for a, b in zip(t, q, strict=True)]
    csv.write_text("\n".join(rows) + "\n")
    # no bus on this port: the check comes first, and names the joint
    assert main(["stream", str(csv), "--arm", str(arm), "--port", str(tmp_path / "no-such-port")]) == 2
    assert f"{params.joint_names[5]}: " in capsys.readouterr().err
