"""Drawing samples, flying them in sharded chunks, and the per-sample metrics.

Sample ``i`` draws every input from ``fold_in(key(seed), i)`` (each input
from its own key, folded in by a hash of its column name), so its numbers do
not depend on the chunk it falls in, the chunk size, the device count or on
the other inputs of the file. A chunk of sample indices is padded to a
multiple of the device count (the padding samples are flown and dropped;
the last chunk is padded to the others' size, so that one program serves all),
cut into calls of ``[sweep] batch`` samples (sample i in call i // batch, at
row i % batch), and the calls are dealt out over ``jax.devices()``: each
is flown on its device by the same single-device program
(``jit(vmap(...))``, compiled once per device, the devices' compilations
side by side in threads), with the calm-air nominal flight (the deviations
refer to it) as one more row, so no data moves between devices. A sample is
thus always computed by the same program at the same row, and results are
bit-identical for any chunk size and any number of devices. (XLA's
vectorised loops give a row's arithmetic in the last bits by the batch's
size, and a program sharded over several devices is built through another
pipeline than one for one device: sharding a chunk evenly over the devices
differed by a few ulp between 1 and 4 devices.)
Several hosts: start each with ``jax.distributed.initialize()`` (or
``jaxflight sweep --distributed``) on a shared folder; each flies its own
devices' shards of every chunk, the results are gathered, process 0 writes,
and the others return when it has written everything. Tested with two
processes on one machine: the same numbers as one process.
"""

from __future__ import annotations

import dataclasses
import math
import time
import zlib
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

import jaxflight
from jaxflight.status import Status
from jaxflight.sweep import _store
from jaxflight.sweep._config import TURBULENCE_FIELDS, WIND_FIELDS, Sweep
from jaxflight.sweep._tasks import Flight, Sample, Timing, get_task
from jaxflight.wind import Wind, dryden_low_altitude, dryden_medium_high_altitude

Progress = Callable[[int, int, int, float], None]
"""``progress(done, total, flown, elapsed)``: samples done (also by earlier runs),
samples in the sweep, samples flown by this run, its seconds so far. Called
once before the first chunk (``flown = 0``) and after each chunk."""


def _fold(key: jax.Array, name: str) -> jax.Array:
    return jax.random.fold_in(key, zlib.crc32(name.encode()) & 0x7FFFFFFF)


def _timing(sweep: Sweep, checkpoint: int | str | None = None) -> Timing:
    return Timing(sweep.duration, sweep.dt, sweep.n_steps, sweep.save_every, sweep.dtype, checkpoint)


def fly(sweep: Sweep, sample: Sample, *, settings=None, checkpoint: int | str | None = None) -> Flight:
    """One sample flown by the sweep's task, as :func:`run` flies it (a pure function of the
    :class:`Sample`: ``jit``, ``vmap`` over samples from :func:`draw`).

    Args:
        sweep: the sweep (its model, task, timing and dtype).
        sample: from :func:`draw` (index -1: the calm-air nominal flight).
        settings: the task's settings in place of the sweep's, e.g.
            :func:`schedule_settings`; their values may be traced arrays, to differentiate a
            flight by its command schedule.
        checkpoint: reverse-mode memory of the rollout (:attr:`Timing.checkpoint`): ``"auto"``
            to take gradients through long flights; the default None only flies forward.

    Returns:
        the task's :class:`Flight` (states at ``sweep.sample_interval``).
    """
    task = get_task(sweep.model, sweep.maneuver)
    return task.fly(sweep.settings if settings is None else settings, sample, _timing(sweep, checkpoint))


def _mean_wind(sweep: Sweep, inputs: dict, air: jnp.ndarray) -> Wind:
    speed, direction, down = inputs["wind_speed"] * air, inputs["wind_direction_from"], inputs["wind_down"] * air
    shear = sweep.input("wind_shear_exponent")
    if shear.kind == "fixed" and shear.a == 0.0:  # no shear: no power law to evaluate at every step
        return Wind.constant(north=-speed * jnp.cos(direction), east=-speed * jnp.sin(direction), down=down)
    return Wind.shear(
        speed, direction, reference_altitude=inputs["wind_reference_altitude"], exponent=inputs["wind_shear_exponent"], down=down
    )


