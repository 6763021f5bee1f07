"""The four-control point-mass model: state, command, derivatives, outputs.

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

from jaxflight import atmosphere as _atmosphere
from jaxflight import engine as _engine
from jaxflight._fastmath import atan2
from jaxflight.integrate import RK4_REAL_LIMIT
from jaxflight._numerics import materialize, safe_divide, safe_norm, sincos_once
from jaxflight._pytree import pytree_dataclass
from jaxflight._validate import concrete
from jaxflight.point_mass._params import Params
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MIN_AIRSPEED = 30.0
"""Airspeed (m/s) below which a rollout reports leaving the envelope (the same
bound as the rigid body's); public calls with a concrete state raise below it."""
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
            force).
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


class _Trig:
    """Sines and cosines of the state's five angles, computed once."""

    def __init__(self, state: State):
        # behind a fusion barrier: without it XLA recomputes each in every consumer
        (self.sg, self.sp, self.sa, self.sb, self.sf), (self.cg, self.cp, self.ca, self.cb, self.cf) = sincos_once(
            state.gamma, state.psi, state.alpha, state.beta, state.phi
        )

    def ned_to_body(self, n, e, d):
        """A NED vector in body axes: E1^T Rx(phi) Ry(gamma) Rz(psi)."""
        a1, a2 = self.cp * n + self.sp * e, -self.sp * n + self.cp * e  # Rz(psi)
        b1, b3 = self.cg * a1 - self.sg * d, self.sg * a1 + self.cg * d  # Ry(gamma)
        c2, c3 = self.cf * a2 + self.sf * b3, -self.sf * a2 + self.cf * b3  # Rx(phi)
        return self.wind_to_body(b1, c2, c3)

    def wind_to_body(self, w1, w2, w3):
        """E1(alpha, beta)^T: wind-axes components to body axes."""
        ca, sa, cb, sb = self.ca, self.sa, self.cb, self.sb
        return ca * cb * w1 - ca * sb * w2 - sa * w3, sb * w1 + cb * w2, sa * cb * w1 - sa * sb * w2 + ca * w3

    def body_to_wind(self, x, y, z):
        """E1(alpha, beta): body components to wind axes."""
        ca, sa, cb, sb = self.ca, self.sa, self.cb, self.sb
        return ca * cb * x + sb * y + sa * cb * z, -ca * sb * x + cb * y - sa * sb * z, -sa * x + ca * z


def position_ned(state: State) -> jnp.ndarray:
    """Inertial position (north, east, down) in m, as winds take it."""
    return jnp.stack([state.x, state.y, -state.h])


class _Air:
    """Air-relative velocity, air data and the aerodynamic forces of one state."""

    def __init__(self, params: Params, state: State, trig: _Trig, wind: Wind, t):
        wn, we, wd = (c for c in jnp.asarray(wind(t, position_ned(state)), state.V.dtype))
        self.wind_body = trig.ned_to_body(wn, we, wd)
        wx, wy, wz = self.wind_body
        v = state.V
        # Eqs. (29)-(31): body components of the inertial velocity minus the wind
        vax, vay, vaz = v * trig.ca * trig.cb - wx, v * trig.sb - wy, v * trig.sa * trig.cb - wz
        self.velocity = (vax, vay, vaz)
        self.airspeed = safe_norm(jnp.stack([vax, vay, vaz]), axis=0)  # Eq. (28)
        atm = _atmosphere.evaluate(params.atmosphere, state.h)
        horizontal = safe_norm(jnp.stack([vax, vaz]), axis=0)
        alpha_eff, beta_eff, qbar, mach = materialize(
            atan2(vaz, vax),  # Eq. (26) corrected
            atan2(vay, horizontal),  # Eq. (27): asin(V_ay / V_a)
            0.5 * atm.density * self.airspeed**2,  # Eq. (32) with V_a
            self.airspeed / atm.speed_of_sound,
        )
        self.alpha_eff, self.beta_eff, self.dynamic_pressure, self.mach = alpha_eff, beta_eff, qbar, mach
        table = params.coefficients()
        c_l, c_d, c_c = table.columns_at(table.row_axis.cell(alpha_eff), table.col_axis.cell(beta_eff))
        qs = qbar * params.wing_area
        self.lift, self.drag, self.side = qs * c_l, qs * c_d, qs * c_c  # Eqs. (19)-(21)
        # Eqs. (22)-(25): E2 = E1(alpha_eff, beta_eff)^T maps the air-relative
        # wind axes to body axes; its columns, from the air velocity itself:
        inv_airspeed = 1.0 / self.airspeed  # one division: they break XLA's fusions
        u = vax * inv_airspeed, vay * inv_airspeed, vaz * inv_airspeed  # x of the air wind axes
        inv_horizontal = safe_divide(1.0, horizontal)
        cae, sae = vax * inv_horizontal, vaz * inv_horizontal
        cbe = horizontal * inv_airspeed
        sbe = u[1]
        col_y = (-cae * sbe, cbe, -sae * sbe)
        col_z = (-sae, jnp.zeros_like(sae), cae)
        body = tuple(self.drag * u[i] + self.side * col_y[i] + self.lift * col_z[i] for i in range(3))
        self.drag_prime, self.side_prime, self.lift_prime = trig.body_to_wind(*body)
        self._col_z = col_z

    def add_pitch_rate_lift(self, params: Params, state: State, trig: _Trig, thrust, alpha_dot, inv_v) -> None:
        """Add the optional lift of the pitch rate, Q S cl_q chord q / (2 V_a) (``Params.cl_q``).

        q = cos(beta) q_w + alpha', with q_w the pitch rate of the wind axes
        Phi_w, gamma' cos phi + psi' cos gamma sin phi = (T sin alpha + L') /
        (m V) - g cos gamma cos phi / V (Eqs. 14-15; the side force drops out).
        L' holds the increment itself; q_w being linear in it, it is solved
        for exactly. What q leaves out: sin(beta) times the wind axes' roll
        rate, small at the tables' sideslips.
        """
        m = params.mass
        per_lift = trig.body_to_wind(*self._col_z)  # (D', C', L') of a unit lift
        gain = self.dynamic_pressure * params.wing_area * params.cl_q * params.chord * (0.5 / self.airspeed)  # N per rad/s
        q_w0 = (thrust * trig.sa + self.lift_prime) * (1.0 / m) * inv_v - params.g * trig.cg * trig.cf * inv_v
        delta = gain * (trig.cb * q_w0 + alpha_dot) / (1.0 - gain * trig.cb * per_lift[2] * (1.0 / m) * inv_v)
        self.lift = self.lift + delta
        self.drag_prime, self.side_prime, self.lift_prime = (
            f + delta * k for f, k in zip((self.drag_prime, self.side_prime, self.lift_prime), per_lift)
        )


