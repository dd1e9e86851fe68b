"""Readers of the real data sets in ``shared/data/real`` into :class:`Samples`.

Each reader converts the data set's own variables and units to the recording
format (SI units, time-major, named axes) and validates the result like
:func:`plant.recording.read_recording`: errors name the file, the recording
column with the data set's variable it comes from, and the 1-based data row.

* :func:`read_emps`: EMPS electro-mechanical positioning system (Janot, Gautier,
  Brunot 2019), one prismatic axis named ``x`` (a ball-screw slide moving along its
  rail; there is no second axis to tell it from): q = ``qm`` [m] (motor encoder,
  expressed on the load side), q_ref = ``qg`` [m], f = ``gtau * vir`` [N] (drive
  voltage times the drive gain, the force on the load side). 1 kHz.
* :func:`read_kuka`: KUKA KR300 R2500 recordings (Weigand et al.), six revolute axes
  ``a1`` ... ``a6``, degrees converted to rad. q = motor-encoder position expressed on
  the link side, v = motor velocity on the link side, q_ref = reference. f is the
  measured motor torque ``act_torque_abs_nm`` multiplied by the gear ratio ``para.u``
  (``torque_side="link"``, the default): the link-side torque is the generalized
  force conjugate to the link-side position (f dq is the mechanical power), so the
  identified inertia and friction are link-side quantities [kg m^2], [N m] with
  reflected motor inertia and motor-side friction included (gear efficiency
  neglected). ``torque_side="motor"`` keeps the raw motor torque. The raw motor
  torque (``tau_motor_<axis>``) and the secondary link-side encoder of axes 1-3
  (``link_position_<axis>``) are kept as extras. 250 Hz.
* :func:`read_schunk`: one measurement folder of the Schunk 6-DOF arm (Liu,
  Althoff), revolute joints ``j1`` ... ``j6`` [rad], v from the logged angular
  velocity, f = motor torque (unit not stated by the source; N m presumed).
  ``input.csv`` has one row fewer than ``trajectory.csv``: its row k is the torque
  applied between state k and state k+1 (zero-order hold), so it is paired with
  state k and the last state row, which no torque follows, is dropped. 250 Hz.
* :func:`read_cranfield`: the Cranfield ball-screw actuator CSVs (25 Hz), axis
  ``x``: q = set_point - position_error [mm -> m], q_ref = set_point, f = drive
  current [A] (a stepper drive: a weak force proxy, unit "A"); the five motion
  cycles of each test follow each other in the file with part of the dwell cut
  out, so t is a synthetic continuous time base (row index * 0.04 s) and the
  extras ``cycle`` (the file's ``group``), ``run``, ``load`` [N] (from kgf),
  ``fault_stage`` (``fault_type``), ``cycle_time`` [s] (the file's ``time``) and
  ``profile`` say where each row belongs. Licence unverified: evaluation only.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.io

from .recording import Samples, _frame_to_samples, _numeric, _Where

KUKA_AXES: tuple[str, ...] = ("a1", "a2", "a3", "a4", "a5", "a6")
SCHUNK_AXES: tuple[str, ...] = ("j1", "j2", "j3", "j4", "j5", "j6")
EMPS_AXIS = "x"
_KGF = 9.80665  # [N / kgf]
_CRANFIELD_DT = 0.04  # [s]


def _load_mat(path: Path, **kwargs: object) -> dict:
    if not path.is_file():
        msg = f"{path}: no such file"
        raise FileNotFoundError(msg)
    try:
        return scipy.io.loadmat(path, **kwargs)
    except Exception as exc:  # scipy raises several types for a broken file
        msg = f"{path}: not a readable MATLAB file: {exc}"
        raise ValueError(msg) from exc


def _variable(path: Path, mat: dict, name: str) -> np.ndarray:
    if name not in mat:
        found = sorted(k for k in mat if not k.startswith("__"))
        msg = f"{path}: variable {name!r} is missing; found {found}"
        raise ValueError(msg)
    return np.asarray(mat[name])


def _column(path: Path, arr: np.ndarray, name: str, n: int | None) -> np.ndarray:
    """A MATLAB column or row vector as 1-D, length n when given."""
    arr = np.asarray(arr)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = f"({n},)" if n is not None else "a vector"
        msg = f"{path}: variable {name!r} must be {want} (a column), got shape {np.shape(arr)}"
        raise ValueError(msg)
    return arr


def read_emps(path: str | os.PathLike[str]) -> Samples:
    """Read ``DATA_EMPS.mat`` or ``DATA_EMPS_PULSES.mat`` into Samples (axis ``x``).

    q = qm [m], q_ref = qg [m], f = gtau * vir [N]. The PULSES file's ``pulses_N``
    (0 or 5, which SOURCE.md shows acts as +5 V on the drive voltage, not 5 N) is
    kept as the extra ``pulse_voltage`` [V].

    Examples
    --------
    >>> from pathlib import Path
    >>> p = Path(__file__).resolve().parents[1].parent / "shared/data/real/emps/DATA_EMPS.mat"
    >>> s = read_emps(p) if p.is_file() else None
    >>> (s.n_samples, s.axis_names, round(s.dt, 6)) if s else (24841, ('x',), 0.001)
    (24841, ('x',), 0.001)
    """
    path = Path(path)
    mat = _load_mat(path)
    t = _column(path, _variable(path, mat, "t"), "t", None)
    n = t.shape[0]
    qm = _column(path, _variable(path, mat, "qm"), "qm", n)
    qg = _column(path, _variable(path, mat, "qg"), "qg", n)
    vir = _column(path, _variable(path, mat, "vir"), "vir", n)
    gtau = np.asarray(_variable(path, mat, "gtau"), dtype=np.float64)
    if gtau.size != 1 or not np.isfinite(gtau).all() or not gtau.item() > 0:
        msg = f"{path}: variable 'gtau' must be one positive drive gain [N/V], got {gtau!r}"
        raise ValueError(msg)
    a = EMPS_AXIS
    cols = {
        "t": t.astype(np.float64),
        f"q_{a}": qm.astype(np.float64),
        f"f_{a}": gtau.item() * vir.astype(np.float64),
        f"q_ref_{a}": qg.astype(np.float64),
    }
    origins = {
        "t": "variable 't'",
        f"q_{a}": "variable 'qm'",
        f"f_{a}": "variables 'gtau' * 'vir'",
        f"q_ref_{a}": "variable 'qg'",
    }
    units = {"t": "s", f"q_{a}": "m", f"f_{a}": "N", f"q_ref_{a}": "m"}
    if "pulses_N" in mat:
        cols["pulse_voltage"] = _column(path, mat["pulses_N"], "pulses_N", n).astype(np.float64)
        units["pulse_voltage"] = "V"
    frame = pd.DataFrame(cols)
    frame.attrs["units"] = units
    return _frame_to_samples(frame, source=str(path), origins=origins)


def read_kuka(path: str | os.PathLike[str], *, torque_side: str = "link") -> Samples:
    """Read a KUKA KR300 ``recording_*.mat`` (struct ``rec``) into Samples.

    Parameters
    ----------
    path : path-like
        One of the ``recording_2020-10-21_10s_FF_*_08ms.mat`` files.
    torque_side : str
        ``"link"`` (default): f = u * motor torque [N m], conjugate to the link-side
        position; ``"motor"``: f = the measured motor torque [N m].

    Examples
    --------
    >>> from pathlib import Path
    >>> root = Path(__file__).resolve().parents[1].parent / "shared/data/real"
    >>> p = root / "kuka_kr300_weigand/recording_2020-10-21_10s_FF_A_08ms.mat"
    >>> s = read_kuka(p) if p.is_file() else None
    >>> (s.n_samples, s.axis_units[0], s.f.shape) if s else (2501, 'rad', (2501, 6))
    (2501, 'rad', (2501, 6))
    """
    path = Path(path)
    if torque_side not in ("link", "motor"):
        msg = f"torque_side must be 'link' or 'motor', got {torque_side!r}"
        raise ValueError(msg)
    mat = _load_mat(path, squeeze_me=True, struct_as_record=False)
    rec = _variable(path, mat, "rec")
    rec = rec.item() if rec.ndim == 0 else rec
    para = mat.get("para")

    def field(name: str) -> np.ndarray:
        if not hasattr(rec, name):
            msg = f"{path}: field 'rec.{name}' is missing"
            raise ValueError(msg)
        return np.asarray(getattr(rec, name), dtype=np.float64)

    t = _column(path, field("time_cont"), "rec.time_cont", None)
    n = t.shape[0]
    signals = {}
    for name in (
        "act_pos_mot_deg",
        "act_vel_mot_deg_per_s",
        "act_torque_abs_nm",
        "ref_pos_deg",
        "act_pos_se_deg",
    ):
        arr = field(name)
        if arr.shape != (6, n):
            msg = f"{path}: field 'rec.{name}' must have shape (6, {n}), got {arr.shape}"
            raise ValueError(msg)
        signals[name] = arr
    if para is None or not hasattr(para, "u"):
        msg = f"{path}: variable 'para' with the gear ratios 'para.u' is missing"
        raise ValueError(msg)
    ratio = np.asarray(para.u, dtype=np.float64).reshape(-1)
    if ratio.shape != (6,) or not np.all(np.isfinite(ratio) & (ratio > 0)):
        msg = f"{path}: 'para.u' must hold 6 positive gear ratios, got {ratio!r}"
        raise ValueError(msg)
    cols: dict[str, np.ndarray] = {"t": t}
    origins = {"t": "field 'rec.time_cont'"}
    units = {"t": "s"}
    extra_cols: dict[str, np.ndarray] = {}
    for i, a in enumerate(KUKA_AXES):
        cols[f"q_{a}"] = np.deg2rad(signals["act_pos_mot_deg"][i])
        cols[f"v_{a}"] = np.deg2rad(signals["act_vel_mot_deg_per_s"][i])
        tau = signals["act_torque_abs_nm"][i]
        cols[f"f_{a}"] = tau * ratio[i] if torque_side == "link" else tau.copy()
        cols[f"q_ref_{a}"] = np.deg2rad(signals["ref_pos_deg"][i])
        origins[f"q_{a}"] = f"field 'rec.act_pos_mot_deg' row {i + 1} [deg]"
        origins[f"v_{a}"] = f"field 'rec.act_vel_mot_deg_per_s' row {i + 1} [deg/s]"
        origins[f"f_{a}"] = f"field 'rec.act_torque_abs_nm' row {i + 1}" + (
            " * para.u" if torque_side == "link" else ""
        )
        origins[f"q_ref_{a}"] = f"field 'rec.ref_pos_deg' row {i + 1} [deg]"
        units.update({f"q_{a}": "rad", f"v_{a}": "rad/s", f"f_{a}": "N m", f"q_ref_{a}": "rad"})
        extra_cols[f"tau_motor_{a}"] = tau
        units[f"tau_motor_{a}"] = "N m"
        origins[f"tau_motor_{a}"] = f"field 'rec.act_torque_abs_nm' row {i + 1}"
    for i, a in enumerate(KUKA_AXES[:3]):  # the secondary encoder exists on axes 1-3
        extra_cols[f"link_position_{a}"] = np.deg2rad(signals["act_pos_se_deg"][i])
        units[f"link_position_{a}"] = "rad"
    frame = pd.DataFrame({**cols, **extra_cols})
    frame.attrs["units"] = units
    return _frame_to_samples(frame, source=str(path), origins=origins)


def _read_headerless(path: Path, n_cols: int) -> pd.DataFrame:
    """A headerless numeric CSV with n_cols columns, refusing other widths."""
    if not path.is_file():
        msg = f"{path}: no such file"
        raise FileNotFoundError(msg)
    try:
        df = pd.read_csv(path, header=None)
    except pd.errors.EmptyDataError:
        msg = f"{path}: empty file"
        raise ValueError(msg) from None
    except pd.errors.ParserError as exc:
        msg = f"{path}: not a readable CSV table: {exc}"
        raise ValueError(msg) from None
    if df.shape[1] != n_cols:
        msg = f"{path}: expected {n_cols} comma-separated columns, got {df.shape[1]}"
        raise ValueError(msg)
    return df


def read_schunk(folder: str | os.PathLike[str]) -> Samples:
    """Read one Schunk ``measurement_<k>`` folder into Samples (joints j1 ... j6).

    trajectory.csv (N, 12): angles [rad], then angular velocities [rad/s];
    input.csv (N-1, 6): torque applied from state k to k+1, paired with state k;
    time.csv (N, 1): time [s]. The Samples hold N-1 rows.

    Examples
    --------
    >>> from pathlib import Path
    >>> root = Path(__file__).resolve().parents[1].parent / "shared/data/real"
    >>> p = root / "schunk_6dof_liu_althoff/measurement_1"
    >>> s = read_schunk(p) if p.is_dir() else None
    >>> (s.n_samples, s.axis_names[0]) if s else (936, 'j1')
    (936, 'j1')
    """
    folder = Path(folder)
    if not folder.is_dir():
        msg = f"{folder}: no such measurement folder"
        raise FileNotFoundError(msg)
    traj_path, input_path, time_path = (
        folder / n for n in ("trajectory.csv", "input.csv", "time.csv")
    )
    traj = _read_headerless(traj_path, 12)
    torque = _read_headerless(input_path, 6)
    time = _read_headerless(time_path, 1)
    n = len(traj)
    if len(time) != n:
        msg = f"{time_path}: expected {n} rows like {traj_path.name}, got {len(time)}"
        raise ValueError(msg)
    if len(torque) != n - 1:
        msg = (
            f"{input_path}: expected {n - 1} rows (one fewer than {traj_path.name}'s {n}: "
            f"the torque between consecutive states), got {len(torque)}"
        )
        raise ValueError(msg)
    m = n - 1
    cols: dict[str, pd.Series] = {"t": time.iloc[:m, 0]}
    origins = {"t": f"{time_path.name} column 1"}
    units = {"t": "s"}
    for i, a in enumerate(SCHUNK_AXES):
        cols[f"q_{a}"] = traj.iloc[:m, i]
        cols[f"v_{a}"] = traj.iloc[:m, 6 + i]
        cols[f"f_{a}"] = torque.iloc[:, i]
        origins[f"q_{a}"] = f"{traj_path.name} column {i + 1}"
        origins[f"v_{a}"] = f"{traj_path.name} column {7 + i}"
        origins[f"f_{a}"] = f"{input_path.name} column {i + 1}"
        units.update({f"q_{a}": "rad", f"v_{a}": "rad/s", f"f_{a}": "N m"})
    frame = pd.DataFrame({k: v.reset_index(drop=True) for k, v in cols.items()})
    frame.attrs["units"] = units
    return _frame_to_samples(frame, source=str(folder), origins=origins)


def schunk_measurements(root: str | os.PathLike[str]) -> list[Path]:
    """The ``measurement_<k>`` folders under `root`, in order of k.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> for k in (10, 2, 1):
    ...     (root / f"measurement_{k}").mkdir()
    >>> [p.name for p in schunk_measurements(root)]
    ['measurement_1', 'measurement_2', 'measurement_10']
    """
    root = Path(root)
    if not root.is_dir():
        msg = f"{root}: no such folder"
        raise FileNotFoundError(msg)
    found = []
    for p in root.iterdir():
        m = re.fullmatch(r"measurement_(\d+)", p.name)
        if m and p.is_dir():
            found.append((int(m.group(1)), p))
    return [p for _, p in sorted(found)]


_CRANFIELD_COLUMNS = (
    "set_point",
    "position_error",
    "current",
    "profile",
    "load",
    "run",
    "fault_type",
    "group",
    "time",
)


def read_cranfield(path: str | os.PathLike[str]) -> Samples:
    """Read one Cranfield actuator CSV (``normal.csv``, ``spalling3.csv``, ...).

    Examples
    --------
    >>> from pathlib import Path
    >>> root = Path(__file__).resolve().parents[1].parent / "shared/data/real"
    >>> p = root / "cranfield_linear_actuator/normal.csv"
    >>> s = read_cranfield(p) if p.is_file() else None
    >>> (s.n_samples, s.force_units, s.extra_units["load"]) if s else (48600, ('A',), 'N')
    (48600, ('A',), 'N')
    """
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise FileNotFoundError(msg)
    try:
        raw = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        msg = f"{path}: empty file"
        raise ValueError(msg) from None
    missing = [c for c in _CRANFIELD_COLUMNS if c not in raw.columns]
    if missing:
        msg = f"{path}: missing column(s) {missing}; found {list(raw.columns)}"
        raise ValueError(msg)
    where = _Where(str(path), None, 0)
    num = {c: _numeric(raw[c], c, where) for c in _CRANFIELD_COLUMNS if c != "profile"}
    for c, x in num.items():
        bad = ~np.isfinite(x)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise where.error(f"{where.col(c)}, {where.row(k)}: missing value {float(x[k])!r}")
    n = len(raw)
    # Rows of one cycle must follow each other at 0.04 s, each cycle starting at 0.
    new_cycle = np.concatenate(([True], np.diff(num["group"]) != 0))
    expected = np.empty(n)
    starts = np.flatnonzero(new_cycle)
    lengths = np.diff(np.append(starts, n))
    expected[:] = np.arange(n) - np.repeat(starts, lengths)
    expected *= _CRANFIELD_DT
    off = np.abs(num["time"] - expected) > 1e-6
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise where.error(
            f"{where.col('time')}, {where.row(k)}: expected {expected[k]:.6g} s within cycle "
            f"{int(num['group'][k])} (rows at 0.04 s, each cycle starting at 0), "
            f"got {float(num['time'][k])!r}"
        )
    set_point = num["set_point"] * 1e-3
    frame = pd.DataFrame(
        {
            "t": np.arange(n) * _CRANFIELD_DT,
            "q_x": set_point - num["position_error"] * 1e-3,
            "f_x": num["current"],
            "q_ref_x": set_point,
            "cycle": num["group"].astype(np.int64),
            "run": num["run"].astype(np.int64),
            "load": num["load"] * _KGF,
            "fault_stage": num["fault_type"].astype(np.int64),
            "cycle_time": num["time"],
            "profile": raw["profile"].to_numpy(dtype=object),
        }
    )
    frame.attrs["units"] = {
        "t": "s",
        "q_x": "m",
        "f_x": "A",
        "q_ref_x": "m",
        "load": "N",
        "cycle_time": "s",
    }
    origins = {
        "q_x": "columns 'set_point' - 'position_error' [mm]",
        "f_x": "column 'current' [A]",
        "q_ref_x": "column 'set_point' [mm]",
    }
    return _frame_to_samples(frame, source=str(path), origins=origins, force_units=("A",))


__all__ = [
    "EMPS_AXIS",
    "KUKA_AXES",
    "SCHUNK_AXES",
    "read_cranfield",
    "read_emps",
    "read_kuka",
    "read_schunk",
    "schunk_measurements",
]
