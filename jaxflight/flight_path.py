"""The flight-path quantities both models share, for comparing them.

The point-mass model's state *is* a flight path: inertial speed V, flight-path
angle gamma, course psi, position, and the body's attitude relative to the
inertial velocity (alpha, beta, and the bank angle phi of the paper's wind
axes Phi_w). :class:`FlightPath` holds these for either model, with the same
names and SI units, so that comparing a rigid-body and a point-mass
trajectory is one subtraction::

    diff = jax.tree.map(jnp.subtract, rigid.state, point.state)

The frames and the angles of a velocity against an attitude are in :mod:`jaxflight.frames`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxflight._pytree import pytree_dataclass


@pytree_dataclass
class FlightPath:
    """One aircraft's flight path at one time (scalars; leading axes in a
    trajectory or batch).

    Attributes:
        V: inertial speed (m/s).
        gamma: inertial flight-path angle (rad), positive climbing.
        psi: inertial course angle (rad), from north towards east.
        x, y: north and east position (m).
        h: altitude (m).
        alpha, beta: angle of attack and sideslip (rad) of the *inertial*
            velocity in body axes (the point-mass model's states).
        phi: bank angle (rad) of the wind axes Phi_w about the inertial
            velocity (for the rigid body: not its Euler roll angle).
        thrust: engine thrust (N).
        airspeed: speed relative to the air (m/s).
        alpha_eff, beta_eff: angle of attack and sideslip (rad) of the
            velocity relative to the air (what the aerodynamics see).
    """

    V: jnp.ndarray
    gamma: jnp.ndarray
    psi: jnp.ndarray
    x: jnp.ndarray
    y: jnp.ndarray
    h: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    thrust: jnp.ndarray
    airspeed: jnp.ndarray
    alpha_eff: jnp.ndarray
    beta_eff: jnp.ndarray


def along_trajectory(params, trajectory, wind, state_cls: type, model: str, one_state) -> object:
    """``trajectory`` with its states replaced by FlightPaths: ``one_state(params,
    state, wind, t) -> FlightPath`` mapped over the saved times (one
    trajectory; ``vmap`` for a batch). Checks the state type and shape."""
    from jaxflight.wind import check_wind

    wind = check_wind(wind)
    states = trajectory.state
    if not isinstance(states, state_cls):
        raise TypeError(f"trajectory.state must hold {model}.{state_cls.__name__}, got {type(states).__name__}")
    shape = jnp.shape(jax.tree.leaves(states)[0])
    if len(shape) != 1:
        raise ValueError(f"flight_path takes one trajectory (states over time), got states of shape {shape}; use jax.vmap")
    return trajectory.replace(state=jax.vmap(lambda st, t: one_state(params, st, wind, t))(states, trajectory.time))
