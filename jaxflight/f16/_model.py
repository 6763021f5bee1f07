"""The rigid-body F-16: state, controls, vector field, step and outputs, in SI.

Equations of motion (the paper's Eqs. 1-12; Stevens & Lewis, *Aircraft
Control and Simulation*, Sec. 2.5 and Appendix A) for the body-axis
components (u, v, w) of the *inertial* velocity, the body rates (p, q, r), the
3-2-1 Euler angles and the position. The aerodynamics use the velocity
relative to the air, (u, v, w) minus the wind rotated into body axes, for
alpha, beta, airspeed and dynamic pressure; the equations of motion the
inertial velocity. The moment equations carry the engine's angular momentum
h_x along body x (book's F-16 model), solved for p_dot and r_dot together.

The public interface is the same as :mod:`jaxflight.point_mass`'s: :func:`vector_field` (the
rates and an :class:`Aux` of what they were computed from), :func:`step` (one RK4 step),
:func:`envelope_status`, :func:`flight_path_at`; for closed loops the vector field comes in its two
halves, :func:`loads` (everything the throttle does not change) and :func:`rates`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxflight import _tables
from jaxflight import engine as _engine
from jaxflight import envelope as _envelope
from jaxflight._numerics import clamp, materialize, safe_divide
from jaxflight._pytree import pytree_dataclass
from jaxflight._tables import Table1D
from jaxflight.air import AirData, air_data as _air_data, wind_at
from jaxflight.flight_path import FlightPath
from jaxflight.frames import Euler321, WindToBody, path_angles
from jaxflight._validate import concrete
from jaxflight.integrate import RK4_REAL_LIMIT, model_step
from jaxflight.f16._params import (
    AILERON_FULL,
    CZ_BETA_SCALE,
    ELEVATOR_CZ_FULL,
    RUDDER_FULL,
    F16Params,
)
from jaxflight.status import Status
from jaxflight.wind import Wind, check_wind

MIN_AIRSPEED = _envelope.MIN_AIRSPEED
"""Airspeed (m/s) below which a rollout reports leaving the envelope (:mod:`jaxflight.envelope`)."""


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
        load_factor: the aerodynamic and thrust force along -z of the wind axes Phi_w of the
            inertial velocity, in g (1 in level flight; the point-mass model's
            ``Outputs.load_factor``, the same quantity).
        body_load_factor: -Z / (m g), the aerodynamic force along body -z, in g.
        nz_sensor, ny_sensor: the book's accelerometer outputs (in g) at
            ``sensor_offset`` ahead of the cg: nz = 0 in level flight,
            positive pulling up.
        surfaces: (3,) elevator, aileron, rudder deflections in effect (rad).
        drag: the aerodynamic force (thrust excluded) along -x of the air-relative wind axes
            (N): the drag, the point-mass model's ``Outputs.D``, the same quantity.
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
    body_load_factor: jnp.ndarray
    nz_sensor: jnp.ndarray
    ny_sensor: jnp.ndarray
    surfaces: jnp.ndarray
    drag: jnp.ndarray


@pytree_dataclass
class Coefficients:
    """The book's nondimensional force and moment coefficients, body axes.

    Attributes:
        cx, cy, cz: force along body x, y, z.
        cl, cm, cn: rolling, pitching and yawing moment about the cg (per span, chord, span).
    """

    cx: jnp.ndarray
    cy: jnp.ndarray
    cz: jnp.ndarray
    cl: jnp.ndarray
    cm: jnp.ndarray
    cn: jnp.ndarray


@pytree_dataclass
class Aux:
    """What the vector field was computed from, for the caller to reuse (SI).

    Attributes:
        rotation: NED -> body (:class:`~jaxflight.frames.Euler321` of phi, theta, psi).
        air: :class:`~jaxflight.air.AirData` (airspeed, alpha, beta, Mach, dynamic pressure, wind).
        surfaces: (elevator, aileron, rudder) deflections in effect (rad).
        force: (X, Y, Z) aerodynamic force in body axes (N), thrust excluded.
        moment: (L, M, N) aerodynamic moment about the cg in body axes (N m).
        thrust: engine thrust (N), along body x.
        thrust_levels: (idle, military, maximum) thrust (N) at this altitude and Mach
            (:func:`jaxflight.engine.thrust_levels`).
    """

    rotation: Euler321
    air: AirData
    surfaces: tuple
    force: tuple
    moment: tuple
    thrust: jnp.ndarray
    thrust_levels: tuple


def coefficients(params: F16Params, alpha, beta, airspeed, rates, surfaces) -> Coefficients:
    """The book's coefficient build-up (Appendix A, subroutine F: CX, CY, CZ, Cl, Cm, Cn with the
    damping derivatives; the cg-shift terms use CZ and CY after their damping terms).

    Args:
        params: the aircraft.
        alpha, beta: angle of attack and sideslip of the air-relative velocity (rad).
        airspeed: true airspeed (m/s), for the damping terms.
        rates: (p, q, r) body rates (rad/s).
        surfaces: (elevator, aileron, rudder) deflections (rad).
    """
    aero = params.aero
    el, ail, rdr = surfaces
    p, q, r = rates
    ca = aero.cx.row_axis.cell(alpha)
    # tables sharing both axes are read in one lookup each
    cx_t, cm_t = _tables.stack(aero.cx, aero.cm).columns_at(ca, aero.cx.col_axis.cell(el))
    cl_t, cn_t = _tables.stack(aero.cl, aero.cn).columns_at(ca, aero.cl.col_axis.cell(beta))
    dlda, dldr, dnda, dndr = _tables.stack(aero.dlda, aero.dldr, aero.dnda, aero.dndr).columns_at(ca, aero.dlda.col_axis.cell(beta))
    by_alpha = Table1D(jnp.concatenate([aero.cz.values[:, None], aero.damping.values], axis=1), aero.cz.axis)
    cz_t, cxq, cyr, cyp, czq, clr, clp, cmq, cnr, cnp = by_alpha.columns_at(ca)
    dail = ail / AILERON_FULL
    drdr = rdr / RUDDER_FULL
    cq = safe_divide(params.chord * q, 2.0 * airspeed)
    b2v = safe_divide(params.span, 2.0 * airspeed)
    dxcg = params.xcg_ref - params.xcg

    cx = cx_t + cq * cxq
    cy = aero.cy_beta * beta + aero.cy_aileron * dail + aero.cy_rudder * drdr + b2v * (cyr * r + cyp * p)
    cz = cz_t * (1.0 - (CZ_BETA_SCALE * beta) ** 2) + aero.cz_elevator * (el / ELEVATOR_CZ_FULL) + cq * czq
    cl = cl_t + dlda * dail + dldr * drdr + b2v * (clr * r + clp * p)
    cm = cm_t + cq * cmq + cz * dxcg
    cn = cn_t + dnda * dail + dndr * drdr + b2v * (cnr * r + cnp * p) - cy * dxcg * params.chord / params.span
    return Coefficients(cx, cy, cz, cl, cm, cn)


def _weak(leaf) -> bool:
    """A Python number or a weakly typed array: it takes the params' dtype in arithmetic."""
    return isinstance(leaf, (int, float)) or bool(getattr(leaf, "weak_type", False))


