"""The paper's experiments (Secs. III-IV, Figs. 2-33), flown by both models.

At h = 3000 m and V = 200 m/s, the condition of the paper's Table 1, unless
:func:`setup` is given another (the fidelity map, :mod:`jaxflight.study._fidelity`,
flies the maneuvers over the envelope: :func:`scaled_alpha` says how their
commands follow the condition). Each model starts from its own trim (straight and level flight; they differ
slightly: the rigid body needs alpha = 1.36 deg, the point-mass model with
Table 1 1.52 deg and 0.96 deg of bank against Table 1's side force at
beta = 0). The paper does not give the command histories of maneuvers 1 and
2, nor the crosswind of the landing approach; the ones chosen here are in
``EXPERIMENTS`` and in the report.

Maneuvers follow the paper's order of work: the commands are first obtained
with the point-mass model, then applied to the rigid body. Where outer loops
are closed (maneuver 3, the approaches) the heading loop runs on the
point-mass model and its bank command is given to both; the rigid body's
lateral-position loop k_r3 (y_c - y) takes the point-mass model's track as
y_c; each model holds its own altitude.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import autopilot, f16, integrate
from jaxflight._pytree import stack
from jaxflight import point_mass as pm
from jaxflight.study._catalogue import APPROACH_START, CROSSWIND, EXPERIMENTS, GLIDE_SLOPE_DEG, MANEUVERS, STEPS
from jaxflight.wind import Wind
from jaxflight.autopilot import (
    ClosedLoopResult,
    Gains,
    Schedule,
    fly_point_mass,
    fly_rigid_body,
    rigid_body_autopilot_state,
    schedule,
    zero_autopilot_state,
)

ALTITUDE = 3000.0
"""m, the paper's flight condition."""
AIRSPEED = 200.0
"""m/s."""
STEP_DURATION = 12.0
"""s: length of the step-response runs (step at STEP_TIME)."""
STEP_TIME = 1.0
MANEUVER_DURATION = 65.0
"""s: maneuver 3's length (Eq. 39); all maneuvers use it."""
STABILITY_MARGIN = 0.75
"""The largest dt accepted is this fraction of the RK4 stability limit of the
closed loops linearised at trim (:func:`stability_limit`): the maneuvers
fly away from trim, where the fastest modes are a little faster."""


_air_data, _outputs = jax.jit(f16.air_data), jax.jit(f16.outputs)  # one program each, not one per operation


@dataclasses.dataclass
class Setup:
    """Both models, their gains and trims, at one precision."""

    rb_params: f16.F16Params
    pm_params: pm.Params
    gains: Gains
    rb_trim: f16.TrimResult
    pm_trim: pm.TrimResult
    dtype: object
    dt: float
    tables: str = "calibrated"
    altitude: float = ALTITUDE
    """m: the condition both models trim at and the maneuvers start from."""
    airspeed: float = AIRSPEED
    """m/s."""
    paper_alpha: float | None = None
    """rad: the rigid body's level-trim alpha at the paper's condition, the reference of
    :func:`scaled_alpha` (None: the condition is the paper's, and this is :attr:`rb_alpha`)."""

    @functools.cached_property
    def rb_alpha(self) -> float:
        """rad: the rigid body's trim alpha."""
        return float(_air_data(self.rb_params, self.rb_trim.state).alpha)

    def dynamic_pressure(self, altitude: float | None = None, airspeed: float | None = None) -> float:
        """Pa, in the rigid body's atmosphere, at ``altitude`` (m) and ``airspeed`` (m/s), by default the condition's."""
        h = self.altitude if altitude is None else altitude
        v = self.airspeed if airspeed is None else airspeed
        return _dynamic_pressure(self.rb_params, h, v)

    @functools.cached_property
    def rb_thrust(self) -> float:
        """N: the rigid body's trim thrust."""
        return float(_outputs(self.rb_params, self.rb_trim.state, self.rb_trim.controls).thrust)


