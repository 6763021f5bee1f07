"""Bryson's supersonic interceptor: a vertical-plane point mass with mass depletion.

The aircraft of Bryson's minimum-time-to-climb problem (A. E. Bryson, M. N.
Desai, W. C. Hoffman, "Energy-State Approximation in Performance Optimization
of Supersonic Aircraft", Journal of Aircraft 6(6), 1969), with the smooth
aerodynamic fits and the smoothed thrust table published with the OpenMDAO
dymos example ``min_time_climb`` (figures only). It is not the F-16 and not the
paper's model; jaxflight has it as the external check of
:mod:`jaxflight.optimize` (the published optimum is 321-324 s).

State (SI): ``[r (m downrange), h (m geometric altitude), v (m/s airspeed),
gamma (rad flight-path angle), m (kg mass)]``; control: ``alpha`` (rad).

    r' = v cos(gamma)          h' = v sin(gamma)
    v' = (T cos(alpha) - D) / m - g sin(gamma)
    gamma' = (T sin(alpha) + L) / (m v) - (g / v) cos(gamma)
    m' = -T / (g0 Isp)

with L = q S CLa(M) alpha, D = q S (CD0(M) + kappa(M) CLa(M) alpha^2), q and M
from the 1976 standard atmosphere at geometric altitude h (the package's
:func:`jaxflight.atmosphere.isa1976`, which converts to geopotential altitude
as the dymos example does), and T the full-throttle thrust table interpolated
by a tensor-product natural cubic spline (the dymos example's convention).
"""

from __future__ import annotations

import functools
import json
from importlib import resources

import jax.numpy as jnp
import numpy as np

from jaxflight import atmosphere
from jaxflight._pytree import pytree_dataclass, static
from jaxflight._tables import natural_spline_matrix, spline_weights

DATA_FILE = "bryson_min_time_climb.json"

STATE_NAMES = ("r (m)", "h (m)", "v (m/s)", "gamma (rad)", "m (kg)")
CONTROL_NAMES = ("alpha (rad)",)


@functools.cache
def data() -> dict:
    """The problem's published data (``jaxflight/data/bryson_min_time_climb.json``)."""
    return json.loads(resources.files("jaxflight").joinpath("data", DATA_FILE).read_text())


@pytree_dataclass
class Params:
    """The interceptor's data (SI).

    Attributes:
        thrust_table: full-throttle thrust (N), (n_altitude, n_mach).
        altitude_knots: geometric altitudes of the table's rows (m); static.
        mach_knots: Mach numbers of its columns; static.
        area: reference wing area S (m^2).
        isp: specific impulse (s).
        g: gravity in the equations of motion (m/s^2).
        g0: standard gravity in the fuel flow (m/s^2).
    """

    thrust_table: jnp.ndarray
    area: jnp.ndarray
    isp: jnp.ndarray
    g: jnp.ndarray
    g0: jnp.ndarray
    altitude_knots: tuple = static()
    mach_knots: tuple = static()


def default_params(dtype=jnp.float64) -> Params:
    """The published data, converted to SI (lbf to N, ft to m with the file's factors)."""
    d = data()["dynamics"]
    prop = d["propulsion"]
    table = prop["max_thrust_lbf"]
    units = prop["units"]
    const = d["constants"]
    return Params(
        thrust_table=jnp.asarray(np.array(table["values"]) * units["lbf_to_N"], dtype),
        area=jnp.asarray(const["S_m2"], dtype),
        isp=jnp.asarray(prop["Isp_s"], dtype),
        g=jnp.asarray(const["g_m_s2"], dtype),
        g0=jnp.asarray(const["g0_m_s2"], dtype),
        altitude_knots=tuple(float(h) * units["ft_to_m"] for h in table["altitude_ft"]),
        mach_knots=tuple(float(m) for m in table["mach"]),
    )


def thrust(params: Params, h, mach):
    """Full-throttle thrust (N) at geometric altitude ``h`` (m) and Mach ``mach``."""
    Kh = natural_spline_matrix(np.array(params.altitude_knots))
    Km = natural_spline_matrix(np.array(params.mach_knots))
    wh = spline_weights(params.altitude_knots, Kh, h)
    wm = spline_weights(params.mach_knots, Km, mach)
    return wh @ params.thrust_table @ wm


def _sech2(x):
    t = jnp.tanh(x)
    return 1.0 - t * t


def lift_slope(mach):
    """CLa(M) (per rad), the dymos example's fit."""
    low = 3.44 + _sech2((mach - 1.0) / 0.06)
    high = 3.44 + _sech2(0.15 / 0.06) - (0.96 / 0.63) * (mach - 1.15)
    return jnp.where(mach < 1.15, low, high)


def zero_lift_drag(mach):
    """CD0(M), the dymos example's fit."""
    low = 0.013 + 0.0144 * (1.0 + jnp.tanh((mach - 0.98) / 0.06))
    high = 0.013 + 0.0144 * (1.0 + jnp.tanh(0.17 / 0.06)) - 0.011 * (mach - 1.15)
    return jnp.where(mach < 1.15, low, high)


def induced_drag_factor(mach):
    """kappa(M), the dymos example's fit."""
    low = 0.54 + 0.15 * (1.0 + jnp.tanh((mach - 0.9) / 0.06))
    high = 0.54 + 0.15 * (1.0 + jnp.tanh(0.25 / 0.06)) + 0.14 * (mach - 1.15)
    return jnp.where(mach < 1.15, low, high)


def mach_number(h, v):
    """Mach number at geometric altitude ``h`` (m) and airspeed ``v`` (m/s)."""
    return v / atmosphere.isa1976(h).speed_of_sound


def vector_field(params: Params, x, alpha):
    """d/dt of the state ``x`` (5,) (see the module docstring) at angle of attack ``alpha`` (rad)."""
    h, v, gamma, m = x[1], x[2], x[3], x[4]
    air = atmosphere.isa1976(h)
    mach = v / air.speed_of_sound
    q = 0.5 * air.density * v * v
    cla = lift_slope(mach)
    lift = q * params.area * cla * alpha
    drag = q * params.area * (zero_lift_drag(mach) + induced_drag_factor(mach) * cla * alpha * alpha)
    T = thrust(params, h, mach)
    sg, cg = jnp.sin(gamma), jnp.cos(gamma)
    return jnp.stack(
        [
            v * cg,
            v * sg,
            (T * jnp.cos(alpha) - drag) / m - params.g * sg,
            (T * jnp.sin(alpha) + lift) / (m * v) - (params.g / v) * cg,
            -T / (params.g0 * params.isp),
        ]
    )
