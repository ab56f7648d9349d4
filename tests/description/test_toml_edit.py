"""The comment-keeping TOML editor: values set at key paths, comments and layout kept, atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import ArmParams, ParamsError
from arm5_pin.description.toml_edit import TomlDocument, TomlEditError, edit_toml, write_text_atomic

DEFAULT_TOML = (Path(__file__).parents[2] / "src/arm5_pin/data/arm5.toml").read_text()


def test_set_keeps_every_other_line_and_the_comment_of_the_value() -> None:
    doc = TomlDocument.parse(DEFAULT_TOML)
    doc.set("joints.joint1.servo.pulse_us", [2500.0, 500.0])
    doc.set("controller.baud", 57600)
    old, new = DEFAULT_TOML.splitlines(), doc.text().splitlines()
    assert len(old) == len(new)
    changed = [(a, b) for a, b in zip(old, new, strict=True) if a != b]
    assert changed == [
        (
            "baud = 115200            # USART0 baud rate of the firmware",
            "baud = 57600            # USART0 baud rate of the firmware",
        ),
        (
            "pulse_us = [500.0, 2500.0] # ... give these pulse widths (reversed servo: [2500, 500])",
            "pulse_us = [2500.0, 500.0] # ... give these pulse widths (reversed servo: [2500, 500])",
        ),
    ]
    assert ArmParams.from_toml(doc.text()).joints[0].servo.pulse_us == (2500.0, 500.0)


def test_key_paths_by_index_by_name_and_as_sequences() -> None:
    doc = TomlDocument.parse(DEFAULT_TOML)
    assert doc.get("joints.1.name") == "joint2"
    assert doc.get("joints.-1.name") == "joint5"
    assert doc.get(("joints", "joint3", "lower_deg")) == -90.0
    doc.set("joints.2.servo.angle_deg.1", 80.0)
    assert doc.get("joints.joint3.servo.angle_deg") == [-90.0, 80.0]
    assert doc.get("nothing.here", None) is None
    doc.set("bus.port", "/dev/ttyUSB0", comment="the adapter")  # new tables are created
    assert doc.get("bus.port") == "/dev/ttyUSB0"
    assert 'port = "/dev/ttyUSB0" # the adapter' in doc.text()


def test_numpy_values_are_written_as_plain_numbers() -> None:
    doc = TomlDocument.parse("[a]\nx = 1.0\n")
    doc.set("a.x", np.float64(0.25))
    doc.set("a.v", np.array([1.5, 2.0]))
    assert doc.text() == "[a]\nx = 0.25\nv = [1.5, 2.0]\n"


@pytest.mark.parametrize(
    ("path", "field", "words"),
    [
        ("joints.joint9.a_m", "joints.joint9", "no entries of joints"),
        ("joints.7.a_m", "joints.7", "out of range"),
        ("arm.name.x", "arm.name.x", "is a value"),
        ("joints.0", "joints.0", "whole table"),
        ("arm.0", "arm.0", "not an array"),
        ("", "", "empty"),
    ],
)
def test_paths_that_lead_nowhere_name_the_path(path: str, field: str, words: str) -> None:
    doc = TomlDocument.parse(DEFAULT_TOML)
    with pytest.raises(TomlEditError, match=words) as err:
        doc.set(path, 1.0)
    assert err.value.field == field
    assert isinstance(err.value, ValueError)


def test_not_toml_and_values_toml_cannot_hold() -> None:
    with pytest.raises(TomlEditError, match="not TOML"):
        TomlDocument.parse("[a\n")
    with pytest.raises(TomlEditError, match="cannot hold") as err:
        TomlDocument.parse("[a]\n").set("a.x", object())
    assert err.value.field == "a.x"


def test_write_is_atomic_keeps_the_mode_and_a_refused_check_leaves_the_file(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text(DEFAULT_TOML)
    os.chmod(path, 0o640)
    doc = TomlDocument.read(path)
    doc.set("joints.joint2.upper_deg", -10.0)  # below lower_deg: not a valid description
    with pytest.raises(ParamsError, match="upper"):
        doc.write(check=ArmParams.from_toml)
    assert path.read_text() == DEFAULT_TOML
    doc.set("joints.joint2.upper_deg", 170.0)
    assert doc.write(check=ArmParams.from_toml) == path
    assert ArmParams.load(path).joints[1].limits.upper == pytest.approx(np.radians(170.0))
    assert path.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.toml"]  # no temporary file left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "arm.toml"
    target.mkdir()  # the rename onto a directory fails after the temporary file is written
    (target / "keep").write_text("a = 1\n")
    with pytest.raises(OSError):
        write_text_atomic(target, "a = 2\n")
    assert (target / "keep").read_text() == "a = 1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.toml"]


def test_edit_toml_writes_only_when_the_block_succeeds(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text(DEFAULT_TOML)
    with pytest.raises(RuntimeError), edit_toml(path) as doc:
        doc.set("controller.baud", 9600)
        raise RuntimeError("stop")
    assert path.read_text() == DEFAULT_TOML
    with edit_toml(path, check=ArmParams.from_toml) as doc:
        doc.set("controller.baud", 9600)
    assert ArmParams.load(path).controller.baud == 9600


def test_a_parsed_text_needs_a_path_to_write() -> None:
    with pytest.raises(TomlEditError) as err:
        TomlDocument.parse("a = 1\n").write()
    assert err.value.field == "path"
