"""Batched forward kinematics: both backends equal the paper's closed form."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.kinematics import batch
from arm5_pin.kinematics.dh import PaperGeometry, paper_fk


@pytest.mark.parametrize("backend", ["numpy", "numba", "auto"])
def test_backends_equal_the_paper(backend: str, rng: np.random.Generator) -> None:
    assert batch.HAVE_NUMBA, "numba is part of the dev extra"
    Q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(20000, 5))
    g = PaperGeometry(d1=0.2, a2=0.3, a3=0.25, d5=0.1)
    T = batch.fk_batch(Q, g, backend=backend)
    assert T.shape == (20000, 4, 4) and T.flags.c_contiguous
    np.testing.assert_allclose(T, paper_fk(Q, g), atol=1e-14)
    Q3 = Q[:24].reshape(2, 3, 4, 5)
    np.testing.assert_allclose(batch.fk_batch(Q3, backend=backend), paper_fk(Q3), atol=1e-14)


def test_bad_input() -> None:
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 5\), got \(3, 4\)"):
        batch.fk_batch(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="backend: expected 'auto', 'numba' or 'numpy', got 'cuda'"):
        batch.fk_batch(np.zeros((3, 5)), backend="cuda")
