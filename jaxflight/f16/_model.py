"""The rigid-body F-16: state, controls, derivatives and outputs, in SI.

Equations of motion (the paper's Eqs. 1-12; Stevens & Lewis, *Aircraft
Control and Simulation*, Sec. 2.5 and Appendix A) for the body-axis
components (u, v, w) of the *inertial* velocity, the body rates (p, q, r), the
3-2-1 Euler angles and the position. The aerodynamics use the velocity
relative to the air, (u, v, w) minus the wind rotated into body axes, for
alpha, beta, airspeed and dynamic pressure; the equations of motion the
inertial velocity. The moment equations carry the engine's angular momentum
h_x along body x (book's F-16 model), solved for p_dot and r_dot together.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from jaxflight import atmosphere as _atmosphere
from jaxflight import _tables
from jaxflight import engine as _engine
from jaxflight._tables import Table1D
from jaxflight._fastmath import atan2, sincos
from jaxflight._numerics import clamp, materialize, safe_arcsin, safe_arctan2, safe_divide, safe_norm
from jaxflight._pytree import pytree_dataclass
from jaxflight.f16._params import (
    AILERON_FULL,
    CZ_BETA_SCALE,
    ELEVATOR_CZ_FULL,
    RUDDER_FULL,
    F16Params,
)
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MIN_AIRSPEED = 30.0
"""Airspeed (m/s) below which a rollout reports leaving the envelope; the
damping terms divide by airspeed, guarded far below this."""


@pytree_dataclass
class State:
    """State of one rigid-body F-16 (all scalars; batch with ``vmap``).

    Attributes:
        u, v, w: body-axis components of the inertial velocity (m/s).
        p, q, r: body-axis roll, pitch, yaw rates (rad/s).
        phi, theta, psi: roll, pitch, yaw Euler angles, 3-2-1 order (rad).
        x, y: north and east position (m).
        h: altitude above sea level (m), positive up.
        power: engine power state (percent, 0-100; afterburner from 50).
        elevator, aileron, rudder: surface deflections (rad), the actuator
            states (constant when actuators are disabled). Positive elevator
            is trailing edge down; sign conventions are the book's.
    """

    u: jnp.ndarray
    v: jnp.ndarray
    w: jnp.ndarray
    p: jnp.ndarray
    q: jnp.ndarray
    r: jnp.ndarray
    phi: jnp.ndarray
    theta: jnp.ndarray
    psi: jnp.ndarray
    x: jnp.ndarray
    y: jnp.ndarray
    h: jnp.ndarray
    power: jnp.ndarray
    elevator: jnp.ndarray
    aileron: jnp.ndarray
    rudder: jnp.ndarray


@pytree_dataclass
class Controls:
    """Pilot or autopilot inputs.

    Attributes:
        throttle: throttle setting (0-1; 0.77 is military power).
        elevator, aileron, rudder: surface commands (rad).
    """

    throttle: jnp.ndarray
    elevator: jnp.ndarray
    aileron: jnp.ndarray
    rudder: jnp.ndarray


@pytree_dataclass
class AirData:
    """Air-relative flight condition.

    Attributes:
        airspeed: true airspeed (m/s), |velocity relative to the air|.
        alpha: angle of attack (rad) of the air-relative velocity.
        beta: sideslip angle (rad) of the air-relative velocity.
        mach: Mach number.
        dynamic_pressure: 0.5 rho airspeed^2 (Pa).
        density: air density (kg/m^3).
        wind_body: (3,) wind in body axes (m/s).
    """

    airspeed: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    mach: jnp.ndarray
    dynamic_pressure: jnp.ndarray
    density: jnp.ndarray
    wind_body: jnp.ndarray


@pytree_dataclass
class Outputs:
    """What a user plots or constrains, for one state and control.

    Attributes:
        airspeed, alpha, beta, mach, dynamic_pressure: air data (m/s, rad,
            rad, 1, Pa).
        speed: inertial speed (m/s).
        gamma: inertial flight-path angle (rad), positive climbing.
        track: inertial course angle (rad), from north towards east.
        ground_velocity: (3,) inertial velocity north, east, down (m/s).
        thrust: engine thrust (N).
        force_body: (3,) aerodynamic force in body axes (N), thrust excluded.
        moment_body: (3,) aerodynamic moment about the cg, body axes (N m).
        load_factor: -Z / (m g), the body-z load factor (1 in level flight).
        nz_sensor, ny_sensor: the book's accelerometer outputs (in g) at
            ``sensor_offset`` ahead of the cg: nz = 0 in level flight,
            positive pulling up.
        surfaces: (3,) elevator, aileron, rudder deflections in effect (rad).
    """

    airspeed: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    mach: jnp.ndarray
    dynamic_pressure: jnp.ndarray
    speed: jnp.ndarray
    gamma: jnp.ndarray
    track: jnp.ndarray
    ground_velocity: jnp.ndarray
    thrust: jnp.ndarray
    force_body: jnp.ndarray
    moment_body: jnp.ndarray
    load_factor: jnp.ndarray
    nz_sensor: jnp.ndarray
    ny_sensor: jnp.ndarray
    surfaces: jnp.ndarray


class _Rotation:
    """The 3-2-1 Euler rotation NED -> body, from sines and cosines once."""

    def __init__(self, phi, theta, psi):
        # The barrier makes XLA compute each sine and cosine once: without it,
        # its fusion pass copies them into every consumer (about 150
        # transcendentals per derivative instead of 6).
        (sphi, cphi), (sth, cth), (spsi, cpsi) = sincos(phi), sincos(theta), sincos(psi)
        self.sphi, self.cphi, self.sth, self.cth, self.spsi, self.cpsi = materialize(sphi, cphi, sth, cth, spsi, cpsi)

    def to_body(self, n, e, d):
        sphi, cphi, sth, cth, spsi, cpsi = self.sphi, self.cphi, self.sth, self.cth, self.spsi, self.cpsi
        bx = cth * cpsi * n + cth * spsi * e - sth * d
        by = (sphi * sth * cpsi - cphi * spsi) * n + (sphi * sth * spsi + cphi * cpsi) * e + sphi * cth * d
        bz = (cphi * sth * cpsi + sphi * spsi) * n + (cphi * sth * spsi - sphi * cpsi) * e + cphi * cth * d
        return bx, by, bz

    def to_ned(self, bx, by, bz):
        """Transpose of :meth:`to_body` (Eqs. 4-6)."""
        sphi, cphi, sth, cth, spsi, cpsi = self.sphi, self.cphi, self.sth, self.cth, self.spsi, self.cpsi
        n = cth * cpsi * bx + (sphi * sth * cpsi - cphi * spsi) * by + (cphi * sth * cpsi + sphi * spsi) * bz
        e = cth * spsi * bx + (sphi * sth * spsi + cphi * cpsi) * by + (cphi * sth * spsi - sphi * cpsi) * bz
        d = -sth * bx + sphi * cth * by + cphi * cth * bz
        return n, e, d


def position_ned(state: State) -> jnp.ndarray:
    """Inertial position (north, east, down) in m, as winds take it."""
    return jnp.stack([state.x, state.y, -state.h])


def _air_data(params: F16Params, state: State, rot: _Rotation, wind: Wind, t) -> AirData:
    wn, we, wd = (c for c in jnp.asarray(wind(t, position_ned(state)), state.u.dtype))
    wx, wy, wz = rot.to_body(wn, we, wd)
    ua, va, wa = state.u - wx, state.v - wy, state.w - wz
    airspeed = safe_norm(jnp.stack([ua, va, wa]), axis=0)
    atm = _atmosphere.evaluate(params.atmosphere, state.h)
    alpha, beta, mach, qbar, rho = materialize(
        atan2(wa, ua),
        atan2(va, safe_norm(jnp.stack([ua, wa]), axis=0)),  # asin(va / airspeed)
        airspeed / atm.speed_of_sound,
        0.5 * atm.density * airspeed**2,
        atm.density,
    )
    return AirData(
        airspeed=airspeed, alpha=alpha, beta=beta, mach=mach, dynamic_pressure=qbar, density=rho,
        wind_body=jnp.stack([wx, wy, wz]),
    )  # fmt: skip


def air_data(params: F16Params, state: State, wind: Wind | None = None, t=0.0) -> AirData:
    """Air-relative airspeed, alpha, beta, Mach and dynamic pressure."""
    wind = check_wind(wind)
    rot = _Rotation(state.phi, state.theta, state.psi)
    return _air_data(params, state, rot, wind, jnp.asarray(t, dtype=state.u.dtype))


def _surfaces(params: F16Params, state: State, controls: Controls):
    if params.actuators.enabled:
        return state.elevator, state.aileron, state.rudder
    return controls.elevator, controls.aileron, controls.rudder


def _loads(params: F16Params, state: State, surfaces, air: AirData):
    """Aerodynamic force (N) and moment (N m) in body axes, and thrust (N).

    The book's coefficient build-up (Appendix A, subroutine F, with CX, CY,
    CZ, Cl, Cm, Cn and the damping derivatives; cg-shift terms use CZ and CY
    after their damping terms).
    """
    aero = params.aero
    el, ail, rdr = surfaces
    alpha, beta, vt = air.alpha, air.beta, air.airspeed
    ca = aero.cx.row_axis.cell(alpha)
    # tables sharing both axes are read in one lookup each
    cx_t, cm_t = _tables.stack(aero.cx, aero.cm).columns_at(ca, aero.cx.col_axis.cell(el))
    cl_t, cn_t = _tables.stack(aero.cl, aero.cn).columns_at(ca, aero.cl.col_axis.cell(beta))
    dlda, dldr, dnda, dndr = _tables.stack(aero.dlda, aero.dldr, aero.dnda, aero.dndr).columns_at(ca, aero.dlda.col_axis.cell(beta))
    by_alpha = Table1D(jnp.concatenate([aero.cz.values[:, None], aero.damping.values], axis=1), aero.cz.axis)
    cz_t, cxq, cyr, cyp, czq, clr, clp, cmq, cnr, cnp = by_alpha.columns_at(ca)
    dail = ail / AILERON_FULL
    drdr = rdr / RUDDER_FULL
    cq = safe_divide(params.chord * state.q, 2.0 * vt)
    b2v = safe_divide(params.span, 2.0 * vt)
    dxcg = params.xcg_ref - params.xcg

    cx = cx_t + cq * cxq
    cy = aero.cy_beta * beta + aero.cy_aileron * dail + aero.cy_rudder * drdr + b2v * (cyr * state.r + cyp * state.p)
    cz = cz_t * (1.0 - (CZ_BETA_SCALE * beta) ** 2) + aero.cz_elevator * (el / ELEVATOR_CZ_FULL) + cq * czq
    cl = cl_t + dlda * dail + dldr * drdr + b2v * (clr * state.r + clp * state.p)
    cm = cm_t + cq * cmq + cz * dxcg
    cn = cn_t + dnda * dail + dndr * drdr + b2v * (cnr * state.r + cnp * state.p) - cy * dxcg * params.chord / params.span
    qs = air.dynamic_pressure * params.wing_area
    force = (qs * cx, qs * cy, qs * cz)
    moment = (qs * params.span * cl, qs * params.chord * cm, qs * params.span * cn)
    thrust = _engine.thrust(params.engine, state.power, state.h, air.mach)
    return force, moment, thrust


def _check(params: F16Params, state: State, controls: Controls) -> None:
    if not isinstance(params, F16Params):
        raise TypeError(f"params must be jaxflight.f16.F16Params (from f16.default_params()), got {type(params).__name__}")
    for arg, obj, cls in (("state", state, State), ("controls", controls, Controls)):
        if not isinstance(obj, cls):
            raise TypeError(f"{arg} must be jaxflight.f16.{cls.__name__}, got {type(obj).__name__}")
        for name, leaf in obj.__dict__.items():
            shape = jnp.shape(leaf)
            if shape != ():
                raise ValueError(
                    f"{arg}.{name} must be a scalar for one aircraft, got shape {shape}; "
                    "batch aircraft with jax.vmap"
                )
            dtype = jnp.result_type(leaf)
            if not jnp.issubdtype(dtype, jnp.floating):
                raise TypeError(f"{arg}.{name} must be a floating-point value, got dtype {dtype}")


def _derivatives(params: F16Params, state: State, controls: Controls, wind: Wind, t) -> tuple[State, Any]:
    rot = _Rotation(state.phi, state.theta, state.psi)
    air = _air_data(params, state, rot, wind, t)
    surfaces = _surfaces(params, state, controls)
    (fx, fy, fz), (mx, my, mz), thrust = _loads(params, state, surfaces, air)
    u, v, w, p, q, r = state.u, state.v, state.w, state.p, state.q, state.r
    g, m = params.g, params.mass

    # Eqs. (1)-(3): inertial velocity in rotating body axes.
    u_dot = r * v - q * w - g * rot.sth + (fx + thrust) / m
    v_dot = p * w - r * u + g * rot.cth * rot.sphi + fy / m
    w_dot = q * u - p * v + g * rot.cth * rot.cphi + fz / m

    # Eqs. (7)-(9) with the engine's angular momentum, solved for the rates.
    c, hx = params.inertia, params.engine_momentum
    p_dot = (c.c2 * p + c.c1 * r + c.c4 * hx) * q + c.c3 * mx + c.c4 * mz
    q_dot = (c.c5 * p - c.c7 * hx) * r + c.c6 * (r * r - p * p) + c.c7 * my
    r_dot = (c.c8 * p - c.c2 * r + c.c9 * hx) * q + c.c4 * mx + c.c9 * mz

    # Eqs. (10)-(12).
    turn = q * rot.sphi + r * rot.cphi
    phi_dot = p + turn * safe_divide(rot.sth, rot.cth)
    theta_dot = q * rot.cphi - r * rot.sphi
    psi_dot = safe_divide(turn, rot.cth)

    # Eqs. (4)-(6).
    n_dot, e_dot, d_dot = rot.to_ned(u, v, w)

    power_dot = _engine.power_rate(state.power, _engine.commanded_power(controls.throttle))

    act = params.actuators
    if act.enabled:
        # one surface at a time: a stacked (3,) form costs a slice and, in
        # reverse mode, a pad per surface (separate XLA kernels at small batch)
        el_dot, ail_dot, rdr_dot = (
            clamp(act.bandwidth * (clamp(cmd, -act.limits[i], act.limits[i]) - now), -act.rate_limits[i], act.rate_limits[i])
            for i, (cmd, now) in enumerate(
                ((controls.elevator, state.elevator), (controls.aileron, state.aileron), (controls.rudder, state.rudder))
            )
        )
    else:
        el_dot = ail_dot = rdr_dot = jnp.zeros_like(state.elevator)

    # Materialised so that XLA does not copy this whole computation into each
    # consumer when RK4 chains four evaluations (compile time and speed).
    dstate = State(*materialize(
        u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, phi_dot, theta_dot, psi_dot,
        n_dot, e_dot, -d_dot, power_dot, el_dot, ail_dot, rdr_dot,
    ))  # fmt: skip
    extras = (rot, air, surfaces, (fx, fy, fz), (mx, my, mz), thrust)
    return dstate, extras


def derivatives(params: F16Params, state: State, controls: Controls, wind: Wind | None = None, t=0.0) -> State:
    """Time derivative of the state (a :class:`State` of rates, SI per s).

    Pure: works under ``jit``, ``vmap`` and ``grad``. For one aircraft
    (scalar fields); batch with ``jax.vmap``.

    Args:
        params: the aircraft (:func:`~jaxflight.f16.default_params`).
        state: current state.
        controls: throttle (0-1) and surface commands (rad).
        wind: a :class:`~jaxflight.Wind` (default: calm).
        t: time (s), for time-varying winds.
    """
    wind = check_wind(wind)
    _check(params, state, controls)
    return _derivatives(params, state, controls, wind, jnp.asarray(t, dtype=state.u.dtype))[0]


def outputs(params: F16Params, state: State, controls: Controls, wind: Wind | None = None, t=0.0) -> Outputs:
    """Air data, forces and load factors for one state (see :class:`Outputs`)."""
    wind = check_wind(wind)
    _check(params, state, controls)
    dstate, (rot, air, surfaces, force, moment, thrust) = _derivatives(
        params, state, controls, wind, jnp.asarray(t, dtype=state.u.dtype)
    )
    vn, ve, vd = rot.to_ned(state.u, state.v, state.w)
    speed = safe_norm(jnp.stack([vn, ve, vd]), axis=0)
    g, m = params.g, params.mass
    az = force[2] / m - params.sensor_offset * dstate.q
    ay = force[1] / m + params.sensor_offset * dstate.r
    return Outputs(
        airspeed=air.airspeed,
        alpha=air.alpha,
        beta=air.beta,
        mach=air.mach,
        dynamic_pressure=air.dynamic_pressure,
        speed=speed,
        gamma=safe_arcsin(-vd / speed),
        track=safe_arctan2(ve, vn),
        ground_velocity=jnp.stack([vn, ve, vd]),
        thrust=thrust,
        force_body=jnp.stack(force),
        moment_body=jnp.stack(moment),
        load_factor=-force[2] / (m * g),
        nz_sensor=-az / g - 1.0,
        ny_sensor=ay / g,
        surfaces=jnp.stack(surfaces),
    )


def envelope_status(params: F16Params, state: State, wind: Wind, t) -> jnp.ndarray:
    """``Status.LEFT_ENVELOPE`` outside the tables and atmosphere, else ``OK``.

    The envelope: alpha and beta within the aerodynamic tables' breakpoints,
    altitude from 0 to the top of the thrust tables (15,240 m) and the
    atmosphere's validity, Mach up to the thrust tables' 1.0, airspeed at
    least :data:`MIN_AIRSPEED`.
    """
    rot = _Rotation(state.phi, state.theta, state.psi)
    air = _air_data(params, state, rot, wind, t)
    alpha_axis = params.aero.cx.row_axis
    beta_axis = params.aero.cl.col_axis
    thrust_axes = params.engine.idle
    top = min(thrust_axes.row_axis.upper, _atmosphere.upper_limit(params.atmosphere))
    inside = (
        (air.alpha >= alpha_axis.lower)
        & (air.alpha <= alpha_axis.upper)
        & (air.beta >= beta_axis.lower)
        & (air.beta <= beta_axis.upper)
        & (state.h >= 0.0)
        & (state.h <= top)
        & (air.mach <= thrust_axes.col_axis.upper)
        & (air.airspeed >= MIN_AIRSPEED)
    )
    return jnp.where(inside, Status.OK, Status.LEFT_ENVELOPE).astype(jnp.int32)
