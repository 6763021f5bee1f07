"""Sine, cosine and arctangent from arithmetic only, so XLA vectorises them.

Why: on the CPU, XLA lowers ``sin``, ``cos``, ``atan2`` and ``asin`` to
scalar library calls, many times the cost of a multiply per element (figures in
``benchmarks/README.md``). Written as polynomials and divisions, the same
functions vectorise (SIMD) with the rest of the step. ``tests/test_interface.py``
holds every model step to none of the library calls.

Accuracy (checked in ``tests/test_fastmath.py`` against NumPy):

* :func:`sincos`: Cody-Waite reduction by pi/2 (pi/2 split in three parts),
  then the Taylor series of sin and cos on |r| <= pi/4, truncated where the
  next term is below 1e-19 (float64: through r^17 / r^18) or 2e-9 (float32:
  r^9 / r^10). Within a few ulp for |x| up to about 1e5 rad; the angles of a
  flight state stay far below that.
* :func:`atan2`: the ratio min/max in [0, 1], halved by
  atan(a) = 2 atan(a / (1 + sqrt(1 + a^2))) to |a| <= tan(pi/8), then the
  Taylor series of atan (float64: 22 terms, float32: 10; divisions break
  XLA's fusions, multiplications do not), and the octant restored. Within a
  few ulp of pi.

Gradients are defined analytically (``custom_jvp``): d sin = cos dx,
d cos = -sin dx, d atan2(y, x) = (x dy - y dx) / (x^2 + y^2), from the
computed values, so no further transcendental is evaluated for them.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np

# pi to 60 digits (a fact), for the exact split of pi/2
_PI = "3.14159265358979323846264338327950288419716939937510582097494459"


def _split_half_pi(dtype, bits: int) -> tuple[float, float, float]:
    """pi/2 = c1 + c2 + c3 with c1, c2 holding ``bits`` significant bits each,
    so that k * c1 and k * c2 are exact for |k| < 2^(mantissa - bits)."""
    getcontext().prec = 80
    rest = Fraction(Decimal(_PI)) / 2
    parts = []
    for _ in range(2):
        exponent = math.floor(math.log2(float(rest)))
        scale = Fraction(2) ** (exponent - bits + 1)
        head = Fraction(math.floor(rest / scale)) * scale
        parts.append(float(head))
        rest -= head
    parts.append(float(np.asarray(float(rest), dtype)))
    return tuple(float(np.asarray(p, dtype)) for p in parts)


_HALF_PI = {
    np.dtype(np.float64): _split_half_pi(np.float64, 33),
    np.dtype(np.float32): _split_half_pi(np.float32, 12),
}
_SIN_TERMS = {np.dtype(np.float64): 8, np.dtype(np.float32): 4}  # powers r^3 .. r^(2n+1)
_COS_TERMS = {np.dtype(np.float64): 9, np.dtype(np.float32): 5}  # powers r^2 .. r^(2n)
_ATAN_TERMS = {np.dtype(np.float64): 22, np.dtype(np.float32): 10}  # powers a^1 .. a^(2n-1)


def _dtype(x) -> np.dtype:
    dt = np.dtype(x.dtype)
    return dt if dt in _HALF_PI else np.dtype(np.float64)


def _horner(s, coefficients):
    acc = jnp.full_like(s, coefficients[-1])
    for c in reversed(coefficients[:-1]):
        acc = acc * s + c
    return acc


def _sincos(x):
    dt = _dtype(x)
    c1, c2, c3 = _HALF_PI[dt]
    k = jnp.round(x * (2.0 / math.pi))
    r = ((x - k * c1) - k * c2) - k * c3
    s = r * r
    sin_c = [(-1) ** n / math.factorial(2 * n + 1) for n in range(1, _SIN_TERMS[dt] + 1)]
    cos_c = [(-1) ** n / math.factorial(2 * n) for n in range(2, _COS_TERMS[dt] + 1)]
    sin_r = r + r * s * _horner(s, sin_c)
    cos_r = 1.0 - 0.5 * s + s * s * _horner(s, cos_c)
    q = k.astype(jnp.int32) & 3
    sin_x = jnp.where(q == 0, sin_r, jnp.where(q == 1, cos_r, jnp.where(q == 2, -sin_r, -cos_r)))
    cos_x = jnp.where(q == 0, cos_r, jnp.where(q == 1, -sin_r, jnp.where(q == 2, -cos_r, sin_r)))
    return sin_x, cos_x


@jax.custom_jvp
def sincos(x):
    """(sin x, cos x) for a floating array ``x`` (rad), vectorisable."""
    return _sincos(x)


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos(x)
    return (s, c), (c * dx, -s * dx)


def _atan_unit(a):
    """atan(a) for a in [0, 1]."""
    dt = _dtype(a)
    a = a / (1.0 + jnp.sqrt(1.0 + a * a))  # atan(a) = 2 atan(a / (1 + sqrt(1 + a^2))): [0, 1] -> [0, tan(pi/8)]
    s = a * a
    coefficients = [(-1) ** n / (2 * n + 1) for n in range(1, _ATAN_TERMS[dt])]
    return 2.0 * (a + a * s * _horner(s, coefficients))


def _atan2(y, x):
    ax, ay = jnp.abs(x), jnp.abs(y)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    ratio = jnp.where(big > 0, small / jnp.where(big > 0, big, 1.0), 0.0)
    r = _atan_unit(ratio)
    r = jnp.where(ay > ax, math.pi / 2 - r, r)
    r = jnp.where(x < 0, math.pi - r, r)
    return jnp.where(y < 0, -r, r)  # atan2(+-0, x) = +-0 or +-pi as for y's sign bit aside


@jax.custom_jvp
def atan2(y, x):
    """atan2(y, x) (rad, in [-pi, pi]) for floating arrays of one shape; 0 at (0, 0)."""
    return _atan2(y, x)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    sq = x * x + y * y
    safe = jnp.where(sq > 0, sq, 1.0)
    return _atan2(y, x), jnp.where(sq > 0, (x * dy - y * dx) / safe, 0.0)
