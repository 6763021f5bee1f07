"""The four-control point-mass model: state, command, vector field, step, outputs.

Equations (the paper's Eqs. 13-35, with the corrections of
``shared/paper/EQUATION_NOTES.md``). The state holds the *inertial* velocity
as speed V, flight-path angle gamma and course psi, and the body's attitude
relative to it (alpha, beta and the bank angle phi of the wind axes Phi_w).
With T the thrust along body x and (D', C', L') the aerodynamic force along
-x, -y, -z of Phi_w:

    V'     = (T cos a cos b - D') / m - g sin gamma                         (13)
    gamma' = (T (cos phi sin a + sin phi cos a sin b) + L' cos phi
              + C' sin phi) / (m V) - g cos gamma / V                       (14)
    psi'   = (T (sin phi sin a - cos phi cos a sin b) + L' sin phi
              - C' cos phi) / (m V cos gamma)                               (15)
    x' = V cos gamma cos psi,  y' = V cos gamma sin psi,  h' = V sin gamma  (16-18)
    alpha' = (alpha_c - alpha) / tau_alpha, likewise beta and phi            (33-35)

The wind (given in NED) is rotated into body axes and subtracted from the body
components of the inertial velocity (Eqs. 29-31); alpha_eff, beta_eff, the
airspeed V_a and Q = rho V_a^2 / 2 follow (Eqs. 26-28, 32), and the lift, drag
and side force L, D, C = Q S C_{L,D,C}(alpha_eff, beta_eff) act along -z, -x,
-y of the air-relative wind axes; (D', C', L') = E1(alpha, beta)
E1(alpha_eff, beta_eff)^T (D, C, L) (Eqs. 22-25). A wind that varies in time
or space needs nothing more: the state is inertial.

The thrust command is turned into the throttle setting whose steady thrust
at the current altitude and Mach it is; the F100 engine's power lag then acts,
exactly as in the rigid-body model.

Beyond the paper, optionally (``Params.cl_q``, fitted by ``jaxflight
calibrate``): lift of the pitch rate, Q S cl_q chord q / (2 V_a), with q the
body's pitch rate as the point mass knows it (the wind axes' pitch rate,
which depends on the lift itself and is solved for, plus alpha'). In a turn
the rigid body gets lift from its pitch rate (CZ_q) and from the elevator
that balances its pitch damping; a table over (alpha_eff, beta_eff) alone
cannot tell that from lift due to alpha.

Beyond the paper, optionally (``Params.tau_phi_rate``, fitted by ``jaxflight
calibrate``): a second-order bank response. The bank rate ``State.phi_rate``
becomes a state that lags the first-order law's rate by tau_phi_rate,

    phi' = phi_rate,  phi_rate' = ((phi_c - phi) / tau_phi - phi_rate) / tau_phi_rate

which is Eq. (35) as tau_phi_rate -> 0 (and exactly Eq. 35 with tau_phi_rate = 0, the bank
rate then a state held constant: params of both kinds in one PyTree). The rigid body's closed bank loop
(actuator, roll mode, autopilot) starts a roll later and finishes it sooner
than a first-order lag; in turns flown at a held alpha the difference tilts
the lift at other times and the altitudes part (maneuver 1).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxflight import engine as _engine
from jaxflight import envelope as _envelope
from jaxflight._numerics import materialize, safe_divide, safe_norm, sincos_once
from jaxflight._pytree import pytree_dataclass
from jaxflight._validate import concrete
from jaxflight.air import AirData, air_data as _air_data, wind_at
from jaxflight.flight_path import FlightPath
from jaxflight.frames import Euler321, WindToBody
from jaxflight.integrate import RK4_REAL_LIMIT, model_step
from jaxflight.point_mass._schedule import ScheduledParams
from jaxflight.point_mass._params import Params, rotate_coefficients
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MIN_AIRSPEED = _envelope.MIN_AIRSPEED
"""Airspeed (m/s) below which a rollout reports leaving the envelope (:mod:`jaxflight.envelope`);
public calls with a concrete state raise below it."""
TABLE_EDGE_TOLERANCE = 1e-5
"""Angle (rad) by which alpha_eff and beta_eff may pass the tables' last
breakpoints before a rollout reports leaving the envelope: commands given to
a few digits at the edge (the paper's 0.1309 rad sideslip step against the
7.5 deg breakpoint) are not flagged."""
MAX_GAMMA = 1.4
"""|flight-path angle| (rad, about 80 deg) beyond which a rollout reports
leaving the envelope: psi' divides by cos(gamma)."""


