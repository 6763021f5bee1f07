"""Built-in optimal-control problems.

    bryson_min_time_climb: Bryson's minimum time to climb of a supersonic
        interceptor (:mod:`jaxflight.bryson`), the solver's external check.
    f16_heading_reversal, f16_min_time_climb, f16_waypoint_course: the F-16 with the paper's
        point-mass model (shipped calibration): a 180 deg reversal, a climb, and a course
        through waypoints in a crosswind, all in minimum time.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from jaxflight import bryson
from jaxflight.optimize._problem import Problem, node_times


def bryson_data(params: bryson.Params | None = None, initial_mass=None, final_altitude=None, dtype=jnp.float64) -> dict:
    """The data of a minimum-time climb: params, initial state (SI), final altitude (m) and Mach.

    ``initial_mass`` (kg) and ``final_altitude`` (m) default to the published problem's."""
    spec = bryson.data()["problem"]
    x0 = spec["initial"]
    mass = x0["m"] if initial_mass is None else initial_mass
    return {
        "params": params if params is not None else bryson.default_params(dtype),
        "initial": jnp.asarray([x0["r"], x0["h"], x0["v"], x0["gamma"], mass], dtype),
        "final_altitude": jnp.asarray(spec["final"]["h"] if final_altitude is None else final_altitude, dtype),
        "final_mach": jnp.asarray(spec["final"]["M"], dtype),
    }


def bryson_min_time_climb(intervals: int = 1000, segments: int = 50, substeps: int = 4) -> Problem:
    """Bryson's minimum time to climb (``jaxflight/data/bryson_min_time_climb.json``): from
    100 m, 135.964 m/s level to 20 km, Mach 1, level, alpha within +-8 deg, altitude within
    100 m .. 20 km and Mach within 0.1 .. 1.8 at every node; minimise the final time.

    The altitude ceiling is the final altitude of the problem's data (20 km unless changed).
    Pair it with :func:`bryson_data` and :func:`bryson_guess`."""
    spec = bryson.data()["problem"]
    h_lo, _ = spec["path"]["h_m"]
    m_lo, m_hi = spec["path"]["M"]
    a_lo, a_hi = np.radians(spec["path"]["alpha_deg"])

    def dynamics(x, u, t, data):
        return bryson.vector_field(data["params"], x, u[0])

    def path(x, u, t, data):
        return jnp.stack([x[1], x[1] - data["final_altitude"], bryson.mach_number(x[1], x[2])])

    def terminal(x, u, T, data):
        return jnp.stack(
            [x[1] - data["final_altitude"], bryson.mach_number(x[1], x[2]) - data["final_mach"], x[3]]
        )

    return Problem(
        dynamics=dynamics, state_names=bryson.STATE_NAMES, control_names=bryson.CONTROL_NAMES,
        initial_state=lambda data: data["initial"],
        state_scale=[1e5, 1e4, 300.0, 1.0, 2e4], control_scale=[0.1], time_scale=300.0,
        intervals=intervals, segments=segments, substeps=substeps,
        control_lower=[a_lo], control_upper=[a_hi],
        path=path, path_names=("h (m)", "h - final altitude (m)", "Mach"),
        path_lower=[h_lo, -np.inf, m_lo], path_upper=[np.inf, 0.0, m_hi], path_scale=[1e4, 1e4, 1.0],
        terminal=terminal, terminal_names=("h (m)", "Mach", "gamma (rad)"), terminal_scale=[1e4, 1.0, 1.0],
        minimize_time=True, cost_scale=300.0, horizon=None, horizon_bounds=(50.0, 1000.0),
        name="bryson_min_time_climb",
    )  # fmt: skip


def bryson_guess(problem: Problem, data: dict):
    """A straight-line guess (as the dymos example's): to the final altitude at Mach 0.96,
    110 km downrange, 15 % of the mass burnt, alpha 1 deg, 350 s."""
    x0 = data["initial"]
    final = jnp.stack([jnp.asarray(110e3, x0.dtype), data["final_altitude"], jnp.asarray(283.0, x0.dtype), 0.0 * x0[0], 0.85 * x0[4]])
    states = x0[None] + jnp.linspace(0.0, 1.0, problem.intervals + 1, dtype=x0.dtype)[:, None] * (final - x0)[None]
    controls = jnp.full((problem.intervals + 1, 1), np.radians(1.0), x0.dtype)
    return states, controls, jnp.asarray(350.0, x0.dtype)


