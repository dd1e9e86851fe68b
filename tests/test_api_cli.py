"""The command line: simulate writes a recording; bad input gives one line and exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from api.cli import main
from api.scenario import load_scenario
from plant.recording import read_recording

SCENARIO = """
[plant]
preset = "xy_table"
[plant.overrides]
coulomb_y = 5.0
[trajectory]
kind = "circle"
radius = 0.15
[controller]
kind = "adaptive"
initial = 0.9
[simulation]
duration = 3.0
seed = 4
[[fault]]
kind = "abrupt"
axis = "y"
parameter = "coulomb"
t_start = 1.5
factor = 2.0
"""


def test_simulate_writes_a_recording_with_estimates_and_truth(tmp_path, capsys) -> None:
    cfg = tmp_path / "scenario.toml"
    cfg.write_text(SCENARIO)
    out = tmp_path / "run.parquet"
    assert main(["simulate", str(cfg), "--out", str(out), "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["recording"] == str(out) and summary["n_samples"] == 3000
    rec = read_recording(out)
    assert rec.axis_names == ("x", "y") and rec.n_samples == 3000
    np.testing.assert_allclose(np.diff(rec.t), 1e-3, rtol=1e-9)
    truth = rec.extra["theta_true_coulomb_y"]
    assert truth[0] == 5.0 and truth[-1] == 10.0
    assert float(rec.t[np.argmax(truth > 5.0)]) == pytest.approx(1.5, abs=1e-9)
    coulomb_hat = rec.extra["theta_hat_coulomb_y"]
    assert coulomb_hat[-1] > 1.5 * coulomb_hat[1400]  # the estimate followed the step
    assert summary["theta_hat_final"]["coulomb_y"] == pytest.approx(
        float(coulomb_hat[-1]), rel=1e-12
    )


def test_simulate_csv_round_trip_keeps_the_numbers(tmp_path) -> None:
    out = tmp_path / "run.csv"
    assert main(["simulate", "--duration", "0.5", "--out", str(out), "--quiet"]) == 0
    rec = read_recording(out)
    from api.scenario import Scenario, run_scenario

    again = run_scenario(Scenario(duration=0.5)).to_samples(0)
    np.testing.assert_allclose(rec.q, again.q, rtol=1e-15, atol=0)
    np.testing.assert_allclose(rec.f, again.f, rtol=1e-15, atol=0)
    np.testing.assert_allclose(
        rec.extra["theta_hat_viscous_x"], again.extra["theta_hat_viscous_x"], rtol=1e-15
    )


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[plant]\npreset = 'lathe'\n", r"\[plant\] preset must be one of"),
        ("[controller]\nlamda = 3.0\n", r"\[controller\]: unknown key\(s\) \['lamda'\]"),
        ("[simulation]\nduration = -1.0\n", "simulation.duration must be > 0"),
        ("[plant.overrides]\ncoulomb_z = 1.0\n", r"\[plant.overrides\] override 'coulomb_z'"),
        ("[[fault]]\nkind = 'abrupt'\naxis = 'y'\nparameter = 'coulomb'\n", "fault 1: .*t_start"),
        ("[trajectory]\nkind = 'circle'\nradius = 0.0\n", r"\[trajectory\]: radius must be > 0"),
        ("this is not toml", "not valid TOML"),
    ],
)
def test_bad_scenarios_name_the_file_and_key(tmp_path, text: str, match: str) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_scenario(cfg)
    assert "bad.toml" in str(info.value)


def test_cli_reports_bad_input_in_one_line(tmp_path, capsys) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[controller]\nlamda = 3.0\n")
    out = tmp_path / "never.csv"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "lamda" in err[0]
    assert not out.exists()
    assert main(["simulate", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: no such file" in capsys.readouterr().err
