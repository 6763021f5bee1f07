"""The trim machinery both models share: the checks of a flight condition, and the damped Newton
solver, differentiated implicitly.

``trim_condition(...)`` checks a trim's condition (envelope, shapes, the solver's settings) the
same way for both models and casts it to the params' dtype.

``solve_trim(f, z0, tol, max_iter)`` finds z with f(z) = 0 from the guess
``z0`` by damped Newton iterations (a backtracking line search that halves
the step until the largest residual component decreases) and returns it
through ``lax.custom_root``: gradients of the solution with respect to
whatever ``f`` closes over (flight condition, params) come from the implicit
function theorem, dz = -J^-1 df, not from differentiating the iterations.
"""

from __future__ import annotations

import functools
import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxflight import atmosphere as _atmosphere
from jaxflight import envelope as _envelope
from jaxflight._validate import check_range, concrete

MAX_TRIM_GAMMA = math.radians(60.0)
"""|flight-path angle| (rad) up to which both trims accept a condition."""
MAX_TRIM_TURN_RATE = 0.5
"""|turn rate| (rad/s) up to which both trims accept a condition."""
MAX_HEADING = 10.0
"""|heading| (rad) up to which both trims accept a condition (a few turns either way)."""


def default_tol(dtype) -> float:
    """Tolerance on the largest residual component: 1e-10 in float64, 1e-4 in float32."""
    return 1e-10 if jnp.dtype(dtype) == jnp.float64 else 1e-4


HALVINGS = 12
"""Halvings of a Newton step the line search tries before it takes the full step anyway."""


def _newton(f, z0, tol, max_iter):
    """Damped Newton iteration on ``f(z) = 0``; returns (z, f(z), [iterations, converged]).

    Each pass of the loop evaluates ``f`` and its Jacobian once, at a trial point: the full
    Newton step from the last accepted point, or that step halved again while the largest
    residual component does not decrease (after :data:`HALVINGS` halvings the full step is
    taken anyway). A trial that decreases it is accepted, and its Jacobian gives the next
    step. One copy of ``f`` (and its Jacobian) in the program, not one per use (the start, the
    Jacobian, the line search, the residual returned).
    """

    def norm(r):
        return jnp.max(jnp.abs(r))

    def twice(z):
        r = f(z)
        return r, r

    value_and_jacobian = jax.jacfwd(twice, has_aux=True)
    dtype = z0.dtype

    def body(carry):
        z, r, step, halvings, trial, it = carry
        jac, r_trial = value_and_jacobian(trial)
        better = jnp.isfinite(norm(r_trial)) & (norm(r_trial) < norm(r))
        accept = better | (halvings > HALVINGS)  # the full step again after the last halving
        z = jnp.where(accept, trial, z)
        r = jnp.where(accept, r_trial, r)
        new_step = jnp.linalg.solve(jac, -r_trial)
        new_step = jnp.where(jnp.isfinite(new_step), new_step, 0.0)
        step = jnp.where(accept, new_step, step)
        halvings = jnp.where(accept, 0, halvings + 1)
        scale = jnp.where(halvings > HALVINGS, 1.0, jnp.asarray(0.5, dtype) ** halvings)
        return z, r, step, halvings, z + scale * step, it + accept.astype(jnp.int32)

    def cond(carry):
        _, r, _, _, _, it = carry
        return (it < max_iter) & ~(norm(r) <= tol)

    # the start is the first trial, against an infinite residual: accepted as iteration 0. Every
    # part of the carry derives from z0, so under vmap all are batched from the start and the loop
    # is batched in one pass, not two
    def like(value, x, dtype=dtype):  # value in x's shape, computed from x (batched as x is)
        return jnp.where(jnp.isnan(x), value, value).astype(dtype)

    start = (z0, like(jnp.inf, z0), like(0.0, z0), like(0, z0[0], jnp.int32), z0, like(-1, z0[0], jnp.int32))
    z, r, _, _, _, it = lax.while_loop(cond, body, start)
    return z, r, jnp.stack([it.astype(z.dtype), (norm(r) <= tol).astype(z.dtype)])


