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

import jax
import jax.numpy as jnp

from jaxflight import atmosphere as _atmosphere
from jaxflight import engine as _engine
from jaxflight._pytree import pytree_dataclass
from jaxflight._solve import solve_grid, solve_trim, trim_condition
from jaxflight.air import wind_at
from jaxflight.f16._model import Controls, F16Params, State, _aux, _rates
from jaxflight.frames import Euler321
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

    The same fields as :class:`jaxflight.point_mass.TrimResult`.

    Attributes:
        state: the trimmed :class:`State` (inertial velocity includes the
            wind, if one was given).
        inputs: the trim :class:`Controls` (throttle 0-1, surfaces rad);
            also as ``controls``.
        residual: (7,) the equations' residual at the solution, in the order
            RESIDUALS (m/s^2, rad/s^2, m/s).
        turn_rate: rate of turn about the vertical (rad/s, positive right).
        status: :class:`~jaxflight.Status` code: OK, NOT_CONVERGED,
            CONTROL_LIMIT (converged but a control beyond its limit) or
            NONFINITE.
        iterations: Newton iterations used.
    """

    state: State
    inputs: Controls
    residual: jnp.ndarray
    turn_rate: jnp.ndarray
    status: jnp.ndarray
    iterations: jnp.ndarray

    @property
    def controls(self) -> Controls:
        """The trim controls, :attr:`inputs` (the name this model's inputs have)."""
        return self.inputs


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
    aux = _aux(params, state, (controls.elevator, controls.aileron, controls.rudder), Wind.calm(), jnp.zeros_like(airspeed), None)
    d = _rates(params, state, controls, aux)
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
    *,
    gamma=0.0,
    turn_rate=0.0,
    heading=0.0,
    wind: Wind | None = None,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the F-16 for steady flight relative to the air.

    The same keywords as :func:`jaxflight.point_mass.trim` (which has ``bank`` and
    ``sideslip`` besides).

    Args:
        params: the aircraft.
        airspeed: true airspeed (m/s).
        altitude: altitude (m).
        gamma: flight-path angle relative to the air (rad), positive climbing.
        turn_rate: rate of turn about the vertical (rad/s), positive to the
            right; 0 gives wings-level flight. Turns are coordinated (beta = 0).
        heading: heading relative to the air (rad) at t = 0 (the body's yaw angle).
        wind: an optional :class:`~jaxflight.Wind`; the aircraft is trimmed
            relative to the air and its inertial velocity is the air velocity
            plus the wind at t = 0 (exact for a constant wind).
        tol: tolerance on the largest residual component (default 1e-10 in
            float64, 1e-4 in float32).
        max_iter: Newton iteration limit.

    Returns:
        A :class:`TrimResult`; check its ``status``.

    Concrete arguments outside the envelope (airspeed below 30 m/s, altitude
    outside 0-15,240 m, Mach above 1.2, |gamma| above 60 deg, |turn rate| above
    0.5 rad/s, |heading| above 10 rad) raise ``ValueError``. Under ``jit``/``vmap`` they are
    not checked; the status reports a failed trim instead.
    """
    if not isinstance(params, F16Params):
        raise TypeError(f"params must be jaxflight.f16.F16Params, got {type(params).__name__}")
    wind = check_wind(wind)
    c, tol = trim_condition(params, MAX_TRIM_MACH, tol, max_iter, airspeed=airspeed, altitude=altitude, gamma=gamma,
                            turn_rate=turn_rate, heading=heading)  # fmt: skip
    return _solve(params, c["airspeed"], c["altitude"], c["gamma"], c["turn_rate"], c["heading"], wind, tol, max_iter)


def trim_grid(
    params: F16Params,
    airspeed,
    altitude,
    gamma=0.0,
    turn_rate=0.0,
    *,
    heading=0.0,
    wind: Wind | None = None,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the F-16 at every condition of a grid, in one call (vmapped).

    Args:
        params: the aircraft.
        airspeed, altitude, gamma, turn_rate: the grid's axes (m/s, m, rad, rad/s), each a number
            or a 1-D sequence; the grid is their outer product.
        heading, wind, tol, max_iter: as :func:`trim`, the same for every condition.

    Returns:
        A :class:`TrimResult` whose fields have the grid's shape in front, one dimension per
        axis given as a sequence in the order above (``result.status[i, j]`` for ``airspeed[i]``,
        ``altitude[j]``). Conditions outside :func:`trim`'s envelope are not solved: status
        ``LEFT_ENVELOPE``, NaN values. Each condition has its own status and residual; check them
        (``jaxflight.status.summary(result.status)``). Non-finite axis values raise ``ValueError``.

    ``jax.vmap(f16.linearize, (None, 0))`` of the flattened result (``jax.tree.map(lambda a:
    a.reshape(-1, *a.shape[k:]), result)``) linearises them all.
    """
    if not isinstance(params, F16Params):
        raise TypeError(f"params must be jaxflight.f16.F16Params, got {type(params).__name__}")
    wind = check_wind(wind)
    c, tol = trim_condition(params, MAX_TRIM_MACH, tol, max_iter, airspeed=200.0, altitude=3000.0, gamma=0.0,
                            turn_rate=0.0, heading=heading)  # fmt: skip

    return solve_grid(params, MAX_TRIM_MACH, _grid_one, (c["heading"], wind), tol, max_iter,
                      airspeed=airspeed, altitude=altitude, gamma=gamma, turn_rate=turn_rate)  # fmt: skip


def _grid_one(params, args, airspeed, altitude, gamma, turn_rate, *, tol, max_iter):
    heading, wind = args
    return _solve(params, airspeed, altitude, gamma, turn_rate, heading, wind, tol, max_iter)


@functools.partial(jax.jit, static_argnames=("tol", "max_iter"))
def _solve(params, airspeed, altitude, gamma, turn_rate, heading, wind, tol, max_iter) -> TrimResult:
    dtype = airspeed.dtype
    condition = (airspeed, altitude, gamma, turn_rate)

    def f(z):
        return _residual(params, z, condition)

    z, residual, iterations, converged = solve_trim(f, _initial_guess(params, condition), tol, max_iter)
    state, controls = _unpack(z, airspeed, altitude, turn_rate)

    # turn to the heading and add the wind: inertial velocity = air velocity + wind (in body axes)
    state = state.replace(psi=heading)
    wx, wy, wz = Euler321.of(state.phi, state.theta, state.psi).to_frame(*wind_at(wind, jnp.zeros((), dtype), state))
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
    return TrimResult(state=state, inputs=controls, residual=residual, turn_rate=turn_rate, status=status, iterations=iterations)