def _check(params: Params, state: State, command: Command) -> None:
    """Types and shapes (trace time); values when they are concrete."""
    if not isinstance(params, Params):
        raise TypeError(f"params must be jaxflight.point_mass.Params (from point_mass.default_params()), got {type(params).__name__}")
    params.check()
    for arg, obj, cls in (("state", state, State), ("command", command, Command)):
        if not isinstance(obj, cls):
            raise TypeError(f"{arg} must be jaxflight.point_mass.{cls.__name__}, got {type(obj).__name__}")
        for name, leaf in obj.__dict__.items():
            if leaf is None:  # an optional field left out (State.phi_rate)
                continue
            shape = jnp.shape(leaf)
            if shape != ():
                raise ValueError(f"{arg}.{name} must be a scalar for one aircraft, got shape {shape}; batch aircraft with jax.vmap")
            dtype = jnp.result_type(leaf)
            if not jnp.issubdtype(dtype, jnp.floating):
                raise TypeError(f"{arg}.{name} must be a floating-point value, got dtype {dtype}")
            value = concrete(leaf)
            if value is not None and not np.all(np.isfinite(value)):
                raise ValueError(f"{arg}.{name} is {float(value)!r}; every field must be finite")
    check_bank_state(params, state)
    speed = concrete(state.V)
    if speed is not None and speed < MIN_AIRSPEED:
        raise ValueError(
            f"state.V = {float(speed):g} m/s is below {MIN_AIRSPEED:g} m/s: the point-mass model divides by the speed "
            "and its tables hold for flight, not for standing still"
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
        value = concrete(getattr(params, name))
        if value is not None and dt > RK4_REAL_LIMIT * float(value):
            raise ValueError(
                f"Params.{name} = {float(value):g} s is too short for dt = {dt:g} s: RK4 integrates a lag stably only "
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


def _derivatives(params: Params, state: State, command: Command, wind: Wind, t):
    trig = _Trig(state)
    air = _Air(params, state, trig, wind, t)
    m, g, v = params.mass, params.g, state.V

    levels = _engine.thrust_levels(params.engine, state.h, air.mach)
    thrust = _engine.thrust_at(levels, state.power)
    throttle = _engine.throttle_at(levels, command.thrust)
    power_dot = _engine.power_rate(state.power, _engine.commanded_power(throttle))

    ca, sa, cb, sb, cf, sf, cg, sg = trig.ca, trig.sa, trig.cb, trig.sb, trig.cf, trig.sf, trig.cg, trig.sg
    inv_m, inv_v = 1.0 / m, safe_divide(1.0, v)
    alpha_dot = (command.alpha - state.alpha) * (1.0 / params.tau_alpha)  # (33)
    if params.cl_q is not None:  # beyond the paper: lift of the pitch rate
        air.add_pitch_rate_lift(params, state, trig, thrust, alpha_dot, inv_v)
    v_dot = (thrust * ca * cb - air.drag_prime) * (1.0 / m) - g * sg  # (13)
    lift_side = thrust * (cf * sa + sf * ca * sb) + air.lift_prime * cf + air.side_prime * sf
    gamma_dot = (lift_side * inv_m - g * cg) * inv_v  # (14)
    turn = thrust * (sf * sa - cf * ca * sb) + air.lift_prime * sf - air.side_prime * cf
    psi_dot = turn * inv_m * safe_divide(inv_v, cg)  # (15)
    phi_dot, phi_rate_dot = _bank_rates(params, state, command)
    rates = materialize(
        v_dot, gamma_dot, psi_dot,
        v * cg * trig.cp, v * cg * trig.sp, v * sg,  # (16)-(18)
        alpha_dot,  # (33)-(35)
        (command.beta - state.beta) * (1.0 / params.tau_beta),
        phi_dot,
        power_dot,
        *(() if phi_rate_dot is None else (phi_rate_dot,)),
    )  # fmt: skip
    dstate = State(*rates[:10], phi_rate=rates[10] if phi_rate_dot is not None else None)
    return dstate, (trig, air, thrust)


def derivatives(params: Params, state: State, command: Command, wind: Wind | None = None, t=0.0) -> State:
    """Time derivative of the state (a :class:`State` of rates, SI per s).

    Pure: works under ``jit``, ``vmap`` and ``grad``. For one aircraft
    (scalar fields); batch with ``jax.vmap``.

    Args:
        params: the aircraft (:func:`~jaxflight.point_mass.default_params`).
        state: current state.
        command: commanded alpha, beta, phi (rad) and thrust (N).
        wind: a :class:`~jaxflight.Wind` (default: calm).
        t: time (s), for time-varying winds.

    A concrete state with a non-finite field or a speed below
    :data:`MIN_AIRSPEED` raises ``ValueError``; traced states are not
    checked here (rollouts report a per-sample status).
    """
    wind = check_wind(wind)
    _check(params, state, command)
    return _derivatives(params, state, command, wind, jnp.asarray(t, dtype=state.V.dtype))[0]


def outputs(params: Params, state: State, command: Command, wind: Wind | None = None, t=0.0) -> Outputs:
    """Thrust, air data, forces and load factor for one state (see :class:`Outputs`)."""
    wind = check_wind(wind)
    _check(params, state, command)
    _, (trig, air, thrust) = _derivatives(params, state, command, wind, jnp.asarray(t, dtype=state.V.dtype))
    v = state.V
    ground = jnp.stack([v * trig.cg * trig.cp, v * trig.cg * trig.sp, -v * trig.sg])
    return Outputs(
        thrust=thrust, alpha_eff=air.alpha_eff, beta_eff=air.beta_eff, airspeed=air.airspeed, mach=air.mach,
        dynamic_pressure=air.dynamic_pressure, L=air.lift, D=air.drag, C=air.side,
        L_prime=air.lift_prime, D_prime=air.drag_prime, C_prime=air.side_prime,
        load_factor=(air.lift_prime + thrust * trig.sa) / (params.mass * params.g),
        lateral_load_factor=-(air.side_prime + thrust * trig.ca * trig.sb) / (params.mass * params.g),
        ground_velocity=ground, wind_body=jnp.stack(air.wind_body),
    )  # fmt: skip


def envelope_status(params: Params, state: State, wind: Wind, t) -> jnp.ndarray:
    """``Status.LEFT_ENVELOPE`` outside the model's envelope, else ``OK``.

    The envelope: alpha_eff and beta_eff within the aerodynamic tables'
    breakpoints, altitude from 0 to the top of the thrust tables (15,240 m)
    and of the atmosphere, Mach up to the thrust tables' 1.0, airspeed at
    least :data:`MIN_AIRSPEED` and |gamma| at most :data:`MAX_GAMMA`.
    """
    trig = _Trig(state)
    air = _Air(params, state, trig, wind, t)
    top = min(params.engine.idle.row_axis.upper, _atmosphere.upper_limit(params.atmosphere))
    a_axis, b_axis, tol = params.cl.row_axis, params.cl.col_axis, TABLE_EDGE_TOLERANCE
    inside = (
        (air.alpha_eff >= a_axis.lower - tol)
        & (air.alpha_eff <= a_axis.upper + tol)
        & (air.beta_eff >= b_axis.lower - tol)
        & (air.beta_eff <= b_axis.upper + tol)
        & (state.h >= 0.0)
        & (state.h <= top)
        & (air.mach <= params.engine.idle.col_axis.upper)
        & (air.airspeed >= MIN_AIRSPEED)
        & (state.V >= MIN_AIRSPEED)
        & (jnp.abs(state.gamma) <= MAX_GAMMA)
    )
    return jnp.where(inside, Status.OK, Status.LEFT_ENVELOPE).astype(jnp.int32)
