"""The model the controller believes: regressor of the merged friction and periodic-
disturbance model (de Jager 1994, seed sections 3.2-3.4), the Slotine-Li adaptive
controller with projection and gain validation, the excitation measure, and offline
identification of recordings with a catalog of extra terms, and the catalog of
candidate physics that explains a model's residual. Imports nothing from
plant, monitor or api."""

from .candidates import CANDIDATES, Candidate, PreparedRecord, prepare
from .disturbance import PERIODIC_NAMES, PERIODIC_NAMES_DIRECTIONAL, periodic_columns
from .excitation import (
    column_mean_square,
    excitation,
    excitation_from_information,
    information_matrix,
    record_reference,
    unique_information,
)
from .friction import FRICTION_NAMES, FRICTION_NAMES_DIRECTIONAL, friction_columns, smooth_sign
from .identify import (
    FilterSettings,
    IdentificationResult,
    IdentificationStream,
    RegressionData,
    RegressorSpec,
    RunIdentification,
    TrajectoryResult,
    WindowedResult,
    identify,
    identify_run,
    identify_windows,
    regression_data,
    relative_force_error,
    track,
)
from .regressor import ARM_PARAM_NAMES, MECHANISMS, ModelStructure
from .slotine_li import (
    ControlStep,
    SlotineLiController,
    SlotineLiGains,
    default_gains,
    physical_bounds,
    task_gains,
)
from .terms import CATALOG, OFFSET, Term, revolute_unit, term

__all__ = [
    "ARM_PARAM_NAMES",
    "CANDIDATES",
    "CATALOG",
    "FRICTION_NAMES",
    "FRICTION_NAMES_DIRECTIONAL",
    "MECHANISMS",
    "OFFSET",
    "PERIODIC_NAMES",
    "PERIODIC_NAMES_DIRECTIONAL",
    "Candidate",
    "ControlStep",
    "FilterSettings",
    "IdentificationResult",
    "IdentificationStream",
    "ModelStructure",
    "PreparedRecord",
    "RegressionData",
    "RegressorSpec",
    "RunIdentification",
    "SlotineLiController",
    "SlotineLiGains",
    "Term",
    "TrajectoryResult",
    "WindowedResult",
    "column_mean_square",
    "default_gains",
    "excitation",
    "excitation_from_information",
    "friction_columns",
    "identify",
    "identify_run",
    "identify_windows",
    "information_matrix",
    "periodic_columns",
    "physical_bounds",
    "prepare",
    "record_reference",
    "regression_data",
    "relative_force_error",
    "revolute_unit",
    "smooth_sign",
    "task_gains",
    "term",
    "track",
    "unique_information",
]
