"""Reference noise model: Levinson-Durbin, AR fit, whitening (batch equals step)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from monitor.reference import (
    Reference,
    fit_reference,
    levinson,
    predictor_orders,
    whiten,
    whiten_step,
)


def _ar2(rng: np.random.Generator, n: int) -> np.ndarray:
    return lfilter([1.0], [1.0, -1.2, 0.5], rng.normal(0.0, 1.0, n))


def test_levinson_matches_yule_walker_solve(rng):
    x = _ar2(rng, 5000)
    gamma = np.array([x[h:] @ x[: x.size - h] / x.size for h in range(4)])
    coef, var = levinson(gamma)
    toeplitz = np.array([[gamma[abs(i - j)] for j in range(3)] for i in range(3)])
    np.testing.assert_allclose(coef[3], np.linalg.solve(toeplitz, gamma[1:4]), rtol=1e-10)
    # v_m = gamma_0 - phi_m' gamma_{1..m}
    np.testing.assert_allclose(var[3], gamma[0] - np.dot(coef[3], gamma[1:4]), rtol=1e-10)


def test_fit_recovers_ar2_and_picks_its_order(rng):
    ref = fit_reference(3.0 + _ar2(rng, 40000), max_order=6)
    assert ref.order == 2
    np.testing.assert_allclose(ref.coefficients[2], [1.2, -0.5], atol=0.02)
    np.testing.assert_allclose(ref.innovation_var[-1], 1.0, rtol=0.03)
    # sigma_lr = 1 / (1 - 1.2 + 0.5) = 3.33
    np.testing.assert_allclose(ref.long_run_std, 1.0 / 0.3, rtol=0.05)
    np.testing.assert_allclose(ref.mean, 3.0, atol=0.05)


def test_whiten_equals_the_streaming_step_to_the_bit(rng):
    ref = fit_reference(_ar2(rng, 4000), max_order=3)
    x = _ar2(rng, 300) + 0.3
    starts = np.zeros(300, dtype=bool)
    starts[[0, 57, 58, 200]] = True
    batch = whiten(ref, x, starts=starts)
    hist: list[float] = []
    loop = []
    for xi, s in zip(x, starts, strict=True):
        if s:
            hist = []
        u = xi - ref.mean
        loop.append(whiten_step(ref, hist, u))
        hist = (hist + [u])[-ref.order:]
    assert np.array_equal(batch, np.array(loop))


def test_whitened_baseline_innovations_are_white_unit_variance(rng):
    x = _ar2(rng, 20000)
    ref = fit_reference(x[:10000], max_order=5)
    z = whiten(ref, x[10000:])
    np.testing.assert_allclose(z.std(), 1.0, rtol=0.03)
    lag1 = float(np.corrcoef(z[1:], z[:-1])[0, 1])
    assert abs(lag1) < 0.03


def test_predictor_orders_restart_after_gaps():
    starts = np.array([0, 0, 0, 1, 0, 0, 0, 0], dtype=bool)
    np.testing.assert_array_equal(predictor_orders(2, 8, starts), [0, 1, 2, 0, 1, 2, 2, 2])


def test_round_trip_through_dict(rng):
    ref = fit_reference(_ar2(rng, 2000))
    assert Reference.from_dict(ref.to_dict()) == ref


@pytest.mark.parametrize(
    ("values", "match"),
    [
        (np.ones(5), "at least 20"),
        (np.ones(50), "constant"),
        (np.r_[np.ones(30), np.nan], "finite"),
    ],
)
def test_bad_baselines_are_refused(values, match):
    with pytest.raises(ValueError, match=match):
        fit_reference(values)


def test_whiten_a_series_shorter_than_the_model_order() -> None:
    """A 3-sample series under an order-4 model: lags past the start are simply absent."""
    from monitor.reference import Reference, whiten

    ref = Reference(
        mean=0.0,
        coefficients=((), (0.5,), (0.5, 0.1), (0.5, 0.1, 0.05), (0.5, 0.1, 0.05, 0.02)),
        innovation_var=(1.0, 0.75, 0.74, 0.73, 0.72),
        n_samples=100,
        phi_sum_se=0.0,
    )
    z = whiten(ref, np.array([1.0, 2.0, 3.0]))
    expected = [1.0, (2.0 - 0.5) / np.sqrt(0.75), (3.0 - 0.5 * 2.0 - 0.1 * 1.0) / np.sqrt(0.74)]
    np.testing.assert_allclose(z, expected, rtol=1e-14)
    assert whiten(ref, np.array([])).shape == (0,)
