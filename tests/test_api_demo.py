"""The paper's experiments (Figs. 2-4) through the demo command, with measured bounds.

Measured with the defaults (seed 0): fig2 ratio 52.6, rms_with 1.41e-5 m; fig3 max
|relative error| 0.094 (periodic_cos_x), rms_with 3.6e-5 m, friction curve 1.4 %; fig4 estimate
4.12 -> 8.28 N for a true 4 -> 8 N, settling in 1.38 s, error peak ratio 30.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from api.cli import main
from api.experiments import PaperSetup, fig2_tracking, fig4_failure
from estimator.regressor import ModelStructure


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("demo")
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["demo", "--json", "--out", str(out)])
    assert code == 0
    return json.loads(buffer.getvalue()), out


@pytest.mark.slow
def test_demo_json_keys(demo) -> None:
    doc, _ = demo
    assert set(doc) == {"fig2", "fig3", "fig4"}
    assert {"rms_without", "rms_with", "ratio"} <= set(doc["fig2"])
    assert {"param_error_final", "rms_with"} <= set(doc["fig3"])
    fig4_keys = ("coulomb_true_before", "coulomb_true_after", "coulomb_hat_before")
    fig4_keys += ("coulomb_hat_after", "settle_s", "error_peak_ratio")
    assert set(fig4_keys) <= set(doc["fig4"])
    assert set(doc["fig3"]["param_error_final"]) == set(ModelStructure().param_labels)


@pytest.mark.slow
def test_fig2_adaptation_cuts_the_tracking_error(demo) -> None:
    s = demo[0]["fig2"]
    assert s["ratio"] >= 20.0  # issue: at least 3; measured 52.6
    assert s["rms_with"] < 5e-5
    assert s["ratio"] == pytest.approx(s["rms_without"] / s["rms_with"], rel=1e-12)


@pytest.mark.slow
def test_fig3_estimates_converge_from_zero(demo) -> None:
    s = demo[0]["fig3"]
    assert max(abs(v) for v in s["param_error_final"].values()) < 0.25
    for axis in ("x", "y"):
        assert abs(s["param_error_final"][f"inertia_{axis}"]) < 0.05
    assert max(s["friction_curve_error"].values()) < 0.03
    assert s["rms_with"] < 1e-4


@pytest.mark.slow
def test_fig4_estimate_shows_the_bearing_failure(demo) -> None:
    s = demo[0]["fig4"]
    assert (s["coulomb_true_before"], s["coulomb_true_after"]) == (4.0, 8.0)
    assert abs(s["coulomb_hat_after"] - s["coulomb_true_after"]) <= 0.1 * s["coulomb_true_after"]
    assert abs(s["coulomb_hat_before"] - s["coulomb_true_before"]) <= 0.1 * s["coulomb_true_before"]
    assert 0.0 < s["settle_s"] < 3.0
    assert s["error_peak_ratio"] > 5.0


@pytest.mark.slow
def test_demo_writes_the_plots(demo) -> None:
    _, out = demo
    for name in ("fig2", "fig3", "fig4"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


@pytest.mark.slow
def test_the_bounds_fail_when_adaptation_is_broken(monkeypatch: pytest.MonkeyPatch) -> None:
    """A controller whose adaptation silently does nothing must violate fig2's bound."""
    import api.experiments as experiments

    original = experiments.SlotineLiController

    def no_adaptation(*args, **kwargs):
        kwargs["adapt"] = False
        return original(*args, **kwargs)

    monkeypatch.setattr(experiments, "SlotineLiController", no_adaptation)
    s = fig2_tracking(PaperSetup(), duration=8.0).summary
    assert s["ratio"] < 3.0


@pytest.mark.slow
def test_the_bounds_fail_when_the_regressor_is_broken(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Coulomb column with the wrong sign must violate fig4's 10 % bound."""
    original = ModelStructure.axis_columns_into

    def broken(self, q, dq, ddq_r, out):
        original(self, q, dq, ddq_r, out)
        out[1] *= -1.0  # Coulomb column of every axis

    monkeypatch.setattr(ModelStructure, "axis_columns_into", broken)
    s = fig4_failure(replace(PaperSetup()), duration=12.0).summary
    assert (
        not abs(s["coulomb_hat_after"] - s["coulomb_true_after"]) <= 0.1 * s["coulomb_true_after"]
    )
    assert np.isfinite(s["coulomb_hat_after"])