def check_inputs(params: F16Params, state: State, controls: Controls | None = None) -> None:
    """``TypeError`` / ``ValueError`` naming the argument unless ``params``, ``state`` and
    ``controls`` are the model's types with floating scalar fields of the params' dtype (trace
    time: free under ``jit``)."""
    if not isinstance(params, F16Params):
        raise TypeError(f"params must be jaxflight.f16.F16Params (from f16.default_params()), got {type(params).__name__}")
    dtype = jnp.result_type(params.mass)
    for arg, obj, cls in (("state", state, State), ("controls", controls, Controls)):
        if obj is None and arg == "controls":
            continue
        if not isinstance(obj, cls):
            raise TypeError(f"{arg} must be jaxflight.f16.{cls.__name__}, got {type(obj).__name__}")
        for name, leaf in obj.__dict__.items():
            shape = jnp.shape(leaf)
            if shape != ():
                raise ValueError(
                    f"{arg}.{name} must be a scalar for one aircraft, got shape {shape}; "
                    "batch aircraft with jax.vmap"
                )
            leaf_dtype = jnp.result_type(leaf)
            if not jnp.issubdtype(leaf_dtype, jnp.floating):
                raise TypeError(f"{arg}.{name} must be a floating-point value, got dtype {leaf_dtype}")
            if arg == "state" and leaf_dtype != dtype and not _weak(leaf):
                raise TypeError(
                    f"state.{name} is {leaf_dtype} but the params are {dtype}: give both in one dtype "
                    f"(f16.default_params({leaf_dtype.name}) or cast the state)"
                )
    if controls is not None:
        check_control_range(controls)


