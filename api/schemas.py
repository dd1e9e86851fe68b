"""Request and response bodies of the REST service (pydantic lives only here).

Unknown fields are refused (422 naming the field). Arrays are JSON lists of numbers;
what pydantic cannot say (finite values, equal lengths, increasing times, known axes)
is checked by :mod:`api.stream`, whose 422 has the same shape:
``{"detail": [{"loc": ["body", "axes", "x", "q", 17], "msg": "...", "type": "value_error"}]}``.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

#: Machine ids: letters, digits, ``_ . -`` (ids appear in alarm ids ``<machine>:<alarm>``).
MACHINE_ID = r"^[A-Za-z0-9_.-]{1,64}$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class MachineIn(_Strict):
    """A machine to register: its id and machine config (the TOML tables of analyze)."""

    id: str = Field(pattern=MACHINE_ID, description="machine id, e.g. table-1")
    config: dict[str, Any] = Field(
        default_factory=dict,
        description="machine-config tables: model, filters, identification, baseline, "
        "monitor, causes (see api.machine_config)")


class MachineOut(BaseModel):
    """A registered machine."""

    id: str
    config: dict[str, Any]
    created: float = Field(description="registration time [s since the UNIX epoch]")
    mode: str | None = Field(description="samples or estimates once fed, else null")
    t_last: float | None = Field(description="time of the last accepted sample [s]")
    n_samples: int = Field(description="accepted samples (or estimates)")
    labels: list[str] = Field(description="parameter labels of its estimates")


class AxisSamples(_Strict):
    """One axis of a samples batch: position q [m or rad], force f [N or N m]."""

    q: list[float]
    f: list[float]
    v: list[float] | None = Field(default=None, description="velocity (accepted, unused)")
    q_ref: list[float] | None = Field(default=None, description="reference position "
                                      "(accepted, unused)")


class SamplesIn(_Strict):
    """A batch of samples in time order (regular steps of the machine's sampling period)."""

    t: list[float] = Field(description="sample times [s]")
    axes: dict[str, AxisSamples]


class EstimatesIn(_Strict):
    """A batch of estimates theta_hat from a drive's adaptive controller."""

    t: list[float] = Field(description="estimate times [s]")
    estimates: dict[str, list[float]] = Field(description="label -> values, e.g. coulomb_x")
    variance: dict[str, list[float]] | None = Field(default=None, description="label -> "
                                                    "variance [unit^2]")
    excitation: dict[str, list[float]] | None = Field(default=None, description="label -> "
                                                      "excitation in [0, 1]")


class Accepted(BaseModel):
    """Answer to an accepted batch."""

    accepted: int = Field(description="samples accepted")
    t_last: float | None = Field(description="time of the last accepted sample [s]")


class MachineHealth(BaseModel):
    """Health of one machine: the same health and alarm objects as analyze --json."""

    machine: str
    t_last: float | None
    health: dict[str, dict[str, Any]]
    alarms: list[dict[str, Any]]


class FleetEntry(BaseModel):
    """One machine axis in the fleet overview."""

    machine: str
    axis: str
    status: str = Field(description="healthy, break, wear, change (break or wear, not yet "
                        "told apart), not_enough_baseline, not_excited, model_mismatch, "
                        "or not_modelled")
    t_last: float | None
    open_alarms: list[str]
    stale: bool = Field(False, description="the latest trusted estimate is older than "
                        "stale_after")
    t_trusted: float | None = Field(None, description="time of the latest trusted (excited "
                                    "and calibrated) estimate [s]")
    baseline_needed: float | None = Field(None, description="seconds of excited recording "
                                          "still needed to calibrate [s]")
    reason: str | None = Field(None, description="why the status is what it is, in words")


class FleetHealth(BaseModel):
    """The fleet at a glance: one entry per machine and axis."""

    machines: int
    entries: list[FleetEntry]


class ClearIn(_Strict):
    """Why an alarm is cleared by hand (e.g. "carriage replaced")."""

    reason: str = Field(min_length=1, max_length=2000)


class EstimateSeries(BaseModel):
    """A parameter's estimate series, downsampled on the server."""

    machine: str
    parameter: str
    unit: str | None
    n_total: int = Field(description="estimates in [since, until]")
    method: str = Field(description="none or minmax")
    t: list[float]
    value: list[float | None]
    std: list[float | None]
    excitation: list[float | None]


class JobOut(BaseModel):
    """A batch analysis job."""

    id: str
    machine: str
    status: str = Field(description="queued, running, done or failed")
    progress: float = Field(description="fraction done in [0, 1]")
    filename: str
    created: float
    updated: float
    error: str | None = None
    result: dict[str, Any] | None = Field(default=None, description="analyze --json document")


class KeyIn(_Strict):
    """A key to create: its role and (optional) name."""

    role: str = Field(pattern="^(read|write|admin)$")
    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_.@-]{1,128}$")


class KeyOut(BaseModel):
    """An API key's record (never the key, except once on creation)."""

    name: str
    role: str
    created: float
    revoked: float | None = None
    key: str | None = Field(default=None, description="the key itself: only in the answer "
                            "to its creation, never again")


class Healthz(BaseModel):
    """Liveness answer."""

    status: str
    schema_version: int


__all__ = [
    "MACHINE_ID",
    "Accepted",
    "AxisSamples",
    "ClearIn",
    "EstimateSeries",
    "EstimatesIn",
    "FleetEntry",
    "FleetHealth",
    "Healthz",
    "JobOut",
    "KeyIn",
    "KeyOut",
    "MachineHealth",
    "MachineIn",
    "MachineOut",
    "SamplesIn",
]
