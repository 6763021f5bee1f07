"""The four-control point-mass model with wind (the paper's Eqs. 13-38).

Controls: angle of attack, sideslip, bank angle (first-order lags behind
their commands; optionally a second-order bank response, ``Params.tau_phi_rate``) and thrust (through the F100 engine's power lag). The state
is the inertial flight path, so any wind -- constant, gusting, varying in
space -- enters through the air-relative velocity only.

The model interface is :mod:`jaxflight.f16`'s: ``vector_field``, ``step``, ``envelope_status``,
``flight_path_at``, ``trim``, ``linearize`` with the same names, argument order and return types.
"""

from jaxflight.point_mass._model import (
    MAX_GAMMA,
    MIN_AIRSPEED,
    TABLE_EDGE_TOLERANCE,
    Aux,
    Command,
    Outputs,
    State,
    check_bank_state,
    check_inputs,
    check_lags_stable,
    derivatives,
    envelope_limit,
    envelope_status,
    flight_path_at,
    loads,
    outputs,
    rates,
    step,
    step_response,
    vector_field,
)
from jaxflight.point_mass._file import (
    FORMAT,
    VERSION,
    calibrated_params,
    calibrated_schedule,
    condition_record,
    load_params,
    load_schedule,
    read_calibration,
    save_calibration,
)
from jaxflight.point_mass._params import (
    TABLE_READINGS,
    TAU_NAMES,
    Params,
    body_to_wind_coefficients,
    default_params,
    paper_step_commands,
    paper_table1,
    paper_time_constants,
)
from jaxflight.point_mass._schedule import SCHEDULED, ScheduledParams, params_at, schedule_of
from jaxflight.point_mass._linear import MODE_STATES, linearize
from jaxflight.point_mass._linear import OUTPUTS as LINEAR_OUTPUTS
from jaxflight.point_mass._linear import UNITS as LINEAR_UNITS
from jaxflight.point_mass._simulate import flight_path, fly, simulate
from jaxflight.point_mass._trim import RESIDUALS, TrimResult, trim, trim_grid

__all__ = [
    "LINEAR_OUTPUTS", "LINEAR_UNITS", "MODE_STATES", "linearize",
    "FORMAT", "MAX_GAMMA", "MIN_AIRSPEED", "VERSION", "condition_record", "read_calibration", "save_calibration", "RESIDUALS", "TABLE_EDGE_TOLERANCE", "TABLE_READINGS", "TAU_NAMES", "Aux", "Command", "Outputs", "Params",
    "State", "TrimResult", "body_to_wind_coefficients", "calibrated_params", "check_bank_state", "check_inputs",
    "check_lags_stable", "default_params", "derivatives", "envelope_limit", "envelope_status", "flight_path", "flight_path_at", "fly",
    "load_params", "loads", "outputs", "paper_step_commands", "paper_table1", "paper_time_constants", "rates", "simulate", "step", "step_response", "trim", "trim_grid",
    "vector_field", "SCHEDULED", "ScheduledParams", "params_at", "schedule_of", "calibrated_schedule", "load_schedule",
]  # fmt: skip
