"""The closed-loop task of both models: the autopilots of the comparison study.

``[maneuver] kind = "autopilot"`` (``[sweep] model = "point_mass"`` or
``"rigid_body"``): the aircraft is trimmed for straight flight at the
sample's ``[initial]`` condition in its mean wind, then flown under the
autopilots of :mod:`jaxflight.autopilot` (the rigid body's inner loops, the
speed law of both models and the outer loops) with commands over time::

    [maneuver]
    kind = "autopilot"
    interpolation = "step"            # each value held until the next time (or "linear")
    time = [0.0, 5.0, 40.0]           # s, increasing, from 0
    heading_deg = [0.0, 30.0, 0.0]    # course command: the heading loop sets the bank
    delta_altitude = [0.0, 0.0, 0.0]  # m above the trim's altitude: the altitude loop adds to alpha

Commands, each a list with one value per time (absolute, or ``delta_*``
relative to the trim's value; not given: the trim's value held):

* ``alpha_deg`` / ``delta_alpha_deg``, ``beta_deg`` / ``delta_beta_deg``,
  ``phi_deg`` / ``delta_phi_deg``: the inner-loop commands (deg);
* ``speed`` / ``delta_speed`` (m/s): the speed law's inertial speed command
  (default: hold the trim's inertial speed); or ``thrust`` /
  ``delta_thrust`` (N) instead of the speed law;
* ``altitude`` / ``delta_altitude`` (m): closes the altitude loop;
* ``heading_deg`` (deg, course over the ground): closes the heading loop
  (the bank command comes from it; not together with ``phi_deg``);
* ``track`` (m, east): a lateral-position command; with ``heading_deg`` the
  heading loop steers back to the line y = track (``track_steer``), and
  ``track_sideslip = true`` adds the k_r3 (y_c - y) loop to the sideslip
  command (the paper's Eq. 39).

``[params]``: ``mass`` (kg) for both models; ``xcg`` (fraction of the mean
aerodynamic chord) for the rigid body (the inertia is kept); the time
constants and table factors for the point-mass model. ``tables = "scheduled"`` (point mass only)
flies the shipped calibration followed along the flight instead of Table 1
(:data:`jaxflight.sweep._point_mass.TABLES`).

Both models store the flight path (:data:`STATE_UNITS`); the rigid body also its surface commands
and throttle (:data:`SURFACE_UNITS`: ``final_elevator`` ..., and the largest magnitudes
``peak_elevator``, ``peak_aileron``, ``peak_rudder``, rad). :func:`autopilot_settings` builds a
``[maneuver]`` table's settings from arrays (what :meth:`RobustSchedule.rigid_body_sweep
<jaxflight.optimize.RobustSchedule.rigid_body_sweep>` flies).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import f16
from jaxflight import point_mass as pm
from jaxflight.autopilot import (
    SCHEDULE_FIELDS,
    Schedule,
    default_gains,
    fly_point_mass,
    fly_rigid_body,
    rigid_body_autopilot_state,
    zero_autopilot_state,
)
from jaxflight.sweep import _point_mass
from jaxflight.sweep._config import Field, Locator, check_keys
from jaxflight.sweep._tasks import Flight, Sample, Timing, as_dtype, envelope_of, register_task

DEG = math.pi / 180.0
CHANNELS = {
    # key stem: (schedule field, factor from the file's unit to SI, may be relative to the trim)
    "alpha_deg": ("alpha", DEG, True),
    "beta_deg": ("beta", DEG, True),
    "phi_deg": ("phi", DEG, True),
    "speed": ("speed", 1.0, True),
    "thrust": ("thrust", 1.0, True),
    "altitude": ("altitude", 1.0, True),
    "heading_deg": ("heading", DEG, False),
    "track": ("track", 1.0, False),
}
"""Command keys of ``[maneuver]`` (each also as ``delta_<key>`` where relative)."""

INITIAL = {name: _point_mass.INITIAL[name] for name in ("airspeed", "altitude", "gamma_deg", "heading_deg", "track_deg")}

RIGID_BODY_PARAMS = {
    "mass": Field("kg", 1000.0, 50000.0, description="aircraft mass (the inertia is kept)"),
    "xcg": Field("", 0.1, 0.6, description="centre-of-gravity position, fraction of the mean aerodynamic chord (book: 0.35)"),
}

STATE_UNITS = {
    "V": "m/s", "gamma": "rad", "psi": "rad", "x": "m", "y": "m", "h": "m", "alpha": "rad", "beta": "rad", "phi": "rad",
    "thrust": "N", "airspeed": "m/s",
}  # fmt: skip
"""The stored state: the :class:`~jaxflight.FlightPath` fields both models share."""

SURFACE_UNITS = {"elevator": "rad", "aileron": "rad", "rudder": "rad", "throttle": ""}
"""The rigid body's stored surface commands (rad) and throttle (0-1), beside :data:`STATE_UNITS`."""
RIGID_BODY_STATE_UNITS = {**STATE_UNITS, **SURFACE_UNITS}