@pytree_dataclass
class State:
    """State of one point-mass aircraft (all scalars; batch with ``vmap``).

    Attributes:
        V: inertial speed (m/s).
        gamma: inertial flight-path angle (rad), positive climbing.
        psi: inertial course (azimuth) angle (rad), from north towards east.
        x, y: north and east position (m).
        h: altitude (m).
        alpha, beta: angle of attack and sideslip of the inertial velocity
            in body axes (rad).
        phi: bank angle of the wind axes about the inertial velocity (rad),
            positive right wing down.
        power: engine power state (percent, 0-100; afterburner from 50).
        phi_rate: bank rate phi' (rad/s), the state of the second-order bank
            response (``Params.tau_phi_rate``); ``None`` (the default) with
            the paper's first-order bank lag, which has no such state (held
            constant, of no meaning, where ``Params.tau_phi_rate`` is 0).
            :func:`~jaxflight.point_mass.trim` sets it to match the params.
            The state's structure follows the params here, on purpose: the
            paper's model has no bank-rate state, and one held at 0 in every
            paper-model state would be carried through every user's scan and
            gradient; params of both kinds share one structure (and compiled
            programs) with ``tau_phi_rate=0`` (``study.same_program``).
    """

    V: jnp.ndarray
    gamma: jnp.ndarray
    psi: jnp.ndarray
    x: jnp.ndarray
    y: jnp.ndarray
    h: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    power: jnp.ndarray
    phi_rate: jnp.ndarray | None = None


@pytree_dataclass
class Command:
    """The four controls.

    Attributes:
        alpha, beta, phi: commanded angle of attack, sideslip and bank (rad).
        thrust: commanded thrust (N); the engine gives at most its maximum
            (afterburner) thrust and at least idle thrust at the current
            altitude and Mach.
    """

    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    thrust: jnp.ndarray


@pytree_dataclass
class Outputs:
    """What a user plots or constrains, for one state and command.

    Attributes:
        thrust: engine thrust (N).
        alpha_eff, beta_eff: angle of attack and sideslip of the velocity
            relative to the air (rad).
        airspeed: V_a, speed relative to the air (m/s).
        mach: Mach number of the airspeed.
        dynamic_pressure: Q = rho V_a^2 / 2 (Pa).
        L, D, C: lift, drag, side force (N) along -z, -x, -y of the
            air-relative wind axes.
        L_prime, D_prime, C_prime: the aerodynamic force (N) along -z, -x,
            -y of the wind axes Phi_w of the inertial velocity (L', D', C').
        load_factor: (L' + T sin alpha) / (m g): aerodynamic and thrust force
            along -z of Phi_w, in g (1 / cos phi in a level turn without side
            force; the rigid body's ``Outputs.load_factor``, the same quantity).
        lateral_load_factor: -(C' + T cos alpha sin beta) / (m g): the same
            along +y of Phi_w, in g.
        ground_velocity: (3,) inertial velocity north, east, down (m/s).
        wind_body: (3,) the wind in body axes (m/s).
    """

    thrust: jnp.ndarray
    alpha_eff: jnp.ndarray
    beta_eff: jnp.ndarray
    airspeed: jnp.ndarray
    mach: jnp.ndarray
    dynamic_pressure: jnp.ndarray
    L: jnp.ndarray
    D: jnp.ndarray
    C: jnp.ndarray
    L_prime: jnp.ndarray
    D_prime: jnp.ndarray
    C_prime: jnp.ndarray
    load_factor: jnp.ndarray
    lateral_load_factor: jnp.ndarray
    ground_velocity: jnp.ndarray
    wind_body: jnp.ndarray


