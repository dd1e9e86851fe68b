"""The model the controller believes: regressor of the merged friction and periodic-
disturbance model (de Jager 1994, seed sections 3.2-3.4), the Slotine-Li adaptive
controller with projection and gain validation, the excitation measure, and offline
identification of recordings. Imports nothing from plant, monitor or api."""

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
from .regressor import ARM_PARAM_NAMES, MECHANISMS, ModelStructure

__all__ = [
    "ARM_PARAM_NAMES",
    "FRICTION_NAMES",
    "FRICTION_NAMES_DIRECTIONAL",
    "MECHANISMS",
    "PERIODIC_NAMES",
    "PERIODIC_NAMES_DIRECTIONAL",
    "ModelStructure",
    "column_mean_square",
    "excitation",
    "excitation_from_information",
    "friction_columns",
    "information_matrix",
    "periodic_columns",
    "record_reference",
    "smooth_sign",
    "unique_information",
]
