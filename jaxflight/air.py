"""Air data, one copy for both models: the wind at the aircraft, the air-relative velocity in body
axes, its angle of attack and sideslip, airspeed, Mach and dynamic pressure (the paper's Eqs.
26-32 with the corrections of ``shared/paper/EQUATION_NOTES.md``: Q = rho V_a^2 / 2).

Both models hold the *inertial* velocity; the aerodynamics see the velocity relative to the air,
the inertial one less the wind, each in body axes.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from jaxflight import atmosphere as _atmosphere
from jaxflight._fastmath import atan2
from jaxflight._numerics import materialize, safe_norm
from jaxflight._pytree import pytree_dataclass
from jaxflight.wind import Wind


@pytree_dataclass
class AirData:
    """The air-relative flight condition of one aircraft.

    Attributes:
        airspeed: true airspeed (m/s), |velocity relative to the air|.
        alpha: angle of attack (rad) of the air-relative velocity (alpha_eff of the paper).
        beta: sideslip angle (rad) of the air-relative velocity (beta_eff).
        mach: Mach number.
        dynamic_pressure: 0.5 rho airspeed^2 (Pa).
        density: air density (kg/m^3).
        wind_body: (3,) wind in body axes (m/s).
        velocity_body: (u, v, w), the velocity relative to the air in body axes (m/s): three
            arrays, not stacked (a stack's slices are new values to XLA, and what is computed
            from them again is not shared with what air_data computed from the components).
    """

    airspeed: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    mach: jnp.ndarray
    dynamic_pressure: jnp.ndarray
    density: jnp.ndarray
    wind_body: jnp.ndarray
    velocity_body: tuple


def position_ned(state: Any) -> jnp.ndarray:
    """Inertial position (north, east, down) in m of a state with fields ``x``, ``y`` (m north,
    east) and ``h`` (altitude, m): where a :class:`~jaxflight.Wind` is evaluated."""
    return jnp.stack([state.x, state.y, -state.h])


def wind_at(wind: Wind, t, state: Any) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """The wind (north, east, down; m/s) at time ``t`` (s) at the aircraft, in the dtype of its altitude."""
    wn, we, wd = (c for c in jnp.asarray(wind(t, position_ned(state)), jnp.result_type(state.h)))
    return wn, we, wd


def air_data(atmosphere_model: str, velocity_body, wind_body, altitude) -> AirData:
    """:class:`AirData` from the inertial velocity and the wind (both (u, v, w) body components,
    m/s) at ``altitude`` (m) in the atmosphere ``atmosphere_model``. alpha, beta, Mach, dynamic
    pressure are computed once (one fusion barrier: each feeds many consumers; the density, which
    the models' steps do not use, stays out of it: a fifth row made the sweep's chunk slower)."""
    ua, va, wa = (c - wc for c, wc in zip(velocity_body, wind_body))
    airspeed = safe_norm(jnp.stack([ua, va, wa]), axis=0)  # Eq. (28)
    atm = _atmosphere.evaluate(atmosphere_model, altitude)
    alpha, beta, qbar, mach = materialize(
        atan2(wa, ua),  # Eq. (26), corrected
        atan2(va, safe_norm(jnp.stack([ua, wa]), axis=0)),  # Eq. (27): asin(va / airspeed)
        0.5 * atm.density * airspeed**2,  # Eq. (32), with the airspeed
        airspeed / atm.speed_of_sound,
    )
    rho = atm.density
    return AirData(
        airspeed=airspeed, alpha=alpha, beta=beta, mach=mach, dynamic_pressure=qbar, density=rho,
        wind_body=jnp.stack(list(wind_body)), velocity_body=(ua, va, wa),
    )  # fmt: skip