@pytree_dataclass
class Aux:
    """What the vector field was computed from, for the caller to reuse (SI).

    Attributes:
        wind_axes: NED -> the wind axes Phi_w (:class:`~jaxflight.frames.Euler321` of phi,
            gamma, psi).
        body: E1(alpha, beta), body -> Phi_w (:class:`~jaxflight.frames.WindToBody`).
        air: :class:`~jaxflight.air.AirData` (airspeed V_a, alpha_eff, beta_eff, Mach, Q, wind).
        lift, drag, side: L, D, C (N) along -z, -x, -y of the air-relative wind axes
            (with the pitch-rate lift, where ``Params.cl_q`` is given).
        lift_prime, drag_prime, side_prime: L', D', C' (N) along -z, -x, -y of Phi_w.
        thrust: engine thrust (N), along body x.
        thrust_levels: (idle, military, maximum) thrust (N) at this altitude and Mach
            (:func:`jaxflight.engine.thrust_levels`).
    """

    wind_axes: Euler321
    body: WindToBody
    air: AirData
    lift: jnp.ndarray
    drag: jnp.ndarray
    side: jnp.ndarray
    lift_prime: jnp.ndarray
    drag_prime: jnp.ndarray
    side_prime: jnp.ndarray
    thrust: jnp.ndarray
    thrust_levels: tuple


def _weak(leaf) -> bool:
    """A Python number or a weakly typed array: it takes the params' dtype in arithmetic."""
    return isinstance(leaf, (int, float)) or bool(getattr(leaf, "weak_type", False))


def check_inputs(params: Params, state: State, command: Command | None = None) -> None:
    """``TypeError`` / ``ValueError`` naming the argument unless ``params``, ``state`` and
    ``command`` are the model's types with floating scalar fields of the params' dtype (trace
    time); with concrete values also that they are finite and the speed at least
    :data:`MIN_AIRSPEED`."""
    if not isinstance(params, (Params, ScheduledParams)):
        raise TypeError(f"params must be jaxflight.point_mass.Params (from point_mass.default_params()) or ScheduledParams "
                        f"(point_mass.calibrated_schedule()), got {type(params).__name__}")  # fmt: skip
    params.check()
    dtype = jnp.result_type(params.mass)
    for arg, obj, cls in (("state", state, State), ("command", command, Command)):
        if obj is None and arg == "command":
            continue
        if not isinstance(obj, cls):
            raise TypeError(f"{arg} must be jaxflight.point_mass.{cls.__name__}, got {type(obj).__name__}")
        for name, leaf in obj.__dict__.items():
            if leaf is None:  # an optional field left out (State.phi_rate)
                continue
            shape = jnp.shape(leaf)
            if shape != ():
                raise ValueError(f"{arg}.{name} must be a scalar for one aircraft, got shape {shape}; batch aircraft with jax.vmap")
            leaf_dtype = jnp.result_type(leaf)
            if not jnp.issubdtype(leaf_dtype, jnp.floating):
                raise TypeError(f"{arg}.{name} must be a floating-point value, got dtype {leaf_dtype}")
            if arg == "state" and leaf_dtype != dtype and not _weak(leaf):
                raise TypeError(
                    f"state.{name} is {leaf_dtype} but the params are {dtype}: give both in one dtype "
                    f"(point_mass.default_params({leaf_dtype.name}) or cast the state)"
                )
            value = concrete(leaf)
            if value is not None and not np.all(np.isfinite(value)):
                raise ValueError(f"{arg}.{name} is {float(value)!r}; every field must be finite")
    if command is not None:
        check_command_range(command)
    check_bank_state(params, state)
    speed = concrete(state.V)
    if speed is not None and speed < MIN_AIRSPEED:
        raise ValueError(
            f"state.V = {float(speed):g} m/s is below {MIN_AIRSPEED:g} m/s: the point-mass model divides by the speed "
            "and its tables hold for flight, not for standing still"
        )


