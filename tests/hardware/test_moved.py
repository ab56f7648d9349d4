"""The old import paths of the jog logic, programs, the gamepad and the calibration session still
work for one release: each name is the moved object itself, with a DeprecationWarning naming its
new home; a name that never existed there is an AttributeError."""

from __future__ import annotations

import importlib

import pytest

OLD = ["arm5_pin.hardware.jog", "arm5_pin.hardware.program", "arm5_pin.hardware.gamepad", "arm5_pin.hardware.twin"]


@pytest.mark.parametrize("old", OLD)
def test_every_moved_name_resolves_to_the_new_object_with_a_warning(old: str) -> None:
    mod = importlib.import_module(old)
    assert sorted(mod.MOVED) == dir(mod) and mod.MOVED
    for name, where in mod.MOVED.items():
        with pytest.warns(DeprecationWarning, match=rf"{old}\.{name} moved to {where}\.{name}"):
            obj = getattr(mod, name)
        assert obj is getattr(importlib.import_module(where), name)
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        mod.nothing_here  # noqa: B018


def test_the_old_imports_of_callers_still_work() -> None:
    with pytest.warns(DeprecationWarning, match="arm5_pin.motion.jog.JogController"):
        from arm5_pin.hardware.jog import JogController
    with pytest.warns(DeprecationWarning, match="arm5_pin.hands_on.run.run_plan"):
        from arm5_pin.hardware.program import run_plan
    with pytest.warns(DeprecationWarning, match="arm5_pin.hands_on.calibrate.CalibrationSession"):
        from arm5_pin.hardware.calibrate import CalibrationSession
    from arm5_pin.hands_on import run_plan as new_run_plan
    from arm5_pin.hands_on.calibrate import CalibrationSession as NewSession
    from arm5_pin.motion import JogController as NewController

    assert JogController is NewController and run_plan is new_run_plan and CalibrationSession is NewSession
    from arm5_pin.hardware.calibrate import fit_servo  # the servo fit stays with the board's API

    assert fit_servo.__module__ == "arm5_pin.hardware.calibrate"
