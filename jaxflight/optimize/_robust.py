"""One open-loop command schedule for a batch of winds: the robust approach.

A sweep of the point-mass ``"schedule"`` task (trim, then command offsets over time;
:mod:`jaxflight.sweep`) defines the flight and the distributions of its winds, turbulence and
mass. :func:`robust_schedule` chooses one schedule of command offsets (by default alpha, bank
and thrust, :data:`DEFAULT_CHANNELS`; sideslip too if asked; at knot times, linear between, zero
at t = 0) that minimises the mean plus ``spread``
times the standard deviation of the miss at the runway threshold over a batch of drawn
samples: L-BFGS (optax, with its zoom line search) on the gradient through every flight
(reverse mode, each RK4 step rematerialised). ``nominal=True`` optimises for the calm-air
nominal flight alone: the nominal optimum. :func:`judge_schedule` flies a schedule on fresh
samples with the sweep runner (:func:`jaxflight.sweep.run`: chunked, written as it goes,
resumable) and measures the same miss, on the point mass or on the rigid-body F-16 under the
comparison study's autopilots (:meth:`RobustSchedule.rigid_body_sweep`, in the same winds);
:func:`flight_distances` says how far apart the two models' flights of each wind are.

The miss at the threshold (:func:`threshold_miss`): the runway centreline is the sweep's initial
ground track through the start point. Where a flight passes the threshold's along-track distance
(between saved states, linearly), its cross-track offset and its height above the threshold's
aim height (negative below: the point mass has no ground, so a flight that would land short
counts how far below the aim point it passes). A flight that has not reached the threshold by its
end is followed on along the straight line through its last two saved states. The miss is their
Euclidean norm (m).
"""

from __future__ import annotations

import dataclasses
import functools
import io
import json
import math
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight.optimize._driver import load_checkpoint, save_checkpoint
from jaxflight._atomic import write_bytes

SCHEDULE_BOUNDS = {"alpha": math.radians(2.0), "beta": math.radians(2.0), "phi": math.radians(10.0), "thrust": 5000.0}
"""Every channel a schedule may offset, and the default bound of its offsets from the trim (rad,
rad, rad, N). The sideslip's leaves Table 1's +-7.5 deg for the crab and the gusts."""

DEFAULT_CHANNELS = ("alpha", "phi", "thrust")
"""The channels :func:`robust_schedule` offsets by default: not the sideslip. Sideslip offsets fit
the point mass a little better but do not carry over to the rigid body: in a sideslip its dihedral
effect rolls it, its bank loop (the comparison study's, whose integral is slow) then holds the
bank off the command, and an open-loop approach turns a bank error into a drift across the track. Measured in
``benchmarks/README.md`` ("The robust approach flown by the rigid body")."""

DEFAULT_BOUNDS = {c: SCHEDULE_BOUNDS[c] for c in DEFAULT_CHANNELS}
"""The default channels and bounds (:data:`DEFAULT_CHANNELS`, :data:`SCHEDULE_BOUNDS`)."""

STALL_WINDOW = 5
"""Iterations over which :func:`robust_schedule`'s relative tolerance ``rtol`` is measured."""

RIGID_BODY_DT = 0.01
"""The RK4 step (s) of the rigid body's judging flights (:meth:`RobustSchedule.rigid_body_sweep`):
the comparison study's."""

AIM_HEIGHT = 15.0
"""The default aim height over the runway threshold (m; 50 ft)."""

SMOOTHING = 1.0
"""The miss in the objective is ``sqrt(miss**2 + SMOOTHING**2) - SMOOTHING`` (m): smooth where a
flight hits the aim point exactly (the calm-air nominal flight does)."""


@dataclasses.dataclass(frozen=True)
class Threshold:
    """The runway threshold's aim point, on the centreline through the start along ``track``.

    Attributes:
        distance: along-track distance from the start (m).
        height: aim height over the threshold (m).
        track: the centreline's direction (rad from north, clockwise).
    """

    distance: float
    height: float = AIM_HEIGHT
    track: float = 0.0