# ---------------------------------------------------------------- the F-16 with the point-mass model

F16_STATE_NAMES = (
    "V (m/s)", "gamma (rad)", "psi (rad)", "x north (m)", "y east (m)", "h (m)", "alpha (rad)", "beta (rad)", "phi (rad)",
    "phi_rate (rad/s)",
)  # fmt: skip
"""The optimised state of the F-16 problems: :class:`jaxflight.point_mass.State` without its power
state, which at full throttle is a known function of time (:func:`jaxflight.engine.power_history`)."""
F16_CONTROL_NAMES = ("alpha_c (rad)", "phi_c (rad)")
"""The controls of the F-16 problems: the point-mass model's alpha and bank commands. The sideslip
command keeps the flight coordinated, zero sideslip relative to the air (:func:`f16_sideslip_command`:
the point mass would use the tables' side force at the sideslip limits to roll faster, which the
rigid body's rudder cannot give), the thrust command is above the engine's maximum (full
afterburner, throttle 1)."""
_PM_FIELDS = ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "phi_rate")
POWER_DT = 1e-3
"""Step (s) of the tabulated power history of the F-16 problems."""
FULL_THRUST = 2.0e5
"""Thrust command (N) above the F100's maximum thrust everywhere: the throttle is 1."""
_POWER_SPAN = 12.0  # s: by then the power is within 1e-9 % of 100 from any start


def f16_problem(name: str, intervals: int, segments: int, substeps: int, *, tables: str = "cubic", schedule: bool = False):
    """(problem, data, guess) of a built-in F-16 problem by name, ``"reversal"``, ``"climb"`` or
    ``"course"``, with the data and guess its docstring pairs it with; ``tables``: the smoothing
    of the calibrated tables (:meth:`~jaxflight.point_mass.Params.smooth`); ``schedule``: the
    calibration scheduled by altitude and airspeed along the flight (:func:`f16_data`) in place
    of one condition's params."""
    if name == "reversal":
        problem = f16_heading_reversal(intervals, segments, substeps)
        data = f16_data(tables=tables, schedule=schedule)
        return problem, data, f16_reversal_guess(problem, data)
    if name == "climb":
        problem = f16_min_time_climb(intervals, segments, substeps)
        data = f16_data(params_at=None if schedule else F16_CLIMB_PARAMS_AT, tables=tables, schedule=schedule)
        return problem, data, f16_climb_guess(problem, data)
    if name == "course":
        problem = f16_waypoint_course(intervals, segments, substeps)
        data = f16_course_data(tables=tables, schedule=schedule)
        return problem, data, f16_course_guess(problem, data)
    raise ValueError(f"unknown F-16 problem {name!r}: 'reversal', 'climb' or 'course'")


