"""Statistics on parameter estimates (seed section 2.2): Kalman trends, CUSUM at a stated
false-alarm rate, break-versus-wear classification, determination of the part and
causes, remaining useful life, alarms with a lifecycle and per-axis health; a monitor
whose whole state saves to JSON and resumes exactly, and a batch path with the same
results. Exchanges numpy arrays and frozen dataclasses; imports nothing from plant,
estimator or api."""

from ._types import Detector
from .alarm import Alarm, AlarmStatus
from .baseline import Baseline, ChannelBaseline, fit_baseline
from .channels import (
    DEFAULT_PARAMETERS,
    MONITORABLE,
    Channel,
    channel_values,
    monitored_channels,
    split_label,
)
from .classify import (
    ChangeFit,
    FaultKind,
    classify,
    fit_change,
    ramp_separable,
    separability,
)
from .cusum import (
    Cusum,
    CusumDesign,
    CusumState,
    cusum_step,
    cusum_threshold,
    design_cusum,
    siegmund_arl,
    two_sided_arl,
)
from .determination import CauseTable, Determination, determine, load_cause_table
from .health import AxisHealth, Health, HealthStatus, ParameterHealth
from .monitor import STATE_FORMAT, STATE_VERSION, Diagnosis, Monitor, MonitorReport
from .reference import Reference, fit_reference, whiten, whiten_step
from .replay import MonitorResult, replay, replay_monitor, states_to_frame
from .rul import RemainingLife, remaining_useful_life
from .settings import MonitorSettings
from .trend import (
    LocalTrend,
    TrendNoise,
    TrendResult,
    TrendState,
    estimate_trend_noise,
    smooth_trend,
)

__all__ = [
    "DEFAULT_PARAMETERS",
    "MONITORABLE",
    "STATE_FORMAT",
    "STATE_VERSION",
    "Alarm",
    "AlarmStatus",
    "AxisHealth",
    "Baseline",
    "CauseTable",
    "ChangeFit",
    "Channel",
    "ChannelBaseline",
    "Cusum",
    "CusumDesign",
    "CusumState",
    "Detector",
    "Determination",
    "Diagnosis",
    "FaultKind",
    "Health",
    "HealthStatus",
    "LocalTrend",
    "Monitor",
    "MonitorReport",
    "MonitorResult",
    "MonitorSettings",
    "ParameterHealth",
    "Reference",
    "RemainingLife",
    "TrendNoise",
    "TrendResult",
    "TrendState",
    "channel_values",
    "classify",
    "cusum_step",
    "cusum_threshold",
    "design_cusum",
    "determine",
    "estimate_trend_noise",
    "fit_baseline",
    "fit_change",
    "fit_reference",
    "load_cause_table",
    "monitored_channels",
    "ramp_separable",
    "remaining_useful_life",
    "replay",
    "replay_monitor",
    "separability",
    "siegmund_arl",
    "smooth_trend",
    "split_label",
    "states_to_frame",
    "two_sided_arl",
    "whiten",
    "whiten_step",
]