def threshold_miss(x, y, h, threshold: Threshold) -> dict:
    """The miss of one flight at the threshold, from its saved positions (``vmap`` for many).

    Args:
        x, y, h: (n,) north, east (m) and altitude (m) at the saved times.
        threshold: the :class:`Threshold`.

    Returns:
        ``cross`` (m, right of the centreline), ``height_error`` (m above the aim point),
        ``miss`` (m, their norm) where the flight passes the threshold, and ``crossed`` (bool;
        False: it had not reached it by its end, and the figures are where the straight line
        through its last two saved states passes it, or those of its last state if it was
        not closing on the threshold at all).
    """
    c, s = math.cos(threshold.track), math.sin(threshold.track)
    along = x * c + y * s - threshold.distance
    cross = -x * s + y * c
    n = along.shape[-1]
    past = (along >= 0.0) & (jnp.arange(n) > 0)
    crossed = jnp.any(past)
    i = jnp.where(crossed, jnp.argmax(past), n - 1)
    j = jnp.maximum(i - 1, 0)
    gap = along[i] - along[j]
    # between the states around the crossing; short of the threshold, straight on from the last two
    w = jnp.where(gap > 0, -along[j] / jnp.where(gap > 0, gap, 1.0), 1.0)
    y_at = cross[j] + w * (cross[i] - cross[j])
    dh = h[j] + w * (h[i] - h[j]) - threshold.height
    return {"cross": y_at, "height_error": dh, "miss": jnp.sqrt(y_at * y_at + dh * dh), "crossed": crossed}


def check_kind(sweep, source: str = "the robust schedule") -> None:
    """``ValueError`` unless ``sweep`` is a point-mass schedule sweep (``source``: what the message
    names, e.g. the sweep file)."""
    if (sweep.model, sweep.maneuver) != ("point_mass", "schedule"):
        raise ValueError(
            f"{source} needs a point-mass sweep, [sweep] model = \"point_mass\" with [maneuver] kind = \"schedule\"; "
            f"got model {sweep.model!r}, kind {sweep.maneuver!r}"
        )


def _check_sweep(sweep) -> None:
    from jaxflight.sweep import check_dtype

    check_kind(sweep)
    check_dtype(sweep)


def _track(sweep) -> float:
    for name in ("initial_track", "initial_heading"):
        dist = sweep.input(name)
        if dist is not None:
            if dist.kind != "fixed":
                raise ValueError(f"the runway centreline follows [initial] {name[8:]}_deg, which must be fixed, not drawn")
            return float(dist.a)
    return 0.0


def _tables(sweep) -> str:
    """The sweep's point-mass tables as :func:`jaxflight.sweep.schedule_settings` takes them
    (``"table1"``, ``"scheduled"`` or a calibration file's path)."""
    extra = sweep.settings[3:]
    return "table1" if not extra else (extra[1] if extra[0] == "file" else extra[0])


def threshold_of(sweep, height: float = AIM_HEIGHT) -> Threshold:
    """The threshold where the sweep's calm-air nominal flight (its own schedule) descends through
    ``height`` (m): the runway the trimmed approach aims at."""
    from jaxflight import sweep as sw

    _check_sweep(sweep)
    flight = jax.jit(lambda: sw.fly(sweep, sw.draw(sweep, jnp.asarray(-1))))()
    x, y, h = (np.asarray(flight.state[k]) for k in ("x", "y", "h"))
    below = np.nonzero(h <= height)[0]
    if below.size == 0 or below[0] == 0:
        raise ValueError(f"the sweep's nominal flight does not descend through {height:g} m within its {sweep.duration:g} s")
    i = below[0]
    w = (h[i - 1] - height) / (h[i - 1] - h[i])
    track = _track(sweep)
    along = x * math.cos(track) + y * math.sin(track)
    return Threshold(distance=float(along[i - 1] + w * (along[i] - along[i - 1])), height=float(height), track=track)