def draw(sweep: Sweep, index: jnp.ndarray) -> Sample:
    """Sample ``index``'s inputs and wind (traceable; ``vmap`` over indices).

    A negative index is the nominal flight: every input at its nominal value
    (fixed, midpoint or mean) in calm air (no mean wind, no turbulence).
    """
    dtype = jnp.dtype(sweep.dtype)
    key = jax.random.fold_in(jax.random.key(sweep.seed), jnp.maximum(index, 0))
    nominal = index < 0
    inputs = {name: jnp.where(nominal, jnp.asarray(dist.nominal, dtype), dist.draw(_fold(key, name), dtype)) for name, dist in sweep.inputs}
    air = jnp.where(nominal, 0.0, 1.0).astype(dtype)  # calm air for the nominal flight
    mean = _mean_wind(sweep, inputs, air)
    wind = mean
    if sweep.turbulence is not None:
        altitude, airspeed = inputs["initial_altitude"], inputs["initial_airspeed"]
        if sweep.turbulence.form == "low_altitude":
            sigma, length = dryden_low_altitude(altitude, inputs["turbulence_wind_speed_6m"])
        else:
            sigma, length = dryden_medium_high_altitude(inputs["turbulence_sigma"])
        heading = inputs.get("initial_track", inputs.get("initial_heading", jnp.zeros((), dtype)))
        gust = Wind.dryden(
            _fold(key, "turbulence"), duration=sweep.duration, airspeed=airspeed, sigma=sigma * air, length=length,
            dt=sweep.turbulence.dt, heading=heading,
        )  # fmt: skip
        wind = mean + gust
    return Sample(index=index, inputs=inputs, wind=wind, mean_wind=mean, key=_fold(key, "task"))


def metrics(flight: Flight, nominal_xy: jnp.ndarray, trajectory_every: int) -> dict:
    """Per-sample results from its saved states (one sample; ``vmap`` for many).

    The flight ends at touchdown, the first saved state at or below h = 0
    (found between saved states by linear interpolation), or at the end.
    Metrics use the states up to then: minimum altitude, largest horizontal
    distance from the nominal flight at the same time, peak load factor. The
    status is the trim's if it failed, else the first envelope or rollout
    problem before the end (with its time).
    """
    t, h = flight.time, flight.state["h"]
    n = t.shape[0]
    steps = jnp.arange(n)
    below = (h <= 0.0) & (steps > 0)
    touched = jnp.any(below)
    i = jnp.where(touched, jnp.argmax(below), n - 1)
    j = jnp.maximum(i - 1, 0)
    drop = h[j] - h[i]  # > 0 across a touchdown, unless the flight started on the ground
    frac = jnp.where(touched & (drop > 0), h[j] / jnp.where(drop > 0, drop, 1.0), 1.0)

    def at_end(v):
        return v[j] + frac * (v[i] - v[j])

    end_time = at_end(t)
    inflight = steps < jnp.where(touched, i, n)
    dx, dy = flight.state["x"] - nominal_xy[:, 0], flight.state["y"] - nominal_xy[:, 1]
    deviation = jnp.sqrt(dx * dx + dy * dy)
    lowest = jnp.min(jnp.where(inflight, h, jnp.inf))
    env_bad = inflight & (flight.envelope != Status.OK)
    env_first = jnp.argmax(env_bad)
    env_time = jnp.where(jnp.any(env_bad), t[env_first], jnp.inf)
    roll_time = jnp.where((flight.status != Status.OK) & (flight.status_time <= end_time), flight.status_time, jnp.inf)
    trim_bad = flight.trim_status != Status.OK
    status = jnp.where(
        trim_bad, flight.trim_status,
        jnp.where(roll_time <= env_time, jnp.where(jnp.isfinite(roll_time), flight.status, Status.OK), flight.envelope[env_first]),
    ).astype(jnp.int32)  # fmt: skip
    status_time = jnp.where(trim_bad, 0.0, jnp.minimum(roll_time, env_time))
    by_envelope = ~trim_bad & (env_time < roll_time)
    limit = jnp.int32(-1) if flight.limit is None else jnp.where(by_envelope, flight.limit[env_first], 0).astype(jnp.int32)
    out = {
        "status": status,
        "limit": limit,
        "status_time": jnp.where(jnp.isfinite(status_time), status_time, jnp.nan).astype(t.dtype),
        "trim_status": flight.trim_status.astype(jnp.int32),
        "touchdown": touched,
        "end_time": end_time,
        "min_altitude": jnp.where(touched, jnp.minimum(lowest, 0.0), lowest),
        "max_deviation": jnp.max(jnp.where(inflight, deviation, -jnp.inf)),
        "peak_load_factor": jnp.max(jnp.where(inflight, flight.load_factor, -jnp.inf)),
    }
    out.update({f"final_{name}": at_end(v) for name, v in flight.state.items()})
    out.update({f"peak_{name}": jnp.max(jnp.where(inflight, jnp.abs(flight.state[name]), -jnp.inf))
                for name in PEAK_FIELDS if name in flight.state})  # fmt: skip
    out.update({f"trajectory_{name}": flight.state[name][::trajectory_every] for name in ("x", "y", "h")})
    return out


