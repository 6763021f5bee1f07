"""The paper's comparison study (Secs. III-IV): every experiment, flown by both models.

``run(names)`` returns the histories; ``reproduce(out)`` (the command
``jaxflight reproduce``) writes the figures, ``metrics.json`` and
``report.md``.
"""

from jaxflight import _lazy

__all__ = ["AIRSPEED", "ALTITUDE", "EXPERIMENTS", "MANEUVERS", "PAPER_MAX_HORIZONTAL_M", "STEPS", "Setup", "check_dt", "compute_metrics",
           "crab_sideslip", "fidelity_map", "fidelity_summary_lines", "path_differences", "reproduce", "rk4_stable", "run", "run_maneuvers", "same_program",
           "setup", "stability_limit", "step_metrics"]  # fmt: skip

# imported when first used, so that ``jaxflight reproduce --help`` lists the experiments without importing JAX
__getattr__, __dir__ = _lazy.attach(
    __name__,
    names={
        "jaxflight.study._catalogue": ("EXPERIMENTS", "MANEUVERS", "PAPER_MAX_HORIZONTAL_M", "STEPS"),
        "jaxflight.study._experiments": ("AIRSPEED", "ALTITUDE", "Setup", "check_dt", "crab_sideslip", "run",
                                         "run_maneuvers", "same_program", "setup", "stability_limit"),
        "jaxflight.study._fidelity": ("fidelity_map", "fidelity_summary_lines"),
        "jaxflight.integrate": ("rk4_stable",),  # where it lives; the study's dt checks use it
        "jaxflight.study._metrics": ("path_differences", "step_metrics"),
        "jaxflight.study._reproduce": ("compute_metrics", "reproduce"),
    },
)  # fmt: skip