def default_knots(duration: float, every: float = 5.0) -> tuple[float, ...]:
    """Knot times every ``every`` s from 0 to ``duration`` (s), the last at the duration."""
    n = max(1, math.ceil(duration / every - 1e-9))
    return tuple(min(k * every, duration) for k in range(n + 1))


@dataclasses.dataclass(frozen=True)
class RobustSchedule:
    """An optimised command schedule (offsets from the trim's commands, linear between knots).

    Attributes:
        times: knot times (s).
        commands: channel -> offsets at the knots (rad for alpha, beta, phi; N for thrust).
        objective: mean + spread x standard deviation of the (smoothed) miss, plus the
            regularisation, on the training samples (m).
        status: ``"converged"``, ``"iteration_limit"`` or ``"nonfinite"``.
        iterations: L-BFGS iterations.
        history: per iteration ``objective`` (m) and ``gradient_norm``.
        training: :func:`miss_statistics` of the training samples with this schedule.
        samples: the training samples' indices (-1: the calm-air nominal flight).
        seed: the seed they were drawn with.
        spread: the weight of the standard deviation in the objective.
        threshold: the :class:`Threshold`.
        tables: the point-mass tables the sweep flies (``"table1"``, ``"scheduled"`` or a
            calibration file's path).
        seconds: wall time of the optimisation, compilation included.
        bounds: channel -> the largest offset allowed (rad, or N for thrust).
    """

    times: tuple[float, ...]
    commands: dict
    objective: float
    status: str
    iterations: int
    history: dict
    training: dict
    samples: tuple[int, ...]
    seed: int
    spread: float
    threshold: Threshold
    tables: str
    seconds: float
    bounds: dict = dataclasses.field(default_factory=dict)

    def settings(self) -> tuple:
        """The ``"schedule"`` task's settings of this schedule (:func:`jaxflight.sweep.schedule_settings`)."""
        from jaxflight import sweep as sw

        return sw.schedule_settings(self.times, self.commands, tables=self.tables)

    def sweep(self, base):
        """``base`` (a point-mass ``"schedule"`` sweep) flying this schedule."""
        _check_sweep(base)
        return base.replace(settings=self.settings())

    def rigid_body_sweep(self, base, dt: float = RIGID_BODY_DT):
        """``base`` (a point-mass ``"schedule"`` sweep) flown by the rigid-body F-16 with this
        schedule: the sweep's ``"autopilot"`` task of the ``"rigid_body"`` model (trimmed in the
        same mean wind at the same condition, the inner loops of the comparison study following
        the trim's alpha, sideslip and bank plus the same offsets, the thrust command the trim's
        plus the thrust offsets in place of the speed law), at RK4 step ``dt`` (s). The same
        seed and sample index draw the same wind, turbulence and mass as the point mass's."""
        from jaxflight import sweep as sw

        _check_sweep(base)
        only_point_mass = sorted(name[7:] for name, _ in base.inputs if name.startswith("params_") and name != "params_mass")
        if only_point_mass:
            raise ValueError(f"the sweep disperses point-mass parameters the rigid body does not have ({', '.join(only_point_mass)}): "
                             "leave them out of [params] to fly the rigid body")  # fmt: skip
        for name, value in (("duration", base.duration), ("sample_interval", base.sample_interval)):
            if abs(value / dt - round(value / dt)) > 1e-9:
                raise ValueError(f"dt ({dt:g} s) must divide the sweep's {name} ({value:g} s)")
        settings = sw.autopilot_settings(self.times, self.commands, interpolation="linear")
        return base.replace(model="rigid_body", maneuver="autopilot", settings=settings, dt=float(dt),
                            trajectory_interval=base.sample_interval)  # fmt: skip

    def to_json(self) -> dict:
        """The schedule as plain JSON data (:meth:`from_json` reads it back)."""
        out = dataclasses.asdict(self)
        out["history"] = {k: [float(x) for x in v] for k, v in self.history.items()}
        out["commands"] = {k: list(v) for k, v in self.commands.items()}
        out["times"], out["samples"] = list(self.times), list(self.samples)
        return out

    @classmethod
    def from_json(cls, data: dict) -> "RobustSchedule":
        """The schedule :meth:`to_json` wrote."""
        data = dict(data)
        data["threshold"] = Threshold(**data["threshold"])
        data["times"], data["samples"] = tuple(data["times"]), tuple(data["samples"])
        data["commands"] = {k: tuple(v) for k, v in data["commands"].items()}
        data["history"] = {k: np.asarray(v, np.float64) for k, v in data["history"].items()}
        return cls(**data)

    def maneuver_toml(self) -> str:
        """This schedule as a sweep file's ``[maneuver]`` table (deg and N, offsets from the trim)."""
        lines = ["[maneuver]", 'kind = "schedule"']
        if self.tables != "table1":
            lines.append(f"tables = {json.dumps(self.tables)}")
        lines.append("time = [" + ", ".join(f"{t:g}" for t in self.times) + "]  # s")
        for field, values in self.commands.items():
            if field == "thrust":
                lines.append("delta_thrust = [" + ", ".join(f"{v:.10g}" for v in values) + "]  # N above the trim's")
            else:
                lines.append(f"delta_{field}_deg = [" + ", ".join(f"{math.degrees(v):.10g}" for v in values) + "]  # deg")
        return "\n".join(lines) + "\n"


