"""The machine as it really is: mechanisms (seed eq. 1), the true friction and
periodic disturbance, unmodelled effects, faults, trajectories, the batched closed-
loop simulator, and recordings (read, write, validate; readers of real data sets).
Imports nothing from estimator, monitor or api."""

from .datasets import read_cranfield, read_emps, read_kuka, read_schunk, schunk_measurements
from .faults import (
    AbruptFault,
    Fault,
    FaultSchedule,
    GradualWear,
    IntermittentFault,
    apply_faults,
    fault_from_mapping,
    fault_to_mapping,
    load_faults,
)
from .model import (
    AXIS_FIELDS,
    MECHANISMS,
    AxisParams,
    PlantParams,
    friction_force,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    potential_energy,
    resolve_parameter,
    two_link_arm,
    with_overrides,
    xy_table,
    xy_table_realistic,
)
from .recording import (
    INTERPOLATED,
    Samples,
    check_sampling,
    iter_recording,
    read_recording,
    write_recording,
)
from .sim import Measurement, PlantSim, SimResult, SimulationDiverged, simulate
from .trajectories import Circle, MultiSine, PointToPoint

__all__ = [
    "AXIS_FIELDS",
    "INTERPOLATED",
    "MECHANISMS",
    "AbruptFault",
    "AxisParams",
    "Circle",
    "Fault",
    "FaultSchedule",
    "GradualWear",
    "IntermittentFault",
    "Measurement",
    "MultiSine",
    "PlantParams",
    "PlantSim",
    "PointToPoint",
    "Samples",
    "SimResult",
    "SimulationDiverged",
    "apply_faults",
    "check_sampling",
    "fault_from_mapping",
    "fault_to_mapping",
    "friction_force",
    "inverse_dynamics",
    "iter_recording",
    "kinetic_energy",
    "load_faults",
    "mass_matrix",
    "potential_energy",
    "read_cranfield",
    "read_emps",
    "read_kuka",
    "read_recording",
    "read_schunk",
    "resolve_parameter",
    "schunk_measurements",
    "simulate",
    "two_link_arm",
    "with_overrides",
    "write_recording",
    "xy_table",
    "xy_table_realistic",
]