def check_control_range(controls: Controls) -> None:
    """``ValueError`` if a concrete throttle (a scalar or per-step values) is outside 0-1; traced
    throttles beyond it are held at the lever's stops by the model."""
    throttle = concrete(controls.throttle)
    if throttle is not None and throttle.dtype.kind == "f" and not np.all((throttle >= 0.0) & (throttle <= 1.0)):
        worst = float(np.ravel(throttle)[np.argmax(np.abs(np.ravel(throttle) - 0.5))])
        raise ValueError(
            f"controls.throttle = {worst:g} is outside the throttle's range 0-1 (0.77 is military power, 1 full "
            "afterburner); traced throttles beyond it are held at the lever's stops"
        )


def check_lags_stable(params: F16Params, dt: float) -> None:
    """``ValueError`` if the actuators' first-order lag (``Actuators.bandwidth``, 1/s) is too fast
    for RK4 at step ``dt`` (s): its mode -bandwidth would grow instead of decay (traced params
    are not checked; actuators disabled have no lag)."""
    if not params.actuators.enabled:
        return
    bandwidth = concrete(params.actuators.bandwidth)
    if bandwidth is not None and dt * float(bandwidth) > RK4_REAL_LIMIT:
        raise ValueError(
            f"dt = {dt:g} s is too long for the actuators' lag (bandwidth {float(bandwidth):g} 1/s): RK4 integrates it "
            f"stably only for dt <= {RK4_REAL_LIMIT / float(bandwidth):.4g} s"
        )


def _aux(params: F16Params, state: State, surfaces, wind: Wind, t, rotation: Euler321 | None) -> Aux:
    rot = Euler321.of(state.phi, state.theta, state.psi) if rotation is None else rotation
    air = _air_data(params.atmosphere, (state.u, state.v, state.w), rot.to_frame(*wind_at(wind, t, state)), state.h)
    if params.actuators.enabled:
        surfaces = (state.elevator, state.aileron, state.rudder)
    c = coefficients(params, air.alpha, air.beta, air.airspeed, (state.p, state.q, state.r), surfaces)
    qs = air.dynamic_pressure * params.wing_area
    levels = _engine.thrust_levels(params.engine, state.h, air.mach)
    return Aux(
        rotation=rot, air=air, surfaces=tuple(surfaces), force=(qs * c.cx, qs * c.cy, qs * c.cz),
        moment=(qs * params.span * c.cl, qs * params.chord * c.cm, qs * params.span * c.cn),
        thrust=_engine.thrust_at(levels, state.power), thrust_levels=levels,
    )  # fmt: skip


def _rates(params: F16Params, state: State, controls: Controls, aux: Aux) -> State:
    rot = aux.rotation
    (fx, fy, fz), (mx, my, mz), thrust = aux.force, aux.moment, aux.thrust
    u, v, w, p, q, r = state.u, state.v, state.w, state.p, state.q, state.r
    g, m = params.g, params.mass
    sphi, cphi, sth, cth = rot.sin_phi, rot.cos_phi, rot.sin_theta, rot.cos_theta

    # Eqs. (1)-(3): inertial velocity in rotating body axes.
    u_dot = r * v - q * w - g * sth + (fx + thrust) / m
    v_dot = p * w - r * u + g * cth * sphi + fy / m
    w_dot = q * u - p * v + g * cth * cphi + fz / m

    # Eqs. (7)-(9) with the engine's angular momentum, solved for the rates.
    c, hx = params.inertia, params.engine_momentum
    p_dot = (c.c2 * p + c.c1 * r + c.c4 * hx) * q + c.c3 * mx + c.c4 * mz
    q_dot = (c.c5 * p - c.c7 * hx) * r + c.c6 * (r * r - p * p) + c.c7 * my
    r_dot = (c.c8 * p - c.c2 * r + c.c9 * hx) * q + c.c4 * mx + c.c9 * mz

    # Eqs. (10)-(12).
    turn = q * sphi + r * cphi
    phi_dot = p + turn * safe_divide(sth, cth)
    theta_dot = q * cphi - r * sphi
    psi_dot = safe_divide(turn, cth)

    # Eqs. (4)-(6).
    n_dot, e_dot, d_dot = rot.to_ned(u, v, w)

    throttle = clamp(controls.throttle, 0.0, 1.0)  # the lever's stops
    power_dot = _engine.power_rate(state.power, _engine.commanded_power(throttle))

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

    # materialised so that XLA does not copy this whole computation into each
    # consumer when RK4 chains four evaluations (compile time and speed)
    return State(*materialize(
        u_dot, v_dot, w_dot, p_dot, q_dot, r_dot, phi_dot, theta_dot, psi_dot,
        n_dot, e_dot, -d_dot, power_dot, el_dot, ail_dot, rdr_dot,
    ))  # fmt: skip


