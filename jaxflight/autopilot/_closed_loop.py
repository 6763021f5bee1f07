"""The autopilots (the paper's Figs. 3-5 and the outer loops of maneuver 3)
and closed-loop rollouts of both models from one :class:`Schedule`.

The laws are continuous-time and evaluated inside every RK4 stage, with the
autopilot's integrators and filters as extra state (``ClosedLoopState``).
The rigid body's inner loops turn alpha, beta and bank commands into
elevator, aileron and rudder commands, which its actuators then follow; the
point-mass model takes the alpha, beta and bank commands directly (its
first-order lags stand for the rigid body's closed inner loops). Both models
have the same speed law (Fig. 5) and the same outer loops:

    T_c     = T_st + T_bias + k_T (V_c - V),  T_st = D / (cos a cos b), T_bias = m g sin(gamma) / (cos a cos b)
    alpha_c += k_h (h_c - h)(k4 s + 1)/(k5 s + 1) + k_h_i int (h_c - h)
    beta_c  += k_r3 (y_c - y)
    phi_c    = clip(k_psi (psi_c - psi) + k_psi_i int (psi_c - psi), +-max_bank)

The measured alpha, beta and bank angle of the rigid body are the point-mass
model's state angles: of the body against the *inertial* velocity, and the
bank of the inertial wind axes (:func:`jaxflight.flight_path.path_angles`);
in calm air they are the aerodynamic angles and the usual bank angle. So
both models are asked to hold the same quantities in a wind too.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxflight import engine as _engine
from jaxflight import integrate
from jaxflight._pytree import pytree_dataclass
from jaxflight.autopilot._gains import Gains
from jaxflight.autopilot._schedule import Schedule
from jaxflight.f16 import _model as _f16
from jaxflight.flight_path import FlightPath, path_angles
from jaxflight.point_mass import _model as _pm
from jaxflight.point_mass._simulate import _flight_path_at as _pm_flight_path_at
from jaxflight.f16._simulate import _flight_path_at as _f16_flight_path_at
from jaxflight.wind import Wind, check_wind


BANK_REFERENCE_TAU = 0.45
"""s: the bank response the rigid body's bank loop is tuned to follow (the paper's tau_phi). Its
integral term acts on int (phi_c - phi) dt - BANK_REFERENCE_TAU phi: while the bank follows a
command step as that first-order lag, the two parts cancel, so the slow integrator (k_phi_i) is
not wound up by the roll-in and only removes a lasting error (in a turn: 0.3 deg at 45 deg of bank
without it, unwound over about a minute)."""


@pytree_dataclass
class AutopilotState:
    """The autopilot's integrators and filters (SI).

    Attributes:
        alpha_int: integral of the alpha error (rad s); rigid body only.
        phi_int: integral of the bank error (rad s); rigid body only. The
            aileron law uses it less BANK_REFERENCE_TAU times the bank.
        beta_int: integral of the sideslip error (rad s); rigid body only.
        yaw_filter: the washout filter's low-passed stability-axis yaw rate
            r cos(alpha) - p sin(alpha) (rad/s); rigid body only.
        altitude_filter: the altitude lead-lag's state (m).
        altitude_int: integral of the altitude error (m s).
        heading_int: integral of the heading error (rad s).
    """

    alpha_int: jnp.ndarray
    phi_int: jnp.ndarray
    beta_int: jnp.ndarray
    yaw_filter: jnp.ndarray
    altitude_filter: jnp.ndarray
    altitude_int: jnp.ndarray
    heading_int: jnp.ndarray


@pytree_dataclass
class ClosedLoopState:
    """An aircraft's state (``f16.State`` or ``point_mass.State``) and its autopilot's."""

    aircraft: object
    autopilot: AutopilotState


@pytree_dataclass
class Commands:
    """What the autopilot asked for at one instant (SI).

    Attributes:
        alpha, beta, phi: the commands after the outer loops (rad), the
            point-mass model's inputs and the rigid body's inner-loop setpoints.
        thrust: thrust command (N), after the speed law.
        throttle: the throttle (0-1) whose steady thrust is ``thrust``.
        elevator, aileron, rudder: surface commands (rad); NaN for the point-mass model.
    """

    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    thrust: jnp.ndarray
    throttle: jnp.ndarray
    elevator: jnp.ndarray
    aileron: jnp.ndarray
    rudder: jnp.ndarray


@pytree_dataclass
class ClosedLoopResult:
    """A closed-loop rollout (one aircraft; batched by ``vmap``).

    Attributes:
        trajectory: the :class:`~jaxflight.Trajectory` of ``ClosedLoopState``
            (status, status_time, time in s).
        path: the :class:`~jaxflight.FlightPath` at the saved times (the
            quantities both models share, in SI).
        commands: :class:`Commands` at the saved times.
    """

    trajectory: integrate.Trajectory
    path: FlightPath
    commands: Commands

    @property
    def time(self):
        return self.trajectory.time

    @property
    def status(self):
        return self.trajectory.status


def zero_autopilot_state(dtype) -> AutopilotState:
    z = jnp.zeros((), dtype)
    return AutopilotState(z, z, z, z, z, z, z)


def rigid_body_autopilot_state(gains: Gains, controls, bank=0.0) -> AutopilotState:
    """Integrator values that make the inner loops start at ``controls``
    (``f16.Controls``, e.g. a trim's) with zero errors and rates, at the
    path bank angle ``bank`` (rad; the bank integral's reference term,
    :data:`BANK_REFERENCE_TAU`)."""
    dtype = jnp.result_type(controls.elevator)
    z = zero_autopilot_state(dtype)
    return z.replace(
        alpha_int=-controls.elevator / gains.k_alpha_i,
        phi_int=-controls.aileron / gains.k_phi_i + BANK_REFERENCE_TAU * jnp.asarray(bank, dtype),
        beta_int=(controls.rudder - gains.k_ari * controls.aileron) / gains.k_beta_i,
    )


def _wrap(angle):
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def _outer(gains: Gains, s: Schedule, ap: AutopilotState, psi, h, y):
    """Outer loops: (alpha_c, beta_c, phi_c) and the derivatives of the outer loops' states."""
    steer = jnp.clip(gains.k_steer * (s.track - y), -gains.max_intercept, gains.max_intercept)
    e_psi = _wrap(s.heading + s.track_steer * steer - psi)
    unlimited = gains.k_psi * e_psi + gains.k_psi_i * ap.heading_int
    bank = jnp.clip(unlimited, -gains.max_bank, gains.max_bank)
    phi_c = s.phi + s.heading_hold * (bank - s.phi)
    e_h = s.altitude - h
    ratio = gains.lead / gains.lag
    lead_lag = ratio * e_h + (1.0 - ratio) * ap.altitude_filter
    alpha_c = s.alpha + s.altitude_hold * (gains.k_h * lead_lag + gains.k_h_i * ap.altitude_int)
    beta_c = s.beta + s.track_hold * gains.lateral * (s.track - y)
    # conditional integration: the heading integral stops while the bank command is limited
    heading_rate = jnp.where(jnp.abs(unlimited) < gains.max_bank, s.heading_hold * e_psi, 0.0)
    rates = dict(altitude_filter=(e_h - ap.altitude_filter) / gains.lag, altitude_int=s.altitude_hold * e_h, heading_int=heading_rate)
    return (alpha_c, beta_c, phi_c), rates


def _speed_law(gains: Gains, s: Schedule, v, gamma, drag, mass, g, along):
    """T_c (N): the speed law where ``speed_hold`` is set, else the thrust command."""
    law = (drag + mass * g * jnp.sin(gamma)) / along + gains.k_speed * (s.speed - v)
    return s.thrust + s.speed_hold * (law - s.thrust)


def _with_power_rate(params, dx, x, mach, thrust_c):
    """``dx`` with the power rate for the throttle whose steady thrust is ``thrust_c``; that throttle."""
    throttle = _engine.throttle_at(_engine.thrust_levels(params.engine, x.h, mach), thrust_c)
    return dx.replace(power=_engine.power_rate(x.power, _engine.commanded_power(throttle))), throttle


def _rigid_body_angles(state):
    rot = _f16._Rotation(state.phi, state.theta, state.psi)
    ned_to_body = jnp.stack([jnp.stack(rot.to_body(*e)) for e in jnp.eye(3, dtype=state.u.dtype)], axis=1)
    velocity = jnp.stack(rot.to_ned(state.u, state.v, state.w))
    return path_angles(ned_to_body, velocity)


def _rigid_body_loop(params, gains: Gains, cl: ClosedLoopState, s: Schedule, wind: Wind, t):
    x, ap = cl.aircraft, cl.autopilot
    v, gamma, psi, alpha, beta, phi = _rigid_body_angles(x)
    # the drag along the inertial velocity needs the aerodynamic force, which
    # the derivative computes; the surfaces do not depend on it, so the thrust
    # command is formed afterwards and only the power rate is replaced.
    (alpha_c, beta_c, phi_c), outer_rates = _outer(gains, s, ap, psi, x.h, x.y)
    e_a, e_f, e_b = alpha_c - alpha, phi_c - phi, beta_c - beta
    # the yaw damper acts on the stability-axis yaw rate: a roll about the velocity (r = p tan alpha)
    # is not opposed, so a roll does not turn alpha into sideslip
    ca = jnp.cos(alpha)
    r_s = x.r * ca - x.p * jnp.sin(alpha)
    r_wo = r_s - ap.yaw_filter
    elevator = -(gains.k_alpha * e_a + gains.k_alpha_i * ap.alpha_int) + gains.k_q * x.q
    aileron = -(gains.k_phi * e_f + gains.k_phi_i * (ap.phi_int - BANK_REFERENCE_TAU * phi)) + gains.k_p * x.p
    rudder = gains.k_beta * e_b + gains.k_beta_i * ap.beta_int + gains.k_r * r_wo + gains.k_ari * aileron
    dx, (rot, air, _, force, _, _) = _f16._derivatives(
        params, x, _f16.Controls(jnp.zeros_like(elevator), elevator, aileron, rudder), wind, t
    )
    drag = -(force[0] * x.u + force[1] * x.v + force[2] * x.w) / v
    thrust_c = _speed_law(gains, s, v, gamma, drag, params.mass, params.g, ca * jnp.cos(beta))
    dx, throttle = _with_power_rate(params, dx, x, air.mach, thrust_c)
    dap = AutopilotState(
        alpha_int=e_a, phi_int=e_f, beta_int=e_b, yaw_filter=(r_s - ap.yaw_filter) / gains.washout, **outer_rates
    )
    commands = Commands(alpha_c, beta_c, phi_c, thrust_c, throttle, elevator, aileron, rudder)
    return ClosedLoopState(dx, dap), commands


def _point_mass_loop(params, gains: Gains, cl: ClosedLoopState, s: Schedule, wind: Wind, t):
    x, ap = cl.aircraft, cl.autopilot
    zero = jnp.zeros_like(x.V)
    # the aerodynamic forces depend on the state only: one derivative call
    # with a placeholder thrust, then the power rate for the real command
    (alpha_c, beta_c, phi_c), outer_rates = _outer(gains, s, ap, x.psi, x.h, x.y)
    dx, (_, air, _) = _pm._derivatives(params, x, _pm.Command(alpha_c, beta_c, phi_c, zero), wind, t)
    along = jnp.cos(x.alpha) * jnp.cos(x.beta)
    thrust_c = _speed_law(gains, s, x.V, x.gamma, air.drag_prime, params.mass, params.g, along)
    dx, throttle = _with_power_rate(params, dx, x, air.mach, thrust_c)
    dap = AutopilotState(alpha_int=zero, phi_int=zero, beta_int=zero, yaw_filter=zero, **outer_rates)
    nan = jnp.full_like(zero, jnp.nan)
    return ClosedLoopState(dx, dap), Commands(alpha_c, beta_c, phi_c, thrust_c, throttle, nan, nan, nan)


_MODELS = {
    "rigid_body": (_rigid_body_loop, _f16.envelope_status, _f16_flight_path_at),
    "point_mass": (_point_mass_loop, _pm.envelope_status, _pm_flight_path_at),
}


def _shifted(s: Schedule, offset: Schedule | None) -> Schedule:
    return s if offset is None else jax.tree.map(jnp.add, s, offset)


@functools.partial(jax.jit, static_argnames=("model", "dt", "save_every", "checkpoint", "check_envelope"))
def _run(params, gains, initial, sched, wind, offset=None, *, model, dt, save_every, checkpoint, check_envelope):
    """The closed-loop rollout. ``offset``: an optional Schedule of scalars added
    to every step's commands (a per-aircraft trim value under ``vmap`` while
    the per-step ``sched`` stays shared, instead of one copy per aircraft)."""
    loop, envelope, flight_path_at = _MODELS[model]
    n = sched.alpha.shape[0]

    def field(t, y, s):
        return loop(params, gains, y, _shifted(s, offset), wind, t)[0]

    def check(t, y):
        return envelope(params, y.aircraft, wind, t)

    traj = integrate.rollout(
        field, initial, sched, dt=dt, n_steps=n, check=check if check_envelope else None, save_every=save_every,
        checkpoint=checkpoint,
    )  # fmt: skip
    index = jnp.minimum(jnp.arange(traj.time.shape[0]) * save_every, n - 1)
    s_saved = jax.tree.map(lambda a: a[index], sched)
    commands = jax.vmap(lambda y, s, t: loop(params, gains, y, _shifted(s, offset), wind, t)[1])(traj.state, s_saved, traj.time)
    path = jax.vmap(lambda y, t: flight_path_at(params, y.aircraft, t, wind))(traj.state, traj.time)
    return ClosedLoopResult(trajectory=traj, path=path, commands=commands)


def _prepare(gains, sched, wind, dt, dtype):
    if not isinstance(gains, Gains):
        raise TypeError(f"gains must be jaxflight.autopilot.Gains (from autopilot.default_gains()), got {type(gains).__name__}")
    if not isinstance(sched, Schedule):
        raise TypeError(f"schedule must be jaxflight.autopilot.Schedule (from autopilot.schedule(...)), got {type(sched).__name__}")
    shapes = {jnp.shape(leaf) for leaf in jax.tree.leaves(sched)}
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        raise ValueError(f"schedule fields must all have shape (n_steps,) for one aircraft (vmap for a batch), got shapes {shapes}")
    gains.check()
    dt = float(dt)
    if not (dt > 0.0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    cast = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, dtype), tree)  # noqa: E731
    return cast(gains), cast(sched), check_wind(wind), dt


