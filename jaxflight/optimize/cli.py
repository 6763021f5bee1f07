"""``jaxflight optimize PROBLEM --out DIR``: solve a built-in optimal-control problem, or one of a
problem file (TOML, :mod:`jaxflight.optimize._file`; shipped examples by name).

Writes ``DIR/solution.json`` (status, objective, horizon, iterations, violations, the most
violated constraint, the transcription, timings), ``DIR/solution.npz`` (node times, states,
controls, the per-iteration history), ``DIR/report.md`` and figures (``profile.png``,
``states.png``, ``controls.png``, ``convergence.png``; for the F-16 problems also
``rigid_body.png`` and ``rigid_body.json``: the optimal schedule flown by the rigid-body F-16 under
the autopilots, against the optimal path; for the course, how both pass its waypoints).
``robust-approach`` writes its own report (:mod:`jaxflight.optimize._robust_report`: both
schedules, judged on fresh winds on the point mass and on the rigid body). A killed run leaves ``DIR/checkpoint.npz`` and resumes from it when started again with the same
options.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from jaxflight.cli import non_negative_int, positive_int

PROBLEMS = {
    "bryson": "Bryson's minimum time to climb of a supersonic interceptor: 100 m, Mach 0.4 to 20 km, Mach 1, level",
    "f16-reversal": "the F-16's minimum-time 180 deg heading reversal at 3,000 m, 200 m/s, at most 7 g "
    "(point-mass model, flown by the rigid body)",
    "f16-climb": "the F-16's minimum-time climb from 3,000 m, 200 m/s to 9,000 m, 250 m/s, level "
    "(point-mass model, flown by the rigid body)",
    "f16-course": "the F-16's minimum-time course through three waypoints at 3,000 m in a 15 m/s crosswind "
    "(point-mass model, flown by the rigid body in the same wind)",
    "robust-approach": "one open-loop command schedule for a crosswind approach, optimised over a batch of drawn winds "
    "(the sweep robust_approach, or --sweep FILE) and judged against the calm-air optimum on fresh winds",
}
ROBUST_OPTIONS = ("samples", "judge", "sweep", "rigid_body", "channels")
"""The options only ``robust-approach`` takes; the transcription's options do not apply to it."""
DEFAULTS = {"bryson": (1000, 4, 350.0), "f16-reversal": (100, 10, 15.0), "f16-climb": (300, 10, 60.0),
            "f16-course": (60, 5, 26.0)}
