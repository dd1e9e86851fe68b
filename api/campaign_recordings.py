"""The recordings campaign: the test set of single recordings, scored through ``analyze``.

``torquewatch campaign`` with ``[campaign] mode = "recordings"`` (issue 7, item 6)
generates the seeded test set of :mod:`api.testset` (other controllers, trajectories
and machines than the monitor was tuned on), writes every recording to a file, and
runs the code path a user runs on it: :func:`api.analysis.analyze` on that one file,
at its defaults (window, baseline and monitor chosen by ``analyze`` from the data).
The only setting handed to ``analyze`` is the machine's own geometry, which a user
states in the machine config and ``analyze`` cannot guess: the spatial frequency of
the position-periodic disturbance (one cycle per 0.12 m pulley turn, 52.36 rad/m);
without it no periodic term is modelled (``spatial_frequency = false`` drops it, and
periodic faults are then not scored). The machine config is written next to the
recordings (``machine.toml``), so that ``torquewatch analyze <recording> --machine-config
<out>/machine.toml`` reproduces any row.

Campaign file::

    [campaign]
    mode = "recordings"
    per_group = 12            # recordings per controller, trajectory and part
    controllers = ["pid_ff", "pd_ff", "adaptive"]      # also "pid" (no feed-forward)
    trajectories = ["varying_circle", "point_to_point", "multisine", "mixed"]
    durations = [30.0, 45.0, 60.0, 90.0, 120.0, 180.0]   # [s]
    parameters = ["coulomb", "viscous", "periodic"]
    kinds = ["break", "wear"]
    healthy_share = 0.3
    parts = ["tuning", "held_out"]
    spatial_frequency = true  # give analyze the machine's periodic spatial frequency
    format = "parquet"        # or "csv": the recordings' file format
    seed = 0                  # the test set's seed

Scoring (one row per recording, :func:`score_recording`)
---------------------------------------------------------
The answer of a recording is

* ``alarm``: analyze raised at least one alarm;
* else ``not_enough_data``: analyze refused the recording as too short, or an axis is
  ``not_enough_baseline`` (the monitor could not calibrate; the older status
  ``insufficient_excitation`` counts here too);
* else ``no_model``: an axis is ``model_mismatch`` or ``not_modelled``;
* else ``not_excited``: an axis is ``not_excited``;
* else ``healthy``;
* ``error``: analyze failed on the recording (counted apart, never as an answer).

Alarms are taken in the order of the time they are announced: ``detected_at`` is the
time of the estimate that raised the alarm, its window's centre, and the alarm is
announced when that window closes, half a window later (the closed-loop campaign's
rule; the reported ``detected_at`` and ``delay`` are the announcement's). On a faulted
recording an alarm announced before the true onset is a false alarm; the first alarm
announced at or after the onset is *the* detection, and it is **right** when its axis,
parameter and kind are the fault's and its onset estimate is within 3 s (break) or
15 s (wear) of the true onset. Every further alarm is an extra alarm and counts as a
false alarm (one physical event is one alarm; the other parameters it moved are the
alarm's ``side_effects``, which are not alarms). On a healthy recording every alarm
is a false alarm. False alarms per hour: the healthy recordings' false alarms over
their recorded hours. A detection of kind ``change`` (the monitor could not yet tell
a break from wear) is not right; where its axis, parameter and onset are, and no
other alarm came (its onset within the tolerance, or the true onset inside its stated
``onset_interval``: a change not told break or wear has no one onset time), it is
``undecided``: it says what it does not know, and it is not counted as a wrong
alarm. So is a detection right but for its onset that says its onset is not dated
(``onset_dated`` False: the change began inside the baseline stretch) where the true
onset lies in its stated ``onset_interval`` (``undated``).

"The shortest recording that decides": per group, the shortest duration from which on
every recording of the group got a decision (an answer other than
``not_enough_data``), and the shortest from which on every faulted recording was right
(``shortest_decided``, ``shortest_right``; None when even the longest did not).

Each part of the set (``tuning``, ``held_out``) is summarized on its own.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.model import xy_table_realistic
from plant.recording import write_recording

from ._json import dumps
from .testset import (
    ALL_CONTROLLERS,
    CONTROLLERS,
    DURATIONS,
    FAULT_KINDS,
    FAULT_PARAMETERS,
    PARTS,
    TRAJECTORIES,
    RecordingCase,
    batches,
    generate_batch,
    quick_recording_set,
    recording_set,
)

#: Largest onset error of a right detection [s], per kind (issue 7, item 6).
ONSET_TOLERANCE: dict[str, float] = {"break": 3.0, "wear": 15.0}
#: Recordings at least this long count for the targets [s].
TARGET_DURATION = 60.0
#: Health statuses that mean "not enough data to decide".
NOT_ENOUGH = ("not_enough_baseline", "insufficient_excitation")
NO_MODEL = ("model_mismatch", "not_modelled")
ANSWERS = ("alarm", "healthy", "not_enough_data", "not_excited", "no_model", "error")

Progress = Callable[[float, float], None]


@dataclass(frozen=True, kw_only=True)
class RecordingCampaignSpec:
    """A recordings campaign (module docstring for the keys).

    Examples
    --------
    >>> spec = RecordingCampaignSpec(per_group=2, controllers=("pid_ff",),
    ...                              trajectories=("multisine",))
    >>> len(spec.cases()), spec.spatial_frequency_value() > 52
    (4, True)
    >>> len(RecordingCampaignSpec(quick=True).cases())
    3
    """

    seed: int = 0
    per_group: int = 12
    controllers: tuple[str, ...] = CONTROLLERS
    trajectories: tuple[str, ...] = TRAJECTORIES
    durations: tuple[float, ...] = DURATIONS
    parameters: tuple[str, ...] = FAULT_PARAMETERS
    kinds: tuple[str, ...] = FAULT_KINDS
    healthy_share: float = 0.3
    parts: tuple[str, ...] = PARTS
    spatial_frequency: bool = True
    format: str = "parquet"
    quick: bool = False

    def __post_init__(self) -> None:
        for name in ("controllers", "trajectories", "parameters", "kinds", "parts"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "durations", tuple(float(d) for d in self.durations))
        if self.format not in ("parquet", "csv"):
            msg = f"format must be 'parquet' or 'csv', got {self.format!r}"
            raise ValueError(msg)
        if not self.spatial_frequency and "periodic" in self.parameters:
            msg = ("parameters lists 'periodic' but spatial_frequency = false: analyze would "
                   "not model the periodic term")
            raise ValueError(msg)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            msg = f"seed must be an integer, got {self.seed!r}"
            raise ValueError(msg)
        self.cases()  # validates the set's keys

    def cases(self) -> tuple[RecordingCase, ...]:
        """The recordings of the campaign (:func:`api.testset.recording_set`)."""
        if self.quick:
            return quick_recording_set(self.seed)
        return recording_set(
            self.seed, per_group=self.per_group, controllers=self.controllers,
            trajectories=self.trajectories, durations=self.durations,
            parameters=self.parameters, kinds=self.kinds, healthy_share=self.healthy_share,
            parts=self.parts,
        )

    def spatial_frequency_value(self) -> float:
        """The machine's periodic spatial frequency w_p [rad/m] (both axes alike)."""
        return float(xy_table_realistic().axes[0].spatial_frequency)

    def machine_config(self) -> dict[str, object]:
        """The machine config handed to analyze, as its TOML tables."""
        if not self.spatial_frequency:
            return {}
        return {"model": {"spatial_frequency": self.spatial_frequency_value()}}

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {
            "mode": "recordings", "seed": self.seed, "per_group": self.per_group,
            "controllers": list(self.controllers), "trajectories": list(self.trajectories),
            "durations": list(self.durations), "parameters": list(self.parameters),
            "kinds": list(self.kinds), "healthy_share": self.healthy_share,
            "parts": list(self.parts), "spatial_frequency": self.spatial_frequency,
            "format": self.format, "quick": self.quick,
        }