def solve_trim(f: Callable[[jnp.ndarray], jnp.ndarray], z0: jnp.ndarray, tol: float, max_iter: int):
    """Solve ``f(z) = 0`` from ``z0``; returns (z, residual f(z), iterations int32, converged bool).

    ``z0`` is not differentiated (it is a guess); z is, implicitly: dz = -J^-1 df, with df the
    change of ``f`` at the solution with what it closes over. The tangent rule is traced only when
    the solution is differentiated.
    """
    g, consts = jax.closure_convert(f, z0)
    z, r, diagnostics = _implicit(g, tol, max_iter, lax.stop_gradient(z0), *consts)
    return z, r, diagnostics[0].astype(jnp.int32), diagnostics[1] > 0.5


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _implicit(g, tol, max_iter, z0, *consts):
    return _newton(lambda z: g(z, *consts), z0, tol, max_iter)


@_implicit.defjvp
def _implicit_jvp(g, tol, max_iter, primals, tangents):
    z0, *consts = primals
    out = z, r, diagnostics = _implicit(g, tol, max_iter, z0, *consts)
    _, df = jax.jvp(lambda *c: g(z, *c), tuple(consts), tuple(tangents[1:]))
    dz = jnp.linalg.solve(jax.jacfwd(lambda x: g(x, *consts))(z), -df)
    # at the solution f(z(c), c) = 0 for every c: the residual's tangent is J dz + df = 0
    return out, (dz, jnp.zeros_like(r), jnp.zeros_like(diagnostics))


def trim_condition(params, max_mach: float, tol: float | None, max_iter: int, **condition) -> tuple[dict, float]:
    """The trim condition checked and cast to the params' dtype, and the tolerance: ``(values, tol)``.

    ``condition`` holds ``airspeed`` (m/s), ``altitude`` (m), ``gamma`` (rad), ``turn_rate``
    (rad/s), ``heading`` (rad) and any more scalars of the model's (rad). Concrete values outside
    the envelope raise ``ValueError`` naming the argument: airspeed below
    :data:`~jaxflight.envelope.MIN_AIRSPEED` or above ``max_mach``, altitude outside 0 to the
    :func:`~jaxflight.envelope.ceiling`, |gamma| above 60 deg, |turn rate| above 0.5 rad/s,
    |heading| above 10 rad; traced ones are not checked (the trim's status reports a failure).
    """
    top = _envelope.ceiling(params.engine, params.atmosphere)
    check_range("airspeed", condition["airspeed"], _envelope.MIN_AIRSPEED, 1e4, "m/s")
    check_range("altitude", condition["altitude"], 0.0, top, "m", " (the thrust tables end at 15,240 m)")
    check_range("gamma", condition["gamma"], -MAX_TRIM_GAMMA, MAX_TRIM_GAMMA, "rad")
    check_range("turn_rate", condition["turn_rate"], -MAX_TRIM_TURN_RATE, MAX_TRIM_TURN_RATE, "rad/s")
    check_range("heading", condition["heading"], -MAX_HEADING, MAX_HEADING, "rad")
    dtype = jnp.result_type(params.mass)
    values = {}
    for name, value in condition.items():
        if isinstance(value, jax.core.Tracer) and not jnp.issubdtype(jnp.result_type(value), jnp.floating):
            raise TypeError(f"{name} must be a floating-point number, got dtype {jnp.result_type(value)}")
        v = jnp.asarray(value, dtype)
        if v.shape != ():
            raise ValueError(f"{name} must be a scalar for one trim, got shape {v.shape}; batch trims with jax.vmap")
        values[name] = v
    mach = concrete(values["airspeed"] / _atmosphere.evaluate(params.atmosphere, values["altitude"]).speed_of_sound)
    if mach is not None and mach > max_mach:
        raise ValueError(
            f"airspeed {float(values['airspeed']):g} m/s is Mach {float(mach):.3f} at {float(values['altitude']):g} m; "
            f"the thrust tables end at Mach 1 and trim accepts up to Mach {max_mach:g}"
        )
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
    return values, default_tol(dtype) if tol is None else float(tol)


GRID_AXES = ("airspeed", "altitude", "gamma", "turn_rate")
"""The axes of a grid of trims, in this order (m/s, m, rad, rad/s)."""


