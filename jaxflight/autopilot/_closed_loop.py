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
bank of the inertial wind axes (:func:`jaxflight.frames.path_angles`);
in calm air they are the aerodynamic angles and the usual bank angle. So
both models are asked to hold the same quantities in a wind too.

The closed loops are public, as the models are: :func:`rigid_body_vector_field` and
:func:`point_mass_vector_field` (state = the aircraft's and the autopilot's, inputs = the
:class:`Schedule` at time t) and their RK4 steps :func:`rigid_body_step`, :func:`point_mass_step`.
Each stage evaluates the model's loads once, forms the thrust command from them and hands it (or
its throttle) to the model as an input.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import engine as _engine
from jaxflight import f16, integrate
from jaxflight import point_mass as pm
from jaxflight._pytree import pytree_dataclass
from jaxflight.autopilot._gains import Gains
from jaxflight.autopilot._schedule import Schedule
from jaxflight.flight_path import FlightPath
from jaxflight.frames import Euler321, path_angles, wrap_angle
from jaxflight.wind import Wind, check_wind


BANK_REFERENCE_TAU = pm.paper_time_constants()["phi"]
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


def _outer(gains: Gains, s: Schedule, ap: AutopilotState, psi, h, y):
    """Outer loops: (alpha_c, beta_c, phi_c) and the derivatives of the outer loops' states."""
    steer = jnp.clip(gains.k_steer * (s.track - y), -gains.max_intercept, gains.max_intercept)
    e_psi = wrap_angle(s.heading + s.track_steer * steer - psi)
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


def _speed_law(gains: Gains, s: Schedule, v, sin_gamma, drag, mass, g, along):
    """T_c (N): the speed law where ``speed_hold`` is set, else the thrust command."""
    law = (drag + mass * g * sin_gamma) / along + gains.k_speed * (s.speed - v)
    return s.thrust + s.speed_hold * (law - s.thrust)


def _check_loop(gains, state, schedule, model_state, what: str) -> None:
    if not isinstance(gains, Gains):
        raise TypeError(f"gains must be jaxflight.autopilot.Gains (from autopilot.default_gains()), got {type(gains).__name__}")
    if not isinstance(state, ClosedLoopState) or not isinstance(state.aircraft, model_state):
        raise TypeError(f"state must be a jaxflight.autopilot.ClosedLoopState of a {what}.State and an AutopilotState, "
                        f"got {type(state).__name__}")  # fmt: skip
    if not isinstance(schedule, Schedule):
        raise TypeError(f"schedule must be jaxflight.autopilot.Schedule (its values at one time), got {type(schedule).__name__}")
    shapes = {jnp.shape(leaf) for leaf in jax.tree.leaves(schedule)}
    if shapes != {()}:
        raise ValueError(f"schedule fields must be scalars here (the commands at time t; index a per-step Schedule), got shapes {shapes}")


def rigid_body_vector_field(params: f16.F16Params, gains: Gains, state: ClosedLoopState, schedule: Schedule,
                            wind: Wind | None = None, t=0.0) -> tuple[ClosedLoopState, Commands]:  # fmt: skip
    """The F-16 under its autopilots: ``(dstate, commands)``, the rates of the aircraft's and the
    autopilot's states (SI per s) and the :class:`Commands` the autopilot gives at time ``t``
    (s), for the commands ``schedule`` (a :class:`Schedule` of scalars, its values at ``t``).

    The inner loops turn the alpha, beta and bank commands into surface commands; the loads are
    evaluated once (:func:`jaxflight.f16.loads`), the speed law forms the thrust command from
    their drag, and its throttle is the model's throttle input (:func:`jaxflight.f16.rates`).
    Pure: ``jit``, ``vmap``, ``grad`` work.
    """
    wind = check_wind(wind)
    _check_loop(gains, state, schedule, f16.State, "f16")
    x, ap = state.aircraft, state.autopilot
    rot = Euler321.of(x.phi, x.theta, x.psi)
    path = path_angles((x.u, x.v, x.w), rot.to_ned)
    (alpha_c, beta_c, phi_c), outer_rates = _outer(gains, schedule, ap, path.psi, x.h, x.y)
    e_a, e_f, e_b = alpha_c - path.alpha, phi_c - path.phi, beta_c - path.beta
    # the yaw damper acts on the stability-axis yaw rate: a roll about the velocity (r = p tan alpha)
    # is not opposed, so a roll does not turn alpha into sideslip
    ca, sa = path.body.cos_alpha, path.body.sin_alpha
    r_s = x.r * ca - x.p * sa
    r_wo = r_s - ap.yaw_filter
    elevator = -(gains.k_alpha * e_a + gains.k_alpha_i * ap.alpha_int) + gains.k_q * x.q
    aileron = -(gains.k_phi * e_f + gains.k_phi_i * (ap.phi_int - BANK_REFERENCE_TAU * path.phi)) + gains.k_p * x.p
    rudder = gains.k_beta * e_b + gains.k_beta_i * ap.beta_int + gains.k_r * r_wo + gains.k_ari * aileron
    aux = f16.loads(params, x, (elevator, aileron, rudder), wind, t, rotation=rot)
    force = aux.force
    drag = -(force[0] * x.u + force[1] * x.v + force[2] * x.w) / path.speed
    thrust_c = _speed_law(gains, schedule, path.speed, path.wind_axes.sin_theta, drag, params.mass, params.g, ca * path.body.cos_beta)
    throttle = _engine.throttle_at(aux.thrust_levels, thrust_c)
    dx = f16.rates(params, x, f16.Controls(throttle, elevator, aileron, rudder), aux)
    dap = AutopilotState(
        alpha_int=e_a, phi_int=e_f, beta_int=e_b, yaw_filter=(r_s - ap.yaw_filter) / gains.washout, **outer_rates
    )
    commands = Commands(alpha_c, beta_c, phi_c, thrust_c, throttle, elevator, aileron, rudder)
    return ClosedLoopState(dx, dap), commands