def check_command_range(command: Command) -> None:
    """``ValueError`` if a concrete thrust command (a scalar or per-step values) is negative; a
    command below idle thrust gives idle thrust, one above the maximum the maximum."""
    thrust = concrete(command.thrust)
    if thrust is not None and thrust.dtype.kind == "f" and np.any(thrust < 0.0):
        raise ValueError(
            f"command.thrust = {float(np.min(thrust)):g} N is negative: the engine pushes (at least its idle thrust, "
            "which a command below it gives)"
        )


def check_bank_state(params: Params, state: State) -> None:
    """``ValueError`` unless ``state.phi_rate`` is given exactly when the params have
    ``Params.tau_phi_rate`` (a second-order bank response, or 0: the first-order lag in the
    second-order PyTree); the two must come together."""
    if params.tau_phi_rate is not None and state.phi_rate is None:
        raise ValueError(
            "state.phi_rate is None, but these params have Params.tau_phi_rate (a second-order bank response, or 0): "
            "give the bank rate (rad/s; 0 in steady flight), e.g. from point_mass.trim with the same params"
        )
    if params.tau_phi_rate is None and state.phi_rate is not None:
        raise ValueError(
            "state.phi_rate is given, but these params have the paper's first-order bank lag (Params.tau_phi_rate "
            "None), which has no bank-rate state: leave phi_rate None (state.replace(phi_rate=None))"
        )


def step_response(t, tau, tau_rate=None) -> np.ndarray:
    """The unit step response from rest of the model's lags at times ``t`` >= 0 (s) after the step
    (NumPy; arrays broadcast): the first-order lag of Eqs. (33)-(35), 1 - exp(-t / tau), or with
    a positive ``tau_rate`` (s) the second-order bank response (``Params.tau_phi_rate``): with s1, s2 the roots
    of tau tau_rate s^2 + tau s + 1, 1 + (s2 e^(s1 t) - s1 e^(s2 t)) / (s1 - s2) (the critically
    damped limit 1 - (1 - s t) e^(s t) where the roots meet; ``tau_rate`` 0, all of it: the first-order lag)."""
    if tau_rate is not None and np.all(np.asarray(tau_rate, float) == 0.0):
        tau_rate = None  # the first-order lag exactly
    for name, value in (("tau", tau), ("tau_rate", tau_rate)):
        if value is not None and not np.all(np.isfinite(np.asarray(value, float)) & (np.asarray(value, float) > 0)):
            raise ValueError(f"step_response: {name} must be positive, finite time constants (s), got {value!r}")
    if tau_rate is None:
        return 1.0 - np.exp(-np.asarray(t, float) / np.asarray(tau, float))
    t, tau, tau_rate = np.broadcast_arrays(np.asarray(t, float), np.asarray(tau, float), np.asarray(tau_rate, float))
    root = np.sqrt((tau**2 - 4.0 * tau * tau_rate).astype(complex))
    s1, s2 = (-tau + root) / (2.0 * tau * tau_rate), (-tau - root) / (2.0 * tau * tau_rate)
    close = np.abs(s1 - s2) < 1e-6 * np.abs(s1)
    gap = np.where(close, 1.0, s1 - s2)
    general = 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / gap
    critical = 1.0 - (1.0 - s1 * t) * np.exp(s1 * t)
    return np.real(np.where(close, critical, general))


def check_lags_stable(params: Params, dt: float) -> None:
    """``ValueError`` if a concrete time constant of the params is too short for RK4 at step ``dt``
    (s): the lag's mode -1/tau would grow instead of decay (traced params are not checked)."""
    for name in ("tau_alpha", "tau_beta", "tau_phi", *(("tau_phi_rate",) if params.second_order_bank else ())):
        value = params.shortest(name) if isinstance(params, ScheduledParams) else concrete(getattr(params, name))
        if value is not None and dt > RK4_REAL_LIMIT * float(value):
            raise ValueError(
                f"Params.{name} = {float(value):g} s{' (the shortest node of the schedule)' if isinstance(params, ScheduledParams) else ''} is too short for dt = {dt:g} s: RK4 integrates a lag stably only "
                f"for dt <= {RK4_REAL_LIMIT:g} tau; use dt <= {RK4_REAL_LIMIT * float(value):.4g} s or a longer {name}"
            )


