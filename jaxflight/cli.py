"""The ``jaxflight`` command line.

Degrees and knots never appear inside the package; this is the edge where a
person types and reads values, so options are in m, m/s, s and degrees as
their names say, and are converted to SI here. It is also the edge where the
process-wide JAX settings are made, once a command runs (no library function
changes them): float64, the persistent compilation cache, and the number of
host devices. Building the parser imports no JAX (``jaxflight --help`` and
every command's ``--help`` answer at once); the commands import it when they
run.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

COMPILE_CACHE_ENV = "JAXFLIGHT_COMPILE_CACHE"
"""Environment variable: the compilation cache's folder, or ``off``."""

BATCHED = ("sweep",)
"""The commands that spread their work over devices (``--devices``)."""

_DEVICE_COUNT_FLAG = "--xla_force_host_platform_device_count"


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if not (value > 0 and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
        return value

    return parse


def _whole(text: str, smallest: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < smallest:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
    return value


def non_negative_int(text: str) -> int:
    """An ``argparse`` type: a whole number, 0 or more."""
    return _whole(text, 0, "a whole number, 0 or more")


def positive_int(text: str) -> int:
    """An ``argparse`` type: a positive whole number (the commands' counts and sizes)."""
    return _whole(text, 1, "a positive whole number")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _trimmed(trim_fn, *trim_args, **trim_kwargs):
    """Trim, or (None, exit code) with the reason printed to stderr."""
    from jaxflight import Status
    from jaxflight.status import describe

    try:
        result = trim_fn(*trim_args, **trim_kwargs)
    except ValueError as exc:
        print(f"jaxflight fly: {exc}", file=sys.stderr)
        return None, 2
    if int(result.status) != Status.OK:
        print(f"jaxflight fly: trim failed: {describe(result.status)}", file=sys.stderr)
        return None, 1
    return result, 0


def _fly_point_mass(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp

    from jaxflight import Status, Wind
    from jaxflight import point_mass as pm
    from jaxflight.status import describe

    dtype = jnp.float32 if args.float32 else jnp.float64
    params = pm.default_params(dtype, atmosphere_model=args.atmosphere)
    wind = Wind.constant(north=args.wind_north, east=args.wind_east, down=0.0)
    trimmed, code = _trimmed(
        pm.trim, params, args.airspeed, args.altitude, gamma=math.radians(args.gamma_deg),
        turn_rate=math.radians(args.turn_rate_deg), sideslip=math.radians(args.sideslip_deg), wind=wind,
    )  # fmt: skip
    if trimmed is None:
        return code
    s, c = trimmed.state, trimmed.command
    print(f"Trimmed point-mass model at {args.airspeed:g} m/s, {args.altitude:g} m, gamma {args.gamma_deg:g} deg, "
          f"turn rate {args.turn_rate_deg:g} deg/s, sideslip {args.sideslip_deg:g} deg "
          f"({int(trimmed.iterations)} Newton iterations, largest residual {float(jnp.max(jnp.abs(trimmed.residual))):.1e}):")  # fmt: skip
    print(f"  alpha {math.degrees(float(c.alpha)):8.4f} deg   beta {math.degrees(float(c.beta)):8.4f} deg   "
          f"bank {math.degrees(float(c.phi)):8.4f} deg   thrust {float(c.thrust):9.1f} N")  # fmt: skip
    start = time.perf_counter()
    path = pm.fly(params, s, c, duration=args.duration, dt=args.dt, wind=wind)
    jax.block_until_ready(path.state.h)
    elapsed = time.perf_counter() - start
    end = jax.tree.map(lambda a: a[-1], path.state)
    print(f"Flew {args.duration:g} s at dt {args.dt:g} s ({len(path.time) - 1} RK4 steps, {elapsed:.1f} s incl. compile); "
          f"status: {describe(path.status)}")  # fmt: skip
    print(f"  airspeed {float(end.airspeed):.4f} m/s (largest deviation {float(jnp.max(jnp.abs(path.state.airspeed - args.airspeed))):.2e} m/s)")
    print(f"  altitude {float(end.h):.4f} m (largest deviation {float(jnp.max(jnp.abs(path.state.h - args.altitude))):.2e} m)")
    print(f"  position north {float(end.x):.1f} m, east {float(end.y):.1f} m; course {math.degrees(float(end.psi)):.2f} deg")
    _note_if_off_trim(args, path.time, path.state.airspeed, path.state.h)
    _write_acmi(args, "F-16 point mass", path)
    return 0 if int(path.status) == Status.OK else 1


OFF_TRIM_AIRSPEED = 1.0
"""m/s: a flight whose airspeed leaves the trim's by more is reported as having left its trim."""
OFF_TRIM_ALTITUDE = 10.0
"""m: the same for the altitude, against the trim's steady climb (airspeed x sin gamma)."""


def _note_if_off_trim(args: argparse.Namespace, time, airspeed, altitude) -> None:
    """A warning when the flight did not stay at its trim (a status of ok only says it stayed in the envelope)."""
    import numpy as np

    t = np.asarray(time, float)
    dv = float(np.nanmax(np.abs(np.asarray(airspeed, float) - args.airspeed)))
    dh = float(np.nanmax(np.abs(np.asarray(altitude, float) - (args.altitude + args.airspeed * math.sin(math.radians(args.gamma_deg)) * t))))
    if dv > OFF_TRIM_AIRSPEED or dh > OFF_TRIM_ALTITUDE:
        why = ""
        if args.turn_rate_deg != 0.0 and (args.wind_north != 0.0 or args.wind_east != 0.0):
            why = (" A turn in a wind is steady relative to the air mass only while the aircraft's heading to the wind "
                   "stays that of t = 0; flown with its trim's held controls, it is not.")  # fmt: skip
        print(f"  warning: the flight did not stay at its trim: airspeed off by up to {dv:.3g} m/s, altitude by up to "
              f"{dh:.3g} m (status ok means it stayed inside the envelope).{why}")  # fmt: skip


def _write_acmi(args: argparse.Namespace, name: str, path) -> None:
    """The flight (a Trajectory of FlightPaths) as the Tacview file of ``--acmi``, if asked for."""
    if args.acmi:
        from jaxflight import tacview

        written = tacview.write_acmi(args.acmi, tacview.track(name, path), title=f"jaxflight fly: {name}")
        print(f"  Tacview replay: {written}")


def _fly(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", not args.float32)  # both models: float64 unless --float32
    if args.model == "point-mass":
        return _fly_point_mass(args)
    if args.sideslip_deg != 0.0:
        print("jaxflight fly: --sideslip-deg applies to --model point-mass (the F-16 trims coordinated, beta = 0)", file=sys.stderr)
        return 2
    import jax.numpy as jnp

    from jaxflight import Status, Wind, f16
    from jaxflight.status import describe

    dtype = jnp.float32 if args.float32 else jnp.float64
    params = f16.default_params(dtype, atmosphere_model=args.atmosphere)
    wind = Wind.constant(north=args.wind_north, east=args.wind_east, down=0.0)
    trimmed, code = _trimmed(
        f16.trim, params, args.airspeed, args.altitude, gamma=math.radians(args.gamma_deg),
        turn_rate=math.radians(args.turn_rate_deg), wind=wind,
    )  # fmt: skip
    if trimmed is None:
        return code
    s, c = trimmed.state, trimmed.controls
    print(f"Trimmed F-16 at {args.airspeed:g} m/s, {args.altitude:g} m, gamma {args.gamma_deg:g} deg, "
          f"turn rate {args.turn_rate_deg:g} deg/s ({int(trimmed.iterations)} Newton iterations, "
          f"largest residual {float(jnp.max(jnp.abs(trimmed.residual))):.1e}):")  # fmt: skip
    alpha = float(f16.air_data(params, s, wind).alpha)
    print(f"  alpha {math.degrees(alpha):8.4f} deg"
          f"   theta {math.degrees(float(s.theta)):8.4f} deg   phi {math.degrees(float(s.phi)):8.4f} deg")  # fmt: skip
    print(f"  throttle {float(c.throttle):.4f}   elevator {math.degrees(float(c.elevator)):8.4f} deg   "
          f"aileron {math.degrees(float(c.aileron)):7.4f} deg   rudder {math.degrees(float(c.rudder)):7.4f} deg")  # fmt: skip
    start = time.perf_counter()
    traj = f16.simulate(params, s, c, duration=args.duration, dt=args.dt, wind=wind)
    jax.block_until_ready(traj.state.h)
    elapsed = time.perf_counter() - start
    air = jax.vmap(lambda st: f16.air_data(params, st, wind))(traj.state)
    end = traj.final
    print(f"Flew {args.duration:g} s at dt {args.dt:g} s ({len(traj.time) - 1} RK4 steps, {elapsed:.1f} s incl. compile); "
          f"status: {describe(traj.status)}")  # fmt: skip
    print(f"  airspeed {float(air.airspeed[-1]):.4f} m/s (largest deviation {float(jnp.max(jnp.abs(air.airspeed - args.airspeed))):.2e} m/s)")
    print(f"  altitude {float(end.h):.4f} m (largest deviation {float(jnp.max(jnp.abs(traj.state.h - args.altitude))):.2e} m)")
    print(f"  position north {float(end.x):.1f} m, east {float(end.y):.1f} m; heading {math.degrees(float(end.psi)):.2f} deg")
    _note_if_off_trim(args, traj.time, air.airspeed, traj.state.h)
    if args.acmi:
        _write_acmi(args, "F-16 rigid body", f16.flight_path(params, traj, wind))
    return 0 if int(traj.status) == Status.OK else 1


def _reproduce(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)  # the trims run in float64, also for --float32
    from jaxflight.study import reproduce

    only = tuple(name.strip() for item in (args.only or []) for name in item.split(",") if name.strip()) or None
    start = time.perf_counter()
    metrics = reproduce(args.out, only=only, dt=args.dt, float32=args.float32, progress=not args.quiet, tables=args.tables)
    checks = metrics["checks"]
    short = [c for c in checks if not c["holds"]]
    print(f"Wrote {args.out}/report.md, metrics.json and the figures in {time.perf_counter() - start:.0f} s; "
          f"{len(checks) - len(short)} of {len(checks)} checks hold.")  # fmt: skip
    for c in short:
        print(f"  falls short: {c['what']} (measured {c['value']:.3g})")
    return 0


def _tune_autopilot(args: argparse.Namespace) -> int:
    from pathlib import Path

    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxflight.autopilot import tune_and_save

    out = Path(args.out)
    if not out.parent.is_dir():
        print(f"jaxflight tune-autopilot: the folder of {out} does not exist", file=sys.stderr)
        return 2
    from tqdm import tqdm

    bar = tqdm(total=args.iterations, desc="tuning the inner loops", unit="step", disable=args.quiet)

    def progress(i, cost):
        bar.update(1)
        bar.set_postfix(cost=f"{cost:.5f}")

    record = tune_and_save(out, iterations=args.iterations, learning_rate=args.learning_rate, progress=progress)
    bar.close()
    print(f"Wrote {out}: cost {record['cost_initial']:.5f} -> {record['cost_final']:.5f} in {record['iterations']} Adam steps "
          f"({record['seconds']:.0f} s). Load with jaxflight.autopilot.load_gains({str(out)!r}).")  # fmt: skip
    return 0


def default_compile_cache() -> Path:
    """``$XDG_CACHE_HOME/jaxflight/xla``, or ``~/.cache/jaxflight/xla`` where it is not set (or not absolute)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "jaxflight" / "xla"


def compile_cache(args: argparse.Namespace) -> Path | str | None:
    """The folder of the persistent compilation cache for this command: ``--no-compile-cache``
    (None: off), ``--compile-cache DIR``, then $JAXFLIGHT_COMPILE_CACHE (a folder or ``off``),
    then JAX's own $JAX_COMPILATION_CACHE_DIR where it is set (``"jax"``: left to JAX), then
    :func:`default_compile_cache`."""
    if args.no_compile_cache:
        return None
    if args.compile_cache:
        return Path(args.compile_cache).expanduser()
    chosen = os.environ.get(COMPILE_CACHE_ENV, "").strip()
    if chosen.lower() == "off":
        return None
    if chosen:
        return Path(chosen).expanduser()
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return "jax"
    return default_compile_cache()


def _use_compile_cache(args: argparse.Namespace) -> None:
    import jax

    folder = compile_cache(args)
    if folder is None:
        jax.config.update("jax_enable_compilation_cache", False)
    elif folder != "jax":
        jax.config.update("jax_compilation_cache_dir", str(folder))
        if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
            # JAX keeps only programs that took over 1 s; a command's hundred small ones add up to more
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def host_device_flags(flags: str, devices: int | None, jax_started: bool) -> str:
    """The XLA_FLAGS for a batched command: ``flags`` with one XLA host (CPU) device per core,
    or ``devices``, as ``--xla_force_host_platform_device_count`` (XLA reads it when JAX starts).

    A device count that ``flags`` set already stands (``devices`` must agree with it), and so
    do the settings of a process that started JAX before calling :func:`main` (``jax_started``;
    ``devices`` is refused there).
    """
    given = re.findall(rf"{_DEVICE_COUNT_FLAG}=(\d+)", flags)
    if given:
        if devices is not None and devices != int(given[-1]):
            raise ValueError(f"--devices {devices} disagrees with XLA_FLAGS ({_DEVICE_COUNT_FLAG}={given[-1]}): drop one")
        return flags
    if jax_started:
        if devices is not None:
            raise ValueError(f"--devices must be set before JAX starts, and this process has imported JAX already: "
                             f"set XLA_FLAGS={_DEVICE_COUNT_FLAG}={devices} before importing it")  # fmt: skip
        return flags
    count = devices if devices is not None else os.cpu_count() or 1
    return f"{flags} {_DEVICE_COUNT_FLAG}={count}".strip()


def _use_host_devices(args: argparse.Namespace) -> None:
    flags = os.environ.get("XLA_FLAGS", "")
    wanted = host_device_flags(flags, args.devices, "jax" in sys.modules)
    if wanted != flags:
        os.environ["XLA_FLAGS"] = wanted


def _edge_options(parser: argparse.ArgumentParser, batched: bool) -> None:
    """The options of every command that set up JAX for it (cache; devices where ``batched``)."""
    jax_options = parser.add_argument_group("JAX")
    cache = jax_options.add_mutually_exclusive_group()
    cache.add_argument("--compile-cache", metavar="DIR",
                       help=f"persistent compilation cache folder (default ${COMPILE_CACHE_ENV}, or "
                            "$XDG_CACHE_HOME/jaxflight/xla, ~/.cache/jaxflight/xla); a second run skips most compiling")  # fmt: skip
    cache.add_argument("--no-compile-cache", action="store_true", help=f"compile everything afresh (or {COMPILE_CACHE_ENV}=off)")
    if batched:
        jax_options.add_argument("--devices", type=_positive(int), metavar="N",
                                 help="XLA host (CPU) devices to spread the work over (default one per core; 1: one device)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The ``jaxflight`` parser (imports no JAX)."""
    parser = argparse.ArgumentParser(prog="jaxflight", description="Differentiable, batched flight simulation in JAX.")
    sub = parser.add_subparsers(dest="command")
    fly = sub.add_parser("fly", help="trim the Stevens & Lewis F-16 (or the point-mass model) and fly it (what options without a command run)")
    fly.add_argument("--model", choices=("f16", "point-mass"), default="f16", help="rigid-body F-16 (default) or the point-mass model")
    fly.add_argument("--airspeed", type=_positive(float), default=200.0, help="true airspeed, m/s (default 200)")
    fly.add_argument("--altitude", type=_finite, default=3000.0, help="altitude, m (default 3000)")
    fly.add_argument("--gamma-deg", type=_finite, default=0.0, help="flight-path angle, deg (default 0)")
    fly.add_argument("--turn-rate-deg", type=_finite, default=0.0, help="coordinated turn rate, deg/s (default 0)")
    fly.add_argument("--sideslip-deg", type=_finite, default=0.0, help="held sideslip, deg (point-mass model only; default 0)")
    fly.add_argument("--wind-north", type=_finite, default=0.0, help="wind towards north, m/s (default 0)")
    fly.add_argument("--wind-east", type=_finite, default=0.0, help="wind towards east, m/s (default 0)")
    fly.add_argument("--duration", type=_positive(float), default=60.0, help="flight time, s (default 60)")
    fly.add_argument("--dt", type=_positive(float), default=0.01, help="RK4 step, s (default 0.01)")
    fly.add_argument("--atmosphere", choices=("stevens_lewis", "isa1976"), default="stevens_lewis")
    fly.add_argument("--float32", action="store_true", help="compute in float32 (default float64)")
    fly.add_argument("--acmi", metavar="FILE", help="also write the flight as a Tacview replay (ACMI 2.2 text file)")
    fly.set_defaults(run=_fly)

    from jaxflight.study import EXPERIMENTS

    rep = sub.add_parser("reproduce", help="the paper's comparison study: both models, every experiment, figures and a report")
    rep.add_argument("--out", default="jaxflight-results", help="output folder (default ./jaxflight-results)")
    rep.add_argument("--only", action="append", metavar="NAME",
                     help=f"run only these experiments (repeat or comma-separate): {', '.join(EXPERIMENTS)}")  # fmt: skip
    rep.add_argument("--dt", type=_positive(float), default=0.01, help="RK4 step, s (default 0.01; a step too large for stability is refused)")
    rep.add_argument("--float32", action="store_true", help="compute in float32 (default float64)")
    rep.add_argument("--tables", choices=("calibrated", "paper", "scheduled"), default="calibrated",
                     help="point-mass tables: the shipped calibration against this F-16 at 3000 m, 200 m/s (default), the paper's "
                          "Table 1 as printed, or the shipped calibration scheduled by altitude and airspeed along the flight")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.set_defaults(run=_reproduce)

    tune = sub.add_parser("tune-autopilot", help="re-tune the rigid body's inner-loop gains by gradient descent (optax)")
    tune.add_argument("--out", default="autopilot_gains.json", help="gains file to write (default ./autopilot_gains.json)")
    tune.add_argument("--iterations", type=_positive(int), default=40, help="Adam steps (default 40)")
    tune.add_argument("--learning-rate", type=_positive(float), default=0.08, help="Adam step size on log-gains (default 0.08)")
    tune.add_argument("--quiet", action="store_true", help="no progress bar")
    tune.set_defaults(run=_tune_autopilot)

    from jaxflight.sweep.cli import add_parser as add_sweep_parser

    add_sweep_parser(sub)

    from jaxflight.calibrate.cli import add_fidelity_parser, add_parser as add_calibrate_parser

    add_calibrate_parser(sub)
    add_fidelity_parser(sub)

    from jaxflight.optimize.cli import add_parser as add_optimize_parser

    add_optimize_parser(sub)
    for name, command in sub.choices.items():
        _edge_options(command, batched=name in BATCHED)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command in ``argv`` (default ``sys.argv[1:]``); no arguments print the help.
    Options without a command fly (``jaxflight --duration 10``)."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        parser.print_help()
        return 0
    if argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv = ["fly", *argv]
    args = parser.parse_args(argv)
    try:
        if args.command in BATCHED:
            _use_host_devices(args)
        _use_compile_cache(args)
        return args.run(args)
    except ValueError as exc:
        print(f"jaxflight {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"jaxflight {args.command}: interrupted; nothing was left half-written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
