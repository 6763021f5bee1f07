"""The point-mass model's open-loop task: a command schedule from a trim.

``[maneuver] kind = "schedule"``: the aircraft is trimmed
(:func:`jaxflight.point_mass.trim`) at the sample's ``[initial]`` condition in
its mean wind, then flown with commands that follow a schedule over time::

    [maneuver]
    kind = "schedule"
    interpolation = "linear"          # or "step" (each value held until the next time)
    time = [0.0, 10.0, 12.0, 40.0]    # s, increasing, from 0
    phi_deg = [0.0, 0.0, 30.0, 30.0]  # bank command, deg
    delta_alpha_deg = [0, 0, 1, 1]    # angle-of-attack command, deg above the trim's
    delta_thrust = [0, 0, 2000, 2000] # thrust command, N above the trim's

Each of alpha, beta, phi (``*_deg``, deg) and thrust (N) is given absolute
(``phi_deg``, ``thrust``) or as an offset from the trim's command
(``delta_phi_deg``, ``delta_thrust``), or not at all (the trim's value held).
``time = [0.0]`` with no commands holds the trim. Commands are held over
each RK4 step (zero-order hold), evaluated at the step's start.

``tables = "scheduled"`` flies the shipped calibration followed along the flight instead of the
paper's Table 1 (:data:`TABLES`; the ``autopilot`` task of the point mass takes it too).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import point_mass as pm
from jaxflight._numerics import safe_arcsin
from jaxflight.sweep._config import Field, Locator, check_keys, parse_value
from jaxflight.sweep._tasks import Flight, Sample, Timing, as_dtype, envelope_of, register_task

COMMANDS = {"alpha": math.pi / 180.0, "beta": math.pi / 180.0, "phi": math.pi / 180.0, "thrust": 1.0}
"""Command fields and the factor from their TOML unit (deg, N) to SI."""

INITIAL = {
    "airspeed": Field("m/s", 30.0, 400.0, required=True, description="airspeed of the trim"),
    "altitude": Field("m", 0.0, 15240.0, required=True, description="altitude of the trim"),
    "gamma_deg": Field("deg", -30.0, 30.0, default=0.0, description="flight-path angle relative to the air"),
    "heading_deg": Field("deg", -360.0, 720.0, description="course relative to the air at t = 0 (default 0)"),
    "track_deg": Field("deg", -360.0, 720.0, description="ground track at t = 0: the heading is corrected for the mean wind"),
    "bank_deg": Field("deg", -80.0, 80.0, description="bank angle of a trimmed turn (default: straight flight)"),
}

PARAMS = {
    "mass": Field("kg", 1000.0, 50000.0, description="aircraft mass"),
    "tau_alpha": Field("s", 0.01, 10.0, description="angle-of-attack lag time constant"),
    "tau_beta": Field("s", 0.01, 10.0, description="sideslip lag time constant"),
    "tau_phi": Field("s", 0.01, 10.0, description="bank-angle lag time constant"),
    "cl_scale": Field("", 0.1, 10.0, description="factor on the lift-coefficient table (the point-mass tasks fly Table 1 "
                                                 "as C_L, C_D, C_C converted at its nodes: default_params(tables='wind'))"),
    "cd_scale": Field("", 0.1, 10.0, description="factor on the drag-coefficient table"),
    "cc_scale": Field("", 0.1, 10.0, description="factor on the side-force-coefficient table"),
}

STATE_UNITS = {
    "V": "m/s", "gamma": "rad", "psi": "rad", "x": "m", "y": "m", "h": "m", "alpha": "rad", "beta": "rad", "phi": "rad",
    "power": "percent",
}  # fmt: skip


def parse(document: dict, loc: Locator, duration: float) -> tuple:
    """Validate ``[maneuver]`` (and heading/track of ``[initial]``) into
    ``(interpolation, times, ((field, is_offset, values), ...))`` in SI."""
    check_initial(document, loc)
    table = {k: v for k, v in document["maneuver"].items() if k != "kind"}
    keys = {"interpolation", "time", "tables"} | {f"{p}{c}{'_deg' if c != 'thrust' else ''}" for c in COMMANDS for p in ("", "delta_")}
    check_keys(loc, ("maneuver",), table, keys, '[maneuver] kind = "schedule"')
    interpolation, times = parse_times(loc, table, duration)
    commands = []
    for field, factor in COMMANDS.items():
        suffix = "_deg" if field != "thrust" else ""
        given = [k for k in (f"{field}{suffix}", f"delta_{field}{suffix}") if k in table]
        if len(given) == 2:
            raise loc.error(("maneuver", given[1]), f"give {given[0]} (absolute) or {given[1]} (offset from the trim), not both")
        if not given:
            continue
        key = given[0]
        values = parse_values(loc, table, key, times, "deg" if suffix else "N")
        if field == "thrust" and not key.startswith("delta_") and min(values) < 0:
            raise loc.error(("maneuver", key), "thrust commands must be >= 0 N")
        commands.append((field, key.startswith("delta_"), tuple(v * factor for v in values)))
    return (interpolation, tuple(times), tuple(commands)) + tables_setting(document, loc)


TABLES = ("table1", "scheduled")
"""The tables the point-mass tasks fly, ``[maneuver] tables``: ``"table1"`` (the default: the
paper's Table 1 as C_L, C_D, C_C converted at its nodes, ``default_params(tables="wind")``),
``"scheduled"`` (the shipped calibration followed along the flight,
:func:`jaxflight.point_mass.calibrated_schedule`: interpolated at the current altitude and airspeed,
a sample that leaves its grid ends ``left_envelope`` with limit ``schedule``), or the path of a
calibration file (``jaxflight calibrate --out``; relative to the sweep file's folder): its one
condition's params held for the whole flight, or a file of several conditions followed along the
flight like the shipped schedule (:func:`jaxflight.point_mass.load_schedule`). The ``*_scale``
dispersions scale the tables (every node's), ``mass`` the mass; the ``tau_*`` dispersions are for
params of one condition only (Table 1 or a one-condition file)."""


def _calibration_file(value, base: Path | None = None) -> tuple:
    """``("file", absolute path, the data's sha256, conditions)`` of a calibration file (``ValueError``
    saying why if it is not one); a relative ``value`` is taken from ``base`` (default: here)."""
    path = Path(value).expanduser()
    if not path.is_absolute() and base is not None:
        path = base / path
    doc = pm.read_calibration(path)
    return ("file", str(path.resolve()), doc["sha256"], len(doc["conditions"]))


def tables_setting(document: dict, loc: Locator) -> tuple:
    """``[maneuver] tables`` checked: ``()`` for Table 1 (the settings, and so a sweep's identity, as
    before the option), ``("scheduled",)`` for the schedule, ``("file", path, sha256)`` for a
    calibration file (its data's digest in the sweep's identity)."""
    value = document["maneuver"].get("tables", "table1")
    if not isinstance(value, str) or not value:
        raise loc.error(("maneuver", "tables"), f"must be one of {', '.join(map(repr, TABLES))} or a calibration file's path, got {value!r}")
    if value == "table1":
        return ()
    if value not in TABLES:
        if not value.endswith(".json"):
            raise loc.error(("maneuver", "tables"), f"must be one of {', '.join(map(repr, TABLES))} or a calibration file's path "
                            f"(.json, from jaxflight calibrate --out), got {value!r}")  # fmt: skip
        source = Path(loc.source)
        try:
            setting = _calibration_file(value, source.parent if source.is_file() else None)
            if setting[3] == 1:
                return setting[:3]
            grid = _file_grid(setting[1], setting[2])  # refuses a file whose conditions are no grid
        except ValueError as exc:
            raise loc.error(("maneuver", "tables"), str(exc)) from None
    else:
        grid = _schedule_grid()
    taus = [k for k in document.get("params", {}) if k.startswith("tau_")]
    if taus:
        raise loc.error(("params", taus[0]), f'cannot be dispersed with tables = "{value}" (each node has its own time '
                        'constants): leave it out, or fly tables = "table1"')  # fmt: skip
    hs, vs = grid
    initial = document.get("initial", {})
    for key, grid, unit in (("altitude", hs, "m"), ("airspeed", vs, "m/s")):
        if key not in initial:
            continue  # [initial] says it is required
        for b in parse_value(loc, ("initial", key), initial[key], INITIAL[key]).bounds:
            if math.isfinite(b) and not grid[0] <= b <= grid[-1]:  # a normal's tails: per-sample statuses
                raise loc.error(("initial", key), f"{b:g} {unit} is outside the grid of the scheduled tables ({grid[0]:g}-{grid[-1]:g} "
                                f'{unit}): fly tables = "table1" there')  # fmt: skip
    return ("scheduled",) if value == "scheduled" else setting[:3]


@functools.lru_cache(maxsize=1)
def _schedule_grid() -> tuple[tuple[float, ...], tuple[float, ...]]:
    schedule = _scheduled_params("float64")
    return schedule.altitude.breakpoints, schedule.airspeed.breakpoints


def _file_grid(path: str, sha: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    schedule = _file_params(path, sha, "float64")
    return tuple(schedule.altitude.breakpoints), tuple(schedule.airspeed.breakpoints)


def check_initial(document: dict, loc: Locator) -> None:
    """``[initial]``: a heading or a track, not both."""
    initial = document.get("initial", {})
    if isinstance(initial, dict) and "heading_deg" in initial and "track_deg" in initial:
        raise loc.error(("initial", "track_deg"), "give heading_deg (relative to the air) or track_deg (over the ground), not both")


def parse_times(loc: Locator, table: dict, duration: float, default: str = "linear") -> tuple[str, tuple[float, ...]]:
    """``[maneuver]``'s ``interpolation`` and ``time`` (s) list, validated."""
    interpolation = table.get("interpolation", default)
    if interpolation not in ("linear", "step"):
        raise loc.error(("maneuver", "interpolation"), f'must be "linear" or "step", got {interpolation!r}')
    times = table.get("time", [0.0])
    if not isinstance(times, list) or not times or not all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in times):
        raise loc.error(("maneuver", "time"), "must be a list of times in s, e.g. [0.0, 10.0, 20.0]")
    times = [float(t) for t in times]
    if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])) or not all(math.isfinite(t) for t in times):
        raise loc.error(("maneuver", "time"), "must start at 0 s and increase strictly")
    if times[-1] > duration:
        raise loc.error(("maneuver", "time"), f"ends at {times[-1]:g} s, after the flight ([sweep] duration {duration:g} s)")
    return interpolation, tuple(times)


