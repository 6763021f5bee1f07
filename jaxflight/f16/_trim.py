"""Trim of the rigid-body F-16: steady wings-level flight and steady turns.

The unknowns are z = (alpha, theta, phi, elevator, aileron, rudder,
throttle); sideslip is zero (a coordinated turn, beta = 0) and the body rates
are the turn rate omega about the vertical, (p, q, r) = omega (-sin theta,
sin phi cos theta, cos phi cos theta). The seven equations are the six body
accelerations (u, v, w, p, q, r)' = 0 and the climb rate h' = V sin(gamma);
the engine's power state equals its commanded power. A damped Newton
iteration solves them from a cold start; the solution is differentiated with
respect to the flight condition by the implicit function theorem
(``lax.custom_root``), not through the iterations.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp

from jaxflight import atmosphere as _atmosphere
from jaxflight import engine as _engine
from jaxflight._pytree import pytree_dataclass
from jaxflight._solve import default_tol, solve_trim
from jaxflight._validate import check_range, concrete
from jaxflight.f16._model import MIN_AIRSPEED, Controls, F16Params, State, _derivatives, _Rotation
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

UNKNOWNS = ("alpha", "theta", "phi", "elevator", "aileron", "rudder", "throttle")
MAX_TRIM_MACH = 1.2
"""Highest Mach number trim accepts: the thrust tables end at Mach 1 and are
extrapolated linearly (as the book does), which is trusted only a little way."""
RESIDUALS = ("u_dot", "v_dot", "w_dot", "p_dot", "q_dot", "r_dot", "climb_rate_error")
"""Residual components: m/s^2 x3, rad/s^2 x3, m/s."""


@pytree_dataclass
class TrimResult:
    """A trimmed flight condition.

    Attributes:
        state: the trimmed :class:`State` (inertial velocity includes the
            wind, if one was given).
        controls: the trim :class:`Controls` (throttle 0-1, surfaces rad).
        residual: (7,) the equations' residual at the solution, in the order
            RESIDUALS (m/s^2, rad/s^2, m/s).
        status: :class:`~jaxflight.Status` code: OK, NOT_CONVERGED,
            CONTROL_LIMIT (converged but a control beyond its limit) or
            NONFINITE.
        iterations: Newton iterations used.
    """

    state: State
    controls: Controls
    residual: jnp.ndarray
    status: jnp.ndarray
    iterations: jnp.ndarray


def _unpack(z, airspeed, altitude, turn_rate):
    alpha, theta, phi, el, ail, rdr, thr = (z[i] for i in range(7))
    sth, cth = jnp.sin(theta), jnp.cos(theta)
    zero = jnp.zeros_like(alpha)
    state = State(
        u=airspeed * jnp.cos(alpha), v=zero, w=airspeed * jnp.sin(alpha),
        p=-turn_rate * sth, q=turn_rate * jnp.sin(phi) * cth, r=turn_rate * jnp.cos(phi) * cth,
        phi=phi, theta=theta, psi=zero, x=zero, y=zero, h=altitude + zero,
        power=_engine.commanded_power(thr), elevator=el, aileron=ail, rudder=rdr,
    )  # fmt: skip
    return state, Controls(throttle=thr, elevator=el, aileron=ail, rudder=rdr)


def _residual(params, z, condition):
    airspeed, altitude, gamma, turn_rate = condition
    state, controls = _unpack(z, airspeed, altitude, turn_rate)
    d = _derivatives(params, state, controls, Wind.calm(), jnp.zeros_like(airspeed))[0]
    return jnp.stack([d.u, d.v, d.w, d.p, d.q, d.r, d.h - airspeed * jnp.sin(gamma)])


def _initial_guess(params, condition):
    airspeed, altitude, gamma, turn_rate = condition
    atm = _atmosphere.evaluate(params.atmosphere, altitude)
    qs = 0.5 * atm.density * airspeed**2 * params.wing_area
    phi = jnp.arctan(turn_rate * airspeed / params.g)
    lift_coefficient = params.mass * params.g * jnp.cos(gamma) / jnp.cos(phi) / qs
    alpha = jnp.clip(0.1 * lift_coefficient / 0.35, 0.0, 0.35)  # about 0.35 per 0.1 rad for this wing
    one = jnp.ones_like(airspeed)
    return jnp.stack([alpha, alpha + gamma, phi, -0.02 * one, 0.0 * one, 0.0 * one, 0.3 * one]).astype(airspeed.dtype)


def trim(
    params: F16Params,
    airspeed,
    altitude,
    gamma=0.0,
    turn_rate=0.0,
    *,
    wind: Wind | None = None,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the F-16 for steady flight relative to the air.

    Args:
        params: the aircraft.
        airspeed: true airspeed (m/s).
        altitude: altitude (m).
        gamma: flight-path angle relative to the air (rad), positive climbing.
        turn_rate: rate of turn about the vertical (rad/s), positive to the
            right; 0 gives wings-level flight. Turns are coordinated (beta = 0).
        wind: an optional :class:`~jaxflight.Wind`; the aircraft is trimmed
            relative to the air and its inertial velocity is the air velocity
            plus the wind at t = 0 (exact for a constant wind).
        tol: tolerance on the largest residual component (default 1e-10 in
            float64, 2e-3 in float32).
        max_iter: Newton iteration limit.

    Returns:
        A :class:`TrimResult`; check its ``status``.

    Concrete arguments outside the envelope (airspeed below 30 m/s, altitude
    outside 0-15,240 m, Mach above 1.2, |gamma| >= 60 deg, |turn rate| above
    0.5 rad/s) raise ``ValueError``. Under ``jit``/``vmap`` they are
    not checked; the status reports a failed trim instead.
    """
    if not isinstance(params, F16Params):
        raise TypeError(f"params must be jaxflight.f16.F16Params, got {type(params).__name__}")
    wind = check_wind(wind)
    top = min(params.engine.idle.row_axis.upper, _atmosphere.upper_limit(params.atmosphere))
    check_range("airspeed", airspeed, MIN_AIRSPEED, 1e4, "m/s")
    check_range("altitude", altitude, 0.0, top, "m", " (the thrust tables end at 15,240 m)")
    check_range("gamma", gamma, -math.radians(60), math.radians(60), "rad")
    check_range("turn_rate", turn_rate, -0.5, 0.5, "rad/s")
    dtype = jnp.result_type(params.mass)
    airspeed, altitude, gamma, turn_rate = (jnp.asarray(v, dtype) for v in (airspeed, altitude, gamma, turn_rate))
    for name, v in (("airspeed", airspeed), ("altitude", altitude), ("gamma", gamma), ("turn_rate", turn_rate)):
        if v.shape != ():
            raise ValueError(f"{name} must be a scalar for one trim, got shape {v.shape}; batch trims with jax.vmap")
    mach = concrete(airspeed / _atmosphere.evaluate(params.atmosphere, altitude).speed_of_sound)
    if mach is not None and mach > MAX_TRIM_MACH:
        raise ValueError(
            f"airspeed {float(airspeed):g} m/s is Mach {float(mach):.3f} at {float(altitude):g} m; the thrust tables "
            f"end at Mach 1 and trim extrapolates them only up to Mach {MAX_TRIM_MACH}"
        )
    tol = default_tol(dtype) if tol is None else float(tol)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
    return _solve(params, airspeed, altitude, gamma, turn_rate, wind, tol, max_iter)


