"""The model check before any alarm (api.model_check) and its use by analyze: an axis
whose force the model does not explain gets model_mismatch with the figures and the
advice, never a break or wear alarm; the real serial arms (Schunk, KUKA) are said to be
not modelled, with zero alarms; EMPS gets a decision."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from api.analysis import analyze
from api.model_check import (
    RELATIVE_ERROR_MAX,
    STRUCTURED_ERROR_MAX,
    Z_ADMISSIBLE,
    check_model,
)
from plant.recording import Samples, write_recording

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
LABELS = ["inertia_x", "coulomb_x", "viscous_x"]


def _check(rel: float, inflation: float, theta=(4.0, 5.0, 20.0), std=(0.1, 0.1, 0.5)):
    return check_model(LABELS, ["x"], theta=[theta], std=[std],
                       relative_error_axis=[[rel]], inflation=[[inflation]])["x"]


def test_each_criterion_alone_fails_the_axis() -> None:
    assert _check(0.05, 1.0).fits
    # white residual (rho = 0) but a quarter and more of the force unexplained
    c = _check(RELATIVE_ERROR_MAX + 0.01, 1.0)
    assert not c.fits and "relative force error" in c.reasons[0]
    # rho = 0.9 (kappa = 19): e sqrt(rho) = 0.34 * 0.949 = 0.323 > 0.3
    c = _check(0.34, 19.0)
    assert not c.fits and c.structured_error == pytest.approx(0.34 * np.sqrt(0.9), rel=1e-12)
    assert "structured force error" in " ".join(c.reasons)
    # the same error, white: fits (noise, not model error)
    assert _check(0.34, 1.0).fits
    # Coulomb 3.1 std below zero is inadmissible; 2.9 std below is not
    assert not _check(0.05, 1.0, theta=(4.0, -0.31, 20.0)).fits
    assert _check(0.05, 1.0, theta=(4.0, -0.29, 20.0)).fits
    assert Z_ADMISSIBLE == 3.0 and STRUCTURED_ERROR_MAX < RELATIVE_ERROR_MAX
    d = _check(0.4, 1.0).to_dict()
    assert d["fits"] is False and "torquewatch explain" in d["advice"]
    assert "advice" not in _check(0.05, 1.0).to_dict()


def test_check_model_refuses_bad_shapes() -> None:
    with pytest.raises(ValueError, match=r"relative_error_axis must have shape \(1, 1\)"):
        check_model(LABELS, ["x"], theta=[[1.0, 1.0, 1.0]], std=[[1.0, 1.0, 1.0]],
                    relative_error_axis=[[0.1, 0.2]], inflation=[[1.0]])


def _unmodelled(path: Path, *, amplitude: float, break_at: float | None = None) -> Path:
    """1 axis, 60 s: f = 4 ddq + Fc tanh(dq/1e-3) + 20 dq + 0.2 N noise, plus an
    unmodelled position-dependent force amplitude * sin(40 q) (a cogging-like term the
    default model has no column for), and optionally Fc 5 -> 7.5 N at `break_at`."""
    t = np.arange(0.0, 60.0, 0.001)
    q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    dq = np.gradient(q, t, axis=0)
    fc = np.where(t[:, None] >= (break_at if break_at is not None else np.inf), 7.5, 5.0)
    f = 4.0 * np.gradient(dq, t, axis=0) + fc * np.tanh(dq / 1e-3) + 20.0 * dq
    f = f + amplitude * np.sin(40.0 * q) + np.random.default_rng(4).normal(0.0, 0.2, f.shape)
    write_recording(Samples(t=t, q=q, f=f, axis_names=("x",)), path)
    return path


@pytest.mark.slow
def test_a_model_that_does_not_fit_gives_no_alarm(tmp_path) -> None:
    # measured: the fitting recording has e = 0.004, the unmodelled one e = 0.486
    good = analyze([_unmodelled(tmp_path / "good.parquet", amplitude=0.0, break_at=40.0)],
                   workers=1)
    assert good.status == {"x": "break"} and good.health["x"]["model_check"]["fits"]
    bad = analyze([_unmodelled(tmp_path / "bad.parquet", amplitude=15.0, break_at=40.0)],
                  workers=1)
    h = bad.health["x"]
    assert bad.alarms == () and h["status"] == "model_mismatch" and h["open_alarms"] == []
    mc = h["model_check"]
    assert mc["fits"] is False and mc["relative_error"] > RELATIVE_ERROR_MAX
    assert "torquewatch explain" in mc["advice"] and "does not fit" in h["reason"]


def _real(name: str) -> Path:
    path = REAL / name
    if not path.is_dir():
        pytest.skip(f"real data set {name} not present in {REAL}")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name", ["schunk_6dof_liu_althoff", "kuka_kr300_weigand"])
def test_serial_arms_are_not_modelled_and_raise_no_alarm(name) -> None:
    r = analyze([_real(name)], workers=1)
    assert r.alarms == ()
    assert set(r.status.values()) == {"not_modelled"} and len(r.status) == 6
    for h in r.health.values():
        assert "serial arm" in h["reason"] and "not modelled" in h["reason"]
        assert "relative_error" in h["model_check"]


def test_emps_gets_a_decision() -> None:
    r = analyze([_real("emps")], workers=1)
    # measured: window 0.3 s, batch fits e = 0.076; the 24-s baseline (the first record)
    # resolves viscous changes above 133 N s/m only, 7 smallest changes (over
    # RESOLUTION_FACTOR 5): no alarm, and the true status says how much more is needed
    assert r.status == {"x": "not_enough_baseline"} and r.alarms == ()
    x = r.health["x"]
    assert set(x["unresolved"]) == {"viscous"}
    assert 1.2 < x["unresolved"]["viscous"]["baseline_factor"] < 4.0  # measured 1.92
    assert r.health["x"]["model_check"]["fits"] is True
    assert r.health["x"]["t_trusted"] is not None
