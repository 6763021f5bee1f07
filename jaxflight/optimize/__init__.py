"""Trajectory optimisation: direct multiple shooting over any pure model, solved by a
pure-JAX interior-point method.

    Problem: the optimal-control problem (dynamics, bounds, path and terminal
        constraints, costs, fixed or free horizon, the transcription's sizes).
    solve / solve_batch: one problem, or a batch of problems in one vmapped program.
    Solution, SolveStatus, Options: the result, how it ended, the solver's settings.
    guess_linear: a straight-line initial guess.
    transcribe / Transcription: the stage-structured program a problem becomes.
"""

from jaxflight.optimize._driver import Solution, guess_linear, solve, solve_batch
from jaxflight.optimize._problem import Problem, Transcription, segment_rollout, transcribe
from jaxflight.optimize._solver import Options, SolveStatus

__all__ = [
    "Options", "Problem", "Solution", "SolveStatus", "Transcription", "guess_linear", "segment_rollout", "solve",
    "solve_batch", "transcribe",
]  # fmt: skip
