"""The flight-path quantities both models share, for comparing them.

The point-mass model's state *is* a flight path: inertial speed V, flight-path
angle gamma, course psi, position, and the body's attitude relative to the
inertial velocity (alpha, beta, and the bank angle phi of the paper's wind
axes Phi_w). :class:`FlightPath` holds these for either model, with the same
names and SI units, so that comparing a rigid-body and a point-mass
trajectory is one subtraction::

    diff = jax.tree.map(jnp.subtract, rigid.state, point.state)

Frames (``../shared/paper``; EQUATION_NOTES): NED inertial axes; the wind
axes Phi_w from NED by psi about z, gamma about y, phi about x (x along the
inertial velocity); the body axes from Phi_w by -beta about z and then alpha
about y, i.e. body -> Phi_w is E1(alpha, beta) of Eq. (24).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxflight._numerics import safe_arcsin, safe_arctan2, safe_norm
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


def rotation_x(angle):
    """Frame rotation by ``angle`` (rad) about x: coordinates in the rotated frame = R @ v."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([one, zero, zero]), jnp.stack([zero, c, s]), jnp.stack([zero, -s, c])])


def rotation_y(angle):
    """Frame rotation by ``angle`` (rad) about y."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, zero, -s]), jnp.stack([zero, one, zero]), jnp.stack([s, zero, c])])


def rotation_z(angle):
    """Frame rotation by ``angle`` (rad) about z."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, s, zero]), jnp.stack([-s, c, zero]), jnp.stack([zero, zero, one])])


def ned_to_wind_axes(psi, gamma, phi):
    """NED -> wind axes Phi_w: rotate psi about z, gamma about y, phi about x."""
    return rotation_x(phi) @ rotation_y(gamma) @ rotation_z(psi)


def body_to_wind(alpha, beta):
    """E1 of Eq. (24): body -> wind axes for angle of attack alpha and sideslip beta (rad)."""
    return rotation_z(beta) @ rotation_y(-alpha)


def path_angles(ned_to_body, velocity_ned):
    """(V, gamma, psi, alpha, beta, phi) of an inertial velocity (m/s, NED) and
    a body attitude (the 3x3 NED -> body matrix): the point-mass state angles.
    """
    v = safe_norm(velocity_ned, axis=0)
    gamma = safe_arcsin(-velocity_ned[2] / v)
    psi = safe_arctan2(velocity_ned[1], velocity_ned[0])
    vb = ned_to_body @ velocity_ned
    alpha = safe_arctan2(vb[2], vb[0])
    beta = safe_arcsin(vb[1] / v)
    # body -> Phi_w is E1; Phi_w = Rx(phi) Ry(gamma) Rz(psi) NED, so
    # Rx(phi) = E1 (NED->body) (Ry(gamma) Rz(psi))^T
    bank = body_to_wind(alpha, beta) @ ned_to_body @ (rotation_y(gamma) @ rotation_z(psi)).T
    phi = safe_arctan2(bank[1, 2], bank[1, 1])
    return v, gamma, psi, alpha, beta, phi


def along_trajectory(params, trajectory, wind, state_cls: type, model: str, one_state) -> object:
    """``trajectory`` with its states replaced by FlightPaths: ``one_state(params,
    state, t, wind) -> FlightPath`` mapped over the saved times (one
    trajectory; ``vmap`` for a batch). Checks the state type and shape."""
    from jaxflight.wind import check_wind

    wind = check_wind(wind)
    states = trajectory.state
    if not isinstance(states, state_cls):
        raise TypeError(f"trajectory.state must hold {model}.{state_cls.__name__}, got {type(states).__name__}")
    shape = jnp.shape(jax.tree.leaves(states)[0])
    if len(shape) != 1:
        raise ValueError(f"flight_path takes one trajectory (states over time), got states of shape {shape}; use jax.vmap")
    return trajectory.replace(state=jax.vmap(lambda st, t: one_state(params, st, t, wind))(states, trajectory.time))
