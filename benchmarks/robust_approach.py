"""The robust crosswind approach: one command schedule over 256 winds, judged on 10,000 fresh ones.

What is measured (one process, float64, the shipped sweep ``robust_approach``):
* the nominal optimum: the schedule optimised for the calm-air nominal flight alone;
* the robust optimum: one schedule optimised over ``--samples`` drawn winds (seed 2028) for
  the mean plus one standard deviation of the miss at the runway threshold;
* both flown by the sweep runner on ``--judge`` fresh winds (the file's seed 2027): mean,
  spread, median, 95th percentile and largest miss, and the factor between the two 95th
  percentiles;
* the cost: optimisation wall time (compilation included), iterations, one forward evaluation
  of the training batch and one value-and-gradient.

* float32 (``--float32-only``, from the saved results): the robust schedule flown on the same 256
  fresh winds (drawn in float64, cast) in float32 and float64, the largest differences of the
  miss; and a 10-iteration float32 optimisation on 64 winds. (A float32 sweep draws other winds:
  JAX's random numbers depend on the dtype.)

* the rigid body (``--rigid-body N``, from the saved results): the saved calm-air and robust
  schedules, and the robust schedule of the other channel set (all four channels, or the default
  alpha, bank and thrust without sideslip; the same 256 training winds), each flown on the first N fresh winds by the rigid-body F-16 under the
  autopilots of the comparison study (dt 0.01 s) and by the point mass: the misses of both models
  in the same winds, the largest distance between their flights, the rigid body's peak load
  factor and surface commands; the new schedule also on the ``--judge`` fresh winds. With
  ``--out DIR`` a rerun resumes (the new optimisation and the sweeps from what DIR holds).

Run:
    python benchmarks/robust_approach.py --json benchmarks/results/robust_approach.json
    python benchmarks/robust_approach.py --float32-only --json benchmarks/results/robust_approach_float32.json
    python benchmarks/robust_approach.py --rigid-body 2000 --out runs/robust_rb --json benchmarks/results/robust_approach_rigid_body.json
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace as dataclasses_replace
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: the optimisation runs in float64

import jax.numpy as jnp  # noqa: E402
from optimize_bryson import _machine, write_json  # noqa: E402

from jaxflight import optimize, sweep  # noqa: E402
from jaxflight.optimize import _robust  # noqa: E402  (the objective's pieces, to time them alone)


def evaluation_cost(base, schedule, samples: int) -> dict:
    """Seconds of one forward evaluation of ``samples`` flights' mean miss and of its value and
    gradient by the schedule's values (second calls)."""
    train = base.replace(seed=schedule.seed)
    drawn = jax.jit(jax.vmap(lambda i: sweep.draw(train, i)))(jnp.arange(samples))
    values0 = {f: jnp.asarray(v) for f, v in schedule.commands.items()}

    def mean_miss(values, drawn):
        settings = sweep.schedule_settings(schedule.times, values, tables=schedule.tables)

        def one(sample):
            f = sweep.fly(train, sample, settings=settings, checkpoint="auto")
            return _robust.threshold_miss(f.state["x"], f.state["y"], f.state["h"], schedule.threshold)["miss"]

        return jnp.mean(jax.vmap(one)(drawn))

    out = {}
    for name, fn in (("forward_s", jax.jit(mean_miss)), ("value_and_gradient_s", jax.jit(jax.value_and_grad(mean_miss)))):
        jax.block_until_ready(fn(values0, drawn))
        t = time.perf_counter()
        jax.block_until_ready(fn(values0, drawn))
        out[name] = time.perf_counter() - t
    out["gradient_over_forward"] = out["value_and_gradient_s"] / out["forward_s"]
    return out


def float32_accuracy(base, saved: dict) -> dict:
    """The saved robust schedule on 256 fresh winds in float32 against float64, and a short float32 optimisation."""
    import numpy as np

    threshold = optimize.Threshold(saved["threshold_m"])
    settings = sweep.schedule_settings(saved["robust"]["times_s"], saved["robust"]["commands"])
    drawn = jax.jit(jax.vmap(lambda i: sweep.draw(base, i)))(jnp.arange(256))

    def cast(a):
        return a.astype(jnp.float32) if jnp.issubdtype(a.dtype, jnp.floating) else a

    misses = {}
    for dtype, samples in (("float64", drawn), ("float32", jax.tree.map(cast, drawn))):
        flown = base.replace(dtype=dtype)

        def one(sample, flown=flown):
            f = sweep.fly(flown, sample, settings=settings)
            return optimize.threshold_miss(f.state["x"], f.state["y"], f.state["h"], threshold)

        misses[dtype] = {k: np.asarray(v, np.float64) for k, v in jax.jit(jax.vmap(one))(samples).items()}
    out = {f"max_difference_{k}_m": float(np.max(np.abs(misses["float32"][k] - misses["float64"][k])))
           for k in ("cross", "height_error", "miss")}  # fmt: skip
    out.update({f"p95_{d}_m": float(np.percentile(misses[d]["miss"], 95)) for d in misses})
    t = time.perf_counter()
    r = optimize.robust_schedule(base.replace(dtype="float32"), samples=64, threshold=threshold, max_iter=10, progress=False)
    out["float32_optimisation"] = {"samples": 64, "status": r.status, "iterations": r.iterations,
                                   "objective_first_m": float(r.history["objective"][0]), "objective_last_m": r.objective,
                                   "seconds": time.perf_counter() - t}  # fmt: skip
    return out


