"""Every public exception class is exported from its subpackage's ``__init__`` (and listed in ``__all__``)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import arm5_pin

#: Every package of the library but the command line, nested ones included (``arm5_pin.hardware.feetech``).
SUBPACKAGES = sorted(
    m.name
    for m in pkgutil.walk_packages(arm5_pin.__path__, prefix="arm5_pin.")
    if m.ispkg and not m.name.startswith("arm5_pin.cli") and "._" not in m.name
)


def _public_errors(package: str) -> dict[str, type]:
    """The public exception classes defined in the package's public modules, by name."""
    pkg = importlib.import_module(package)
    found: dict[str, type] = {}
    for info in pkgutil.iter_modules(pkg.__path__, prefix=f"{package}."):  # its own modules; a nested
        # package exports its own errors (it is one of SUBPACKAGES)
        if info.ispkg or info.name.rsplit(".", 1)[1].startswith("_") or info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            is_error = inspect.isclass(obj) and issubclass(obj, BaseException)
            if is_error and not name.startswith("_") and obj.__module__ == info.name:
                assert name not in found, f"{package}: two errors named {name} ({found[name].__module__}, {info.name})"
                found[name] = obj
    return found


def test_the_walk_finds_the_subpackages_and_their_errors() -> None:
    assert {"arm5_pin.ik", "arm5_pin.collision", "arm5_pin.panel", "arm5_pin.description"} <= set(SUBPACKAGES)
    assert {"IKInputError"} <= set(_public_errors("arm5_pin.ik"))
    assert {"PanelError", "PanelInputError"} <= set(_public_errors("arm5_pin.panel"))
    assert {"arm5_pin.hardware.feetech", "arm5_pin.hardware.feetech_sim"} <= set(SUBPACKAGES)
    assert {"NoAnswerError", "ServoFaultError"} <= set(_public_errors("arm5_pin.hardware.feetech"))
    assert {"NakError", "DriverError"} <= set(_public_errors("arm5_pin.hardware"))


@pytest.mark.parametrize(
    "package",
    [p for p in SUBPACKAGES],
)
def test_every_public_error_is_exported_by_its_subpackage(package: str) -> None:
    pkg = importlib.import_module(package)
    errors = _public_errors(package)
    missing = sorted(n for n, cls in errors.items() if getattr(pkg, n, None) is not cls)
    unlisted = sorted(n for n in errors if n not in getattr(pkg, "__all__", ()))
    assert not missing and not unlisted, f"{package}: not exported {missing}, not in __all__ {unlisted}"


def test_a_panel_input_error_is_a_panel_error_and_an_input_error() -> None:
    from arm5_pin.exceptions import InputError
    from arm5_pin.panel import PanelError, PanelInputError

    err = PanelInputError("speed", "expected a number in (0, 1], got 2")
    assert isinstance(err, PanelError) and isinstance(err, InputError) and isinstance(err, ValueError)
    assert err.field == "speed" and str(err) == "speed: expected a number in (0, 1], got 2"