PEAK_FIELDS = ("elevator", "aileron", "rudder")
"""State fields whose largest magnitude until the end is a result column ``peak_<name>``, where a
task stores them (the rigid body's surface commands, rad)."""

RESULT_COLUMNS = {
    "index": ("", "sample index (its draws come from fold_in(key(seed), index))"),
    "status": ("", "jaxflight.Status code: 0 ok, 1 non-finite, 2 left the envelope, 3 trim not converged, 4 trim control limit"),
    "status_time": ("s", "time the status was set (NaN if ok; 0 for a failed trim)"),
    "limit": ("", "which envelope limit a left_envelope sample crossed first: 1 + its index in jaxflight.envelope.LIMITS "
                  "(altitude_low, altitude_high, mach, airspeed, alpha, beta, gamma); 0 otherwise, -1 if the task does not say"),
    "trim_status": ("", "jaxflight.Status code of the initial trim"),
    "touchdown": ("", "true if the flight reached h = 0"),
    "end_time": ("s", "touchdown time, or the duration"),
    "min_altitude": ("m", "lowest altitude until the end (0 at touchdown)"),
    "max_deviation": ("m", "largest horizontal distance from the calm-air nominal flight at the same time, until the end"),
    "peak_load_factor": ("g", "largest normal load factor until the end"),
}


def columns(sweep: Sweep) -> dict[str, dict[str, str]]:
    """Column name -> {"unit", "description"} of the results."""
    task = get_task(sweep.model, sweep.maneuver)
    cols = {name: {"unit": unit, "description": text} for name, (unit, text) in RESULT_COLUMNS.items()}
    tables = {"initial": task.initial, "params": task.params, "wind": WIND_FIELDS, "turbulence": TURBULENCE_FIELDS}
    for name, dist in sweep.inputs:
        section, key = name.split("_", 1)
        spec = tables[section].get(key) or tables[section].get(f"{key}_deg")
        unit = "rad" if spec.unit == "deg" else spec.unit
        cols[name] = {"unit": unit, "description": f"drawn input: {spec.description} ({dist.describe(spec.unit)} in the file)"}
    for name, unit in task.state_units.items():
        cols[f"final_{name}"] = {"unit": unit, "description": f"state {name} at touchdown (interpolated) or at the end"}
        if name in PEAK_FIELDS:
            cols[f"peak_{name}"] = {"unit": unit, "description": f"largest magnitude of {name} until the end"}
    for name in ("x", "y", "h"):
        what = {"x": "north position", "y": "east position", "h": "altitude"}[name]
        cols[f"trajectory_{name}"] = {"unit": "m", "description": f"{what} at trajectory_time (one row per sample)"}
    return cols


def manifest(sweep: Sweep) -> dict:
    """The results folder's manifest for ``sweep``."""
    n_saved = sweep.n_steps // sweep.save_every
    every = sweep.trajectory_every
    times = [k * sweep.save_every * sweep.dt for k in range(0, n_saved + 1, every)]
    return {
        "format": _store.FORMAT, "name": sweep.name, "digest": sweep.digest, "sweep": sweep.identity(), "source": sweep.source,
        "samples": sweep.samples, "chunk_size": sweep.chunk_size, "n_chunks": sweep.n_chunks, "columns": columns(sweep),
        "trajectory_time": times, "jaxflight_version": jaxflight.__version__,
    }  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Plan:
    """What :func:`run` would do (``str(plan)`` describes it).

    Attributes:
        sweep: the sweep.
        devices: the devices the chunks are sharded over (descriptions).
        chunk_batch: rows flown per full chunk: its samples and padding to a multiple of the devices (each\n            device flies the nominal flight besides).
        done: chunks already done in the output folder (when given).
        out: the output folder, or None.
    """

    sweep: Sweep
    devices: tuple[str, ...]
    chunk_batch: int
    done: tuple[int, ...]
    out: str | None

    def __str__(self) -> str:
        s = self.sweep
        task = get_task(s.model, s.maneuver)
        lines = [
            f"sweep {s.name!r} ({s.source or 'no file'}; identity {s.digest})",
            f"  model {s.model}, task {s.maneuver!r}: {task.description}",
            f"  {s.samples:,} samples, seed {s.seed}; {s.duration:g} s at dt {s.dt:g} s ({s.n_steps:,} RK4 steps each), {s.dtype}",
            f"  {s.n_chunks:,} chunks of {s.chunk_size:,} in calls of {self.chunk_batch:,} on one device, each with the nominal flight) over {len(self.devices)} device(s): "
            + ", ".join(self.devices),
            f"  metrics from states every {s.sample_interval:g} s; trajectories stored every {s.trajectory_interval:g} s",
            "  inputs:",
        ]
        cols = columns(s)
        for name, dist in s.inputs:
            unit = cols[name]["unit"]
            shown = dist.scaled(180.0 / math.pi).describe("deg") if unit == "rad" else dist.describe(unit)
            lines.append(f"    {name:32s} {shown}")
        if s.turbulence is not None:
            lines.append(f"  turbulence: Dryden, {s.turbulence.form.replace('_', ' ')} form, grid {s.turbulence.dt:g} s")
        if self.out is not None:
            state = f"{len(self.done)} of {s.n_chunks} chunks already done" if self.done else "nothing done yet"
            lines.append(f"  output {self.out}: {state}")
        return "\n".join(lines)


