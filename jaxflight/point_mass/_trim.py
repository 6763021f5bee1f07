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
from jaxflight._solve import solve_grid, solve_trim, trim_condition
from jaxflight._validate import check_range
from jaxflight.air import wind_at
from jaxflight.frames import Euler321, WindToBody, path_angles
from jaxflight.point_mass._model import Command, Params, State, _aux, _rates
from jaxflight.point_mass._schedule import ScheduledParams, params_at
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MAX_TRIM_MACH = 1.0
"""Highest Mach number trim accepts (the end of the thrust tables)."""
RESIDUALS = ("V_dot", "gamma_dot", "turn_rate_error")
"""Residual components: m/s^2, rad/s, rad/s (the last only when the turn rate is given)."""


@pytree_dataclass
class TrimResult:
    """A trimmed flight condition.

    The same fields as :class:`jaxflight.f16.TrimResult`.

    Attributes:
        state: the trimmed :class:`State` (in a wind: inertial, see the module
            notes).
        inputs: the :class:`Command` holding it (alpha, beta, phi rad;
            thrust N); also as ``command``.
        residual: (3,) V' (m/s^2), gamma' (rad/s) and the turn-rate error
            (rad/s; 0 when the bank angle was given), relative to the air.
        turn_rate: rate of turn relative to the air (rad/s, positive right).
        status: :class:`~jaxflight.Status` code: OK, NOT_CONVERGED,
            CONTROL_LIMIT (converged, but the thrust is outside the engine's
            idle-maximum range or alpha_eff outside the tables) or NONFINITE.
        iterations: Newton iterations used.
    """

    state: State
    inputs: Command
    residual: jnp.ndarray
    turn_rate: jnp.ndarray
    status: jnp.ndarray
    iterations: jnp.ndarray

    @property
    def command(self) -> Command:
        """The trim command, :attr:`inputs` (the name this model's inputs have)."""
        return self.inputs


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


def _path_rates(params, state, command):
    d = _rates(params, state, command, _aux(params, state, command.alpha, Wind.calm(), jnp.zeros_like(state.V)))
    return d.V, d.gamma, d.psi


def _initial_guess(params: Params, condition, bank_given: bool):
    airspeed, altitude, gamma, sideslip, bank, _, turn_rate = condition
    atm = _atmosphere.evaluate(params.atmosphere, altitude)
    qs = 0.5 * atm.density * airspeed**2 * params.wing_area
    phi = bank if bank_given else jnp.arctan(turn_rate * airspeed / params.g)
    weight = params.mass * params.g
    needed = weight * jnp.cos(gamma) / jnp.cos(phi) / qs
    cl0, cl1 = (params.wind_coefficients(a + jnp.zeros_like(airspeed), sideslip)[0] for a in (0.0, 0.1))
    alpha = jnp.clip(0.1 * (needed - cl0) / (cl1 - cl0), -0.1, 0.3)
    thrust = qs * params.wind_coefficients(alpha, sideslip)[1] + weight * jnp.sin(gamma)
    z = [alpha, thrust / weight] + ([] if bank_given else [phi])
    return jnp.stack(z).astype(airspeed.dtype)