_KEYS = {
    "mode", "per_group", "controllers", "trajectories", "durations", "parameters", "kinds",
    "healthy_share", "parts", "spatial_frequency", "format", "seed",
}


def recordings_campaign_from_mapping(data: Mapping[str, object], *,
                                     where: str = "campaign") -> RecordingCampaignSpec:
    """A RecordingCampaignSpec from a parsed TOML document (only ``[campaign]`` is read).

    Examples
    --------
    >>> spec = recordings_campaign_from_mapping(
    ...     {"campaign": {"mode": "recordings", "per_group": 2, "kinds": ["break"]}})
    >>> spec.per_group, spec.kinds
    (2, ('break',))
    >>> recordings_campaign_from_mapping({"campaign": {"mode": "recordings", "per_grup": 2}},
    ...                                  where="c.toml")
    Traceback (most recent call last):
    ...
    ValueError: c.toml: [campaign] unknown key(s) ['per_grup'] for mode = "recordings"; \
known: ['controllers', 'durations', 'format', 'healthy_share', 'kinds', 'mode', \
'parameters', 'parts', 'per_group', 'seed', 'spatial_frequency', 'trajectories']
    """
    extra = sorted(set(data) - {"campaign"})
    if extra:
        msg = (f"{where}: table(s) {extra} are not used by mode = \"recordings\" (the test set "
               "defines the plant, controllers, trajectories and faults)")
        raise ValueError(msg)
    camp = data.get("campaign", {})
    if not isinstance(camp, Mapping):
        msg = f"{where}: [campaign] must be a table"
        raise ValueError(msg)
    unknown = sorted(set(camp) - _KEYS)
    if unknown:
        msg = (f"{where}: [campaign] unknown key(s) {unknown} for mode = \"recordings\"; "
               f"known: {sorted(_KEYS)}")
        raise ValueError(msg)
    values: dict[str, object] = {}
    for key, value in camp.items():
        if key == "mode":
            continue
        if key in ("controllers", "trajectories", "durations", "parameters", "kinds", "parts"):
            if not isinstance(value, list):
                msg = f"{where}: [campaign] {key} must be an array, got {value!r}"
                raise ValueError(msg)
            value = tuple(value)
        elif key == "healthy_share":
            if isinstance(value, bool) or not isinstance(value, int | float):
                msg = f"{where}: [campaign] healthy_share must be a number, got {value!r}"
                raise ValueError(msg)
            value = float(value)
        elif key == "spatial_frequency" and not isinstance(value, bool):
            msg = f"{where}: [campaign] spatial_frequency must be true or false, got {value!r}"
            raise ValueError(msg)
        values[key] = value
    try:
        return RecordingCampaignSpec(**values)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [campaign] {exc}"
        raise ValueError(msg) from None


