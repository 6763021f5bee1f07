"""Where the point-mass model's time goes: its rollout with parts replaced by constants.

Issue 3 asks for point-mass rollouts at 5 times the rigid body's
aircraft-steps per second. This benchmark measures how far that is from
what the point mass's structure allows. In one process it times, alternately
and best of several rounds (as ``benchmarks/point_mass.py`` does):

* the rigid-body F-16 rollout (``f16.simulate``, trimmed, fixed controls);
* the point-mass rollout (``point_mass.simulate``, trimmed, fixed command);
* the same point-mass rollout with, cumulatively,

  1. ``engine``: the engine's thrust tables (idle, military, maximum over
     altitude and Mach) replaced by constant levels, so that the throttle
     inversion and the power lag stay but no table is read;
  2. ``atmosphere``: the standard atmosphere replaced by a constant density
     and speed of sound;
  3. ``tables``: the C_L, C_D, C_C lookups replaced by linear functions of
     the cell offsets (no gather; not constants, so XLA cannot fold the
     forces away);
  4. ``envelope``: the per-step envelope check switched off
     (``check_envelope=False``).

The last row is the point mass's kinematics, lags, trigonometry, fusion
barriers and RK4 alone: an upper bound on what any cheaper engine,
atmosphere or table lookup could give the model. The replacements patch
module attributes of ``jaxflight`` for the rest of the process, after every
unpatched program has been compiled; the numbers they produce are not
flights, only costs.

Batches are sharded over the host CPU devices as in ``benchmarks/point_mass.py``.

Run:
    python benchmarks/point_mass_parts.py --json benchmarks/results/point_mass_parts.json
    python benchmarks/point_mass_parts.py --quick
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).parent))
from _devices import configure_host_devices  # noqa: E402

HOST_DEVICES = configure_host_devices()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from jaxflight import atmosphere as _atmosphere  # noqa: E402
from jaxflight import engine as _engine  # noqa: E402
from jaxflight import point_mass as pm  # noqa: E402

from point_mass import _compiled_rollout, loop_kernels, rigid_body_steps  # noqa: E402
from rollout import _best_time  # noqa: E402

PARTS = ("engine", "atmosphere", "tables", "envelope")
"""The parts replaced, cumulatively, in this order."""


def _replace(part: str) -> None:
    """Replace ``part`` by a constant (or, for the tables, a cheap linear function) for the rest of the process."""
    if part == "engine":
        _engine.thrust_levels = lambda engine, h, mach: (0 * h + 1.0e4, 0 * h + 5.0e4, 0 * h + 1.0e5)
    elif part == "atmosphere":
        _atmosphere.evaluate = lambda atmosphere, h: SimpleNamespace(density=0 * h + 0.909, speed_of_sound=0 * h + 328.6)
    elif part == "tables":
        coefficients = pm.Params.coefficients

        class Linear:
            def __init__(self, table):
                self.row_axis, self.col_axis = table.row_axis, table.col_axis

            def columns_at(self, a, b):
                return (0.1 * a.offset + 0.01 * b.offset, 0.01 * a.offset + 0.02, 0.05 * b.offset)

        pm.Params.coefficients = lambda self: Linear(coefficients(self))
    elif part != "envelope":
        raise ValueError(part)
    jax.clear_caches()  # the rollout is jitted inside: trace it again with the replacement


def bench_batch(dtype, batch: int, n_steps: int, rounds: int) -> list[dict]:
    """The rigid body, the point mass, and the point mass with each part replaced (cumulatively)."""
    rb_steps = rigid_body_steps(n_steps)
    runs = {"f16": (_compiled_rollout("f16", dtype, batch, rb_steps), rb_steps), "point_mass": (_compiled_rollout("point_mass", dtype, batch, n_steps), n_steps)}
    for k, part in enumerate(PARTS):
        _replace(part)
        label = "point_mass without " + ", ".join(PARTS[: k + 1])
        runs[label] = (_compiled_rollout("point_mass", dtype, batch, n_steps, check_envelope="envelope" not in PARTS[: k + 1]), n_steps)
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(rounds):
        for name, ((compiled, states, _), _steps) in runs.items():
            best[name] = min(best[name], _best_time(compiled, (states,), 1))
    rb_rate = batch * rb_steps / best["f16"]
    records = []
    for name, ((compiled, _, compile_s), steps) in runs.items():
        rate = batch * steps / best[name]
        records.append({
            "benchmark": "point_mass_parts", "model": name, "dtype": jnp.dtype(dtype).name, "batch": batch, "n_steps": steps,
            "aircraft_steps_per_s": rate, "ratio_to_rigid_body": rate / rb_rate, "compile_s": compile_s,
            "host_devices": jax.device_count(), **(loop_kernels(compiled, steps) or {}),
        })  # fmt: skip
    return records


_ORIGINALS = (_engine.thrust_levels, _atmosphere.evaluate, pm.Params.coefficients)


def _restore() -> None:
    """Undo :func:`_replace` (the patches are process-wide; each batch starts unpatched)."""
    _engine.thrust_levels, _atmosphere.evaluate, pm.Params.coefficients = _ORIGINALS
    jax.clear_caches()


def main() -> None:
    parser = argparse.ArgumentParser(description="Point-mass rollout rate with its engine, atmosphere, tables and envelope check replaced by constants.")
    parser.add_argument("--json", metavar="FILE", help="write the records to FILE (a JSON list)")
    parser.add_argument("--quick", action="store_true", help="smaller batches and horizons")
    parser.add_argument("--float64", action="store_true", help="float64 instead of float32")
    args = parser.parse_args()
    if args.float64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if args.float64 else jnp.float32
    plan = [(1, 2000), (1024, 400), (16384, 60)] if args.quick else [(1, 10000), (1024, 3000), (16384, 400)]
    rounds = 2 if args.quick else 5
    machine = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "jax": jax.__version__,
               "backend": jax.default_backend(), "devices": jax.device_count(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}  # fmt: skip
    print(f"jax {jax.__version__} on {jax.default_backend()}, {jax.device_count()} host devices, {jnp.dtype(dtype).name}")
    print(f"{'batch':>6}  {'rollout':48} {'steps/s':>12} {'vs rigid body':>14} {'kernels/step':>13}")
    records = []
    for batch, n_steps in plan:
        _restore()
        for r in bench_batch(dtype, batch, n_steps, rounds):
            r.update(machine)
            records.append(r)
            print(f"{batch:>6}  {r['model']:48} {r['aircraft_steps_per_s']:>12,.0f} {r['ratio_to_rigid_body']:>13.2f}x {r.get('kernels_per_step', '-'):>13}")
        if args.json:  # written after each batch
            Path(args.json).write_text(json.dumps(records, indent=1))
    _restore()


if __name__ == "__main__":
    main()
