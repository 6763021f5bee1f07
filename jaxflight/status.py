"""Per-sample status codes of rollouts and trims.

A batch of a million samples must not raise because one of them failed, so
rollouts and trims return an integer status per sample instead (the first
problem met, kept to the end of the rollout). :func:`describe` turns a code
into words; :func:`summary` counts a batch.
"""

from __future__ import annotations

import enum
from collections import Counter

import numpy as np


class Status(enum.IntEnum):
    """What happened to one sample."""

    OK = 0
    """Finished normally (a trim: converged)."""
    NONFINITE = 1
    """The state became NaN or infinite."""
    LEFT_ENVELOPE = 2
    """The aircraft left the range of the model's tables or atmosphere
    (alpha, beta, altitude, Mach or a minimum airspeed); results beyond are
    extrapolations."""
    NOT_CONVERGED = 3
    """A trim's Newton iteration did not reach its tolerance."""
    CONTROL_LIMIT = 4
    """A trim converged, but needs a control beyond its limit (e.g. throttle
    above 1 or elevator beyond 25 deg): the condition is not flyable."""


_WORDS = {
    Status.OK: "ok",
    Status.NONFINITE: "state became non-finite (NaN or inf)",
    Status.LEFT_ENVELOPE: "left the model's envelope (tables, atmosphere or minimum airspeed)",
    Status.NOT_CONVERGED: "trim did not converge",
    Status.CONTROL_LIMIT: "trim needs a control beyond its limit",
}


def describe(code: int) -> str:
    """A phrase for a status code."""
    try:
        return _WORDS[Status(int(code))]
    except ValueError:
        return f"unknown status {int(code)}"


def summary(codes) -> dict[str, int]:
    """Count the samples of each status in a batch: ``{"ok": n, ...}``."""
    counts = Counter(int(c) for c in np.ravel(np.asarray(codes)))
    return {Status(c).name.lower(): n for c, n in sorted(counts.items())}
