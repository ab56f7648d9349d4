"""Arms with another joint count: the header generator, the firmware on the emulated board and the
bridge work for 1..MAX_JOINTS joints and refuse more with a ParamsError on ``joints``."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from arm5_pin.description.params import SERVO_PINS, ArmParams
from arm5_pin.exceptions import ParamsError
from arm5_pin.hardware import emulator
from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.firmware_config import MAX_JOINTS, firmware_config_header
from arm5_pin.hardware.protocol import MAX_JOINTS_FRAME, hello_length, status_length, stream_data
from arm5_pin.trajectory import plan_move

ROOT = Path(__file__).resolve().parents[2]
PINS = [2, 3, 5, 6, 7, 8]


def arm_with(n: int) -> ArmParams:
    """The paper's arm's joints repeated to ``n`` joints, on the first ``n`` servo pins."""
    head, *blocks = (ROOT / "src/arm5_pin/data/arm5.toml").read_text().split("[[joints]]")
    parts = [head]
    for k in range(n):
        block = re.sub(r'name = "joint\d"', f'name = "joint{k + 1}"', blocks[k % len(blocks)])
        parts.append(re.sub(r"pin = \d+", f"pin = {PINS[k]}", block))
    return ArmParams.from_toml("[[joints]]".join(parts), source=f"arm{n}.toml")


def test_the_maximum_is_the_timer_outputs_and_the_frames_fit_it() -> None:
    assert MAX_JOINTS == len(SERVO_PINS) == 6
    assert MAX_JOINTS_FRAME == 7  # HELLO reply: 13 + 6 n <= 60 data bytes
    assert hello_length(MAX_JOINTS_FRAME) <= 60 < hello_length(MAX_JOINTS_FRAME + 1)
    assert status_length(MAX_JOINTS_FRAME) <= 60
    assert len(stream_data(0, 0, [0] * MAX_JOINTS)) <= 60


@pytest.mark.parametrize("n", [1, 3, 6])
def test_header_for_n_joints(n: int) -> None:
    text = firmware_config_header(arm_with(n))
    assert f"#define ARM5_N_JOINTS {n}\n" in text
    rows = re.findall(r"^  \{(\d+), (\d), '([ABC])',", text, flags=re.M)
    assert [int(r[0]) for r in rows] == PINS[:n]
    assert all(SERVO_PINS[int(p)] == (int(t), c) for p, t, c in rows)


def test_more_joints_than_the_board_drives_are_refused() -> None:
    six = arm_with(6)
    seven = dataclasses.replace(six, joints=six.joints + (six.joints[0],))
    with pytest.raises(ParamsError, match=r"joints: 7 joints, but the firmware drives at most 6") as info:
        firmware_config_header(seven)
    assert info.value.field == "joints"
    with pytest.raises(ParamsError, match="at most 6"):
        ServoBridge("/dev/arm5-not-opened", seven, connect=False)


@pytest.mark.firmware
def test_the_firmware_refuses_to_compile_for_more_joints(tmp_path) -> None:
    header = firmware_config_header(arm_with(6)).replace("#define ARM5_N_JOINTS 6", "#define ARM5_N_JOINTS 7")
    path = tmp_path / "arm5_config.h"
    path.write_text(header)
    with pytest.raises(emulator.EmulatorError, match="ARM5_N_JOINTS must be 1..6"):
        emulator.build("firmware", f"BUILD={tmp_path / 'build'}", f"CONFIG={path}")


@pytest.mark.firmware
@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 6])
def test_firmware_for_n_joints_on_the_emulated_board(n: int) -> None:
    """Firmware built for an n-joint description: handshake, a pose, a streamed trajectory."""
    params = arm_with(n)
    q0 = np.array([j.limits.lower + 0.4 * (j.limits.upper - j.limits.lower) for j in params.joints])
    q1 = np.array([j.limits.lower + 0.6 * (j.limits.upper - j.limits.lower) for j in params.joints])
    with ServoBridge("sim", params, timeout=1.0) as br:
        assert br.info.n_joints == n and len(br.info.joints) == n
        br.enable()
        br.move_to(q0, 0.0)
        before = br.status()
        assert len(before.pulse_us) == n
        report = br.stream(plan_move(q0, q1, profile="quintic", duration=0.6), rate_hz=50.0)
        st = br.wait_settled_status()  # the board's state: the last setpoint reached (the ramp ended)
        assert report.setpoints == st.stream_setpoints - before.stream_setpoints == 31
        assert st.stream_gaps == 0 and st.stale_frames == 0
        assert st.pulse_us == pytest.approx(tuple(br.servo.pulse_us(q1)), abs=0.5)
        t = st.uptime  # board time: the emulator may run far slower than the wall clock
        # the pulses of 0.1 s of the board's own clock (5 periods), however slowly it runs
        br.wait_board_time(0.1)
        trace = br.board.pulses()
        want = br.servo.pulse_us(q1)
        for k, pin in enumerate(PINS):
            rise, width = trace.on(pin)
            if k < n:  # every output of the arm pulses, at the final pose once the stream is done
                assert (rise > t).sum() >= 3 and np.abs(width[rise > t] - want[k]).max() <= 2.0, pin
            else:  # the others stay quiet
                assert len(rise) == 0, f"pin {pin} pulsed on a {n}-joint board"
