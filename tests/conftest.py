"""Shared fixtures: a seeded generator and estimate series with a known change."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

#: Per-axis labels of a cartesian axis with the merged model (seed sections 3.2-3.3).
AXIS_NAMES = ("inertia", "coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos")
#: Healthy values [kg, N, N (s/m)^0.5, N s/m, N, N]: periodic amplitude 1 N.
AXIS_NOMINAL = (4.0, 5.0, 1.0, 15.0, 0.6, 0.8)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator (tests that need several draws build their own seeds)."""
    return np.random.default_rng(20240611)


def estimate_series(
    rng: np.random.Generator,
    t: np.ndarray,
    truth: np.ndarray,
    *,
    tau_noise: float = 0.5,
    tau_response: float = 0.5,
    rel_sigma: float = 0.03,
) -> np.ndarray:
    """Estimates like an adaptive law's: truth through a first-order lag plus AR noise.

    x = lowpass_{tau_response}(truth) + lowpass_{tau_noise}(white), the noise with
    marginal std rel_sigma * |truth[0]|; shapes (n,) or (n, p) as `truth`; started
    in steady state.
    """
    dt = float(t[1] - t[0])
    truth = np.asarray(truth, dtype=np.float64)
    flat = truth.ndim == 1
    truth = truth[:, None] if flat else truth
    pr = np.exp(-dt / tau_response)
    resp = lfilter([1.0 - pr], [1.0, -pr], truth, axis=0, zi=(pr * truth[0])[None, :])[0]
    pn = np.exp(-dt / tau_noise)
    sig = rel_sigma * np.abs(truth[0])
    noise = lfilter([1.0], [1.0, -pn], rng.normal(0.0, 1.0, truth.shape) * sig
                    * np.sqrt(1.0 - pn * pn), axis=0)
    out = resp + noise
    return out[:, 0] if flat else out


@pytest.fixture
def make_estimates():
    """The :func:`estimate_series` generator."""
    return estimate_series


def axis_labels(axes: tuple[str, ...] = ("x",)) -> list[str]:
    """Labels ``<name>_<axis>`` for cartesian axes, in axis-major order."""
    return [f"{n}_{a}" for a in axes for n in AXIS_NAMES]


@pytest.fixture
def xy_labels() -> list[str]:
    """Labels of an XY-table (axes x and y)."""
    return axis_labels(("x", "y"))


@pytest.fixture
def xy_nominal() -> np.ndarray:
    """Healthy parameter vector of the XY-table, shape (12,), order of `xy_labels`."""
    return np.tile(np.array(AXIS_NOMINAL), 2)


@pytest.fixture(scope="session")
def xy_baseline():
    """Monitor baseline of a healthy 10-minute, 100 Hz XY-table reference run."""
    from monitor import fit_baseline

    rng = np.random.default_rng(99)
    t = np.arange(0.0, 600.0, 0.01)
    theta = estimate_series(rng, t, np.tile(np.tile(np.array(AXIS_NOMINAL), 2), (t.size, 1)))
    return fit_baseline(t, theta, axis_labels(("x", "y")))
