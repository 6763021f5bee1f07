"""Argument checks shared by the public entry points (trace-time, never in a loop)."""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def concrete(x: Any) -> np.ndarray | None:
    """``x`` as a NumPy array if it is a concrete value, ``None`` under tracing."""
    try:
        arr = np.asarray(x)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError, TypeError):
        return None
    return None if arr.dtype == object else arr  # e.g. a ShapeDtypeStruct from eval_shape


def check_range(name: str, value: Any, lower: float, upper: float, unit: str, hint: str = "") -> None:
    """Raise ``ValueError`` if a concrete ``value`` is non-finite or outside [lower, upper].

    Traced values are not checked here (a per-sample status covers them).
    """
    arr = concrete(value)
    if arr is None:
        return
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be a number in {unit}, got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if np.any(arr < lower) or np.any(arr > upper):
        raise ValueError(f"{name} must be within [{lower:g}, {upper:g}] {unit}, got {value!r}{hint}")


def steps_for(duration: float | None, n_steps: int | None, dt: float) -> int:
    """The number of fixed steps of ``dt`` (s) for a ``duration`` (s) or ``n_steps``."""
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if isinstance(duration, jax.core.Tracer) or isinstance(n_steps, jax.core.Tracer):
        raise TypeError(
            "duration and n_steps must be Python numbers, not traced values: they set the number of steps, which is "
            "static; under jax.jit make them static arguments (static_argnames)"
        )
    if n_steps is not None:
        if duration is not None:
            raise ValueError("give either duration (s) or n_steps, not both")
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise ValueError(f"n_steps must be a positive int, got {n_steps!r}")
        return int(n_steps)
    if duration is None:
        raise ValueError("give the rollout length: duration (s) or n_steps")
    duration = float(duration)
    steps = round(duration / dt)
    if not (math.isfinite(duration) and duration > 0) or steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration={duration!r} s must be a positive whole number of steps of dt={dt!r} s")
    return steps


def per_step(controls: Any, n_steps: int | None, dtype, what: str) -> tuple[Any, int]:
    """Inputs (a dataclass of scalars or per-step arrays) as per-step arrays
    (leading axis n_steps) and the step count; ``what`` names them in errors."""
    shapes = {name: jnp.shape(leaf) for name, leaf in controls.__dict__.items()}
    lengths = {s[0] for s in shapes.values() if s != ()}
    for name, shape in shapes.items():
        if len(shape) > 1:
            raise ValueError(
                f"{what}.{name} must be a scalar (held constant) or an array over the steps, shape (n_steps,); "
                f"got shape {shape}. Batch aircraft with jax.vmap"
            )
    if len(lengths) > 1:
        raise ValueError(f"{what} arrays have different lengths: { {k: v for k, v in shapes.items()} }")
    if lengths:
        (length,) = lengths
        if n_steps is not None and n_steps != length:
            raise ValueError(f"{what} cover {length} steps but the rollout has {n_steps} steps")
        n_steps = length
    if n_steps is None:
        raise ValueError(f"constant {what} need a rollout length: give duration (s) or n_steps")
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, dtype), (n_steps,)), controls), n_steps


def lists_as_arrays(inputs: Any, cls: type, what: str) -> Any:
    """``inputs`` (an instance of ``cls``; anything else is returned as it is) with its Python
    lists and tuples turned into arrays: to JAX a list is a PyTree of separate values, not one
    array over the steps. ``TypeError`` naming the field where a list is not an array of numbers."""
    if not isinstance(inputs, cls):
        return inputs
    arrays = {}
    for name, value in inputs.__dict__.items():
        if isinstance(value, (list, tuple)):
            try:
                arrays[name] = jnp.asarray(value)
            except (TypeError, ValueError) as exc:
                raise TypeError(
                    f"{what}.{name} must be a number or an array over the steps, shape (n_steps,); got a "
                    f"{type(value).__name__} that is not an array of numbers ({exc})"
                ) from None
    return inputs.replace(**arrays) if arrays else inputs


def schedule_inputs(inputs: Any, cls: type, what: str, initial: Any, dtype, duration, n_steps, dt, check_output) -> tuple[Any, Any, int]:
    """Sort a rollout's inputs into (per-step arrays, None, n) or (None, function, n).

    ``inputs`` is an instance of ``cls`` (scalars held constant or arrays over
    the steps) or a pure function ``(t, state) -> cls``; ``check_output(out)``
    validates one evaluation of such a function (shapes only, via
    ``jax.eval_shape``). ``what`` names the inputs in messages.
    """
    name = f"jaxflight.{cls.__module__.split('.')[1]}.{cls.__name__}"
    if callable(inputs) and not isinstance(inputs, cls):
        n = steps_for(duration, n_steps, dt)
        out = jax.eval_shape(inputs, jnp.zeros((), dtype), initial)
        if not isinstance(out, cls):
            raise TypeError(f"the {what} function must return {name}, got {type(out).__name__}")
        check_output(out)
        return None, inputs, n
    if not isinstance(inputs, cls):
        raise TypeError(f"{what} must be {name} or a function (t, state) -> {cls.__name__}, got {type(inputs).__name__}")
    n = None if (duration is None and n_steps is None) else steps_for(duration, n_steps, dt)
    schedule, n = per_step(inputs, n, dtype, what)
    return schedule, None, n