"""Per problem: default intervals, RK4 steps per interval, and the horizon (s) of its initial guess."""
MAX_RK4_DT = {"bryson": 0.1, "f16-reversal": 0.02, "f16-climb": 0.02, "f16-course": 0.1}
"""Largest RK4 step (s) a built-in problem may be transcribed with at its initial horizon guess (the
reversal's and the climb's rigid-body flights step at the same dt, and the autopilots' inner loops
need 0.02 s; the course's flight steps at most :data:`~jaxflight.optimize.MAX_FLIGHT_DT` whatever
its transcription)."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``optimize`` command on the ``jaxflight`` command's subparsers."""
    names = ", ".join(f"{k} ({v})" for k, v in PROBLEMS.items())
    opt = subparsers.add_parser(
        "optimize", help="solve a built-in trajectory-optimisation problem (multiple shooting, interior point)",
        description=f"Solve a built-in optimal-control problem and write its solution, a report and figures to DIR. "
        f"Problems: {names}.",
    )  # fmt: skip
    from jaxflight.optimize._file import problem_examples

    opt.add_argument("problem", metavar="PROBLEM",
                     help=f"a built-in problem ({', '.join(sorted(PROBLEMS))}), a problem file (TOML: an F-16 climb or "
                          f"reversal from and to conditions of your own), or a shipped example's name ({', '.join(problem_examples())})")  # fmt: skip
    opt.add_argument("--out", metavar="DIR", required=True, help="results folder (made if missing; a checkpoint there resumes)")
    opt.add_argument("--intervals", type=positive_int,
                     help="control intervals (default: bryson 1000, f16-reversal 100, f16-climb 300, f16-course 60)")  # fmt: skip
    opt.add_argument("--segments", type=positive_int,
                     help="shooting segments, dividing the intervals (default: 5 intervals each, or 1 if 5 does not divide)")  # fmt: skip
    opt.add_argument("--substeps", type=positive_int,
                     help="RK4 steps per interval (default: bryson 4, f16-course 5, the other F-16 problems 10)")  # fmt: skip
    opt.add_argument("--max-iter", type=positive_int,
                     help="iterations at most (default: bryson 300, F-16 problems 1500, their BFGS needs more, "
                          "f16-course 400 with exact Hessians; robust-approach 150 L-BFGS iterations)")  # fmt: skip
    opt.add_argument("--samples", type=positive_int, help="robust-approach: training winds (default 256)")
    opt.add_argument("--judge", type=positive_int, help="robust-approach: fresh winds both schedules are flown on (default 10000)")
    opt.add_argument("--rigid-body", type=non_negative_int, metavar="N",
                     help="robust-approach: the first N of the fresh winds also flown by the rigid-body F-16 under the "
                          "autopilots (default 1000; 0: none)")  # fmt: skip
    opt.add_argument("--channels", metavar="LIST",
                     help="robust-approach: the command offsets optimised, comma-separated, of alpha, beta, phi, thrust "
                          "(default alpha,phi,thrust: sideslip offsets do not carry over to the rigid body)")  # fmt: skip
    opt.add_argument("--sweep", metavar="FILE",
                     help="robust-approach: a point-mass schedule sweep file in place of the shipped robust_approach")  # fmt: skip
    opt.add_argument("--warm-from", metavar="DIR",
                     help="start from the solution in DIR (an earlier run of the same problem, e.g. with fewer RK4 "
                          "steps per interval), interpolated onto this transcription's nodes")  # fmt: skip
    opt.add_argument("--unguided", action="store_true",
                     help="F-16 problems: fly the rigid body on the optimal commands alone, against the clock, "
                          "without the outer loop that follows the optimal path")  # fmt: skip
    opt.add_argument("--quiet", action="store_true", help="no progress bar")
    opt.set_defaults(run=run_command)
    return opt