def miss_statistics(misses: dict) -> dict:
    """Mean, standard deviation, median, 95th percentile and largest miss (m), the mean and
    standard deviation of its cross-track and height parts, and how many flights never reached
    the threshold, of :func:`threshold_miss`'s output over many flights (NumPy floats)."""
    m = np.asarray(misses["miss"], np.float64)
    cross, dh = np.asarray(misses["cross"], np.float64), np.asarray(misses["height_error"], np.float64)
    return {
        "flights": int(m.size), "mean_m": float(m.mean()), "std_m": float(m.std()), "median_m": float(np.median(m)),
        "p95_m": float(np.percentile(m, 95)), "max_m": float(m.max()), "cross_mean_m": float(cross.mean()),
        "cross_std_m": float(cross.std()), "height_error_mean_m": float(dh.mean()), "height_error_std_m": float(dh.std()),
        "not_reached": int(np.sum(~np.asarray(misses["crossed"]))),
    }  # fmt: skip


@functools.lru_cache(maxsize=4)
def _programs(train, knots: tuple, bounds: tuple, spread: float, regularization: float, threshold: Threshold, several: bool):
    """(solver, value_and_grad, iterate, draw) of one optimisation set-up: jitted, and kept, so that
    a second :func:`robust_schedule` of the same set-up (a resumed or repeated run) compiles nothing."""
    import optax

    from jaxflight import sweep as sw

    bounds = dict(bounds)
    dtype = jnp.dtype(train.dtype)
    scale = jnp.asarray([bounds[f] for f in bounds], dtype)[:, None]
    tables = _tables(train)

    def misses(theta, drawn):
        offsets = scale * jnp.tanh(theta)
        values = jnp.concatenate([jnp.zeros((len(bounds), 1), dtype), offsets], axis=1)
        settings = sw.schedule_settings(knots, dict(zip(bounds, values)), tables=tables)

        def one(sample):
            f = sw.fly(train, sample, settings=settings, checkpoint="auto")
            return threshold_miss(f.state["x"], f.state["y"], f.state["h"], threshold)

        return jax.vmap(one)(drawn), offsets

    def evaluate(theta, drawn):
        m, offsets = misses(theta, drawn)
        smooth = jnp.sqrt(m["miss"] ** 2 + SMOOTHING**2) - SMOOTHING
        value = jnp.mean(smooth)
        if several:
            value = value + spread * jnp.std(smooth)
        return value + regularization * jnp.mean((offsets / scale) ** 2), (m, offsets)

    def objective(theta, drawn):
        return evaluate(theta, drawn)[0]

    solver = optax.lbfgs()
    value_and_grad = jax.jit(jax.value_and_grad(evaluate, has_aux=True))

    @jax.jit
    def iterate(theta, state, value, grad, drawn):
        fn = lambda th: objective(th, drawn)  # noqa: E731
        updates, state = solver.update(grad, state, theta, value=value, grad=grad, value_fn=fn)
        # the line search keeps the value and gradient of the point it accepts: the next iteration's
        return optax.apply_updates(theta, updates), state, optax.tree.get(state, "value"), optax.tree.get(state, "grad")

    draw = jax.jit(jax.vmap(lambda i: sw.draw(train, i)))
    return solver, value_and_grad, iterate, draw


