"""Rollouts of the point-mass model (fixed-step RK4, see :mod:`jaxflight.integrate`)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxflight import integrate
from jaxflight._validate import lists_as_arrays, schedule_inputs
from jaxflight.flight_path import along_trajectory
from jaxflight.point_mass._model import (
    Command,
    Params,
    State,
    check_command_range,
    check_inputs,
    check_lags_stable,
    envelope_status,
    flight_path_at,
    vector_field,
)
from jaxflight.wind import Wind, check_wind

CommandSchedule = Command | Callable[[jnp.ndarray, State], Command]


def simulate(
    params: Params,
    initial: State,
    commands: CommandSchedule,
    *,
    duration: float | None = None,
    n_steps: int | None = None,
    dt: float = 0.01,
    wind: Wind | None = None,
    save_every: int = 1,
    checkpoint: int | str | None = "auto",
    check_envelope: bool = True,
) -> integrate.Trajectory:
    """Fly the point-mass model from ``initial`` (one aircraft; ``vmap`` for many).

    Args:
        params: the aircraft (:func:`~jaxflight.point_mass.default_params`).
        initial: the state at t = 0 (e.g. from :func:`~jaxflight.point_mass.trim`).
        commands: a :class:`Command` with scalar fields (held constant), with
            arrays (or lists) of shape ``(n_steps,)`` (one value per step, held over the
            step), or a pure function ``(t, state) -> Command`` (feedback; as a
            ``jax.tree_util.Partial(fn, *arrays)`` one compiled program serves every
            value of its arrays, e.g. of a controller's gains).
        duration: length of the rollout (s), a whole number of steps; or
        n_steps: the number of steps (implied by array commands).
        dt: the RK4 step (s); default 0.01.
        wind: a :class:`~jaxflight.Wind` (default calm).
        save_every: keep every n-th state.
        checkpoint: reverse-mode memory against time: ``"auto"`` (each
            step rematerialised), an int (also recomputed segments of that
            many saved states: bounded memory, one more forward pass) or
            None (see :func:`jaxflight.integrate.rollout`).
        check_envelope: report leaving the envelope in the status
            (see :func:`~jaxflight.point_mass.envelope_status`).

    Returns:
        A :class:`~jaxflight.Trajectory` of :class:`State` with its status.
    """
    wind = check_wind(wind)
    if not isinstance(initial, State):
        raise TypeError(f"initial must be jaxflight.point_mass.State, got {type(initial).__name__}")
    check_inputs(params, initial)
    dtype = jnp.result_type(initial.V)
    commands = lists_as_arrays(commands, Command, "commands")
    if isinstance(commands, Command):
        check_command_range(commands)
    schedule, command_fn, n = schedule_inputs(
        commands, Command, "commands", initial, dtype, duration, n_steps, dt, lambda out: check_inputs(params, initial, out)
    )
    check_lags_stable(params, float(dt))
    return _rollout(params, initial, schedule, wind, command_fn, n, float(dt), save_every, checkpoint, check_envelope)


_rollout = integrate.compiled_rollout(vector_field, envelope_status)
_flight_path_at = jax.jit(flight_path_at)


def flight_path(params: Params, trajectory: integrate.Trajectory, wind: Wind | None = None) -> integrate.Trajectory:
    """A point-mass trajectory as :class:`~jaxflight.FlightPath` (the names and
    units the rigid body's :func:`jaxflight.f16.flight_path` gives; :func:`flight_path_at` at
    each saved time).

    ``wind`` must be the one the trajectory was flown in (it sets airspeed,
    alpha_eff, beta_eff and, through Mach, the thrust). Works on one
    trajectory; ``vmap`` it over a batch.
    """
    return along_trajectory(params, trajectory, wind, State, "point_mass", _flight_path_at)


def fly(
    params: Params,
    initial: State,
    commands: CommandSchedule,
    **options,
) -> integrate.Trajectory:
    """:func:`simulate`, returned as a :class:`~jaxflight.FlightPath` trajectory.

    Same arguments as :func:`simulate`. The result has the fields (V, gamma,
    psi, x, y, h, alpha, beta, phi, thrust, airspeed, alpha_eff, beta_eff)
    that :func:`jaxflight.f16.flight_path` gives for the rigid body, so the
    two models' trajectories compare by one subtraction.
    """
    trajectory = simulate(params, initial, commands, **options)
    return flight_path(params, trajectory, options.get("wind"))