def _bank_rates(params: Params, state: State, command: Command):
    """(phi', phi_rate') of the bank response: Eq. (35), or the second-order response whose
    bank rate lags Eq. (35)'s by tau_phi_rate (phi_rate' None for the first-order lag; 0, the
    state held, where tau_phi_rate is 0: Eq. 35 exactly, in the second-order response's PyTree)."""
    demand = (command.phi - state.phi) * (1.0 / params.tau_phi)  # (35)
    if params.tau_phi_rate is None:
        return demand, None
    first = params.tau_phi_rate == 0.0
    lag = (demand - state.phi_rate) * (1.0 / jnp.where(first, 1.0, params.tau_phi_rate))
    return jnp.where(first, demand, state.phi_rate), jnp.where(first, 0.0, lag)


def _frames(state: State) -> tuple[Euler321, WindToBody]:
    """The wind axes and E1 from the state's five angles (their sines and cosines computed once,
    behind one fusion barrier: without it XLA recomputes each in every consumer)."""
    (sg, sp, sa, sb, sf), (cg, cp, ca, cb, cf) = sincos_once(state.gamma, state.psi, state.alpha, state.beta, state.phi)
    return Euler321(sf, cf, sg, cg, sp, cp), WindToBody(sa, ca, sb, cb)


def _aux(params: Params | ScheduledParams, state: State, alpha_command, wind: Wind, t) -> Aux:
    wind_axes, body = _frames(state)
    v, ca, sa, cb, sb = state.V, body.cos_alpha, body.sin_alpha, body.cos_beta, body.sin_beta
    # Eqs. (29)-(31): body components of the inertial velocity minus the wind (in body axes)
    wind_body = body.wind_to_body(*wind_axes.to_frame(*wind_at(wind, t, state)))
    air = _air_data(params.atmosphere, (v * ca * cb, v * sb, v * sa * cb), wind_body, state.h)
    schedule = params if isinstance(params, ScheduledParams) else None
    if schedule is not None:  # a schedule's time constants and cl_q at the air data (its tables below)
        params = schedule.scalars_at(state.h, air.airspeed)
    # Eqs. (22)-(25): E2 = E1(alpha_eff, beta_eff)^T maps the air-relative wind axes to body
    # axes; its columns, from the air velocity itself
    vax, vay, vaz = air.velocity_body
    horizontal = safe_norm(jnp.stack([vax, vaz]), axis=0)
    inv_airspeed = 1.0 / air.airspeed  # one division: they break XLA's fusions
    col_x = vax * inv_airspeed, vay * inv_airspeed, vaz * inv_airspeed  # x of the air wind axes
    inv_horizontal = safe_divide(1.0, horizontal)
    cae, sae = vax * inv_horizontal, vaz * inv_horizontal
    cbe, sbe = horizontal * inv_airspeed, col_x[1]
    cells = params.alpha_axis.cell(air.alpha), params.beta_axis.cell(air.beta)
    if schedule is None:
        c_l, c_d, c_c = params.coefficients().columns_at(*cells)
    else:
        c_l, c_d, c_c = schedule.coefficients_at(state.h, air.airspeed, *cells)
    if params.body_axes:  # Table 1 as the paper reads it: C_X, C_Y, C_Z converted at alpha_eff, beta_eff (Eqs. 36-38)
        c_l, c_d, c_c = rotate_coefficients(WindToBody(sae, cae, sbe, cbe), c_l, c_d, c_c)
    qs = air.dynamic_pressure * params.wing_area
    lift, drag, side = qs * c_l, qs * c_d, qs * c_c  # Eqs. (19)-(21)
    col_y = (-cae * sbe, cbe, -sae * sbe)
    col_z = (-sae, jnp.zeros_like(sae), cae)
    force = tuple(drag * col_x[i] + side * col_y[i] + lift * col_z[i] for i in range(3))
    drag_prime, side_prime, lift_prime = body.body_to_wind(*force)
    levels = _engine.thrust_levels(params.engine, state.h, air.mach)
    thrust = _engine.thrust_at(levels, state.power)
    if params.cl_q is not None:  # beyond the paper: lift of the pitch rate
        # q = cos(beta) q_w + alpha', q_w the pitch rate of Phi_w, gamma' cos phi + psi' cos gamma
        # sin phi = (T sin alpha + L') / (m V) - g cos gamma cos phi / V (Eqs. 14-15; the side
        # force drops out). L' holds the increment itself; q_w being linear in it, it is solved
        # for exactly. Left out: sin(beta) times the wind axes' roll rate, small at the tables'
        # sideslips.
        m, inv_v = params.mass, safe_divide(1.0, v)
        alpha_dot = (alpha_command - state.alpha) * (1.0 / params.tau_alpha)  # (33)
        per_lift = body.body_to_wind(*col_z)  # (D', C', L') of a unit lift
        gain = air.dynamic_pressure * params.wing_area * params.cl_q * params.chord * (0.5 / air.airspeed)  # N per rad/s
        q_w0 = (thrust * sa + lift_prime) * (1.0 / m) * inv_v - params.g * wind_axes.cos_theta * wind_axes.cos_phi * inv_v
        delta = gain * (cb * q_w0 + alpha_dot) / (1.0 - gain * cb * per_lift[2] * (1.0 / m) * inv_v)
        lift = lift + delta
        drag_prime, side_prime, lift_prime = (f + delta * k for f, k in zip((drag_prime, side_prime, lift_prime), per_lift))
    return Aux(
        wind_axes=wind_axes, body=body, air=air, lift=lift, drag=drag, side=side, lift_prime=lift_prime,
        drag_prime=drag_prime, side_prime=side_prime, thrust=thrust, thrust_levels=levels,
    )  # fmt: skip