# -- scoring ---------------------------------------------------------------------------------
def _answer(statuses: Mapping[str, str], n_alarms: int) -> str:
    if n_alarms:
        return "alarm"
    values = set(statuses.values())
    if values & set(NOT_ENOUGH):
        return "not_enough_data"
    if values & set(NO_MODEL):
        return "no_model"
    if "not_excited" in values:
        return "not_excited"
    return "healthy"


def score_recording(truth: Mapping[str, object], alarms: Sequence[Mapping[str, object]],
                    statuses: Mapping[str, str], *, refused: str | None = None,
                    lag: float = 0.0) -> dict[str, object]:
    """The results row of one recording (module docstring, "Scoring").

    Parameters
    ----------
    truth : mapping
        :meth:`api.testset.RecordingCase.truth`.
    alarms : sequence of mapping
        The report's alarm dicts (keys axis, parameter, kind, onset, detected_at,
        side_effects).
    statuses : mapping
        {axis: health status}.
    refused : str, optional
        analyze's message when it refused the recording (too short): the answer is
        ``not_enough_data``; a message starting ``error:`` (analyze failed) gives the
        answer ``error``, counted apart.
    lag : float
        Half the report's window [s]: an alarm's ``detected_at`` is the time of the
        estimate that raised it, its window's centre, and the alarm is announced when
        that window closes, ``detected_at + lag`` (the closed-loop campaign's rule).

    Examples
    --------
    >>> truth = {"kind": "break", "axis": "x", "parameter": "coulomb", "onset": 30.0,
    ...          "duration": 60.0}
    >>> alarm = {"axis": "x", "parameter": "coulomb", "kind": "break", "onset": 31.2,
    ...          "detected_at": 33.0, "side_effects": [{"parameter": "viscous"}]}
    >>> row = score_recording(truth, [alarm], {"x": "break", "y": "healthy"})
    >>> row["right"], row["false_alarms"], row["onset_error"], row["side_effects"]
    (True, 0, 1.2, 1)
    >>> twice = score_recording(truth, [alarm, {**alarm, "detected_at": 50.0}], {})
    >>> twice["right"], twice["extra_alarms"], twice["false_alarms"], twice["clean"]
    (True, 1, 1, False)
    """
    kind = str(truth["kind"])
    onset = float(truth["onset"]) if kind != "none" else math.nan
    def announced(a: Mapping[str, object]) -> float:
        at = a.get("detected_at")
        return math.inf if at is None else float(at) + lag

    ordered = sorted(alarms, key=announced)
    if refused is None:
        answer = _answer(statuses, len(ordered))
    else:
        answer = "error" if refused.startswith("error:") else "not_enough_data"
    row: dict[str, object] = {
        **{k: truth[k] for k in truth if k not in ("plant_overrides", "name")},
        "name": truth.get("name", ""), "answer": answer, "refused": refused or "",
        "statuses": ",".join(f"{a}={s}" for a, s in sorted(statuses.items())),
        "n_alarms": len(ordered), "faulted_axis_status": "", "false_alarms": 0,
        "pre_onset_alarms": 0, "extra_alarms": 0,
        "detected": False, "detected_kind": "none", "detected_axis": "",
        "detected_parameter": "", "onset_estimate": math.nan, "onset_error": math.nan,
        "detected_at": math.nan, "delay": math.nan, "magnitude": math.nan, "side_effects": 0,
        "kind_correct": None, "axis_correct": None, "parameter_correct": None,
        "undecided": False, "undated": False,
        "onset_correct": None, "right": None, "clean": None,
    }
    if kind == "none":
        row["false_alarms"] = len(ordered)
        row["clean"] = not ordered
        return row
    pre = [a for a in ordered if announced(a) < onset]
    post = [a for a in ordered if a not in pre]
    # the faulted axis itself says healthy (whatever the other axis answers)
    row["faulted_axis_status"] = str(statuses.get(str(truth["axis"]), ""))
    row["pre_onset_alarms"] = len(pre)
    row["extra_alarms"] = max(0, len(post) - 1)
    row["false_alarms"] = len(pre) + row["extra_alarms"]
    row["right"] = False
    row["clean"] = False
    if not post:
        return row
    det = post[0]
    est = det.get("onset")
    est = math.nan if est is None else float(est)
    error = est - onset
    row.update({
        "detected": True, "detected_kind": str(det.get("kind")),
        "detected_axis": str(det.get("axis")), "detected_parameter": str(det.get("parameter")),
        "onset_estimate": est, "onset_error": round(error, 6),
        "detected_at": announced(det), "delay": announced(det) - onset,
        "magnitude": math.nan if det.get("magnitude") is None else float(det["magnitude"]),
        "side_effects": len(det.get("side_effects") or ()),
    })
    row["kind_correct"] = row["detected_kind"] == kind
    row["axis_correct"] = row["detected_axis"] == truth["axis"]
    row["parameter_correct"] = row["detected_parameter"] == truth["parameter"]
    row["onset_correct"] = bool(math.isfinite(error) and abs(error) <= ONSET_TOLERANCE[kind])
    row["right"] = bool(row["kind_correct"] and row["axis_correct"]
                        and row["parameter_correct"] and row["onset_correct"])
    row["clean"] = bool(row["right"] and row["false_alarms"] == 0)
    # right but for the kind, which the alarm says it cannot tell yet: not right, and
    # not a wrong alarm either
    # or right but for its onset, which it says it cannot date (it began inside the
    # baseline stretch, before the stated bound): not right, not wrong
    interval = det.get("onset_interval") or (math.nan, math.nan)
    lo, hi = (math.nan if x is None else float(x) for x in interval)
    inside = bool(lo <= onset <= hi)
    row["undated"] = bool(det.get("onset_dated") is False and inside)
    # a change (kind not told) holds its onset to its interval, not to one time: the
    # step's and the ramp's onsets differ
    row["undecided"] = bool(not row["right"] and row["axis_correct"] and row["parameter_correct"]
                            and row["false_alarms"] == 0 and (
                                (row["detected_kind"] == "change"
                                 and (row["onset_correct"] or inside))
                                or (row["undated"] and row["detected_kind"] in (kind, "change"))))
    return row