def parse(document: dict, loc: Locator, duration: float) -> tuple:
    """Validate ``[maneuver]`` into ``(interpolation, times, commands, track_sideslip)``,
    ``commands = ((field, is_offset, values_SI), ...)``."""
    _point_mass.check_initial(document, loc)
    table = {k: v for k, v in document["maneuver"].items() if k != "kind"}
    keys = {"interpolation", "time", "track_sideslip"} | set(CHANNELS) | ({"tables"} if document["sweep"].get("model") == "point_mass" else set())
    keys |= {f"delta_{k}" for k, (_, _, relative) in CHANNELS.items() if relative}
    check_keys(loc, ("maneuver",), table, keys, '[maneuver] kind = "autopilot"')
    interpolation, times = _point_mass.parse_times(loc, table, duration, default="step")
    track_sideslip = table.get("track_sideslip", False)
    if not isinstance(track_sideslip, bool):
        raise loc.error(("maneuver", "track_sideslip"), "must be true or false")
    commands = []
    for stem, (field, factor, relative) in CHANNELS.items():
        given = [k for k in (stem, f"delta_{stem}") if k in table]
        if len(given) == 2:
            raise loc.error(("maneuver", given[1]), f"give {given[0]} (absolute) or {given[1]} (offset from the trim), not both")
        if not given:
            continue
        key = given[0]
        unit = "deg" if stem.endswith("_deg") else {"speed": "m/s", "thrust": "N", "altitude": "m", "track": "m"}[stem]
        values = _point_mass.parse_values(loc, table, key, times, unit)
        if not key.startswith("delta_"):
            if field == "thrust" and min(values) < 0:
                raise loc.error(("maneuver", key), "thrust commands must be >= 0 N")
            if field == "speed" and min(values) <= 0:
                raise loc.error(("maneuver", key), "speed commands must be > 0 m/s")
        commands.append((field, key.startswith("delta_"), tuple(v * factor for v in values)))
    fields = {c[0] for c in commands}
    if {"speed", "thrust"} <= fields:
        raise loc.error(("maneuver", "thrust"), "give a speed command (the speed law) or a thrust command, not both")
    if {"heading", "phi"} <= fields:
        raise loc.error(("maneuver", "phi_deg" if "phi_deg" in table else "delta_phi_deg"),
                        "the heading loop sets the bank command: give heading_deg or a bank command, not both")  # fmt: skip
    if track_sideslip and "track" not in fields:
        raise loc.error(("maneuver", "track_sideslip"), "needs a track command (m, east)")
    tables = _point_mass.tables_setting(document, loc) if document["sweep"].get("model") == "point_mass" else ()
    return (interpolation, times, tuple(commands), track_sideslip) + tables


def autopilot_settings(times, commands: dict, *, interpolation: str = "step", offsets: bool = True,
                       track_sideslip: bool = False) -> tuple:
    """The settings of an ``"autopilot"`` sweep (what its ``[maneuver]`` table parses to), for
    ``sweep.replace(maneuver="autopilot", settings=...)`` or :func:`jaxflight.sweep.fly`.

    Args:
        times: knot times (s), from 0, increasing.
        commands: field -> one value per knot, in SI: ``"alpha"``, ``"beta"``, ``"phi"`` (rad),
            ``"speed"`` (m/s), ``"thrust"`` (N), ``"altitude"`` (m), and absolute only
            ``"heading"`` (rad) and ``"track"`` (m east).
        interpolation: ``"step"`` (each value held until the next knot) or ``"linear"``.
        offsets: the relative fields' values are offsets from the trim's (``delta_*`` in a
            file), else absolute.
        track_sideslip: add the lateral-position loop to the sideslip command (needs ``"track"``).
    """
    if interpolation not in ("linear", "step"):
        raise ValueError(f'interpolation must be "linear" or "step", got {interpolation!r}')
    fields = {f: relative for f, _, relative in CHANNELS.values()}
    unknown = set(commands) - set(fields)
    if unknown:
        raise ValueError(f"unknown command fields {sorted(unknown)}; the autopilot's are {list(fields)}")
    if {"speed", "thrust"} <= set(commands):
        raise ValueError("give a speed command (the speed law) or a thrust command, not both")
    if {"heading", "phi"} <= set(commands):
        raise ValueError("the heading loop sets the bank command: give a heading or a bank command, not both")
    if track_sideslip and "track" not in commands:
        raise ValueError("track_sideslip needs a track command (m, east)")
    times = tuple(float(t) for t in times)
    if not times or times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
        raise ValueError(f"times must start at 0 s and increase strictly, got {times}")
    ordered = []
    for field, relative in fields.items():
        if field not in commands:
            continue
        values = tuple(float(v) for v in np.asarray(commands[field], np.float64).ravel())
        if len(values) != len(times) or not all(math.isfinite(v) for v in values):
            raise ValueError(f"commands[{field!r}] must be one finite value per knot ({len(times)}), got {commands[field]!r}")
        ordered.append((field, bool(offsets and relative), values))
    return (interpolation, times, tuple(ordered), bool(track_sideslip))


