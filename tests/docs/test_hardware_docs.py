"""Every command of docs/hardware.md, run in order against the emulated board.

``--port auto`` and ``/dev/ttyACM0`` become ``sim``; the interactive commands get scripted
keys; ``make ... upload`` runs as a dry run (``make -n``: the avrdude line it would run), since
no board is plugged in here.
"""

from __future__ import annotations

import math
import re
import shlex
import subprocess
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.description.params import ArmParams
from arm5_pin.hardware.firmware_config import firmware_config_header

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs/hardware.md").read_text()
LINES = [
    ln.strip() for block in re.findall(r"```sh\n(.*?)```", DOC, flags=re.S) for ln in block.splitlines() if ln.strip()
]

KEYS = {
    "calibrate": "record 90\ngoto 500\nrecord 0\nfit\nverify 45\nwrite\nquit\n",
    "jog": "0 w down\n0.3 w up\n",
    "teach": (
        "0 p down\n0 p up\n0.05 r down\n0.4 r up\n0.5 p down\n0.5 p up\n0.55 w down\n0.8 w up\n0.9 l down\n0.9 l up\n"
    ),
}


def test_the_guide_names_the_commands():
    cmds = [ln.split()[1] for ln in LINES if ln.startswith("arm5 ")]
    for c in ("ports", "status", "calibrate", "calibrate-kinematics", "send", "jog", "teach", "run"):
        assert c in cmds
    assert "docs/hardware.md" in (ROOT / "README.md").read_text()


def _touch_csv(path: Path) -> None:
    nominal = ArmParams.default()
    rng = np.random.default_rng(0)
    q = Arm(nominal).random_configuration(40, rng=rng)
    true = Arm(nominal.with_dh(lambda i, r: r.__class__(r.a, r.alpha, r.d, r.theta_offset + 0.02 * (i == 1))))
    p = np.array([true.fk(x)[:3, 3] for x in q]) + rng.normal(0, 2e-4, (40, 3))
    rows = [",".join([*nominal.joint_names, "x", "y", "z"])]
    rows += [",".join(f"{v:.9g}" for v in [*np.degrees(a), *b]) for a, b in zip(q, p, strict=True)]
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.slow
@pytest.mark.firmware
@pytest.mark.xdist_group("firmware-tree")  # `make -C firmware` builds the tree's build/core: one process at a time
def test_every_command_of_the_guide_runs_on_the_emulated_board(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _touch_csv(tmp_path / "touch.csv")
    ran = []
    for line in LINES:
        line = line.replace("$PWD", str(tmp_path))
        argv = shlex.split(line)
        if argv[0] == "make":
            if "upload" in argv:
                argv.insert(1, "-n")
            proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
            assert proc.returncode == 0, proc.stdout + proc.stderr
            if "upload" in argv:
                assert "avrdude -p m2560 -c wiring -P /dev/ttyACM0" in proc.stdout
                assert "build/my_arm/arm5_servo.hex" in proc.stdout
        else:
            assert argv[0] == "arm5", line
            args = ["sim" if a in ("auto", "/dev/ttyACM0") else a for a in argv[1:]]
            if args[0] in KEYS:
                keys = tmp_path / f"{args[0]}.keys"
                keys.write_text(KEYS[args[0]])
                args += ["--keys", str(keys)]
            code = main(args)
            out = capsys.readouterr()
            assert code == 0, (line, out.err)
            ran.append((args[0], out.out))
    outs = dict(ran)
    assert "sim" in outs["ports"]
    # `arm5 init` wrote the packaged description, comments and all (a wheel has no src/ folder)
    packaged = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8")
    assert "cp " not in DOC and "src/arm5_pin/data" not in DOC
    comments = [ln for ln in packaged.splitlines() if ln.startswith("#")]
    mine = (tmp_path / "my_arm.toml").read_text()
    assert comments and all(c in mine for c in comments[:3])
    # the first enabled move said what it ramped from, one joint at a time
    assert "one-by-one" in DOC and "sent " in outs["send"]
    assert "state DISABLED" in outs["status"]
    assert "wrote " in outs["calibrate"]
    my = ArmParams.load(tmp_path / "my_arm.toml")
    assert my.joints[0].servo.pulse_at(math.radians(45)) == pytest.approx(1000.0)
    assert (tmp_path / "arm5_config.h").read_text() == firmware_config_header(my)
    assert "residual RMS" in outs["calibrate-kinematics"]
    assert (tmp_path / "my_arm_calibrated.toml").is_file()
    assert "pick.html" in outs["run"] or "ran " in outs["run"]
    assert (tmp_path / "pick.toml").is_file() and (tmp_path / "pick.html").is_file()
