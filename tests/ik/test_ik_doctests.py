"""The worked examples in the IK modules' docstrings run and give what they say."""

from __future__ import annotations

import doctest

import pytest

from arm5_pin.ik import analytic as ik_analytic
from arm5_pin.ik import path as ik_path
from arm5_pin.ik import rate as diffik
from arm5_pin.ik import result as ik_result
from arm5_pin.ik import solve as ik
from arm5_pin.ik import targets as ik_targets


@pytest.mark.parametrize("module", [ik, ik_result, ik_targets, ik_analytic, ik_path, diffik], ids=lambda m: m.__name__)
def test_docstring_examples(module) -> None:
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0
