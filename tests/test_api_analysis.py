"""Batch analysis (api.analysis): wear across runs, a break within a long run, a healthy
history, the JSON document and report folder, worker-count and Dask independence, the
history ordering rule, the machine config, and bad input.

Simulated recordings: the project's XY-table (plant.sim) under a PD controller
(api.scenario ControllerConfig(kind="pd"), adaptation off), 0.5 N force noise and a
1 um encoder, so that the identification sees a machine it does not control. One
batch of 28 runs of 20 s (MultiSine) gives a wear history (16 runs a day apart on
UNIX time, viscous friction of x constant for runs 0-5, then +4 % of its value per
run) and a healthy history (12 runs, relative time, ordered by file name). The long
run with a break is 126 s on the circle (Coulomb friction of y doubles at t = 63 s):
it is simulated as 9 segments of 14 s in one batch, each started 2 s (one circle)
early and trimmed, so that the segments join on the periodic steady state (the jump
at a join is one step's motion, checked).

Measured here (seeded): wear onset 7.4 s after the middle of run 5 (where the ramp
starts; tolerance one run, 86 400 s), detected in run 7 (the second changed run);
break onset 1.0 s after 63 s with 2-s windows (tolerance one window, 2 s), detected
at the window holding the break; break magnitude 4.03 N (true 4 N).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from api.analysis import analyze
from api.machine_config import (
    MachineConfig,
    ModelConfig,
    load_machine_config,
    machine_config_from_mapping,
)
from plant.recording import Samples, write_recording
from plant.sources import find_recordings

T0_UNIX = 1.7e9  # 2023-11-14 [s]
DAY = 86400.0  # [s]
RUN = 20.0  # [s] per run of the histories
N_WEAR, N_HEALTHY = 16, 12
WEAR_FROM = 5  # viscous_x grows from this run on
WEAR_STEP = 0.04  # relative growth per run
REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
PARAMETER_NAMES = {"coulomb", "viscous", "sqrt", "inertia", "periodic"}
STATUSES = {"healthy", "break", "wear", "not_enough_baseline", "not_excited", "model_mismatch",
            "not_modelled"}


def _noisy_xy_table():
    from plant.model import xy_table

    return xy_table(force_noise_x=0.5, force_noise_y=0.5, encoder_resolution_x=1e-6,
                    encoder_resolution_y=1e-6)


@pytest.fixture(scope="module")
def histories(tmp_path_factory) -> dict[str, Path]:
    """Wear history (Parquet, UNIX time) and healthy history (CSV, relative time)."""
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.faults import AbruptFault
    from plant.trajectories import MultiSine

    scenario = Scenario(plant=_noisy_xy_table(), trajectory=MultiSine(),
                        controller=ControllerConfig(kind="pd"), duration=RUN, seed=3)
    wear = tuple(
        (AbruptFault(axis="x", parameter="viscous", t_start=0.0,
                     factor=1.0 + WEAR_STEP * max(0, k - WEAR_FROM)),)
        for k in range(N_WEAR)
    )
    res = run_scenario(scenario, faults_per_run=wear + ((),) * N_HEALTHY)
    root = tmp_path_factory.mktemp("histories")
    (root / "wear").mkdir()
    (root / "healthy").mkdir()
    for k in range(N_WEAR + N_HEALTHY):
        s = res.to_samples(k)
        if k < N_WEAR:
            s = Samples(t=s.t + T0_UNIX + k * DAY, q=s.q, f=s.f, v=s.v, q_ref=s.q_ref,
                        axis_names=s.axis_names)
            # names in reverse time order: the UNIX start time must rule
            write_recording(s, root / "wear" / f"machine_{N_WEAR - k:02d}.parquet")
        else:
            s = Samples(t=s.t, q=s.q, f=s.f, axis_names=s.axis_names)
            write_recording(s, root / "healthy" / f"run_{k - N_WEAR}.csv")
    return {"wear": root / "wear", "healthy": root / "healthy"}


BREAK_SEGMENTS, BREAK_SEGMENT, BREAK_TRIM = 9, 14.0, 2.0  # [-], [s], [s]
BREAK_T = BREAK_SEGMENTS * BREAK_SEGMENT / 2.0  # 63 s


@pytest.fixture(scope="module")
def break_run(tmp_path_factory) -> Path:
    """One 126-s run on the circle; Coulomb friction of y doubles at t = 63 s."""
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.faults import AbruptFault
    from plant.trajectories import Circle

    scenario = Scenario(plant=_noisy_xy_table(), trajectory=Circle(),
                        controller=ControllerConfig(kind="pd"),
                        duration=BREAK_SEGMENT + BREAK_TRIM, seed=5)
    faults = []
    for k in range(BREAK_SEGMENTS):
        lo = k * BREAK_SEGMENT
        if BREAK_T < lo:
            faults.append((AbruptFault(axis="y", parameter="coulomb", t_start=0.0, factor=2.0),))
        elif BREAK_T < lo + BREAK_SEGMENT:
            t_local = BREAK_TRIM + BREAK_T - lo
            faults.append((AbruptFault(axis="y", parameter="coulomb", t_start=t_local,
                                       factor=2.0),))
        else:
            faults.append(())
    sim = run_scenario(scenario, faults_per_run=tuple(faults)).sim
    keep = sim.t >= BREAK_TRIM - 1e-9
    q = np.concatenate([sim.q[k][keep] for k in range(BREAK_SEGMENTS)])
    f = np.concatenate([sim.f[k][keep] for k in range(BREAK_SEGMENTS)])
    steps = np.abs(np.diff(q, axis=0)).max(axis=1)
    n = int(keep.sum())
    joins = steps[n - 1 :: n]
    # a join moves about one ordinary step (0.63 m/s * 1 ms; measured 1.06 steps): the
    # circle continues on the periodic steady state
    assert joins.max() <= 1.5 * np.delete(steps, np.arange(n - 1, steps.size, n)).max()
    t = np.arange(q.shape[0]) * sim.dt
    path = tmp_path_factory.mktemp("long") / "break.parquet"
    write_recording(Samples(t=t, q=q, f=f, axis_names=sim.axis_names), path)
    return path


@pytest.fixture(scope="module")
def wear_report(histories, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "analyze"
    return analyze([histories["wear"]], out_dir=out, workers=2)


# -- behaviour on simulated histories ---------------------------------------------------
@pytest.mark.slow
def test_wear_across_runs_is_wear_of_x_viscous(wear_report) -> None:
    r = wear_report
    assert r.ordering == "unix_start_time" and r.time_base == "unix"
    assert [Path(x.source.path).name for x in r.runs][:2] == ["machine_16.parquet",
                                                               "machine_15.parquet"]
    assert r.status == {"x": "wear", "y": "healthy"}
    assert len(r.alarms) == 1
    a = r.alarms[0]
    assert (a["axis"], a["parameter"], a["kind"], a["direction"]) == ("x", "viscous", "wear", "up")
    # the ramp starts at run 5 (factor 1.00) and reaches 1.04 at run 6; its middle is
    # t = T0 + 5 days + 10 s. Measured error 7.4 s; tolerance one run interval.
    true_onset = T0_UNIX + WEAR_FROM * DAY + RUN / 2
    assert abs(a["onset"] - true_onset) < DAY
    # run 5 is the last at the old level: the ramp starts in it, or in the day after it
    # (a ramp may start inside a gap between samples), where the change is first seen in
    # run 6 and the alarm names both (measured: 2.6 h after run 5 began, the interval
    # from 4.2 to 5.9 days)
    five, six = (f"machine_{N_WEAR - k:02d}.parquet" for k in (WEAR_FROM, WEAR_FROM + 1))
    if "onset_between_runs" in a:
        assert [Path(x).name for x in a["onset_between_runs"]] == [five, six]
        assert a["run"].endswith(six)
    else:
        assert a["run"].endswith(five)
    assert a["part"] == "lubricant"
    # 10 runs of +4 % on 20 N s/m (+ the absorbed sqrt term): about +8 N s/m; measured 7.2
    assert 5.0 < a["magnitude"] < 10.0
    assert a["slope"] > 0 and a["remaining_life"]["value"] > 0


@pytest.mark.slow
def test_break_in_a_long_run_is_a_break_of_y_coulomb(break_run) -> None:
    r = analyze([break_run], machine_config=MachineConfig(window=2.0), workers=1)
    assert r.ordering == "file_name" and r.time_base == "consecutive"
    assert r.status == {"x": "healthy", "y": "break"}
    assert len(r.alarms) == 1
    a = r.alarms[0]
    assert (a["axis"], a["parameter"], a["kind"], a["direction"]) == ("y", "coulomb", "break", "up")
    # measured onset error 1.0 s (the window holding the break is half changed);
    # tolerance one window
    assert abs(a["onset"] - BREAK_T) <= 2.0
    # true change +4 N (4 -> 8 N); measured 4.03 N
    np.testing.assert_allclose(a["magnitude"], 4.0, rtol=0.1)
    # the baseline ends when every monitored parameter has 20 excited estimates (here
    # the first 20 windows of 2 s, inside the first third)
    assert r.baseline["n_estimates"] == 20 and r.baseline["t_end"] < BREAK_T


@pytest.mark.slow
def test_healthy_history_gives_no_alarm(histories) -> None:
    r = analyze([histories["healthy"]], workers=2)
    assert r.ordering == "file_name"
    assert [Path(x.source.path).name for x in r.runs][:3] == ["run_0.csv", "run_1.csv",
                                                               "run_2.csv"]
    assert r.alarms == ()
    assert r.status == {"x": "healthy", "y": "healthy"}
    # runs laid end to end, 3 windows apart
    gaps = [r.runs[k].t_first + r.offsets[k] - (r.runs[k - 1].t_last + r.offsets[k - 1])
            for k in range(1, len(r.runs))]
    # 3 windows of the window chosen from the data
    np.testing.assert_allclose(gaps, 3.0 * r.config.window, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_json_document_and_report_folder(wear_report) -> None:
    doc = wear_report.to_json_dict()
    text = json.dumps(doc, allow_nan=False)
    assert set(doc) >= {"health", "alarms", "runs", "trends", "history", "model", "settings"}
    for axis, h in doc["health"].items():
        assert h["status"] in {"healthy", "break", "wear", "insufficient_excitation"}, axis
    for a in doc["alarms"]:
        assert {"axis", "parameter", "kind", "onset", "magnitude", "part", "run"} <= set(a)
        assert a["parameter"] in PARAMETER_NAMES and a["kind"] in {"break", "wear"}
    assert len(doc["runs"]) == N_WEAR and {"source", "theta", "std", "t_start"} <= set(
        doc["runs"][0])
    out = wear_report.out_dir
    names = sorted(p.name for p in out.iterdir())
    assert names == ["estimates.csv", "estimates.parquet", "report.json", "trend_x.png",
                     "trend_y.png"]
    assert json.loads((out / "report.json").read_text())["alarms"] == json.loads(text)["alarms"]
    csv = pd.read_csv(out / "estimates.csv")
    pq = pd.read_parquet(out / "estimates.parquet")
    n_windows = sum(run.n_windows for run in wear_report.runs)
    assert len(csv) == len(pq) == wear_report.estimates.n_rows == n_windows
    for col in ("t", "source", "theta_hat_viscous_x", "theta_std_viscous_x",
                "excitation_viscous_x", "baseline"):
        assert col in csv.columns
    np.testing.assert_allclose(csv["theta_hat_viscous_x"], pq["theta_hat_viscous_x"],
                               rtol=1e-15)
    for png in ("trend_x.png", "trend_y.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_result_does_not_depend_on_worker_count(histories) -> None:
    one = analyze([histories["healthy"]], workers=1)
    two = analyze([histories["healthy"]], workers=2)
    np.testing.assert_array_equal(one.estimates.theta, two.estimates.theta)
    np.testing.assert_array_equal(one.estimates.std, two.estimates.std)
    assert one.to_json_dict() == two.to_json_dict()


@pytest.mark.slow
def test_dask_cluster_gives_the_local_result(histories) -> None:
    distributed = pytest.importorskip("dask.distributed")
    local = analyze([histories["wear"]], workers=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = analyze([histories["wear"]], scheduler=cluster.scheduler_address)
    np.testing.assert_array_equal(local.estimates.theta, remote.estimates.theta)
    np.testing.assert_array_equal(local.estimates.excitation, remote.estimates.excitation)
    assert local.to_json_dict() == remote.to_json_dict()


def test_missing_dask_is_a_clear_error(tmp_path, monkeypatch) -> None:
    path = _synthetic(tmp_path / "a.parquet")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(ImportError, match=r"dask\[distributed\]"):
        analyze([path], scheduler="tcp://127.0.0.1:1")


# -- fast synthetic recordings -----------------------------------------------------------
def _synthetic(path: Path, *, t0: float = 0.0, duration: float = 12.0, coulomb: float = 5.0,
               seed: int = 0, extra: dict[str, object] | None = None,
               axis: str = "x") -> Path:
    """A 1-axis recording of f = 4 ddq + Fc tanh(dq / 1e-3) + 20 dq + 0.2 N noise."""
    t = np.arange(0.0, duration, 0.001)
    q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    dq = np.gradient(q, t, axis=0)
    f = 4.0 * np.gradient(dq, t, axis=0) + coulomb * np.tanh(dq / 1e-3) + 20.0 * dq
    f = f + np.random.default_rng(seed).normal(0.0, 0.2, f.shape)
    cols = {k: np.full(t.size, v, dtype=object if isinstance(v, str) else None)
            for k, v in (extra or {}).items()}
    write_recording(Samples(t=t + t0, q=q, f=f, axis_names=(axis,), extra=cols), path)
    return path


FAST = MachineConfig(window=1.0)


def test_one_synthetic_run_recovers_its_parameters(tmp_path) -> None:
    r = analyze([_synthetic(tmp_path / "one.parquet", duration=30.0)], workers=1)
    assert r.labels == ("inertia_x", "coulomb_x", "viscous_x")
    got = r.runs[0].theta_dict()
    np.testing.assert_allclose([got["inertia_x"], got["coulomb_x"], got["viscous_x"]],
                               [4.0, 5.0, 20.0], rtol=0.01)
    # at the defaults: 0.3-s windows (the shortest, 10 samples per parameter, already
    # excited enough), 100 estimates
    assert r.config.window == pytest.approx(0.3) and r.estimates.n_rows == 100
    assert r.status == {"x": "healthy"}
    # excitation is relative to the first run's motion: measured median 0.75 in
    # 0.3-s windows of this 2-s motion
    assert 0.6 < float(np.median(r.estimates.excitation)) <= 1.0


@pytest.mark.parametrize(
    ("extra", "rule", "order"),
    [
        ({"date": ["2024-03-02T08:00:00", "2024-03-01T08:00:00", "2024-03-03T08:00:00"]},
         "date_column", [1, 0, 2]),
        ({"run": [30, 4, 100]}, "run_column", [1, 0, 2]),
        ({}, "file_name", [0, 1, 2]),
    ],
)
def test_history_order_rule(tmp_path, extra, rule, order) -> None:
    names = ["m_2.csv", "m_10.csv", "m_9.parquet"]
    name_order = [0, 2, 1]  # natural order: m_2, m_9, m_10
    for k, name in enumerate(names):
        _synthetic(tmp_path / name, seed=k, duration=3.0,
                   extra={key: values[k] for key, values in extra.items()})
    r = analyze([tmp_path], machine_config=FAST, workers=1)
    assert r.ordering == rule
    expected = order if extra else name_order
    assert [Path(x.source.path).name for x in r.runs] == [names[i] for i in expected]


def test_unix_runs_must_not_overlap(tmp_path) -> None:
    _synthetic(tmp_path / "a.parquet", t0=T0_UNIX)
    _synthetic(tmp_path / "b.parquet", t0=T0_UNIX + 5.0)
    with pytest.raises(ValueError, match="b.parquet: starts at .* before .*a.parquet ends"):
        analyze([tmp_path], machine_config=FAST, workers=1)


def test_short_history_reports_not_enough_baseline(tmp_path) -> None:
    r = analyze([_synthetic(tmp_path / "short.csv", duration=8.0)], machine_config=FAST,
                workers=1)
    assert r.status == {"x": "not_enough_baseline"}
    # 8 one-second windows: the baseline may take at most half (4 s), far from 20
    assert r.baseline["n_estimates"] <= 4
    h = r.health["x"]
    assert h["baseline_needed"] > 10.0 and "more of healthy" in h["reason"]
    assert r.baseline["uncalibrated"]


# -- machine config ----------------------------------------------------------------------
def test_config_defaults_and_keys(tmp_path) -> None:
    path = tmp_path / "machine.toml"
    path.write_text(
        "[model]\nspatial_frequency = [52.36]\ndirection_dependent = true\nterms = ['offset']\n"
        "[identification]\nwindow = 1.0\n[baseline]\nfraction = 0.3\nmin_samples = 10\n"
        "[monitor]\nfalse_alarm_hours = 1000.0\nmin_change_abs = { coulomb = 0.5 }\n"
        "[causes.coulomb.up]\npart = 'linear guide'\ncauses = ['damaged carriage']\n"
    )
    c = load_machine_config(path)
    assert c.filters.rest_speed is None  # 3 v_eps of the model
    assert c.window == 1.0 and c.baseline_fraction == 0.3 and c.baseline_min_samples == 10
    assert c.model.fitted_parameters == ("inertia", "coulomb", "viscous", "periodic")
    assert c.monitor.false_alarm_hours == 1000.0 and c.monitor.sample_period is None
    assert c.causes.lookup("coulomb", "up").part == "linear guide"
    r = analyze([_synthetic(tmp_path / "a.parquet", duration=15.0)], machine_config=path,
                workers=1)
    assert r.labels == ("inertia_x", "coulomb_pos_x", "coulomb_neg_x", "viscous_pos_x",
                        "viscous_neg_x", "periodic_sin_pos_x", "periodic_sin_neg_x",
                        "periodic_cos_pos_x", "periodic_cos_neg_x", "offset_x")
    assert set(r.health["x"]["parameters"]) == {"coulomb_pos", "coulomb_neg", "viscous_pos",
                                                "viscous_neg", "periodic_pos", "periodic_neg"}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[model]\ncolomb = 1\n", r"m\.toml: \[model\] unknown key\(s\) \['colomb'\]"),
        ("[modle]\n", r"m\.toml: unknown table\(s\) \['modle'\]"),
        ("[model]\nmechanism = 'gantry'\n", r"\[model\] mechanism must be one of"),
        ("[model]\nparameters = ['periodic']\n", r"\[model\] parameters lists 'periodic' but no"),
        ("[model]\nv_eps = -1.0\n", r"\[model\] v_eps must be > 0 \[m/s or rad/s\]"),
        ("[model]\nterms = ['stiction']\n", r"\[model\] terms: unknown term 'stiction'"),
        ("[filters]\ndecimation = 0\n", r"\[filters\] decimation must be an integer >= 1"),
        ("[filters]\nrest_speed = -0.001\n", r"m\.toml: \[filters\] rest_speed must be >= 0"),
        ("[identification]\nwindow = 0.0\n", r"\[identification\] window must be > 0 \[s\]"),
        ("[identification]\nwindw = 1.0\n", r"\[identification\] unknown key\(s\) \['windw'\]"),
        ("[baseline]\nfraction = 1.5\n", r"\[baseline\] baseline_fraction must be in \(0, 1\)"),
        ("[monitor]\nfalse_alarm_hours = -1.0\n", r"\[monitor\] false_alarm_hours must be > 0"),
        ("[monitor]\nsample_period = 0.1\n", r"\[monitor\] key 'sample_period' cannot be set"),
        ("[monitor]\nparameters = ['periodic']\n", r"include none of the fitted model"),
        ("[model\n", r"m\.toml: not valid TOML"),
        ("[baseline]\nduration = -5.0\n",
         r"m\.toml: \[baseline\] baseline_duration must be > 0 \[s\]"),
        ("[baseline]\nduration = 'long'\n", r"\[baseline\] baseline_duration must be a number"),
        ("[baseline]\nlength = 5.0\n", r"\[baseline\] unknown key\(s\) \['length'\]"),
        ("controller = 3\n", r"m\.toml: \[controller\] must be a table"),
        ("[controller]\nkind = 'pid'\n[monitor]\nbaseline_duration = 9.0\n",
         r"\[monitor\] key 'baseline_duration' cannot be set: .*\[baseline\] duration"),
    ],
)
def test_bad_config_names_file_table_and_key(tmp_path, text, match) -> None:
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_machine_config(path)


def test_config_baseline_duration_and_controller_table(tmp_path) -> None:
    path = tmp_path / "machine.toml"
    path.write_text("[baseline]\nduration = 30\n[controller]\nkind = 'cascade_pp'\n"
                    "kp = [40.0, 50.0]\n[controller.filter]\ncutoff = 200.0\n")
    c = load_machine_config(path)
    assert c.baseline_duration == 30.0 and isinstance(c.baseline_duration, float)
    assert c.controller["kind"] == "cascade_pp" and c.controller["kp"] == (40.0, 50.0)
    assert c.controller["filter"]["cutoff"] == 200.0
    with pytest.raises(TypeError):
        c.controller["kind"] = "pid"  # read-only
    with pytest.raises(TypeError):
        c.controller["filter"]["cutoff"] = 1.0
    doc = c.to_dict()
    assert doc["baseline"]["duration"] == 30.0
    assert doc["controller"] == {"kind": "cascade_pp", "kp": [40.0, 50.0],
                                 "filter": {"cutoff": 200.0}}
    plain = machine_config_from_mapping({})
    assert plain.controller is None and plain.baseline_duration is None
    assert plain.to_dict()["controller"] is None
    with pytest.raises(ValueError, match="controller must be a table, got int"):
        MachineConfig(controller=3)
    with pytest.raises(ValueError, match=r"baseline_duration must be > 0 \[s\], got 0"):
        MachineConfig(baseline_duration=0)


def test_model_config_checks_values() -> None:
    with pytest.raises(ValueError, match="axis_units must be 'm' or 'rad'"):
        ModelConfig(axis_units="deg")
    with pytest.raises(ValueError, match="axes must be unique"):
        ModelConfig(axes=("x", "x"))
    with pytest.raises(ValueError, match="not a per-axis parameter of a two_link_arm"):
        ModelConfig(mechanism="two_link_arm", parameters=("inertia", "coulomb"))
    assert machine_config_from_mapping({}).model.fitted_parameters == (
        "inertia", "coulomb", "viscous")


def test_config_axes_must_exist(tmp_path) -> None:
    path = _synthetic(tmp_path / "a.parquet")
    config = MachineConfig(model=ModelConfig(axes=("x", "z")), window=1.0)
    with pytest.raises(ValueError, match=r"a\.parquet: \[model\] axes: \['z'\] not in the rec"):
        analyze([path], machine_config=config, workers=1)


# -- bad input ---------------------------------------------------------------------------
def test_missing_path(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.csv: no such file or folder"):
        analyze([tmp_path / "nope.csv"], out_dir=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_unreadable_recordings_name_the_file(tmp_path) -> None:
    (tmp_path / "garbage.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(ValueError, match="garbage.parquet: not a readable Parquet"):
        analyze([tmp_path / "garbage.parquet"], workers=1)
    bad = tmp_path / "nof.csv"
    bad.write_text("t,q_x,g_x\n0.0,0.0,1.0\n0.001,0.0,1.0\n")
    with pytest.raises(ValueError, match="nof.csv: column .q_x. has no matching force column"):
        analyze([bad], workers=1)
    nan = tmp_path / "nan.csv"
    rows = "\n".join(f"{k * 0.001},0.0,{'nan' if k == 7 else 1.0}" for k in range(20))
    nan.write_text("t,q_x,f_x\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"nan.csv: column 'f_x', data row 8"):
        analyze([nan], workers=1)
    other = tmp_path / "other.mat"
    import scipy.io

    scipy.io.savemat(other, {"a": np.zeros(3)})
    with pytest.raises(ValueError, match="other.mat: a .mat file that is neither an EMPS"):
        analyze([other], workers=1)
    with pytest.raises(ValueError, match=r"notes.txt: unknown recording format '\.txt'"):
        (tmp_path / "notes.txt").write_text("hello")
        analyze([tmp_path / "notes.txt"])


def test_too_short_recordings_are_skipped_with_a_warning(tmp_path) -> None:
    tiny = _synthetic(tmp_path / "tiny.csv", duration=0.2)
    with pytest.raises(ValueError, match="no recording is long enough .*tiny.csv: .*too short"):
        analyze([tiny], workers=1)
    runs = [_synthetic(tmp_path / f"r{k}.parquet", seed=k) for k in range(2)]
    r = analyze([runs[0], tiny, runs[1]], machine_config=FAST, workers=1)
    assert [Path(x.source.path).name for x in r.runs] == ["r0.parquet", "r1.parquet"]
    assert [Path(x.source.path).name for x in r.skipped] == ["tiny.csv"]
    assert any(w.startswith(f"skipped {tiny}: ") for w in r.warnings)
    assert r.to_json_dict()["skipped_runs"][0]["n_samples"] == 200


def test_folder_without_recordings(tmp_path) -> None:
    (tmp_path / "readme.md").write_text("nothing here")
    with pytest.raises(ValueError, match="no recordings in this folder"):
        analyze([tmp_path])


def test_recordings_of_two_machines_are_refused(tmp_path) -> None:
    _synthetic(tmp_path / "a.parquet", axis="x")
    _synthetic(tmp_path / "b.parquet", axis="y")
    with pytest.raises(ValueError, match=r"b\.parquet: axes \['y'\] differ from the history's"):
        analyze([tmp_path], machine_config=FAST, workers=1)


def test_bad_input_in_a_worker_process_writes_nothing(tmp_path) -> None:
    (tmp_path / "in").mkdir()
    for k in range(3):
        _synthetic(tmp_path / "in" / f"r{k}.csv", seed=k)
    (tmp_path / "in" / "r1.csv").write_text("t,q_x,f_x\n0.0,0.0,1.0\n0.001,0.0,x\n")
    with pytest.raises(ValueError, match=r"r1\.csv: column 'f_x'"):
        analyze([tmp_path / "in"], out_dir=tmp_path / "out", workers=2, machine_config=FAST)
    assert not (tmp_path / "out").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


# -- real data sets ----------------------------------------------------------------------
def test_real_data_sets_are_detected() -> None:
    emps, kuka = REAL / "emps", REAL / "kuka_kr300_weigand"
    schunk = REAL / "schunk_6dof_liu_althoff"
    if not (emps.is_dir() and kuka.is_dir() and schunk.is_dir()):
        pytest.skip("real data sets not present")
    assert {s.kind for s in find_recordings([emps])} == {"emps"}
    assert {s.kind for s in find_recordings([kuka])} == {"kuka"}
    measurements = find_recordings([schunk])
    assert len(measurements) == 100 and measurements[1].name == "measurement_2"
    assert find_recordings([schunk / "measurement_7"])[0].kind == "schunk"
    cranfield = REAL / "cranfield_linear_actuator" / "normal.csv"
    if cranfield.is_file():
        assert find_recordings([cranfield])[0].kind == "cranfield"


def test_emps_history_is_identified(tmp_path) -> None:
    emps = REAL / "emps"
    if not emps.is_dir():
        pytest.skip("EMPS data not present")
    config = machine_config_from_mapping(
        {"model": {"terms": ["offset"], "v_eps": 1e-4}, "identification": {"window": 2.0}})
    r = analyze([emps], machine_config=config, workers=1)
    names = [Path(x.source.path).name for x in r.runs]
    assert names == ["DATA_EMPS.mat", "DATA_EMPS_PULSES.mat"]
    got = r.runs[0].theta_dict()
    # IDIM-LS on DATA_EMPS (published 95.1 kg, 20.4 N, 203.5 N s/m); v_eps 1e-4 m/s
    np.testing.assert_allclose([got["inertia_x"], got["coulomb_x"], got["viscous_x"]],
                               [95.11, 20.39, 203.5], rtol=0.02)
    assert r.estimates.n_rows > 20 and all(math.isfinite(x) for x in r.estimates.t)
    assert r.status["x"] in STATUSES