def stability_limit(s: "Setup") -> tuple[float, complex]:
    """:func:`jaxflight.autopilot.stability_limit` of the setup's closed loops at their trims: the
    largest RK4 step (s) stable for both, and the fastest eigenvalue (1/s)."""
    return autopilot.stability_limit(s.gains, (f16.default_params(), s.rb_trim.state), (s.pm_params, s.pm_trim.state))


def check_dt_stable(dt: float, s: "Setup | None" = None) -> None:
    """``ValueError`` if ``dt`` (s) would make the closed-loop integration unstable.

    Without a :class:`Setup` the shipped gains' stored :func:`stability_limit`
    is used (``jaxflight/data/autopilot_gains.json``); with one, it is
    computed for its gains (about 20 s of compilation)."""
    if s is None:
        from jaxflight.autopilot import gains_metadata

        meta = gains_metadata()["rk4_stability"]
        limit, fastest = meta["limit_s"], complex(*meta["fastest_mode_per_s"])
    else:
        limit, fastest = stability_limit(s)
    if dt > STABILITY_MARGIN * limit:
        raise ValueError(
            f"dt = {dt:g} s would make the integration unstable: the closed loops' fastest mode "
            f"({fastest.real:.1f}{fastest.imag:+.1f}j rad/s, linearised at trim) leaves RK4's stability region above "
            f"dt = {limit:.3f} s; use dt <= {STABILITY_MARGIN * limit:.3f} s (default 0.01)"
        )


def check_dt(dt: float) -> float:
    """``dt`` (s) if it is positive and divides the experiments' times, else ``ValueError``."""
    dt = float(dt)
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    for t in (STEP_DURATION, STEP_TIME, MANEUVER_DURATION, APPROACH_START, 2.0, 22.0, 25.0, 40.0, 42.0, 45.0):
        if abs(round(t / dt) * dt - t) > 1e-9 * t:
            raise ValueError(f"dt = {dt:g} s must divide the experiments' times (1, 2, 5, 12, 65 s ...); e.g. 0.01, 0.005, 0.02")
    return dt


TABLES = ("calibrated", "paper", "scheduled")
"""The point-mass tables the study can fly: ``"calibrated"`` (the shipped
calibration against this F-16 at 3,000 m, 200 m/s, :func:`jaxflight.point_mass.calibrated_params`),
``"paper"`` (the paper's Table 1 and time constants, fitted by its authors
to their own rigid body) or ``"scheduled"`` (the shipped calibration followed along the flight,
interpolated at the current altitude and airspeed: :func:`jaxflight.point_mass.calibrated_schedule`)."""


def point_mass_params(tables: str, dtype=None, *, altitude: float = ALTITUDE, airspeed: float = AIRSPEED) -> pm.Params | pm.ScheduledParams:
    """The point-mass params of ``tables`` (one of :data:`TABLES`); ``"calibrated"`` is read
    at ``altitude`` (m) and ``airspeed`` (m/s), by default the paper's condition."""
    if tables == "calibrated":
        return pm.calibrated_params(altitude, airspeed, dtype)
    if tables == "paper":
        return pm.default_params(dtype)
    if tables == "scheduled":
        return pm.calibrated_schedule(dtype)
    raise ValueError(f"tables must be one of {', '.join(TABLES)}, got {tables!r}")


def same_program(params: pm.Params) -> pm.Params:
    """``params`` with ``cl_q`` 0 where it has none (no pitch-rate lift, exactly) and
    ``tau_phi_rate`` 0 where it has none (the first-order bank lag, exactly): the same flight, in
    the PyTree of the shipped calibration (which has both), so flights with Table 1, with the
    calibration and with a wind-tunnel guess share their compiled programs."""
    if isinstance(params, pm.ScheduledParams):  # a schedule's PyTree is its own
        return params
    zero = jnp.zeros((), jnp.result_type(params.mass))
    return params.replace(cl_q=zero if params.cl_q is None else params.cl_q,
                          tau_phi_rate=zero if params.tau_phi_rate is None else params.tau_phi_rate)  # fmt: skip


