"""The flight envelope both models share: where their tables, atmosphere and equations hold.

A rollout reports ``Status.LEFT_ENVELOPE`` (never raises) when a sample leaves it; trims refuse
a concrete condition outside it. Each model adds its own aerodynamic-table limits.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxflight import atmosphere as _atmosphere
from jaxflight.engine import EngineParams

ALTITUDE_TOLERANCE = 1e-3
"""Altitude (m) by which a sample may pass below sea level before it has left the envelope: a trim
at sea level drifts by round-off (1e-8 m in a minute), which is not a landing."""
MIN_AIRSPEED = 30.0
"""Airspeed (m/s) below which a rollout reports leaving the envelope: both models divide by the
airspeed (guarded far below this), and their tables hold for flight, not for standing still."""


def ceiling(engine: EngineParams, atmosphere_model: str) -> float:
    """The highest altitude (m) of the envelope: the top of the thrust tables (15,240 m) or of the
    atmosphere model, whichever is lower."""
    return min(engine.idle.row_axis.upper, _atmosphere.upper_limit(atmosphere_model))


def max_mach(engine: EngineParams) -> float:
    """The highest Mach number of the envelope: the end of the thrust tables (1.0)."""
    return engine.idle.col_axis.upper


def inside(engine: EngineParams, atmosphere_model: str, altitude, mach, airspeed) -> jnp.ndarray:
    """Whether ``altitude`` (m), ``mach`` and ``airspeed`` (m/s) lie inside the shared envelope:
    altitude from 0 (less :data:`ALTITUDE_TOLERANCE`) to :func:`ceiling`, Mach up to
    :func:`max_mach`, airspeed at least :data:`MIN_AIRSPEED`."""
    return all_within(shared_checks(engine, atmosphere_model, altitude, mach, airspeed))


LIMITS = ("altitude_low", "altitude_high", "mach", "airspeed", "alpha", "beta", "gamma", "schedule")
"""The envelope's limits, in the order :func:`first_limit` names them: altitude below sea level (a
landing or a crash), above the ceiling; Mach above the thrust tables'; airspeed (or the point
mass's speed) below :data:`MIN_AIRSPEED`; alpha or beta outside the aerodynamic tables; the point
mass's |gamma| above its limit; the point mass's altitude or airspeed off the grid of its
scheduled params (:class:`jaxflight.point_mass.ScheduledParams`). A limit code is 0 inside the
envelope, else 1 + the index here."""


def shared_checks(engine: EngineParams, atmosphere_model: str, altitude, mach, airspeed) -> dict:
    """The shared limits of :func:`inside`, one boolean (True: within) per name of :data:`LIMITS`."""
    return {
        "altitude_low": altitude >= -ALTITUDE_TOLERANCE,
        "altitude_high": altitude <= ceiling(engine, atmosphere_model),
        "mach": mach <= max_mach(engine),
        "airspeed": airspeed >= MIN_AIRSPEED,
    }


def first_limit(checks: dict) -> jnp.ndarray:
    """The limit code (int32) of ``checks`` (limit name -> True where within it): 0 if all hold,
    else 1 + the index in :data:`LIMITS` of the first that does not."""
    code = jnp.int32(0)
    for index in reversed(range(len(LIMITS))):
        if LIMITS[index] in checks:
            code = jnp.where(checks[LIMITS[index]], code, jnp.int32(index + 1))
    return code


def all_within(checks: dict) -> jnp.ndarray:
    """Whether every check of ``checks`` (limit name -> True where within it) holds."""
    values = list(checks.values())
    ok = values[0]
    for v in values[1:]:
        ok = ok & v
    return ok


def describe_limit(code: int) -> str:
    """The name of a limit code (:data:`LIMITS`; "none" for 0)."""
    code = int(code)
    if code == 0:
        return "none"
    if not 1 <= code <= len(LIMITS):
        raise ValueError(f"limit code must be 0 to {len(LIMITS)}, got {code}")
    return LIMITS[code - 1]


def within(x, axis, tolerance: float = 0.0) -> jnp.ndarray:
    """Whether ``x`` lies within the breakpoints of a table ``axis`` (an ``Axis``), give or take
    ``tolerance`` (same unit)."""
    return (x >= axis.lower - tolerance) & (x <= axis.upper + tolerance)