def _time(t, state: State):
    return jnp.asarray(t, jnp.result_type(state.u))


def loads(params: F16Params, state: State, surfaces, wind: Wind | None = None, t=0.0, *, rotation: Euler321 | None = None) -> Aux:
    """The first half of :func:`vector_field`: attitude, air data, aerodynamic loads and thrust,
    everything the throttle does not change (a closed loop forms its thrust command from them).

    Args:
        params, state: the aircraft and its state.
        surfaces: (elevator, aileron, rudder) commands (rad), the deflections in effect when the
            actuators are disabled; with actuators the state's deflections act instead.
        wind: a :class:`~jaxflight.Wind` (default calm); t: time (s).
        rotation: the state's attitude, if the caller has it already.
    """
    wind = check_wind(wind)
    check_inputs(params, state)
    return _aux(params, state, surfaces, wind, _time(t, state), rotation)


def rates(params: F16Params, state: State, controls: Controls, aux: Aux) -> State:
    """The second half of :func:`vector_field`: the state's rates from ``aux`` (:func:`loads`) and
    the controls (throttle 0-1 through the engine's gearing and power lag; surface commands, rad,
    through the actuators)."""
    check_inputs(params, state, controls)
    return _rates(params, state, controls, aux)


def vector_field(params: F16Params, state: State, controls: Controls, wind: Wind | None = None, t=0.0) -> tuple[State, Aux]:
    """The time derivative of the state and what it was computed from.

    Pure: works under ``jit``, ``vmap`` and ``grad``. For one aircraft (scalar fields); batch
    with ``jax.vmap``.

    Args:
        params: the aircraft (:func:`~jaxflight.f16.default_params`).
        state: current state.
        controls: throttle (0-1) and surface commands (rad).
        wind: a :class:`~jaxflight.Wind` (default: calm).
        t: time (s), for time-varying winds.

    Returns:
        ``(dstate, aux)``: a :class:`State` of rates (SI per s) and the :class:`Aux`.
    """
    wind = check_wind(wind)
    check_inputs(params, state, controls)
    aux = _aux(params, state, (controls.elevator, controls.aileron, controls.rudder), wind, _time(t, state), None)
    return _rates(params, state, controls, aux), aux


def derivatives(params: F16Params, state: State, controls: Controls, wind: Wind | None = None, t=0.0) -> State:
    """The rates of :func:`vector_field` alone (a :class:`State` of rates, SI per s)."""
    return vector_field(params, state, controls, wind, t)[0]


step = model_step(vector_field, check_inputs)
step.__doc__ = """``step(params, state, inputs, dt, wind=None, t=0.0) -> State``: one classical RK4 step of
``dt`` (s; may be traced) from ``state`` at time ``t`` (s), the :class:`Controls` ``inputs`` held
over the step. Pure: put it in your own ``lax.scan``, ``jit``, ``vmap``, ``grad``."""


def air_data(params: F16Params, state: State, wind: Wind | None = None, t=0.0) -> AirData:
    """Air-relative airspeed, alpha, beta, Mach and dynamic pressure (:class:`~jaxflight.air.AirData`)."""
    wind = check_wind(wind)
    check_inputs(params, state)
    rot = Euler321.of(state.phi, state.theta, state.psi)
    return _air_data(params.atmosphere, (state.u, state.v, state.w), rot.to_frame(*wind_at(wind, _time(t, state), state)), state.h)