def parse_values(loc: Locator, table: dict, key: str, times: tuple, unit: str) -> list[float]:
    """A command list of ``[maneuver]``: finite numbers, one per time (in the file's unit)."""
    values = table[key]
    if not isinstance(values, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise loc.error(("maneuver", key), f"must be a list of numbers ({unit}), one per time")
    if len(values) != len(times):
        raise loc.error(("maneuver", key), f"has {len(values)} values for {len(times)} times")
    if not all(math.isfinite(v) for v in values):
        raise loc.error(("maneuver", key), "values must be finite")
    return [float(v) for v in values]


def schedule_settings(times, commands: dict, *, interpolation: str = "linear", offsets: bool = True,
                      tables: str = "table1") -> tuple:
    """The settings of a ``"schedule"`` sweep (what its ``[maneuver]`` table parses to), for
    :func:`jaxflight.sweep.fly` or ``sweep.replace(maneuver="schedule", settings=...)``.

    Args:
        times: knot times (s), from 0, increasing.
        commands: field (``"alpha"``, ``"beta"``, ``"phi"`` in rad, ``"thrust"`` in N) -> one value
            per knot; NumPy or traced JAX arrays (to differentiate a flight by them).
        interpolation: ``"linear"`` or ``"step"``.
        offsets: the values are offsets from the trim's commands (``delta_*`` in a file), else absolute.
        tables: :data:`TABLES`: ``"table1"``, ``"scheduled"`` or a calibration file's path.
    """
    if interpolation not in ("linear", "step"):
        raise ValueError(f'interpolation must be "linear" or "step", got {interpolation!r}')
    if tables in TABLES:
        source = () if tables == "table1" else (tables,)
    elif isinstance(tables, (str, Path)) and str(tables).endswith(".json"):
        source = _calibration_file(tables)[:3]
    else:
        raise ValueError(f"tables must be one of {TABLES} or a calibration file's path (.json), got {tables!r}")
    unknown = set(commands) - set(COMMANDS)
    if unknown:
        raise ValueError(f"unknown command fields {sorted(unknown)}; the schedule's are {list(COMMANDS)}")
    times = tuple(float(t) for t in times)
    if not times or times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
        raise ValueError(f"times must start at 0 s and increase strictly, got {times}")
    for field, values in commands.items():
        shape = np.shape(values) if isinstance(values, (list, tuple)) else jnp.shape(values)
        if shape != (len(times),):
            raise ValueError(f"commands[{field!r}] must have one value per knot ({len(times)}), got shape {shape}")
    def values_of(v):  # concrete values as floats: settings that hash and go into a sweep's identity
        return v if isinstance(v, jax.core.Tracer) else tuple(float(x) for x in np.asarray(v, dtype=np.float64).ravel())

    ordered = tuple((field, offsets, values_of(commands[field])) for field in COMMANDS if field in commands)
    return (interpolation, times, ordered) + source


def schedule_at(interpolation: str, times: jnp.ndarray, values: jnp.ndarray, t: jnp.ndarray) -> jnp.ndarray:
    if interpolation == "linear":
        return jnp.interp(t, times, values)
    k = jnp.clip(jnp.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 1)
    return values[k]


@functools.lru_cache(maxsize=2)
def _default_params(dtype: str) -> pm.Params:
    # built from the data files with NumPy checks: concrete, also when first asked for inside jit
    with jax.ensure_compile_time_eval():
        return pm.default_params(dtype, tables="wind")  # the C_L, C_D, C_C tables cl_scale, cd_scale, cc_scale scale


@functools.lru_cache(maxsize=2)
def _scheduled_params(dtype: str) -> pm.ScheduledParams:
    with jax.ensure_compile_time_eval():
        return pm.calibrated_schedule(dtype)


@functools.lru_cache(maxsize=8)
def _file_params(path: str, sha: str, dtype: str) -> pm.Params | pm.ScheduledParams:
    """A calibration file's params: of its one condition, or a schedule of several (checked to hold
    the data the sweep was read with)."""
    with jax.ensure_compile_time_eval():
        doc = pm.read_calibration(path)
        if doc["sha256"] != sha:
            raise ValueError(f"{path}: the calibration file changed since the sweep was read (its data's sha256 "
                             f"{doc['sha256'][:12]}..., the sweep's {sha[:12]}...): read the sweep again")  # fmt: skip
        if len(doc["conditions"]) == 1:
            return pm.load_params(path, dtype=jnp.dtype(dtype))
        return pm.load_schedule(path, dtype=jnp.dtype(dtype))


def sample_params(sample: Sample, dtype: str, tables: str = "table1", *source) -> pm.Params | pm.ScheduledParams:
    """The params of one sample: the ``tables`` (:data:`TABLES`; ``"file"`` with the file's path and
    sha256 as ``source``) with the sample's dispersions."""
    x = sample.inputs
    params = None
    if tables == "file":
        params = _file_params(*source, dtype)
    elif tables == "scheduled":
        params = _scheduled_params(dtype)
    if isinstance(params, pm.ScheduledParams):
        schedule = params
        nodes = {n: v * x[f"params_{n}_scale"] if f"params_{n}_scale" in x else v for n, v in schedule.nodes.items()}
        base = schedule.base.replace(mass=x["params_mass"]) if "params_mass" in x else schedule.base
        return schedule.replace(base=base, nodes=nodes)
    if params is None:
        params = _default_params(dtype)
    changes = {name: x[f"params_{name}"] for name in ("mass", *pm.TAU_NAMES) if f"params_{name}" in x}
    for table in ("cl", "cd", "cc"):
        if f"params_{table}_scale" in x:
            old = getattr(params, table)
            changes[table] = old.replace(values=old.values * x[f"params_{table}_scale"])
    return params.replace(**changes)


def initial_heading(sample: Sample, airspeed, altitude, gamma):
    """The air-relative course at t = 0: given, or the one whose ground track in
    the mean wind is ``initial_track`` (the wind-correction angle)."""
    x = sample.inputs
    if "initial_track" not in x:
        return x.get("initial_heading", jnp.zeros_like(airspeed))
    track = x["initial_track"]
    wind = jnp.asarray(sample.mean_wind(jnp.zeros_like(airspeed), jnp.stack([0.0 * altitude, 0.0 * altitude, -altitude])), airspeed.dtype)
    cross = -wind[0] * jnp.sin(track) + wind[1] * jnp.cos(track)  # wind component to the right of the track
    return track - safe_arcsin(cross / (airspeed * jnp.cos(gamma)))


def fly(settings: tuple, sample: Sample, timing: Timing) -> Flight:
    """Trim, then fly the command schedule (one aircraft)."""
    interpolation, times, commands = settings[:3]
    dtype = as_dtype(timing)
    x = sample.inputs
    params = sample_params(sample, timing.dtype, *settings[3:])
    airspeed, altitude, gamma = x["initial_airspeed"], x["initial_altitude"], x["initial_gamma"]
    trim = pm.trim(
        params, airspeed, altitude, gamma=gamma, bank=x.get("initial_bank"), heading=initial_heading(sample, airspeed, altitude, gamma),
        wind=sample.mean_wind,
    )  # fmt: skip
    grid = jnp.asarray(times, dtype)
    tables = {field: (offset, jnp.asarray(values, dtype)) for field, offset, values in commands}

    def command(t, state):
        del state
        out = {}
        for field in COMMANDS:
            base = getattr(trim.command, field)
            if field in tables:
                offset, values = tables[field]
                value = schedule_at(interpolation, grid, values, t)
                out[field] = base + value if offset else value
            else:
                out[field] = base
        return pm.Command(**out)

    traj = pm.simulate(
        params, trim.state, command, n_steps=timing.n_steps, dt=timing.dt, wind=sample.wind, save_every=timing.save_every,
        checkpoint=timing.checkpoint, check_envelope=False,
    )  # fmt: skip

    def at(state, t):
        load = pm.outputs(params, state, trim.command, sample.wind, t).load_factor
        return load, pm.envelope_limit(params, state, sample.wind, t)

    load_factor, limit = jax.vmap(at)(traj.state, traj.time)
    return Flight(
        time=traj.time, state={name: getattr(traj.state, name) for name in STATE_UNITS}, load_factor=load_factor,
        envelope=envelope_of(limit), status=traj.status, status_time=traj.status_time,
        trim_status=trim.status.astype(jnp.int32), limit=limit,
    )  # fmt: skip


register_task(
    "schedule", fly, model="point_mass", parse=parse, initial=INITIAL, params=PARAMS, state_units=STATE_UNITS,
    description="point-mass model: trim, then an open-loop command schedule (alpha, beta, phi, thrust over time)",
)  # fmt: skip
