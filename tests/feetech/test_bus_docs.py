"""Every command of docs/bus-servos.md, run in order against the emulated Feetech bus.

``/dev/ttyACM0`` (and the description's ``[bus] port``) become the port of an emulated bus of
the SO-101's six servos, mounted far from the middle of their turn with homing offsets an
earlier calibration left; its scripted hand moves the joints while ``arm5 bus calibrate``
records them; ``arm5 bus set-id`` gets a bus of its own with one new servo; ``arm5 sim`` runs
for a few seconds.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from feetech_loopback import SO101_URDF, Presses

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs/bus-servos.md").read_text()
COMMANDS = [
    ln.strip() for block in re.findall(r"```sh\n(.*?)```", DOC, flags=re.S) for ln in block.splitlines() if ln.strip()
]
TOML = re.search(r"```toml\n(.*?)```", DOC, flags=re.S).group(1)
MOUNTING = [(3400.0, 1), (1200.0, 1), (2600.0, 1), (2048.0, 1), (3900.0, 1), (700.0, 1)]
OLD_OFFSETS = [1500, -2000, 0, 900, -1000, 0]


def test_the_guide_names_the_commands() -> None:
    names = [" ".join(shlex.split(c)[1:3]) for c in COMMANDS]
    for want in ("bus set-id", "bus scan", "bus calibrate", "bus verify", "sim --bus"):
        assert want in names, want
    for want in ("status", "send", "stream", "ports", "jog", "panel"):
        assert any(n.split()[0] == want for n in names), want


@pytest.mark.slow
def test_every_command_of_the_guide_runs_on_the_emulated_bus(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "so101.urdf").symlink_to(SO101_URDF)
    params = ArmParams.from_toml(TOML.replace('file = "so101.urdf"', f'file = "{SO101_URDF}"'))
    bus = EmulatedBus(params, mounting=MOUNTING)
    for s, off in zip(bus.servos, OLD_OFFSETS, strict=True):
        s.set("homing_offset", off, persist=True)
    port = bus.start()
    (tmp_path / "so101.toml").write_text(TOML.replace("/dev/ttyACM0", port))
    outs: dict[str, str] = {}

    def sweep() -> None:
        for k, j in enumerate(params.joints):
            bus.move_joint_by_hand(k, [j.limits.lower, j.limits.upper, 0.0], speed=3.0, hold=0.1)

    try:
        for line in COMMANDS:
            argv = shlex.split(line)
            assert argv[0] == "arm5", line
            args = [port if a == "/dev/ttyACM0" else a for a in argv[1:]]
            key = " ".join(args[:2]) if args[0] == "bus" else args[0]
            if args[0] == "sim":
                proc = subprocess.run(
                    [sys.executable, "-m", "arm5_pin.cli", *args, "--seconds", "2"],
                    capture_output=True,
                    text=True,
                    timeout=120,
                )
                assert proc.returncode == 0, proc.stderr
                outs[key] = proc.stdout
                continue
            if key == "bus set-id":
                one = EmulatedBus(1)
                one_port = one.start()
                try:
                    code = main([one_port if a == port else a for a in args])
                    one.power_cycle()  # the ID is in the EEPROM
                    assert one.servos[0].get("id") == int(args[2])
                finally:
                    one.close()
            else:
                if key == "bus calibrate":
                    monkeypatch.setattr(sys, "stdin", Presses(bus, sweep))
                if key == "jog":  # the keys a person presses: +y for 0.4 s, then quit
                    (tmp_path / "jog.keys").write_text("0 a down\n0.4 a up\n0.5 q down\n")
                    args += ["--keys", str(tmp_path / "jog.keys")]
                if key == "panel":  # serves until Ctrl-C: here for a few seconds
                    args += ["--timeout", "3"]
                code = main(args)
            out = capsys.readouterr()
            assert code == 0, (line, out.out, out.err)
            outs[key] = out.out
    finally:
        bus.close()

    assert re.match(r"/dev/pts/\d+", outs["sim"])
    assert "ID 1 -> 2" in outs["bus set-id"]
    assert "6 servo(s)" in outs["bus scan"] and all(j in outs["bus scan"] for j in params.joint_names)
    assert "wrote so101.toml (the description and the servos' EEPROM)" in outs["bus calibrate"]
    doc = tomllib.loads((tmp_path / "so101.toml").read_text())
    assert "# the adapter (arm5 ports)" in (tmp_path / "so101.toml").read_text()  # comments kept
    for name in params.joint_names:
        s = doc["servos"][name]
        assert -2047 <= s["homing_offset"] <= 2047 and 0 <= s["min_tick"] < s["max_tick"] <= 4095
    lim = doc["limits"]["gripper"]
    assert -lim["lower_deg"] < lim["upper_deg"] / 3  # lopsided, as the gripper's range
    # held in the zero pose, every joint read about 0.0
    angles = [float(ln.split()[3]) for ln in outs["bus verify"].splitlines()[1:] if ln.split()[0] in doc["servos"]]
    assert len(angles) == 6 and max(abs(a) for a in angles) < 0.3, outs["bus verify"]
    assert "load %" in outs["status"] and "deg C" in outs["status"]
    assert outs["send"].startswith("measured 0.0 -30.0 30.0 20.0 0.0 10.0")
    assert "streamed" in outs["stream"] and "largest measured tracking error" in outs["stream"]
    assert outs["panel"].startswith("http://127.0.0.1:")
    # the stream ended at the plan's end; the jog then moved the tool +y for 0.4 s at 30 mm/s
    arm = Arm(params)
    q_end = np.radians([40, -10, 10, 0, 30, 30])
    dy = arm.fk(bus.joint_positions())[1, 3] - arm.fk(q_end)[1, 3]
    assert dy == pytest.approx(0.012, abs=0.003)
