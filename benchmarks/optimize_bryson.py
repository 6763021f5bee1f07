"""Bryson's minimum time to climb with jaxflight.optimize: solve time, iterations, derivative
cost, mesh study and a batch of variants.

What is measured (one process, float64):
* one solve at the default transcription (1,000 control intervals, 200 shooting segments,
  4 RK4 steps per interval: dt about 0.08 s): the first call (compilation included) and a
  second one, iterations, time per iteration, t_f, the constraint violation, and the distance
  to the independent CasADi + IPOPT optimum of ``benchmarks/bryson_ipopt.py``
  (``results/bryson_ipopt_trajectory.npz``) when that file exists;
* the cost of derivatives: one forward evaluation of every segment against the Jacobians
  (forward mode) and the Jacobians with the Lagrangian Hessians (forward over reverse) that
  an iteration uses;
* with ``--mesh``: t_f against the number of intervals;
* with ``--batch B``: B variants (initial mass +-10 %, final altitude 15-20 km) in one vmapped
  call: wall time, how many converged, problems per minute.

Run:
    python benchmarks/optimize_bryson.py --json benchmarks/results/optimize_bryson.json
    python benchmarks/optimize_bryson.py --batch 8 --mesh     # longer
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: the solve runs in float64

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxflight import optimize  # noqa: E402
from jaxflight.optimize import _solver, problems  # noqa: E402

REFERENCE = 324.57  # s, the data file's reference for geometric h and a natural cubic spline
IPOPT_TRAJECTORY = Path(__file__).parent / "results" / "bryson_ipopt_trajectory.npz"


def _machine() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except Exception:  # noqa: BLE001 - a missing lscpu must not stop the benchmark
        return platform.processor() or platform.machine()


def _best(fn, repeats=3):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return min(times)


def solve_once(intervals, segments, substeps):
    problem = problems.bryson_min_time_climb(intervals, segments, substeps)
    data = problems.bryson_data()
    guess = problems.bryson_guess(problem, data)
    t = time.perf_counter()
    first = optimize.solve(problem, guess, data, progress=False)
    first_s = time.perf_counter() - t
    t = time.perf_counter()
    second = optimize.solve(problem, guess, data, progress=False)
    second_s = time.perf_counter() - t
    return problem, data, guess, first, first_s, second, second_s


def against_ipopt(solution) -> dict | None:
    if not IPOPT_TRAJECTORY.exists():
        return None
    ref = np.load(IPOPT_TRAJECTORY)
    t_ref, x_ref = ref["t_s"], ref["states"]
    # compare on normalised time (both optima end at their own t_f)
    tau = solution.time / solution.horizon
    h_ref = np.interp(tau, t_ref / t_ref[-1], x_ref[:, 1])
    v_ref = np.interp(tau, t_ref / t_ref[-1], x_ref[:, 2])
    return {
        "ipopt_t_f_s": float(ref["t_f_s"]),
        "t_f_relative_difference": float(solution.horizon / float(ref["t_f_s"]) - 1.0),
        "max_altitude_difference_m": float(np.max(np.abs(solution.states[:, 1] - h_ref))),
        "max_speed_difference_m_s": float(np.max(np.abs(solution.states[:, 2] - v_ref))),
    }


def derivative_cost(problem, data, guess) -> dict:
    tr = optimize.transcribe(problem)
    program = tr.program
    s, c = tr.pack(*guess)
    x = _solver.initial_state(program, s, c, data, _solver.Options()).x
    forward = jax.jit(lambda s, c: _solver.evaluate(program, s, c, data))
    ks = jnp.arange(program.n_stages)
    v = jnp.concatenate([s[:-1], c], axis=1)

    def jacobians(v):
        def one(k, vk):
            def outputs(vv):
                s_next, g, cost = program.stage(k, vv, data)
                return jnp.concatenate([s_next, g, cost[None]])

            return _solver._value_and_jacobian(outputs, vk)

        return jax.vmap(one)(ks, v)

    jac = jax.jit(jacobians)
    full = jax.jit(lambda x: _solver._derivatives(program, x, data))
    jax.block_until_ready(forward(s, c)), jax.block_until_ready(jac(v)), jax.block_until_ready(full(x))
    t_f, t_j, t_h = _best(lambda: forward(s, c), 5), _best(lambda: jac(v), 5), _best(lambda: full(x), 5)
    return {
        "forward_s": t_f, "jacobians_s": t_j, "jacobians_and_hessians_s": t_h,
        "jacobians_over_forward": t_j / t_f, "derivatives_over_forward": t_h / t_f,
    }  # fmt: skip


def batch(problem, n, seed=0) -> dict:
    rng = np.random.default_rng(seed)
    base = problems.bryson_data()
    masses = float(base["initial"][4]) * rng.uniform(0.9, 1.1, n)
    ceilings = rng.uniform(15000.0, 20000.0, n)
    datas = [problems.bryson_data(initial_mass=m, final_altitude=h) for m, h in zip(masses, ceilings)]
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *datas)
    guesses = [problems.bryson_guess(problem, d) for d in datas]
    stacked_guess = tuple(jnp.stack([g[i] for g in guesses]) for i in range(3))
    t = time.perf_counter()
    sols = optimize.solve_batch(problem, stacked_guess, stacked, progress=False)
    wall = time.perf_counter() - t
    t = time.perf_counter()
    sols = optimize.solve_batch(problem, stacked_guess, stacked, progress=False)
    wall2 = time.perf_counter() - t
    return {
        "problems": n, "first_call_s": wall, "second_call_s": wall2,
        "converged": int(sum(s.converged for s in sols)),
        "iterations_max": int(max(s.iterations for s in sols)),
        "problems_per_minute": 60.0 * n / wall2,
        "t_f_s": [s.horizon for s in sols], "initial_mass_kg": masses.tolist(), "final_altitude_m": ceilings.tolist(),
    }  # fmt: skip


def print_derivatives(d: dict, what: str) -> None:
    """One line of :func:`derivative_cost`'s figures."""
    print(f"  one forward evaluation of {what} {1000 * d['forward_s']:.1f} ms; Jacobians {d['jacobians_over_forward']:.1f}x, "
          f"Jacobians + exact Hessians {d['derivatives_over_forward']:.1f}x that")  # fmt: skip


