"""Rollouts of the rigid-body F-16 (fixed-step RK4, see :mod:`jaxflight.integrate`)."""

from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp

from jaxflight import integrate
from jaxflight._validate import steps_for
from jaxflight.f16._model import Controls, F16Params, State, _check, _derivatives, envelope_status
from jaxflight.wind import Wind, check_wind

ControlSchedule = Controls | Callable[[jnp.ndarray, State], Controls]


def _schedule(controls, n_steps: int | None, dtype):
    """Controls as per-step arrays (leading axis n_steps) and the step count."""
    shapes = {name: jnp.shape(leaf) for name, leaf in controls.__dict__.items()}
    lengths = {s[0] for s in shapes.values() if s != ()}
    for name, shape in shapes.items():
        if len(shape) > 1:
            raise ValueError(
                f"controls.{name} must be a scalar (held constant) or an array over the steps, shape (n_steps,); "
                f"got shape {shape}. Batch aircraft with jax.vmap"
            )
    if len(lengths) > 1:
        raise ValueError(f"controls arrays have different lengths: { {k: v for k, v in shapes.items()} }")
    if lengths:
        (length,) = lengths
        if n_steps is not None and n_steps != length:
            raise ValueError(f"controls cover {length} steps but the rollout has {n_steps} steps")
        n_steps = length
    if n_steps is None:
        raise ValueError("constant controls need a rollout length: give duration (s) or n_steps")
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, dtype), (n_steps,)), controls), n_steps


def simulate(
    params: F16Params,
    initial: State,
    controls: ControlSchedule,
    *,
    duration: float | None = None,
    n_steps: int | None = None,
    dt: float = 0.01,
    wind: Wind | None = None,
    save_every: int = 1,
    checkpoint: int | str | None = "auto",
    check_envelope: bool = True,
) -> integrate.Trajectory:
    """Fly the rigid-body F-16 from ``initial`` (one aircraft; ``vmap`` for many).

    Args:
        params: the aircraft (:func:`~jaxflight.f16.default_params`).
        initial: the state at t = 0 (e.g. from :func:`~jaxflight.f16.trim`).
        controls: :class:`Controls` with scalar fields (held constant), with
            arrays of shape ``(n_steps,)`` (one value per step), or a pure
            function ``(t, state) -> Controls`` (feedback).
        duration: length of the rollout (s), a whole number of steps; or
        n_steps: the number of steps (implied by array controls).
        dt: the RK4 step (s); default 0.01.
        wind: a :class:`~jaxflight.Wind` (default calm).
        save_every: keep every n-th state.
        checkpoint: segment length for memory-bounded gradients
            (see :func:`jaxflight.integrate.rollout`).
        check_envelope: report leaving the tables' envelope in the status.

    Returns:
        A :class:`~jaxflight.Trajectory` of :class:`State` with its status.
    """
    wind = check_wind(wind)
    dtype = initial.u.dtype if isinstance(initial, State) else jnp.result_type(float)
    probe = Controls(*(jnp.zeros((), dtype),) * 4)
    _check(params, initial, probe)
    if callable(controls) and not isinstance(controls, Controls):
        n = steps_for(duration, n_steps, dt)
        schedule = controls
        out = jax.eval_shape(controls, jnp.zeros((), dtype), initial)
        if not isinstance(out, Controls):
            raise TypeError(f"the control function must return jaxflight.f16.Controls, got {type(out).__name__}")
        _check(params, initial, out)
    elif isinstance(controls, Controls):
        n = None if (duration is None and n_steps is None) else steps_for(duration, n_steps, dt)
        schedule, n = _schedule(controls, n, dtype)
    else:
        raise TypeError(f"controls must be jaxflight.f16.Controls or a function (t, state) -> Controls, got {type(controls).__name__}")

    if callable(schedule):
        return _rollout(params, initial, None, wind, schedule, n, float(dt), save_every, checkpoint, check_envelope)
    return _rollout(params, initial, schedule, wind, None, n, float(dt), save_every, checkpoint, check_envelope)


@functools.partial(jax.jit, static_argnums=(4, 5, 6, 7, 8, 9))
def _rollout(params, initial, schedule, wind, control_fn, n_steps, dt, save_every, checkpoint, check_envelope):
    """The compiled rollout (cached per structure, static settings and control function)."""

    def field(t, y, u):
        return _derivatives(params, y, u, wind, t)[0]

    def check(t, y):
        return envelope_status(params, y, wind, t)

    return integrate.rollout(
        field, initial, schedule if control_fn is None else control_fn, dt=dt, n_steps=n_steps,
        check=check if check_envelope else None, save_every=save_every, checkpoint=checkpoint,
    )  # fmt: skip