def _rates(params: Params, state: State, command: Command, aux: Aux) -> State:
    m, g, v, thrust = params.mass, params.g, state.V, aux.thrust
    wa, b = aux.wind_axes, aux.body
    ca, sa, cb, sb = b.cos_alpha, b.sin_alpha, b.cos_beta, b.sin_beta
    cf, sf, cg, sg, cp, sp = wa.cos_phi, wa.sin_phi, wa.cos_theta, wa.sin_theta, wa.cos_psi, wa.sin_psi
    power_dot, _ = _engine.power_rate_for_thrust(aux.thrust_levels, state.power, command.thrust)
    inv_m, inv_v = 1.0 / m, safe_divide(1.0, v)
    v_dot = (thrust * ca * cb - aux.drag_prime) * (1.0 / m) - g * sg  # (13)
    lift_side = thrust * (cf * sa + sf * ca * sb) + aux.lift_prime * cf + aux.side_prime * sf
    gamma_dot = (lift_side * inv_m - g * cg) * inv_v  # (14)
    turn = thrust * (sf * sa - cf * ca * sb) + aux.lift_prime * sf - aux.side_prime * cf
    psi_dot = turn * inv_m * safe_divide(inv_v, cg)  # (15)
    phi_dot, phi_rate_dot = _bank_rates(params, state, command)
    rates_ = materialize(
        v_dot, gamma_dot, psi_dot,
        v * cg * cp, v * cg * sp, v * sg,  # (16)-(18)
        (command.alpha - state.alpha) * (1.0 / params.tau_alpha),  # (33)-(35)
        (command.beta - state.beta) * (1.0 / params.tau_beta),
        phi_dot,
        power_dot,
        *(() if phi_rate_dot is None else (phi_rate_dot,)),
    )  # fmt: skip
    return State(*rates_[:10], phi_rate=rates_[10] if phi_rate_dot is not None else None)