def _per_step(interpolation: str, times: tuple, values: tuple, timing: Timing, dtype) -> jnp.ndarray:
    t = jnp.arange(timing.n_steps, dtype=dtype) * timing.dt
    return _point_mass.schedule_at(interpolation, jnp.asarray(times, dtype), jnp.asarray(values, dtype), t)


def _schedules(settings: tuple, timing: Timing, trim: dict) -> tuple[Schedule, Schedule]:
    """(per-step schedule shared by the batch, per-sample scalar offsets from the trim)."""
    interpolation, times, commands, track_sideslip = settings[:4]
    dtype = as_dtype(timing)
    given = {field: (offset, values) for field, offset, values in commands}
    zeros = jnp.zeros(timing.n_steps, dtype)
    ones = jnp.ones(timing.n_steps, dtype)
    steps, shift = {}, {}
    for field in SCHEDULE_FIELDS:
        steps[field], shift[field] = zeros, jnp.zeros((), dtype)
    for field in ("alpha", "beta", "phi", "speed", "thrust", "altitude"):
        offset, values = given.get(field, (True, None))
        if values is not None:
            steps[field] = _per_step(interpolation, times, values, timing, dtype)
        if offset:
            shift[field] = jnp.asarray(trim[field], dtype)
    for field in ("heading", "track"):
        if field in given:
            steps[field] = _per_step(interpolation, times, given[field][1], timing, dtype)
    steps["speed_hold"] = zeros if "thrust" in given else ones
    steps["altitude_hold"] = ones if "altitude" in given else zeros
    steps["heading_hold"] = ones if "heading" in given else zeros
    steps["track_steer"] = ones if ("track" in given and "heading" in given) else zeros
    steps["track_hold"] = ones if track_sideslip else zeros
    return Schedule(**steps), Schedule(**shift)


@functools.lru_cache(maxsize=2)
def _rigid_body_params(dtype: str) -> f16.F16Params:
    with jax.ensure_compile_time_eval():
        return f16.default_params(jnp.dtype(dtype))


@functools.lru_cache(maxsize=2)
def _gains(dtype: str):
    with jax.ensure_compile_time_eval():
        return default_gains().astype(jnp.dtype(dtype))


def _closed_loop(fly, params, gains, initial, autopilot, trim_values: dict, trim_status, at, settings, sample, timing,
                 surfaces: bool = False) -> Flight:
    """Fly ``fly`` (``autopilot.fly_point_mass`` or ``fly_rigid_body``) from ``initial`` with the
    settings' schedule and the trim offsets ``trim_values``; ``at(state, commands, t)`` gives
    (load factor, envelope limit code) at the saved times. ``surfaces``: also store the
    surface commands and throttle (:data:`SURFACE_UNITS`)."""
    steps, shift = _schedules(settings, timing, trim_values)
    result = fly(
        params, gains, initial, steps, autopilot=autopilot, wind=sample.wind, dt=timing.dt, save_every=timing.save_every,
        checkpoint=timing.checkpoint, check_envelope=False, offset=shift,
    )  # fmt: skip
    load_factor, limit = jax.vmap(at)(result.trajectory.state.aircraft, result.commands, result.time)
    traj, path = result.trajectory, result.path
    state = {name: getattr(path, name) for name in STATE_UNITS}
    if surfaces:
        state.update({name: getattr(result.commands, name) for name in SURFACE_UNITS})
    return Flight(
        time=traj.time, state=state, load_factor=load_factor,
        envelope=envelope_of(limit), status=traj.status, status_time=traj.status_time,
        trim_status=trim_status.astype(jnp.int32), limit=limit,
    )  # fmt: skip


