"""A Monte-Carlo sweep of point-mass flights against the sequential single-aircraft loop.

What is measured (one process):

* ``sweep``: ``jaxflight.sweep.run`` of ``sweeps/crosswind_approach.toml``
  (a -3 deg approach, sheared crosswind of 0-15 m/s from any direction, mass
  dispersion), 100,000 flights of 65 s at dt 0.01 s (6,500 RK4 steps each),
  float32, in chunks sharded over the host CPU devices (``--host-devices``,
  default one per core), results written to disk as each chunk completes.
  Reported: the total wall time (trim, rollout, metrics, writing, summary
  and plots, compilation included), the first chunk's time (it compiles),
  and the steady rate over the later chunks in samples/s and aircraft-steps/s.
* ``sequential``: one aircraft at a time, as a plain loop would fly them: a
  jitted ``point_mass.simulate`` of one trimmed aircraft for 65 s (no trim,
  no metrics: flattering the loop), timed over a few flights after a
  warm-up, extrapolated to the sweep's sample count.

Run:
    python benchmarks/sweep.py                            # 100,000 flights (~3-5 minutes on 2 cores)
    python benchmarks/sweep.py --quick                    # 8,192 flights
    python benchmarks/sweep.py --json benchmarks/results/sweep.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _devices import configure_host_devices  # noqa: E402

HOST_DEVICES = configure_host_devices()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from jaxflight import Wind  # noqa: E402
from jaxflight import point_mass as pm  # noqa: E402
from jaxflight import sweep as sw  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def bench_sweep(path: Path, samples: int, chunk_size: int, out: Path) -> dict:
    sweep = sw.load_sweep(path).replace(samples=samples, chunk_size=chunk_size, dtype="float32")
    marks: list[tuple[int, float]] = []

    def progress(done, total, flown, elapsed):
        if flown:
            marks.append((flown, elapsed))
            print(f"  {done:,}/{total:,} samples after {elapsed:.1f} s", file=sys.stderr)

    start = time.perf_counter()
    sw.run(sweep, out, progress=progress)
    total = time.perf_counter() - start
    results = sw.load(out)
    (first_n, first_t), (last_n, last_t) = marks[0], marks[-1]
    steady = (last_n - first_n) / (last_t - first_t) if len(marks) > 1 else first_n / first_t
    return {
        "benchmark": "sweep", "sweep": sweep.name, "samples": samples, "chunk_size": chunk_size, "n_chunks": sweep.n_chunks,
        "duration_s": sweep.duration, "dt_s": sweep.dt, "n_steps": sweep.n_steps, "dtype": sweep.dtype,
        "host_devices": jax.device_count(), "total_s": total, "first_chunk_s": first_t,
        "steady_samples_per_s": steady, "steady_aircraft_steps_per_s": steady * sweep.n_steps,
        "overall_samples_per_s": samples / total, "status": sw.summarize(results)["status"],
    }  # fmt: skip


def bench_sequential(n_steps: int, flights: int) -> dict:
    params = pm.default_params(jnp.float32)
    trim = pm.trim(params, 90.0, 250.0, gamma=jnp.radians(-3.0))
    wind = Wind.constant(north=-3.0, east=8.0)

    @jax.jit
    def one(h0):
        return pm.simulate(params, trim.state.replace(h=h0), trim.command, n_steps=n_steps, wind=wind, save_every=n_steps).final.h

    one(jnp.float32(250.0)).block_until_ready()  # compile
    times = []
    for k in range(flights):
        start = time.perf_counter()
        one(jnp.float32(250.0 + k)).block_until_ready()
        times.append(time.perf_counter() - start)
    per_flight = min(times)
    return {"benchmark": "sequential", "n_steps": n_steps, "flights_timed": flights, "seconds_per_flight": per_flight,
            "samples_per_s": 1.0 / per_flight, "aircraft_steps_per_s": n_steps / per_flight}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8,192 flights in chunks of 4,096")
    parser.add_argument("--sweep", type=Path, default=ROOT / "sweeps" / "crosswind_approach.toml", help="the sweep file")
    parser.add_argument("--samples", type=int, default=None, help="number of flights (default 100,000)")
    parser.add_argument("--chunk-size", type=int, default=None,
                        help="flights per chunk (default: the sweep file's, 4,096 for crosswind_approach.toml; on the "
                             "2-core CPU 2,000-4,096 flew 1.6 times faster per flight than 10,000, and 20,000 hung in XLA)")
    parser.add_argument("--host-devices", type=int, default=None, help="host CPU devices (default: one per core)")
    parser.add_argument("--json", type=Path, default=None, help="write the records to this file")
    args = parser.parse_args()
    samples = args.samples or (8_192 if args.quick else 100_000)
    chunk = args.chunk_size or (4_096 if args.quick else sw.load_sweep(args.sweep).chunk_size)
    out = Path(tempfile.mkdtemp(prefix="jaxflight-sweep-bench-")) / "results"
    try:
        print(f"sweep of {samples:,} flights in chunks of {chunk:,} over {HOST_DEVICES} host device(s)", file=sys.stderr)
        record = bench_sweep(args.sweep, samples, chunk, out)
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)
    sequential = bench_sequential(record["n_steps"], 3)
    record["sequential_samples_per_s"] = sequential["samples_per_s"]
    record["sequential_extrapolated_s"] = samples / sequential["samples_per_s"]
    record["speedup_over_sequential"] = record["overall_samples_per_s"] / sequential["samples_per_s"]
    print(f"{samples:,} flights of {record['duration_s']:g} s ({record['n_steps']:,} steps) in {record['total_s']:.1f} s "
          f"(first chunk, compiling: {record['first_chunk_s']:.1f} s); steady {record['steady_samples_per_s']:,.0f} samples/s = "
          f"{record['steady_aircraft_steps_per_s'] / 1e6:.2f} M aircraft-steps/s; status {record['status']}")  # fmt: skip
    print(f"sequential single-aircraft loop: {sequential['seconds_per_flight'] * 1e3:.0f} ms per flight = "
          f"{sequential['samples_per_s']:.1f} samples/s, {record['sequential_extrapolated_s'] / 3600:.1f} h for {samples:,}; "
          f"the sweep is {record['speedup_over_sequential']:,.0f}x faster overall")  # fmt: skip
    if args.json:
        meta = {
            "machine": platform.processor() or platform.machine(),
            "jax": jax.__version__,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "load_average_1min_at_end": os.getloadavg()[0],
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"meta": meta, "records": [record, sequential]}, indent=1) + "\n")


if __name__ == "__main__":
    main()