def setup(dt: float = 0.01, float32: bool = False, gains: Gains | None = None, tables: str = "calibrated",
          altitude: float = ALTITUDE, airspeed: float = AIRSPEED, params: pm.Params | pm.ScheduledParams | None = None) -> Setup:  # fmt: skip
    """Both models trimmed at ``altitude`` (m) and ``airspeed`` (m/s), by default the paper's
    3000 m, 200 m/s (trims in float64, then cast). ``tables="calibrated"`` away from the paper's
    condition: the shipped calibration read at the condition (:func:`jaxflight.point_mass.calibrated_params`),
    fixed for the flight. ``params``: point-mass params of one's own instead of ``tables`` (its
    name is then only a label). ``gains`` (default the shipped ones) are those of the paper's
    condition; away from it the altitude loop's are :func:`scaled_gains` by the dynamic pressures."""
    from jaxflight.autopilot import default_gains

    dt = check_dt(dt)
    altitude, airspeed = float(altitude), float(airspeed)
    rb_params64 = f16.default_params()

    def pick(dtype):
        if params is None:
            return point_mass_params(tables, dtype, altitude=altitude, airspeed=airspeed)
        return _cast(params, dtype)

    pm_params64 = same_program(pick(jnp.float64))
    rb_trim = f16.trim(rb_params64, airspeed, altitude)
    pm_trim = pm.trim(pm_params64, airspeed, altitude)
    from jaxflight.status import describe

    for model, trimmed in (("rigid body", rb_trim), ("point-mass model with these params", pm_trim)):
        if int(trimmed.status) != 0:
            raise ValueError(f"the {model} does not trim at {altitude:g} m, {airspeed:g} m/s: {describe(trimmed.status)}")
    paper_alpha = None
    if (altitude, airspeed) != (ALTITUDE, AIRSPEED):
        paper_alpha = float(f16.air_data(rb_params64, f16.trim(rb_params64, AIRSPEED, ALTITUDE).state).alpha)
    dtype = jnp.float32 if float32 else jnp.float64
    cast = lambda tree: _cast(tree, dtype)  # noqa: E731
    gains = default_gains() if gains is None else gains
    if paper_alpha is not None:
        q_ratio = _dynamic_pressure(rb_params64, ALTITUDE, AIRSPEED) / _dynamic_pressure(rb_params64, altitude, airspeed)
        gains = scaled_gains(gains, q_ratio)
    return Setup(
        rb_params=f16.default_params(dtype), pm_params=same_program(pick(dtype)), gains=gains.astype(dtype),
        rb_trim=cast(rb_trim), pm_trim=cast(pm_trim), dtype=dtype, dt=dt, tables=tables,
        altitude=altitude, airspeed=airspeed, paper_alpha=paper_alpha,
    )  # fmt: skip


def _dynamic_pressure(rb_params: f16.F16Params, altitude: float, airspeed: float) -> float:
    """Pa, in the rigid body's atmosphere, at ``altitude`` (m) and ``airspeed`` (m/s)."""
    from jaxflight import atmosphere

    density = atmosphere.evaluate(rb_params.atmosphere, jnp.asarray(altitude, jnp.float64)).density
    return 0.5 * float(density) * float(airspeed) ** 2


def scaled_gains(gains: Gains, q_ratio: float) -> Gains:
    """``gains`` with the altitude loop's ``k_h`` and ``k_h_i`` (rad of alpha command per m, per
    m s of altitude error) times ``q_ratio``, the paper's dynamic pressure over the condition's, so
    that a metre of altitude error asks for the same lift change, and so the same load factor
    change, where the lift curve is straight (the rule of :func:`scaled_alpha`). Unscaled, the
    loop tuned at the paper's condition is a different maneuver where the dynamic pressure is low
    (an oscillation of hundreds of metres at the grid's slow, high corner; the figures are in
    benchmarks/README.md, "The fidelity map with the altitude loop scaled")."""
    q = jnp.asarray(q_ratio, jnp.result_type(gains.k_h))
    return gains.replace(k_h=gains.k_h * q, k_h_i=gains.k_h_i * q)


