"""The calibration's inputs: the "wind-tunnel" initial guess and the rigid-body training data.

The paper's step 1 (Sec. II) estimates the point-mass tables from the
rigid body's wind-tunnel data and the time constants from its responses.
Here that is :func:`wind_tunnel_params`: the F-16's static coefficients
C_X, C_Y, C_Z (no rates, aileron and rudder neutral, the elevator at its
trim deflection for the flight condition) at every (alpha, beta) breakpoint,
rotated to C_L, C_D, C_C by Eqs. (36)-(38); and tau_alpha, tau_beta, tau_phi
fitted to the rigid body's closed-loop step responses (:func:`step_taus`).
Beyond the paper the point-mass model has a pitch-rate lift derivative
(``point_mass.Params.cl_q``); being a rate term, its static guess is 0. With
a second-order bank response (``point_mass.Params.tau_phi_rate``, the
default of ``jaxflight calibrate``) tau_phi and tau_phi_rate are fitted to
the bank step together (:func:`fit_second_order_lag`).

The training data (:func:`training_data`) are closed-loop rigid-body rollouts
under a designed set of commands (:func:`design`): coordinated turns at
several bank angles, alpha steps, sideslip steps, flat turns and banked
sideslips, flown in one ``vmap``ped call. The paper's maneuvers 1-3 are not
among them (they are the held-out validation).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import f16
from jaxflight import point_mass as pm
from jaxflight._pytree import stack
from jaxflight._tables import Axis, Table2D
from jaxflight.autopilot import Gains, default_gains, fly_rigid_body, schedule

DURATION = 20.0
"""s: length of each training rollout."""
DT = 0.01
"""s: RK4 step of the training rollouts and of the fit (the maneuvers' step)."""
STEP_TIME = 1.0
"""s: when the first command step of each design member happens."""
TAU_FIT_SPAN = 4.0
"""s after a step over which the first-order lag is fitted to the response."""
BANK_RESPONSES = ("second", "first")
"""The point-mass bank responses a calibration can fit: ``"second"`` (the bank rate lags the
first-order law's by ``Params.tau_phi_rate``; the default) or ``"first"`` (the paper's Eq. 35)."""


def check_bank_response(value: str) -> str:
    """``value`` if it is one of :data:`BANK_RESPONSES`, else ``ValueError``."""
    if value not in BANK_RESPONSES:
        raise ValueError(f"bank_response must be one of {', '.join(BANK_RESPONSES)}, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class Member:
    """One training rollout: its name, kind and piecewise-constant commands.

    Attributes:
        name: short label.
        coordinated: True where the sideslip command is 0 throughout (the
            paper's first stage, coordinated turns).
        channels: ``schedule`` channels: alpha (rad), beta (rad), phi (rad),
            each a number or ``[(t_s, value), ...]``.
    """

    name: str
    coordinated: bool
    channels: dict


def design(trim_alpha: float) -> tuple[Member, ...]:
    """The training commands around a trim angle of attack ``trim_alpha`` (rad).

    Coordinated turns command alpha = trim_alpha / cos(phi) (the load factor of a
    level turn, with lift taken proportional to alpha: a rough guess; the
    turns need not be level). Angles below in degrees for reading, converted.
    """
    d = math.radians
    a0 = float(trim_alpha)

    def turn(phi_deg):
        return a0 / math.cos(d(phi_deg))

    t1 = STEP_TIME
    members = [
        Member("turn_30", True, dict(alpha=[(0.0, a0), (t1, turn(30))], phi=[(0.0, 0.0), (t1, d(30))])),
        Member("turn_-45", True, dict(alpha=[(0.0, a0), (t1, turn(45))], phi=[(0.0, 0.0), (t1, d(-45))])),
        Member("turn_60", True, dict(alpha=[(0.0, a0), (t1, turn(60))], phi=[(0.0, 0.0), (t1, d(60))])),
        Member("turn_reversal_45", True, dict(
            alpha=[(0.0, a0), (t1, turn(45)), (15.0, a0)],
            phi=[(0.0, 0.0), (t1, d(45)), (8.0, d(-45)), (15.0, 0.0)])),
        Member("alpha_steps", True, dict(
            alpha=[(0.0, a0), (t1, a0 + d(2)), (6.0, a0 + d(5)), (9.0, a0), (13.0, a0 - d(2)), (17.0, a0)])),
        Member("alpha_steps_banked", True, dict(
            alpha=[(0.0, a0), (t1, a0 + d(3)), (7.0, a0 + d(6)), (10.0, a0 - d(1)), (15.0, a0)],
            phi=[(0.0, 0.0), (t1, d(-30))])),
        Member("sideslip_2.5", False, dict(alpha=a0, beta=[(0.0, 0.0), (t1, d(2.5)), (7.0, d(-2.5)), (13.0, d(5))])),
        Member("sideslip_5", False, dict(alpha=a0, beta=[(0.0, 0.0), (t1, d(-5)), (8.0, d(5)), (15.0, d(-7.5))])),
        Member("flat_turn_7.5", False, dict(alpha=a0, beta=[(0.0, 0.0), (t1, d(7.5)), (10.0, d(-7.5))])),
        Member("sideslip_banked", False, dict(alpha=[(0.0, a0), (t1, turn(30))], beta=[(0.0, 0.0), (t1, d(5))],
                                              phi=[(0.0, 0.0), (t1, d(30))])),
        Member("sideslip_alpha", False, dict(alpha=[(0.0, a0), (t1, a0 + d(3)), (10.0, a0 + d(1))],
                                             beta=[(0.0, 0.0), (t1, d(-5)), (10.0, d(2.5))])),
        Member("sideslip_banked_left", False, dict(alpha=[(0.0, a0), (t1, turn(30))], beta=[(0.0, 0.0), (t1, d(-2.5)), (10.0, d(-7.5))],
                                                   phi=[(0.0, 0.0), (t1, d(-30))])),
    ]  # fmt: skip
    return tuple(members)


TAU_STEPS = {"alpha": ("alpha_steps", "alpha"), "beta": ("sideslip_2.5", "beta"), "phi": ("turn_30", "phi")}
"""For each time constant: the design member whose first step (at STEP_TIME) it is fitted to, and the response."""


@dataclasses.dataclass(frozen=True)
class TrainingData:
    """Closed-loop rigid-body rollouts at one flight condition (NumPy, SI).

    Attributes:
        altitude, airspeed: the trim condition (m, m/s).
        names: the design members' names; ``coordinated`` their stage-1 flags.
        time: (n_saved,) s.
        path: dict of (members, n_saved) arrays: V (m/s), gamma, psi, alpha,
            beta, phi (rad), x, y, h (m), power (percent) of the rigid body.
        commands: dict of (members, n_saved) arrays: alpha, beta, phi (rad),
            thrust (N) that its autopilot was given (after the speed law).
        status: (members,) int Status codes of the rollouts.
    """

    altitude: float
    airspeed: float
    names: tuple[str, ...]
    coordinated: np.ndarray
    time: np.ndarray
    path: dict
    commands: dict
    status: np.ndarray


def rigid_body_trim(altitude: float, airspeed: float, rb_params=None) -> f16.TrimResult:
    """The rigid body trimmed level at ``altitude`` (m), ``airspeed`` (m/s); ``ValueError`` if it does not trim."""
    from jaxflight.status import Status, describe

    rb_params = f16.default_params(jnp.float64) if rb_params is None else rb_params
    result = f16.trim(rb_params, airspeed, altitude)
    if int(result.status) != Status.OK:
        raise ValueError(f"the rigid body does not trim at {altitude:g} m, {airspeed:g} m/s: {describe(result.status)}")
    return result


def training_data(altitude: float, airspeed: float, *, gains: Gains | None = None, duration: float = DURATION,
                  members: tuple[Member, ...] | None = None) -> TrainingData:  # fmt: skip
    """Fly the rigid body (float64) from its level trim through every design member, in one vmapped call.

    Args:
        altitude, airspeed: the flight condition (m, m/s).
        gains: autopilot gains (default the shipped ones).
        duration: length of each rollout (s).
        members: the design (default :func:`design` at the trim alpha).
    """
    rb_params = f16.default_params(jnp.float64)
    trim = rigid_body_trim(altitude, airspeed, rb_params)
    alpha0 = float(f16.air_data(rb_params, trim.state).alpha)
    members = design(alpha0) if members is None else members
    gains = (default_gains() if gains is None else gains).astype(jnp.float64)
    scheds = stack([schedule(duration, DT, speed=airspeed, **m.channels) for m in members])
    run = jax.jit(jax.vmap(lambda s: fly_rigid_body(rb_params, gains, trim.state, s, dt=DT)))
    result = jax.tree.map(np.asarray, run(scheds))
    p, c = result.path, result.commands
    path = {k: getattr(p, k) for k in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi")}
    path["power"] = result.trajectory.state.aircraft.power
    return TrainingData(
        altitude=float(altitude), airspeed=float(airspeed), names=tuple(m.name for m in members),
        coordinated=np.asarray([m.coordinated for m in members]), time=np.asarray(result.time[0]),
        path=path, commands={k: getattr(c, k) for k in ("alpha", "beta", "phi", "thrust")}, status=result.status,
    )  # fmt: skip


def _after_step(t, y, t_step: float, span: float, who: str):
    """(times since the step, change since the step) over ``span`` s after ``t_step`` (s);
    ``ValueError`` naming ``who`` if the response does not move."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    inside = (t >= t_step - 1e-9) & (t <= t_step + span + 1e-9)
    ti, dy = t[inside] - t_step, y[inside] - y[inside][0]
    if np.max(np.abs(dy)) < 1e-9:
        raise ValueError(f"{who}: the response does not move after the step")
    return ti, dy


def _step_fit_cost(basis: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Per row of ``basis`` (unit step responses at the sample times), the squared residual of ``dy``
    against that response times its linear least-squares amplitude."""
    amplitude = basis @ dy / np.sum(basis**2, axis=1)
    return np.sum((dy[None, :] - amplitude[:, None] * basis) ** 2, axis=1)


def fit_lag(t: np.ndarray, y: np.ndarray, t_step: float, span: float = TAU_FIT_SPAN) -> float:
    """The time constant (s) of the first-order lag y0 + A (1 - exp(-(t - t_step)/tau)) that fits
    ``y`` best (least squares in tau and the amplitude A) over ``span`` s after the step at
    ``t_step`` (s), y0 the value at the step. tau is searched on a geometric grid from 0.02 to 5 s
    (0.3 % apart); for each, A is the linear least-squares amplitude."""
    ti, dy = _after_step(t, y, t_step, span, "fit_lag")
    taus = np.geomspace(0.02, 5.0, 2000)
    return float(taus[int(np.argmin(_step_fit_cost(pm.step_response(ti[None, :], taus[:, None]), dy)))])


def fit_second_order_lag(t: np.ndarray, y: np.ndarray, t_step: float, span: float = TAU_FIT_SPAN) -> tuple[float, float]:
    """(tau, tau_rate) (s) of the second-order response y0 + A step(t - t_step) (:func:`jaxflight.point_mass.step_response`)
    that fits ``y`` best (least squares in the time constants and the amplitude A) over ``span`` s
    after the step at ``t_step`` (s), y0 the value at the step: a geometric grid (tau 0.05-3 s,
    tau_rate 0.005-1.5 s, 1.7 % and 2.4 % apart), then one finer grid around its best point."""
    ti, dy = _after_step(t, y, t_step, span, "fit_second_order_lag")

    def best(taus, rates):
        cost = np.stack([_step_fit_cost(pm.step_response(ti[None, :], taus[:, None], r), dy) for r in rates], axis=1)
        i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
        return float(taus[i]), float(rates[j])

    taus, rates = np.geomspace(0.05, 3.0, 240), np.geomspace(0.005, 1.5, 240)
    tau, rate = best(taus, rates)
    if tau in (taus[0], taus[-1]) or rate in (rates[0], rates[-1]):
        raise ValueError(f"fit_second_order_lag: the best fit lies on the edge of the searched time constants "
                         f"(tau {tau:.3g} s in 0.05-3 s, tau_rate {rate:.3g} s in 0.005-1.5 s): the response is not a "
                         "second-order step response")  # fmt: skip
    return best(np.geomspace(tau / 1.02, tau * 1.02, 41), np.geomspace(rate / 1.03, rate * 1.03, 41))


def step_taus(data: TrainingData, bank_response: str = "second") -> dict[str, float]:
    """tau_alpha, tau_beta, tau_phi (s) from the rigid body's first command steps in ``data``: first-order
    lags (:func:`fit_lag`), and with ``bank_response="second"`` (the default, as
    :class:`~jaxflight.calibrate.FitOptions`'s) tau_phi and ``phi_rate`` (tau_phi_rate, s) of a
    second-order bank response (:func:`fit_second_order_lag`); ``"first"``: tau_phi of a first-order lag."""
    check_bank_response(bank_response)
    out = {}
    for name, (member, field) in TAU_STEPS.items():
        if member not in data.names:
            raise ValueError(f"step_taus: the training data lack the design member {member!r} ({name} step)")
        k = data.names.index(member)
        if name == "phi" and bank_response == "second":
            out["phi"], out["phi_rate"] = fit_second_order_lag(data.time, data.path[field][k], STEP_TIME)
        else:
            out[name] = fit_lag(data.time, data.path[field][k], STEP_TIME)
    return out


def _coefficients(rb_params, alpha, beta, elevator, q, altitude: float, airspeed: float):
    """The rigid body's body-axis (C_X, C_Y, C_Z) and C_m at (alpha, beta) (rad), the elevator (rad)
    and the pitch rate ``q`` (rad/s), no other rates, aileron and rudder neutral, from its own
    coefficient build-up (:func:`jaxflight.f16.coefficients`; the condition, m and m/s, sets the
    airspeed of the damping terms; Mach does not enter the F-16's tables)."""
    del altitude
    dtype = jnp.result_type(rb_params.mass)
    z = jnp.zeros((), dtype)
    c = f16.coefficients(rb_params, alpha, beta, z + airspeed, (z, z + q, z), (z + elevator, z, z))
    return jnp.stack([c.cx, c.cy, c.cz]), c.cm


def static_coefficients(rb_params, elevator: float, altitude: float, airspeed: float, alpha: np.ndarray,
                        beta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The rigid body's static body-axis C_X, C_Y, C_Z at (alpha, beta) (rad, arrays of one shape):
    no body rates, aileron and rudder neutral, the elevator at ``elevator`` (rad), at the
    condition (m, m/s) that sets Mach (the F-16 tables do not depend on it)."""
    def one(a, b):
        return _coefficients(rb_params, a, b, elevator, 0.0, altitude, airspeed)[0]

    shape = np.shape(alpha)
    c = jax.vmap(one)(jnp.asarray(np.ravel(alpha), jnp.float64), jnp.asarray(np.ravel(beta), jnp.float64))
    c = np.asarray(c)
    return c[:, 0].reshape(shape), c[:, 1].reshape(shape), c[:, 2].reshape(shape)


def tables_params(cl, cd, cc, alpha_bp, beta_bp, taus: dict[str, float], cl_q: float | None = None) -> pm.Params:
    """Point-mass params (float64) with these C_L, C_D, C_C arrays over the breakpoints (rad),
    time constants (s, keys alpha, beta, phi, and phi_rate for a second-order bank response) and
    pitch-rate lift derivative ``cl_q`` (None: none); everything else from
    :func:`point_mass.default_params`."""
    base = pm.default_params(jnp.float64, tables="wind")
    ax, bx = Axis(tuple(float(a) for a in alpha_bp), "alpha_eff"), Axis(tuple(float(b) for b in beta_bp), "beta_eff")
    table = lambda v: Table2D(values=jnp.asarray(v, jnp.float64), row_axis=ax, col_axis=bx)  # noqa: E731
    return base.replace(
        cl=table(cl), cd=table(cd), cc=table(cc), tau_alpha=jnp.asarray(taus["alpha"], jnp.float64),
        tau_beta=jnp.asarray(taus["beta"], jnp.float64), tau_phi=jnp.asarray(taus["phi"], jnp.float64),
        cl_q=None if cl_q is None else jnp.asarray(cl_q, jnp.float64),
        tau_phi_rate=None if taus.get("phi_rate") is None else jnp.asarray(taus["phi_rate"], jnp.float64),
    ).check()  # fmt: skip


def pitch_rate_lift(rb_params, alpha: float, elevator: float) -> float:
    """The rigid body's lift per unit nondimensional pitch rate chord q / (2 V) at ``alpha`` and
    ``elevator`` (rad), with the elevator moved to balance the pitch-damping moment:
    CL_q - CL_de Cm_q / Cm_de, the derivatives of its own coefficient build-up (lift = C_X sin
    alpha - C_Z cos alpha; C_m with every term of the book's, the cg shift included)."""
    airspeed = 100.0  # m/s; the result is per unit chord q / (2 V), which does not depend on it
    a = jnp.asarray(alpha, jnp.float64)

    def lift_and_moment(x):  # x = (chord q / (2 V), elevator)
        force, cm = _coefficients(rb_params, a, jnp.zeros((), jnp.float64), x[1], x[0] * 2.0 * airspeed / rb_params.chord, 0.0, airspeed)
        return jnp.stack([force[0] * jnp.sin(a) - force[2] * jnp.cos(a), cm])

    (cl_q, cl_de), (cm_q, cm_de) = np.asarray(jax.jacfwd(lift_and_moment)(jnp.asarray([0.0, elevator], jnp.float64)))
    return float(cl_q - cl_de * cm_q / cm_de)


def rigid_body_cl_q(altitude: float, airspeed: float) -> float:
    """:func:`pitch_rate_lift` of the F-16 at its level trim at ``altitude`` (m), ``airspeed`` (m/s)."""
    rb_params = f16.default_params(jnp.float64)
    trim = rigid_body_trim(altitude, airspeed, rb_params)
    return pitch_rate_lift(rb_params, float(f16.air_data(rb_params, trim.state).alpha), float(trim.state.elevator))


def wind_tunnel_params(altitude: float, airspeed: float, taus: dict[str, float]) -> pm.Params:
    """The paper's step 1: the F-16's static coefficients at its trim elevator for the condition
    (m, m/s), over Table 1's alpha and beta breakpoints, rotated to C_L, C_D, C_C (Eqs. 36-38), with
    the time constants ``taus`` (s; from :func:`step_taus`; with a ``phi_rate`` key, a second-order
    bank response) and, beyond the paper, a pitch-rate
    lift derivative ``cl_q`` of 0: static coefficients have no rates, so the fit finds it from the
    trajectories (:func:`pitch_rate_lift` gives the rigid body's own, to compare with)."""
    rb_params = f16.default_params(jnp.float64)
    trim = rigid_body_trim(altitude, airspeed, rb_params)
    table = pm.paper_table1()
    a, b = np.meshgrid(table["alpha"], table["beta"], indexing="ij")
    cx, cy, cz = static_coefficients(rb_params, float(trim.state.elevator), altitude, airspeed, a, b)
    cl, cd, cc = pm.body_to_wind_coefficients(cx, cy, cz, a, b)
    return tables_params(cl, cd, cc, table["alpha"], table["beta"], taus, cl_q=0.0)