def _saved_schedule(saved: dict, name: str, threshold) -> optimize.RobustSchedule:
    r = saved[name]
    return optimize.RobustSchedule(
        times=tuple(r["times_s"]), commands={k: tuple(v) for k, v in r["commands"].items()}, objective=r["objective_m"],
        status=r["status"], iterations=r["iterations"], history={}, training=r["training"], samples=(),
        seed=r["training_seed"], spread=1.0, threshold=threshold, tables="table1", seconds=r["optimisation_s"],
    )  # fmt: skip


def rigid_body(base, saved: dict, n: int, judge: int, max_iter: int, root: Path) -> dict:
    """The saved schedules, and the robust one of the other channel set (all four, or the default
    without sideslip) optimised here, flown by both models (see the module notes)."""
    import json

    import numpy as np

    threshold = optimize.Threshold(saved["threshold_m"])
    schedules = {"nominal": _saved_schedule(saved, "nominal", threshold)}
    saved_robust = _saved_schedule(saved, "robust", threshold)
    fresh = set()
    for channels in (tuple(optimize.SCHEDULE_BOUNDS), optimize.DEFAULT_CHANNELS):
        name = "robust_" + "_".join(channels)
        path = root / f"{name}.json"
        if tuple(saved_robust.commands) == channels:
            schedules[name] = saved_robust
        elif path.exists():
            schedules[name] = optimize.RobustSchedule.from_json(json.loads(path.read_text()))
            fresh.add(name)
        else:
            schedules[name] = optimize.robust_schedule(
                base, samples=256, threshold=threshold, max_iter=max_iter, checkpoint=root / f"{name}.npz",
                bounds={c: optimize.SCHEDULE_BOUNDS[c] for c in channels},
            )  # fmt: skip
            path.write_text(json.dumps(schedules[name].to_json(), default=float))
            fresh.add(name)
    out = {"rigid_body_samples": n, "rigid_body_dt_s": optimize.RIGID_BODY_DT}
    for name, s in schedules.items():
        entry = {"commands": {f: list(v) for f, v in s.commands.items()}, "times_s": list(s.times)}
        pm_folder = root / f"{name}_point_mass"
        if name in fresh:  # the saved ones were judged on the fresh winds in results/robust_approach.json
            t = time.perf_counter()
            entry.update(status=s.status, iterations=s.iterations, optimisation_s=s.seconds, training=s.training,
                         judged=optimize.judge_schedule(s, base, pm_folder, samples=judge))  # fmt: skip
            entry["judged"]["seconds"] = time.perf_counter() - t
            entry["p95_factor_point_mass"] = saved["nominal"]["judged"]["p95_m"] / entry["judged"]["p95_m"]
            entry["maneuver_toml"] = s.maneuver_toml()
            j = entry["judged"]
            print(f"{name} on {judge} fresh winds (point mass): mean {j['mean_m']:.1f} m, p95 {j['p95_m']:.1f} m, "
                  f"{entry['p95_factor_point_mass']:.2f}x below the calm-air optimum's")  # fmt: skip
        else:
            optimize.judge_schedule(s, base, pm_folder, samples=n)
        with np.load(pm_folder / "misses.npz") as f:
            entry["point_mass_same_winds"] = optimize.miss_statistics({k: f[k][:n] for k in f.files})
        t = time.perf_counter()
        flown = optimize.judge_schedule(s, base, root / f"{name}_rigid_body", samples=n, model="rigid_body")
        flown["seconds"] = time.perf_counter() - t
        d = optimize.flight_distances(pm_folder, root / f"{name}_rigid_body")
        flown["from_point_mass"] = {k: v for k, v in d.items() if k.endswith("_m")}
        entry["rigid_body"] = flown
        out[name] = entry
        p, r = entry["point_mass_same_winds"], flown
        print(f"{name}: on {n} fresh winds, point mass mean {p['mean_m']:.1f} m, p95 {p['p95_m']:.1f} m (cross "
              f"{p['cross_mean_m']:+.1f} m, height {p['height_error_mean_m']:+.1f} m); rigid body mean {r['mean_m']:.1f} m, "
              f"p95 {r['p95_m']:.1f} m, max {r['max_m']:.1f} m (cross {r['cross_mean_m']:+.1f} +- {r['cross_std_m']:.1f} m, "
              f"height {r['height_error_mean_m']:+.1f} +- {r['height_error_std_m']:.1f} m); apart {d['horizontal_median_m']:.1f} / "
              f"{d['horizontal_max_m']:.1f} m horizontally, {d['vertical_median_m']:.1f} / {d['vertical_max_m']:.1f} m vertically "
              f"(median / largest); peak {r['peak_load_factor']:.2f} g, surfaces "
              f"{', '.join(f'{k} {v:.1f}' for k, v in r['peak_surfaces_deg'].items())} deg; flown in {r['seconds']:.0f} s")  # fmt: skip
    for name in schedules:
        if name != "nominal":
            out[name]["p95_factor_rigid_body"] = out["nominal"]["rigid_body"]["p95_m"] / out[name]["rigid_body"]["p95_m"]
            print(f"rigid body: {name}'s 95th-percentile miss {out[name]['p95_factor_rigid_body']:.2f}x below the calm-air "
                  "optimum's")  # fmt: skip
    return out


