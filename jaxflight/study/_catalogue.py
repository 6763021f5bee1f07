"""The paper's experiments by name (Secs. III-IV, Figs. 2-33): what each flies, as data.

Kept apart from :mod:`jaxflight.study._experiments`, which flies them, so that
the command line lists them without importing JAX.
"""

from __future__ import annotations

import dataclasses

CROSSWIND = 10.0
"""m/s, from the east (blowing towards west) in the landing approaches."""
GLIDE_SLOPE_DEG = 3.0
APPROACH_START = 5.0
"""s: the descent and (wing-low) the decrab begin."""
PAPER_MAX_HORIZONTAL_M = {"maneuver_1": 100.0, "maneuver_2": 120.0, "maneuver_3": 30.0}
"""m: the paper's largest horizontal distances between its two models in maneuvers 1-3 (Figs. 11, 17, 23)."""


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments."""

    name: str
    kind: str  # "engine", "step" or "maneuver"
    title: str
    paper_figures: str
    description: str


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment("engine", "engine", "Engine step response", "Fig. 2",
                   "throttle step from the trim setting to 1.0 at t = 1 s; commanded power and power state (F100 lag)"),
        Experiment("alpha", "step", "Step response to alpha_c = 5 deg (0.0873 rad)", "Fig. 6",
                   "alpha command from trim to 0.0873 rad (5 deg) at t = 1 s; speed law holding 200 m/s"),
        Experiment("phi", "step", "Step response to phi_c = 60 deg (1.0472 rad)", "Fig. 7",
                   "bank command from trim to 1.0472 rad (60 deg) at t = 1 s; alpha at trim, beta 0"),
        Experiment("beta", "step", "Step response to beta_c = 7.5 deg (0.1309 rad)", "Fig. 8",
                   "sideslip command from 0 to 0.1309 rad (7.5 deg) at t = 1 s; bank at trim"),
        Experiment("speed", "step", "Step response to V_c = 220 m/s", "Fig. 9",
                   "speed command from 200 to 220 m/s at t = 1 s (speed law of Fig. 5)"),
        Experiment("thrust", "step", "Step response to T_c = 40,000 N", "Fig. 10",
                   "thrust command from trim to 40,000 N at t = 1 s (speed law off)"),
        Experiment("maneuver_1", "maneuver", "Maneuver 1: bank-angle turns", "Figs. 11-16",
                   "alpha 2.5 deg, beta 0, V 200 m/s; bank command 0, then -45 deg (left) at 2 s, +45 deg (right) at "
                   "22 s, -45 deg at 42 s (at 45 deg of bank, alpha 2.5 deg holds about 1.4 g: nearly level turns)"),
        Experiment("maneuver_2", "maneuver", "Maneuver 2: sideslip turns", "Figs. 17-22",
                   "alpha 1.25 deg, bank 0, V 200 m/s; sideslip command 0, -5 deg (right turn) at 5 s, +5 deg (left) at "
                   "25 s, 0 at 45 s"),
        Experiment("maneuver_3", "maneuver", "Maneuver 3: heading change with altitude hold", "Figs. 23-29",
                   "heading command 0, 30, 0 deg at t = 0, 5, 40 s (Eq. 39); altitude hold at 3000 m from alpha = 0; "
                   "heading loop on the point-mass model, its bank command to both; rigid body's lateral position "
                   "loop on the point-mass track"),
        Experiment("crab", "maneuver", "Landing approach by crab flight", "Figs. 30, 32-33",
                   f"{CROSSWIND:g} m/s crosswind from the east, runway heading north; from t = {APPROACH_START:g} s a "
                   f"{GLIDE_SLOPE_DEG:g} deg descent (altitude loop); sideslip against the air 0 (nose into the relative "
                   "wind), course held along the runway"),
        Experiment("wing_low", "maneuver", "Landing approach by wing-low flight", "Figs. 31-33",
                   f"as the crab approach, but from t = {APPROACH_START:g} s the body is aligned with the runway "
                   "(beta against the ground track 0), the crosswind balanced by sideslip and bank"),
    )
}  # fmt: skip
STEPS = tuple(n for n, e in EXPERIMENTS.items() if e.kind == "step")
MANEUVERS = tuple(n for n, e in EXPERIMENTS.items() if e.kind == "maneuver")