def grid_conditions(**axes) -> tuple[tuple[int, ...], dict]:
    """The conditions of a grid of trims: ``(shape, values)``.

    ``axes`` holds :data:`GRID_AXES`, each a number or a 1-D sequence; the grid is their outer
    product (``indexing="ij"``), and ``shape`` has one dimension per axis given as a sequence (a
    number adds none). ``values`` are the flattened conditions (NumPy float64). Non-finite values
    raise ``ValueError`` naming the axis.
    """
    shape, columns = [], []
    for name in GRID_AXES:
        value = np.asarray(axes[name], dtype=float)
        if value.ndim > 1:
            raise ValueError(f"{name} must be a number or a 1-D sequence of values (a grid axis), got shape {value.shape}")
        if value.size == 0:
            raise ValueError(f"{name} is empty: give at least one value")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} has non-finite values at {np.flatnonzero(~np.isfinite(value)).tolist()}")
        if value.ndim == 1:
            shape.append(value.size)
        columns.append(np.atleast_1d(value))
    mesh = np.meshgrid(*columns, indexing="ij")
    return tuple(shape), {name: m.ravel() for name, m in zip(GRID_AXES, mesh)}


def inside_envelope(params, max_mach: float, values: dict) -> jnp.ndarray:
    """True where a condition of ``values`` (:data:`GRID_AXES`) is within the envelope of
    :func:`trim_condition`; traceable."""
    top = _envelope.ceiling(params.engine, params.atmosphere)
    v, h, g, r = (values[n] for n in GRID_AXES)
    mach = v / _atmosphere.evaluate(params.atmosphere, jnp.clip(h, 0.0, top)).speed_of_sound
    return (
        (v >= _envelope.MIN_AIRSPEED) & (h >= 0.0) & (h <= top) & (jnp.abs(g) <= MAX_TRIM_GAMMA)
        & (jnp.abs(r) <= MAX_TRIM_TURN_RATE) & (mach <= max_mach)
    )  # fmt: skip


def safe_conditions(values: dict, inside: jnp.ndarray) -> dict:
    """``values`` with the conditions outside the envelope replaced by the first inside one (or
    200 m/s, 3,000 m, level): solved and then discarded, they cost no extra Newton iterations.
    Traceable."""
    first = jnp.argmax(inside)
    default = dict(zip(GRID_AXES, (200.0, 3000.0, 0.0, 0.0)))
    ref = {n: jnp.where(jnp.any(inside), values[n][first], default[n]) for n in GRID_AXES}
    return {n: jnp.where(inside, values[n], ref[n]) for n in GRID_AXES}


def mark_outside(result, inside: jnp.ndarray, left_envelope: int):
    """A batch of trim results with those outside the envelope set to NaN (floats), 0 (integers)
    and status ``left_envelope``."""

    def blank(a):
        keep = inside.reshape(inside.shape + (1,) * (a.ndim - 1))
        if jnp.issubdtype(a.dtype, jnp.floating):
            return jnp.where(keep, a, jnp.nan)
        return jnp.where(keep, a, 0)

    result = jax.tree.map(blank, result)
    return result.replace(status=jnp.where(inside, result.status, left_envelope).astype(jnp.int32))


def solve_grid(params, max_mach: float, solve: Callable, args, tol: float, max_iter: int, within: Callable | None = None, **axes):
    """Trims of the grid ``axes`` (:func:`grid_conditions`) in one compiled program: a trim result
    whose leading dimensions are the grid's, those outside the envelope NaN with status
    ``LEFT_ENVELOPE``.

    ``solve(params, args, airspeed, altitude, gamma, turn_rate, tol=tol, max_iter=max_iter)``
    solves one condition (vmapped over all); it is a module-level function (the compiled program
    is cached on it), ``args`` a pytree of what else it needs (heading, wind, ...). ``within(params,
    values)``, also module-level, narrows the envelope (True where a condition is solved).
    """
    shape, values = grid_conditions(**axes)
    dtype = jnp.result_type(params.mass)
    values = {n: jnp.asarray(v, dtype) for n, v in values.items()}
    return _solve_grid(solve, max_mach, shape, tol, max_iter, within, params, args, values)


@functools.partial(jax.jit, static_argnums=(0, 1, 2, 3, 4, 5))
def _solve_grid(solve, max_mach, shape, tol, max_iter, within, params, args, values):
    from jaxflight.status import Status

    inside = inside_envelope(params, max_mach, values)
    if within is not None:
        inside = inside & within(params, values)
    c = safe_conditions(values, inside)

    def one(v, h, g, r):
        return solve(params, args, v, h, g, r, tol=tol, max_iter=max_iter)

    result = jax.vmap(one)(*(c[n] for n in GRID_AXES))
    result = mark_outside(result, inside, int(Status.LEFT_ENVELOPE))
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), result)
