"""``jaxflight sweep FILE --out DIR``: run a sweep file from the command line."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import TextIO

from jaxflight.cli import positive_int


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` command on the ``jaxflight`` command's subparsers."""
    sweep = subparsers.add_parser(
        "sweep", help="fly a Monte-Carlo sweep defined in a TOML file (or a shipped example by name) and store its results",
        description="Fly the samples of a sweep file in chunks over every device JAX sees, writing each chunk's results "
        "to DIR as it completes (read them with jaxflight.sweep.load(DIR)), then a summary and plots.",
    )  # fmt: skip
    shipped = sorted(p.stem for p in (Path(__file__).parent / "examples").glob("*.toml"))  # without importing JAX
    sweep.add_argument("file", help=f"the sweep definition (TOML), or the name of an example shipped with jaxflight: "
                       f"{', '.join(shipped)}")  # fmt: skip
    sweep.add_argument("--out", metavar="DIR", help="the results folder: new or empty, or this sweep's with --resume")
    sweep.add_argument("--resume", action="store_true", help="continue an interrupted run in DIR (keeps its finished chunks)")
    sweep.add_argument("--samples", type=positive_int, metavar="N", help="number of samples (overrides the file)")
    sweep.add_argument("--chunk-size", type=positive_int, metavar="N", help="samples per chunk (overrides the file)")
    sweep.add_argument("--batch", type=positive_int, metavar="N",
                       help="samples per compiled call on one device (overrides the file; with a --chunk-size below the "
                            "file's batch, the batch is the chunk size); a chunk is a whole number of batches")  # fmt: skip
    sweep.add_argument("--dry-run", action="store_true", help="print the plan (inputs, chunks, devices) and fly nothing")
    sweep.add_argument("--float32", action="store_true", help="compute in float32 (default: the file's dtype, float64 if not set)")
    sweep.add_argument("--acmi-worst", type=positive_int, metavar="N",
                       help="then fly the nominal flight and the N samples of largest max_deviation again and write them "
                            "as a Tacview replay, DIR/worst.acmi")  # fmt: skip
    several = sweep.add_argument_group(
        "several hosts", "start the same command on every host (every process), with the same --out on a shared "
        "file system: each process flies its own devices' share of every chunk, process 0 writes the results. "
        "Under SLURM or Open MPI, --distributed alone finds the others; elsewhere give the three options below.",
    )  # fmt: skip
    several.add_argument("--distributed", action="store_true", help="join the other processes (jax.distributed.initialize) first")
    several.add_argument("--coordinator", metavar="HOST:PORT", help="address of process 0's coordinator (implies --distributed)")
    several.add_argument("--num-processes", type=positive_int, metavar="N", help="number of processes (implies --distributed)")
    several.add_argument("--process-id", type=int, metavar="I", help="this process's index, 0 to N - 1 (implies --distributed)")
    sweep.set_defaults(run=run_command)
    return sweep