def f16_data(altitude: float = 3000.0, airspeed: float = 200.0, *, params=None, params_at=None, wind=None,
             tables: str = "cubic", schedule: bool = False, dtype=jnp.float64) -> dict:  # fmt: skip
    """The data of an F-16 problem starting in trimmed level flight at ``altitude`` (m) and
    ``airspeed`` (m/s, relative to the air), heading north relative to the air.

    ``wind``: a constant :class:`~jaxflight.Wind` the problem is flown in (default calm; the
    data then holds no wind, and the problems' programs none); the trim is relative to the air,
    so the initial course is the air's heading plus the drift.

    ``params``: point-mass params (default the shipped calibration at ``params_at``, an
    (altitude m, airspeed m/s) pair, default the start condition; the tables made smooth by
    :meth:`~jaxflight.point_mass.Params.smooth` with ``tables``: ``"cubic"``, splines through the
    nodes, or ``"smooth"``, the bilinear tables with rounded kinks). With ``schedule`` (and no
    ``params``), the shipped calibration scheduled by altitude and airspeed instead
    (:func:`~jaxflight.point_mass.calibrated_schedule`, its tables made smooth alike), bilinear
    between the grid's nodes at every RK4 stage and the nearest edge's values outside the grid
    (1-9 km, 150-250 m/s); ``params`` or ``params_at`` beside it is a ``ValueError``. Returns a dict: ``params``,
    ``initial`` (the trim's state without power, SI), ``initial_command`` (its alpha and bank
    commands, rad, which the problems' commands start from), ``trim`` (the
    :class:`~jaxflight.point_mass.TrimResult`) and ``power`` (the power history at full throttle
    from the trim's power, every :data:`POWER_DT` s)."""
    from jaxflight import engine
    from jaxflight import point_mass as pm

    if schedule and (params is not None or params_at is not None):
        raise ValueError("f16_data: schedule=True flies the calibration scheduled along the flight; "
                         "give it without params or params_at (they are one condition's params)")  # fmt: skip
    if schedule:
        params = pm.calibrated_schedule(dtype=dtype).smooth(tables)
    elif params is None:
        h, v = params_at if params_at is not None else (altitude, airspeed)
        params = pm.calibrated_params(h, v, dtype=dtype).smooth(tables)
    trim = pm.trim(params, airspeed, altitude, wind=wind)
    state = trim.state
    if state.phi_rate is None:
        state = state.replace(phi_rate=jnp.zeros((), dtype))
    return {
        "params": params, "trim": trim,
        "initial": jnp.stack([jnp.asarray(getattr(state, n), dtype) for n in _PM_FIELDS]),
        "initial_command": jnp.stack([jnp.asarray(trim.command.alpha, dtype), jnp.asarray(trim.command.phi, dtype)]),
        "power": engine.power_history(jnp.asarray(trim.state.power, dtype), 1.0, _POWER_SPAN, POWER_DT),
    } | ({} if wind is None else {"wind": wind})  # fmt: skip


def f16_state(x, t, data):
    """The :class:`jaxflight.point_mass.State` of an F-16 problem's state ``x`` at time ``t`` (s):
    the power read from the full-throttle history (linear between its samples)."""
    from jaxflight import point_mass as pm

    table = data["power"]
    s = jnp.clip(t / POWER_DT, 0.0, table.shape[0] - 1.0)
    i = jnp.clip(jnp.floor(s), 0, table.shape[0] - 2).astype(jnp.int32)
    power = table[i] + (s - i) * (table[i + 1] - table[i])
    fields = dict(zip(_PM_FIELDS, (x[k] for k in range(len(_PM_FIELDS)))))
    if data["params"].tau_phi_rate is None:
        fields["phi_rate"] = None
    return pm.State(power=power, **fields)


def _f16_command(u, beta_c):
    from jaxflight import point_mass as pm

    return pm.Command(u[0], beta_c, u[1], jnp.asarray(FULL_THRUST, u.dtype))


def f16_sideslip_command(x, aux, data):
    """The sideslip command (rad) of the F-16 problems at state ``x`` with its loads ``aux``
    (:func:`jaxflight.point_mass.loads`): coordinated flight, zero sideslip relative to the air.
    In calm air that is 0. In a wind it is the state's sideslip less its air-relative sideslip
    beta_eff (the state's angles are against the inertial velocity): the crab, which the point
    mass's sideslip lag then follows (d beta / dt = -beta_eff / tau_beta)."""
    if data.get("wind") is None:
        return jnp.zeros((), x.dtype)
    return x[7] - aux.air.beta


def _f16_dynamics(x, u, t, data):
    from jaxflight import point_mass as pm

    # the loads once: the sideslip command reads them, and they do not depend on it
    state = f16_state(x, t, data)
    aux = pm.loads(data["params"], state, u[0], data.get("wind"), t)
    rates = pm.rates(data["params"], state, _f16_command(u, f16_sideslip_command(x, aux, data)), aux)
    zero = jnp.zeros((), x.dtype)
    return jnp.stack([zero if getattr(rates, n) is None else getattr(rates, n) for n in _PM_FIELDS])


def _f16_path(x, u, t, data):
    return _f16_path_rows(x, u, t, data, False)


