"""The four-control point-mass model with wind (the paper's Eqs. 13-38).

Controls: angle of attack, sideslip, bank angle (first-order lags behind
their commands; optionally a second-order bank response, ``Params.tau_phi_rate``) and thrust (through the F100 engine's power lag). The state
is the inertial flight path, so any wind -- constant, gusting, varying in
space -- enters through the air-relative velocity only.
"""

from jaxflight.point_mass._model import (
    MAX_GAMMA,
    MIN_AIRSPEED,
    TABLE_EDGE_TOLERANCE,
    Command,
    Outputs,
    State,
    check_bank_state,
    derivatives,
    envelope_status,
    outputs,
    step_response,
)
from jaxflight.point_mass._file import calibrated_params, load_params
from jaxflight.point_mass._params import TAU_NAMES, Params, body_to_wind_coefficients, default_params, paper_table1
from jaxflight.point_mass._simulate import flight_path, fly, simulate
from jaxflight.point_mass._trim import RESIDUALS, TrimResult, trim

__all__ = [
    "MAX_GAMMA", "MIN_AIRSPEED", "RESIDUALS", "TABLE_EDGE_TOLERANCE", "TAU_NAMES", "Command", "Outputs", "Params",
    "State", "TrimResult", "body_to_wind_coefficients", "calibrated_params", "check_bank_state", "default_params", "derivatives",
    "envelope_status", "flight_path", "fly", "load_params", "outputs", "paper_table1", "simulate", "step_response", "trim",
]  # fmt: skip
