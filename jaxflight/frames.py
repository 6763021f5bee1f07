"""Every rotation between the frames both models and the autopilots use, on the fast trigonometry.

Frames (``shared/paper/EQUATION_NOTES.md``): NED inertial axes (x north, y east, z down); the
body axes, from NED by the 3-2-1 Euler angles (psi about z, theta about y, phi about x); the wind
axes Phi_w of the *inertial* velocity, from NED by the course psi, the flight-path angle gamma and
the bank phi in the same order (x along the velocity); body -> Phi_w is E1(alpha, beta) of the
paper's Eq. (24). A rotation here is a frame rotation: it gives a vector's coordinates in the new
frame. The sines and cosines come from :func:`jaxflight._fastmath.sincos` (no library
trigonometry: XLA vectorises arithmetic, not library calls), the angles from its ``atan2``.

The rotations are PyTrees of their sines and cosines, so a model can hand them to its caller
(``aux`` of :func:`jaxflight.f16.vector_field`) and the arithmetic works as well on NumPy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxflight._fastmath import atan2, sincos
from jaxflight._numerics import materialize, safe_divide, safe_norm
from jaxflight._pytree import pytree_dataclass

Vector = tuple  # three arrays of one shape: the components of a vector in one frame


@pytree_dataclass
class Euler321:
    """The frame rotation from NED by psi about z, then theta about y, then phi about x.

    The body's attitude (Euler angles phi, theta, psi) or the wind axes Phi_w (bank phi,
    flight-path angle gamma in place of theta, course psi), held as the angles' sines and
    cosines (dimensionless).
    """

    sin_phi: jnp.ndarray
    cos_phi: jnp.ndarray
    sin_theta: jnp.ndarray
    cos_theta: jnp.ndarray
    sin_psi: jnp.ndarray
    cos_psi: jnp.ndarray

    @classmethod
    def of(cls, phi, theta, psi) -> Euler321:
        """From the angles (rad), each sine and cosine computed once (behind one fusion barrier:
        without it XLA copies them into every consumer)."""
        (sphi, cphi), (sth, cth), (spsi, cpsi) = sincos(phi), sincos(theta), sincos(psi)
        return cls(*materialize(sphi, cphi, sth, cth, spsi, cpsi))

    def to_frame(self, n, e, d) -> Vector:
        """NED components -> this frame's (Rx(phi) Ry(theta) Rz(psi) applied in turn)."""
        a1, a2 = self.cos_psi * n + self.sin_psi * e, -self.sin_psi * n + self.cos_psi * e
        b1, b3 = self.cos_theta * a1 - self.sin_theta * d, self.sin_theta * a1 + self.cos_theta * d
        c2, c3 = self.cos_phi * a2 + self.sin_phi * b3, -self.sin_phi * a2 + self.cos_phi * b3
        return b1, c2, c3

    def to_ned(self, x, y, z) -> Vector:
        """This frame's components -> NED (the transpose of :meth:`to_frame`)."""
        a2, b3 = self.cos_phi * y - self.sin_phi * z, self.sin_phi * y + self.cos_phi * z
        a1, d = self.cos_theta * x + self.sin_theta * b3, -self.sin_theta * x + self.cos_theta * b3
        return self.cos_psi * a1 - self.sin_psi * a2, self.sin_psi * a1 + self.cos_psi * a2, d

    def matrix(self) -> jnp.ndarray:
        """The (3, 3) matrix R with (this frame's components) = R @ (NED components)."""
        return _matrix(self.to_frame)


@pytree_dataclass
class WindToBody:
    """E1(alpha, beta) of the paper's Eq. (24), body -> wind axes, and its transpose, held as the
    sines and cosines (dimensionless) of the angle of attack alpha and the sideslip beta."""

    sin_alpha: jnp.ndarray
    cos_alpha: jnp.ndarray
    sin_beta: jnp.ndarray
    cos_beta: jnp.ndarray

    @classmethod
    def of(cls, alpha, beta) -> WindToBody:
        """From the angles (rad), behind one fusion barrier."""
        (sa, ca), (sb, cb) = sincos(alpha), sincos(beta)
        return cls(*materialize(sa, ca, sb, cb))

    def body_to_wind(self, x, y, z) -> Vector:
        """E1: body components -> wind axes."""
        ca, sa, cb, sb = self.cos_alpha, self.sin_alpha, self.cos_beta, self.sin_beta
        return ca * cb * x + sb * y + sa * cb * z, -ca * sb * x + cb * y - sa * sb * z, -sa * x + ca * z

    def wind_to_body(self, w1, w2, w3) -> Vector:
        """E1 transposed: wind-axes components -> body."""
        ca, sa, cb, sb = self.cos_alpha, self.sin_alpha, self.cos_beta, self.sin_beta
        return ca * cb * w1 - ca * sb * w2 - sa * w3, sb * w1 + cb * w2, sa * cb * w1 - sa * sb * w2 + ca * w3

    def matrix(self) -> jnp.ndarray:
        """E1 as a (3, 3) matrix: (wind-axes components) = E1 @ (body components)."""
        return _matrix(self.body_to_wind)


def _matrix(apply: Callable[..., Vector]) -> jnp.ndarray:
    columns = [jnp.stack(jnp.broadcast_arrays(*apply(*unit))) for unit in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))]
    return jnp.stack(columns, axis=1)


