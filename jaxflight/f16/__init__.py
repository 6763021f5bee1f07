"""The Stevens & Lewis rigid-body F-16 (6-DOF), in SI."""

from jaxflight.f16._compat import CONTROL_NAMES, STATE_NAMES, stevens_lewis_xdot
from jaxflight.f16._model import (
    MIN_AIRSPEED,
    AirData,
    Controls,
    Outputs,
    State,
    air_data,
    derivatives,
    envelope_status,
    outputs,
)
from jaxflight.f16._simulate import flight_path, simulate
from jaxflight.f16._trim import TrimResult, trim
from jaxflight.f16._params import (
    DAMPING_NAMES,
    Actuators,
    AeroTables,
    F16Params,
    InertiaTerms,
    book_inertia_terms,
    default_params,
)

__all__ = [
    "AeroTables", "Actuators", "AirData", "CONTROL_NAMES", "Controls", "DAMPING_NAMES", "F16Params",
    "InertiaTerms", "MIN_AIRSPEED", "Outputs", "STATE_NAMES", "State", "air_data", "book_inertia_terms",
    "TrimResult", "default_params", "derivatives", "envelope_status", "flight_path", "outputs", "simulate",
    "stevens_lewis_xdot", "trim",
]  # fmt: skip
