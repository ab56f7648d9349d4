"""Every docstring example in the package runs here (one entry point for all of them)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import arm5_pin

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(arm5_pin.__path__, prefix="arm5_pin.")
    if not m.name.endswith("__main__") and m.name != "arm5_pin.viz.server"
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


def test_the_package_has_examples() -> None:
    """The entry point really finds the examples (a broken walk would pass every test above)."""
    finder = doctest.DocTestFinder()
    counts = {n: sum(len(t.examples) for t in finder.find(importlib.import_module(n))) for n in MODULES}
    assert sum(counts.values()) >= 38
    assert counts["arm5_pin._validate"] > 0