def _failure(row: Mapping[str, object]) -> str:
    """Why a faulted recording was not right (or what the healthy one said), in words."""
    if row["kind"] == "none":
        return "" if not row["n_alarms"] else f"{row['n_alarms']} false alarm(s)"
    if row["answer"] == "not_enough_data":
        return "not enough data"
    if not row["detected"]:
        return f"missed ({row['answer']})"
    parts = []
    if not row["axis_correct"]:
        parts.append(f"axis {row['detected_axis']}")
    if not row["parameter_correct"]:
        parts.append(f"parameter {row['detected_parameter']}")
    if row.get("undecided") and row["detected_kind"] == "change":
        parts.append("break or wear not yet told apart (kind change)")
    elif not row["kind_correct"]:
        parts.append(f"kind {row['detected_kind']}")
    if row.get("undated"):
        parts.append("onset not dated (began inside the baseline)")
    elif not row["onset_correct"]:
        parts.append(f"onset error {float(row['onset_error']):+.1f} s")
    if row["false_alarms"]:
        parts.append(f"{row['false_alarms']} false alarm(s)")
    return ", ".join(parts)


# -- running ---------------------------------------------------------------------------------
def _analyze_file(path: Path, machine_config: Path | None
                  ) -> tuple[list, dict, str | None, float]:
    """(alarms, statuses, refusal, lag) of analyze on one recording, at its defaults;
    lag is half the chosen window [s] (:func:`score_recording`)."""
    from .analysis import analyze

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            report = analyze([path], machine_config=machine_config, workers=1, plots=False)
    except ValueError as exc:
        text = str(exc)
        if "long enough" in text or "too short" in text or "not enough" in text:
            return [], {}, text, 0.0
        return [], {}, f"error: {type(exc).__name__}: {text}", 0.0
    except Exception as exc:  # noqa: BLE001 (one failing recording must not end the campaign)
        return [], {}, f"error: {type(exc).__name__}: {exc}", 0.0
    doc = report.to_json_dict()
    statuses = {a: str(h["status"]) for a, h in doc["health"].items()}
    return list(doc["alarms"]), statuses, None, 0.5 * float(report.config.window)