def _check(args) -> None:
    """Refuse, before anything compiles, what cannot be transcribed as asked (a problem file's
    errors name its line and field)."""
    args.spec = None
    kind = args.problem
    robust = [f"--{name.replace('_', '-')}" for name in ROBUST_OPTIONS if getattr(args, name, None) is not None]
    if kind == "robust-approach":
        given = [f"--{name}" for name in ("intervals", "segments", "substeps") if getattr(args, name) is not None]
        if given:
            raise ValueError(f"{', '.join(given)} do not apply to robust-approach (a schedule of knots every 5 s, "
                             "flown at the sweep file's dt)")  # fmt: skip
        from jaxflight.sweep import load_sweep

        from jaxflight.optimize._robust import check_kind

        from jaxflight.optimize._robust import DEFAULT_BOUNDS, SCHEDULE_BOUNDS

        args.bounds = dict(DEFAULT_BOUNDS)
        if args.channels is not None:
            names = [c.strip() for c in args.channels.split(",") if c.strip()]
            unknown = [c for c in names if c not in SCHEDULE_BOUNDS]
            if unknown or not names or len(set(names)) != len(names):
                raise ValueError(f"--channels must name some of {', '.join(SCHEDULE_BOUNDS)} once each, comma-separated; "
                                 f"got {args.channels!r}")  # fmt: skip
            args.bounds = {c: SCHEDULE_BOUNDS[c] for c in SCHEDULE_BOUNDS if c in names}
        args.base = load_sweep(args.sweep or "robust_approach")
        check_kind(args.base, f"{args.sweep or 'robust_approach'}: the robust approach")  # the command sets float64 itself
        return
    if robust:
        raise ValueError(f"{', '.join(robust)} only apply to robust-approach")
    if kind not in PROBLEMS:
        from jaxflight.optimize._file import load_problem

        args.spec = load_problem(args.problem)
        kind = args.spec.builtin
    intervals, substeps, guess_horizon = DEFAULTS[kind]
    spec = args.spec
    if spec is not None:  # the file's transcription, where the command line gives none
        intervals, substeps = spec.intervals or intervals, spec.substeps or substeps
        guess_horizon = spec.guess_horizon or guess_horizon
        if args.segments is None and spec.segments is not None and args.intervals is None:
            args.segments = spec.segments
    args.guess_horizon = guess_horizon
    args.intervals = intervals if args.intervals is None else args.intervals
    args.substeps = substeps if args.substeps is None else args.substeps
    if args.segments is None:
        args.segments = args.intervals // 5 if args.intervals % 5 == 0 else args.intervals
    if args.intervals % args.segments:
        raise ValueError(f"--segments {args.segments} must divide --intervals {args.intervals}")
    legs = 1
    if kind == "f16-course":
        from jaxflight.optimize.problems import COURSE_WAYPOINTS

        legs = len(COURSE_WAYPOINTS)
        if args.segments % legs:
            raise ValueError(f"f16-course shares its segments evenly among its {legs} legs: --segments {args.segments} "
                             f"must be a multiple of {legs}")  # fmt: skip
    args.warm = None
    longest = guess_horizon / legs  # the longest leg's duration (s), each leg its share of the intervals
    if kind == "f16-course":
        from jaxflight.optimize.problems import course_leg_lengths

        longest = float(max(course_leg_lengths((0.0, 0.0), COURSE_WAYPOINTS))) / 200.0
    if args.warm_from is not None:
        args.warm = _warm_start(Path(args.warm_from), kind)
        durations = args.warm.leg_durations if args.warm.leg_durations is not None else [args.warm.time[-1]]
        longest = float(max(durations))
    dt, limit = longest * legs / (args.intervals * args.substeps), MAX_RK4_DT[kind]
    if dt > limit:
        need = math.ceil(longest * legs / (limit * args.intervals))
        where = f"on the initial guess's longest leg ({longest:g} s)" if legs > 1 else f"at the initial horizon ({longest:g} s)"
        raise ValueError(f"RK4 step {dt:.3f} s {where} exceeds {limit} s: use --substeps {need} or more intervals")


def _warm_start(folder: Path, problem: str):
    """The solution an earlier ``jaxflight optimize`` run wrote in ``folder`` (its time, states and
    controls), refused before anything compiles if it is missing, unreadable or of another problem."""
    import types

    import numpy as np

    record_path, arrays_path = folder / "solution.json", folder / "solution.npz"
    for path in (record_path, arrays_path):
        if not path.is_file():
            raise ValueError(f"--warm-from {folder}: no {path.name} there (the folder of an earlier jaxflight optimize run)")
    try:
        record = json.loads(record_path.read_text())
        with np.load(arrays_path) as f:
            time_s, states, controls = f["time_s"], f["states"], f["controls"]
            legs = f["leg_durations_s"] if "leg_durations_s" in f.files else None
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"--warm-from {folder}: cannot read its solution ({exc})") from exc
    if problem == "bryson":
        from jaxflight.bryson import STATE_NAMES
    else:
        from jaxflight.optimize.problems import F16_STATE_NAMES as STATE_NAMES
    if list(record.get("state_names", [])) != list(STATE_NAMES):
        raise ValueError(f"--warm-from {folder}: that solution ({record.get('problem', 'unnamed')}, states "
                         f"{record.get('state_names')}) is not of a {problem} problem")  # fmt: skip
    if (record.get("problem") == "f16_waypoint_course") != (problem == "f16-course"):
        raise ValueError(f"--warm-from {folder}: that solution is of {record.get('problem')}, not of {problem}")
    return types.SimpleNamespace(time=time_s, states=states, controls=controls, record=record, leg_durations=legs)


