"""Sweep definitions: TOML files read, validated and turned into a :class:`Sweep`.

A sweep file has these tables (``sweeps/*.toml`` are examples)::

    [sweep]        name, model, samples, seed, duration (s), dt (s), chunk_size, batch, dtype
    [initial]      the flight condition the task trims at: airspeed (m/s), altitude (m), ...
    [wind]         speed (m/s), direction_from_deg, down (m/s), shear_exponent, reference_altitude (m)
    [wind.turbulence]  Dryden turbulence: form, wind_speed_6m or sigma (m/s), dt (s)
    [params]       dispersions of the model's parameters (mass kg; tau_* s, *_scale for the point mass; xcg for the rigid body)
    [maneuver]     kind = a registered task, and that task's own settings
    [output]       sample_interval (s), trajectory_interval (s)

Any number may instead be a distribution, drawn per sample:
``{ distribution = "uniform", low = 0.0, high = 15.0 }`` or
``{ distribution = "normal", mean = 9295.0, std = 300.0 }``. Degrees appear
only in keys named ``*_deg`` and are converted to radians here; everything
past this module is SI.

Every problem raises :class:`SweepConfigError` naming the file, the line
(found by scanning the TOML text for the key: ``tomllib`` keeps no
positions), the table and the field, and saying what to change.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path
from typing import Any, Hashable

import jax
import jax.numpy as jnp

from jaxflight._toml import ConfigError, Locator, check_keys, kind_of as _kind, loads, parse_number, resolve

DTYPES = ("float64", "float32")
NORMAL_REACH = 6.0
"""A normal distribution's mean +- this many standard deviations must lie in its
field's allowed range (a draw beyond has probability 2e-9)."""


DEFAULT_BATCH = 2048
"""Samples per compiled call on one device unless ``[sweep] batch`` says otherwise
(or ``chunk_size`` is smaller)."""


class SweepConfigError(ConfigError):
    """A sweep definition that cannot be used; the message names file, line and field."""


@dataclasses.dataclass(frozen=True)
class Distribution:
    """One input's value: fixed, or drawn per sample (in SI units).

    Attributes:
        kind: ``"fixed"``, ``"uniform"`` or ``"normal"``.
        a: the value (fixed), the lower bound (uniform) or the mean (normal).
        b: 0 (fixed), the upper bound (uniform) or the standard deviation (normal).
    """

    kind: str
    a: float
    b: float = 0.0

    @property
    def nominal(self) -> float:
        """The value of the nominal (calm-air reference) flight: the value, midpoint or mean."""
        return 0.5 * (self.a + self.b) if self.kind == "uniform" else self.a

    @property
    def bounds(self) -> tuple[float, float]:
        """The smallest and largest values it can take (a normal: unbounded)."""
        if self.kind == "fixed":
            return self.a, self.a
        if self.kind == "uniform":
            return self.a, self.b
        return -math.inf, math.inf

    def draw(self, key: jax.Array, dtype) -> jnp.ndarray:
        """One value from ``key`` (a scalar of ``dtype``)."""
        if self.kind == "fixed":
            return jnp.asarray(self.a, dtype)
        if self.kind == "uniform":
            return jax.random.uniform(key, (), dtype, self.a, self.b)
        return self.a + self.b * jax.random.normal(key, (), dtype)

    def describe(self, unit: str) -> str:
        """Words for the plan: ``uniform 0 to 15 m/s``."""
        u = f" {unit}" if unit else ""
        if self.kind == "fixed":
            return f"{self.a:g}{u}"
        if self.kind == "uniform":
            return f"uniform {self.a:g} to {self.b:g}{u}"
        return f"normal, mean {self.a:g}{u}, std {self.b:g}{u}"

    def scaled(self, factor: float) -> Distribution:
        """The same distribution in other units (``factor`` > 0, e.g. deg -> rad)."""
        return Distribution(self.kind, self.a * factor, self.b * factor)


@dataclasses.dataclass(frozen=True)
class Field:
    """What a key accepts: its unit, range and whether it may be a distribution."""

    unit: str
    lower: float = -math.inf
    upper: float = math.inf
    required: bool = False
    default: float | None = None
    description: str = ""
    random: bool = True


