"""Flying an optimal point-mass schedule on the rigid-body F-16 with the autopilots.

The optimum of an F-16 problem (:func:`jaxflight.optimize.problems.f16_heading_reversal`,
:func:`~jaxflight.optimize.problems.f16_min_time_climb`) is a schedule of the point-mass model's
alpha and bank commands, coordinated, at full afterburner. :func:`fly_rigid_body` gives the same
schedule to the rigid-body F-16 under the autopilots of the comparison study
(:func:`jaxflight.autopilot.rigid_body_vector_field`: alpha, zero-sideslip and bank loops,
throttle 1), from its own trim at the problem's initial condition, and measures how far it flies
from the optimal path.

Flown on its commands alone, a path drifts: open loop in position, a small difference in lift
(at 300 m/s, 0.004 rad of alpha is 0.2 g) integrates into hundreds of metres. So by default an
outer loop follows the optimal path (:class:`PathGuidance`). It follows the path, not the
clock: both models fly at full afterburner, so a rigid body with more drag than the point mass
falls behind, and nothing can make it catch up. A path parameter sigma (s, the optimal path's
own time) tracks the point of the path beside the aircraft,

    dsigma/dt = (v . u_ref(sigma) - k_sigma (p_ref(sigma) - p) . u_ref(sigma)) / V_ref(sigma),

the commands are the optimal schedule's at sigma (the feed-forward), and the position and
velocity-direction errors across the path ask for an acceleration,

    a_c = omega^2 e_perp + 2 zeta omega (|v| u_ref - v)_perp                    (m/s^2),

which is turned into corrections of the two commands: along the lift, alpha_c += m a_lift /
(q S C_L_alpha); across it, phi_c += a_side / (the optimal path's lift per unit mass, signed:
a push-over's negative lift moves the aircraft the other way, and near zero lift a bank does
nothing, so there the correction fades out). The
flight ends where sigma reaches the horizon; how much later than the optimal horizon is the
rigid body's lag (:attr:`RigidBodyFlight.lag`), and its distances from the path are taken at the
matched points (sigma(t), not t).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight.frames import Euler321, body_euler_angles, path_angles

LIFT_SLOPE = 3.6
"""1/rad: the rigid-body F-16's dC_L/dalpha at zero surface deflections from -2 to 15 deg of
alpha (the Stevens & Lewis tables: C_L 0.100 at 0 deg, 1.041 at 15 deg), the guidance's
conversion of a lift acceleration into alpha."""

MAX_FLIGHT_DT = 0.02
"""The longest RK4 step (s) of the rigid body's flight: the autopilots' inner loops need 0.02 s,
whatever step the point mass's transcription took."""

MAX_LAG = 0.25
"""The longest a guided flight may take beyond the optimal horizon, as a fraction of it."""


@dataclasses.dataclass(frozen=True)
class PathGuidance:
    """The outer loop that makes the rigid body follow the optimal path (see the module docstring).

    Attributes:
        omega: natural frequency of the response of the error across the path (rad/s).
        zeta: its damping ratio.
        k_sigma: gain (1/s) that moves the path parameter onto the point beside the aircraft.
        max_alpha: the largest alpha correction (rad).
        max_bank: the largest bank correction (rad).
        min_lift: the lift per unit mass (m/s^2) below which the bank correction fades out
            (a_side lift / max(lift^2, min_lift^2)): near zero lift a bank moves nothing sideways.
    """

    omega: float = 0.6
    zeta: float = 0.9
    k_sigma: float = 1.0
    max_alpha: float = 0.05
    max_bank: float = 0.35
    min_lift: float = 4.9

    def __post_init__(self):
        for name in ("omega", "zeta", "k_sigma", "max_alpha", "max_bank", "min_lift"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value > 0):
                raise ValueError(f"PathGuidance.{name} must be a positive number, got {value!r}")


