"""Trim of the point-mass model: steady straight flight and steady turns.

The problem is solved relative to the air, where a constant wind drops out
(Galilean invariance): at the given airspeed, altitude, flight-path angle
and sideslip, find the angle of attack, the thrust and -- for a given turn
rate, 0 by default -- the bank angle for which V' = 0, gamma' = 0 and
psi' = turn rate; or, for a given bank angle, the angle of attack and thrust
(the turn rate follows). The engine's power state is the one giving that
thrust. A damped Newton iteration solves it from a cold start and the
solution is differentiated implicitly (:mod:`jaxflight._solve`).

In a constant wind the air-relative solution is then expressed in the
model's inertial state: the inertial velocity is the air velocity plus the
wind, and alpha, beta, phi are re-measured against it. For straight flight
this is an exact equilibrium of the model (the inertial velocity is then
constant). A turn in a wind is steady only relative to the air: the returned
state is that turn at t = 0, and the commands that keep it vary along the
turn (they are referenced to the inertial velocity), so the returned
command holds it only at t = 0.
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
from jaxflight.flight_path import body_to_wind, ned_to_wind_axes, path_angles
from jaxflight.point_mass._model import MIN_AIRSPEED, Command, Params, State, _derivatives
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MAX_TRIM_MACH = 1.0
"""Highest Mach number trim accepts (the end of the thrust tables)."""
RESIDUALS = ("V_dot", "gamma_dot", "turn_rate_error")
"""Residual components: m/s^2, rad/s, rad/s (the last only when the turn rate is given)."""


@pytree_dataclass
class TrimResult:
    """A trimmed flight condition.

    Attributes:
        state: the trimmed :class:`State` (in a wind: inertial, see the module
            notes).
        command: the :class:`Command` holding it (alpha, beta, phi rad;
            thrust N).
        residual: (3,) V' (m/s^2), gamma' (rad/s) and the turn-rate error
            (rad/s; 0 when the bank angle was given), relative to the air.
        turn_rate: rate of turn relative to the air (rad/s, positive right).
        status: :class:`~jaxflight.Status` code: OK, NOT_CONVERGED,
            CONTROL_LIMIT (converged, but the thrust is outside the engine's
            idle-maximum range or alpha_eff outside the tables) or NONFINITE.
        iterations: Newton iterations used.
    """

    state: State
    command: Command
    residual: jnp.ndarray
    turn_rate: jnp.ndarray
    status: jnp.ndarray
    iterations: jnp.ndarray


def _air_state(params: Params, z, condition, bank_given: bool):
    """State and command of the air-relative problem for unknowns z."""
    airspeed, altitude, gamma, sideslip, bank, heading, _ = condition
    alpha, thrust = z[0], z[1] * params.mass * params.g
    phi = bank if bank_given else z[2]
    atm = _atmosphere.evaluate(params.atmosphere, altitude)
    levels = _engine.thrust_levels(params.engine, altitude, airspeed / atm.speed_of_sound)
    power = _engine.power_at(levels, thrust, limit=False)
    zero = jnp.zeros_like(airspeed)
    state = State(V=airspeed, gamma=gamma, psi=heading, x=zero, y=zero, h=altitude, alpha=alpha, beta=sideslip, phi=phi, power=power,
                  phi_rate=None if params.tau_phi_rate is None else zero)  # fmt: skip
    return state, Command(alpha=alpha, beta=sideslip, phi=phi, thrust=thrust)


def _rates(params, state, command):
    d = _derivatives(params, state, command, Wind.calm(), jnp.zeros_like(state.V))[0]
    return d.V, d.gamma, d.psi


def _initial_guess(params: Params, condition, bank_given: bool):
    airspeed, altitude, gamma, sideslip, bank, _, turn_rate = condition
    atm = _atmosphere.evaluate(params.atmosphere, altitude)
    qs = 0.5 * atm.density * airspeed**2 * params.wing_area
    phi = bank if bank_given else jnp.arctan(turn_rate * airspeed / params.g)
    weight = params.mass * params.g
    needed = weight * jnp.cos(gamma) / jnp.cos(phi) / qs
    cl0, cl1 = params.cl(jnp.zeros_like(airspeed), sideslip), params.cl(0.1 + jnp.zeros_like(airspeed), sideslip)
    alpha = jnp.clip(0.1 * (needed - cl0) / (cl1 - cl0), -0.1, 0.3)
    thrust = qs * params.cd(alpha, sideslip) + weight * jnp.sin(gamma)
    z = [alpha, thrust / weight] + ([] if bank_given else [phi])
    return jnp.stack(z).astype(airspeed.dtype)


def trim(
    params: Params,
    airspeed,
    altitude,
    gamma=0.0,
    *,
    bank=None,
    sideslip=0.0,
    turn_rate=None,
    heading=0.0,
    wind: Wind | None = None,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the point-mass model for steady flight relative to the air.

    Two kinds of trim:

    * ``bank=None`` (default): the bank angle is solved for the given
      ``turn_rate`` (default 0: steady straight flight; with the paper's
      tables, whose side force is not zero at zero sideslip, straight flight
      needs a small bank).
    * ``bank`` given: a steady turn at that bank angle; the turn rate
      follows (``TrimResult.turn_rate``). ``bank=0`` with a sideslip gives
      the paper's sideslip turn.

    Args:
        params: the aircraft.
        airspeed: speed relative to the air (m/s).
        altitude: altitude (m).
        gamma: flight-path angle relative to the air (rad), positive climbing.
        bank: bank angle (rad), positive right wing down; or None.
        sideslip: sideslip angle (rad), held (default 0).
        turn_rate: rate of turn (rad/s) when ``bank`` is None; default 0.
        heading: course relative to the air (rad) at t = 0.
        wind: an optional :class:`~jaxflight.Wind` (constant winds: see the
            module notes); it is evaluated at t = 0 at the aircraft.
        tol: tolerance on the largest residual component (default 1e-10 in
            float64, 1e-4 in float32).
        max_iter: Newton iteration limit.

    Concrete arguments outside the envelope (airspeed below 30 m/s or above
    Mach 1, altitude outside 0-15,240 m, |gamma| above 60 deg, |bank| above
    80 deg, |turn rate| above 0.5 rad/s) raise ``ValueError``. Under
    ``jit``/``vmap`` they are not checked; the status reports a failed trim.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params must be jaxflight.point_mass.Params, got {type(params).__name__}")
    params.check()
    wind = check_wind(wind)
    if bank is not None and turn_rate is not None:
        raise ValueError("give either bank (the turn rate follows) or turn_rate (the bank is solved for), not both")
    bank_given = bank is not None
    top = min(params.engine.idle.row_axis.upper, _atmosphere.upper_limit(params.atmosphere))
    check_range("airspeed", airspeed, MIN_AIRSPEED, 1e4, "m/s")
    check_range("altitude", altitude, 0.0, top, "m", " (the thrust tables end at 15,240 m)")
    check_range("gamma", gamma, -math.radians(60), math.radians(60), "rad")
    if bank_given:
        check_range("bank", bank, -math.radians(80), math.radians(80), "rad")
    b_axis = params.cl.col_axis
    check_range("sideslip", sideslip, b_axis.lower, b_axis.upper, "rad", " (the range of the aerodynamic tables)")
    check_range("turn_rate", 0.0 if turn_rate is None else turn_rate, -0.5, 0.5, "rad/s")
    check_range("heading", heading, -10.0, 10.0, "rad")
    dtype = jnp.result_type(params.mass)
    values = (airspeed, altitude, gamma, sideslip, 0.0 if bank is None else bank, heading, 0.0 if turn_rate is None else turn_rate)
    condition = tuple(jnp.asarray(v, dtype) for v in values)
    for name, v in zip(("airspeed", "altitude", "gamma", "sideslip", "bank", "heading", "turn_rate"), condition):
        if v.shape != ():
            raise ValueError(f"{name} must be a scalar for one trim, got shape {v.shape}; batch trims with jax.vmap")
    mach = concrete(condition[0] / _atmosphere.evaluate(params.atmosphere, condition[1]).speed_of_sound)
    if mach is not None and mach > MAX_TRIM_MACH:
        raise ValueError(f"airspeed {float(condition[0]):g} m/s is Mach {float(mach):.3f}; the thrust tables end at Mach {MAX_TRIM_MACH}")
    tol = default_tol(dtype) if tol is None else float(tol)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
    return _solve(params, condition, wind, bank_given, tol, max_iter)


@functools.partial(jax.jit, static_argnames=("bank_given", "tol", "max_iter"))
def _solve(params, condition, wind, bank_given, tol, max_iter) -> TrimResult:
    turn_rate = condition[6]

    def f(z):
        state, command = _air_state(params, z, condition, bank_given)
        v_dot, gamma_dot, psi_dot = _rates(params, state, command)
        return jnp.stack([v_dot, gamma_dot] + ([] if bank_given else [psi_dot - turn_rate]))

    z, iterations, converged = solve_trim(f, _initial_guess(params, condition, bank_given), tol, max_iter)
    air_state, command = _air_state(params, z, condition, bank_given)
    v_dot, gamma_dot, psi_dot = _rates(params, air_state, command)
    residual = jnp.stack([v_dot, gamma_dot, psi_dot - turn_rate if not bank_given else jnp.zeros_like(psi_dot)])

    # inertial state: velocity = air velocity + wind; angles re-measured against it
    s = air_state
    ned_to_body = body_to_wind(s.alpha, s.beta).T @ ned_to_wind_axes(s.psi, s.gamma, s.phi)
    air_velocity = s.V * ned_to_wind_axes(s.psi, s.gamma, s.phi)[0]
    position = jnp.stack([s.x, s.y, -s.h])
    velocity = air_velocity + jnp.asarray(wind(jnp.zeros_like(s.V), position), s.V.dtype)
    speed, gamma, psi, alpha, beta, phi = path_angles(ned_to_body, velocity)
    state = s.replace(V=speed, gamma=gamma, psi=psi, alpha=alpha, beta=beta, phi=phi)
    command = command.replace(alpha=alpha, beta=beta, phi=phi)

    a_axis = params.cl.row_axis
    within = (s.power >= 0.0) & (s.power <= 100.0) & (s.alpha >= a_axis.lower) & (s.alpha <= a_axis.upper)
    finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(residual)) & jnp.isfinite(speed)
    status = jnp.where(
        ~finite, Status.NONFINITE, jnp.where(~converged, Status.NOT_CONVERGED, jnp.where(within, Status.OK, Status.CONTROL_LIMIT))
    ).astype(jnp.int32)
    return TrimResult(state=state, command=command, residual=residual, turn_rate=psi_dot, status=status, iterations=iterations)