def write_json(path: Path | None, result: dict) -> None:
    """The results JSON at ``path`` (folders made), if one is given."""
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--intervals", type=int, default=1000)
    ap.add_argument("--segments", type=int, default=200)
    ap.add_argument("--substeps", type=int, default=4)
    ap.add_argument("--mesh", action="store_true", help="also solve at 250, 500 and 2,000 intervals")
    ap.add_argument("--batch", type=int, default=0, help="also solve this many variants in one vmapped call")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    problem, data, guess, first, first_s, second, second_s = solve_once(args.intervals, args.segments, args.substeps)
    dt = second.horizon / (args.intervals * args.substeps)
    result = {
        "benchmark": "optimize_bryson", "date": time.strftime("%Y-%m-%d"), "machine": _machine(),
        "cpu_count": jax.device_count(), "jax": jax.__version__,
        "transcription": {"intervals": args.intervals, "segments": args.segments, "substeps": args.substeps, "rk4_dt_s": dt},
        "status": second.status.name.lower(), "iterations": second.iterations, "t_f_s": second.horizon,
        "t_f_relative_to_reference": second.horizon / REFERENCE - 1.0, "max_violation": second.max_violation,
        "first_call_s": first_s, "second_call_s": second_s, "compile_s_estimate": first_s - second_s,
        "seconds_per_iteration": second_s / max(second.iterations, 1),
        "ipopt": against_ipopt(second), "derivatives": derivative_cost(problem, data, guess),
    }  # fmt: skip
    print(
        f"Bryson, {args.intervals} intervals x {args.substeps} RK4 steps (dt {dt:.3f} s), {args.segments} segments: "
        f"{second.status.name.lower()} in {second.iterations} iterations, t_f {second.horizon:.4f} s "
        f"({100 * result['t_f_relative_to_reference']:+.4f} % from {REFERENCE} s), violation {second.max_violation:.1e}"
    )
    print(f"  first call {first_s:.1f} s (compilation included), second {second_s:.2f} s, "
          f"{1000 * result['seconds_per_iteration']:.0f} ms per iteration")  # fmt: skip
    if result["ipopt"]:
        r = result["ipopt"]
        print(f"  against IPOPT: t_f {100 * r['t_f_relative_difference']:+.5f} %, altitude within {r['max_altitude_difference_m']:.2f} m, "
              f"speed within {r['max_speed_difference_m_s']:.3f} m/s")  # fmt: skip
    print_derivatives(result["derivatives"], "all segments")
    if args.mesh:
        result["mesh"] = []
        for n in (250, 500, 2000):
            sol = solve_once(n, n // 5, args.substeps)[5]
            result["mesh"].append({"intervals": n, "t_f_s": sol.horizon, "iterations": sol.iterations, "status": sol.status.name.lower()})
            print(f"  {n} intervals: t_f {sol.horizon:.4f} s, {sol.iterations} iterations, {sol.status.name.lower()}")
    if args.batch:
        b = batch(problem, args.batch)
        result["batch"] = b
        print(f"  batch of {b['problems']}: {b['converged']} converged, second call {b['second_call_s']:.1f} s "
              f"(first {b['first_call_s']:.1f} s), {b['problems_per_minute']:.1f} problems per minute")  # fmt: skip
    write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
