"""Atmosphere models, in SI: the book's F-16 atmosphere and ISA 1976 to 20 km.

Both take the geometric altitude above sea level ``h`` (m) and return an
:class:`AtmosphereState`. A model is chosen by name in the params
(``F16Params.atmosphere``), so the choice is static configuration.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxflight import units
from jaxflight._pytree import pytree_dataclass

STEVENS_LEWIS = "stevens_lewis"
ISA1976 = "isa1976"
MODELS = (STEVENS_LEWIS, ISA1976)


@pytree_dataclass
class AtmosphereState:
    """Air properties at one altitude.

    Attributes:
        density: air density (kg/m^3).
        temperature: static temperature (K).
        pressure: static pressure (Pa).
        speed_of_sound: (m/s).
    """

    density: jnp.ndarray
    temperature: jnp.ndarray
    pressure: jnp.ndarray
    speed_of_sound: jnp.ndarray


# --- Stevens & Lewis, Aircraft Control and Simulation, Appendix A, "ADC" ---
# Published in ft, slug and deg R: rho = 2.377e-3 tfac^4.14 slug/ft^3 with
# tfac = 1 - 0.703e-5 h[ft]; T = 519 tfac R below 35,000 ft, 390 R above;
# a = sqrt(1.4 * 1716.3 * T). Converted here with exact unit factors.
_SL_RHO0 = 2.377e-3 * units.SLUG_PER_FT3  # kg/m^3
_SL_TFAC_PER_M = 0.703e-5 / units.FT  # 1/m
_SL_T0 = 519.0 * units.RANKINE  # K
_SL_T_STRAT = 390.0 * units.RANKINE  # K
_SL_TROPOPAUSE = 35000.0 * units.FT  # m
_SL_R = 1716.3 * units.FT**2 / units.RANKINE  # J/(kg K)
_GAMMA_AIR = 1.4


def stevens_lewis(h: jnp.ndarray) -> AtmosphereState:
    """The atmosphere of the book's F-16 model (its air-data computer).

    Args:
        h: geometric altitude (m). Valid from sea level to about 40 km, where
            ``tfac`` reaches zero; the book uses it up to the tables' 15.2 km.
    """
    h = jnp.asarray(h)
    tfac = 1.0 - _SL_TFAC_PER_M * h
    temperature = jnp.where(h >= _SL_TROPOPAUSE, _SL_T_STRAT, _SL_T0 * tfac)
    density = _SL_RHO0 * jnp.exp(4.14 * jnp.log(tfac))  # tfac**4.14; XLA's pow is a slow scalar call on the CPU
    return AtmosphereState(
        density=density,
        temperature=temperature,
        pressure=density * _SL_R * temperature,
        speed_of_sound=jnp.sqrt(_GAMMA_AIR * _SL_R * temperature),
    )


# --- U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), lowest two layers ---
_ISA_R = 8.31432 / 0.0289644  # J/(kg K): R* / M0 as defined by the standard
_ISA_G0 = 9.80665  # m/s^2
_ISA_EARTH_RADIUS = 6356766.0  # m, r0 of the geopotential conversion
_ISA_T0 = 288.15  # K
_ISA_P0 = 101325.0  # Pa
_ISA_LAPSE = -0.0065  # K per geopotential m, 0-11 km
_ISA_H1 = 11000.0  # geopotential m
_ISA_T1 = _ISA_T0 + _ISA_LAPSE * _ISA_H1  # 216.65 K
_ISA_P1 = _ISA_P0 * (_ISA_T1 / _ISA_T0) ** (-_ISA_G0 / (_ISA_LAPSE * _ISA_R))
ISA_CEILING = 20000.0
"""Geopotential altitude (m) up to which the two layers used here hold."""


def isa1976(h: jnp.ndarray) -> AtmosphereState:
    """U.S. Standard Atmosphere 1976, geometric altitude ``h`` (m), 0-20 km.

    Geometric altitude is converted to geopotential altitude
    ``H = r0 h / (r0 + h)``; the troposphere has a lapse rate of -6.5 K/km up
    to H = 11 km, then the layer is isothermal at 216.65 K to 20 km. Above
    20 km the isothermal layer is continued (outside the standard's second
    layer; rollouts report it as leaving the envelope).
    """
    h = jnp.asarray(h)
    geo = _ISA_EARTH_RADIUS * h / (_ISA_EARTH_RADIUS + h)
    t_tropo = _ISA_T0 + _ISA_LAPSE * geo
    in_tropo = geo < _ISA_H1
    temperature = jnp.where(in_tropo, t_tropo, _ISA_T1)
    ratio = jnp.where(in_tropo, t_tropo, _ISA_T1) / _ISA_T0
    p_tropo = _ISA_P0 * jnp.exp((-_ISA_G0 / (_ISA_LAPSE * _ISA_R)) * jnp.log(ratio))  # ratio ** exponent
    p_strat = _ISA_P1 * jnp.exp(-_ISA_G0 * (geo - _ISA_H1) / (_ISA_R * _ISA_T1))
    pressure = jnp.where(in_tropo, p_tropo, p_strat)
    return AtmosphereState(
        density=pressure / (_ISA_R * temperature),
        temperature=temperature,
        pressure=pressure,
        speed_of_sound=jnp.sqrt(_GAMMA_AIR * _ISA_R * temperature),
    )


_BY_NAME = {STEVENS_LEWIS: stevens_lewis, ISA1976: isa1976}


def check_model(name: str) -> str:
    """Return ``name`` if it names an atmosphere model, else raise ``ValueError``."""
    if name not in _BY_NAME:
        raise ValueError(f"unknown atmosphere {name!r}; choose one of {MODELS}")
    return name


def evaluate(name: str, h: jnp.ndarray) -> AtmosphereState:
    """Air properties at geometric altitude ``h`` (m) from the named model."""
    return _BY_NAME[check_model(name)](h)


def upper_limit(name: str) -> float:
    """Highest geometric altitude (m) at which the named model is valid."""
    if check_model(name) == ISA1976:
        return _ISA_EARTH_RADIUS * ISA_CEILING / (_ISA_EARTH_RADIUS - ISA_CEILING)
    return 1.0 / _SL_TFAC_PER_M * 0.99