def point_mass_vector_field(params: pm.Params, gains: Gains, state: ClosedLoopState, schedule: Schedule,
                            wind: Wind | None = None, t=0.0) -> tuple[ClosedLoopState, Commands]:  # fmt: skip
    """The point-mass model under the speed law and outer loops: as :func:`rigid_body_vector_field`,
    with the alpha, beta and bank commands (after the outer loops) and the speed law's thrust
    command as the model's inputs (:func:`jaxflight.point_mass.loads`, then
    :func:`jaxflight.point_mass.rates`). The surface commands are NaN."""
    wind = check_wind(wind)
    _check_loop(gains, state, schedule, pm.State, "point_mass")
    x, ap = state.aircraft, state.autopilot
    (alpha_c, beta_c, phi_c), outer_rates = _outer(gains, schedule, ap, x.psi, x.h, x.y)
    aux = pm.loads(params, x, alpha_c, wind, t)
    along = aux.body.cos_alpha * aux.body.cos_beta
    thrust_c = _speed_law(gains, schedule, x.V, aux.wind_axes.sin_theta, aux.drag_prime, params.mass, params.g, along)
    dx = pm.rates(params, x, pm.Command(alpha_c, beta_c, phi_c, thrust_c), aux)
    zero = jnp.zeros_like(x.V)
    dap = AutopilotState(alpha_int=zero, phi_int=zero, beta_int=zero, yaw_filter=zero, **outer_rates)
    nan = jnp.full_like(zero, jnp.nan)
    throttle = _engine.throttle_at(aux.thrust_levels, thrust_c)
    return ClosedLoopState(dx, dap), Commands(alpha_c, beta_c, phi_c, thrust_c, throttle, nan, nan, nan)


def _stepper(field):
    def step(params, gains: Gains, state: ClosedLoopState, schedule: Schedule, dt, wind: Wind | None = None, t=0.0) -> ClosedLoopState:
        wind = check_wind(wind)
        return integrate.field_step(lambda y, tt: field(params, gains, y, schedule, wind, tt), state, dt, t)

    return step


rigid_body_step = _stepper(rigid_body_vector_field)
rigid_body_step.__name__ = rigid_body_step.__qualname__ = "rigid_body_step"
rigid_body_step.__doc__ = """One RK4 step of ``dt`` (s; may be traced) of :func:`rigid_body_vector_field` from ``state`` at
time ``t`` (s), the ``schedule``'s values (scalars) held over the step: ``-> ClosedLoopState``."""
point_mass_step = _stepper(point_mass_vector_field)
point_mass_step.__name__ = point_mass_step.__qualname__ = "point_mass_step"
point_mass_step.__doc__ = """One RK4 step of ``dt`` (s; may be traced) of :func:`point_mass_vector_field` from ``state`` at
time ``t`` (s), the ``schedule``'s values (scalars) held over the step: ``-> ClosedLoopState``."""