def _scalars_at(params, altitude, airspeed) -> Params:
    """``params``, or a schedule's scalar fields at ``altitude`` (m) and ``airspeed`` (m/s) (what
    :func:`_rates` reads: the time constants)."""
    return params.scalars_at(altitude, airspeed) if isinstance(params, ScheduledParams) else params


def _time(t, state: State):
    return jnp.asarray(t, jnp.result_type(state.V))


def loads(params: Params, state: State, alpha_command, wind: Wind | None = None, t=0.0) -> Aux:
    """The first half of :func:`vector_field`: frames, air data, aerodynamic forces and thrust,
    everything the thrust command does not change (a closed loop forms its thrust command from
    them).

    Args:
        params, state: the aircraft and its state.
        alpha_command: the commanded angle of attack (rad); read only for the pitch-rate lift
            (``Params.cl_q``), which depends on alpha'.
        wind: a :class:`~jaxflight.Wind` (default calm); t: time (s).
    """
    wind = check_wind(wind)
    check_inputs(params, state)
    return _aux(params, state, alpha_command, wind, _time(t, state))


def rates(params: Params, state: State, command: Command, aux: Aux) -> State:
    """The second half of :func:`vector_field`: the state's rates from ``aux`` (:func:`loads`)
    and the command (alpha, beta, phi through their lags; the thrust, N, through the engine's
    throttle chain and power lag)."""
    check_inputs(params, state, command)
    return _rates(_scalars_at(params, state.h, aux.air.airspeed), state, command, aux)


def vector_field(params: Params, state: State, command: Command, wind: Wind | None = None, t=0.0) -> tuple[State, Aux]:
    """The time derivative of the state and what it was computed from.

    Pure: works under ``jit``, ``vmap`` and ``grad``. For one aircraft (scalar fields); batch
    with ``jax.vmap``.

    Args:
        params: the aircraft (:func:`~jaxflight.point_mass.default_params`).
        state: current state.
        command: commanded alpha, beta, phi (rad) and thrust (N).
        wind: a :class:`~jaxflight.Wind` (default: calm).
        t: time (s), for time-varying winds.

    Returns:
        ``(dstate, aux)``: a :class:`State` of rates (SI per s) and the :class:`Aux`.

    A concrete state with a non-finite field or a speed below :data:`MIN_AIRSPEED` raises
    ``ValueError``; traced states are not checked here (rollouts report a per-sample status).
    """
    wind = check_wind(wind)
    check_inputs(params, state, command)
    aux = _aux(params, state, command.alpha, wind, _time(t, state))
    return _rates(_scalars_at(params, state.h, aux.air.airspeed), state, command, aux), aux


def derivatives(params: Params, state: State, command: Command, wind: Wind | None = None, t=0.0) -> State:
    """The rates of :func:`vector_field` alone (a :class:`State` of rates, SI per s)."""
    return vector_field(params, state, command, wind, t)[0]


step = model_step(vector_field, check_inputs)
step.__doc__ = """``step(params, state, inputs, dt, wind=None, t=0.0) -> State``: one classical RK4 step of
``dt`` (s; may be traced) from ``state`` at time ``t`` (s), the :class:`Command` ``inputs`` held
over the step. Pure: put it in your own ``lax.scan``, ``jit``, ``vmap``, ``grad``."""


def outputs(params: Params, state: State, command: Command, wind: Wind | None = None, t=0.0) -> Outputs:
    """Thrust, air data, forces and load factor for one state (see :class:`Outputs`)."""
    _, aux = vector_field(params, state, command, wind, t)
    air, thrust, b = aux.air, aux.thrust, aux.body
    ground = jnp.stack(aux.wind_axes.to_ned(state.V, jnp.zeros_like(state.V), jnp.zeros_like(state.V)))
    return Outputs(
        thrust=thrust, alpha_eff=air.alpha, beta_eff=air.beta, airspeed=air.airspeed, mach=air.mach,
        dynamic_pressure=air.dynamic_pressure, L=aux.lift, D=aux.drag, C=aux.side,
        L_prime=aux.lift_prime, D_prime=aux.drag_prime, C_prime=aux.side_prime,
        load_factor=(aux.lift_prime + thrust * b.sin_alpha) / (params.mass * params.g),
        lateral_load_factor=-(aux.side_prime + thrust * b.cos_alpha * b.sin_beta) / (params.mass * params.g),
        ground_velocity=ground, wind_body=air.wind_body,
    )  # fmt: skip