def _cast(tree, dtype):
    """``tree`` with its floating-point arrays in ``dtype``."""
    return jax.tree.map(lambda a: jnp.asarray(a, dtype) if jnp.issubdtype(jnp.result_type(a), jnp.floating) else a, tree)


def _float64(tree):
    """``tree`` with its floating-point arrays in float64 (trims and linearisations run in float64)."""
    return _cast(tree, jnp.float64)


def _numpy(tree):
    return jax.tree.map(np.asarray, tree)


# --------------------------------------------------------------------------- engine


def run_engine(s: Setup) -> dict:
    """Fig. 2: the F100's power lag after a throttle step, at 3000 m and 200 m/s."""
    from jaxflight import atmosphere, engine

    n = round(15.0 / s.dt)
    t = np.arange(n + 1) * s.dt
    throttle = np.where(t[:-1] >= STEP_TIME - 1e-9, 1.0, float(s.rb_trim.controls.throttle))
    mach = s.airspeed / float(atmosphere.evaluate(s.rb_params.atmosphere, jnp.asarray(s.altitude, s.dtype)).speed_of_sound)

    def field(_t, power, u):
        return engine.power_rate(power, engine.commanded_power(u))

    traj = jax.jit(integrate.rollout, static_argnames=("vector_field", "dt", "n_steps"))(
        field, s.rb_trim.state.power, jnp.asarray(throttle, s.dtype), dt=s.dt, n_steps=n
    )
    power = np.asarray(traj.state)
    command = np.asarray(engine.commanded_power(jnp.asarray(np.append(throttle, throttle[-1]), s.dtype)))
    thrust = np.asarray(engine.thrust(s.rb_params.engine, jnp.asarray(power, s.dtype), jnp.asarray(s.altitude, s.dtype), jnp.asarray(mach, s.dtype)))
    return {"time": t, "throttle": np.append(throttle, throttle[-1]), "power_command": command, "power": power,
            "thrust": thrust, "mach": mach}  # fmt: skip


# --------------------------------------------------------------------------- steps


def _step_channels(s: Setup, name: str, model: str) -> dict:
    if model == "rigid_body":
        base = dict(alpha=s.rb_alpha, beta=0.0, phi=0.0, speed=s.airspeed, thrust=s.rb_thrust)
    else:
        c = s.pm_trim.command
        base = dict(alpha=float(c.alpha), beta=0.0, phi=float(c.phi), speed=s.airspeed, thrust=float(c.thrust))
    ch = dict(base)
    ch[name] = [(0.0, base[name]), (STEP_TIME, STEP_TARGETS[name])]
    if name == "thrust":
        ch["speed_hold"] = 0.0
    return ch


STEP_TARGETS = pm.paper_step_commands()
"""The commands of the paper's step responses (rad, rad, rad, m/s, N)."""
STEP_RESPONSE = {"alpha": "alpha", "phi": "phi", "beta": "beta", "speed": "V", "thrust": "thrust"}
"""The FlightPath field that answers each step."""


def _fly(s: Setup, model: str, scheds: Schedule, initial, ap, winds: Wind) -> ClosedLoopResult:
    """A vmapped batch of closed-loop flights of ``model`` (``"rigid_body"`` or ``"point_mass"``),
    everything per flight. The steps and the maneuvers both fly through here, the steps as long as
    the maneuvers: five flights of MANEUVER_DURATION either way, so they share one compiled
    program per model (flying costs a tenth of a second; compiling a second program ~10 s)."""
    if model == "rigid_body":
        fly, params = fly_rigid_body, s.rb_params
    else:
        fly, params = fly_point_mass, s.pm_params
    run = jax.vmap(lambda sc, x, a, w: fly(params, s.gains, x, sc, autopilot=a, wind=w, dt=s.dt))
    return run(scheds, initial, ap, winds)


