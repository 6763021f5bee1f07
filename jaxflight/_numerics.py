"""Small numerical guards, each named for the singularity it removes.

Written naively, these expressions give NaN values or NaN gradients at points
a simulation can reach (zero airspeed, |sin| = 1, a zero vector). Each guard
changes the result only inside a tiny neighbourhood of the singular point.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

from jaxflight._fastmath import sincos

_TINY = 1e-12


def safe_norm(v: jnp.ndarray, axis: int = -1, floor: float = _TINY) -> jnp.ndarray:
    """Euclidean norm whose gradient is finite (zero) at the zero vector.

    ``jnp.linalg.norm`` has an undefined gradient at 0 (0/0). Below ``floor``
    squared, the norm is replaced by a constant so the gradient is 0.
    """
    sq = jnp.sum(v * v, axis=axis)
    ok = sq > floor * floor
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), floor)


def safe_arcsin(x: jnp.ndarray) -> jnp.ndarray:
    """``arcsin`` of ``x`` clipped to [-1, 1]; finite gradient at |x| = 1.

    Round-off can push a ratio like v / |V| a hair beyond 1, and the gradient
    of arcsin at exactly +-1 is infinite; the clip keeps it finite.
    """
    lim = 1.0 - 1e-7 if x.dtype == jnp.float32 else 1.0 - 1e-15
    return jnp.arcsin(jnp.clip(x, -lim, lim))


def safe_arctan2(y: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """``arctan2`` with a finite (zero) gradient at (0, 0), where it returns 0."""
    zero = (x == 0) & (y == 0)
    return jnp.where(zero, 0.0, jnp.arctan2(y, jnp.where(zero, 1.0, x)))


def safe_divide(num: jnp.ndarray, den: jnp.ndarray, floor: float = 1e-6) -> jnp.ndarray:
    """``num / den`` with |den| floored at ``floor`` (sign kept).

    Used where a speed divides: airspeed in the damping terms, cos(theta) in
    the Euler kinematics. The floor is far below any flyable value.
    """
    sign = jnp.where(den < 0, -1.0, 1.0)
    size = jnp.abs(den)
    return num / (sign * jnp.where(size < floor, floor, size))


def clamp(x: jnp.ndarray, lower, upper) -> jnp.ndarray:
    """``x`` limited to [lower, upper]: the values of ``jnp.clip``.

    The derivative is a selection (1 inside, 0 outside the limits, the
    inside's at a limit) where ``jnp.clip``'s splits ties between the
    operands with a division per bound: in a rollout's reverse pass each of
    those is a separate XLA kernel at small batch. NaN passes through.
    """
    return jnp.where(x < lower, lower, jnp.where(x > upper, upper, x))


def _barrier(stacked: jnp.ndarray) -> jnp.ndarray:
    """``stacked`` (n rows) through a product with the n x n identity, rows contiguous.

    HIGHEST precision: at DEFAULT a GPU may run a float32 product in TF32,
    rounding every value to about three digits.
    """
    n = stacked.shape[0]
    return jnp.matmul(jnp.eye(n, dtype=stacked.dtype), stacked.reshape(n, -1), precision=lax.Precision.HIGHEST)


def materialize(*xs: jnp.ndarray) -> tuple[jnp.ndarray, ...]:
    """The same values, computed once and stored (a fusion barrier for XLA).

    XLA's fusion pass copies an elementwise producer into every fusion that
    consumes it. For a sine that feeds the table gathers and the equations of
    motion that means computing it dozens of times per derivative. A matrix
    product is never fused on the CPU, so passing the values through a
    product with the identity makes XLA compute them once.

    Each output element is ``x_i * 1 + sum_j 0 * x_j`` over the same element
    of the other inputs (its column). Finite values come back bit for bit,
    except -0.0, which comes back +0.0 (as do subnormals on the CPU, where
    XLA flushes them in all arithmetic). An inf or NaN input makes every
    other value of its column NaN (``0 * inf``); an inf stays inf if it is its
    column's only non-finite value. Columns are independent: under ``vmap``
    one aircraft's inf leaves the others exact.
    """
    out = _barrier(jnp.stack(xs, axis=0))
    return tuple(out[i].reshape(jnp.shape(x)) for i, x in enumerate(xs))


def sincos_once(*angles: jnp.ndarray) -> tuple[tuple[jnp.ndarray, ...], tuple[jnp.ndarray, ...]]:
    """(sines, cosines) of ``angles`` (rad; arrays of one shape), each computed once behind one
    fusion barrier (:func:`materialize`, whose special values apply).

    The angles are stacked and go through one :func:`jaxflight._fastmath.sincos`, so XLA
    computes them in one kernel, where separate calls, materialized together, take a kernel per
    value. The values are the same.
    """
    n = len(angles)
    s, c = sincos(jnp.stack(angles, axis=0))
    out = _barrier(jnp.concatenate([s, c], axis=0))
    rows = tuple(out[i].reshape(jnp.shape(angles[0])) for i in range(2 * n))
    return rows[:n], rows[n:]