def body_to_wind(alpha, beta) -> jnp.ndarray:
    """E1 of Eq. (24) as a (3, 3) matrix, for angle of attack ``alpha`` and sideslip ``beta`` (rad)."""
    return WindToBody.of(jnp.asarray(alpha), jnp.asarray(beta)).matrix()


def ned_to_wind_axes(psi, gamma, phi) -> jnp.ndarray:
    """NED -> the wind axes Phi_w as a (3, 3) matrix: course ``psi``, flight-path angle ``gamma``
    and bank ``phi`` (rad)."""
    return Euler321.of(jnp.asarray(phi), jnp.asarray(gamma), jnp.asarray(psi)).matrix()


def wrap_angle(angle):
    """``angle`` (rad) brought into [-pi, pi] by whole turns (arithmetic only; derivative 1)."""
    return angle - (2.0 * math.pi) * jnp.round(angle * (0.5 / math.pi))


@pytree_dataclass
class PathAngles:
    """The flight path of an inertial velocity against a body attitude: the point-mass model's state
    angles, and the rotations they define.

    Attributes:
        speed: inertial speed V (m/s).
        gamma: flight-path angle (rad), positive climbing.
        psi: course (rad), from north towards east.
        alpha, beta: angle of attack and sideslip (rad) of the inertial velocity in body axes.
        phi: bank angle (rad) of the wind axes Phi_w about the inertial velocity.
        wind_axes: NED -> Phi_w (bank phi, flight-path angle gamma, course psi).
        body: E1(alpha, beta), body -> Phi_w.
    """

    speed: jnp.ndarray
    gamma: jnp.ndarray
    psi: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    phi: jnp.ndarray
    wind_axes: Euler321
    body: WindToBody


def _unit_pair(y, x):
    """(y / r, x / r) for r = |(x, y)|, and (0, 1) where r is 0: the sine and cosine of atan2(y, x)."""
    r = safe_norm(jnp.stack([x, y]), axis=0)
    flat = r <= 1e-12
    inv = safe_divide(1.0, r)
    return jnp.where(flat, 0.0, y * inv), jnp.where(flat, 1.0, x * inv), r


def path_angles(velocity_body: Vector, body_to_ned: Callable[..., Vector]) -> PathAngles:
    """The :class:`PathAngles` of an inertial velocity given by its body components (m/s) and the
    body's attitude as the map ``body_to_ned(x, y, z) -> (n, e, d)`` (e.g.
    ``Euler321.of(phi, theta, psi).to_ned``). Every sine and cosine comes from the velocity's
    components (no trigonometry); the angles from the fast ``atan2``."""
    u, v, w = velocity_body
    n, e, d = body_to_ned(u, v, w)
    sin_alpha, cos_alpha, hyp = _unit_pair(w, u)
    sin_psi, cos_psi, horizontal = _unit_pair(e, n)
    speed = safe_norm(jnp.stack([u, v, w]), axis=0)
    inv_speed = safe_divide(1.0, speed)
    sin_beta, cos_beta = v * inv_speed, hyp * inv_speed
    sin_gamma, cos_gamma = -d * inv_speed, horizontal * inv_speed
    # bank: the wind axes' y axis (E1's second row, in body axes) in NED, against the axes of the
    # frame turned by psi and gamma only: y1 = (-sin psi, cos psi, 0), z1 = (sin gamma cos psi,
    # sin gamma sin psi, cos gamma)
    yn, ye, yd = body_to_ned(-cos_alpha * sin_beta, cos_beta, -sin_alpha * sin_beta)
    cos_phi = -sin_psi * yn + cos_psi * ye
    sin_phi = sin_gamma * (cos_psi * yn + sin_psi * ye) + cos_gamma * yd
    phi = atan2(sin_phi, cos_phi)
    return PathAngles(
        speed=speed, gamma=atan2(-d, horizontal), psi=atan2(e, n), alpha=atan2(w, u), beta=atan2(v, hyp), phi=phi,
        wind_axes=Euler321(sin_phi, cos_phi, sin_gamma, cos_gamma, sin_psi, cos_psi),
        body=WindToBody(sin_alpha, cos_alpha, sin_beta, cos_beta),
    )  # fmt: skip


@jax.jit  # one program per shape where it is called on arrays (plots, Tacview), not one per operation
def body_euler_angles(psi, gamma, phi, alpha, beta) -> Vector:
    """The body's 3-2-1 Euler angles ``(phi, theta, psi)`` (rad) of a flight path: the wind axes
    Phi_w of the inertial velocity (course ``psi``, flight-path angle ``gamma``, bank ``phi``) and
    the body's ``alpha``, ``beta`` against that velocity (rad) -- the attitude of a
    :class:`~jaxflight.FlightPath`, the point-mass model's included. theta within +-90 deg."""
    wind, e1 = Euler321.of(phi, gamma, psi), WindToBody.of(alpha, beta)
    one, zero = jnp.ones_like(jnp.asarray(alpha)), jnp.zeros_like(jnp.asarray(alpha))
    xn, xe, xd = wind.to_ned(*e1.body_to_wind(one, zero, zero))  # body x in NED
    _, _, yd = wind.to_ned(*e1.body_to_wind(zero, one, zero))
    _, _, zd = wind.to_ned(*e1.body_to_wind(zero, zero, one))
    return atan2(yd, zd), atan2(-xd, safe_norm(jnp.stack([xn, xe]), axis=0)), atan2(xe, xn)