def _until(result: ClosedLoopResult, n_steps: int) -> ClosedLoopResult:
    """The first ``n_steps`` steps of one flight's (NumPy) result, its status only if it arose by then."""
    traj = result.trajectory
    cut = lambda tree, n: jax.tree.map(lambda a: a[:n], tree)  # noqa: E731
    late = not np.isnan(traj.status_time) and traj.status_time > traj.time[n_steps] + 1e-9
    traj = traj.replace(time=traj.time[: n_steps + 1], state=cut(traj.state, n_steps + 1), control=cut(traj.control, n_steps),
                        status=np.zeros_like(traj.status) if late else traj.status,
                        status_time=np.full_like(traj.status_time, np.nan) if late else traj.status_time)  # fmt: skip
    return ClosedLoopResult(trajectory=traj, path=cut(result.path, n_steps + 1), commands=cut(result.commands, n_steps + 1))


def run_steps(s: Setup, names: tuple[str, ...]) -> dict:
    """Step responses of both models (one vmapped batch per model, flown MANEUVER_DURATION and
    kept for STEP_DURATION: see :func:`_fly`)."""
    if not names:
        return {}
    out = {name: {} for name in names}
    calm = Wind.constant(*(jnp.zeros(len(names), s.dtype),) * 3)
    start = {"rigid_body": (s.rb_trim.state, rigid_body_autopilot_state(s.gains, s.rb_trim.controls)),
             "point_mass": (s.pm_trim.state, zero_autopilot_state(s.dtype))}  # fmt: skip
    for model in ("rigid_body", "point_mass"):
        scheds = stack([schedule(MANEUVER_DURATION, s.dt, **_step_channels(s, n, model)) for n in names])
        x, ap = (stack([tree] * len(names)) for tree in start[model])
        result = _numpy(_fly(s, model, scheds, x, ap, calm))
        for i, n in enumerate(names):
            out[n][model] = _until(jax.tree.map(lambda a: a[i], result), round(STEP_DURATION / s.dt))
    return out


# --------------------------------------------------------------------------- maneuvers


def _deg(x):
    return math.radians(x)


def crab_sideslip(airspeed: float, crosswind_east: float) -> tuple[float, float, float]:
    """(beta, air-relative heading, ground speed) of straight flight north at
    ``airspeed`` (m/s) with the body into the relative wind, in a wind
    blowing towards east at ``crosswind_east`` m/s. beta is of the body
    against the inertial velocity (rad), the point-mass model's state."""
    ground = math.sqrt(airspeed**2 - crosswind_east**2)
    heading = math.atan2(-crosswind_east, ground)  # air velocity = ground velocity - wind
    return -heading, heading, ground


def scaled_alpha(s: Setup, alpha: float) -> float:
    """The angle-of-attack command (rad) at the setup's condition that asks for the load-factor
    change that ``alpha`` (rad) asks for at the paper's condition: the rigid body's level-trim
    alpha at the condition plus the paper's offset from its own trim alpha, scaled by the
    dynamic pressures (paper's over the condition's), so that the lift change, and so the load
    factor change, is the same where the lift curve is straight. ``alpha`` itself at the
    paper's condition."""
    if s.paper_alpha is None:
        return alpha
    return s.rb_alpha + (alpha - s.paper_alpha) * s.dynamic_pressure(ALTITUDE, AIRSPEED) / s.dynamic_pressure()