def _offset(offset: Schedule | None, dtype) -> Schedule | None:
    if offset is None:
        return None
    if not isinstance(offset, Schedule):
        raise TypeError(f"offset must be a jaxflight.autopilot.Schedule of scalars, got {type(offset).__name__}")
    shapes = {jnp.shape(leaf) for leaf in jax.tree.leaves(offset)}
    if shapes != {()}:
        raise ValueError(f"offset fields must be scalars (one value added at every step; vmap for a batch), got shapes {shapes}")
    return jax.tree.map(lambda a: jnp.asarray(a, dtype), offset)


def fly_rigid_body(
    params, gains: Gains, initial, schedule: Schedule, *, autopilot=None, wind: Wind | None = None, dt: float = 0.01,
    save_every: int = 1, checkpoint: int | str | None = "auto", check_envelope: bool = True, offset: Schedule | None = None,
) -> ClosedLoopResult:  # fmt: skip
    """Fly the F-16 under its autopilots along ``schedule`` (one aircraft; ``vmap`` for many).

    Args:
        params: ``f16.F16Params``.
        gains: :class:`Gains` (:func:`default_gains`).
        initial: ``f16.State`` at t = 0 (e.g. a trim's).
        schedule: the commands, one per step of ``dt``; its length sets the
            rollout's.
        autopilot: the autopilot's initial :class:`AutopilotState`; default
            zero errors and the integrators holding the initial state's
            surface positions (its actuator states), as after a trim.
        wind: a :class:`~jaxflight.Wind` (default calm).
        dt: RK4 step (s); the paper's inner loops need dt <= 0.02 s.
        save_every, checkpoint, check_envelope: as in :func:`jaxflight.f16.simulate`.
        offset: an optional :class:`Schedule` of scalars (SI, like the
            schedule's fields) added to every step's commands, e.g. each
            aircraft's trim alpha under ``vmap`` while one per-step
            ``schedule`` is shared by the batch (not copied per aircraft).

    Returns:
        :class:`ClosedLoopResult` (trajectory, FlightPath, commands at the saved times).
    """
    from jaxflight import f16

    if not isinstance(initial, f16.State):
        raise TypeError(f"initial must be jaxflight.f16.State, got {type(initial).__name__}")
    dtype = jnp.result_type(initial.u)
    gains, schedule, wind, dt = _prepare(gains, schedule, wind, dt, dtype)
    _f16._check(params, initial, f16.Controls(*(jnp.zeros((), dtype),) * 4))
    if autopilot is None:
        controls = f16.Controls(initial.power * 0.0, initial.elevator, initial.aileron, initial.rudder)
        autopilot = rigid_body_autopilot_state(gains, controls, _rigid_body_angles(initial)[5])
    return _run(params, gains, ClosedLoopState(initial, autopilot), schedule, wind, _offset(offset, dtype), model="rigid_body", dt=dt,
                save_every=save_every, checkpoint=checkpoint, check_envelope=check_envelope)  # fmt: skip


