"""Gather vs one-hot ("hat") weights for the F-16's 2-D aero table lookups.

What is measured: the cost of evaluating the sum of the F-16's eight 2-D
aerodynamic tables (cx, cm, cl, cn, dlda, dldr, dnda, dndr, from
``f16.default_params``) at a point (alpha, beta), batched with
``jax.jit(jax.vmap(...))``, by four interchangeable kernels:

  gather_library   the library kernel: ``Axis.cell`` (clamped floor index and
                   offset) and ``Table2D.at`` (four gathers of the corners
                   v[i, j], v[i, j+1], v[i+1, j], v[i+1, j+1]), the alpha cell
                   computed once;
  gather_slice     the same cells, the 2x2 corners read by one
                   ``lax.dynamic_slice`` (an alternative the library tried);
  hat_matmul       per axis, weights w of shape (n,) over all breakpoints,
                   ``w = where(idx == k, 1 - f, 0) + where(idx == k + 1, f, 0)``
                   (k, f from ``Axis.cell``, so extrapolation is kept), and the
                   value ``w_alpha @ Y @ w_col`` (no gather);
  hat_elementwise  the same weights, ``sum(w_alpha[:, None] * Y * w_col[None, :])``.

All tables are read at (alpha, beta) on their own column axis (cx and cm
have an elevator axis of +-24 deg, so part of the beta range extrapolates
them); column cells / weights are computed once per distinct column axis, in
every kernel. The tables are passed as jit arguments, not baked in as
constants.

For each kernel, dtype (float32, float64) and batch (1,024 and 16,384; alpha
uniform in [-15, 50] deg, beta in [-35, 35] deg, in radians), three modes:

  forward      the batched value;
  grad_inputs  ``jax.vmap(jax.grad(f, argnums=(0, 1)))``: d/dalpha and d/dbeta;
  grad_tables  gradient of the batch-summed value with respect to the table
               values (``jax.grad`` of ``sum(vmap(f)(alpha, beta))``).

The figure is evaluations (batch points) per second: compile once (reported
separately, ahead-of-time ``lower().compile()``), warm up, then the best of 5
repeats of enough back-to-back calls to last ~0.2 s each, synchronised with
``jax.block_until_ready``. Within one (dtype, batch, mode) the kernels are
timed in turn in every repeat, so load from other processes hits them alike.
Before timing, every kernel's outputs are checked against gather_library
(forward: max abs difference < 1e-5; gradients: the same bound relative to
max(1, largest reference magnitude)), in both dtypes.

Run:
    python benchmarks/lookup.py                  # full run (~2 minutes)
    python benchmarks/lookup.py --quick          # 1 repeat of ~0.05 s
    python benchmarks/lookup.py --json out.json  # also write the records
"""

from __future__ import annotations

import argparse
import json
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from jax import lax  # noqa: E402
import numpy as np  # noqa: E402

from jaxflight import f16  # noqa: E402

TABLE_NAMES = ("cx", "cm", "cl", "cn", "dlda", "dldr", "dnda", "dndr")
BATCHES = (1024, 16384)
DTYPES = (jnp.float32, jnp.float64)
MODES = ("forward", "grad_inputs", "grad_tables")
TOLERANCE = 1e-5


def load_tables(dtype):
    """The eight 2-D aero tables (Table2D), all over the same alpha axis."""
    aero = f16.default_params(dtype).aero
    tables = tuple(getattr(aero, name) for name in TABLE_NAMES)
    if len({t.row_axis.breakpoints for t in tables}) != 1:
        raise ValueError("the 2-D tables do not share one row (alpha) axis")
    return tables


def per_column_axis(tables, b, make):
    """``make(axis, b)`` for each table's column axis, once per distinct axis."""
    done = {}
    out = []
    for t in tables:
        key = t.col_axis.breakpoints
        if key not in done:
            done[key] = make(t.col_axis, b)
        out.append(done[key])
    return out


def hat_weights(axis, x):
    """Weights over all breakpoints of ``axis``: 1 - f at k, f at k + 1."""
    c = axis.cell(x)
    idx = jnp.arange(axis.size)
    return jnp.where(idx == c.index, 1.0 - c.offset, 0.0) + jnp.where(idx == c.index + 1, c.offset, 0.0)


def gather_library(a, b, tables):
    ca = tables[0].row_axis.cell(a)
    cells = per_column_axis(tables, b, lambda axis, x: axis.cell(x))
    return sum(t.at(ca, cb) for t, cb in zip(tables, cells))


def gather_slice(a, b, tables):
    ca = tables[0].row_axis.cell(a)
    cells = per_column_axis(tables, b, lambda axis, x: axis.cell(x))
    total = 0.0
    for t, cb in zip(tables, cells):
        corners = lax.dynamic_slice(t.values, (ca.index, cb.index), (2, 2))
        fa, fb = ca.offset, cb.offset
        low = (1.0 - fb) * corners[0, 0] + fb * corners[0, 1]
        high = (1.0 - fb) * corners[1, 0] + fb * corners[1, 1]
        total = total + (1.0 - fa) * low + fa * high
    return total


def hat_matmul(a, b, tables):
    wa = hat_weights(tables[0].row_axis, a)
    weights = per_column_axis(tables, b, hat_weights)
    return sum(wa @ t.values @ wb for t, wb in zip(tables, weights))


def hat_elementwise(a, b, tables):
    wa = hat_weights(tables[0].row_axis, a)
    weights = per_column_axis(tables, b, hat_weights)
    return sum(jnp.sum(wa[:, None] * t.values * wb[None, :]) for t, wb in zip(tables, weights))