def _recording_path(out_dir: Path, case: RecordingCase, fmt: str) -> Path:
    return out_dir / "recordings" / f"{case.part}_{case.index:03d}.{fmt}"


def _simulate_group(group: object, out_dir: Path, fmt: str) -> int:
    """Simulate one group of the set and write its recordings; returns how many."""
    made = generate_batch(group)  # type: ignore[arg-type]
    for case, samples, _ in made:
        write_recording(samples, _recording_path(out_dir, case, fmt))
    return len(made)


def _analyze_case(case: RecordingCase, out_dir: Path, fmt: str,
                  machine_config: Path | None) -> dict[str, object]:
    """analyze one written recording and score it."""
    path = _recording_path(out_dir, case, fmt)
    alarms, statuses, refused, lag = _analyze_file(path, machine_config)
    row = score_recording(case.truth(), alarms, statuses, refused=refused, lag=lag)
    row["file"] = str(path.relative_to(out_dir))
    row["failure"] = _failure(row)
    row["alarms"] = alarms
    return row


def _manifest(spec: RecordingCampaignSpec) -> str:
    """What the recordings in a folder were made from (the set's spec, not the scoring's)."""
    keys = ("seed", "per_group", "controllers", "trajectories", "durations", "parameters",
            "kinds", "healthy_share", "parts", "format", "quick")
    return dumps({k: spec.to_dict()[k] for k in keys})


@dataclass(frozen=True, eq=False, kw_only=True)
class RecordingCampaignResult:
    """A finished recordings campaign: rows (one per recording) and the summary."""

    spec: RecordingCampaignSpec
    rows: tuple[dict[str, object], ...]
    summary: dict[str, object]
    out_dir: Path
    files: tuple[Path, ...] = field(default_factory=tuple)

    def to_frame(self):  # noqa: ANN201 (pandas.DataFrame)
        """The results table, one row per recording (alarms as their count)."""
        import pandas as pd  # pandas only at the edges

        return pd.DataFrame([{k: v for k, v in r.items() if k != "alarms"} for r in self.rows])


def run_recordings_campaign(spec: RecordingCampaignSpec, out_dir: str | os.PathLike[str], *,
                            workers: int | None = None, reuse: bool = True, plots: bool = True,
                            progress: Progress | None = None) -> RecordingCampaignResult:
    """Generate the set into ``out_dir/recordings``, analyze and score every recording.

    Spread over `workers` processes (default the usable cores; the result does not
    depend on it): the groups (controller x trajectory) are simulated and their
    recordings written, and each recording is analysed and scored as soon as its group
    is written. With
    `reuse` (default), a folder that already holds the recordings of the same set
    (``recordings/manifest.json`` equal, every file present) is analysed again without
    simulating: the recordings do not depend on the analysis, so a re-measurement after
    a change of analyze costs the analysis only. Writes ``machine.toml`` (what analyze
    gets) and the results (:func:`write_recordings_campaign`).
    """
    from .service import default_workers

    out = Path(out_dir)
    rec_dir = out / "recordings"
    rec_dir.mkdir(parents=True, exist_ok=True)
    config = spec.machine_config()
    config_path = None
    if config:
        config_path = out / "machine.toml"
        w = config["model"]["spatial_frequency"]  # type: ignore[index]
        config_path.write_text(
            "# the machine's geometry for analyze (everything else at its defaults)\n"
            f"[model]\nspatial_frequency = {w!r}   # [rad/m]: one cycle per 0.12 m pulley turn\n")
    cases = spec.cases()
    manifest = rec_dir / "manifest.json"
    same_set = reuse and manifest.is_file() and manifest.read_text() == _manifest(spec)
    if not same_set:
        manifest.unlink(missing_ok=True)
    groups = [g for g in batches(cases, spec.seed)
              if not (same_set and all(_recording_path(out, c, spec.format).is_file()
                                       for c in g.cases))]
    workers = default_workers() if workers is None else max(1, int(workers))
    # a batch's simulation costs about as much as analysing 4 of its recordings
    sim_weight = 4.0
    total = sim_weight * len(groups) + len(cases)
    done = 0.0

    def tick(amount: float) -> None:
        nonlocal done
        done += amount
        if progress is not None:
            progress(done, total)

    tick(0.0)
    rows: list[dict[str, object]] = []
    if workers == 1:
        for g in groups:
            _simulate_group(g, out, spec.format)
            tick(sim_weight)
        manifest.write_text(_manifest(spec))
        for case in cases:
            rows.append(_analyze_case(case, out, spec.format, config_path))
            tick(1.0)
    else:
        # a group's recordings are analysed as soon as it is simulated (pipelined)
        to_make = {(c.part, c.index) for g in groups for c in g.cases}
        ready = [c for c in cases if (c.part, c.index) not in to_make]
        with ProcessPoolExecutor(max_workers=workers) as pool:
            sims = {pool.submit(_simulate_group, g, out, spec.format): g for g in groups}
            analyses = {pool.submit(_analyze_case, c, out, spec.format, config_path)
                        for c in ready}
            while sims or analyses:
                finished, _ = wait(set(sims) | analyses, timeout=0.5,
                                   return_when=FIRST_COMPLETED)
                for f in finished:
                    if f in sims:
                        group = sims.pop(f)
                        f.result()
                        tick(sim_weight)
                        analyses |= {pool.submit(_analyze_case, c, out, spec.format,
                                                 config_path) for c in group.cases}
                        if not sims:
                            manifest.write_text(_manifest(spec))
                    else:
                        analyses.discard(f)
                        rows.append(f.result())
                        tick(1.0)
            if not groups:
                manifest.write_text(_manifest(spec))
    rows.sort(key=lambda r: (PARTS.index(str(r["part"])), int(r["index"])))
    summary = summarize_recordings(rows, spec)
    result = RecordingCampaignResult(spec=spec, rows=tuple(rows), summary=summary, out_dir=out)
    files = write_recordings_campaign(result, plots=plots)
    return RecordingCampaignResult(spec=spec, rows=tuple(rows), summary=summary, out_dir=out,
                                   files=files)


