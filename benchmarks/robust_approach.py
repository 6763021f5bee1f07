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

Run:
    python benchmarks/robust_approach.py --json benchmarks/results/robust_approach.json
    python benchmarks/robust_approach.py --float32-only --json benchmarks/results/robust_approach_float32.json
"""

from __future__ import annotations

import argparse
import tempfile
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


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=256, help="training winds of the robust optimum")
    ap.add_argument("--judge", type=int, default=10_000, help="fresh winds both optima are flown on")
    ap.add_argument("--max-iter", type=int, default=150)
    ap.add_argument("--out", type=Path, help="folder for the two judging sweeps (default: a temporary one)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--float32-only", action="store_true",
                    help="only the float32 check, of the robust schedule in benchmarks/results/robust_approach.json")  # fmt: skip
    args = ap.parse_args(argv)

    base = sweep.load_sweep("robust_approach")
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
