"""Trajectory optimisation: direct multiple shooting over any pure model, solved by a
pure-JAX interior-point method.

    Problem: the optimal-control problem (dynamics, bounds, path and terminal
        constraints, costs, fixed or free horizon, the transcription's sizes).
    solve / solve_batch: one problem, or a batch of problems in one vmapped program.
    Solution, SolveStatus, Options: the result, how it ended, the solver's settings.
    guess_linear: a straight-line initial guess.
    transcribe / Transcription / segment_rollout: the stage-structured program a problem
        becomes, and the RK4 integration of one shooting segment.
    problems: built-in problems (Bryson's minimum time to climb).
"""

from jaxflight import _lazy

__all__ = [
    "Options", "Problem", "Solution", "SolveStatus", "Transcription", "guess_linear", "problems", "segment_rollout",
    "solve", "solve_batch", "transcribe",
]  # fmt: skip

# imported when first used: ``jaxflight optimize --help`` builds its parser without JAX
__getattr__, __dir__ = _lazy.attach(
    __name__,
    submodules=("problems",),
    names={
        "jaxflight.optimize._driver": ("Solution", "guess_linear", "solve", "solve_batch"),
        "jaxflight.optimize._problem": ("Problem", "Transcription", "segment_rollout", "transcribe"),
        "jaxflight.optimize._solver": ("Options", "SolveStatus"),
    },
)