# -- summary ---------------------------------------------------------------------------------
def _rate(num: int, den: int) -> float | None:
    return num / den if den else None


def _median_abs(values: Sequence[float]) -> float | None:
    v = [abs(x) for x in values if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def _block(rows: Sequence[Mapping[str, object]]) -> dict[str, object]:
    """Detection and false-alarm figures of some rows."""
    faults = [r for r in rows if r["kind"] != "none"]
    healthy = [r for r in rows if r["kind"] == "none"]
    detected = [r for r in faults if r["detected"]]
    hours = sum(float(r["duration"]) for r in healthy) / 3600.0
    fa_healthy = sum(int(r["false_alarms"]) for r in healthy)
    return {
        "n": len(rows), "faulted": len(faults), "healthy": len(healthy),
        "detected": _rate(len(detected), len(faults)),
        "right": _rate(sum(bool(r["right"]) for r in faults), len(faults)),
        "clean": _rate(sum(bool(r["clean"]) for r in faults), len(faults)),
        "kind": _rate(sum(bool(r["kind_correct"]) for r in detected), len(detected)),
        "axis": _rate(sum(bool(r["axis_correct"]) for r in detected), len(detected)),
        "parameter": _rate(sum(bool(r["parameter_correct"]) for r in detected), len(detected)),
        "onset": _rate(sum(bool(r["onset_correct"]) for r in detected), len(detected)),
        "median_abs_onset_error": _median_abs([float(r["onset_error"]) for r in detected]),
        "not_enough_data": sum(r["answer"] == "not_enough_data" for r in rows),
        "answers": {a: sum(r["answer"] == a for r in rows) for a in ANSWERS
                    if any(r["answer"] == a for r in rows)},
        "false_alarms_faulted": sum(int(r["false_alarms"]) for r in faults),
        "healthy_with_alarm": sum(1 for r in healthy if r["false_alarms"]),
        "healthy_hours": hours,
        "false_alarms_per_hour": fa_healthy / hours if hours > 0 else None,
    }


def _shortest(rows: Sequence[Mapping[str, object]], ok: Callable[[Mapping[str, object]], bool]
              ) -> float | None:
    """Shortest duration d such that every row of duration >= d satisfies `ok`."""
    durations = sorted({float(r["duration"]) for r in rows})
    best = None
    for d in reversed(durations):
        if all(ok(r) for r in rows if float(r["duration"]) >= d):
            best = d
        else:
            break
    return best


def _silent(row: Mapping[str, object]) -> bool:
    """The faulted axis answered healthy and nothing was detected."""
    return row.get("faulted_axis_status") == "healthy" and not row["detected"]


def _part_summary(rows: Sequence[Mapping[str, object]]) -> dict[str, object]:
    long = [r for r in rows if float(r["duration"]) >= TARGET_DURATION]
    short = [r for r in rows if float(r["duration"]) < TARGET_DURATION]
    long_faults = [r for r in long if r["kind"] != "none"]
    healthy = [r for r in rows if r["kind"] == "none"]
    groups: dict[str, dict[str, object]] = {}
    for key in dict.fromkeys((str(r["controller"]), str(r["trajectory"])) for r in rows):
        sel = [r for r in rows if (r["controller"], r["trajectory"]) == key]
        faults = [r for r in sel if r["kind"] != "none"]
        groups[f"{key[0]} {key[1]}"] = {
            **_block(sel),
            "right_60": _rate(sum(bool(r["right"]) for r in faults
                                  if float(r["duration"]) >= TARGET_DURATION),
                              sum(1 for r in faults if float(r["duration"]) >= TARGET_DURATION)),
            "shortest_decided": _shortest(sel, lambda r: r["answer"] != "not_enough_data"),
            "shortest_right": _shortest(faults, lambda r: bool(r["right"])),
        }
    by = {}
    for name, key in (("duration", lambda r: f"{float(r['duration']):g} s"),
                      ("controller", lambda r: str(r["controller"])),
                      ("trajectory", lambda r: str(r["trajectory"])),
                      ("q_ref", lambda r: "with q_ref" if r["q_ref"] else "no q_ref"),
                      ("fault", lambda r: "healthy" if r["kind"] == "none"
                       else f"{r['kind']} {r['parameter']}")):
        labels = list(dict.fromkeys(key(r) for r in rows))
        if name == "duration":
            labels.sort(key=lambda s: float(s.split()[0]))
        by[name] = {lab: _block([r for r in rows if key(r) == lab]) for lab in labels}
    return {
        "all": _block(rows),
        "targets": {
            "right_60": _rate(sum(bool(r["right"]) for r in long_faults), len(long_faults)),
            "clean_60": _rate(sum(bool(r["clean"]) for r in long_faults), len(long_faults)),
            "faulted_60": len(long_faults),
            "healthy_with_alarm": sum(1 for r in healthy if r["false_alarms"]),
            "healthy": len(healthy),
            "short": len(short),
            "short_not_enough_data": sum(r["answer"] == "not_enough_data" for r in short),
            "short_wrong_alarms": sum(
                1 for r in short if r["answer"] == "alarm" and not r["clean"]
                and not r.get("undecided")),
            "wrong_alarms_any_length": sum(
                1 for r in rows if r["answer"] == "alarm" and not r["clean"]
                and not r.get("undecided")),
            # an alarm right but for its kind, which it says it cannot tell yet
            "undecided_60": sum(1 for r in long_faults if r.get("undecided")),
            "undecided_short": sum(1 for r in short if r.get("undecided")),
            # a faulted axis answered "healthy" with no detection: a silent miss, also where
            # the recording's answer is "not enough data" for the other axis
            "silent_misses_60": sum(1 for r in long_faults if _silent(r)),
            "silent_misses_short": sum(1 for r in short if r["kind"] != "none" and _silent(r)),
        },
        "groups": groups,
        "by": by,
        "failures_60": [
            {"name": r["name"], "file": r.get("file", ""), "failure": r.get("failure") or
             _failure(r), "statuses": r["statuses"]}
            for r in long if not (r["clean"] if r["kind"] != "none" else not r["false_alarms"])
        ],
    }


def summarize_recordings(rows: Sequence[Mapping[str, object]],
                         spec: RecordingCampaignSpec) -> dict[str, object]:
    """The campaign's figures per part (``tuning``, ``held_out``) as a JSON-ready dict."""
    parts = {p: _part_summary([r for r in rows if r["part"] == p])
             for p in PARTS if any(r["part"] == p for r in rows)}
    return {
        "campaign": {**spec.to_dict(), "recordings": len(rows),
                     "onset_tolerance": dict(ONSET_TOLERANCE),
                     "target_duration": TARGET_DURATION,
                     "machine_config": spec.machine_config()},
        "parts": parts,
    }


def write_recordings_campaign(result: RecordingCampaignResult, *,
                              plots: bool = True) -> tuple[Path, ...]:
    """runs.csv, runs.parquet, alarms.json, recordings.png (if `plots`) and summary.json."""
    out = result.out_dir
    df = result.to_frame()
    paths = []
    for name, write in (("runs.csv", lambda p: df.to_csv(p, index=False)),
                        ("runs.parquet", lambda p: df.to_parquet(p, index=False))):
        path = out / name
        tmp = path.with_name(path.name + ".tmp")
        write(tmp)
        tmp.replace(path)
        paths.append(path)
    alarms = out / "alarms.json"
    alarms.write_text(dumps({str(r["name"]): r["alarms"] for r in result.rows}))
    paths.append(alarms)
    if plots and result.rows:
        from .campaign_plots import plot_recordings

        paths.append(plot_recordings(result.summary, out / "recordings.png"))
    summary = out / "summary.json"
    doc = {**result.summary, "files": [str(p) for p in [*paths, summary]]}
    tmp = summary.with_name(summary.name + ".tmp")
    tmp.write_text(dumps(doc))
    tmp.replace(summary)
    paths.append(summary)
    return tuple(paths)


# -- text ------------------------------------------------------------------------------------
def _pct(x: object) -> str:
    return "-" if x is None else f"{100.0 * float(x):.0f} %"


def _sec(x: object) -> str:
    return "-" if x is None else f"{float(x):g} s"


def recordings_summary_text(summary: Mapping[str, object]) -> str:
    """The terminal tables of a recordings campaign (one block per part)."""
    c = summary["campaign"]
    lines = [
        f"Recordings campaign: {c['recordings']} single recordings (seed {c['seed']}), "
        "each analysed by `analyze` at its defaults"
        + (" with the machine's spatial frequency" if c["spatial_frequency"] else "") + ".",
        f"Right = the first alarm after the onset names the axis, parameter and kind, onset "
        f"within {c['onset_tolerance']['break']:g} s (break) / "
        f"{c['onset_tolerance']['wear']:g} s (wear); every other alarm is a false alarm.",
    ]
    for part, s in summary["parts"].items():
        t = s["targets"]
        a = s["all"]
        lines += [
            "",
            f"== part {part}: {a['n']} recordings ({a['faulted']} faulted, {a['healthy']} "
            "healthy) ==",
            f"Targets (>= {c['target_duration']:g} s): right {_pct(t['right_60'])} of "
            f"{t['faulted_60']} faulted (right and no other alarm: {_pct(t['clean_60'])}); "
            f"healthy recordings with an alarm: {t['healthy_with_alarm']} of {t['healthy']}; "
            f"faulted axis answered healthy (silent miss): {t['silent_misses_60']}; "
            f"recordings < {c['target_duration']:g} s: {t['short_not_enough_data']} of "
            f"{t['short']} 'not enough data', {t['short_wrong_alarms']} wrong alarm(s), "
            f"{t['silent_misses_short']} silent miss(es), {t['undecided_short']} alarm(s) "
            f"saying what they cannot tell yet (break or wear, or the onset; >= "
            f"{c['target_duration']:g} s: "
            f"{t['undecided_60']}).",
            "",
            f"{'controller trajectory':28s} {'n':>3s} {'det':>5s} {'right':>6s} {'r>=60':>6s} "
            f"{'kind':>5s} {'axis':>5s} {'par':>5s} {'|dt0|':>6s} {'FA/h':>6s} {'nodata':>6s} "
            f"{'decides':>8s} {'right':>6s}",
        ]
        rows = list(s["groups"].items()) + [("all", {**a, "right_60": t["right_60"],
                                                     "shortest_decided": None,
                                                     "shortest_right": None})]
        for name, g in rows:
            fa = "-" if g["false_alarms_per_hour"] is None else f"{g['false_alarms_per_hour']:.1f}"
            lines.append(
                f"{name:28s} {g['n']:3d} {_pct(g['detected']):>5s} {_pct(g['right']):>6s} "
                f"{_pct(g['right_60']):>6s} {_pct(g['kind']):>5s} {_pct(g['axis']):>5s} "
                f"{_pct(g['parameter']):>5s} {_sec(g['median_abs_onset_error']):>6s} {fa:>6s} "
                f"{g['not_enough_data']:6d} {_sec(g['shortest_decided']):>8s} "
                f"{_sec(g['shortest_right']):>6s}")
        lines.append("(det, kind, axis, par: of the faulted / detected recordings; |dt0|: median "
                     "onset error; FA/h: false alarms per hour on the healthy ones; decides / "
                     "right: shortest duration from which on every recording got a decision / "
                     "every faulted one was right)")
        lines.append("")
        lines.append(f"{'by':28s} {'n':>3s} {'det':>5s} {'right':>6s} {'nodata':>6s} "
                     f"{'healthy w/ alarm':>16s}")
        for name in ("duration", "q_ref", "fault"):
            for label, g in s["by"][name].items():
                lines.append(f"{label:28s} {g['n']:3d} {_pct(g['detected']):>5s} "
                             f"{_pct(g['right']):>6s} {g['not_enough_data']:6d} "
                             f"{g['healthy_with_alarm']:>10d} of {g['healthy']:<3d}")
        if s["failures_60"]:
            lines.append("")
            lines.append(f"Not right or with a false alarm (>= {c['target_duration']:g} s):")
            for f in s["failures_60"]:
                lines.append(f"  {f['name']}: {f['failure']} [{f['statuses']}]")
    return "\n".join(lines)


__all__ = [
    "ALL_CONTROLLERS",
    "ANSWERS",
    "ONSET_TOLERANCE",
    "TARGET_DURATION",
    "RecordingCampaignResult",
    "RecordingCampaignSpec",
    "recordings_campaign_from_mapping",
    "recordings_summary_text",
    "run_recordings_campaign",
    "score_recording",
    "summarize_recordings",
    "write_recordings_campaign",
]