def write_outputs(out: Path, problem, solution, transcription: dict, extra: list[str] = ()) -> None:
    """solution.json, solution.npz, figures and report.md in ``out``."""
    import numpy as np

    record = {
        "problem": problem.name, "status": solution.status.name.lower(), "converged": solution.converged,
        "objective": solution.objective, "horizon_s": solution.horizon, "iterations": solution.iterations,
        "max_violation": solution.max_violation, "rms_violation": solution.rms_violation,
        "optimality": solution.optimality, "most_violated": {"constraint": solution.worst_constraint[0],
                                                              "scaled_value": solution.worst_constraint[1]},
        "solve_seconds": solution.solve_seconds, "transcription": transcription,
        "state_names": list(problem.state_names), "control_names": list(problem.control_names),
        "leg_durations_s": [float(v) for v in solution.leg_durations],
    }  # fmt: skip
    (out / "solution.json").write_text(json.dumps(record, indent=1) + "\n")
    np.savez(out / "solution.npz", time_s=solution.time, states=solution.states, controls=solution.controls,
             leg_durations_s=solution.leg_durations,
             **{f"history_{k}": v for k, v in solution.history.items()})  # fmt: skip
    figures = _figures(out, problem, solution)
    lines = [
        f"# {problem.name}", "", solution.message(), "",
        "| quantity | value |", "|---|---|",
        f"| status | {record['status']} |", f"| objective | {solution.objective:.6g} |",
        f"| horizon | {solution.horizon:.6g} s |", f"| iterations | {solution.iterations} |",
        f"| max / rms constraint violation (scaled) | {solution.max_violation:.2e} / {solution.rms_violation:.2e} |",
        f"| first-order optimality (scaled dual infeasibility) | {solution.optimality:.2e} |",
        f"| intervals x RK4 steps, segments | {transcription['intervals']} x {transcription['substeps']}, "
        f"{transcription['segments']} |",
        f"| solve time (compilation included) | {solution.solve_seconds:.1f} s |", "",
    ]  # fmt: skip
    lines += [f"![{name}]({name}.png)" for name in figures]
    lines += ["", *extra] if extra else []
    (out / "report.md").write_text("\n".join(lines) + "\n")


def _figures(out: Path, problem, solution) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    made = []
    x, u, t = solution.states, solution.controls, solution.time
    if problem.name == "bryson_min_time_climb":
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(x[:, 0] / 1000.0, x[:, 1] / 1000.0)
        ax.set_xlabel("downrange (km)")
        ax.set_ylabel("altitude (km)")
        ax.set_title(f"minimum time to climb: {solution.horizon:.2f} s")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "profile.png", dpi=120)
        plt.close(fig)
        made.append("profile")
    n = problem.n_state
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.6 * n), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, x[:, i])
        ax.set_ylabel(problem.state_names[i], fontsize=8)
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "states.png", dpi=120)
    plt.close(fig)
    made.append("states")
    fig, axes = plt.subplots(problem.n_control, 1, figsize=(7, 2.2 * problem.n_control), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, u[:, i], label="control")
        for bound in (problem.control_lower[i], problem.control_upper[i]):
            if np.isfinite(bound):
                ax.axhline(bound, color="k", linestyle="--", linewidth=0.8)
        ax.set_ylabel(problem.control_names[i], fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "controls.png", dpi=120)
    plt.close(fig)
    made.append("controls")
    h = solution.history
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, label in (("max_violation", "max violation"), ("optimality", "dual infeasibility"), ("mu", "barrier weight mu")):
        ax.semilogy(np.maximum(h[key], 1e-300), label=label)
    ax.set_xlabel("iteration")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=120)
    plt.close(fig)
    made.append("convergence")
    return made