def _f16_path_mach(x, u, t, data):
    return _f16_path_rows(x, u, t, data, True)


def _f16_path_rows(x, u, t, data, mach: bool):
    """Load factor (g), alpha_eff, beta_eff (rad), h (m), and with ``mach`` the Mach number."""
    from jaxflight import point_mass as pm

    p = data["params"]
    state = f16_state(x, t, data)
    aux = pm.loads(p, state, u[0], data.get("wind"), t)
    load = (aux.lift_prime + aux.thrust * jnp.sin(state.alpha)) / (p.mass * p.g)
    return jnp.stack([load, aux.air.alpha, aux.air.beta, x[5]] + ([aux.air.mach] if mach else []))


_DEG = np.pi / 180.0
F16_COMMAND_RATE_LIMIT = (20.0 * _DEG, 90.0 * _DEG)
"""Largest rates (rad/s) of the alpha and bank commands of the F-16 problems: the
point-mass model would follow commands that jump (its lags have no limits), the rigid body's
autopilots and actuators do not."""
_F16_PATH_NAMES = ("load factor (g)", "alpha_eff (rad)", "beta_eff (rad)", "h (m)")


def _f16_base_problem(name, terminal, terminal_names, terminal_scale, *, max_load_factor, intervals, segments, substeps,
                 time_scale, horizon_bounds, altitude_floor=100.0, max_mach=None) -> Problem:  # fmt: skip
    # the calibrated tables span alpha_eff -10 .. 20 deg and beta_eff -7.5 .. 7.5 deg
    mach = [] if max_mach is None else [max_mach]
    return Problem(
        dynamics=_f16_dynamics, state_names=F16_STATE_NAMES, control_names=F16_CONTROL_NAMES,
        initial_state=lambda data: data["initial"], initial_control=lambda data: data["initial_command"],
        state_scale=[200.0, 0.3, 3.0, 3000.0, 3000.0, 3000.0, 0.1, 0.05, 1.0, 1.0],
        control_scale=[0.1, 1.0], time_scale=time_scale,
        intervals=intervals, segments=segments, substeps=substeps,
        control_lower=[-10.0 * _DEG, -np.pi], control_upper=[20.0 * _DEG, np.pi],
        control_rate_limit=F16_COMMAND_RATE_LIMIT, path=_f16_path if max_mach is None else _f16_path_mach,
        path_names=_F16_PATH_NAMES + (("Mach",) if mach else ()),
        path_lower=[-3.0, -10.0 * _DEG, -7.5 * _DEG, altitude_floor] + [-np.inf] * len(mach),
        path_upper=[max_load_factor, 20.0 * _DEG, 7.5 * _DEG, np.inf] + mach,
        path_scale=[max_load_factor, 0.1, 0.1, 3000.0] + [1.0] * len(mach),
        terminal=terminal, terminal_names=terminal_names, terminal_scale=terminal_scale,
        minimize_time=True, cost_scale=time_scale, horizon=None, horizon_bounds=horizon_bounds, name=name,
    )  # fmt: skip


def f16_heading_reversal(intervals: int = 500, segments: int = 100, substeps: int = 4, *, max_load_factor: float = 7.0,
                         altitude: float = 3000.0, airspeed: float = 200.0) -> Problem:  # fmt: skip
    """The F-16's minimum-time heading reversal (the paper's point-mass model, shipped calibration):
    from trimmed level flight heading north at ``altitude`` (m), ``airspeed`` (m/s), to heading
    south at the same altitude and speed, level and wings level (bank and bank rate 0), at full afterburner, with the
    load factor at most ``max_load_factor`` (g) and alpha_eff, beta_eff within the tables. Pair it
    with :func:`f16_data` and :func:`f16_reversal_guess`."""

    def terminal(x, u, T, data):
        return jnp.stack([x[0] - airspeed, x[1], x[2] - np.pi, x[5] - altitude, x[8], x[9]])

    return _f16_base_problem(
        "f16_heading_reversal", terminal, ("V (m/s)", "gamma (rad)", "psi (rad)", "h (m)", "phi (rad)", "phi_rate (rad/s)"),
        [airspeed, 0.3, 3.0, 1000.0, 1.0, 1.0], max_load_factor=max_load_factor, intervals=intervals, segments=segments,
        substeps=substeps, time_scale=15.0, horizon_bounds=(3.0, 120.0),
    )  # fmt: skip


