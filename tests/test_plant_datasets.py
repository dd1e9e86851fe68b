"""Tests of plant.datasets: readers of the real data sets into Samples.

The data are read from ../shared/data/real (never copied into the project); tests
that need a data set are skipped, with the path in the reason, when it is absent.
The bad-input tests craft small files in tmp_path and always run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from plant.datasets import (
    KUKA_AXES,
    SCHUNK_AXES,
    read_cranfield,
    read_emps,
    read_kuka,
    read_schunk,
    schunk_measurements,
)

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"


def _needs(folder: str) -> pytest.MarkDecorator:
    path = REAL / folder
    return pytest.mark.skipif(not path.is_dir(), reason=f"real data not found at {path}")


# -- EMPS ----------------------------------------------------------------------------
@_needs("emps")
def test_emps_force_is_drive_gain_times_voltage() -> None:
    mat = scipy.io.loadmat(REAL / "emps" / "DATA_EMPS.mat")
    s = read_emps(REAL / "emps" / "DATA_EMPS.mat")
    assert s.axis_names == ("x",) and s.axis_units == ("m",) and s.force_units == ("N",)
    assert s.n_samples == 24841 and s.dt == pytest.approx(1e-3, rel=1e-4)  # t has 2e-8 s jitter
    np.testing.assert_array_equal(s.q[:, 0], mat["qm"][:, 0])
    np.testing.assert_array_equal(s.q_ref[:, 0], mat["qg"][:, 0])
    np.testing.assert_allclose(s.f[:, 0], 35.15065188 * mat["vir"][:, 0], rtol=1e-9)
    assert s.v is None and "pulse_voltage" not in s.extra
    # SOURCE.md: force range -152.0 ... 145.5 N, rms 54.1 N
    assert s.f.min() == pytest.approx(-152.0, abs=0.1) and s.f.max() == pytest.approx(
        145.5, abs=0.1
    )


@_needs("emps")
def test_emps_pulses_file_keeps_the_pulse_as_a_voltage() -> None:
    s = read_emps(REAL / "emps" / "DATA_EMPS_PULSES.mat")
    assert set(np.unique(s.extra["pulse_voltage"])) == {0.0, 5.0}
    assert s.extra_units["pulse_voltage"] == "V"


def test_emps_missing_variable_names_file_and_variable(tmp_path: Path) -> None:
    path = tmp_path / "broken.mat"
    scipy.io.savemat(path, {"t": np.arange(5.0)[:, None], "qm": np.zeros((5, 1))})
    with pytest.raises(ValueError, match=r"broken\.mat: variable 'qg' is missing"):
        read_emps(path)


def test_emps_nan_names_the_variable_and_row(tmp_path: Path) -> None:
    n = 10
    qm = np.zeros((n, 1))
    qm[4] = np.nan
    path = tmp_path / "nan.mat"
    scipy.io.savemat(
        path,
        {"t": np.arange(n)[:, None] * 1e-3, "qm": qm, "qg": np.zeros((n, 1)),
         "vir": np.zeros((n, 1)), "gtau": np.array([[35.0]])},
    )  # fmt: skip
    with pytest.raises(
        ValueError, match=r"nan\.mat: column 'q_x' \(variable 'qm'\), data row 5 \(1-based\)"
    ):
        read_emps(path)


def test_emps_wrong_length_names_the_variable(tmp_path: Path) -> None:
    path = tmp_path / "short.mat"
    scipy.io.savemat(
        path,
        {"t": np.zeros((5, 1)), "qm": np.zeros((4, 1)), "qg": np.zeros((5, 1)),
         "vir": np.zeros((5, 1)), "gtau": np.array([[35.0]])},
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"short\.mat: variable 'qm' must be \(5,\)"):
        read_emps(path)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="absent.mat: no such file"):
        read_emps(tmp_path / "absent.mat")
    (tmp_path / "junk.mat").write_bytes(b"not a mat file at all")
    with pytest.raises(ValueError, match=r"junk\.mat: not a readable MATLAB file"):
        read_kuka(tmp_path / "junk.mat")


# -- KUKA ----------------------------------------------------------------------------
KUKA_A = "recording_2020-10-21_10s_FF_A_08ms.mat"


@_needs("kuka_kr300_weigand")
def test_kuka_is_in_rad_with_link_side_torque() -> None:
    path = REAL / "kuka_kr300_weigand" / KUKA_A
    mat = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    rec, ratio = mat["rec"], np.asarray(mat["para"].u)
    s = read_kuka(path)
    assert s.axis_names == KUKA_AXES and s.axis_units == ("rad",) * 6
    assert s.n_samples == 2501 and s.dt == pytest.approx(0.004, rel=1e-6)
    np.testing.assert_allclose(s.q, np.deg2rad(rec.act_pos_mot_deg.T), rtol=1e-12)
    np.testing.assert_allclose(s.v, np.deg2rad(rec.act_vel_mot_deg_per_s.T), rtol=1e-12)
    np.testing.assert_allclose(s.q_ref, np.deg2rad(rec.ref_pos_deg.T), rtol=1e-12)
    np.testing.assert_allclose(s.f, rec.act_torque_abs_nm.T * ratio, rtol=1e-12)
    np.testing.assert_array_equal(s.extra["tau_motor_a1"], rec.act_torque_abs_nm[0])
    assert "link_position_a3" in s.extra and "link_position_a4" not in s.extra
    motor = read_kuka(path, torque_side="motor")
    np.testing.assert_array_equal(motor.f, rec.act_torque_abs_nm.T)
    # SOURCE.md: motor torque rms per axis 3.56, 8.25, 12.36, 0.79, 2.31, 1.49 N m
    rms = np.sqrt(np.mean(motor.f**2, axis=0))
    np.testing.assert_allclose(rms, [3.56, 8.25, 12.36, 0.79, 2.31, 1.49], rtol=0, atol=0.01)


def test_kuka_bad_option_and_missing_struct(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="torque_side must be 'link' or 'motor'"):
        read_kuka(tmp_path / "x.mat", torque_side="gear")
    path = tmp_path / "norec.mat"
    scipy.io.savemat(path, {"other": np.zeros(3)})
    with pytest.raises(ValueError, match=r"norec\.mat: variable 'rec' is missing"):
        read_kuka(path)


# -- Schunk --------------------------------------------------------------------------
SCHUNK = REAL / "schunk_6dof_liu_althoff"


@_needs("schunk_6dof_liu_althoff")
def test_schunk_pairs_torque_row_k_with_state_k() -> None:
    folder = SCHUNK / "measurement_1"
    traj = np.loadtxt(folder / "trajectory.csv", delimiter=",")
    torque = np.loadtxt(folder / "input.csv", delimiter=",")
    time = np.loadtxt(folder / "time.csv", delimiter=",")
    s = read_schunk(folder)
    assert s.axis_names == SCHUNK_AXES and s.axis_units == ("rad",) * 6
    assert s.n_samples == len(traj) - 1 == len(torque)
    np.testing.assert_array_equal(s.t, time[:-1])
    np.testing.assert_array_equal(s.q, traj[:-1, :6])
    np.testing.assert_array_equal(s.v, traj[:-1, 6:])
    np.testing.assert_array_equal(s.f, torque)


@_needs("schunk_6dof_liu_althoff")
def test_schunk_measurements_are_listed_in_numeric_order() -> None:
    folders = schunk_measurements(SCHUNK)
    assert len(folders) == 100
    assert [p.name for p in folders[:3]] == ["measurement_1", "measurement_2", "measurement_3"]
    assert folders[-1].name == "measurement_100"


def _schunk_folder(tmp_path: Path, n: int = 5, n_input: int | None = None) -> Path:
    folder = tmp_path / "measurement_1"
    folder.mkdir()
    rows = "\n".join(",".join(["0.1"] * 12) for _ in range(n))
    (folder / "trajectory.csv").write_text(rows + "\n")
    (folder / "time.csv").write_text("\n".join(f"{k * 0.004:.3f}" for k in range(n)) + "\n")
    m = n - 1 if n_input is None else n_input
    (folder / "input.csv").write_text("\n".join(",".join(["1.0"] * 6) for _ in range(m)) + "\n")
    return folder


def test_schunk_row_counts_must_match(tmp_path: Path) -> None:
    folder = _schunk_folder(tmp_path, n=5, n_input=5)
    with pytest.raises(ValueError, match=r"input\.csv: expected 4 rows \(one fewer than"):
        read_schunk(folder)


def test_schunk_non_numeric_torque_names_file_column_and_row(tmp_path: Path) -> None:
    folder = _schunk_folder(tmp_path)
    lines = (folder / "input.csv").read_text().splitlines()
    lines[2] = "1.0,1.0,oops,1.0,1.0,1.0"
    (folder / "input.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(
        ValueError,
        match=r"column 'f_j3' \(input\.csv column 3\), data row 3 \(1-based\): "
        r"non-numeric value 'oops'",
    ):
        read_schunk(folder)


def test_schunk_wrong_width_and_missing_folder(tmp_path: Path) -> None:
    folder = _schunk_folder(tmp_path)
    (folder / "time.csv").write_text("0,1\n0.004,1\n")
    with pytest.raises(ValueError, match=r"time\.csv: expected 1 comma-separated columns, got 2"):
        read_schunk(folder)
    with pytest.raises(FileNotFoundError, match="no such measurement folder"):
        read_schunk(tmp_path / "measurement_9")


# -- Cranfield -----------------------------------------------------------------------
@_needs("cranfield_linear_actuator")
def test_cranfield_positions_in_metres_current_as_force_proxy() -> None:
    path = REAL / "cranfield_linear_actuator" / "normal.csv"
    s = read_cranfield(path)
    assert s.n_samples == 48600 and s.force_units == ("A",) and s.dt == pytest.approx(0.04)
    assert s.q_ref.min() == pytest.approx(0.02096) and s.q_ref.max() == pytest.approx(0.140)
    # SOURCE.md: mean current 0.775 A, position-error rms 1.46 mm
    assert s.f.mean() == pytest.approx(0.775, abs=0.001)
    assert np.sqrt(np.mean((s.q_ref - s.q) ** 2)) == pytest.approx(1.46e-3, abs=0.01e-3)
    assert set(np.unique(s.extra["load"]).round(2)) == {-392.27, 196.13, 392.27}  # N
    assert s.extra["cycle"].max() == 150 and s.extra["fault_stage"].max() == 0
    assert s.to_frame().attrs["units"]["f_x"] == "A"


def test_cranfield_broken_cycle_time_names_the_row(tmp_path: Path) -> None:
    head = "set_point,position_error,current,profile,load,run,fault_type,group,time\n"
    rows = [f"{20 + k},0.1,0.5,trap,20,1,0,1,{k * 0.04:.2f}" for k in range(6)]
    rows[4] = "24,0.1,0.5,trap,20,1,0,1,0.5"
    path = tmp_path / "bad_cycle.csv"
    path.write_text(head + "\n".join(rows) + "\n")
    with pytest.raises(ValueError, match=r"bad_cycle\.csv: column 'time', data row 5 \(1-based\)"):
        read_cranfield(path)
    path.write_text("set_point,current\n1,2\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['position_error'"):
        read_cranfield(path)