@functools.partial(jax.jit, static_argnames=("tol", "max_iter"))
def _solve(params, airspeed, altitude, gamma, turn_rate, wind, tol, max_iter) -> TrimResult:
    dtype = airspeed.dtype
    condition = (airspeed, altitude, gamma, turn_rate)

    def f(z):
        return _residual(params, z, condition)

    z, iterations, converged = solve_trim(f, _initial_guess(params, condition), tol, max_iter)
    state, controls = _unpack(z, airspeed, altitude, turn_rate)
    residual = f(z)

    # add the wind: inertial velocity = air velocity + wind (in body axes)
    rot = _Rotation(state.phi, state.theta, state.psi)
    wn, we, wd = (c for c in jnp.asarray(wind(jnp.zeros((), dtype), jnp.stack([state.x, state.y, -state.h])), dtype))
    wx, wy, wz = rot.to_body(wn, we, wd)
    state = state.replace(u=state.u + wx, v=state.v + wy, w=state.w + wz)

    limits = params.actuators.limits
    alpha_axis = params.aero.cx.row_axis
    within = (
        (controls.throttle >= 0.0)
        & (controls.throttle <= 1.0)
        & (jnp.abs(controls.elevator) <= limits[0])
        & (jnp.abs(controls.aileron) <= limits[1])
        & (jnp.abs(controls.rudder) <= limits[2])
        & (z[0] >= alpha_axis.lower)
        & (z[0] <= alpha_axis.upper)
    )
    finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(residual))
    status = jnp.where(
        ~finite, Status.NONFINITE, jnp.where(~converged, Status.NOT_CONVERGED, jnp.where(within, Status.OK, Status.CONTROL_LIMIT))
    ).astype(jnp.int32)
    return TrimResult(state=state, controls=controls, residual=residual, status=status, iterations=iterations)


def turned_into_wind(state: State, heading, wind_ned) -> State:
    """A calm-air trim ``state`` turned to ``heading`` (rad), its inertial
    velocity the air velocity plus ``wind_ned`` (north, east, down, m/s):
    the same air-relative flight in that (constant) wind."""
    x = state.replace(psi=jnp.asarray(heading, state.u.dtype))
    wx, wy, wz = _Rotation(x.phi, x.theta, x.psi).to_body(*(jnp.asarray(w, x.u.dtype) for w in wind_ned))
    return x.replace(u=x.u + wx, v=x.v + wy, w=x.w + wz)
