"""``torquewatch analyze`` end to end: api.cli_analyze.main, and api.cli.main once the
subcommand is registered there.

A fast synthetic history (no simulator): 6 runs of 10 s of one axis x whose force is
the model's, f = 4 ddq + Fc tanh(dq / 1e-3) + 20 dq + 0.2 N white noise, on UNIX time a
day apart; Coulomb friction is 5 N in runs 0-3 and 6.5 N (+30 %) in runs 4-5. With
1-s windows the baseline is runs 0-1 (20 estimates), and the change shows as a break
of coulomb at the start of run 4 (measured: onset at the first window of run 4).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from api.cli import main as analyze_main
from plant.recording import Samples, write_recording

T0 = 1.7e9  # [s]
DAY = 86400.0  # [s]
N_RUNS, CHANGE_RUN = 6, 4


def _run(path: Path, *, t0: float, coulomb: float, seed: int) -> None:
    t = np.arange(0.0, 10.0, 0.001)
    q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    dq = np.gradient(q, t, axis=0)
    f = 4.0 * np.gradient(dq, t, axis=0) + coulomb * np.tanh(dq / 1e-3) + 20.0 * dq
    f = f + np.random.default_rng(seed).normal(0.0, 0.2, f.shape)
    write_recording(Samples(t=t + t0, q=q, f=f, axis_names=("x",)), path)


@pytest.fixture(scope="module")
def history(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cli_history")
    for k in range(N_RUNS):
        _run(root / f"day_{k}.csv", t0=T0 + k * DAY, coulomb=5.0 if k < CHANGE_RUN else 6.5,
             seed=k)
    return root


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli_config") / "machine.toml"
    path.write_text("[identification]\nwindow = 1.0\n[monitor]\nfalse_alarm_hours = 1000.0\n")
    return path


def _check_break(doc: dict) -> None:
    assert doc["health"]["x"]["status"] == "break"
    (alarm,) = doc["alarms"]
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("x", "coulomb", "break")
    # the change happens between run 3 and run 4: the step's onset is the midpoint
    # between their estimates (measured: exactly), first seen in run 4
    assert alarm["run"].endswith(f"day_{CHANGE_RUN}.csv")
    assert [Path(p).name for p in alarm["onset_between_runs"]] == ["day_3.csv", "day_4.csv"]
    assert T0 + (CHANGE_RUN - 1) * DAY + 9.0 < alarm["onset"] < T0 + CHANGE_RUN * DAY + 1.0
    np.testing.assert_allclose(alarm["magnitude"], 1.5, rtol=0.1)  # 5 -> 6.5 N
    assert len(doc["runs"]) == N_RUNS


@pytest.mark.slow
def test_analyze_summary_and_report_folder(history, config, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    code = analyze_main(["analyze", str(history), "--machine-config", str(config),
                         "--out", str(out), "--workers", "2"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    text = captured.out
    assert "Analysed 6 recording(s) of axes x" in text
    assert "axis x: BREAK" in text and "ALARM coulomb: BREAK (up)" in text
    assert "day_4.csv" in text and f"Report: {out}" in text
    names = sorted(p.name for p in out.iterdir())
    assert names == ["estimates.csv", "estimates.parquet", "report.json", "trend_x.png"]
    _check_break(json.loads((out / "report.json").read_text()))


def test_analyze_json(history, config, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    code = analyze_main(["analyze", str(history), "--machine-config", str(config),
                         "--out", str(out), "--json", "--no-plots", "--workers", "1"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)
    assert {"health", "alarms", "runs"} <= set(doc)
    _check_break(doc)
    assert not (out / "trend_x.png").exists() and (out / "estimates.parquet").is_file()


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda d: [str(d / "missing.csv")], "missing.csv: no such file or folder"),
        (lambda d: [str(_write(d / "bad.csv", "t,q_x,f_x\n0,0,1\n0.001,0,oops\n"))],
         "bad.csv: column 'f_x', data row 2"),
        (lambda d: [str(_write(d / "x.parquet", "not parquet"))],
         "x.parquet: not a readable Parquet"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make, needle) -> None:
    out = tmp_path / "report"
    code = analyze_main(["analyze", *make(tmp_path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("torquewatch analyze: error: ") and needle in err[0]
    assert not out.exists()


def test_bad_config_key_is_one_line_and_exit_2(history, tmp_path, capsys) -> None:
    cfg = _write(tmp_path / "m.toml", "[monitor]\nfalse_alarm_hour = 10.0\n")
    out = tmp_path / "report"
    code = analyze_main(["analyze", str(history), "--machine-config", str(cfg),
                         "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "m.toml: [monitor] unknown key(s) ['false_alarm_hour']" in err[0]
    assert not out.exists()


def test_missing_dask_is_exit_2(history, tmp_path, capsys, monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    code = analyze_main(["analyze", str(history / "day_0.csv"), "--scheduler",
                         "tcp://127.0.0.1:1", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "dask[distributed]" in err and not (tmp_path / "r").exists()


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _registered() -> bool:
    from api.cli import build_parser

    parser = build_parser()
    for action in parser._actions:
        choices = getattr(action, "choices", None)
        if isinstance(choices, dict) and "analyze" in choices:
            return True
    return False


@pytest.mark.xfail(not _registered(), reason="analyze is not yet wired into api.cli",
                   strict=False)
def test_analyze_through_the_main_cli(history, config, tmp_path, capsys) -> None:
    from api.cli import main

    code = main(["analyze", str(history), "--machine-config", str(config),
                 "--out", str(tmp_path / "r"), "--json", "--workers", "1"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    _check_break(json.loads(captured.out))
    code = main(["analyze", str(tmp_path / "nope"), "--out", str(tmp_path / "r2")])
    assert code == 2 and "nope: no such file or folder" in capsys.readouterr().err


def test_summary_at_defaults_says_the_chosen_window(history, tmp_path, capsys) -> None:
    code = analyze_main(["analyze", str(history), "--out", str(tmp_path / "r"), "--workers",
                         "1", "--no-plots"])
    text = capsys.readouterr().out
    assert code == 0
    # the window follows from the data, with its reason; health says its trusted time
    assert "Window " in text and "excited estimates" in text
    assert "latest trusted estimate at t = " in text
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert doc["settings"]["identification"]["window"] == doc["settings"]["chosen"][
        "window"]["value"]
    _check_break(doc)


def test_a_change_alarm_reads_as_break_or_wear_not_yet_told_apart() -> None:
    from api.cli_analyze import _alarm_lines

    alarm = {"parameter": "periodic", "kind": "change", "direction": "up", "onset": 37.8,
             "run": "/data/rec.parquet", "value_before": 1.28, "value_after": 2.11,
             "relative_change": 0.73, "status": "open", "slope": None,
             "part": "rotating transmission element", "causes": []}
    line = _alarm_lines(alarm, "N")[0]
    assert "CHANGE [break or wear, not yet told apart] (up)" in line
    assert "BREAK" in _alarm_lines({**alarm, "kind": "break"}, "N")[0]