def calibrated(base, saved: dict, calibration: Path, n: int, judge: int, max_iter: int, root: Path) -> dict:
    """The default robust schedule optimised on the point mass flying ``calibration`` (a calibration
    file, e.g. ``jaxflight calibrate --altitude 250 --airspeed 90``) in place of Table 1, at the same
    threshold, judged on the point mass (that calibration) and on the rigid body."""
    import json

    import numpy as np

    threshold = optimize.Threshold(saved["threshold_m"])
    on_file = base.replace(settings=sweep.schedule_settings((0.0,), {}, tables=calibration))
    path = root / "robust_calibrated.json"
    if path.exists():
        s = optimize.RobustSchedule.from_json(json.loads(path.read_text()))
    else:
        s = optimize.robust_schedule(on_file, samples=256, threshold=threshold, max_iter=max_iter,
                                     checkpoint=root / "robust_calibrated.npz")  # fmt: skip
        path.write_text(json.dumps(s.to_json(), default=float))
    out = {"calibration": str(calibration), "status": s.status, "iterations": s.iterations, "optimisation_s": s.seconds,
           "training": s.training, "commands": {f: list(v) for f, v in s.commands.items()}}  # fmt: skip
    nominal = optimize.judge_schedule(dataclasses_replace(s, commands={f: (0.0,) * len(s.times) for f in s.commands}),
                                      on_file, root / "calibrated_nominal_point_mass", samples=judge)  # fmt: skip
    out["nominal_point_mass"] = nominal
    out["judged"] = optimize.judge_schedule(s, on_file, root / "robust_calibrated_point_mass", samples=judge)
    flown = optimize.judge_schedule(s, base, root / "robust_calibrated_rigid_body", samples=n, model="rigid_body")
    d = optimize.flight_distances(root / "robust_calibrated_point_mass", root / "robust_calibrated_rigid_body")
    flown["from_point_mass"] = {k: v for k, v in d.items() if k.endswith("_m")}
    with np.load(root / "robust_calibrated_point_mass" / "misses.npz") as f:
        out["point_mass_same_winds"] = optimize.miss_statistics({k: f[k][:n] for k in f.files})
    out["rigid_body"] = flown
    j, r = out["judged"], flown
    print(f"on the calibrated point mass: {s.status} in {s.iterations} iterations ({s.seconds:.0f} s); point mass on {judge} "
          f"fresh winds p95 {j['p95_m']:.1f} m (calm-air optimum {nominal['p95_m']:.1f} m); rigid body on {n}: mean "
          f"{r['mean_m']:.1f} m, p95 {r['p95_m']:.1f} m, max {r['max_m']:.1f} m (cross {r['cross_mean_m']:+.1f} +- "
          f"{r['cross_std_m']:.1f} m, height {r['height_error_mean_m']:+.1f} +- {r['height_error_std_m']:.1f} m); apart "
          f"{d['horizontal_median_m']:.1f} / {d['horizontal_max_m']:.1f} m horizontally, {d['vertical_median_m']:.1f} / "
          f"{d['vertical_max_m']:.1f} m vertically")  # fmt: skip
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=256, help="training winds of the robust optimum")
    ap.add_argument("--judge", type=int, default=10_000, help="fresh winds both optima are flown on")
    ap.add_argument("--max-iter", type=int, default=150)
    ap.add_argument("--out", type=Path, help="folder for the two judging sweeps (default: a temporary one)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--float32-only", action="store_true",
                    help="only the float32 check, of the robust schedule in benchmarks/results/robust_approach.json")  # fmt: skip
    ap.add_argument("--calibrated", type=Path, metavar="FILE",
                    help="with --rigid-body: also the default robust schedule optimised on the point mass with this "
                         "calibration file in place of Table 1")  # fmt: skip
    ap.add_argument("--rigid-body", type=int, metavar="N",
                    help="only the rigid-body flights (N fresh winds) of the saved schedules and of one without sideslip")
    args = ap.parse_args(argv)

    base = sweep.load_sweep("robust_approach")
    if args.rigid_body:
        import json

        saved = json.loads((Path(__file__).parent / "results" / "robust_approach.json").read_text())
        tmp = tempfile.TemporaryDirectory() if args.out is None else None
        root = Path(tmp.name) if tmp else args.out
        root.mkdir(parents=True, exist_ok=True)
        result = {"benchmark": "robust_approach_rigid_body", "date": time.strftime("%Y-%m-%d"), "machine": _machine(),
                  "cpu_count": jax.local_device_count(), "jax": jax.__version__, "judge": args.judge,
                  **rigid_body(base, saved, args.rigid_body, args.judge, args.max_iter, root)}  # fmt: skip
        if args.calibrated is not None:
            result["calibrated"] = calibrated(base, saved, args.calibrated.resolve(), args.rigid_body, args.judge,
                                              args.max_iter, root)  # fmt: skip
        write_json(args.json, result)
        return result
    if args.float32_only:
        import json

        saved = json.loads((Path(__file__).parent / "results" / "robust_approach.json").read_text())
        result = {"benchmark": "robust_approach_float32", "date": time.strftime("%Y-%m-%d"), "machine": _machine(),
                  "jax": jax.__version__, **float32_accuracy(base, saved)}  # fmt: skip
        print(result)
        write_json(args.json, result)
        return result
    threshold = optimize.threshold_of(base)
    print(f"threshold {threshold.distance:.1f} m from the start, aim height {threshold.height:g} m")
    result = {"benchmark": "robust_approach", "date": time.strftime("%Y-%m-%d"), "machine": _machine(),
              "cpu_count": jax.local_device_count(), "jax": jax.__version__, "sweep": "robust_approach",
              "dt_s": base.dt, "duration_s": base.duration, "threshold_m": threshold.distance}  # fmt: skip
    schedules = {
        "nominal": optimize.robust_schedule(base, nominal=True, threshold=threshold, max_iter=args.max_iter, progress=False),
        "robust": optimize.robust_schedule(base, samples=args.samples, threshold=threshold, max_iter=args.max_iter, progress=True),
    }
    tmp = tempfile.TemporaryDirectory() if args.out is None else None
    root = Path(tmp.name) if tmp else args.out
    for name, s in schedules.items():
        t = time.perf_counter()
        judged = optimize.judge_schedule(s, base, root / name, samples=args.judge)
        judged["seconds"] = time.perf_counter() - t
        result[name] = {
            "status": s.status, "iterations": s.iterations, "optimisation_s": s.seconds, "objective_m": s.objective,
            "training_samples": len(s.samples), "training_seed": s.seed, "training": s.training, "judged": judged,
            "commands": {f: list(v) for f, v in s.commands.items()}, "times_s": list(s.times),
            "maneuver_toml": s.maneuver_toml(),
        }  # fmt: skip
        print(f"{name}: {s.status} in {s.iterations} iterations, {s.seconds:.1f} s; training mean/p95 "
              f"{s.training['mean_m']:.1f}/{s.training['p95_m']:.1f} m; on {args.judge} fresh winds mean "
              f"{judged['mean_m']:.1f} m, std {judged['std_m']:.1f} m, p95 {judged['p95_m']:.1f} m, max {judged['max_m']:.1f} m "
              f"(cross {judged['cross_mean_m']:+.1f} +- {judged['cross_std_m']:.1f} m, height {judged['height_error_mean_m']:+.1f} "
              f"+- {judged['height_error_std_m']:.1f} m), judged in {judged['seconds']:.1f} s")  # fmt: skip
    result["p95_factor"] = result["nominal"]["judged"]["p95_m"] / result["robust"]["judged"]["p95_m"]
    print(f"95th-percentile miss: nominal {result['nominal']['judged']['p95_m']:.1f} m, robust "
          f"{result['robust']['judged']['p95_m']:.1f} m: {result['p95_factor']:.2f}x lower")  # fmt: skip
    result["evaluation"] = evaluation_cost(base, schedules["robust"], args.samples)
    e = result["evaluation"]
    print(f"{args.samples} flights: forward {e['forward_s']:.2f} s, value and gradient {e['value_and_gradient_s']:.2f} s "
          f"({e['gradient_over_forward']:.1f}x)")  # fmt: skip
    print(schedules["robust"].maneuver_toml())
    if tmp:
        tmp.cleanup()
    write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