def outputs(params: F16Params, state: State, controls: Controls, wind: Wind | None = None, t=0.0) -> Outputs:
    """Air data, forces and load factors for one state (see :class:`Outputs`)."""
    dstate, aux = vector_field(params, state, controls, wind, t)
    rot, air, force = aux.rotation, aux.air, aux.force
    vn, ve, vd = rot.to_ned(state.u, state.v, state.w)
    path = path_angles((state.u, state.v, state.w), rot.to_ned)
    g, m = params.g, params.mass
    normal = path.body.body_to_wind(force[0] + aux.thrust, force[1], force[2])[2]
    az = force[2] / m - params.sensor_offset * dstate.q
    ay = force[1] / m + params.sensor_offset * dstate.r
    return Outputs(
        airspeed=air.airspeed, alpha=air.alpha, beta=air.beta, mach=air.mach, dynamic_pressure=air.dynamic_pressure,
        speed=path.speed, gamma=path.gamma, track=path.psi, ground_velocity=jnp.stack([vn, ve, vd]), thrust=aux.thrust,
        force_body=jnp.stack(force), moment_body=jnp.stack(aux.moment), load_factor=-normal / (m * g),
        body_load_factor=-force[2] / (m * g), nz_sensor=-az / g - 1.0, ny_sensor=ay / g, surfaces=jnp.stack(aux.surfaces),
        drag=-WindToBody.of(air.alpha, air.beta).body_to_wind(*force)[0],
    )  # fmt: skip


def envelope_status(params: F16Params, state: State, wind: Wind | None = None, t=0.0) -> jnp.ndarray:
    """``Status.LEFT_ENVELOPE`` outside the tables and atmosphere, else ``OK``.

    The envelope: alpha and beta within the aerodynamic tables' breakpoints, and the shared limits
    of :func:`jaxflight.envelope.inside` (altitude 0 to 15,240 m and the atmosphere's top, Mach up
    to 1.0, airspeed at least :data:`MIN_AIRSPEED`). :func:`envelope_limit` says which.
    """
    return jnp.where(_envelope.all_within(_envelope_checks(params, state, wind, t)), Status.OK, Status.LEFT_ENVELOPE).astype(jnp.int32)


def envelope_limit(params: F16Params, state: State, wind: Wind | None = None, t=0.0) -> jnp.ndarray:
    """Which limit of the envelope ``state`` is beyond: an int32 code, 0 inside, else 1 + its index in
    :data:`jaxflight.envelope.LIMITS` (the first in that order; ``envelope.describe_limit`` names it)."""
    return _envelope.first_limit(_envelope_checks(params, state, wind, t))


def _envelope_checks(params: F16Params, state: State, wind, t) -> dict:
    air = air_data(params, state, wind, t)
    checks = _envelope.shared_checks(params.engine, params.atmosphere, state.h, air.mach, air.airspeed)
    checks["alpha"] = _envelope.within(air.alpha, params.aero.cx.row_axis)
    checks["beta"] = _envelope.within(air.beta, params.aero.cl.col_axis)
    return checks


def flight_path_at(params: F16Params, state: State, wind: Wind | None = None, t=0.0) -> FlightPath:
    """The :class:`~jaxflight.FlightPath` of one state at time ``t`` (s): the point-mass model's
    quantities (inertial V, gamma, psi; alpha, beta of the inertial velocity; the bank angle of the
    wind axes, not the Euler roll angle; thrust; airspeed, alpha_eff, beta_eff)."""
    wind = check_wind(wind)
    check_inputs(params, state)
    rot = Euler321.of(state.phi, state.theta, state.psi)
    path = path_angles((state.u, state.v, state.w), rot.to_ned)
    air = _air_data(params.atmosphere, (state.u, state.v, state.w), rot.to_frame(*wind_at(wind, _time(t, state), state)), state.h)
    return FlightPath(
        V=path.speed, gamma=path.gamma, psi=path.psi, x=state.x, y=state.y, h=state.h, alpha=path.alpha, beta=path.beta,
        phi=path.phi, thrust=_engine.thrust(params.engine, state.power, state.h, air.mach), airspeed=air.airspeed,
        alpha_eff=air.alpha, beta_eff=air.beta,
    )  # fmt: skip
