"""Rollouts of the rigid-body F-16 (fixed-step RK4, see :mod:`jaxflight.integrate`)."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from jaxflight import engine as _engine
from jaxflight import integrate
from jaxflight._validate import schedule_inputs
from jaxflight.f16._model import Controls, F16Params, State, _air_data, _check, _derivatives, _Rotation, envelope_status
from jaxflight.flight_path import FlightPath, along_trajectory, path_angles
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
            arrays of shape ``(n_steps,)`` (one value per step), or a pure
            function ``(t, state) -> Controls`` (feedback).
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
    dtype = initial.u.dtype if isinstance(initial, State) else jnp.result_type(float)
    _check(params, initial, Controls(*(jnp.zeros((), dtype),) * 4))
    schedule, control_fn, n = schedule_inputs(
        controls, Controls, "controls", initial, dtype, duration, n_steps, dt, lambda out: _check(params, initial, out)
    )
    return _rollout(params, initial, schedule, wind, control_fn, n, float(dt), save_every, checkpoint, check_envelope)


_rollout = integrate.compiled_rollout(_derivatives, envelope_status)


def flight_path(params: F16Params, trajectory: integrate.Trajectory, wind: Wind | None = None) -> integrate.Trajectory:
    """A rigid-body trajectory as :class:`~jaxflight.FlightPath`: the point-mass
    model's quantities (inertial V, gamma, psi; alpha, beta of the inertial
    velocity; the bank angle phi of the wind axes, not the Euler roll angle;
    thrust; airspeed, alpha_eff, beta_eff), with the names and units
    :func:`jaxflight.point_mass.fly` gives.

    ``wind`` must be the one the trajectory was flown in. Works on one
    trajectory; ``vmap`` it over a batch.
    """
    return along_trajectory(params, trajectory, wind, State, "f16", _flight_path_at)


@jax.jit
def _flight_path_at(params, state, t, wind):
    """The FlightPath of one state at time t (s)."""
    rot = _Rotation(state.phi, state.theta, state.psi)
    ned_to_body = jnp.stack([jnp.stack(rot.to_body(*e)) for e in jnp.eye(3, dtype=state.u.dtype)], axis=1)
    velocity = jnp.stack(rot.to_ned(state.u, state.v, state.w))
    speed, gamma, psi, alpha, beta, phi = path_angles(ned_to_body, velocity)
    air = _air_data(params, state, rot, wind, t)
    return FlightPath(
        V=speed, gamma=gamma, psi=psi, x=state.x, y=state.y, h=state.h, alpha=alpha, beta=beta, phi=phi,
        thrust=_engine.thrust(params.engine, state.power, state.h, air.mach),
        airspeed=air.airspeed, alpha_eff=air.alpha, beta_eff=air.beta,
    )  # fmt: skip

