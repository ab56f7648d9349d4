"""The paper's equations as code: Eq. 1, A_5^0, o_i, z_i, Eq. 14, and the generic DH product."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from arm5_pin.description import params
from arm5_pin.kinematics import dh
from arm5_pin.kinematics.dh import PAPER, PaperGeometry


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _t(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def test_eq1_is_the_product_of_its_four_factors(rng: np.random.Generator) -> None:
    for a, alpha, d, theta in rng.uniform(-3, 3, size=(50, 4)):
        expected = _rz(theta) @ _t(z=d) @ _t(x=a) @ _rx(alpha)
        np.testing.assert_allclose(dh.dh_transform(a, alpha, d, theta), expected, atol=1e-15)


def test_a10_as_printed_in_the_paper() -> None:
    t1 = 0.7
    c1, s1 = np.cos(t1), np.sin(t1)
    printed = np.array([[c1, 0, s1, 0], [s1, 0, -c1, 0], [0, 1, 0, 0.105], [0, 0, 0, 1]])
    np.testing.assert_allclose(dh.dh_transform(0.0, np.pi / 2, 0.105, t1), printed, atol=1e-16)


def test_batched_shapes(rng: np.random.Generator) -> None:
    Q = rng.uniform(-3, 3, size=(4, 3, 5))
    table = params.ArmParams.default().dh_table
    assert dh.paper_fk(Q).shape == (4, 3, 4, 4)
    assert dh.paper_jacobian(Q).shape == (4, 3, 6, 5)
    assert dh.paper_origins(Q).shape == (4, 3, 6, 3)
    assert dh.paper_axes(Q).shape == (4, 3, 5, 3)
    assert dh.dh_frames(table, Q).shape == (4, 3, 6, 4, 4)
    v, w = dh.paper_velocity(Q, np.ones(5))
    assert v.shape == w.shape == (4, 3, 3)
    # one configuration is the same as a batch of one
    np.testing.assert_array_equal(dh.paper_fk(Q[0, 0]), dh.paper_fk(Q)[0, 0])


def test_paper_closed_form_equals_generic_product(rng: np.random.Generator) -> None:
    Q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(5000, 5))
    frames = dh.dh_frames(params.ArmParams.default().dh_table, Q)
    np.testing.assert_allclose(dh.paper_fk(Q), frames[:, -1], atol=1e-14)
    np.testing.assert_allclose(dh.paper_origins(Q), frames[:, :, :3, 3], atol=1e-14)
    np.testing.assert_allclose(dh.paper_axes(Q), frames[:, :5, :3, 2], atol=1e-14)


def test_jacobian_columns_are_z_cross_o(rng: np.random.Generator) -> None:
    """Eq. 14 from its definition J_pi = z_{i-1} x (o_5 - o_{i-1}), J_wi = z_{i-1}."""
    Q = rng.uniform(-np.pi, np.pi, size=(2000, 5))
    o, z = dh.paper_origins(Q), dh.paper_axes(Q)
    lin = np.cross(z, o[:, 5:6, :] - o[:, :5, :])  # (N, 5, 3)
    J = dh.paper_jacobian(Q)
    np.testing.assert_allclose(J[:, :3, :], np.swapaxes(lin, 1, 2), atol=1e-15)
    np.testing.assert_allclose(J[:, 3:, :], np.swapaxes(z, 1, 2), atol=1e-15)
    assert np.all(J[:, :3, 4] == 0.0)  # J15 = 0


def test_geometry_from_params_checks_the_structure() -> None:
    assert PaperGeometry.from_params(params.ArmParams.default()) == PAPER
    text = (params.resources.files("arm5_pin") / "data/arm5.toml").read_text()
    other = params.ArmParams.from_toml(text.replace("alpha_deg = 90.0", "alpha_deg = 45.0", 1))
    with pytest.raises(params.ParamsError, match=r"joints\[0\]\.alpha_deg"):
        PaperGeometry.from_params(other)


def test_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 5\)"):
        dh.paper_fk(np.zeros(4))
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 5\)"):
        dh.dh_frames(params.ArmParams.default().dh_table, np.zeros(6))


@pytest.mark.parametrize(
    "module",
    [
        "arm5_pin.description.params",
        "arm5_pin.kinematics.dh",
        "arm5_pin.description.urdf",
        "arm5_pin.kinematics.model",
        "arm5_pin.kinematics.crosscheck",
        "arm5_pin.paper.figure4",
        "arm5_pin.motion.cartesian",
        "arm5_pin.paper.pick_and_place",
    ],
)
def test_docstring_examples(module: str) -> None:
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0


def test_paper_fk_refuses_nan_and_complex() -> None:
    """The batched closed form answers NaN input with a typed error, not NaN poses (issue 15, #8)."""
    Q = np.zeros((3, 5))
    Q[1, 2] = np.nan
    with pytest.raises(dh.DHInputError, match=r"^q: entry \(1, 2\) is nan"):
        dh.paper_fk(Q)
    with pytest.raises(dh.DHInputError, match="^q: expected real numbers"):
        dh.paper_fk(np.zeros(5, dtype=complex))


def test_paper_fk_runs_compiled_when_numba_is_there() -> None:
    """One source of m11..m34: numba compiles it (part of the dev extra); the batch equals each row."""
    from arm5_pin import _numba

    assert _numba.ENABLED and hasattr(dh._paper_poses, "py_func")
    Q = np.random.default_rng(0).uniform(-7, 7, size=(2000, 5))
    out = np.empty((2000, 4, 4))
    dh._paper_poses.py_func(Q, 0.105, 0.105, 0.1, 0.15, out)  # the plain-Python source
    np.testing.assert_allclose(dh.paper_fk(Q), out, atol=1e-15)
