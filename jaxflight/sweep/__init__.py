"""Batched Monte-Carlo sweeps: many flights with drawn winds, parameters and
initial conditions, flown in sharded chunks, stored as they complete.

    sweep = jaxflight.sweep.load_sweep("sweeps/crosswind_approach.toml")
    print(jaxflight.sweep.plan(sweep))          # what would run, on which devices
    jaxflight.sweep.run(sweep.replace(samples=1000), "out/approach")
    results = jaxflight.sweep.load("out/approach")
    results["final_x"], results["status"]      # one row per sample, in sample order

The command line: ``jaxflight sweep FILE --out DIR [--resume] [--samples N]
[--chunk-size N] [--dry-run] [--float32]``. The TOML format is described in
:mod:`jaxflight.sweep._config`, the folder format in
:mod:`jaxflight.sweep._store`; new models and maneuvers plug in with
:func:`register_task`.
"""

from jaxflight.sweep import _autopilot, _point_mass  # noqa: F401  (register the "schedule" and "autopilot" tasks)
from jaxflight.sweep._config import Distribution, Sweep, SweepConfigError, Turbulence, load_sweep, parse_sweep
from jaxflight.sweep._run import Plan, draw, plan, run
from jaxflight.sweep._store import Results, SweepFolderError, load
from jaxflight.sweep._summary import summarize
from jaxflight.sweep._tasks import Flight, Sample, Timing, register_task, task_names

__all__ = [
    "Distribution", "Flight", "Plan", "Results", "Sample", "Sweep", "SweepConfigError", "SweepFolderError", "Timing",
    "Turbulence", "draw", "load", "load_sweep", "parse_sweep", "plan", "register_task", "run", "summarize", "task_names",
]  # fmt: skip
