"""Trajectory optimisation: direct multiple shooting over any pure model, solved by a
pure-JAX interior-point method.

    Problem: the optimal-control problem (dynamics, bounds, path and terminal
        constraints, costs, fixed or free horizon, legs of free durations with constraints at
        their ends (waypoints), the transcription's sizes).
    solve / solve_batch: one problem, or a batch of problems in one vmapped program.
    Solution, SolveStatus, Options: the result, how it ended, the solver's settings.
    guess_linear / guess_from: a straight-line initial guess, or one from an earlier solution
        (a coarser transcription's optimum, to refine).
    transcribe / Transcription / segment_rollout / node_times: the stage-structured program a
        problem becomes, the RK4 integration of one shooting segment, the nodes' times.
    problems: built-in problems (Bryson's minimum time to climb; the F-16's minimum-time
        heading reversal, climb and waypoint course in a crosswind with the paper's point-mass
        model).
    fly_rigid_body / RigidBodyFlight / PathGuidance / MAX_FLIGHT_DT: an F-16 problem's optimal
        schedule flown by the rigid-body F-16 under the autopilots, with an outer loop that
        follows the optimal path, against that path; the flight's longest RK4 step (s).
    fit_drag: the problem's drag table corrected to the rigid body's drag where it flew an optimum
        (solve, fly, correct, solve again).
    robust_schedule / judge_schedule / RobustSchedule / Threshold / threshold_miss / threshold_of /
        miss_statistics / flight_distances / RIGID_BODY_DT / SCHEDULE_BOUNDS / DEFAULT_CHANNELS: one
        open-loop command schedule optimised over a batch of a sweep's winds (the robust approach),
        judged on fresh winds by the sweep runner, on the point mass or on the rigid-body F-16 (its
        RK4 step, s); every channel's default bound, and the channels offset by default.
    load_problem / parse_problem / ProblemFile / ProblemFileError / build_problem / problem_examples:
        problem files (TOML): an F-16 climb or reversal from and to conditions of one's own.
"""

from jaxflight import _lazy

__all__ = [
    "DEFAULT_CHANNELS", "MAX_FLIGHT_DT", "RIGID_BODY_DT", "Options", "PathGuidance", "Problem", "ProblemFile", "ProblemFileError", "RigidBodyFlight", "RobustSchedule", "SCHEDULE_BOUNDS", "Solution", "SolveStatus",
    "Threshold", "Transcription", "build_problem", "fit_drag", "flight_distances", "fly_rigid_body", "guess_from", "guess_linear", "judge_schedule", "load_problem",
    "miss_statistics", "node_times", "parse_problem", "problem_examples", "problems", "robust_schedule", "segment_rollout", "solve",
    "solve_batch", "threshold_miss", "threshold_of", "transcribe",
]  # fmt: skip

# imported when first used: ``jaxflight optimize --help`` builds its parser without JAX
__getattr__, __dir__ = _lazy.attach(
    __name__,
    submodules=("problems",),
    names={
        "jaxflight.optimize._driver": ("Solution", "guess_from", "guess_linear", "solve", "solve_batch"),
        "jaxflight.optimize._file": ("ProblemFile", "ProblemFileError", "build_problem", "load_problem", "parse_problem",
                                      "problem_examples"),
        "jaxflight.optimize._problem": ("Problem", "Transcription", "node_times", "segment_rollout", "transcribe"),
        "jaxflight.optimize._rigid_body": ("MAX_FLIGHT_DT", "PathGuidance", "RigidBodyFlight", "fit_drag", "fly_rigid_body"),
        "jaxflight.optimize._robust": ("DEFAULT_CHANNELS", "RIGID_BODY_DT", "RobustSchedule", "SCHEDULE_BOUNDS", "Threshold", "flight_distances", "judge_schedule",
                                       "miss_statistics", "robust_schedule", "threshold_miss", "threshold_of"),
        "jaxflight.optimize._solver": ("Options", "SolveStatus"),
    },
)