def robust_schedule(
    sweep,
    *,
    samples: int = 256,
    seed: int | None = None,
    nominal: bool = False,
    knots=None,
    bounds: dict | None = None,
    spread: float = 1.0,
    regularization: float = 1.0,
    threshold: Threshold | None = None,
    max_iter: int = 100,
    gradient_tol: float = 1e-4,
    rtol: float = 1e-4,
    progress: bool = True,
    checkpoint: str | os.PathLike | None = None,
) -> RobustSchedule:
    """One command schedule for a batch of drawn samples of ``sweep`` (see the module docstring).

    Args:
        sweep: a point-mass ``"schedule"`` sweep (:func:`jaxflight.sweep.load_sweep`): the
            flight, the distributions drawn, the timing and dtype (float64 needs x64 on).
            Its own schedule is replaced.
        samples: training samples drawn (indices 0 .. samples - 1).
        seed: their seed; default ``sweep.seed + 1``, so that they are not the samples a
            :func:`judge_schedule` of the sweep flies.
        nominal: optimise for the calm-air nominal flight alone (``samples`` ignored).
        knots: knot times (s); default every 5 s (:func:`default_knots`). The offsets are 0
            at t = 0 (the flight starts from the trim) and linear between knots.
        bounds: channel (``"alpha"``, ``"beta"``, ``"phi"``: rad; ``"thrust"``: N) -> the
            largest offset; the channels optimised (default :data:`DEFAULT_BOUNDS`: alpha, bank
            and thrust, not the sideslip, see :data:`DEFAULT_CHANNELS`). Offsets
            are ``bound * tanh(theta)``.
        spread: weight of the standard deviation of the miss in the objective.
        regularization: m added per unit of the mean squared offset relative to its bound.
        threshold: the aim point; default :func:`threshold_of` the sweep.
        max_iter: L-BFGS iterations at most.
        gradient_tol: converged when the gradient's norm is below this (m per unit of theta),
        rtol: or when the objective fell by less than this fraction of itself over the last
            :data:`STALL_WINDOW` iterations (the samples' own scatter makes more digits moot).
        progress: show a progress bar (iteration, objective).
        checkpoint: a ``.npz`` path written after every iteration; an optimisation that finds
            it resumes from it (removed at the end).

    Returns:
        a :class:`RobustSchedule`.
    """
    import optax

    _check_sweep(sweep)
    bounds = dict(DEFAULT_BOUNDS if bounds is None else bounds)
    unknown = set(bounds) - set(SCHEDULE_BOUNDS)
    if unknown or not bounds:
        raise ValueError(f"bounds must name some of {list(SCHEDULE_BOUNDS)}, got {sorted(bounds)}")
    if not all(math.isfinite(b) and b > 0 for b in bounds.values()):
        raise ValueError(f"bounds must be positive and finite, got {bounds}")
    knots = default_knots(sweep.duration) if knots is None else tuple(float(t) for t in knots)
    if len(knots) < 2 or knots[0] != 0.0 or any(b <= a for a, b in zip(knots, knots[1:])) or knots[-1] > sweep.duration:
        raise ValueError(f"knots must start at 0 s, increase strictly and end by the duration ({sweep.duration:g} s), got {knots}")
    if samples < 1 and not nominal:
        raise ValueError(f"samples must be at least 1, got {samples}")
    if threshold is None:
        threshold = threshold_of(sweep)
    seed = sweep.seed + 1 if seed is None else int(seed)
    train = sweep.replace(seed=seed)
    indices = np.array([-1]) if nominal else np.arange(samples)
    dtype = jnp.dtype(sweep.dtype)
    solver, value_and_grad, iterate, draw = _programs(train, knots, tuple(bounds.items()), float(spread), float(regularization),
                                                      threshold, bool(indices.size > 1))  # fmt: skip
    t0 = time.perf_counter()
    drawn = draw(jnp.asarray(indices))
    theta = jnp.zeros((len(bounds), len(knots) - 1), dtype)
    state = solver.init(theta)
    history = {"objective": np.full(max_iter, np.nan), "gradient_norm": np.full(max_iter, np.nan)}
    it = 0
    path = Path(checkpoint) if checkpoint is not None else None
    if path is not None and path.exists():
        like = (theta, state, jnp.zeros((), jnp.int32), jnp.asarray(history["objective"]), jnp.asarray(history["gradient_norm"]))
        theta, state, it, obj, gn = load_checkpoint(path, like)
        it, history = int(it), {"objective": np.array(obj), "gradient_norm": np.array(gn)}
        value, grad = optax.tree.get(state, "value"), optax.tree.get(state, "grad")
    else:
        (value, _), grad = value_and_grad(theta, drawn)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=max_iter, initial=it, desc="robust schedule", unit="it", leave=False)
    status = "iteration_limit"
    last, last_it = theta, None
    while it < max_iter:
        v, gnorm = float(value), float(optax.tree.norm(grad))
        if not (math.isfinite(v) and math.isfinite(gnorm) and bool(jnp.all(jnp.isfinite(theta)))):
            status = "nonfinite"
            if last_it is not None:  # the last finite iterate is kept, with the iterations that reached it
                theta, it = last, last_it
            break
        history["objective"][it], history["gradient_norm"][it] = v, gnorm  # at theta, before its step
        if gnorm < gradient_tol or (it >= STALL_WINDOW and history["objective"][it - STALL_WINDOW] - v <= rtol * abs(v)):
            status = "converged"
            break
        last, last_it = theta, it
        theta, state, value, grad = iterate(theta, state, value, grad, drawn)
        it += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"objective {v:.4g} m, gradient {gnorm:.2e}")
        if path is not None:
            save_checkpoint(path, (theta, state, jnp.asarray(it, jnp.int32), jnp.asarray(history["objective"]),
                                   jnp.asarray(history["gradient_norm"])))  # fmt: skip
    if bar is not None:
        bar.close()
    (value, (final, offsets)), _ = value_and_grad(theta, drawn)
    value = float(value)
    offsets = np.asarray(offsets, np.float64)
    commands = {f: tuple([0.0] + [float(v) for v in offsets[k]]) for k, f in enumerate(bounds)}
    n = it + (status == "converged" or (status == "nonfinite" and last_it is not None))  # the history's length
    result = RobustSchedule(
        times=knots, commands=commands, objective=value, status=status, iterations=it,
        history={k: v[:n] for k, v in history.items()}, training=miss_statistics(jax.device_get(final)),
        samples=tuple(int(i) for i in indices), seed=seed, spread=float(spread), threshold=threshold, tables=_tables(sweep),
        seconds=time.perf_counter() - t0, bounds=bounds,
    )  # fmt: skip
    if path is not None and path.exists():
        path.unlink()
    return result


