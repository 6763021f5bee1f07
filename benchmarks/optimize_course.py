"""The F-16's minimum-time waypoint course in a 15 m/s crosswind (jaxflight.optimize), flown by
the rigid body in the same wind.

The course (``optimize.problems.f16_waypoint_course``): from trimmed level flight at 3,000 m,
200 m/s relative to the air, heading north, through three waypoints (a zigzag, 4.9 km in
straight lines) within 50 m horizontally and 30 m vertically, at full afterburner, one leg per
waypoint with a free duration of its own (``Problem.legs``). What is measured (float64):

* the solve ``jaxflight optimize f16-course`` runs: 60 x 5 RK4 steps from the straight-line
  guess with exact Hessians (BFGS from that guess stalls: measured 1,000 iterations without
  reaching feasibility): iterations, first-call wall time, horizon, the legs' durations,
  violation, peak Mach;
* with ``--refine INTERVALSxSUBSTEPS``, that transcription started from it with BFGS and
  mu_init 1e-3, as ``jaxflight optimize --warm-from`` does;
* the rigid body flying the last optimum in the same wind (at most 0.02 s steps), guided along
  the path and on the commands alone: largest distances from the path, lag, closest approach
  to each waypoint and the altitude error there, peak load factor and deflections, status.

Run:
    python benchmarks/optimize_course.py --json benchmarks/results/optimize_course.json   # about 13 minutes
    python benchmarks/optimize_course.py --refine 60x25 --json benchmarks/results/optimize_course_refine.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: the solve runs in float64

import numpy as np  # noqa: E402
from optimize_bryson import _machine, write_json  # noqa: E402
from optimize_f16 import _size  # noqa: E402

from jaxflight import optimize  # noqa: E402
from jaxflight.optimize import problems  # noqa: E402


def solve(intervals: int, substeps: int, hessian: str, warm=None, max_iter: int = 1500):
    segments = intervals // 5
    problem, data, guess = problems.f16_problem("course", intervals, segments, substeps)
    options = optimize.Options(hessian=hessian, max_iter=max_iter)
    if warm is not None:
        guess, options = optimize.guess_from(problem, warm), options._replace(mu_init=1e-3)
    t = time.perf_counter()
    sol = optimize.solve(problem, guess, data, options=options, progress=False)
    wall = time.perf_counter() - t
    mach = max(float(problems._f16_path_mach(x, u, t_, data)[4]) for x, u, t_ in zip(sol.states, sol.controls, sol.time))
    miss, dh = problems.waypoint_misses(data, *sol.states[:, 3:6].T)
    record = {
        "intervals": intervals, "segments": segments, "substeps": substeps, "rk4_steps": intervals * substeps,
        "hessian": hessian, "warm": warm is not None, "status": sol.status.name.lower(), "iterations": sol.iterations,
        "first_call_s": wall, "s_per_iteration": wall / max(sol.iterations, 1), "horizon_s": sol.horizon,
        "leg_durations_s": sol.leg_durations.tolist(), "max_violation": sol.max_violation, "optimality": sol.optimality,
        "peak_mach": mach, "speed_range_m_s": [float(sol.states[:, 0].min()), float(sol.states[:, 0].max())],
        "waypoint_closest_m": miss.tolist(), "waypoint_altitude_error_m": dh.tolist(),
    }  # fmt: skip
    print(f"{intervals}x{substeps} ({hessian}{', warm' if warm is not None else ''}): {sol.message()}; {wall:.1f} s, "
          f"legs {np.round(sol.leg_durations, 3).tolist()} s, peak Mach {mach:.3f}", flush=True)  # fmt: skip
    return problem, data, sol, record


def fly(problem, data, sol) -> dict:
    out = {}
    for label, guidance in (("guided", optimize.PathGuidance()), ("unguided", None)):
        t = time.perf_counter()
        f = optimize.fly_rigid_body(problem, sol, data, guidance=guidance)
        miss, dh = problems.waypoint_misses(data, *f.rigid_body[:, 3:6].T)
        out[label] = {
            "status": f.status, "max_horizontal_distance_m": f.max_horizontal_distance,
            "max_vertical_distance_m": f.max_vertical_distance, "lag_s": f.lag, "peak_load_factor_g": f.peak_load_factor,
            "peak_surfaces_deg": np.degrees(f.peak_surfaces).tolist(), "waypoint_closest_m": miss.tolist(),
            "waypoint_altitude_error_m": dh.tolist(), "final_speed_m_s": float(f.rigid_body[-1, 0]),
            "point_mass_final_speed_m_s": float(sol.states[-1, 0]), "wall_s": time.perf_counter() - t,
        }  # fmt: skip
        print(f"rigid body, {label}: {f.summary()}\n  waypoints, closest (m): {np.round(miss, 1).tolist()}, altitude error "
              f"(m): {np.round(dh, 1).tolist()}", flush=True)  # fmt: skip
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--coarse", type=_size, default=(60, 5), help="INTERVALSxSUBSTEPS of the exact-Hessian solve (60x5)")
    ap.add_argument("--refine", type=_size, help="INTERVALSxSUBSTEPS of a BFGS solve started from it (none)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    problem, data, last, rec_coarse = solve(*args.coarse, "exact", max_iter=400)
    result = {"machine": _machine(), "coarse": rec_coarse}
    if args.refine:
        problem, data, last, result["refined"] = solve(*args.refine, "bfgs", warm=last)
    result["rigid_body"] = fly(problem, data, last)
    if args.json:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