def _reference(solution, g: float) -> dict:
    """The optimal path at its nodes for the guidance: time (s), NED position (m), NED velocity
    (m/s), the lift acceleration (m/s^2: the specific force along the wind axes' -z, from the
    velocity's differences; negative in a push-over), the controls (rad) and the sideslip (rad,
    against the inertial velocity: 0 in calm air, the crab in a wind)."""
    t = np.asarray(solution.time, float)
    x = np.asarray(solution.states, float)
    V, gamma, psi = x[:, 0], x[:, 1], x[:, 2]
    vel = np.stack([V * np.cos(gamma) * np.cos(psi), V * np.cos(gamma) * np.sin(psi), -V * np.sin(gamma)], axis=1)
    pos = np.stack([x[:, 3], x[:, 4], -x[:, 5]], axis=1)
    force = np.gradient(vel, t, axis=0) - np.array([0.0, 0.0, g])
    phi = x[:, 8]
    up = -np.stack([np.cos(phi) * np.sin(gamma) * np.cos(psi) + np.sin(phi) * np.sin(psi),
                    np.cos(phi) * np.sin(gamma) * np.sin(psi) - np.sin(phi) * np.cos(psi),
                    np.cos(phi) * np.cos(gamma)], axis=1)  # fmt: skip  # -z of the wind axes (phi, gamma, psi), NED
    return {"time": t, "position": pos, "velocity": vel, "lift": np.sum(force * up, axis=1),
            "controls": np.asarray(solution.controls, float), "beta": x[:, 7]}  # fmt: skip


def _guided_field(params, gains, guidance: PathGuidance, reference: dict, base, wind, t, y):
    """The closed loop of :func:`jaxflight.autopilot.rigid_body_vector_field` under the guidance:
    ``((d state, d sigma), commands)`` for ``y = (ClosedLoopState, sigma)``; ``base`` is the
    schedule of scalars whose alpha and bank the guidance sets."""
    from jaxflight import autopilot, f16

    state, sigma = y
    x = state.aircraft
    # the optimal path at sigma, linear between its nodes: one search for every quantity
    nodes = reference["time"]
    sig = jnp.clip(sigma, nodes[0], nodes[-1])
    i = jnp.clip(jnp.searchsorted(nodes, sig, side="right"), 1, nodes.shape[0] - 1)
    w = (sig - nodes[i - 1]) / (nodes[i] - nodes[i - 1])
    at = lambda a: a[i - 1] + w * (a[i] - a[i - 1])  # noqa: E731
    rot = Euler321.of(x.phi, x.theta, x.psi)
    velocity = jnp.stack(rot.to_ned(x.u, x.v, x.w))
    v_ref = at(reference["velocity"])
    speed_ref = jnp.sqrt(v_ref @ v_ref)
    unit = v_ref / speed_ref
    error = at(reference["position"]) - jnp.stack([x.x, x.y, -x.h])
    along = error @ unit
    d_sigma = (velocity @ unit - guidance.k_sigma * along) / speed_ref
    rate = jnp.sqrt(velocity @ velocity) * unit - velocity
    demand = guidance.omega**2 * (error - along * unit) + 2.0 * guidance.zeta * guidance.omega * (rate - (rate @ unit) * unit)
    axes = path_angles((x.u, x.v, x.w), rot.to_ned).wind_axes
    up = -jnp.stack(axes.to_ned(0.0, 0.0, 1.0))  # the lift's direction
    side = jnp.stack(axes.to_ned(0.0, 1.0, 0.0))  # the right wing's, across the velocity
    qbar = f16.air_data(params, x, wind, t).dynamic_pressure
    d_alpha = jnp.clip(params.mass * (demand @ up) / (qbar * params.wing_area * LIFT_SLOPE), -guidance.max_alpha, guidance.max_alpha)
    # tilting the lift by a bank moves the aircraft sideways as lift x bank: the other way when the
    # lift is negative (a push-over), and not at all near zero lift, where min_lift fades it out
    lift = at(reference["lift"])
    d_bank = jnp.clip((demand @ side) * lift / jnp.maximum(lift**2, guidance.min_lift**2), -guidance.max_bank, guidance.max_bank)
    u_ref = at(reference["controls"])
    commands = base.replace(alpha=u_ref[0] + d_alpha, beta=at(reference["beta"]), phi=u_ref[1] + d_bank)
    d_state, out = autopilot.rigid_body_vector_field(params, gains, state, commands, wind, t)
    return (d_state, d_sigma), out


