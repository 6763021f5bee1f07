"""Rollouts of the rigid-body F-16 (fixed-step RK4, see :mod:`jaxflight.integrate`)."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from jaxflight import integrate
from jaxflight._validate import lists_as_arrays, schedule_inputs
from jaxflight.f16._model import (
    Controls,
    F16Params,
    State,
    check_control_range,
    check_inputs,
    check_lags_stable,
    envelope_status,
    flight_path_at,
    vector_field,
)
from jaxflight.flight_path import along_trajectory
from jaxflight.wind import Wind, check_wind

ControlSchedule = Controls | Callable[[jnp.ndarray, State], Controls]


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
            arrays (or lists) of shape ``(n_steps,)`` (one value per step), or a pure
            function ``(t, state) -> Controls`` (feedback; as a
            ``jax.tree_util.Partial(fn, *arrays)`` one compiled program serves every
            value of its arrays, e.g. of a controller's gains).
        duration: length of the rollout (s), a whole number of steps; or
        n_steps: the number of steps (implied by array controls).
        dt: the RK4 step (s); default 0.01.
        wind: a :class:`~jaxflight.Wind` (default calm).
        save_every: keep every n-th state.
        checkpoint: reverse-mode memory against time: ``"auto"`` (each
            step rematerialised), an int (also recomputed segments of that
            many saved states: bounded memory, one more forward pass) or
            None (see :func:`jaxflight.integrate.rollout`).
        check_envelope: report leaving the tables' envelope in the status.

    Returns:
        A :class:`~jaxflight.Trajectory` of :class:`State` with its status.
    """
    wind = check_wind(wind)
    check_inputs(params, initial)
    check_lags_stable(params, float(dt))
    dtype = jnp.result_type(initial.u)
    controls = lists_as_arrays(controls, Controls, "controls")
    if isinstance(controls, Controls):
        check_control_range(controls)
    schedule, control_fn, n = schedule_inputs(
        controls, Controls, "controls", initial, dtype, duration, n_steps, dt, lambda out: check_inputs(params, initial, out)
    )
    return _rollout(params, initial, schedule, wind, control_fn, n, float(dt), save_every, checkpoint, check_envelope)


_rollout = integrate.compiled_rollout(vector_field, envelope_status)
_flight_path_at = jax.jit(flight_path_at)


def flight_path(params: F16Params, trajectory: integrate.Trajectory, wind: Wind | None = None) -> integrate.Trajectory:
    """A rigid-body trajectory as :class:`~jaxflight.FlightPath`: the point-mass
    model's quantities (inertial V, gamma, psi; alpha, beta of the inertial
    velocity; the bank angle phi of the wind axes, not the Euler roll angle;
    thrust; airspeed, alpha_eff, beta_eff), with the names and units
    :func:`jaxflight.point_mass.fly` gives (:func:`flight_path_at` at each saved time).

    ``wind`` must be the one the trajectory was flown in. Works on one
    trajectory; ``vmap`` it over a batch.
    """
    return along_trajectory(params, trajectory, wind, State, "f16", _flight_path_at)


def fly(params: F16Params, initial: State, controls: ControlSchedule, **options) -> integrate.Trajectory:
    """:func:`simulate`, returned as a :class:`~jaxflight.FlightPath` trajectory (as
    :func:`jaxflight.point_mass.fly`): same arguments as :func:`simulate`."""
    trajectory = simulate(params, initial, controls, **options)
    return flight_path(params, trajectory, options.get("wind"))