MODELS = ("point_mass", "rigid_body")
"""The models :func:`judge_schedule` flies a schedule on."""


def judge_schedule(schedule: RobustSchedule, sweep, out: str | os.PathLike, *, samples: int = 10_000, progress=None,
                   model: str = "point_mass", dt: float = RIGID_BODY_DT) -> dict:
    """Fly ``schedule`` on ``samples`` samples of ``sweep`` (its own seed: draws the training did
    not see, unless it was trained on that seed) with :func:`jaxflight.sweep.run` into ``out``
    (resumable: a rerun flies only the chunks not yet written), and measure the miss at the
    schedule's threshold from the stored trajectories (one point per saved state).

    ``model="rigid_body"`` flies the rigid-body F-16 instead, under the autopilots of the
    comparison study, at RK4 step ``dt`` (s) (:meth:`RobustSchedule.rigid_body_sweep`): sample
    ``i`` meets the wind, turbulence and mass the point mass's sample ``i`` meets.

    Returns:
        :func:`miss_statistics` of the flights, with ``status_ok`` (flights that stayed inside the
        envelope until touchdown), ``peak_load_factor`` (g, the largest over the flights) and
        ``out``; for the rigid body also ``peak_surfaces_deg`` (the largest elevator, aileron and
        rudder commands, deg). Each flight's miss is also written to ``out/misses.npz``
        (``index``, ``cross``, ``height_error``, ``miss`` in m, ``crossed``).
    """
    from jaxflight import sweep as sw

    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if model == "rigid_body":
        flown = schedule.rigid_body_sweep(sweep, dt=dt)
    else:
        flown = schedule.sweep(sweep).replace(trajectory_interval=sweep.sample_interval)
    flown = flown.replace(samples=samples)
    sw.run(flown, out, resume=True, progress=progress)
    results = sw.load(out)
    misses = jax.jit(jax.vmap(lambda x, y, h: threshold_miss(x, y, h, schedule.threshold)))(
        *(jnp.asarray(results[f"trajectory_{k}"]) for k in ("x", "y", "h"))
    )
    misses = {k: np.asarray(v) for k, v in jax.device_get(misses).items()}
    buffer = io.BytesIO()
    np.savez(buffer, index=np.asarray(results["index"]), **misses)
    write_bytes(Path(out) / "misses.npz", buffer.getvalue())
    stats = miss_statistics(misses)
    stats["status_ok"] = int(np.sum(np.asarray(results["status"]) == 0))
    stats["peak_load_factor"] = float(np.max(results["peak_load_factor"]))
    if model == "rigid_body":
        stats["peak_surfaces_deg"] = {k: float(np.degrees(np.max(results[f"peak_{k}"]))) for k in ("elevator", "aileron", "rudder")}
    stats["out"] = str(out)
    return stats


