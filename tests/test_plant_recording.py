"""Tests of plant.recording: the recording format, its round trip and its validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from plant.recording import (
    INTERPOLATED,
    Samples,
    check_sampling,
    iter_recording,
    read_recording,
    write_recording,
)


@pytest.fixture
def samples() -> Samples:
    """Two axes (one revolute), every optional column, extras of several dtypes."""
    rng = np.random.default_rng(7)
    n = 50
    t = 1.7e9 + np.arange(n) * 0.001  # UNIX time
    return Samples(
        t=t,
        q=rng.normal(size=(n, 2)),
        f=rng.normal(size=(n, 2)),
        v=rng.normal(size=(n, 2)),
        q_ref=rng.normal(size=(n, 2)),
        axis_names=("x", "j2"),
        axis_units=("m", "rad"),
        extra={
            "temperature": 20.0 + rng.normal(size=n),
            "run": np.array(["run-a"] * 25 + ["run-b"] * 25, dtype=object),
            "cycle": np.arange(n) // 10,
            "moving": np.arange(n) % 2 == 0,
            "theta_hat_coulomb_x": np.linspace(0.0, 4.0, n),
            "theta_true_coulomb_x": np.full(n, 4.0),
        },
        extra_units={"temperature": "degC", "theta_hat_coulomb_x": "N"},
        source="fixture",
    )


def _assert_same(a: Samples, b: Samples) -> None:
    for name in ("t", "q", "f", "v", "q_ref"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.axis_names == b.axis_names
    assert a.axis_units == b.axis_units
    assert a.force_units == b.force_units
    assert list(a.extra) == list(b.extra)
    for k in a.extra:
        np.testing.assert_array_equal(a.extra[k], b.extra[k], err_msg=k)
    assert dict(a.extra_units) == dict(b.extra_units)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_keeps_numbers_units_and_extras(
    samples: Samples, tmp_path: Path, suffix: str
) -> None:
    path = tmp_path / f"run{suffix}"
    write_recording(samples, path)
    back = read_recording(path)
    _assert_same(samples, back)
    assert back.source == str(path)
    assert back.to_frame().attrs["units"]["v_j2"] == "rad/s"
    assert back.to_frame().attrs["units"]["f_j2"] == "N m"


def test_frame_column_order_is_the_recording_format(samples: Samples) -> None:
    cols = list(samples.to_frame().columns)
    assert cols[:9] == ["t", "q_x", "v_x", "f_x", "q_ref_x", "q_j2", "v_j2", "f_j2", "q_ref_j2"]


def test_simulator_style_frame_with_theta_columns_round_trips(tmp_path: Path) -> None:
    n = 20
    df = pd.DataFrame(
        {
            "t": np.arange(n) * 0.001,
            "q_x": np.linspace(0, 1, n),
            "v_x": np.ones(n),
            "f_x": np.zeros(n),
            "q_ref_x": np.linspace(0, 1, n),
            "q_y": np.zeros(n),
            "v_y": np.zeros(n),
            "f_y": np.ones(n),
            "q_ref_y": np.zeros(n),
            "theta_hat_coulomb_y": np.linspace(3, 4, n),
            "theta_true_coulomb_y": np.full(n, 4.0),
        }
    )
    df.attrs["units"] = {"theta_hat_coulomb_y": "N", "theta_true_coulomb_y": "N"}
    path = tmp_path / "sim.parquet"
    write_recording(df, path)
    back = read_recording(path)
    assert back.axis_names == ("x", "y")
    np.testing.assert_array_equal(back.q_ref[:, 0], df["q_ref_x"])
    np.testing.assert_array_equal(back.extra["theta_hat_coulomb_y"], df["theta_hat_coulomb_y"])
    assert back.extra_units["theta_true_coulomb_y"] == "N"


def test_optional_columns_must_be_given_for_every_axis_or_none() -> None:
    df = pd.DataFrame({"t": [0.0, 1.0], "q_x": [0.0] * 2, "f_x": [0.0] * 2, "v_x": [0.0] * 2})
    df["q_y"] = 0.0
    df["f_y"] = 0.0
    with pytest.raises(ValueError, match=r"columns \['v_y'\] are missing while \['v_x'\] are"):
        Samples.from_frame(df, source="partial.csv")


def test_samples_arrays_are_owned_and_read_only(samples: Samples) -> None:
    q = np.zeros((3, 1))
    s = Samples(t=np.arange(3.0), q=q, f=np.zeros((3, 1)), axis_names=("x",))
    q[0, 0] = 5.0
    assert s.q[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        s.q[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        samples.extra["temperature"][0] = 1.0
    with pytest.raises(TypeError):
        samples.extra["new"] = np.zeros(50)  # type: ignore[index]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"q": np.zeros((3, 2))}, r"q must have shape \(n_samples, n_dof\) = \(3, 1\)"),
        ({"t": np.array([0.0, 2.0, 1.0])}, "t must be strictly increasing"),
        ({"f": np.array([[0.0], [np.nan], [0.0]])}, r"f must be finite, got nan at index \(1, 0\)"),
        ({"axis_units": ("deg",)}, "axis_units must be one of"),
        ({"extra": {"temp": np.zeros(2)}}, "extra column 'temp' must have shape"),
        ({"extra": {"q_x": np.zeros(3)}}, "clashes"),
        ({"axis_names": ("x", "x")}, "unique"),
    ],
)
def test_samples_refuses_bad_arrays(kwargs: dict, match: str) -> None:
    base = {"t": np.arange(3.0), "q": np.zeros((3, 1)), "f": np.zeros((3, 1)), "axis_names": ("x",)}
    if kwargs.get("axis_names") == ("x", "x"):
        base.update(q=np.zeros((3, 2)), f=np.zeros((3, 2)))
    with pytest.raises(ValueError, match=match):
        Samples(**{**base, **kwargs})


def test_rows_cuts_every_column(samples: Samples) -> None:
    part = samples.rows(10, 20)
    assert part.n_samples == 10
    np.testing.assert_array_equal(part.q, samples.q[10:20])
    np.testing.assert_array_equal(part.extra["run"], samples.extra["run"][10:20])


# -- atomic writing ------------------------------------------------------------------
def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(
    samples: Samples, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "run.parquet"
    write_recording(samples, path)
    before = path.read_bytes()

    def broken(self: pd.DataFrame, *args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", broken)
    with pytest.raises(OSError, match="disk full"):
        write_recording(samples.rows(0, 5), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.parquet"]


def test_invalid_frame_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    with pytest.raises(ValueError, match="missing column 't'"):
        write_recording(pd.DataFrame({"q_x": [0.0], "f_x": [0.0]}), path)
    assert not path.exists()


def test_unknown_suffix_is_refused(samples: Samples, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"unknown recording format '\.txt'"):
        write_recording(samples, tmp_path / "run.txt")
    with pytest.raises(ValueError, match=r"unknown recording format '\.xlsx'"):
        read_recording(tmp_path / "run.xlsx")


# -- validation errors on crafted bad files ------------------------------------------
def _csv(tmp_path: Path, text: str, name: str = "bad.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = "t,q_x,f_x\n0.000,0.0,1.0\n0.001,0.1,1.0\n0.002,0.2,1.0\n0.003,0.3,1.0\n0.004,0.4,1.0\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,q_x,f_x\n0,0,0\n", r"bad\.csv: missing column 't'"),
        ("t,temperature\n0,20\n", r"bad\.csv: no axis: expected columns q_<axis> and f_<axis>"),
        ("t,q_x,f_x,q_y\n0,0,0,0\n", r"column 'q_y' has no matching force column 'f_y'"),
        ("t,q_x,f_x,v_z\n0,0,0,0\n", r"column 'v_z' has no matching position column 'q_z'"),
        ("t,q_x,f_x,f_z\n0,0,0,0\n", r"column 'f_z' has no matching position column"),
        (
            GOOD.replace("0.002,0.2,1.0", "0.002,0.2,abc"),
            r"column 'f_x', data row 3 \(1-based\): non-numeric value 'abc'",
        ),
        (
            GOOD.replace("0.003,0.3,1.0", "0.003,,1.0"),
            r"column 'q_x', data row 4 \(1-based\): missing value nan",
        ),
        (
            GOOD.replace("0.001,0.1,1.0", "0.001,0.1,inf"),
            r"column 'f_x', data row 2 \(1-based\): missing value inf",
        ),
        (
            GOOD.replace("0.003,", "0.002,"),
            r"column 't', data row 4 \(1-based\): duplicated timestamp 0.002 "
            r"\(same as data row 3",
        ),
        (
            GOOD.replace("0.003,", "0.0015,"),
            r"column 't', data row 4 \(1-based\): timestamps must increase, got 0.0015 after 0.002",
        ),
        (
            GOOD.replace("0.004,", "0.0047,"),
            r"column 't', data row 5 \(1-based\): irregular sampling, step 0.0017 s",
        ),
        (GOOD.replace("0.002,", ","), r"column 't', data row 3 \(1-based\): missing or infinite"),
        ("t,q_x,f_x\n", r"bad\.csv: no data rows"),
        ("# units: t=s; q_x=deg\n" + GOOD, r"column 'q_x': unit must be one of \('m', 'rad'\)"),
        ("# a comment\n" + GOOD, r"bad\.csv: line 1: a comment line must read '# units:"),
        ("t,q_x,f_x,t\n0,0,0,0\n", r"bad\.csv: duplicated column name 't'"),
    ],
)
def test_each_validation_error_names_file_column_and_row(
    tmp_path: Path, text: str, match: str
) -> None:
    path = _csv(tmp_path, text)
    with pytest.raises(ValueError, match=match):
        read_recording(path)


def test_boolean_axis_column_is_refused(tmp_path: Path) -> None:
    path = _csv(tmp_path, "t,q_x,f_x\n0,True,1\n1,False,1\n")
    with pytest.raises(ValueError, match="column 'q_x': expected numbers, got a boolean column"):
        read_recording(path)


def test_parquet_errors_name_the_row_too(tmp_path: Path) -> None:
    df = pd.DataFrame({"t": [0.0, 0.1, 0.2], "q_x": ["0.0", "0.1", "x?"], "f_x": [0.0] * 3})
    path = tmp_path / "bad.parquet"
    df.to_parquet(path)
    with pytest.raises(ValueError, match=r"bad\.parquet: column 'q_x', data row 3 \(1-based\)"):
        read_recording(path)


def test_empty_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="empty file"):
        read_recording(_csv(tmp_path, ""))
    with pytest.raises(FileNotFoundError, match="no such recording file"):
        read_recording(tmp_path / "absent.csv")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet")
    with pytest.raises(ValueError, match=r"junk\.parquet: not a readable Parquet file"):
        read_recording(tmp_path / "junk.parquet")


# -- gaps and resampling -------------------------------------------------------------
def test_short_gaps_are_interpolated_and_flagged(tmp_path: Path) -> None:
    text = "t,q_x,f_x\n0.0,0.0,1\n0.1,,1\n0.2,,1\n0.3,3.0,nan\n0.4,4.0,5\n"
    s = read_recording(_csv(tmp_path, text), max_gap=0.35)
    np.testing.assert_allclose(s.q[:, 0], [0.0, 1.0, 2.0, 3.0, 4.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.f[:, 0], [1.0, 1.0, 1.0, 3.0, 5.0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.extra[INTERPOLATED], [False, True, True, True, False])


def test_long_gap_is_refused_with_its_length(tmp_path: Path) -> None:
    text = "t,q_x,f_x\n0.0,0.0,1\n0.1,,1\n0.2,,1\n0.3,3.0,1\n"
    with pytest.raises(
        ValueError,
        match=r"column 'q_x', data row 2 \(1-based\): gap of 2 missing value\(s\) "
        r"spans 0.3 s, longer than max_gap = 0.2 s",
    ):
        read_recording(_csv(tmp_path, text), max_gap=0.2)


def test_gap_at_the_start_cannot_be_interpolated(tmp_path: Path) -> None:
    text = "t,q_x,f_x\n0.0,,1\n0.1,1.0,1\n0.2,2.0,1\n"
    with pytest.raises(ValueError, match=r"data row 1 \(1-based\).*start of the recording"):
        read_recording(_csv(tmp_path, text), max_gap=1.0)


def test_irregular_sampling_is_resampled_when_asked(tmp_path: Path) -> None:
    text = "t,q_x,f_x,run\n0.0,0.0,0.0,a\n0.1,1.0,2.0,a\n0.25,2.5,5.0,b\n0.3,3.0,6.0,b\n"
    s = read_recording(_csv(tmp_path, text), resample_dt=0.05)
    np.testing.assert_allclose(s.t, np.arange(7) * 0.05, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.q[:, 0], np.arange(7) * 0.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.f[:, 0], np.arange(7) * 1.0, rtol=0, atol=1e-12)
    assert list(s.extra["run"]) == ["a", "a", "a", "a", "a", "b", "b"]  # held, not mixed


def test_sampling_too_coarse_for_the_analysis(tmp_path: Path) -> None:
    rows = "".join(f"{k * 0.04:.2f},{k * 0.001},0\n" for k in range(20))
    s = read_recording(_csv(tmp_path, "t,q_x,f_x\n" + rows, name="slow.csv"))
    check_sampling(s, 2.5)
    with pytest.raises(
        ValueError,
        match=r"slow\.csv: column 't': sampling period 0.04 s \(step between data rows 1 and 2\) "
        r"is too coarse for an analysis up to 10 Hz: it needs dt <= 0.01 s",
    ):
        check_sampling(s, 10.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_gap": -1.0}, "max_gap must be > 0"),
        ({"resample_dt": 0.0}, "resample_dt must be > 0"),
        ({"rtol_dt": 2.0}, r"rtol_dt must be in \(0, 1\)"),
        ({"axis_units": {"z": "m"}}, r"axis_units names axes \['z'\]"),
    ],
)
def test_bad_reading_options(tmp_path: Path, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        read_recording(_csv(tmp_path, GOOD), **kwargs)


def test_axis_units_option_makes_axes_revolute(tmp_path: Path) -> None:
    s = read_recording(_csv(tmp_path, GOOD), axis_units="rad")
    assert s.axis_units == ("rad",)
    assert s.force_units == ("N m",)


# -- chunked reading -----------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_iter_recording_equals_read_recording(
    samples: Samples, tmp_path: Path, suffix: str
) -> None:
    path = tmp_path / f"run{suffix}"
    write_recording(samples, path)
    chunks = list(iter_recording(path, chunk_rows=16))
    assert [c.n_samples for c in chunks] == [16, 16, 16, 2]
    np.testing.assert_array_equal(np.concatenate([c.q for c in chunks]), samples.q)
    np.testing.assert_array_equal(np.concatenate([c.t for c in chunks]), samples.t)
    assert chunks[0].axis_units == ("m", "rad")
    np.testing.assert_array_equal(
        np.concatenate([c.extra["run"] for c in chunks]), samples.extra["run"]
    )


def test_iter_recording_counts_rows_from_the_file_start(tmp_path: Path) -> None:
    rows = [f"{k * 0.001:.3f},0,0" for k in range(10)]
    rows[7] = "0.0075,0,0"  # irregular step in the second chunk
    path = _csv(tmp_path, "t,q_x,f_x\n" + "\n".join(rows) + "\n")
    with pytest.raises(ValueError, match=r"column 't', data row 8 \(1-based\): irregular"):
        list(iter_recording(path, chunk_rows=4))
    rows = [f"{k * 0.001:.3f},0,0" for k in range(10)]
    rows[4] = rows[3]  # duplicated timestamp across the chunk border (rows 4 and 5)
    path = _csv(tmp_path, "t,q_x,f_x\n" + "\n".join(rows) + "\n", name="dup.csv")
    with pytest.raises(ValueError, match=r"dup\.csv: column 't', data row 5 \(1-based\)"):
        list(iter_recording(path, chunk_rows=4))