def _maneuver_inputs(s: Setup, name: str, commands: dict | None = None):
    """(pm schedule channels, pm initial, pm autopilot, rb initial, rb autopilot, wind vector, rb track hold);
    a name in ``commands`` is flown as maneuvers 1 and 2 are (from level trim, calm, no outer loops)
    with those schedule channels (rad, s). Away from the paper's condition the alpha commands of
    maneuvers 1 and 2 are :func:`scaled_alpha`; bank, sideslip and heading commands are the paper's."""
    n = round(MANEUVER_DURATION / s.dt)
    t = np.arange(n) * s.dt
    gains = s.gains
    pm_x, rb_x = s.pm_trim.state, s.rb_trim.state
    pm_ap = zero_autopilot_state(s.dtype)
    rb_ap = rigid_body_autopilot_state(gains, s.rb_trim.controls)
    wind = (0.0, 0.0, 0.0)
    track_hold = 0.0
    if commands is not None and name in commands:
        ch = dict(speed=s.airspeed, **commands[name])
    elif name == "maneuver_1":
        ch = dict(alpha=scaled_alpha(s, _deg(2.5)), beta=0.0, speed=s.airspeed,
                  phi=[(0.0, 0.0), (2.0, _deg(-45)), (22.0, _deg(45)), (42.0, _deg(-45))])  # fmt: skip
    elif name == "maneuver_2":
        ch = dict(alpha=scaled_alpha(s, _deg(1.25)), phi=0.0, speed=s.airspeed,
                  beta=[(0.0, 0.0), (5.0, _deg(-5)), (25.0, _deg(5)), (45.0, 0.0)])  # fmt: skip
    elif name == "maneuver_3":
        ch = dict(alpha=0.0, beta=0.0, speed=s.airspeed, altitude=s.altitude, altitude_hold=1.0, heading_hold=1.0,
                  heading=[(0.0, 0.0), (5.0, _deg(30)), (40.0, 0.0)])  # fmt: skip
        # "the initial value of alpha in both models is 0" (paper, Fig. 26): level flight at alpha = 0
        pm_x = pm_x.replace(alpha=jnp.zeros_like(pm_x.alpha), phi=jnp.zeros_like(pm_x.phi))
        speed = jnp.hypot(rb_x.u, rb_x.w)
        rb_x = rb_x.replace(u=speed, w=jnp.zeros_like(speed), theta=jnp.zeros_like(speed))
        track_hold = 1.0
    elif name in ("crab", "wing_low"):
        beta_crab, heading, ground = crab_sideslip(s.airspeed, -CROSSWIND)
        wind = (0.0, -CROSSWIND, 0.0)
        descent = np.where(t >= APPROACH_START, (t - APPROACH_START) * ground * math.tan(_deg(GLIDE_SLOPE_DEG)), 0.0)
        beta = beta_crab if name == "crab" else [(0.0, beta_crab), (APPROACH_START, 0.0)]
        ch = dict(alpha=0.0, beta=beta, speed=ground, altitude=s.altitude - descent, altitude_hold=1.0, heading_hold=1.0,
                  heading=0.0, track=0.0, track_steer=1.0)  # fmt: skip
        # the setup's own params (calibrate.validate flies params of its own)
        pm_x = pm.trim(_float64(s.pm_params), s.airspeed, s.altitude, heading=heading, wind=Wind.constant(*wind)).state
        pm_x = jax.tree.map(lambda a: jnp.asarray(a, s.dtype), pm_x)
        rb_x = jax.tree.map(lambda a: jnp.asarray(a, s.dtype),
                            f16.trim(f16.default_params(), s.airspeed, s.altitude, heading=heading, wind=Wind.constant(*wind)).state)  # fmt: skip
        # the altitude loop's integrator starts at each model's trim alpha
        pm_ap = pm_ap.replace(altitude_int=jnp.asarray(float(s.pm_trim.command.alpha) / float(gains.k_h_i), s.dtype),
                              heading_int=jnp.asarray(float(s.pm_trim.command.phi) / float(gains.k_psi_i), s.dtype))  # fmt: skip
        rb_ap = rb_ap.replace(altitude_int=jnp.asarray(s.rb_alpha / float(gains.k_h_i), s.dtype))
        track_hold = 1.0
    else:
        raise KeyError(name)
    return ch, pm_x, pm_ap, rb_x, rb_ap, wind, track_hold