def _setup(args):
    """(problem, data, guess, options) of the chosen problem."""
    from jaxflight import optimize
    from jaxflight.optimize import problems

    if args.spec is not None:
        from jaxflight.optimize import _file

        problem, data, guess = _file.build_problem(args.spec, args.intervals, args.segments, args.substeps, args.guess_horizon)
        return problem, data, guess, optimize.Options(max_iter=args.max_iter or 1500, hessian="bfgs")
    if args.problem == "bryson":
        problem = problems.bryson_min_time_climb(args.intervals, args.segments, args.substeps)
        data = problems.bryson_data()
        return problem, data, problems.bryson_guess(problem, data), optimize.Options(max_iter=args.max_iter or 300)
    problem, data, guess = problems.f16_problem(args.problem.removeprefix("f16-"), args.intervals, args.segments, args.substeps)
    if args.problem == "f16-course" and args.warm is None:
        # BFGS from the straight-line guess does not reach feasibility (1,000 iterations at 60 x 5)
        return problem, data, guess, optimize.Options(max_iter=args.max_iter or 400, hessian="exact")
    # the point-mass model's second derivatives cost ~20x its Jacobians: BFGS iterations are cheaper
    return problem, data, guess, optimize.Options(max_iter=args.max_iter or 1500, hessian="bfgs")