_MODELS = {
    "rigid_body": (rigid_body_vector_field, f16.envelope_status, f16.flight_path_at),
    "point_mass": (point_mass_vector_field, pm.envelope_status, pm.flight_path_at),
}


def stability_limit(gains: Gains, rigid_body: tuple, point_mass: tuple) -> tuple[float, complex]:
    """The largest RK4 step (s) stable for both closed loops linearised (``jax.jacfwd``, float64)
    at the given states and the fastest eigenvalue (1/s).

    Args:
        gains: the autopilot gains.
        rigid_body: ``(f16 params, f16 state)``, e.g. a level trim's.
        point_mass: ``(point_mass params, point_mass state)``.

    The commands are the rigid body's alpha and inertial speed held, zero autopilot errors.
    """
    from jax.flatten_util import ravel_pytree

    from jaxflight.autopilot._schedule import schedule as make_schedule

    f64 = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, jnp.float64) if jnp.issubdtype(jnp.result_type(a), jnp.floating) else a, tree)  # noqa: E731
    rb_params, rb_state = f64(rigid_body)
    path = f16.flight_path_at(rb_params, rb_state)
    sched = jax.tree.map(lambda a: jnp.asarray(a[0], jnp.float64), make_schedule(1.0, 0.01, alpha=float(path.alpha_eff), speed=float(path.V)))
    gains = gains.astype(jnp.float64)
    eigs = []
    for field, (params, x) in ((rigid_body_vector_field, (rb_params, rb_state)), (point_mass_vector_field, f64(point_mass))):
        start = ClosedLoopState(x, zero_autopilot_state(jnp.float64))
        flat, unravel = ravel_pytree(start)
        fn = lambda v: ravel_pytree(field(params, gains, unravel(v), sched)[0])[0]  # noqa: E731, B023
        eigs.append(np.linalg.eigvals(np.asarray(jax.jit(jax.jacfwd(fn))(flat))))
    eigs = np.concatenate(eigs)
    fastest = complex(eigs[np.argmax(np.abs(eigs))])
    lo, hi = 0.0, 1.0
    for _ in range(40):  # bisection on the (connected, for these modes) stable interval
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if integrate.rk4_stable(eigs, mid) else (lo, mid)
    return lo, fastest


def _shifted(s: Schedule, offset: Schedule | None) -> Schedule:
    return s if offset is None else jax.tree.map(jnp.add, s, offset)


@functools.partial(jax.jit, static_argnames=("model", "save_every", "checkpoint", "check_envelope"))
def _run(params, gains, initial, sched, wind, offset=None, *, model, dt, save_every, checkpoint, check_envelope):
    """The closed-loop rollout. ``offset``: an optional Schedule of scalars added
    to every step's commands (a per-aircraft trim value under ``vmap`` while
    the per-step ``sched`` stays shared, instead of one copy per aircraft)."""
    loop, envelope, flight_path_at = _MODELS[model]
    loop = jax.jit(loop)  # traced once, not once per RK4 stage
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
    path = jax.vmap(lambda y, t: flight_path_at(params, y.aircraft, wind, t))(traj.state, traj.time)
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
    if not isinstance(initial, f16.State):
        raise TypeError(f"initial must be jaxflight.f16.State, got {type(initial).__name__}")
    dtype = jnp.result_type(initial.u)
    gains, schedule, wind, dt = _prepare(gains, schedule, wind, dt, dtype)
    f16.check_inputs(params, initial)
    f16.check_lags_stable(params, dt)
    if autopilot is None:
        controls = f16.Controls(initial.power * 0.0, initial.elevator, initial.aileron, initial.rudder)
        bank = path_angles((initial.u, initial.v, initial.w), Euler321.of(initial.phi, initial.theta, initial.psi).to_ned).phi
        autopilot = rigid_body_autopilot_state(gains, controls, bank)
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
    if not isinstance(initial, pm.State):
        raise TypeError(f"initial must be jaxflight.point_mass.State, got {type(initial).__name__}")
    dtype = jnp.result_type(initial.V)
    gains, schedule, wind, dt = _prepare(gains, schedule, wind, dt, dtype)
    pm.check_inputs(params, initial)
    pm.check_lags_stable(params, dt)
    if autopilot is None:
        autopilot = zero_autopilot_state(dtype)
    return _run(params, gains, ClosedLoopState(initial, autopilot), schedule, wind, _offset(offset, dtype), model="point_mass", dt=dt,
                save_every=save_every, checkpoint=checkpoint, check_envelope=check_envelope)  # fmt: skip