def check_dtype(sweep: Sweep) -> None:
    """``ValueError`` if ``sweep`` computes in float64 while JAX is in 32-bit mode (what to do
    instead is in the message); a library function never switches JAX's precision itself."""
    if sweep.dtype == "float64" and not jax.config.jax_enable_x64:
        raise ValueError(
            "this sweep computes in float64 but JAX is in 32-bit mode: call jax.config.update('jax_enable_x64', True) "
            "first, or use sweep.replace(dtype='float32') (--float32 on the command line)"
        )


def plan(sweep: Sweep, out: str | Path | None = None) -> Plan:
    """The plan of :func:`run` for ``sweep`` (and what ``out`` holds already), without flying anything."""
    get_task(sweep.model, sweep.maneuver)
    done: tuple[int, ...] = ()
    if out is not None:
        old = _store.read_manifest(Path(out))
        if old is not None and old.get("digest") == sweep.digest:
            done = tuple(_store.completed_chunks(Path(out), old["n_chunks"]))
    devices = tuple(f"{d.platform}:{d.id}" for d in jax.devices())
    return Plan(sweep=sweep, devices=devices, chunk_batch=sweep.batch, done=done, out=None if out is None else str(out))


NOMINAL_FIELDS = ("x", "y", "h", "psi")
"""State fields of the nominal flight kept in ``nominal.npz`` (with its time)."""


def chunk_function(sweep: Sweep) -> Callable:
    """The jitted flight of one device's shard: ``indices -> (columns, nominal)``.

    The shard flies the nominal flight (index -1) as one more row of the same
    batch, and its samples' deviations are measured from it; ``nominal``
    holds its time and :data:`NOMINAL_FIELDS` at the saved times (with a
    leading axis of 1). A single-device program: :func:`run` calls it on
    every device with that device's shard.
    """
    task = get_task(sweep.model, sweep.maneuver)
    timing = _timing(sweep)

    @jax.jit
    def fly_shard(indices):
        rows = jnp.concatenate([indices, jnp.full((1,), -1, indices.dtype)])
        samples = jax.vmap(lambda i: draw(sweep, i))(rows)
        flights = jax.vmap(lambda sample: task.fly(sweep.settings, sample, timing))(samples)
        nominal = {"time": flights.time[-1], **{k: flights.state[k][-1] for k in NOMINAL_FIELDS if k in flights.state}}
        nominal_xy = jnp.stack([nominal["x"], nominal["y"]], axis=-1)
        values = jax.vmap(metrics, in_axes=(0, None, None))(flights, nominal_xy, sweep.trajectory_every)
        columns = jax.tree.map(lambda a: a[:-1], {"index": rows, **samples.inputs, **values})
        return columns, jax.tree.map(lambda a: a[None], nominal)

    return fly_shard