def write_rigid_body(out: Path, flight, waypoints: dict | None = None) -> list[str]:
    """rigid_body.json and rigid_body.png of a :class:`~jaxflight.optimize.RigidBodyFlight`; the report's lines.

    ``waypoints``: for a course, how both flights pass its waypoints: ``{"point_mass": (misses,
    altitude errors), "rigid_body": (...)}`` (m, :func:`~jaxflight.optimize.problems.waypoint_misses`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    record = {
        "status": flight.status, "guided": flight.guided, "lag_s": flight.lag,
        "max_horizontal_distance_m": flight.max_horizontal_distance,
        "max_vertical_distance_m": flight.max_vertical_distance, "peak_load_factor_g": flight.peak_load_factor,
        "peak_surfaces_deg": dict(zip(("elevator", "aileron", "rudder"), np.degrees(flight.peak_surfaces).tolist())),
        "terminal": {n: {"point_mass": float(a), "rigid_body": float(b)}
                     for n, a, b in zip(flight.terminal_names, flight.terminal_point_mass, flight.terminal_rigid_body)},
        # the point mass's drag (N) at the rigid body's air data less the rigid body's, along the flight
        "drag_error": flight.drag_error,
    }  # fmt: skip
    if waypoints is not None:
        record["waypoints"] = {who: {"closest_horizontal_m": [float(v) for v in miss], "altitude_error_m": [float(v) for v in dh]}
                               for who, (miss, dh) in waypoints.items()}  # fmt: skip
    (out / "rigid_body.json").write_text(json.dumps(record, indent=1) + "\n")
    from jaxflight import tacview

    tacview.write_acmi(out / "trajectory.acmi", flight.tracks(), title="jaxflight optimize: point-mass optimum and rigid body")
    fig = plt.figure(figsize=(11, 4.2))
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    ax_plan, ax_dist = fig.add_subplot(1, 3, 2), fig.add_subplot(1, 3, 3)
    for path, label, style in ((flight.point_mass, "point mass (optimal)", "-"), (flight.rigid_body, "rigid body", "--")):
        ax3.plot(path[:, 4], path[:, 3], path[:, 5], style, label=label)
        ax_plan.plot(path[:, 4], path[:, 3], style, label=label)
    ax3.set_xlabel("east (m)")
    ax3.set_ylabel("north (m)")
    ax3.set_zlabel("h (m)")
    ax_plan.set_xlabel("east (m)")
    ax_plan.set_ylabel("north (m)")
    ax_plan.set_aspect("equal", adjustable="datalim")
    ax_plan.legend(fontsize=8)
    ax_dist.plot(flight.time, flight.horizontal_distance, label="horizontal")
    ax_dist.plot(flight.time, flight.vertical_distance, label="vertical")
    ax_dist.set_xlabel("time (s)")
    ax_dist.set_ylabel("distance from the optimal path (m)")
    ax_dist.legend(fontsize=8)
    for ax in (ax_plan, ax_dist):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "rigid_body.png", dpi=120)
    plt.close(fig)
    how = ("autopilots of the comparison study, an outer loop following the optimal path" if flight.guided
           else "autopilots of the comparison study, the optimal commands alone")  # fmt: skip
    lines = []
    if waypoints is not None:
        lines = ["| waypoint | point mass: closest (m) / altitude error (m) | rigid body: closest (m) / altitude error (m) |",
                 "|---|---|---|"] + [
            f"| {i + 1} | {a:.1f} / {b:+.1f} | {c:.1f} / {d:+.1f} |"
            for i, (a, b, c, d) in enumerate(zip(*waypoints["point_mass"], *waypoints["rigid_body"]))] + [""]  # fmt: skip
    return [f"## Flown by the rigid-body F-16 ({how})", "", "```", flight.summary(), "```", "", *lines,
            "![rigid_body](rigid_body.png)", "",
            "Both flights as a Tacview replay (ACMI 2.2): `trajectory.acmi`."]  # fmt: skip


def run_command(args: argparse.Namespace) -> int:
    _check(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import jax

    jax.config.update("jax_enable_x64", True)  # the solve runs in float64
    if args.problem == "robust-approach":
        from jaxflight.optimize import _robust_report

        return _robust_report.run(args.base, out, samples=args.samples or 256, judge=args.judge or 10_000,
                                  max_iter=args.max_iter or 150, progress=not args.quiet, bounds=args.bounds,
                                  rigid_body=1000 if args.rigid_body is None else args.rigid_body)  # fmt: skip

    from jaxflight import optimize

    problem, data, guess, options = _setup(args)
    if args.warm is not None:  # next to its optimum: a small barrier weight keeps its active bounds
        guess = optimize.guess_from(problem, args.warm)
        options = options._replace(mu_init=1e-3)
    checkpoint = out / "checkpoint.npz"
    if checkpoint.exists():
        print(f"jaxflight optimize: resuming from {checkpoint}", file=sys.stderr)
    t = time.perf_counter()
    solution = optimize.solve(problem, guess, data, options=options, progress=not args.quiet, checkpoint=checkpoint)
    transcription = {"intervals": args.intervals, "segments": args.segments, "substeps": args.substeps,
                     "rk4_dt_s": solution.horizon / (args.intervals * args.substeps), "hessian": options.hessian,
                     "warm_from": None if args.warm_from is None else str(Path(args.warm_from).resolve())}  # fmt: skip
    if args.spec is not None:
        transcription["problem_file"] = {"source": args.spec.source, "title": args.spec.title, "kind": args.spec.kind,
                                         "params_at": list(args.spec.params_at)}  # fmt: skip
    extra = []
    if args.spec is not None or args.problem.startswith("f16"):
        flight = optimize.fly_rigid_body(problem, solution, data, guidance=None if args.unguided else optimize.PathGuidance())
        waypoints = None
        if "waypoints" in data:
            from jaxflight.optimize.problems import waypoint_misses

            waypoints = {"point_mass": waypoint_misses(data, *solution.states[:, 3:6].T),
                         "rigid_body": waypoint_misses(data, *flight.rigid_body[:, 3:6].T)}  # fmt: skip
            print("waypoints, closest horizontal distance (m), point mass / rigid body: " + "; ".join(
                f"{a:.1f} / {b:.1f}" for a, b in zip(waypoints["point_mass"][0], waypoints["rigid_body"][0])))  # fmt: skip
        extra = write_rigid_body(out, flight, waypoints)
        print(flight.summary())
    write_outputs(out, problem, solution, transcription, extra)
    print(solution.message())
    print(f"wrote {out}/solution.json, solution.npz, report.md and figures in {time.perf_counter() - t:.1f} s")
    return 0 if solution.converged else 1
