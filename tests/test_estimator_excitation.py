"""The excitation measure: standstill and one-way motion are unexcited; chunking is exact."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.excitation import (
    column_mean_square,
    excitation,
    information_matrix,
    record_reference,
    unique_information,
)
from estimator.regressor import ModelStructure
from plant.trajectories import Circle

S = ModelStructure()


def _regressor(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    return S.regressor(q, dq, dq, ddq)


def test_circle_excites_everything_relative_to_itself_but_friction_terms_are_collinear() -> None:
    t = np.arange(0, 20, 0.01)
    y = _regressor(*Circle().sample(t))
    e = excitation(y, 0.01, 4.0)
    assert e[-1].min() > 0.9  # the window is as informative as the record
    absolute = excitation(y, 0.01, 4.0, reference=column_mean_square(y))[-1]  # 1 / VIF
    vif = dict(zip(S.param_labels, absolute, strict=True))
    # the numbers quoted in the docs: 1/VIF of Coulomb, sqrt, viscous on the circle
    assert vif["coulomb_y"] == pytest.approx(0.014, abs=0.002)
    assert vif["sqrt_y"] == pytest.approx(0.002, abs=0.001)
    assert vif["viscous_y"] == pytest.approx(0.005, abs=0.001)
    assert vif["inertia_y"] > 0.9 and vif["periodic_sin_y"] > 0.9


def test_standstill_and_one_way_motion_are_not_excited() -> None:
    t = np.arange(0, 20, 0.01)
    q, dq, ddq = Circle().sample(t)
    ref = record_reference(_regressor(q, dq, ddq))
    still = _regressor(np.full_like(q, 0.5), np.zeros_like(q), np.zeros_like(q))
    e_still = excitation(still, 0.01, 2.0, reference=ref)[-1]
    for name in ("inertia", "coulomb", "sqrt", "viscous"):
        assert e_still[S.index(name, "x")] < 1e-6
    one_way = _regressor(
        0.1 + 0.3 * t[:, None] * np.ones(2), np.full_like(q, 0.3), np.zeros_like(q)
    )
    e_one = excitation(one_way, 0.01, 2.0, reference=ref)[-1]
    assert e_one[S.index("coulomb", "y")] < 1e-3 and e_one[S.index("viscous", "y")] < 1e-3
    assert e_one[S.index("periodic_sin", "y")] > 0.5  # moving along q still shows the periodic term


def test_information_matrix_in_chunks_equals_one_piece() -> None:
    rng = np.random.default_rng(0)
    y = rng.normal(size=(1000, 2, 5))
    r, w = information_matrix(y, 0.01, 1.5)
    r1, w1 = information_matrix(y[:400], 0.01, 1.5)
    r2, w2 = information_matrix(y[400:], 0.01, 1.5, initial=(r1[-1], w1[-1]))
    np.testing.assert_allclose(np.concatenate([r1, r2]), r, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([w1, w2]), w, rtol=1e-12)


def test_unique_information_is_the_schur_complement() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 4))
    r = a.T @ a
    expected = 1.0 / np.diag(np.linalg.inv(r))
    np.testing.assert_allclose(unique_information(r), expected, rtol=1e-6)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="dt and window must be > 0"):
        information_matrix(np.zeros((3, 1, 1)), 0.0, 1.0)
    with pytest.raises(ValueError, match=r"y must have shape \(n_samples, n_dof, n_params\)"):
        information_matrix(np.zeros((3, 1)), 0.01, 1.0)