@dataclasses.dataclass(frozen=True)
class Turbulence:
    """Dryden turbulence for each sample (:meth:`jaxflight.Wind.dryden`).

    Attributes:
        form: ``"low_altitude"`` (MIL-F-8785C below 1,000 ft: intensities
            and scale lengths from the initial altitude and ``wind_speed_6m``)
            or ``"medium_high_altitude"`` (isotropic ``sigma``, L = 1,750 ft).
        intensity: the distribution of W20 (m/s, low altitude) or of sigma (m/s).
        dt: the turbulence time grid (s).
    """

    form: str
    intensity: Distribution
    dt: float


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated sweep definition (everything in SI).

    Attributes:
        name: a label.
        model: the model a registered task flies (``"point_mass"`` or ``"rigid_body"``).
        maneuver: the registered task's name (``[maneuver] kind``).
        settings: that task's parsed, hashable settings.
        samples: number of samples.
        seed: the PRNG seed; sample i draws from ``fold_in(key(seed), i)``.
        duration: flight time of each sample (s).
        dt: RK4 step (s).
        chunk_size: samples per chunk (one result file each); a multiple of ``batch``.
        batch: samples per compiled call on one device (sample i is flown in
            call i // batch, at row i % batch): the unit the devices share
            out, so results do not depend on the chunk size or the device
            count, bit for bit (XLA's vectorised loops give a row's arithmetic
            in the last bits by the batch's size).
        dtype: ``"float64"`` or ``"float32"``.
        inputs: ``(column name, Distribution)`` pairs drawn per sample, SI
            (``initial_*``, ``wind_*``, ``params_*``).
        turbulence: the :class:`Turbulence`, or None.
        sample_interval: time between the states metrics are read from (s).
        trajectory_interval: time between the stored trajectory points (s).
        source: the file it was read from (not part of its identity).
    """

    name: str
    model: str
    maneuver: str
    settings: Hashable
    samples: int
    seed: int
    duration: float
    dt: float
    chunk_size: int
    batch: int
    dtype: str
    inputs: tuple[tuple[str, Distribution], ...]
    turbulence: Turbulence | None
    sample_interval: float
    trajectory_interval: float
    source: str = ""

    def replace(self, **changes: Any) -> Sweep:
        """A copy with fields replaced (e.g. ``samples``, ``chunk_size``, ``dtype``), checked again."""
        out = dataclasses.replace(self, **changes)
        for name in ("samples", "chunk_size", "batch"):
            value = getattr(out, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise SweepConfigError(f"{name} must be a positive whole number, got {value!r}")
        if out.chunk_size % out.batch:
            raise SweepConfigError(f"chunk_size ({out.chunk_size}) must be a multiple of batch ({out.batch}), e.g. "
                                   f"{-(-out.chunk_size // out.batch) * out.batch}")  # fmt: skip
        if out.dtype not in DTYPES:
            raise SweepConfigError(f"dtype must be one of {DTYPES}, got {out.dtype!r}")
        return out

    @property
    def n_steps(self) -> int:
        """RK4 steps per flight."""
        return round(self.duration / self.dt)

    @property
    def save_every(self) -> int:
        """Steps between the states the metrics read."""
        return round(self.sample_interval / self.dt)

    @property
    def trajectory_every(self) -> int:
        """Saved states between stored trajectory points."""
        return round(self.trajectory_interval / self.sample_interval)

    @property
    def n_chunks(self) -> int:
        return -(-self.samples // self.chunk_size)

    def input(self, name: str) -> Distribution | None:
        """The distribution of the input column ``name``, or None."""
        return dict(self.inputs).get(name)

    def identity(self) -> dict:
        """What determines each sample's result (not the sample count, chunking or file name)."""
        return {
            "model": self.model, "maneuver": self.maneuver, "settings": _plain(self.settings), "seed": self.seed,
            "duration": self.duration, "dt": self.dt, "dtype": self.dtype, "batch": self.batch,
            "inputs": [[n, dataclasses.asdict(d)] for n, d in self.inputs],
            "turbulence": None if self.turbulence is None else _plain(dataclasses.asdict(self.turbulence)),
            "sample_interval": self.sample_interval, "trajectory_interval": self.trajectory_interval,
        }  # fmt: skip

    @property
    def digest(self) -> str:
        """A hash of :meth:`identity`: results are comparable when it matches."""
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:16]


def _plain(obj: Any) -> Any:
    """Settings as JSON-able values (tuples to lists, dataclasses to dicts)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: _plain(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    return obj


SWEEP_FIELDS = {
    "name": "a label (text)",
    "description": "free text",
    "model": "the model (text)",
    "samples": "the number of samples",
    "seed": "the random seed",
    "duration": "s",
    "dt": "s",
    "chunk_size": "samples per result file",
    "batch": "samples per compiled call on one device (default 2048, or chunk_size if smaller)",
    "dtype": '"float64" or "float32"',
}

WIND_FIELDS = {
    "speed": Field("m/s", 0.0, 200.0, default=0.0, description="horizontal wind speed at the reference altitude"),
    "direction_from_deg": Field("deg", default=0.0, description="azimuth the wind blows from, clockwise from north"),
    "down": Field("m/s", -50.0, 50.0, default=0.0, description="vertical wind, positive downwards"),
    "shear_exponent": Field("", 0.0, 1.0, default=0.0, description="power-law exponent (0: constant with altitude)"),
    "reference_altitude": Field("m", 0.1, 1e4, default=10.0, description="altitude where the speed is given", random=False),
}

TURBULENCE_FORMS = {"low_altitude": "wind_speed_6m", "medium_high_altitude": "sigma"}
TURBULENCE_FIELDS = {
    "wind_speed_6m": Field("m/s", 0.0, 50.0, description="W20, the wind speed at 20 ft (light 7.7, moderate 15.4, severe 23.1)"),
    "sigma": Field("m/s", 0.0, 20.0, description="turbulence intensity of each component"),
    "dt": Field("s", 1e-3, 10.0, default=0.05, description="turbulence time grid", random=False),
}

OUTPUT_FIELDS = {
    "sample_interval": Field("s", 1e-3, 60.0, default=0.1, description="time between the states metrics are read from", random=False),
    "trajectory_interval": Field("s", 1e-3, 600.0, default=1.0, description="time between stored trajectory points", random=False),
}


def parse_value(loc: Locator, path: tuple[str, ...], raw: Any, spec: Field) -> Distribution:
    """A number or a distribution table, checked against ``spec``; degrees to radians."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float, dict)):
        raise loc.error(path, f"must be a number in {spec.unit or 'units'} or a distribution table, got {_kind(raw)}")
    if isinstance(raw, dict):
        if not spec.random:
            raise loc.error(path, f"must be a single number ({spec.unit}), not a distribution")
        dist = _parse_distribution(loc, path, raw)
    else:
        dist = Distribution("fixed", float(raw))
    if not all(math.isfinite(v) for v in (dist.a, dist.b)):
        raise loc.error(path, "must be finite")
    low, high = dist.bounds
    unit = f" {spec.unit}" if spec.unit else ""
    if dist.kind == "normal":
        low, high = dist.a - NORMAL_REACH * dist.b, dist.a + NORMAL_REACH * dist.b
        if low < spec.lower or high > spec.upper:
            raise loc.error(
                path, f"mean +- {NORMAL_REACH:g} std ({low:g} to {high:g}{unit}) leaves the allowed range "
                f"[{spec.lower:g}, {spec.upper:g}]{unit}; use a smaller std or a uniform distribution",
            )  # fmt: skip
    elif low < spec.lower or high > spec.upper:
        what = "value" if dist.kind == "fixed" else "bound"
        bad = low if low < spec.lower else high
        raise loc.error(path, f"{what} {bad:g}{unit} is outside the allowed range [{spec.lower:g}, {spec.upper:g}]{unit}")
    return dist.scaled(math.pi / 180.0) if path[-1].endswith("_deg") else dist


def _parse_distribution(loc: Locator, path: tuple[str, ...], raw: dict) -> Distribution:
    kinds = {"uniform": ("low", "high"), "normal": ("mean", "std")}
    kind = raw.get("distribution")
    if kind not in kinds:
        raise loc.error(path, f'a distribution table needs distribution = "uniform" (low, high) or "normal" (mean, std), got {kind!r}')
    names = kinds[kind]
    unknown = sorted(set(raw) - {"distribution", *names})
    if unknown:
        raise loc.error(path + (unknown[0],), f"unknown key in a {kind} distribution; it takes {', '.join(names)}")
    values = []
    for name in names:
        if name not in raw:
            raise loc.error(path, f"the {kind} distribution needs {name}")
        value = raw[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise loc.error(path + (name,), f"must be a number, got {_kind(value)}")
        values.append(float(value))
    a, b = values
    if kind == "uniform" and not a <= b:
        raise loc.error(path, f"low ({a:g}) must not exceed high ({b:g})")
    if kind == "normal" and not b >= 0:
        raise loc.error(path + ("std",), f"must be >= 0, got {b:g}")
    return Distribution(kind, a, b)


def parse_inputs(loc: Locator, section: str, table: dict, fields: dict[str, Field], what: str) -> list[tuple[str, Distribution]]:
    """The ``(column, Distribution)`` pairs of one table (``[initial]``, ``[params]``, ...)."""
    check_keys(loc, (section,), table, fields, what)
    out = []
    for key, spec in fields.items():
        if key not in table:
            if spec.required:
                raise loc.error((section, key), f"is required ({spec.description}, {spec.unit})")
            if spec.default is None:
                continue
            dist = Distribution("fixed", spec.default)
            dist = dist.scaled(math.pi / 180.0) if key.endswith("_deg") else dist
        else:
            dist = parse_value(loc, (section, key), table[key], spec)
        out.append((f"{section}_{key.removesuffix('_deg')}", dist))
    return out


def _multiple(loc: Locator, path: tuple[str, ...], value: float, step: float, what: str) -> None:
    ratio = value / step
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        raise loc.error(path, f"{value:g} s must be a whole positive multiple of {what} ({step:g} s)")


EXAMPLES_DIR = Path(__file__).parent / "examples"
"""The example sweep files shipped with the package (the repository's ``sweeps/``)."""


def examples() -> tuple[str, ...]:
    """The names of the example sweep files shipped with the package (``load_sweep(name)`` reads one)."""
    return tuple(sorted(p.stem for p in EXAMPLES_DIR.glob("*.toml")))


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (see the module notes for its tables).

    ``path`` is a file, or the name of an example shipped with the package (:func:`examples`,
    e.g. ``"crosswind_approach"``) where no such file exists.
    """
    return parse_sweep(*resolve(path, EXAMPLES_DIR, "sweep file", SweepConfigError))


def parse_sweep(text: str, source: str = "<sweep>") -> Sweep:
    """Validate a sweep definition given as TOML text (``source`` names it in errors)."""
    from jaxflight.sweep._tasks import get_task, models, task_names

    raw, loc = loads(text, source, SweepConfigError)
    check_keys(loc, (), raw, {"sweep", "initial", "wind", "params", "maneuver", "output"}, "a sweep file")
    for table in ("sweep", "initial", "maneuver"):
        if table not in raw:
            raise SweepConfigError(f"{source}: the [{table}] table is missing")

    head = check_keys(loc, ("sweep",), raw["sweep"], SWEEP_FIELDS, "[sweep]")
    for key in ("model", "samples", "duration"):
        if key not in head:
            raise loc.error(("sweep", key), f"is required ({SWEEP_FIELDS[key]})")
    name = head.get("name", Path(source).stem)
    for key in ("name", "description", "model", "dtype"):
        if key in head and not isinstance(head[key], str):
            raise loc.error(("sweep", key), f"must be text, got {_kind(head[key])}")
    samples = parse_number(loc, ("sweep", "samples"), head["samples"], 1, 2**31 - 1, "", integer=True)
    seed = parse_number(loc, ("sweep", "seed"), head.get("seed", 0), 0, 2**32 - 1, "", integer=True)
    duration = parse_number(loc, ("sweep", "duration"), head["duration"], 1e-3, 1e5, "s")
    dt = parse_number(loc, ("sweep", "dt"), head.get("dt", 0.01), 1e-5, 1.0, "s")
    chunk_size = parse_number(loc, ("sweep", "chunk_size"), head.get("chunk_size", 4096), 1, 2**24, "", integer=True)
    batch = parse_number(loc, ("sweep", "batch"), head.get("batch", min(DEFAULT_BATCH, chunk_size)), 1, 2**20, "", integer=True)
    if chunk_size % batch:
        raise loc.error(("sweep", "chunk_size"), f"must be a multiple of batch ({batch}), e.g. {-(-chunk_size // batch) * batch}")
    dtype = head.get("dtype", "float64")
    if dtype not in DTYPES:
        raise loc.error(("sweep", "dtype"), f"must be one of {', '.join(DTYPES)}, got {dtype!r}")
    _multiple(loc, ("sweep", "duration"), duration, dt, "dt")

    model = head["model"]
    maneuver = check_keys(loc, ("maneuver",), raw["maneuver"], _AnyKeys(), "[maneuver]")
    kind = maneuver.get("kind")
    if not isinstance(kind, str):
        raise loc.error(
            ("maneuver", "kind"), f"is required (text): the task to fly; registered for {model!r}: {', '.join(task_names(model)) or 'none'}"
        )
    if model not in models():
        raise loc.error(("sweep", "model"), f"unknown model {model!r}; registered: {', '.join(sorted(models()))}")
    if kind not in task_names(model):
        raise loc.error(("maneuver", "kind"), f"unknown task {kind!r} for {model!r}; registered: {', '.join(task_names(model))}")
    task = get_task(model, kind)
    settings = task.parse(raw, loc, duration)

    inputs = parse_inputs(loc, "initial", raw["initial"], task.initial, f"[initial] of {model!r}")
    inputs += parse_inputs(loc, "params", raw.get("params", {}), task.params, f"[params] of {model!r}")
    wind = raw.get("wind", {})
    turbulence_raw = wind.get("turbulence") if isinstance(wind, dict) else None
    wind_fields = {k: v for k, v in wind.items() if k != "turbulence"} if isinstance(wind, dict) else wind
    inputs += parse_inputs(loc, "wind", wind_fields, WIND_FIELDS, "[wind] (and its [wind.turbulence] table)")
    turbulence = None
    if turbulence_raw is not None:
        turbulence, extra = _parse_turbulence(loc, turbulence_raw)
        inputs += extra

    output = check_keys(loc, ("output",), raw.get("output", {}), OUTPUT_FIELDS, "[output]")
    sample_interval = parse_value(
        loc, ("output", "sample_interval"), output.get("sample_interval", 0.1), OUTPUT_FIELDS["sample_interval"]
    ).a
    trajectory_interval = parse_value(
        loc, ("output", "trajectory_interval"), output.get("trajectory_interval", 1.0), OUTPUT_FIELDS["trajectory_interval"]
    ).a
    _multiple(loc, ("output", "sample_interval"), sample_interval, dt, "[sweep] dt")
    _multiple(loc, ("sweep", "duration"), duration, sample_interval, "[output] sample_interval")
    _multiple(loc, ("output", "trajectory_interval"), trajectory_interval, sample_interval, "[output] sample_interval")
    _multiple(loc, ("sweep", "duration"), duration, trajectory_interval, "[output] trajectory_interval")
    return Sweep(
        name=name, model=model, maneuver=kind, settings=settings, samples=samples, seed=seed, duration=duration, dt=dt,
        chunk_size=chunk_size, batch=batch, dtype=dtype, inputs=tuple(inputs), turbulence=turbulence, sample_interval=sample_interval,
        trajectory_interval=trajectory_interval, source=source,
    )  # fmt: skip


class _AnyKeys(set):
    """Every key is allowed (a task checks its own)."""

    def __contains__(self, key: object) -> bool:
        return True


def _parse_turbulence(loc: Locator, raw: Any) -> tuple[Turbulence, list[tuple[str, Distribution]]]:
    path = ("wind", "turbulence")
    table = check_keys(loc, path, raw, {"form", *TURBULENCE_FIELDS}, "[wind.turbulence]")
    form = table.get("form")
    if form not in TURBULENCE_FORMS:
        raise loc.error(path + ("form",), f"must be one of {', '.join(map(repr, TURBULENCE_FORMS))}, got {form!r}")
    key = TURBULENCE_FORMS[form]
    other = next(k for k in TURBULENCE_FORMS.values() if k != key)
    if other in table:
        raise loc.error(path + (other,), f"belongs to another form; the {form!r} form takes {key}")
    if key not in table:
        raise loc.error(path + (key,), f"is required for the {form!r} form ({TURBULENCE_FIELDS[key].description}, m/s)")
    intensity = parse_value(loc, path + (key,), table[key], TURBULENCE_FIELDS[key])
    dt = parse_value(loc, path + ("dt",), table.get("dt", 0.05), TURBULENCE_FIELDS["dt"]).a
    return Turbulence(form=form, intensity=intensity, dt=dt), [(f"turbulence_{key}", intensity)]