@functools.partial(jax.jit, static_argnames=("guidance", "n_steps"))
def _fly_guided(params, gains, initial, base, reference, wind, dt, guidance: PathGuidance, n_steps: int):
    """The guided rollout: the trajectory of ``(ClosedLoopState, sigma)``, the commands and the
    :class:`~jaxflight.FlightPath` at every step."""
    from jaxflight import f16, integrate

    field = lambda t, y: _guided_field(params, gains, guidance, reference, base, wind, t, y)  # noqa: E731
    traj = integrate.rollout(lambda t, y, _: field(t, y)[0], (initial, jnp.zeros((), dt.dtype)), lambda t, y: 0.0, dt=dt,
                             n_steps=n_steps, check=lambda t, y: f16.envelope_status(params, y[0].aircraft, wind, t))  # fmt: skip
    commands = jax.vmap(lambda y, t: field(t, y)[1])(traj.state, traj.time)
    path = jax.vmap(lambda y, t: f16.flight_path_at(params, y[0].aircraft, wind, t))(traj.state, traj.time)
    return traj, commands, path


@dataclasses.dataclass(frozen=True)
class RigidBodyFlight:
    """The rigid body flying an optimal schedule, against the optimal (point-mass) path (SI).

    Attributes:
        time: the rollout's times (s), one per RK4 step (the transcription's mean step, at most
            :data:`MAX_FLIGHT_DT`).
        rigid_body: (n, 6) V, gamma, psi, x north, y east, h of the rigid body.
        path_time: (n,) the point of the optimal path each rigid-body state is compared with,
            as the optimal path's time (s): the guidance's path parameter sigma, or ``time``
            itself without guidance.
        point_mass: (n, 6) the same of the optimal path at ``path_time``, linear between its nodes.
        horizontal_distance, vertical_distance: (n,) between the two (m).
        lag: how much longer (s) the rigid body took to the end of the optimal path than the
            optimal horizon (0 without guidance: its flight lasts the horizon).
        guided: whether the rigid body flew under the path guidance.
        terminal_names: names of the problem's terminal conditions.
        terminal_point_mass, terminal_rigid_body: the terminal conditions' residuals (SI) of the
            optimal path and of the rigid body at the horizon.
        leg_end_names: names of the problem's leg-end rows (:attr:`~jaxflight.optimize.Problem.leg_end`).
        leg_end_point_mass, leg_end_rigid_body: (n_legs, n_leg_end) those rows (held <= 0) of the
            optimal path at the end of each leg, and of the rigid body where it reaches that point
            of the path (at the last state it has, if it does not).
        peak_load_factor: the rigid body's largest load factor (g) along -z of its wind axes.
        peak_surfaces: the rigid body's largest |elevator|, |aileron|, |rudder| deflection (rad).
        status: the rigid-body rollout's status name (``ok``, or which limit it crossed).
        rigid_body_attitude: (n, 3) the rigid body's Euler angles phi, theta, psi (rad).
        point_mass_attitude: (n, 3) the body attitude of the optimal path, phi, theta, psi (rad),
            from its course, flight-path angle, bank, alpha and beta.
        drag: (n,) the rigid body's aerodynamic drag (N): its aerodynamic force (thrust excluded)
            along -x of the air-relative wind axes.
        point_mass_drag: (n,) the point-mass model's drag (N) where the rigid body flew: the
            problem's params (``data["params"]``, a schedule read at each state) at the rigid
            body's air data, altitude and engine power at each time. Beside ``drag`` it says where
            the model the optimum trusted has too little or too much drag.
        flight_path: the rigid body's :class:`~jaxflight.FlightPath` at ``time`` (NumPy; its air
            data: airspeed, alpha, beta, ...), which :attr:`point_mass_drag` was computed at.
        power: (n,) the rigid body's engine power state (percent) at ``time``.
    """

    time: np.ndarray
    rigid_body: np.ndarray
    path_time: np.ndarray
    point_mass: np.ndarray
    horizontal_distance: np.ndarray
    vertical_distance: np.ndarray
    lag: float
    guided: bool
    terminal_names: tuple[str, ...]
    terminal_point_mass: np.ndarray
    terminal_rigid_body: np.ndarray
    peak_load_factor: float
    peak_surfaces: np.ndarray
    status: str
    rigid_body_attitude: np.ndarray
    point_mass_attitude: np.ndarray
    leg_end_names: tuple[str, ...] = ()
    leg_end_point_mass: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    leg_end_rigid_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    drag: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    point_mass_drag: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    flight_path: object = None
    power: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @property
    def drag_error(self) -> dict:
        """The point mass's drag less the rigid body's along the flight (:attr:`point_mass_drag`,
        :attr:`drag`): ``mean_n`` (N), ``mean_relative`` (of the rigid body's mean drag), and the
        smallest and largest relative difference at one time (``min_relative``,
        ``max_relative``); empty where the flight has no drag recorded."""
        if self.drag.size == 0:
            return {}
        diff = self.point_mass_drag - self.drag
        relative = diff / np.maximum(np.abs(self.drag), 1e-9)
        return {"mean_n": float(np.mean(diff)), "mean_relative": float(np.mean(diff) / np.mean(self.drag)),
                "min_relative": float(np.min(relative)), "max_relative": float(np.max(relative))}  # fmt: skip

    def tracks(self) -> list:
        """Both flights as :class:`jaxflight.tacview.Track` s (rigid body blue, point mass red), for
        :func:`jaxflight.tacview.write_acmi`."""
        from jaxflight.tacview import Track

        def one(name, time, path, attitude, color):
            return Track(name, time, path[:, 3], path[:, 4], path[:, 5], *attitude.T, color=color,
                         properties={"TAS": path[:, 0]})  # fmt: skip

        # the point mass on its own clock, so that a lagging rigid body shows behind it
        ahead = np.concatenate([[True], np.diff(self.path_time) > 0])
        return [one("F-16 rigid body", self.time, self.rigid_body, self.rigid_body_attitude, "Blue"),
                one("F-16 point mass (optimal)", self.path_time[ahead], self.point_mass[ahead], self.point_mass_attitude[ahead],
                    "Red")]  # fmt: skip

    @property
    def max_horizontal_distance(self) -> float:
        return float(np.max(self.horizontal_distance))

    @property
    def max_vertical_distance(self) -> float:
        return float(np.max(self.vertical_distance))

    def summary(self) -> str:
        """A few lines: distances, terminal residuals of both, peak load factor and deflections."""
        rows = [
            f"rigid body ({self.status}): at most {self.max_horizontal_distance:.1f} m horizontally and "
            f"{self.max_vertical_distance:.1f} m vertically from the optimal path"
            + (f", at its end {self.lag:.2f} s after the optimal horizon" if self.lag else "") + "; peak load factor "
            f"{self.peak_load_factor:.2f} g; peak |elevator|, |aileron|, |rudder| "
            + ", ".join(f"{np.degrees(v):.1f}" for v in self.peak_surfaces) + " deg",
        ]  # fmt: skip
        if self.terminal_names:
            rows.append("terminal residual (point mass / rigid body): " + "; ".join(
                f"{n} {a:.3g} / {b:.3g}" for n, a, b in zip(self.terminal_names, self.terminal_point_mass, self.terminal_rigid_body)))  # fmt: skip
        if self.leg_end_names:
            worst = lambda a: ", ".join(f"{v:.3g}" for v in np.max(a, axis=1))  # noqa: E731
            rows.append(f"leg ends, largest row (<= 0 holds) per leg (point mass / rigid body): "
                        f"{worst(self.leg_end_point_mass)} / {worst(self.leg_end_rigid_body)}")  # fmt: skip
        if self.drag.size:
            e = self.drag_error
            rows.append(f"point-mass drag where the rigid body flew, less the rigid body's: mean {e['mean_n'] / 1e3:+.2f} kN "
                        f"({100 * e['mean_relative']:+.1f} % of its mean drag), {100 * e['min_relative']:+.0f} to "
                        f"{100 * e['max_relative']:+.0f} % at one time")  # fmt: skip
        return "\n".join(rows)