def fly_on_devices(fly_shard: Callable, batches: list[np.ndarray], devices) -> tuple[dict, dict]:
    """Fly each index array of ``batches`` (all of one size) on a device: batch m on
    ``devices[m % n]`` (``jax.devices()``, in order), every one by the same single-device
    program, the devices at once (one thread each: on the first chunk they compile side
    by side, XLA releasing the GIL). This process flies its own devices' batches and
    gathers the other processes' (``jax.distributed``). Returns NumPy (columns in the
    order of ``batches``, nominal)."""
    from concurrent.futures import ThreadPoolExecutor

    n = len(devices)
    per_device = -(-len(batches) // n)
    filler = np.full_like(batches[0], -1)  # rounds the batches up to a multiple of the devices; dropped
    batches = batches + [filler] * (per_device * n - len(batches))
    mine = [(g, d) for g, d in enumerate(devices) if d.process_index == jax.process_index()]

    def one(item):
        g, device = item
        return [jax.device_get(fly_shard(jax.device_put(batches[j * n + g], device))) for j in range(per_device)]

    with ThreadPoolExecutor(max_workers=len(mine)) as pool:
        flown = list(pool.map(one, mine))  # [local device][j] -> (columns, nominal)
    nominal = {name: np.asarray(v)[0] for name, v in flown[0][0][1].items()}
    # (local devices, per_device, batch) blocks, then all processes' devices in order
    columns = {name: np.stack([np.stack([np.asarray(b[0][name]) for b in dev]) for dev in flown]) for name in flown[0][0][0]}
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        columns = multihost_utils.process_allgather(columns, tiled=True)
    # batch m = j * n + g sits at [g, j]: reorder to m and drop the fillers
    columns = {k: np.swapaxes(v, 0, 1).reshape(per_device * n * v.shape[2], *v.shape[3:]) for k, v in columns.items()}
    return columns, nominal


def run(sweep: Sweep, out: str | Path, *, resume: bool = False, progress: Progress | None = None) -> Path:
    """Fly the sweep into the folder ``out``, chunk by chunk, and summarise it.

    Args:
        sweep: the :class:`Sweep` (:func:`jaxflight.sweep.load_sweep`).
        out: the results folder: new or empty, or (with ``resume``) one
            holding this sweep's unfinished results.
        resume: continue an interrupted run: chunks whose files exist are
            kept and skipped.
        progress: called after each chunk (see :data:`Progress`).

    Returns:
        ``out``. Read it with :func:`jaxflight.sweep.load`.

    A folder holding another sweep's results (or other files, or this
    sweep's results without ``resume``) raises
    :class:`~jaxflight.sweep.SweepFolderError` before anything is written.
    """
    check_dtype(sweep)
    out = Path(out)
    writer = jax.process_index() == 0
    spec = manifest(sweep)
    several = jax.process_count() > 1
    # every process checks the folder before any writes to it (all raise alike); then process 0 creates it
    done = set(_store.open_folder(out, spec, resume=resume, writer=writer and not several))
    if several:
        _sync(f"jaxflight sweep {sweep.digest} checked")
        if writer:
            _store.open_folder(out, spec, resume=resume, writer=True)
        _sync(f"jaxflight sweep {sweep.digest} opened")
    devices = jax.devices()
    fly_shard = chunk_function(sweep)

    # every call flies sweep.batch samples (the last batch padded): one compiled program
    # per device, and sample i always at row i % batch of its call
    start, flown = time.perf_counter(), 0
    n_done = sum(min(sweep.chunk_size, sweep.samples - c * sweep.chunk_size) for c in done)
    if progress is not None:
        progress(n_done, sweep.samples, 0, 0.0)
    for chunk in range(sweep.n_chunks):
        if chunk in done:
            continue
        first = chunk * sweep.chunk_size
        count = min(sweep.chunk_size, sweep.samples - first)
        n_batches = -(-count // sweep.batch)
        indices = np.arange(first, first + n_batches * sweep.batch, dtype=np.int32)  # past the last sample: flown, dropped
        result, nominal = fly_on_devices(fly_shard, list(indices.reshape(n_batches, sweep.batch)), devices)
        arrays = {name: np.asarray(v)[:count] for name, v in result.items()}
        arrays["index"] = arrays["index"].astype(np.int64)
        if writer:
            if not (out / _store.NOMINAL).exists():
                _store.write_npz(out / _store.NOMINAL, {k: np.asarray(v) for k, v in nominal.items()})
            _store.write_npz(_store.chunk_path(out, chunk), arrays)
        flown += count
        n_done += count
        if progress is not None:
            progress(n_done, sweep.samples, flown, time.perf_counter() - start)
    if writer:
        from jaxflight.sweep._summary import write_summary

        write_summary(out, _store.load(out))
    if several:  # the others return when the results are complete
        _sync(f"jaxflight sweep {sweep.digest} written")
    return out


def _sync(name: str) -> None:
    from jax.experimental import multihost_utils

    multihost_utils.sync_global_devices(name)
