"""Closed-loop rollouts: both models under the autopilots of the comparison study.

What is measured (one process): ``autopilot.fly_rigid_body`` and ``autopilot.fly_point_mass``
along maneuver 1's commands (alpha 2.5 deg, bank -45 / +45 / -45 deg, speed law at 200 m/s) for
65 s at dt 0.01 s from level trim at 3000 m, 200 m/s, at batch 1 and 256 (vmapped over the
initial altitude), float32 and float64: compile time, the best wall time of a few runs after the
warm-up, aircraft-steps per second, and the XLA kernels of one closed-loop RK4 step
(:func:`jaxflight.integrate.loop_kernels`, with XLA's default flags).

The study, the calibration's training data and the autopilot sweeps all fly these loops.

Run:
    python benchmarks/closed_loop.py                      # ~2-4 minutes on 2 cores
    python benchmarks/closed_loop.py --quick              # batch 1 only, float64
    python benchmarks/closed_loop.py --json benchmarks/results/closed_loop.json
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: float64 must be available

import jax.numpy as jnp  # noqa: E402

from jaxflight import autopilot, f16  # noqa: E402
from jaxflight import point_mass as pm  # noqa: E402

DURATION, DT = 65.0, 0.01


def _loop_kernels(compiled, n_steps):
    try:
        from jaxflight.integrate import loop_kernels
    except ImportError:  # older versions of the package: no kernel count
        return None
    return loop_kernels(compiled, n_steps)


def _setup(model: str, dtype):
    deg = math.pi / 180.0
    gains = autopilot.default_gains().astype(dtype)
    if model == "rigid_body":
        params = f16.default_params(dtype)
        trim = f16.trim(f16.default_params(), 200.0, 3000.0)
        fly = autopilot.fly_rigid_body
    else:
        params = pm.calibrated_params(3000.0, 200.0, dtype)
        trim = pm.trim(pm.calibrated_params(3000.0, 200.0), 200.0, 3000.0)
        fly = autopilot.fly_point_mass
    state = jax.tree.map(lambda a: jnp.asarray(a, dtype), trim.state)
    sched = autopilot.schedule(DURATION, DT, alpha=2.5 * deg, beta=0.0, speed=200.0,
                               phi=[(0.0, 0.0), (2.0, -45 * deg), (22.0, 45 * deg), (42.0, -45 * deg)])  # fmt: skip
    sched = jax.tree.map(lambda a: jnp.asarray(a, dtype), sched)
    return params, gains, state, sched, fly


def bench(model: str, dtype, batch: int, repeats: int) -> dict:
    params, gains, state, sched, fly = _setup(model, dtype)
    n_steps = round(DURATION / DT)

    def one(dh):
        x = state.replace(h=state.h + dh)
        return fly(params, gains, x, sched, dt=DT).path.h[-1]

    run = jax.jit(jax.vmap(one))
    dh = jnp.linspace(0.0, 10.0, batch, dtype=dtype)
    start = time.perf_counter()
    compiled = run.lower(dh).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(dh))
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(dh))
        best = min(best, time.perf_counter() - start)
    kernels = _loop_kernels(compiled, n_steps)
    record = {"benchmark": "closed_loop", "model": model, "dtype": jnp.dtype(dtype).name, "batch": batch, "n_steps": n_steps,
              "compile_s": compile_s, "best_s": best, "aircraft_steps_per_s": batch * n_steps / best,
              **(kernels or {})}  # fmt: skip
    print(f"  {model:10s} {record['dtype']} batch {batch:4d}: compile {compile_s:5.1f} s, run {best:7.3f} s, "
          f"{record['aircraft_steps_per_s'] / 1e6:6.3f} M aircraft-steps/s, kernels/step {record.get('kernels_per_step')}",
          file=sys.stderr)  # fmt: skip
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="batch 1 in float64 only")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    args = parser.parse_args(argv)
    cases = [(jnp.float64, 1)] if args.quick else [(jnp.float64, 1), (jnp.float32, 1), (jnp.float64, 256), (jnp.float32, 256)]
    records = [bench(model, dtype, batch, args.repeats) for dtype, batch in cases for model in ("rigid_body", "point_mass")]
    out = {"meta": {"machine": platform.machine(), "processor": platform.processor(), "jax": jax.__version__,
                    "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}, "records": records}  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
