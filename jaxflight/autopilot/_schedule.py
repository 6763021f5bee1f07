"""The command schedule both models fly: one value per step for every channel."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxflight._pytree import field_names, pytree_dataclass
from jaxflight._validate import steps_for


@pytree_dataclass
class Schedule:
    """Commands over the steps of a closed-loop rollout (each field: shape (n_steps,)).

    The ``*_hold`` fields are weights, 1 to close that outer loop and 0 to
    leave it open (values between blend), so that one compiled rollout flies
    every experiment and a batch of different experiments can be ``vmap``ped.

    Attributes:
        alpha: angle-of-attack command (rad), before the altitude loop adds to it.
        beta: sideslip command (rad), before the lateral-position loop adds to it.
        phi: bank command (rad), used where ``heading_hold`` is 0.
        speed: speed command V_c (m/s), used where ``speed_hold`` is 1.
        thrust: thrust command T_c (N), used where ``speed_hold`` is 0.
        speed_hold: 1 = the speed law T_st + T_bias + k_T (V_c - V); 0 = ``thrust``.
        altitude: altitude command h_c (m).
        altitude_hold: 1 adds the altitude loop to the alpha command.
        heading: heading (course) command psi_c (rad).
        heading_hold: 1 = the bank command comes from the heading loop.
        track: lateral position command y_c (m, east).
        track_hold: 1 adds k_r3 (y_c - y) to the sideslip command.
        track_steer: 1 adds k_steer (y_c - y) to the heading command (steering
            back to a line y = y_c, e.g. a runway centreline, along heading 0).
    """

    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    speed: jnp.ndarray
    thrust: jnp.ndarray
    speed_hold: jnp.ndarray
    altitude: jnp.ndarray
    altitude_hold: jnp.ndarray
    heading: jnp.ndarray
    heading_hold: jnp.ndarray
    track: jnp.ndarray
    track_hold: jnp.ndarray
    track_steer: jnp.ndarray

    @property
    def n_steps(self) -> int:
        return int(jnp.shape(self.alpha)[-1])


SCHEDULE_FIELDS = (
    "alpha", "beta", "phi", "speed", "thrust", "speed_hold", "altitude", "altitude_hold", "heading",
    "heading_hold", "track", "track_hold", "track_steer",
)  # fmt: skip
_DEFAULTS = {"speed_hold": 1.0, "altitude_hold": 0.0, "heading_hold": 0.0, "track_hold": 0.0, "track_steer": 0.0, "thrust": 0.0,
             "heading": 0.0, "track": 0.0, "beta": 0.0, "phi": 0.0}  # fmt: skip


def _channel(name: str, value: Any, n: int, dt: float) -> np.ndarray:
    """A channel's per-step values from a scalar, a per-step array, or
    piecewise-constant ``[(t_start, value), ...]`` breakpoints (s, SI)."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        out = np.full(n, float(value))
    elif isinstance(value, Sequence) and value and all(isinstance(v, (tuple, list)) and len(v) == 2 for v in value):
        starts = [float(t) for t, _ in value]
        if starts[0] != 0.0 or any(b <= a for a, b in zip(starts, starts[1:])):
            raise ValueError(f"schedule {name}: breakpoints must start at t = 0 s and increase, got times {starts}")
        t = np.arange(n) * dt
        out = np.asarray([float(v) for _, v in value])[np.searchsorted(starts, t + 1e-9 * dt, side="right") - 1]
    else:
        out = np.asarray(value, dtype=float)
        if out.shape != (n,):
            raise ValueError(
                f"schedule {name}: give a number, [(t_start_s, value), ...] breakpoints, or an array of shape ({n},); "
                f"got {type(value).__name__} of shape {np.shape(value)}"
            )
    if not np.all(np.isfinite(out)):
        raise ValueError(f"schedule {name} holds non-finite values")
    return out


def schedule(duration: float, dt: float = 0.01, **channels: Any) -> Schedule:
    """A :class:`Schedule` of ``duration`` (s) at step ``dt`` (s).

    Each channel is a number (held), an array over the steps, or
    piecewise-constant breakpoints ``[(0.0, v0), (t1, v1), ...]`` (times in
    s, values in the field's SI unit). ``alpha`` and ``speed`` (or
    ``thrust`` with ``speed_hold=0``) are required; ``altitude`` is required
    where ``altitude_hold`` is set. Defaults: beta 0, phi 0, speed law on,
    outer loops off.

    Example: a bank-angle step to 60 deg at t = 1 s, at 200 m/s::

        schedule(10.0, alpha=0.0266, phi=[(0.0, 0.0), (1.0, 1.0472)], speed=200.0)
    """
    unknown = sorted(set(channels) - set(SCHEDULE_FIELDS))
    if unknown:
        raise ValueError(f"schedule: unknown channel(s) {unknown}; the channels are {list(SCHEDULE_FIELDS)}")
    n = steps_for(duration, None, dt)
    values = {**_DEFAULTS, **channels}
    for required in ("alpha", "speed", "altitude"):
        if required not in values:
            if required == "speed" and not np.any(_channel("speed_hold", values["speed_hold"], n, dt)):
                values["speed"] = 0.0
            elif required == "altitude" and not np.any(_channel("altitude_hold", values["altitude_hold"], n, dt)):
                values["altitude"] = 0.0
            else:
                raise ValueError(f"schedule: the {required} channel is required here")
    arrays = {name: _channel(name, values[name], n, float(dt)) for name in SCHEDULE_FIELDS}
    for name in ("speed_hold", "altitude_hold", "heading_hold", "track_hold", "track_steer"):
        if np.any((arrays[name] < 0.0) | (arrays[name] > 1.0)):
            raise ValueError(f"schedule {name} is a weight in [0, 1] (1 closes the loop), got values outside it")
    speed = arrays["speed"][arrays["speed_hold"] > 0]
    if np.any(speed <= 0.0):
        raise ValueError("schedule speed must be positive (m/s) where the speed law is on")
    if math.isnan(dt):
        raise ValueError("dt must be a number of seconds")
    return Schedule(**{k: jnp.asarray(v) for k, v in arrays.items()})


def replace_channels(base: Schedule, **channels: Any) -> Schedule:
    """``base`` with some channels replaced by per-step arrays (e.g. a recorded command)."""
    return base.replace(**{k: jnp.broadcast_to(jnp.asarray(v, base.alpha.dtype), base.alpha.shape) for k, v in channels.items()})


def astype(s: Schedule, dtype) -> Schedule:
    return Schedule(**{n: jnp.asarray(getattr(s, n), dtype) for n in field_names(s)})
