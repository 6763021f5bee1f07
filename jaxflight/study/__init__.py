"""The paper's comparison study (Secs. III-IV): every experiment, flown by both models.

``run(names)`` returns the histories; ``reproduce(out)`` (the command
``jaxflight reproduce``) writes the figures, ``metrics.json`` and
``report.md``.
"""

from jaxflight.study._experiments import (
    AIRSPEED,
    ALTITUDE,
    EXPERIMENTS,
    MANEUVERS,
    STEPS,
    Setup,
    check_dt,
    crab_sideslip,
    rk4_stable,
    run,
    run_maneuvers,
    same_program,
    setup,
    stability_limit,
)
from jaxflight.study._metrics import path_differences, step_metrics
from jaxflight.study._reproduce import compute_metrics, reproduce

__all__ = ["AIRSPEED", "ALTITUDE", "EXPERIMENTS", "MANEUVERS", "STEPS", "Setup", "check_dt", "compute_metrics",
           "crab_sideslip", "path_differences", "reproduce", "rk4_stable", "run", "run_maneuvers", "same_program",
           "setup", "stability_limit", "step_metrics"]  # fmt: skip