def flight_distances(a, b) -> dict:
    """How far apart two judging sweeps' flights of the same samples are (``a``, ``b``: their
    folders, or :func:`jaxflight.sweep.load` results with trajectories at the same times):
    per sample the largest horizontal and vertical distance (m) over the flight, up to the
    shorter of the two and only for the samples both hold (matched by index).

    Returns:
        ``index`` (the samples), ``horizontal`` and ``vertical`` ((samples,) arrays, m), and their
        ``*_median_m`` and ``*_max_m``.
    """
    from jaxflight import sweep as sw

    ra, rb = (sw.load(r) if isinstance(r, (str, os.PathLike)) else r for r in (a, b))
    common, ia, ib = np.intersect1d(np.asarray(ra["index"]), np.asarray(rb["index"]), return_indices=True)
    if common.size == 0:
        raise ValueError("the two sweeps hold no sample in common")
    n = min(np.shape(ra["trajectory_x"])[1], np.shape(rb["trajectory_x"])[1])

    def take(r, i, k):
        return np.asarray(r[f"trajectory_{k}"], np.float64)[i, :n]

    horizontal = np.max(np.hypot(take(ra, ia, "x") - take(rb, ib, "x"), take(ra, ia, "y") - take(rb, ib, "y")), axis=1)
    vertical = np.max(np.abs(take(ra, ia, "h") - take(rb, ib, "h")), axis=1)
    return {"index": common, "horizontal": horizontal, "vertical": vertical,
            "horizontal_median_m": float(np.median(horizontal)), "horizontal_max_m": float(horizontal.max()),
            "vertical_median_m": float(np.median(vertical)), "vertical_max_m": float(vertical.max())}  # fmt: skip
