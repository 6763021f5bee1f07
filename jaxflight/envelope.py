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
    return (
        (altitude >= -ALTITUDE_TOLERANCE)
        & (altitude <= ceiling(engine, atmosphere_model))
        & (mach <= max_mach(engine))
        & (airspeed >= MIN_AIRSPEED)
    )


def within(x, axis, tolerance: float = 0.0) -> jnp.ndarray:
    """Whether ``x`` lies within the breakpoints of a table ``axis`` (an ``Axis``), give or take
    ``tolerance`` (same unit)."""
    return (x >= axis.lower - tolerance) & (x <= axis.upper + tolerance)