def fly_rigid_body(problem, solution, data: dict, *, f16_params=None, gains=None,
                   guidance: PathGuidance | None = PathGuidance()) -> RigidBodyFlight:  # fmt: skip
    """Fly ``solution`` (of an F-16 problem and its ``data``) on the rigid-body F-16.

    The rollout steps at the transcription's mean RK4 step (horizon / (intervals x substeps)), or
    at :data:`MAX_FLIGHT_DT` where that is longer (the horizon in whole steps); the
    commands are the solution's controls, linear between nodes, at the guidance's point of the
    path and corrected by it (see the module docstring), or without ``guidance`` at the time
    itself; the sideslip command is the point mass's sideslip (against the inertial velocity: 0 in
    calm air, its crab in a wind); the throttle is 1. The rigid body starts from its own trim
    (:func:`jaxflight.f16.trim`) at the initial airspeed, altitude and heading relative to the air,
    and flies in the data's wind (``data["wind"]``, if any) as the point mass did.

    Args:
        problem, solution, data: an F-16 problem, its :class:`~jaxflight.optimize.Solution` and
            the data it was solved with (:func:`~jaxflight.optimize.problems.f16_data`).
        f16_params: the rigid body (default :func:`jaxflight.f16.default_params`, float64).
        gains: autopilot gains (default :func:`jaxflight.autopilot.default_gains`).
        guidance: the outer loop on the optimal path (:class:`PathGuidance`); None flies the
            commands alone against the clock, as the comparison study does.

    A guided flight that has not reached the end of the path within :data:`MAX_LAG` of the horizon
    more ends there, with status ``behind_the_path``.
    """
    from jaxflight import autopilot, f16
    from jaxflight.optimize.problems import F16_CONTROL_NAMES, FULL_THRUST
    from jaxflight.status import Status

    if tuple(problem.control_names) != F16_CONTROL_NAMES:
        raise ValueError(f"fly_rigid_body flies the F-16 problems' controls {F16_CONTROL_NAMES}, not {tuple(problem.control_names)}")
    if guidance is not None and not isinstance(guidance, PathGuidance):
        raise TypeError(f"guidance must be a jaxflight.optimize.PathGuidance or None, got {type(guidance).__name__}")
    params = f16.default_params(jnp.float64) if f16_params is None else f16_params
    gains = autopilot.default_gains() if gains is None else gains
    wind = data.get("wind")
    x0 = np.asarray(data["initial"], float)
    # the rigid body trimmed relative to the air as the point mass was: its inertial velocity less the wind
    speed, heading = float(x0[0]), float(x0[2])
    if wind is not None:
        v = x0[0] * np.array([np.cos(x0[1]) * np.cos(x0[2]), np.cos(x0[1]) * np.sin(x0[2]), -np.sin(x0[1])])
        v = v - np.asarray(wind(jnp.asarray(0.0), jnp.asarray([x0[3], x0[4], -x0[5]])), float)
        speed, heading = float(np.linalg.norm(v)), float(np.arctan2(v[1], v[0]))
    trim = f16.trim(params, speed, float(x0[5]), heading=heading, wind=wind)
    n = max(problem.intervals * problem.substeps, int(np.ceil(solution.horizon / MAX_FLIGHT_DT)))
    dt = solution.horizon / n
    if guidance is None:
        t = np.arange(n) * dt
        u = np.stack([np.interp(t, solution.time, solution.controls[:, j]) for j in range(2)], axis=1)
        beta = np.interp(t, solution.time, solution.states[:, 7])  # the point mass's crab: 0 in calm air
        sched = autopilot.schedule(n * dt, dt, alpha=u[:, 0], beta=beta, phi=u[:, 1], speed_hold=0.0, thrust=FULL_THRUST)
        result = autopilot.fly_rigid_body(params, gains, trim.state, sched, dt=dt, wind=wind)
        aircraft, path, commands = result.trajectory.state.aircraft, result.path, result.commands
        time, sigma, code = np.asarray(result.time), np.asarray(result.time), int(np.asarray(result.status))
        end = len(time)
    else:
        dtype = jnp.result_type(trim.state.u)
        f16.check_lags_stable(params, dt)
        gains.check()
        gains = gains.astype(dtype)
        base = jax.tree.map(lambda a: jnp.asarray(a[0], dtype),
                            autopilot.schedule(dt, dt, alpha=0.0, beta=0.0, phi=0.0, speed_hold=0.0, thrust=FULL_THRUST))  # fmt: skip
        start = autopilot.ClosedLoopState(trim.state, autopilot.rigid_body_autopilot_state(gains, trim.controls, 0.0))
        traj, commands, path = _fly_guided(params, gains, start, base, _reference(solution, float(params.g)), wind,
                                           jnp.asarray(dt, dtype), guidance, int(np.ceil(n * (1.0 + MAX_LAG))))  # fmt: skip
        time, sigma, code = np.asarray(traj.time), np.asarray(traj.state[1]), int(np.asarray(traj.status))
        reached = np.flatnonzero(sigma >= solution.horizon)
        end = int(reached[0]) + 1 if reached.size else len(time)
        if not reached.size and code == Status.OK:
            code = None
        elif reached.size and code != Status.OK and float(np.asarray(traj.status_time)) > time[end - 1]:
            code = int(Status.OK)  # the problem came after the end of the path
        aircraft = traj.state[0].aircraft
    cut = lambda tree: jax.tree.map(lambda a: np.asarray(a)[:end], tree)  # noqa: E731
    aircraft, path, commands, time, sigma = cut(aircraft), cut(path), cut(commands), time[:end], np.minimum(sigma[:end], solution.horizon)
    rb = np.stack([np.asarray(getattr(path, k)) for k in ("V", "gamma", "psi", "x", "y", "h")], axis=1)
    rb[:, 2] = np.unwrap(rb[:, 2])  # the course as it turns (the path's is wrapped to +-pi)
    rb[:, 2] += 2.0 * np.pi * np.round((solution.states[0, 2] - rb[0, 2]) / (2.0 * np.pi))
    pm = np.stack([np.interp(sigma, solution.time, solution.states[:, i]) for i in range(6)], axis=1)
    pm_angles = [np.interp(sigma, solution.time, solution.states[:, i]) for i in (6, 7, 8)]  # alpha, beta, phi
    pm_attitude = np.stack([np.asarray(a) for a in body_euler_angles(pm[:, 2], pm[:, 1], pm_angles[2], *pm_angles[:2])], axis=1)
    rb_attitude = np.stack([np.asarray(getattr(aircraft, k)) for k in ("phi", "theta", "psi")], axis=1)
    horizontal = np.hypot(rb[:, 3] - pm[:, 3], rb[:, 4] - pm[:, 4])
    vertical = np.abs(rb[:, 5] - pm[:, 5])

    def terminal(x):
        if problem.terminal is None:
            return np.zeros(0)
        return np.asarray(problem.terminal(jnp.asarray(x), jnp.asarray(solution.controls[-1]), solution.horizon, data))

    leg_pm, leg_rb = np.zeros((0, 0)), np.zeros((0, 0))
    if problem.leg_end is not None:
        ends = np.cumsum(np.asarray(solution.leg_durations, float))
        at = np.minimum(np.searchsorted(sigma, ends - 1e-9 * solution.horizon), len(sigma) - 1)
        rb_state = np.concatenate([rb, np.stack([np.interp(sigma, solution.time, solution.states[:, i])
                                                 for i in range(6, problem.n_state)], axis=1)], axis=1)  # fmt: skip
        node = np.searchsorted(solution.time, ends - 1e-9 * solution.horizon)

        def rows(x, u, t, leg):
            return np.asarray(problem.leg_end(jnp.asarray(x), jnp.asarray(u), t, jnp.asarray(leg), data))

        # each at its own point: the optimal path's node, the rigid body's first state past it
        leg_pm = np.stack([rows(solution.states[j], solution.controls[j], solution.time[j], i) for i, j in enumerate(node)])
        u_rb = np.stack([np.interp(sigma, solution.time, solution.controls[:, i]) for i in range(problem.n_control)], axis=1)
        leg_rb = np.stack([rows(rb_state[j], u_rb[j], time[j], i) for i, j in enumerate(at)])

    last = np.asarray(solution.states[-1], float)
    final = last.copy()
    final[:6] = rb[-1]
    final[6:9] = [float(np.asarray(getattr(path, k))[-1]) for k in ("alpha", "beta", "phi")]
    final[9] = (float(np.asarray(path.phi)[-1]) - float(np.asarray(path.phi)[-2])) / dt
    outputs = jax.vmap(lambda s, c: f16.outputs(params, s, f16.Controls(c.throttle, c.elevator, c.aileron, c.rudder)))(
        aircraft, commands
    )
    surfaces = np.array([np.max(np.abs(np.asarray(getattr(aircraft, k)))) for k in ("elevator", "aileron", "rudder")])
    pm_drag = np.asarray(_point_mass_drag(data["params"], wind, path, aircraft.power, time))
    return RigidBodyFlight(
        time=time, rigid_body=rb, path_time=sigma, point_mass=pm, horizontal_distance=horizontal, vertical_distance=vertical,
        lag=0.0 if guidance is None else float(time[-1] - solution.horizon), guided=guidance is not None, terminal_names=tuple(problem.terminal_names),
        terminal_point_mass=terminal(last), terminal_rigid_body=terminal(final),
        peak_load_factor=float(np.max(np.asarray(outputs.load_factor))), peak_surfaces=surfaces,
        status="behind_the_path" if code is None else Status(code).name.lower(), rigid_body_attitude=rb_attitude,
        point_mass_attitude=pm_attitude, leg_end_names=tuple(problem.leg_end_names), leg_end_point_mass=leg_pm,
        leg_end_rigid_body=leg_rb, drag=np.asarray(outputs.drag), point_mass_drag=pm_drag, flight_path=path,
        power=np.asarray(aircraft.power),
    )  # fmt: skip


