"""Stevens & Lewis compatibility: the book's 13-state interface over the SI model.

The book (and AeroBench) write the F-16 with the state
``[vt, alpha, beta, phi, theta, psi, p, q, r, pn, pe, h, pow]`` in ft/s, rad,
rad/s, ft and percent, and the control ``[throttle, elevator, aileron,
rudder]`` with the surfaces in degrees. :func:`stevens_lewis_xdot` converts to
the SI :class:`~jaxflight.f16.State`, evaluates the one model
(:func:`~jaxflight.f16.derivatives`, still air, actuators bypassed as in the
book's plant function) and converts the rates back. It is not a second model.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import units
from jaxflight.f16._model import Controls, State, derivatives
from jaxflight.f16._params import F16Params, default_params

STATE_NAMES = ("vt", "alpha", "beta", "phi", "theta", "psi", "p", "q", "r", "pn", "pe", "h", "pow")
"""The book's state order; units ft/s, rad x5, rad/s x3, ft x3, percent."""
CONTROL_NAMES = ("throttle", "elevator", "aileron", "rudder")
"""The book's control order; throttle 0-1, surfaces in deg."""


def state_from_book(x: jnp.ndarray) -> State:
    """SI :class:`State` from the book's 13-vector (still air, surfaces at 0)."""
    vt, alpha, beta = x[0] * units.FT, x[1], x[2]
    zero = jnp.zeros_like(vt)
    return State(
        u=vt * jnp.cos(alpha) * jnp.cos(beta),
        v=vt * jnp.sin(beta),
        w=vt * jnp.sin(alpha) * jnp.cos(beta),
        p=x[6], q=x[7], r=x[8],
        phi=x[3], theta=x[4], psi=x[5],
        x=x[9] * units.FT, y=x[10] * units.FT, h=x[11] * units.FT,
        power=x[12],
        elevator=zero, aileron=zero, rudder=zero,
    )  # fmt: skip


def controls_from_book(u: jnp.ndarray) -> Controls:
    """SI :class:`Controls` from the book's 4-vector (surfaces in deg)."""
    return Controls(throttle=u[0], elevator=u[1] * units.DEG, aileron=u[2] * units.DEG, rudder=u[3] * units.DEG)


def _xdot_one(params, x, u):
    state = state_from_book(x)
    d = derivatives(params, state, controls_from_book(u))
    uu, vv, ww = state.u, state.v, state.w
    vt = jnp.sqrt(uu * uu + vv * vv + ww * ww)
    vt_dot = (uu * d.u + vv * d.v + ww * d.w) / vt
    uw2 = uu * uu + ww * ww
    alpha_dot = (uu * d.w - ww * d.u) / uw2
    beta_dot = (vt * d.v - vv * vt_dot) * jnp.cos(x[2]) / uw2
    return jnp.stack([
        vt_dot / units.FT, alpha_dot, beta_dot,
        d.phi, d.theta, d.psi, d.p, d.q, d.r,
        d.x / units.FT, d.y / units.FT, d.h / units.FT, d.power,
    ])  # fmt: skip


@functools.lru_cache(maxsize=None)
def _book_params(dtype: jnp.dtype, book_inertia: bool) -> F16Params:
    """The book's plant (actuators bypassed), built once per dtype and inertia, concrete even under a trace."""
    with jax.ensure_compile_time_eval():
        return default_params(dtype, actuators=False, book_inertia=book_inertia)


@jax.jit
def _xdot(params: F16Params, xcg, x, u):
    """:func:`stevens_lewis_xdot` once its arguments are checked: broadcasting, the cast to the
    params' dtype and ``vmap`` all inside one program; ``xcg`` traced, so one program per shape
    and dtype serves every cg."""
    dtype = jnp.result_type(params.mass)
    batch = jnp.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    xb = jnp.broadcast_to(x, batch + (13,)).astype(dtype).reshape(-1, 13)
    ub = jnp.broadcast_to(u, batch + (4,)).astype(dtype).reshape(-1, 4)
    out = jax.vmap(_xdot_one, in_axes=(None, 0, 0))(params.replace(xcg=jnp.asarray(xcg, dtype)), xb, ub)
    return out.reshape(batch + (13,))


def _real(name: str, a):
    """``a`` as an array (a JAX array or tracer as it is); ``TypeError`` unless it holds real numbers."""
    if not isinstance(a, jax.Array):
        a = np.asarray(a)
    if not (jnp.issubdtype(a.dtype, jnp.floating) or jnp.issubdtype(a.dtype, jnp.integer) or a.dtype == np.bool_):
        raise TypeError(f"{name} must hold real numbers, got dtype {a.dtype}")
    return a


def stevens_lewis_xdot(x, u, xcg: float = 0.35, *, book_inertia: bool = True) -> jnp.ndarray:
    """The book's F-16 state derivative, in the book's units.

    Works under ``jit``, ``vmap``, ``grad`` and ``jacfwd`` (with respect to ``x``, ``u`` and
    ``xcg``); compiled once per shape and dtype.

    Args:
        x: state ``(..., 13)``: vt ft/s, alpha, beta, phi, theta, psi rad,
            p, q, r rad/s, north ft, east ft, h ft, power percent.
        u: controls ``(..., 4)``: throttle 0-1, elevator, aileron, rudder deg.
        xcg: cg position (fraction of mean aerodynamic chord).
        book_inertia: use the book code's rounded inertia terms (default,
            reproduces the book to round-off) or the exact ones.

    Returns:
        ``(..., 13)`` derivatives of ``x`` in the same units per second.
        Leading dimensions of ``x`` and ``u`` are broadcast together.
    """
    x, u, xcg = _real("x", x), _real("u", u), _real("xcg", xcg)
    if x.shape[-1:] != (13,):
        raise ValueError(f"x must have 13 entries on its last axis {STATE_NAMES}, got shape {x.shape}")
    if u.shape[-1:] != (4,):
        raise ValueError(f"u must have 4 entries on its last axis {CONTROL_NAMES}, got shape {u.shape}")
    if xcg.shape != ():
        raise ValueError(f"xcg must be a scalar (fraction of the mean aerodynamic chord), got shape {xcg.shape}")
    try:
        jnp.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    except ValueError:
        raise ValueError(f"the leading dimensions of x {x.shape} and u {u.shape} must broadcast together") from None
    dtype = jnp.dtype(jnp.result_type(x, u, float))
    xcg = xcg.astype(dtype)  # also drops a weak type, which would compile the program again
    return _xdot(_book_params(dtype, bool(book_inertia)), xcg, x, u)
