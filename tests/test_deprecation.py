"""Old names kept for one release: they still work, warn at the caller's line, and never hide the new name."""

from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass

import pytest

from arm5_pin._deprecation import UNSET, renamed, renamed_attribute, renamed_function, renamed_value


@renamed(tolerance="tol", fps="rate_hz")
def _f(x: float, *, tol: float = 1.0, rate_hz: float = 2.0) -> tuple[float, float, float]:
    """Docstring kept."""
    return x, tol, rate_hz


def test_old_keywords_reach_the_new_names_with_a_warning_at_the_callers_line() -> None:
    with pytest.warns(DeprecationWarning, match=r"_f\(tolerance=\.\.\.\) is deprecated: use tol=") as caught:
        assert _f(1.0, tolerance=0.5) == (1.0, 0.5, 2.0)
    assert caught[0].filename == __file__
    with pytest.warns(DeprecationWarning) as caught:
        assert _f(1.0, tolerance=0.5, fps=30.0) == (1.0, 0.5, 30.0)
    assert sorted(str(w.message).split("(")[1].split("=")[0] for w in caught) == ["fps", "tolerance"]


def test_new_names_do_not_warn_and_both_names_are_refused() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _f(1.0, tol=0.5, rate_hz=3.0) == (1.0, 0.5, 3.0)
        assert _f(1.0) == (1.0, 1.0, 2.0)
    with pytest.raises(TypeError, match="both tolerance= .* and tol="):
        _f(1.0, tolerance=0.5, tol=0.5)
    with pytest.raises(TypeError):  # an unknown keyword stays an error
        _f(1.0, tolerence=0.5)


def test_the_signature_and_docstring_are_the_functions() -> None:
    assert list(inspect.signature(_f).parameters) == ["x", "tol", "rate_hz"]
    assert _f.__doc__ == "Docstring kept." and _f.__name__ == "_f"
    assert _f.__deprecated_kwargs__ == {"tolerance": "tol", "fps": "rate_hz"}


def test_a_renaming_to_itself_is_refused() -> None:
    with pytest.raises(ValueError, match="no renaming"):
        renamed(tol="tol")


@dataclass(kw_only=True)
class _Result:
    success: bool
    ok = renamed_attribute("success")


def test_old_attributes_read_the_new_ones_with_a_warning() -> None:
    r = _Result(success=True)
    with pytest.warns(DeprecationWarning, match=r"_Result\.ok is deprecated: use \.success") as caught:
        assert r.ok is True
    assert caught[0].filename == __file__
    with pytest.raises(AttributeError):
        r.ok = False  # read-only
    assert "ok" not in {f for f in _Result.__dataclass_fields__}


def _g(p: float, q0: float | None = None, *, q_ref: object = UNSET) -> float | None:
    if q_ref is not UNSET:
        q0 = renamed_value("_g", "q_ref", "q0", q_ref, q0 is not None)
    return q0


def test_a_function_can_declare_the_old_name_itself() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _g(1.0, 2.0) == 2.0 and _g(1.0) is None
    with pytest.warns(DeprecationWarning, match=r"_g\(q_ref=\.\.\.\) is deprecated: use q0=") as caught:
        assert _g(1.0, q_ref=3.0) == 3.0
    assert caught[0].filename == __file__
    with pytest.raises(TypeError, match="both q_ref="):
        _g(1.0, 2.0, q_ref=3.0)


def test_an_old_function_name_calls_the_new_one_with_a_warning() -> None:
    old = renamed_function(_f, "_old_f")
    with pytest.warns(DeprecationWarning, match="_old_f is deprecated: use _f") as caught:
        assert old(1.0, tol=3.0) == (1.0, 3.0, 2.0)
    assert caught[0].filename == __file__
    assert old.__name__ == "_old_f" and old.__deprecated__ is True
