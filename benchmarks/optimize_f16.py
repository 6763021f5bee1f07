"""The F-16 problems of jaxflight.optimize (point-mass model), flown by the rigid body.

What is measured (one process, float64, BFGS Hessians as the command uses):
* the minimum-time heading reversal and climb at a transcription given on the command line:
  first call (compilation included), iterations, time per iteration, the horizon, the
  constraint violation; with ``--refine STEPS`` each again with at least STEPS RK4 steps (more
  steps per interval), started from the first optimum (``optimize.guess_from``);
* the rigid body flying each optimum (optimize.fly_rigid_body), with the outer loop that follows
  the optimal path and on the commands alone: largest horizontal and vertical distance from the
  optimal path, the lag behind it, terminal residuals of both, peak load factor and deflections;
* with ``--correct-drag ROUNDS``: the problem's drag table corrected to the rigid body's drag along
  its guided flight (``optimize.fit_drag``), solved again from the last optimum and flown, ROUNDS
  times (the offsets and every round's figures in the JSON);
* the cost of derivatives of the reversal's segments: one forward evaluation, the forward-mode
  Jacobians (what a BFGS iteration needs) and the Jacobians with exact Hessians.

Run:
    python benchmarks/optimize_f16.py --json benchmarks/results/optimize_f16.json
    python benchmarks/optimize_f16.py --climb 200x10 --refine 10000 --json benchmarks/results/optimize_f16.json
        # also each problem at 10,000 RK4 steps, from its optimum (about 20 minutes)
    python benchmarks/optimize_f16.py --climb 200x10 --tables smooth --json benchmarks/results/optimize_f16_smooth_tables.json    # the rounded-kink tables
    python benchmarks/optimize_f16.py --only reversal --reversal 500x20    # 10,000 RK4 steps, cold
    python benchmarks/optimize_f16.py --only climb --climb 200x10 --schedule    # the calibration along the climb
    python benchmarks/optimize_f16.py --only climb --climb 200x10 --correct-drag 2 --json benchmarks/results/optimize_f16_drag.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: the solve runs in float64

import numpy as np  # noqa: E402
from optimize_bryson import _machine, derivative_cost, print_derivatives, write_json  # noqa: E402

from jaxflight import optimize  # noqa: E402
from jaxflight.optimize import problems  # noqa: E402


def _size(text: str) -> tuple[int, int]:
    intervals, substeps = (int(v) for v in text.lower().split("x"))
    return intervals, substeps


def run(name: str, intervals: int, substeps: int, segments: int | None = None, warm=None, tables: str = "cubic",
        schedule: bool = False, params=None) -> tuple:  # fmt: skip
    """Solve (from the built-in guess, or from the solution ``warm`` of a coarser transcription,
    with mu_init 1e-3 as ``jaxflight optimize --warm-from`` does) and fly the optimum; ``params``:
    point-mass params in place of the problem's (a drag-corrected set, :func:`optimize.fit_drag`).
    Returns (record, (problem, data, guess), solution, guided flight)."""
    segments = segments or intervals // 5
    problem, data, guess = problems.f16_problem(name, intervals, segments, substeps, tables=tables, schedule=schedule)
    if params is not None:
        data = problems.f16_data(params=params)
        guess = (problems.f16_climb_guess if name == "climb" else problems.f16_reversal_guess)(problem, data)
    options = optimize.Options(hessian="bfgs", max_iter=1500)
    if warm is not None:
        guess, options = optimize.guess_from(problem, warm), options._replace(mu_init=1e-3)
    t = time.perf_counter()
    sol = optimize.solve(problem, guess, data, options=options, progress=False)
    wall = time.perf_counter() - t
    flights = {}
    for label, guidance in (("guided", optimize.PathGuidance()), ("unguided", None)):
        t_fly = time.perf_counter()
        flights[label] = optimize.fly_rigid_body(problem, sol, data, guidance=guidance), time.perf_counter() - t_fly
    steps = intervals * substeps
    record = {
        "problem": problem.name, "intervals": intervals, "segments": segments, "substeps": substeps, "rk4_steps": steps,
        "rk4_dt_s": sol.horizon / steps, "status": sol.status.name.lower(), "iterations": sol.iterations,
        "horizon_s": sol.horizon, "max_violation": sol.max_violation, "optimality": sol.optimality,
        "first_call_s": wall, "seconds_per_iteration_incl_compile": wall / max(sol.iterations, 1),
        "warm_from": None if warm is None else {"intervals": len(warm.time) - 1, "horizon_s": warm.horizon},
        # the rigid body with the outer loop on the optimal path (the default), and on the commands alone
        **{("rigid_body" if label == "guided" else "rigid_body_unguided"): {
            "status": flight.status, "lag_s": flight.lag, "max_horizontal_distance_m": flight.max_horizontal_distance,
            "max_vertical_distance_m": flight.max_vertical_distance, "peak_load_factor_g": flight.peak_load_factor,
            "peak_surfaces_deg": np.degrees(flight.peak_surfaces).tolist(), "first_call_s": seconds,
            "drag_error": flight.drag_error,
            "terminal": {n: [float(a), float(b)] for n, a, b in zip(flight.terminal_names, flight.terminal_point_mass,
                                                                    flight.terminal_rigid_body)},
        } for label, (flight, seconds) in flights.items()},
    }  # fmt: skip
    print(("refined: " if warm is not None else "") + f"{problem.name}, {intervals} intervals x {substeps} RK4 steps ({steps} steps, dt {record['rk4_dt_s']:.4f} s), "
          f"{segments} segments: {record['status']} in {sol.iterations} iterations, horizon {sol.horizon:.4f} s, "
          f"violation {sol.max_violation:.1e}, {wall:.1f} s with compilation")  # fmt: skip
    for label, (flight, _) in flights.items():
        print(f"  {label}: " + flight.summary().replace("\n", "\n  "))
    return record, (problem, data, guess), sol, flights["guided"][0]


def correct_drag(name: str, intervals: int, substeps: int, rounds: int, data, flight, solution, tables: str) -> list:
    """``rounds`` times: the problem's drag table corrected to the rigid body's drag along the last
    guided flight (:func:`optimize.fit_drag`), the problem solved again on the corrected params
    from the last optimum (as ``--warm-from`` does: mu_init 1e-3; from the built-in guess, the
    first round did not converge in 1,500 iterations), and flown. Returns each round's record
    with the offsets (per alpha row)."""
    records = []
    base = np.asarray(data["params"].cd.values[:, 0])
    for k in range(1, rounds + 1):
        params = optimize.fit_drag(data, flight)
        print(f"drag correction {k}: C_D offsets per alpha row " + ", ".join(f"{v:+.4f}" for v in np.asarray(params.cd.values[:, 0]) - base))
        record, (_, data, _), solution, flight = run(name, intervals, substeps, tables=tables, params=params, warm=solution)
        record["drag_offsets_per_alpha_row"] = (np.asarray(params.cd.values[:, 0]) - base).tolist()
        record["alpha_rows_deg"] = np.degrees(params.cd.row_axis.breakpoints).tolist()
        records.append(record)
    return records


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reversal", type=_size, default=(100, 10), help="INTERVALSxSUBSTEPS (default 100x10)")
    ap.add_argument("--climb", type=_size, default=(300, 10), help="INTERVALSxSUBSTEPS (default 300x10)")
    ap.add_argument("--only", choices=("reversal", "climb"), help="solve one problem (and skip the derivative cost)")
    ap.add_argument("--refine", type=int, metavar="STEPS", default=0,
                    help="also re-solve each problem with at least STEPS RK4 steps (more per interval), from its optimum")  # fmt: skip
    ap.add_argument("--tables", choices=("cubic", "smooth"), default="cubic",
                    help="how the calibrated tables are made smooth (Params.smooth; default cubic, the problems')")  # fmt: skip
    ap.add_argument("--schedule", action="store_true",
                    help="fly the calibration scheduled by altitude and airspeed along the flight (f16_data(schedule=True))")  # fmt: skip
    ap.add_argument("--correct-drag", type=int, metavar="ROUNDS", default=0,
                    help="then ROUNDS times: correct the drag table to the rigid body's along its guided flight "
                         "(optimize.fit_drag), solve again and fly (one condition's params only)")  # fmt: skip
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if args.correct_drag and args.schedule:
        ap.error("--correct-drag corrects one condition's params; leave out --schedule")
    result = {"benchmark": "optimize_f16", "date": time.strftime("%Y-%m-%d"), "machine": _machine(),
              "cpu_count": jax.device_count(), "jax": jax.__version__, "hessian": "bfgs", "tables": args.tables,
              "schedule": args.schedule}  # fmt: skip
    for name, (intervals, substeps) in (("reversal", args.reversal), ("climb", args.climb)):
        if args.only not in (None, name):
            continue
        result[name], setup, coarse, guided = run(name, intervals, substeps, tables=args.tables, schedule=args.schedule)
        if name == "reversal":
            reversal = setup
        if args.refine:
            fine = -(-args.refine // intervals)
            result[f"{name}_refined"], _, _, _ = run(name, intervals, fine, warm=coarse, tables=args.tables, schedule=args.schedule)
        if args.correct_drag:
            result[f"{name}_drag_corrected"] = correct_drag(name, intervals, substeps, args.correct_drag, setup[1], guided, coarse,
                                                             args.tables)  # fmt: skip
    if args.only is None:
        result["reversal_derivatives"] = derivative_cost(*reversal)
        print_derivatives(result["reversal_derivatives"], "the reversal's segments")
    write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
