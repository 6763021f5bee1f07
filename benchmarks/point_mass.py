"""Point-mass rollout throughput against the rigid body, and its gradient cost.

What is measured (one process, one run, so the ratios are fair):

* ``rollout``: aircraft-steps per second of ``jax.jit(jax.vmap(...))`` over
  ``point_mass.simulate`` and, in the same run, ``f16.simulate`` (RK4, dt
  0.01 s, both trimmed at 3000 m and 200 m/s, batch 1, 1,024 and 16,384,
  float32 and float64), and their ratio. The batch is sharded over the host
  CPU devices (``--host-devices``, default: one per core, set through
  ``XLA_FLAGS=--xla_force_host_platform_device_count``), which on this
  machine is 1.5-2 times faster than one device using both cores. Compile
  time is measured separately (ahead-of-time ``lower().compile()``). The two
  models are timed alternately, several rounds, best of each, so that a
  shared machine's load changes hit both alike. Each record also counts the
  XLA kernels of one RK4 step (``kernels_per_step``, ``fusions_per_step``;
  :func:`loop_kernels`): at every batch the CPU runtime runs them one after
  another, each a pass over the batch, which is what sets both models' rates.
* ``gradient``: a 100-s (10,000-step) point-mass rollout loss (squared
  altitude and cross-track error of a bank-angle manoeuvre) and its
  ``jax.value_and_grad`` with respect to the C_L, C_D, C_C tables and the
  three time constants, batch 1 and 1,024: forward and gradient time, their
  ratio, and the memory XLA plans for each (``memory_analysis()``), with the
  default checkpointing and without.

Run:
    python benchmarks/point_mass.py                      # everything (~5 minutes)
    python benchmarks/point_mass.py --quick              # smaller batches, shorter runs
    python benchmarks/point_mass.py --json results.json  # also write the records
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).parent))
from _devices import configure_host_devices, shard_batch  # noqa: E402

HOST_DEVICES = configure_host_devices()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

from jaxflight import f16  # noqa: E402
from jaxflight.integrate import loop_kernels  # noqa: E402
from jaxflight import point_mass as pm  # noqa: E402

from rollout import _best_time, _memory  # noqa: E402
from rollout import _trimmed as _trimmed_f16  # noqa: E402

DT = 0.01


def _trimmed(dtype, batch):
    params = pm.default_params(dtype)
    trim = pm.trim(params, 200.0, 3000.0)
    offsets = jnp.linspace(0.0, 50.0, batch, dtype=dtype)  # no two lanes equal
    states = jax.tree.map(lambda a: jnp.broadcast_to(a, (batch,)).astype(dtype), trim.state)
    return params, states.replace(h=states.h + offsets), trim.command


def _compiled_rollout(model, dtype, batch, n_steps, check_envelope=True):
    if model == "point_mass":
        params, states, command = _trimmed(dtype, batch)

        def run(s):
            return pm.simulate(params, s, command, n_steps=n_steps, save_every=n_steps, check_envelope=check_envelope).final.h
    else:
        params, states, controls = _trimmed_f16(dtype, batch)

        def run(s):
            return f16.simulate(params, s, controls, n_steps=n_steps, save_every=n_steps).final.h

    states = shard_batch(states, batch)
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(run)).lower(states).compile()
    return compiled, states, time.perf_counter() - start


def rigid_body_steps(n_steps: int) -> int:
    """The rigid body's rollout length when the point mass's is ``n_steps``: a quarter (it is
    slower per step, so both calls take comparable time), at least 20 steps."""
    return max(n_steps // 4, 20)


def bench_pair(dtype, batch, n_steps, rounds):
    """Point-mass and rigid-body rollouts, timed alternately; best of ``rounds``."""
    runs = {m: _compiled_rollout(m, dtype, batch, n_steps if m == "point_mass" else rigid_body_steps(n_steps))
            for m in ("point_mass", "f16")}  # fmt: skip
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(rounds):
        for model, (compiled, states, _) in runs.items():
            best[model] = min(best[model], _best_time(compiled, (states,), 1))
    records = []
    for model, (_, _, compile_s) in runs.items():
        steps = n_steps if model == "point_mass" else rigid_body_steps(n_steps)
        records.append({
            "benchmark": "rollout", "model": model, "dtype": jnp.dtype(dtype).name, "batch": batch,
            "n_steps": steps, "aircraft_steps_per_s": batch * steps / best[model], "compile_s": compile_s,
            "seconds_per_call": best[model], "host_devices": jax.device_count(),
            **(loop_kernels(runs[model][0], steps) or {}),
        })  # fmt: skip
    records[0]["ratio_to_rigid_body"] = records[0]["aircraft_steps_per_s"] / records[1]["aircraft_steps_per_s"]
    return records


def bench_gradient(dtype, batch, n_steps, checkpoint, repeats):
    params, states, command = _trimmed(dtype, batch)
    t = jnp.arange(n_steps, dtype=dtype) * DT
    commands = pm.Command(
        alpha=command.alpha + 0.0 * t, beta=0.0 * t, phi=0.6 * jnp.sin(2 * jnp.pi * t / 40.0), thrust=command.thrust + 0.0 * t
    )  # fmt: skip
    theta = {"cl": params.cl.values, "cd": params.cd.values, "cc": params.cc.values,
             "tau": jnp.stack([params.tau_alpha, params.tau_beta, params.tau_phi])}  # fmt: skip

    def loss(theta, s):
        p = params.replace(
            cl=params.cl.replace(values=theta["cl"]), cd=params.cd.replace(values=theta["cd"]),
            cc=params.cc.replace(values=theta["cc"]),
            tau_alpha=theta["tau"][0], tau_beta=theta["tau"][1], tau_phi=theta["tau"][2],
        )  # fmt: skip
        traj = pm.simulate(p, s, commands, n_steps=n_steps, checkpoint=checkpoint)
        return jnp.mean((traj.state.h - s.h) ** 2) + 1e-3 * jnp.mean(traj.state.y**2)

    def total(theta, s):
        return jnp.sum(jax.vmap(loss, in_axes=(None, 0))(theta, s))

    forward = jax.jit(total)
    gradient = jax.jit(jax.value_and_grad(total))
    out = {"benchmark": "gradient", "model": "point_mass", "dtype": jnp.dtype(dtype).name, "batch": batch,
           "n_steps": n_steps, "horizon_s": n_steps * DT, "checkpoint": str(checkpoint)}  # fmt: skip
    for name, fn in (("forward", forward), ("gradient", gradient)):
        start = time.perf_counter()
        compiled = fn.lower(theta, states).compile()
        out[f"{name}_compile_s"] = time.perf_counter() - start
        out[f"{name}_s"] = _best_time(compiled, (theta, states), repeats)
        out[f"{name}_memory_bytes"] = _memory(compiled)
    out["gradient_over_forward"] = out["gradient_s"] / out["forward_s"]
    out["aircraft_steps_per_s"] = batch * n_steps / out["forward_s"]
    out["compile_s"] = out["forward_compile_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description="Point-mass rollout throughput (vs the rigid body) and gradient cost.")
    parser.add_argument("--json", metavar="FILE", help="write the records to FILE (a JSON list)")
    parser.add_argument("--quick", action="store_true", help="smaller batches and horizons")
    parser.add_argument("--no-gradient", action="store_true",
                        help="skip the gradient measurements (with --json: replace only the rollout records in FILE)")
    parser.add_argument("--no-rollout", action="store_true",
                        help="skip the rollout measurements (with --json: replace only the gradient records in FILE)")
    parser.add_argument("--host-devices", type=int, default=HOST_DEVICES, help="CPU devices to shard batches over (default: one per core)")
    args = parser.parse_args()

    records = []
    machine = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
               "jax": jax.__version__, "backend": jax.default_backend(), "devices": jax.device_count()}  # fmt: skip
    print(f"jax {jax.__version__} on {jax.default_backend()} ({machine['cpus']} CPUs)")

    plan = [(1, 2000), (1024, 400), (16384, 60)] if args.quick else [(1, 10000), (1024, 3000), (16384, 400)]
    rounds = 2 if args.quick else 5
    print(f"host devices: {jax.device_count()}")
    print(f"\n{'dtype':8} {'batch':>6} {'point-mass steps/s':>19} {'rigid steps/s':>14} {'ratio':>6} {'pm compile s':>13} "
          f"{'kernels per step, pm / rigid':>29}")
    for dtype in (jnp.float32, jnp.float64) if not args.no_rollout else ():
        for batch, n_steps in plan:
            point, rigid = bench_pair(dtype, batch, n_steps, rounds)
            records += [point, rigid]
            print(f"{point['dtype']:8} {batch:>6} {point['aircraft_steps_per_s']:>19,.0f} {rigid['aircraft_steps_per_s']:>14,.0f} "
                  f"{point['ratio_to_rigid_body']:6.1f} {point['compile_s']:>13.1f} "
                  f"{point.get('kernels_per_step', '-'):>14} / {rigid.get('kernels_per_step', '-')}")  # fmt: skip

    if not args.no_gradient:
        n_steps = 2000 if args.quick else 10000
        grad_plan = [(1, "auto"), (1, None)]
        print(f"\nGradient of a {n_steps * DT:g}-s point-mass rollout loss w.r.t. the tables and time constants:")
        print(f"{'dtype':8} {'batch':>6} {'checkpoint':>10} {'fwd s':>8} {'grad s':>8} {'ratio':>6} {'fwd MB':>8} {'grad MB':>8} {'grad compile s':>15}")
        for dtype in (jnp.float32, jnp.float64):
            # batch 1,024 in float32 only: in float64 it takes minutes per call
            for batch, checkpoint in grad_plan + ([(1024, "auto")] if dtype == jnp.float32 and not args.quick else []):
                r = bench_gradient(dtype, batch, n_steps, checkpoint, 2 if args.quick else 3)
                records.append(r)
                mb = lambda b: f"{b / 2**20:8.1f}" if b is not None else f"{'-':>8}"  # noqa: E731
                print(f"{r['dtype']:8} {batch:>6} {str(checkpoint):>10} {r['forward_s']:8.3f} {r['gradient_s']:8.3f} "
                      f"{r['gradient_over_forward']:6.2f} {mb(r['forward_memory_bytes'])} {mb(r['gradient_memory_bytes'])} "
                      f"{r['gradient_compile_s']:15.1f}")  # fmt: skip

    for r in records:
        r.update(machine)
    if args.json:
        skipped = "gradient" if args.no_gradient else "rollout" if args.no_rollout else None
        if skipped and Path(args.json).exists():  # keep the records of the part not run, from an earlier run
            kept = [r for r in json.loads(Path(args.json).read_text()) if r.get("benchmark") == skipped]
            records = records + kept if skipped == "gradient" else kept + records
        Path(args.json).write_text(json.dumps(records, indent=1))
        print(f"\nwrote {len(records)} records to {args.json}")


if __name__ == "__main__":
    main()