def f16_reversal_guess(problem: Problem, data: dict, horizon: float = 15.0):
    """A level turn at constant rate through 180 deg in ``horizon`` (s), banked 70 deg."""
    x0, N = data["initial"], problem.intervals
    s = jnp.linspace(0.0, 1.0, N + 1, dtype=x0.dtype)
    radius = x0[0] * horizon / np.pi
    bank, alpha = 70.0 * _DEG, 12.0 * _DEG
    states = jnp.tile(x0, (N + 1, 1))
    states = states.at[:, 2].set(np.pi * s).at[:, 3].set(radius * jnp.sin(np.pi * s)).at[:, 4].set(radius * (1 - jnp.cos(np.pi * s)))
    states = states.at[:, 6].set(alpha).at[:, 8].set(bank)
    controls = jnp.tile(jnp.asarray([alpha, bank], x0.dtype), (N + 1, 1))
    return states, controls, jnp.asarray(horizon, x0.dtype)


F16_CLIMB_PARAMS_AT = (6000.0, 225.0)
"""(altitude m, airspeed m/s) at which the climb's point-mass params are taken from the shipped
calibration (interpolated): the middle of the climb. These params do not follow the flight;
``f16_problem("climb", ..., schedule=True)`` flies the calibration scheduled along it."""


def f16_min_time_climb(intervals: int = 500, segments: int = 100, substeps: int = 20, *, final_altitude: float = 9000.0,
                       final_airspeed: float = 250.0, max_load_factor: float = 7.0) -> Problem:  # fmt: skip
    """The F-16's minimum-time climb (the paper's point-mass model, shipped calibration): from
    trimmed level flight (:func:`f16_data`, default 3,000 m, 200 m/s) to level flight at
    ``final_altitude`` (m) and ``final_airspeed`` (m/s), wings level (bank and bank rate 0), at full afterburner, with the
    load factor at most ``max_load_factor`` (g) and alpha_eff, beta_eff within the tables. Pair it
    with :func:`f16_data` and :func:`f16_climb_guess`."""

    def terminal(x, u, T, data):
        return jnp.stack([x[0] - final_airspeed, x[1], x[5] - final_altitude, x[8], x[9]])

    return _f16_base_problem(
        "f16_min_time_climb", terminal, ("V (m/s)", "gamma (rad)", "h (m)", "phi (rad)", "phi_rate (rad/s)"),
        [final_airspeed, 0.3, 3000.0, 1.0, 1.0],
        max_load_factor=max_load_factor, intervals=intervals, segments=segments, substeps=substeps, time_scale=60.0,
        horizon_bounds=(10.0, 600.0),
    )  # fmt: skip


def f16_climb_guess(problem: Problem, data: dict, final_altitude: float = 9000.0, final_airspeed: float = 250.0,
                    horizon: float = 60.0):  # fmt: skip
    """A climb along a smooth flight-path-angle bump (peak 30 deg) to the final altitude, speed
    linear, in ``horizon`` (s), alpha 4 deg."""
    x0, N = data["initial"], problem.intervals
    s = jnp.linspace(0.0, 1.0, N + 1, dtype=x0.dtype)
    rise = final_altitude - x0[5]
    h = x0[5] + rise * (s - jnp.sin(2 * np.pi * s) / (2 * np.pi))
    V = x0[0] + (final_airspeed - x0[0]) * s
    climb_rate = rise * (1 - jnp.cos(2 * np.pi * s)) / horizon
    gamma = jnp.arcsin(jnp.clip(climb_rate / V, -1.0, 1.0))
    x = jnp.concatenate([jnp.zeros(1, x0.dtype), jnp.cumsum(0.5 * (V[1:] * jnp.cos(gamma[1:]) + V[:-1] * jnp.cos(gamma[:-1])) * horizon / N)])
    alpha = 4.0 * _DEG
    states = jnp.tile(x0, (N + 1, 1)).at[:, 0].set(V).at[:, 1].set(gamma).at[:, 3].set(x).at[:, 5].set(h).at[:, 6].set(alpha)
    controls = jnp.tile(jnp.asarray([alpha, 0.0], x0.dtype), (N + 1, 1))
    return states, controls, jnp.asarray(horizon, x0.dtype)