def _autopilot_start(gains, ap, settings: tuple, trim_phi):
    """Outer-loop integrators as after a trim: the heading loop's integral holds the trim's bank."""
    fields = {c[0] for c in settings[2]}
    if "heading" in fields:
        ap = ap.replace(heading_int=trim_phi / gains.k_psi_i)
    return ap


def _initial(sample: Sample):
    x = sample.inputs
    airspeed, altitude, gamma = x["initial_airspeed"], x["initial_altitude"], x["initial_gamma"]
    return airspeed, altitude, gamma, _point_mass.initial_heading(sample, airspeed, altitude, gamma)


def fly_point_mass_task(settings: tuple, sample: Sample, timing: Timing) -> Flight:
    """Trim the point-mass model, then fly it under the speed law and outer loops (one aircraft)."""
    params, gains = _point_mass.sample_params(sample, timing.dtype, *settings[4:]), _gains(timing.dtype)
    airspeed, altitude, gamma, heading = _initial(sample)
    trim = pm.trim(params, airspeed, altitude, gamma=gamma, heading=heading, wind=sample.mean_wind)
    c = trim.command
    values = dict(alpha=c.alpha, beta=c.beta, phi=c.phi, speed=trim.state.V, thrust=c.thrust, altitude=altitude)
    ap = _autopilot_start(gains, zero_autopilot_state(as_dtype(timing)), settings, c.phi)

    def at(s, c, t):
        command = pm.Command(c.alpha, c.beta, c.phi, c.thrust)
        return pm.outputs(params, s, command, sample.wind, t).load_factor, pm.envelope_limit(params, s, sample.wind, t)

    return _closed_loop(fly_point_mass, params, gains, trim.state, ap, values, trim.status, at, settings, sample, timing)


def _rigid_body_initial(params, sample: Sample, airspeed, altitude, gamma, heading):
    """The straight-flight trim at ``heading`` (rad) in the mean wind at the start (its inertial
    velocity the air velocity plus that wind)."""
    trim = f16.trim(params, airspeed, altitude, gamma=gamma, heading=heading, wind=sample.mean_wind)
    return trim, trim.state


def fly_rigid_body_task(settings: tuple, sample: Sample, timing: Timing) -> Flight:
    """Trim the F-16, then fly it under its inner loops, speed law and outer loops (one aircraft)."""
    x = sample.inputs
    params, gains = _rigid_body_params(timing.dtype), _gains(timing.dtype)
    params = params.replace(**{name: x[f"params_{name}"] for name in RIGID_BODY_PARAMS if f"params_{name}" in x})
    airspeed, altitude, gamma, heading = _initial(sample)
    trim, initial = _rigid_body_initial(params, sample, airspeed, altitude, gamma, heading)
    path = f16.flight_path_at(params, initial)
    speed, alpha, beta, phi = path.V, path.alpha, path.beta, path.phi
    thrust = f16.outputs(params, trim.state, trim.controls).thrust
    values = dict(alpha=alpha, beta=beta, phi=phi, speed=speed, thrust=thrust, altitude=altitude)
    ap = _autopilot_start(gains, rigid_body_autopilot_state(gains, trim.controls, phi), settings, phi)

    def at(s, c, t):
        controls = f16.Controls(c.throttle, c.elevator, c.aileron, c.rudder)
        return f16.outputs(params, s, controls, sample.wind, t).load_factor, f16.envelope_limit(params, s, sample.wind, t)

    return _closed_loop(fly_rigid_body, params, gains, initial, ap, values, trim.status, at, settings, sample, timing,
                        surfaces=True)


register_task(
    "autopilot", fly_point_mass_task, model="point_mass", parse=parse, initial=INITIAL, params=_point_mass.PARAMS,
    state_units=STATE_UNITS,
    description="point-mass model: trim, then closed loop (speed law, altitude, heading and track loops)",
)  # fmt: skip
register_task(
    "autopilot", fly_rigid_body_task, model="rigid_body", parse=parse, initial=INITIAL, params=RIGID_BODY_PARAMS,
    state_units=RIGID_BODY_STATE_UNITS,
    description="rigid-body F-16: trim, then closed loop (inner loops, speed law, altitude, heading and track loops)",
)  # fmt: skip