def fly_point_mass(
    params, gains: Gains, initial, schedule: Schedule, *, autopilot=None, wind: Wind | None = None, dt: float = 0.01,
    save_every: int = 1, checkpoint: int | str | None = "auto", check_envelope: bool = True, offset: Schedule | None = None,
) -> ClosedLoopResult:  # fmt: skip
    """Fly the point-mass model under the speed law and outer loops along ``schedule``.

    Same arguments as :func:`fly_rigid_body`, with ``params`` a
    ``point_mass.Params`` and ``initial`` a ``point_mass.State``; the alpha,
    beta and bank commands (after the outer loops) are the model's inputs.
    """
    from jaxflight import point_mass as pm

    if not isinstance(initial, pm.State):
        raise TypeError(f"initial must be jaxflight.point_mass.State, got {type(initial).__name__}")
    dtype = jnp.result_type(initial.V)
    gains, schedule, wind, dt = _prepare(gains, schedule, wind, dt, dtype)
    _pm._check(params, initial, pm.Command(*(jnp.zeros((), dtype),) * 4))
    _pm.check_lags_stable(params, dt)
    if autopilot is None:
        autopilot = zero_autopilot_state(dtype)
    return _run(params, gains, ClosedLoopState(initial, autopilot), schedule, wind, _offset(offset, dtype), model="point_mass", dt=dt,
                save_every=save_every, checkpoint=checkpoint, check_envelope=check_envelope)  # fmt: skip