def run_maneuvers(s: Setup, names: tuple[str, ...], commands: dict | None = None) -> dict:
    """The maneuvers: the point-mass model first (one vmapped batch), then the
    rigid body with the commands the point-mass run produced. ``commands``: more
    maneuvers by name, each flown as maneuvers 1 and 2 are, with these schedule
    channels (e.g. ``{"bank_30": dict(alpha=0.035, phi=[(0.0, 0.0), (3.0, 0.52)])}``, rad, s)."""
    if not names:
        return {}
    unknown = [n for n in names if n not in MANEUVERS and n not in (commands or {})]
    if unknown:
        raise KeyError(f"unknown maneuver(s) {unknown}: choose from {list(MANEUVERS)} or give their commands")
    inputs = [_maneuver_inputs(s, n, commands) for n in names]
    n_steps = round(MANEUVER_DURATION / s.dt)
    pm_scheds = stack([schedule(MANEUVER_DURATION, s.dt, **i[0]) for i in inputs])
    winds = Wind.constant(*(jnp.asarray([i[5][k] for i in inputs], s.dtype) for k in range(3)))
    pm_res = _fly(s, "point_mass", pm_scheds, stack([i[1] for i in inputs]), stack([i[2] for i in inputs]), winds)
    # the rigid body: the point-mass model's bank command, its track as y_c;
    # its own altitude loop and speed law
    track_hold = jnp.asarray([i[6] for i in inputs], s.dtype)[:, None] * jnp.ones((1, n_steps), s.dtype)
    rb_scheds = pm_scheds.replace(
        phi=pm_res.commands.phi[:, :n_steps], heading_hold=jnp.zeros_like(pm_scheds.heading_hold),
        track=pm_res.path.y[:, :n_steps], track_hold=track_hold, track_steer=jnp.zeros_like(track_hold),
    )  # fmt: skip
    rb_res = _fly(s, "rigid_body", rb_scheds, stack([i[3] for i in inputs]), stack([i[4] for i in inputs]), winds)
    pm_np, rb_np = _numpy(pm_res), _numpy(rb_res)
    out = {}
    for k, n in enumerate(names):
        out[n] = {
            "point_mass": jax.tree.map(lambda a: a[k], pm_np),
            "rigid_body": jax.tree.map(lambda a: a[k], rb_np),
            "schedule": jax.tree.map(lambda a: np.asarray(a[k]), pm_scheds),
            "wind": inputs[k][5],
        }
    return out


def run(names: tuple[str, ...], dt: float = 0.01, float32: bool = False, progress: Callable[[str], None] | None = None,
        gains: Gains | None = None, tables: str = "calibrated", params: pm.Params | pm.ScheduledParams | None = None) -> dict:  # fmt: skip
    """Run the named experiments with the point-mass ``tables`` (:data:`TABLES`), or with point-mass
    ``params`` of one's own; returns {name: results} (NumPy arrays)."""
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"unknown experiment(s) {unknown}; choose from {list(EXPERIMENTS)}")
    note = progress or (lambda _msg: None)
    check_dt(dt)
    if gains is None:
        check_dt_stable(dt)
    note("trimming both models")
    s = setup(dt, float32, gains, tables, params=params)
    if gains is not None:
        check_dt_stable(dt, s)
    results = {}
    if "engine" in names:
        note("engine step (Fig. 2)")
        results["engine"] = run_engine(s)
    steps = tuple(n for n in names if n in STEPS)
    if steps:
        note(f"step responses ({', '.join(steps)}): compiling both closed loops (a first run only), then flying")
        results.update(run_steps(s, steps))
    maneuvers = tuple(n for n in names if n in MANEUVERS)
    if maneuvers:
        note(f"maneuvers ({', '.join(maneuvers)}): compiling (a first run only), then flying")
        results.update(run_maneuvers(s, maneuvers))
    results["_setup"] = s
    return results


__all__ = ["EXPERIMENTS", "MANEUVERS", "STEPS", "TABLES", "point_mass_params", "run"]