class ProgressBar:
    """A one-line progress bar on a stream: samples done, samples per second, time left.

    The rate counts the samples this run flew after its first chunk (which
    includes compiling), once there is such a chunk.
    """

    def __init__(self, stream: TextIO = sys.stderr, width: int = 28, header: str = ""):
        self.stream, self.width, self.header = stream, width, header
        self._first: tuple[int, float] | None = None

    def __call__(self, done: int, total: int, flown: int, elapsed: float) -> None:
        if self.header:
            self.stream.write(self.header + "\n")
            self.header = ""
        filled = int(self.width * done / total)
        bar = "#" * filled + "-" * (self.width - filled)
        if flown == 0:
            self.stream.write(f"\r[{bar}] {done:,}/{total:,} samples  (compiling, then the first chunk)")
            self.stream.flush()
            return
        if self._first is None:
            self._first = (flown, elapsed)
            rate = flown / elapsed if elapsed > 0 else math.inf
        else:
            n, t = flown - self._first[0], elapsed - self._first[1]
            rate = n / t if t > 0 else math.inf
        left = (total - done) / rate if rate > 0 else math.inf
        self.stream.write(f"\r[{bar}] {done:,}/{total:,} samples  {rate:,.0f} samples/s  {_clock(left)} left" + " " * 16)
        if done >= total:
            self.stream.write(f"\n{flown:,} samples flown in {_clock(elapsed)}\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60:d}:{rest % 60:02d}"


def run_command(args: argparse.Namespace) -> int:
    """The ``sweep`` command (errors in the file or the folder raise ValueError: printed, exit 2)."""
    import jax

    cluster = {"coordinator_address": args.coordinator, "num_processes": args.num_processes, "process_id": args.process_id}
    if args.distributed or any(v is not None for v in cluster.values()):
        given = {k: v for k, v in cluster.items() if v is not None}
        if given and len(given) != 3:
            print("jaxflight sweep: give all of --coordinator, --num-processes and --process-id, or none "
                  "(under SLURM or Open MPI, --distributed alone)", file=sys.stderr)  # fmt: skip
            return 2
        if given and not 0 <= args.process_id < args.num_processes:
            print(f"jaxflight sweep: --process-id must be 0 to {args.num_processes - 1}, got {args.process_id}", file=sys.stderr)
            return 2
        jax.distributed.initialize(**given)
    if not args.float32:
        jax.config.update("jax_enable_x64", True)  # float64 sweeps need it; float32 sweeps are unaffected

    from jaxflight import sweep as sw
    from jaxflight.status import describe

    sweep = sw.load_sweep(args.file)
    chunk = args.chunk_size or sweep.chunk_size
    batch = args.batch or (min(sweep.batch, chunk) if args.chunk_size else sweep.batch)  # as in a file without a batch
    if chunk % batch:
        print(f"jaxflight sweep: a chunk ({chunk:,} samples) must be a whole number of batches ({batch:,} samples per "
              f"compiled call): give --chunk-size {-(-chunk // batch) * batch} or a --batch that divides {chunk}", file=sys.stderr)  # fmt: skip
        return 2
    changes = {"samples": args.samples, "chunk_size": chunk, "batch": batch, "dtype": "float32" if args.float32 else None}
    sweep = sweep.replace(**{k: v for k, v in changes.items() if v is not None})
    if args.dry_run:
        print(sw.plan(sweep, args.out))
        return 0
    if args.out is None:
        print("jaxflight sweep: give the results folder with --out DIR (or --dry-run to see the plan)", file=sys.stderr)
        return 2
    plan = sw.plan(sweep, args.out)
    header = (
        f"jaxflight sweep: {sweep.name!r}, {sweep.samples:,} samples in {sweep.n_chunks:,} chunks over "
        f"{len(plan.devices)} device(s) -> {args.out}" + (f" ({len(plan.done)} chunks already done)" if plan.done else "")
    )
    calls, n = -(-min(sweep.chunk_size, sweep.samples) // sweep.batch), len(plan.devices)
    if calls < n:  # the runner pads the calls to a multiple of the devices
        header += (f"\n  (a chunk is {calls} call(s) of {sweep.batch:,} samples: {n - calls} of the {n} devices fly only padding; "
                   "a larger --chunk-size or a smaller --batch uses them all)")  # fmt: skip
    start = time.perf_counter()
    if jax.process_index() != 0:  # process 0 shows the progress and writes
        sw.run(sweep, args.out, resume=args.resume)
        print(f"jaxflight sweep: process {jax.process_index()} of {jax.process_count()} done; process 0 wrote {args.out}")
        return 0
    sw.run(sweep, args.out, resume=args.resume, progress=ProgressBar(sys.stderr, header=header))
    results = sw.load(args.out)
    summary = sw.summarize(results)
    counts = summary["status"]
    print(f"{results.samples:,} samples in {args.out} ({time.perf_counter() - start:.1f} s); status: "
          + ", ".join(f"{n:,} {name}" for name, n in counts.items()))  # fmt: skip
    failed = [code for code in (1, 2, 3, 4) if (results["status"] == code).any()]
    for code in failed:
        by_limit = summary.get("left_envelope_by_limit") if code == 2 else None
        print(f"  status {code}: {describe(code)}" + (" (by limit: " + ", ".join(f"{n:,} {k}" for k, n in by_limit.items()) + ")"
                                                      if by_limit else ""))  # fmt: skip
    print(f"summary: {args.out}/summary.json, {args.out}/endpoints.png, {args.out}/envelope.png")
    if args.acmi_worst:
        written = sw.write_worst_acmi(sweep, args.out, args.acmi_worst)
        print(f"Tacview replay of the nominal flight and the {min(args.acmi_worst, results.samples)} worst samples: {written}")
    return 0
