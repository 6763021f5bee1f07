"""Batched Monte-Carlo sweeps: many flights with drawn winds, parameters and
initial conditions, flown in sharded chunks, stored as they complete.

    sweep = jaxflight.sweep.load_sweep("crosswind_approach")   # a shipped example, or any file
    jaxflight.sweep.examples()                 # the shipped examples' names
    print(jaxflight.sweep.plan(sweep))          # what would run, on which devices
    jaxflight.sweep.run(sweep.replace(samples=1000), "out/approach")
    results = jaxflight.sweep.load("out/approach")
    results["final_x"], results["status"]      # one row per sample, in sample order
    jaxflight.sweep.replay(sweep, [17])         # a sample flown again, every saved state
    jaxflight.sweep.write_worst_acmi(sweep, "out/approach")   # the worst samples as a Tacview replay

The command line: ``jaxflight sweep FILE --out DIR [--resume] [--samples N]
[--chunk-size N] [--batch N] [--devices N] [--dry-run] [--float32] [--acmi-worst N]``. The
TOML format is described in :mod:`jaxflight.sweep._config`, the folder format in
:mod:`jaxflight.sweep._store`; new models and maneuvers plug in with
:func:`register_task`.
"""

from jaxflight import _lazy

__all__ = [
    "Distribution", "Flight", "Plan", "Results", "Sample", "Sweep", "SweepConfigError", "SweepFolderError", "Timing",
    "Turbulence", "autopilot_settings", "check_dtype", "draw", "examples", "fly", "load", "load_sweep", "parse_sweep", "plan", "register_task", "replay", "run",
    "schedule_settings", "summarize", "task_names", "worst_samples", "write_worst_acmi",
]  # fmt: skip

# imported when first used, so that ``jaxflight sweep --help`` does not import JAX
__getattr__, __dir__ = _lazy.attach(
    __name__,
    names={
        "jaxflight.sweep._config": ("Distribution", "Sweep", "SweepConfigError", "Turbulence", "examples", "load_sweep",
                                    "parse_sweep"),
        "jaxflight.sweep._replay": ("replay", "worst_samples", "write_worst_acmi"),
        "jaxflight.sweep._run": ("Plan", "check_dtype", "draw", "fly", "plan", "run"),
        "jaxflight.sweep._point_mass": ("schedule_settings",),
        "jaxflight.sweep._autopilot": ("autopilot_settings",),
        "jaxflight.sweep._store": ("Results", "SweepFolderError", "load"),
        "jaxflight.sweep._summary": ("summarize",),
        "jaxflight.sweep._tasks": ("Flight", "Sample", "Timing", "register_task", "task_names"),
    },
    first=("jaxflight.sweep._autopilot", "jaxflight.sweep._point_mass"),  # they register the "schedule" and "autopilot" tasks
)