def _air(params: Params, state: State, wind: Wind, t) -> AirData:
    wind_axes, body = _frames(state)
    v, ca, sa, cb, sb = state.V, body.cos_alpha, body.sin_alpha, body.cos_beta, body.sin_beta
    wind_body = body.wind_to_body(*wind_axes.to_frame(*wind_at(wind, t, state)))
    return _air_data(params.atmosphere, (v * ca * cb, v * sb, v * sa * cb), wind_body, state.h)


def envelope_status(params: Params, state: State, wind: Wind | None = None, t=0.0) -> jnp.ndarray:
    """``Status.LEFT_ENVELOPE`` outside the model's envelope, else ``OK``.

    The envelope: alpha_eff and beta_eff within the aerodynamic tables' breakpoints (give or take
    :data:`TABLE_EDGE_TOLERANCE`), |gamma| at most :data:`MAX_GAMMA`, the inertial speed at least
    :data:`MIN_AIRSPEED`, and the shared limits of :func:`jaxflight.envelope.inside` (altitude 0 to
    15,240 m and the atmosphere's top, Mach up to 1.0, airspeed at least :data:`MIN_AIRSPEED`).
    :func:`envelope_limit` says which.
    """
    return jnp.where(_envelope.all_within(_envelope_checks(params, state, wind, t)), Status.OK, Status.LEFT_ENVELOPE).astype(jnp.int32)


def envelope_limit(params: Params, state: State, wind: Wind | None = None, t=0.0) -> jnp.ndarray:
    """Which limit of the envelope ``state`` is beyond: an int32 code, 0 inside, else 1 + its index in
    :data:`jaxflight.envelope.LIMITS` (the first in that order; ``envelope.describe_limit`` names it).
    The speed V below :data:`MIN_AIRSPEED` counts as ``airspeed``."""
    return _envelope.first_limit(_envelope_checks(params, state, wind, t))


def _envelope_checks(params: Params, state: State, wind, t) -> dict:
    wind = check_wind(wind)
    check_inputs(params, state)
    air = _air(params, state, wind, _time(t, state))
    checks = _envelope.shared_checks(params.engine, params.atmosphere, state.h, air.mach, air.airspeed)
    checks["airspeed"] = checks["airspeed"] & (state.V >= MIN_AIRSPEED)
    checks["alpha"] = _envelope.within(air.alpha, params.alpha_axis, TABLE_EDGE_TOLERANCE)
    checks["beta"] = _envelope.within(air.beta, params.beta_axis, TABLE_EDGE_TOLERANCE)
    checks["gamma"] = jnp.abs(state.gamma) <= MAX_GAMMA
    if isinstance(params, ScheduledParams):
        checks["schedule"] = params.inside(state.h, air.airspeed)
    return checks


def flight_path_at(params: Params, state: State, wind: Wind | None = None, t=0.0) -> FlightPath:
    """The :class:`~jaxflight.FlightPath` of one state at time ``t`` (s) (the names and units the
    rigid body's :func:`jaxflight.f16.flight_path_at` gives)."""
    wind = check_wind(wind)
    check_inputs(params, state)
    air = _air(params, state, wind, _time(t, state))
    return FlightPath(
        V=state.V, gamma=state.gamma, psi=state.psi, x=state.x, y=state.y, h=state.h,
        alpha=state.alpha, beta=state.beta, phi=state.phi,
        thrust=_engine.thrust(params.engine, state.power, state.h, air.mach),  # the state's, not the command's
        airspeed=air.airspeed, alpha_eff=air.alpha, beta_eff=air.beta,
    )  # fmt: skip