VARIANTS = {
    "gather_library": gather_library,
    "gather_slice": gather_slice,
    "hat_matmul": hat_matmul,
    "hat_elementwise": hat_elementwise,
}
REFERENCE = "gather_library"


def batched(f, mode):
    """The jit-ready function of (alpha, beta, tables) that ``mode`` times."""
    if mode == "forward":
        return jax.vmap(f, in_axes=(0, 0, None))
    if mode == "grad_inputs":
        return jax.vmap(jax.grad(f, argnums=(0, 1)), in_axes=(0, 0, None))
    return jax.grad(lambda a, b, tables: jnp.sum(jax.vmap(f, in_axes=(0, 0, None))(a, b, tables)), argnums=2)


def inputs(batch, dtype, seed=0):
    rng = np.random.default_rng(seed)
    alpha = np.radians(rng.uniform(-15.0, 50.0, batch))
    beta = np.radians(rng.uniform(-35.0, 35.0, batch))
    return jnp.asarray(alpha, dtype=dtype), jnp.asarray(beta, dtype=dtype)


def max_error(out, ref, mode):
    """Largest abs difference over all leaves; for gradients, relative to
    max(1, max |ref|) (the table gradients are sums over the whole batch)."""
    diff = max(float(jnp.max(jnp.abs(o - r))) for o, r in zip(jax.tree.leaves(out), jax.tree.leaves(ref)))
    if mode == "forward":
        return diff
    return diff / max(1.0, max(float(jnp.max(jnp.abs(r))) for r in jax.tree.leaves(ref)))


def calls_per_repeat(fn, args, target_s):
    """Warm ``fn`` up and return how many back-to-back calls last ~target_s."""
    jax.block_until_ready(fn(*args))
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < 0.2 * target_s or calls < 3:
        jax.block_until_ready(fn(*args))
        calls += 1
    return max(1, math.ceil(target_s * calls / (time.perf_counter() - start)))


def seconds_per_call(fn, args, iters):
    """Mean time of ``iters`` back-to-back calls, synchronised at the end."""
    start = time.perf_counter()
    jax.block_until_ready([fn(*args) for _ in range(iters)])
    return (time.perf_counter() - start) / iters


def run(target_s, repeats):
    """Measure every (dtype, batch, mode, variant); print rows as they finish.

    Within one (dtype, batch, mode), the variants are timed in turn in every
    repeat, so load from other processes affects them alike.
    """
    records = []
    for dtype in DTYPES:
        tables = load_tables(dtype)
        for batch in BATCHES:
            args = inputs(batch, dtype) + (tables,)
            for mode in MODES:
                compiled, compile_s, reference = {}, {}, None
                for variant, f in VARIANTS.items():
                    start = time.perf_counter()
                    compiled[variant] = jax.jit(batched(f, mode)).lower(*args).compile()
                    compile_s[variant] = time.perf_counter() - start
                    out = compiled[variant](*args)
                    if reference is None:
                        reference = out
                    error = max_error(out, reference, mode)
                    if error >= TOLERANCE:
                        raise AssertionError(
                            f"{variant} {mode} {jnp.dtype(dtype).name} batch {batch}: "
                            f"differs from {REFERENCE} by {error:.3g} (tolerance {TOLERANCE})"
                        )
                iters = {v: calls_per_repeat(fn, args, target_s) for v, fn in compiled.items()}
                best = dict.fromkeys(VARIANTS, math.inf)
                for _ in range(repeats):
                    for v, fn in compiled.items():
                        best[v] = min(best[v], seconds_per_call(fn, args, iters[v]))
                for v in VARIANTS:
                    records.append({
                        "benchmark": "lookup",
                        "variant": v,
                        "dtype": jnp.dtype(dtype).name,
                        "batch": batch,
                        "mode": mode,
                        "evals_per_s": batch / best[v],
                        "compile_s": compile_s[v],
                    })
                    print_row(records[-1], records)
    return records


def rate(records, variant, dtype, batch, mode):
    for r in records:
        if (r["variant"], r["dtype"], r["batch"], r["mode"]) == (variant, dtype, batch, mode):
            return r["evals_per_s"]
    raise KeyError((variant, dtype, batch, mode))


HEADER = f"{'variant':<16} {'dtype':<8} {'batch':>6} {'mode':<12} {'evals/s':>10} {'ref/this':>9} {'compile s':>9}"


def print_row(r, records):
    speedup = rate(records, REFERENCE, r["dtype"], r["batch"], r["mode"]) / r["evals_per_s"]
    print(
        f"{r['variant']:<16} {r['dtype']:<8} {r['batch']:>6} {r['mode']:<12} "
        f"{r['evals_per_s']:>10.3g} {speedup:>8.2f}x {r['compile_s']:>9.2f}",
        flush=True,
    )


def print_summary(records):
    batch = BATCHES[-1]
    print(f"\n{REFERENCE} speed-up over the hat kernels, float32, batch {batch}:")
    for mode in MODES:
        ref = rate(records, REFERENCE, "float32", batch, mode)
        ratios = ", ".join(
            f"/{v} {ref / rate(records, v, 'float32', batch, mode):.2f}x" for v in ("hat_matmul", "hat_elementwise")
        )
        print(f"  {mode:<12} {ratios}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 repeat of ~0.05 s per measurement")
    parser.add_argument("--json", metavar="FILE", help="write the records to FILE as a JSON list")
    args = parser.parse_args()
    target_s, repeats = (0.05, 1) if args.quick else (0.2, 5)
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}, {jax.local_device_count()} device(s)")
    print(HEADER)
    records = run(target_s, repeats)
    print_summary(records)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(records, fh, indent=2)


if __name__ == "__main__":
    main()