def fit_drag(data: dict, flight: RigidBodyFlight, *, smoothness: float = 1e-2, ridge: float = 1e-2):
    """The problem's point-mass params (``data["params"]``) with their drag table corrected to
    the rigid body's drag where it flew ``flight`` (:func:`fly_rigid_body` of a solution of the
    problem with this ``data``).

    Each alpha row of the C_D table gets one offset, the same at every beta (the flights of the
    F-16 problems hold the sideslip near 0, which does not tell the beta columns apart). The
    offsets minimise, over the flight's saved times, the squared difference between the rigid
    body's drag (:attr:`RigidBodyFlight.drag`) and the corrected point mass's there (at the rigid
    body's air data, altitude and engine power, as :attr:`RigidBodyFlight.point_mass_drag`), plus
    ``smoothness`` times the squared second differences of the offsets and ``ridge`` times their
    squares (both relative to the data's mean weight per row, so dimensionless). The ridge holds
    the rows the flight did not reach near 0: a spline's rows all reach every sample a little,
    and without it those rows would take large offsets to fit small residuals. The drag is
    linear in the table's values, whatever the table's interpolation, so this is one linear
    least-squares solve.

    What it is for: an optimum on the point mass flies where the calibration's tables were never
    fitted (the climb dives past the calibration grid's airspeeds and pushes over to negative
    alpha), and the optimiser exploits their errors there. Solve, fly, correct, solve again with ``f16_data(params=fit_drag(data, flight))``:
    benchmarks/README.md measures how the rigid body's terminal speed follows.

    Returns ``point_mass.Params`` of one condition; ``ValueError`` for a schedule (a table per
    node), body-axis tables (no C_D table), a negative ``smoothness`` or a flight without its
    air data (one made before these fields).
    """
    from jaxflight import point_mass as pm

    params = data["params"]
    if isinstance(params, pm.ScheduledParams):
        raise ValueError("fit_drag corrects one condition's params; the problem flies a schedule (a drag table per node): "
                         "solve it on one condition's params (f16_data(params_at=...)) to correct them")  # fmt: skip
    if params.cd is None:
        raise ValueError("fit_drag corrects a C_D table, and these params hold body-axis C_X, C_Y, C_Z: give params.wind_tables()")
    for name, value in (("smoothness", smoothness), ("ridge", ridge)):
        if not (np.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    if flight.flight_path is None or flight.drag.size == 0 or flight.power.size != flight.drag.size:
        raise ValueError("the flight carries no air data and drag (fly it again with fly_rigid_body)")
    wind = data.get("wind")
    path = jax.tree.map(jnp.asarray, flight.flight_path)
    power, time = jnp.asarray(flight.power), jnp.asarray(flight.time)
    cd = params.cd
    rows = cd.values.shape[0]
    # the drag's response to a unit offset of each row: the columns of the least-squares matrix
    basis = np.stack([np.asarray(_point_mass_drag(params.replace(cd=cd.replace(values=jnp.zeros_like(cd.values).at[j].set(1.0))),
                                                  wind, path, power, time)) for j in range(rows)], axis=1)  # fmt: skip
    residual = np.asarray(flight.drag) - np.asarray(flight.point_mass_drag)
    second = np.diff(np.eye(rows), 2, axis=0)
    weight = float(np.sum(basis**2)) / rows  # the data's weight per row
    penalty = smoothness * second.T @ second + max(ridge, 1e-9) * np.eye(rows)
    offsets = np.linalg.solve(basis.T @ basis + weight * penalty, basis.T @ residual)
    return params.replace(cd=cd.replace(values=cd.values + jnp.asarray(offsets, cd.values.dtype)[:, None]))


@jax.jit
def _point_mass_drag(params, wind, path, power, time):
    """The point mass's drag (N) with ``params`` at each saved state of a flight (its
    :class:`~jaxflight.FlightPath` ``path``, engine ``power``, ``time``; see :class:`RigidBodyFlight`)."""
    from jaxflight import point_mass as pm

    def one(p, power, t):
        state = pm.State(V=p.V, gamma=p.gamma, psi=p.psi, x=p.x, y=p.y, h=p.h, alpha=p.alpha, beta=p.beta, phi=p.phi,
                         power=power, phi_rate=None if params.tau_phi_rate is None else jnp.zeros_like(p.V))  # fmt: skip
        return pm.loads(params, state, p.alpha, wind, t).drag

    return jax.vmap(one)(path, power, jnp.asarray(time, path.V.dtype))
