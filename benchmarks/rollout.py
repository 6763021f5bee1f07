"""Batched rollout throughput of the rigid-body F-16, and the JSBSim peer.

What is measured (one process, one run, so the ratios are fair):

* ``rollout``: aircraft-steps per second of ``jax.jit(jax.vmap(f16.simulate))``
  (RK4, dt 0.01 s, trimmed at 3000 m and 200 m/s, batch 1, 1,024 and 16,384,
  float32 and float64), the batch sharded over the host CPU devices
  (``--host-devices``, default one per core; see ``_devices.py``). Compile time is measured separately (ahead-of-time
  ``lower().compile()``); the rate is the best of several timed calls after a
  warm-up, synchronised with ``jax.block_until_ready``. The horizon is chosen
  per batch so that one call lasts about a second; the rate does not depend on
  it.
* ``gradient``: a 65-s rollout loss (mean squared altitude error plus pitch
  rate) and its ``jax.value_and_grad`` with respect to an elevator offset,
  batch 1 and 1,024: forward and gradient time, their ratio, and the memory
  XLA plans for each (``memory_analysis()``: arguments, outputs and
  temporaries), with the default checkpointing and without.
* ``jsbsim``: JSBSim's own F-16 (``pip install jsbsim``) trimmed at the same
  condition, flown at 120 Hz for 65 s in a Python loop on one core
  (``benchmarks/jsbsim_peer.py``), and the ratio of the batched rollout's rate
  to it.

Run:
    python benchmarks/rollout.py                      # everything (~5 minutes)
    python benchmarks/rollout.py --quick              # smaller batches, shorter runs
    python benchmarks/rollout.py --json results.json  # also write the records

Records (``--json``) are a list of dicts with at least ``model``, ``dtype``,
``batch``, ``aircraft_steps_per_s`` and ``compile_s``; gradient records carry
``forward_s``, ``gradient_s``, ``gradient_over_forward`` and the memory
figures; the JSBSim record carries ``steps_per_s``.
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

DT = 0.01


def _trimmed(dtype, batch):
    params = f16.default_params(dtype)
    trim = f16.trim(params, 200.0, 3000.0)
    # spread the batch over slightly different altitudes so no two lanes are equal
    offsets = jnp.linspace(0.0, 50.0, batch, dtype=dtype)
    states = jax.tree.map(lambda a: jnp.broadcast_to(a, (batch,)).astype(dtype), trim.state)
    states = states.replace(h=states.h + offsets)
    return params, states, trim.controls


def _best_time(fn, args, repeats):
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - start)
    return best


def _memory(compiled):
    try:
        m = compiled.memory_analysis()
        return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)
    except Exception:  # not every backend reports it
        return None


def bench_rollout(dtype, batch, n_steps, repeats):
    params, states, controls = _trimmed(dtype, batch)

    def run(s):
        return f16.simulate(params, s, controls, n_steps=n_steps, save_every=n_steps).final.h

    fn = jax.jit(jax.vmap(run))
    states = shard_batch(states, batch)
    start = time.perf_counter()
    compiled = fn.lower(states).compile()
    compile_s = time.perf_counter() - start
    seconds = _best_time(compiled, (states,), repeats)
    return {
        "benchmark": "rollout", "model": "f16", "host_devices": jax.device_count(), "dtype": jnp.dtype(dtype).name, "batch": batch,
        "n_steps": n_steps, "aircraft_steps_per_s": batch * n_steps / seconds, "compile_s": compile_s,
        "seconds_per_call": seconds,
    }  # fmt: skip


def bench_gradient(dtype, batch, n_steps, checkpoint, repeats):
    params, states, controls = _trimmed(dtype, batch)

    def loss(delta, s):
        c = controls.replace(elevator=controls.elevator + delta)
        traj = f16.simulate(params, s, c, n_steps=n_steps, checkpoint=checkpoint)
        return jnp.mean((traj.state.h - s.h) ** 2) + jnp.mean(traj.state.q**2)

    delta = jnp.asarray(1e-3, dtype)
    forward = jax.jit(lambda d, s: jnp.sum(jax.vmap(loss, in_axes=(None, 0))(d, s)))
    gradient = jax.jit(jax.value_and_grad(lambda d, s: jnp.sum(jax.vmap(loss, in_axes=(None, 0))(d, s))))
    out = {"benchmark": "gradient", "model": "f16", "dtype": jnp.dtype(dtype).name, "batch": batch,
           "n_steps": n_steps, "horizon_s": n_steps * DT, "checkpoint": str(checkpoint)}  # fmt: skip
    for name, fn in (("forward", forward), ("gradient", gradient)):
        start = time.perf_counter()
        compiled = fn.lower(delta, states).compile()
        out[f"{name}_compile_s"] = time.perf_counter() - start
        out[f"{name}_s"] = _best_time(compiled, (delta, states), repeats)
        out[f"{name}_memory_bytes"] = _memory(compiled)
    out["gradient_over_forward"] = out["gradient_s"] / out["forward_s"]
    out["aircraft_steps_per_s"] = batch * n_steps / out["forward_s"]
    out["compile_s"] = out["forward_compile_s"]
    return out


def bench_jsbsim():
    try:
        from jsbsim_peer import measure_jsbsim_f16
    except ImportError as exc:  # pragma: no cover - jsbsim_peer is beside this file
        return {"benchmark": "jsbsim", "error": str(exc)}
    try:
        r = measure_jsbsim_f16(altitude_m=3000.0, airspeed_mps=200.0, duration_s=65.0, rate_hz=120.0, repeats=5)
    except RuntimeError as exc:
        return {"benchmark": "jsbsim", "error": str(exc)}
    return {**r, "benchmark": "jsbsim", "model": "jsbsim_f16", "dtype": "float64", "batch": 1,
            "steps_per_s": r["steps_per_s_best"], "aircraft_steps_per_s": r["steps_per_s_best"],
            "compile_s": 0.0}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description="F-16 rollout throughput, gradient cost and the JSBSim peer.")
    parser.add_argument("--json", metavar="FILE", help="write the records to FILE (a JSON list)")
    parser.add_argument("--quick", action="store_true", help="smaller batches and horizons")
    parser.add_argument("--no-gradient", action="store_true", help="skip the 65-s gradient measurements")
    parser.add_argument("--host-devices", type=int, default=HOST_DEVICES, help="CPU devices to shard batches over (default: one per core)")
    args = parser.parse_args()

    records = []
    machine = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
               "jax": jax.__version__, "backend": jax.default_backend(), "devices": jax.device_count()}  # fmt: skip
    print(f"jax {jax.__version__} on {jax.default_backend()} ({machine['cpus']} CPUs)")

    peer = bench_jsbsim()
    records.append(peer)
    jsbsim_rate = peer.get("steps_per_s")
    if jsbsim_rate:
        print(f"JSBSim F-16, 120 Hz, one core: {jsbsim_rate:,.0f} steps/s (trim ok: {peer.get('trim_ok')})")
    else:
        print(f"JSBSim not measured: {peer.get('error')}")

    plan = [(1, 2000), (1024, 400), (16384, 60)] if args.quick else [(1, 6500), (1024, 1000), (16384, 100)]
    repeats = 2 if args.quick else 5
    print(f"\n{'dtype':8} {'batch':>6} {'aircraft-steps/s':>17} {'x JSBSim':>9} {'compile s':>10}")
    for dtype in (jnp.float32, jnp.float64):
        for batch, n_steps in plan:
            r = bench_rollout(dtype, batch, n_steps, repeats)
            if jsbsim_rate:
                r["ratio_to_jsbsim"] = r["aircraft_steps_per_s"] / jsbsim_rate
            records.append(r)
            ratio = f"{r['ratio_to_jsbsim']:9.1f}" if jsbsim_rate else f"{'-':>9}"
            print(f"{r['dtype']:8} {batch:>6} {r['aircraft_steps_per_s']:>17,.0f} {ratio} {r['compile_s']:>10.1f}")

    if not args.no_gradient:
        grad_plan = [(1, "auto"), (1, None)] + ([] if args.quick else [(1024, "auto")])
        n_steps = 1000 if args.quick else 6500
        print(f"\nGradient of a {n_steps * DT:g}-s rollout loss (float32 and float64):")
        print(f"{'dtype':8} {'batch':>6} {'checkpoint':>10} {'fwd s':>8} {'grad s':>8} {'ratio':>6} {'fwd MB':>8} {'grad MB':>8} {'grad compile s':>15}")
        for dtype in (jnp.float32, jnp.float64):
            for batch, checkpoint in grad_plan:
                r = bench_gradient(dtype, batch, n_steps, checkpoint, 2 if args.quick else 3)
                records.append(r)
                mb = lambda b: f"{b / 2**20:8.1f}" if b is not None else f"{'-':>8}"  # noqa: E731
                print(f"{r['dtype']:8} {batch:>6} {str(checkpoint):>10} {r['forward_s']:8.3f} {r['gradient_s']:8.3f} "
                      f"{r['gradient_over_forward']:6.2f} {mb(r['forward_memory_bytes'])} {mb(r['gradient_memory_bytes'])} "
                      f"{r['gradient_compile_s']:15.1f}")  # fmt: skip

    for r in records:
        r.update(machine)
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
        print(f"\nwrote {len(records)} records to {args.json}")


if __name__ == "__main__":
    main()