COURSE_WAYPOINTS = ((1500.0, 900.0, 3000.0), (300.0, 1900.0, 3000.0), (1500.0, 2900.0, 3000.0))
"""The waypoints (north m, east m, altitude m) of the built-in course, from the origin heading
north: a zigzag with a turn right of about 110 deg after the first waypoint and one left of about
100 deg after the second, 4.9 km in straight lines."""
COURSE_CROSSWIND = 15.0
"""Wind (m/s) of the built-in course, from the west (blowing east): across its first leg, behind
its second."""
COURSE_RADIUS = 50.0
"""Horizontal capture radius (m) of the course's waypoints."""
COURSE_ALTITUDE_TOLERANCE = 30.0
"""The largest altitude error (m) at a waypoint of the course."""
COURSE_MAX_MACH = 0.9
"""The courses' Mach limit, below the envelope's (Mach 1, the end of the thrust tables). At full
afterburner a course of long straight legs runs past it: one of 8.6 km with two turns of 90 and
110 deg reached Mach 1.24 (406 m/s) by its last waypoint, where the calibration (150-250 m/s)
has 28 % less drag than the rigid body (``benchmarks/trim_drag.py``). The built-in course's
turns keep it near 220 m/s, the limit inactive."""


def f16_course_data(waypoints=COURSE_WAYPOINTS, crosswind: float = COURSE_CROSSWIND, altitude: float = 3000.0,
                    airspeed: float = 200.0, tables: str = "cubic", schedule: bool = False, dtype=jnp.float64) -> dict:  # fmt: skip
    """The data of :func:`f16_waypoint_course`: :func:`f16_data` at ``altitude`` (m), ``airspeed``
    (m/s) in a constant wind of ``crosswind`` (m/s) from the west (its ``tables`` and ``schedule``), and
    ``waypoints`` (n, 3): north (m), east (m), altitude (m) of each."""
    from jaxflight.wind import Wind

    points = np.asarray(waypoints, float)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise ValueError(f"waypoints must be finite (north m, east m, altitude m) rows, got shape {points.shape}")
    data = f16_data(altitude, airspeed, wind=Wind.constant(east=jnp.asarray(crosswind, dtype)), tables=tables,
                    schedule=schedule, dtype=dtype)  # fmt: skip
    return data | {"waypoints": jnp.asarray(points, dtype)}


def waypoint_misses(data: dict, north, east, altitude) -> tuple[np.ndarray, np.ndarray]:
    """How a track (arrays of north, east, altitude, m) passes the waypoints of ``data``, in order:
    the closest horizontal distance (m) to each, and the altitude error (m) there. The search for
    each waypoint starts where the previous one was passed."""
    points = np.asarray(data["waypoints"], float)
    n, e, h = (np.asarray(a, float) for a in (north, east, altitude))
    start, miss, error = 0, [], []
    for wn, we, wh in points:
        d = np.hypot(n[start:] - wn, e[start:] - we)
        i = start + int(np.argmin(d))
        miss.append(float(d[i - start]))
        error.append(float(h[i] - wh))
        start = i
    return np.asarray(miss), np.asarray(error)