def trim(
    params: Params,
    airspeed,
    altitude,
    *,
    gamma=0.0,
    turn_rate=None,
    heading=0.0,
    wind: Wind | None = None,
    bank=None,
    sideslip=0.0,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the point-mass model for steady flight relative to the air.

    The keywords of :func:`jaxflight.f16.trim`, and ``bank`` and ``sideslip``. Two kinds of trim:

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
        turn_rate: rate of turn (rad/s) when ``bank`` is None; default 0.
        heading: course relative to the air (rad) at t = 0.
        wind: an optional :class:`~jaxflight.Wind` (constant winds: see the
            module notes); it is evaluated at t = 0 at the aircraft.
        bank: bank angle (rad), positive right wing down; or None.
        sideslip: sideslip angle (rad), held (default 0).
        tol: tolerance on the largest residual component (default 1e-10 in
            float64, 1e-4 in float32).
        max_iter: Newton iteration limit.

    Concrete arguments outside the envelope (airspeed below 30 m/s or above
    Mach 1, altitude outside 0-15,240 m, |gamma| above 60 deg, |bank| above
    80 deg, |turn rate| above 0.5 rad/s, |heading| above 10 rad) raise ``ValueError``. Under
    ``jit``/``vmap`` they are not checked; the status reports a failed trim.
    """
    if not isinstance(params, (Params, ScheduledParams)):
        raise TypeError(f"params must be jaxflight.point_mass.Params or ScheduledParams, got {type(params).__name__}")
    params.check()
    wind = check_wind(wind)
    if bank is not None and turn_rate is not None:
        raise ValueError("give either bank (the turn rate follows) or turn_rate (the bank is solved for), not both")
    bank_given = bank is not None
    if bank_given:
        check_range("bank", bank, -math.radians(80), math.radians(80), "rad")
    b_axis = params.beta_axis
    check_range("sideslip", sideslip, b_axis.lower, b_axis.upper, "rad", " (the range of the aerodynamic tables)")
    c, tol = trim_condition(
        params, MAX_TRIM_MACH, tol, max_iter, airspeed=airspeed, altitude=altitude, gamma=gamma,
        turn_rate=0.0 if turn_rate is None else turn_rate, heading=heading, sideslip=sideslip,
        bank=0.0 if bank is None else bank,
    )  # fmt: skip
    if isinstance(params, ScheduledParams):
        for name, axis, unit in (("altitude", params.altitude, "m"), ("airspeed", params.airspeed, "m/s")):
            check_range(name, c[name], axis.lower, axis.upper, unit, " (the grid of the scheduled params)")
    condition = tuple(c[k] for k in ("airspeed", "altitude", "gamma", "sideslip", "bank", "heading", "turn_rate"))
    return _solve(params, condition, wind, bank_given, tol, max_iter)


def trim_grid(
    params: Params,
    airspeed,
    altitude,
    gamma=0.0,
    turn_rate=0.0,
    *,
    heading=0.0,
    wind: Wind | None = None,
    sideslip=0.0,
    tol: float | None = None,
    max_iter: int = 50,
) -> TrimResult:
    """Trim the point-mass model at every condition of a grid, in one call (vmapped): the grid
    and the result as :func:`jaxflight.f16.trim_grid`'s (the bank solved for each turn rate;
    ``sideslip`` held, the same for all)."""
    if not isinstance(params, (Params, ScheduledParams)):
        raise TypeError(f"params must be jaxflight.point_mass.Params or ScheduledParams, got {type(params).__name__}")
    params.check()
    wind = check_wind(wind)
    b_axis = params.beta_axis
    check_range("sideslip", sideslip, b_axis.lower, b_axis.upper, "rad", " (the range of the aerodynamic tables)")
    c, tol = trim_condition(params, MAX_TRIM_MACH, tol, max_iter, airspeed=200.0, altitude=3000.0, gamma=0.0,
                            turn_rate=0.0, heading=heading, sideslip=sideslip)  # fmt: skip

    return solve_grid(params, MAX_TRIM_MACH, _grid_one, (c["sideslip"], c["heading"], wind), tol, max_iter,
                      airspeed=airspeed, altitude=altitude, gamma=gamma, turn_rate=turn_rate, within=_grid_on_schedule)  # fmt: skip


def _grid_one(params, args, airspeed, altitude, gamma, turn_rate, *, tol, max_iter):
    sideslip, heading, wind = args
    condition = (airspeed, altitude, gamma, sideslip, jnp.zeros_like(airspeed), heading, turn_rate)
    return _solve(params, condition, wind, False, tol, max_iter)


@functools.partial(jax.jit, static_argnames=("bank_given", "tol", "max_iter"))
def _solve(params, condition, wind, bank_given, tol, max_iter) -> TrimResult:
    turn_rate = condition[6]
    on_grid = _on_schedule(params, condition[1], condition[0])
    params = params_at(params, condition[1], condition[0])  # a schedule at the trim's altitude and airspeed

    def f(z):
        state, command = _air_state(params, z, condition, bank_given)
        v_dot, gamma_dot, psi_dot = _path_rates(params, state, command)
        return jnp.stack([v_dot, gamma_dot] + ([] if bank_given else [psi_dot - turn_rate]))

    z, _, iterations, converged = solve_trim(f, _initial_guess(params, condition, bank_given), tol, max_iter)
    air_state, command = _air_state(params, z, condition, bank_given)
    v_dot, gamma_dot, psi_dot = _path_rates(params, air_state, command)
    residual = jnp.stack([v_dot, gamma_dot, psi_dot - turn_rate if not bank_given else jnp.zeros_like(psi_dot)])

    # inertial state: velocity = air velocity + wind; angles re-measured against it
    s = air_state
    wind_axes, body = Euler321.of(s.phi, s.gamma, s.psi), WindToBody.of(s.alpha, s.beta)
    zero = jnp.zeros_like(s.V)
    air_velocity = wind_axes.to_ned(s.V, zero, zero)
    velocity = tuple(a + w for a, w in zip(air_velocity, wind_at(wind, zero, s)))
    path = path_angles(body.wind_to_body(*wind_axes.to_frame(*velocity)), lambda *v: wind_axes.to_ned(*body.body_to_wind(*v)))
    speed = path.speed
    state = s.replace(V=speed, gamma=path.gamma, psi=path.psi, alpha=path.alpha, beta=path.beta, phi=path.phi)
    command = command.replace(alpha=path.alpha, beta=path.beta, phi=path.phi)

    a_axis = params.alpha_axis
    within = (s.power >= 0.0) & (s.power <= 100.0) & (s.alpha >= a_axis.lower) & (s.alpha <= a_axis.upper)
    finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(residual)) & jnp.isfinite(speed)
    status = jnp.where(
        ~finite, Status.NONFINITE, jnp.where(~converged, Status.NOT_CONVERGED, jnp.where(within, Status.OK, Status.CONTROL_LIMIT))
    )
    status = jnp.where(on_grid, status, Status.LEFT_ENVELOPE).astype(jnp.int32)
    return TrimResult(state=state, inputs=command, residual=residual, turn_rate=psi_dot, status=status, iterations=iterations)


def _on_schedule(params, altitude, airspeed):
    """Whether the trim's altitude (m) and airspeed (m/s) lie on a schedule's grid (True for plain params)."""
    return params.inside(altitude, airspeed) if isinstance(params, ScheduledParams) else jnp.bool_(True)


def _grid_on_schedule(params, values):
    return _on_schedule(params, values["altitude"], values["airspeed"])