def f16_waypoint_course(intervals: int = 120, segments: int = 24, substeps: int = 20, *, legs=None,
                        radius: float = COURSE_RADIUS, altitude_tolerance: float = COURSE_ALTITUDE_TOLERANCE,
                        waypoints: int = len(COURSE_WAYPOINTS), max_load_factor: float = 7.0,
                        max_mach: float = COURSE_MAX_MACH) -> Problem:  # fmt: skip
    """The F-16's minimum-time course through ``waypoints`` waypoints in a crosswind (the paper's
    point-mass model, shipped calibration, at full afterburner): from trimmed level flight
    (:func:`f16_course_data`, default 3,000 m, 200 m/s, 15 m/s from the west) through each
    waypoint of the data in order, within ``radius`` (m) horizontally and ``altitude_tolerance``
    (m) vertically, the course ending at the last; load factor at most ``max_load_factor`` (g),
    Mach at most ``max_mach`` (:data:`COURSE_MAX_MACH`), alpha_eff, beta_eff within the tables. One leg per waypoint, each with a free duration of its
    own (:attr:`~jaxflight.optimize.Problem.legs`; ``legs``: segments per leg, default an even
    share). Pair it with :func:`f16_course_data` and :func:`f16_course_guess`."""
    legs = tuple(legs) if legs is not None else None
    if legs is None:
        if segments % waypoints:
            raise ValueError(f"the course's {waypoints} legs share its {segments} segments evenly: give segments a multiple "
                             f"of {waypoints}, or legs")  # fmt: skip
        legs = (segments // waypoints,) * waypoints
    if len(legs) != waypoints:
        raise ValueError(f"legs {legs} must give the segments of each of the {waypoints} legs")
    if not (radius > 0 and altitude_tolerance > 0):
        raise ValueError(f"radius and altitude_tolerance must be positive (m), got {radius}, {altitude_tolerance}")

    def leg_end(x, u, t, leg, data):
        # the distance grows linearly away from the waypoint (a squared one would make a guess
        # 1 km off look 400 times worse than the radius), smoothed within 1 m of its centre
        w = data["waypoints"][leg]
        distance = jnp.sqrt((x[3] - w[0]) ** 2 + (x[4] - w[1]) ** 2 + 1.0)
        dh = x[5] - w[2]
        return jnp.stack([distance - radius, dh - altitude_tolerance, -dh - altitude_tolerance])

    base = _f16_base_problem(
        "f16_waypoint_course", None, (), None, max_load_factor=max_load_factor, intervals=intervals, segments=segments,
        substeps=substeps, time_scale=40.0, horizon_bounds=(3.0, 600.0), max_mach=max_mach,
    )  # fmt: skip
    return dataclasses.replace(
        base, legs=legs, leg_end=leg_end, leg_end_scale=[radius, altitude_tolerance, altitude_tolerance],
        leg_end_names=("distance from the waypoint - radius (m)", "altitude error - tolerance (m)",
                       "-altitude error - tolerance (m)"),
    )  # fmt: skip


def course_leg_lengths(start, waypoints) -> np.ndarray:
    """The straight-line horizontal length (m) of each leg of a course from ``start`` (north m,
    east m) through ``waypoints`` (rows of north m, east m, ...)."""
    points = np.concatenate([np.asarray(start, float)[None, :2], np.asarray(waypoints, float)[:, :2]])
    return np.hypot(*np.diff(points, axis=0).T)


def f16_course_guess(problem: Problem, data: dict, speed: float = 210.0):
    """Straight legs from waypoint to waypoint at ``speed`` (m/s), level, the trim's alpha, wings
    level; each leg's duration its length over the speed."""
    x0 = data["initial"]
    points = np.concatenate([np.asarray(x0[jnp.asarray([3, 4, 5])], float)[None], np.asarray(data["waypoints"], float)])
    durations = course_leg_lengths(points[0], points[1:]) / speed
    t = np.asarray(node_times(problem, durations))
    ends = np.concatenate([[0.0], np.cumsum(durations)])
    states = np.tile(np.asarray(x0, float), (problem.intervals + 1, 1))
    for i, name in ((3, 0), (4, 1), (5, 2)):
        states[:, i] = np.interp(t, ends, points[:, name])
    headings = np.unwrap(np.arctan2(*np.diff(points[:, :2], axis=0).T[::-1]))
    leg = np.minimum(np.searchsorted(ends, t, side="right") - 1, len(durations) - 1)
    states[:, 0], states[:, 2] = speed, headings[leg]
    controls = np.tile(np.asarray(data["initial_command"], float), (problem.intervals + 1, 1))
    return jnp.asarray(states, x0.dtype), jnp.asarray(controls, x0.dtype), jnp.asarray(durations, x0.dtype)
