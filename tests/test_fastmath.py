"""The arithmetic-only sin, cos and atan2 against NumPy's library functions."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import _fastmath as fm


def _ulps(got, want, dtype):
    got = np.asarray(got, np.float64)
    spacing = np.spacing(np.abs(want).astype(dtype)).astype(np.float64)
    return np.abs(got - want) / np.maximum(spacing, np.finfo(dtype).tiny)


@pytest.mark.parametrize("dtype, bound", [(np.float64, 2.5), (np.float32, 2.0)])
def test_sincos_within_a_few_ulp(dtype, bound):
    x = np.concatenate([np.linspace(-50.0, 50.0, 200_001), np.linspace(-1e-3, 1e-3, 2001), [0.0, np.pi / 2, -np.pi, 1e4]])
    x = x.astype(dtype)
    s, c = jax.jit(fm.sincos)(jnp.asarray(x))
    assert s.dtype == dtype and c.dtype == dtype
    ref = x.astype(np.float64)
    # error relative to the ulp of the result, or absolute near the zeros of sin/cos
    scale = np.finfo(dtype).eps
    assert np.max(np.minimum(_ulps(s, np.sin(ref), dtype), np.abs(np.asarray(s, np.float64) - np.sin(ref)) / scale)) <= bound
    assert np.max(np.minimum(_ulps(c, np.cos(ref), dtype), np.abs(np.asarray(c, np.float64) - np.cos(ref)) / scale)) <= bound


@pytest.mark.parametrize("dtype, bound", [(np.float64, 4.0), (np.float32, 4.0)])
def test_atan2_within_a_few_ulp_in_every_quadrant(dtype, bound):
    rng = np.random.default_rng(1)
    y = np.concatenate([rng.normal(size=200_000), rng.normal(size=1000) * 1e-6, [0.0, 1.0, -1.0, 1.0, 0.0]]).astype(dtype)
    x = np.concatenate([rng.normal(size=200_000), rng.normal(size=1000), [1.0, 0.0, 0.0, 1.0, -1.0]]).astype(dtype)
    got = jax.jit(fm.atan2)(jnp.asarray(y), jnp.asarray(x))
    want = np.arctan2(y.astype(np.float64), x.astype(np.float64))
    assert np.max(np.minimum(_ulps(got, want, dtype), np.abs(np.asarray(got, np.float64) - want) / np.finfo(dtype).eps)) <= bound
    assert float(fm.atan2(jnp.zeros(()), jnp.zeros(()))) == 0.0  # the origin: 0, like safe_arctan2


def test_gradients_are_the_analytic_ones():
    x = jnp.linspace(-7.0, 7.0, 101)
    ds = jax.vmap(jax.grad(lambda v: fm.sincos(v)[0]))(x)
    dc = jax.vmap(jax.grad(lambda v: fm.sincos(v)[1]))(x)
    np.testing.assert_allclose(ds, np.cos(np.asarray(x)), atol=3e-16)
    np.testing.assert_allclose(dc, -np.sin(np.asarray(x)), atol=3e-16)
    y, xx = jnp.asarray([0.3, -2.0, 1e-3]), jnp.asarray([-1.0, 0.5, 2.0])
    gy, gx = jax.vmap(jax.grad(fm.atan2, argnums=(0, 1)))(y, xx)
    r2 = np.asarray(y) ** 2 + np.asarray(xx) ** 2
    np.testing.assert_allclose(gy, np.asarray(xx) / r2, rtol=1e-14)
    np.testing.assert_allclose(gx, -np.asarray(y) / r2, rtol=1e-14)
    assert float(jax.grad(fm.atan2)(jnp.zeros(()), jnp.zeros(()))) == 0.0


def test_clamp_is_clip_with_a_selecting_derivative():
    """``_numerics.clamp``: the values of ``np.clip``; derivative 1 inside the
    limits (and at them), 0 beyond; NaN passes through."""
    from jaxflight._numerics import clamp

    x = np.array([-3.0, -2.0, -1.999, 0.0, 0.5, 1.0, 1.001, 4.0])
    lo, hi = -2.0, 1.0
    np.testing.assert_array_equal(np.asarray(clamp(jnp.asarray(x), lo, hi)), np.clip(x, lo, hi))
    grad = jax.vmap(jax.grad(lambda v: clamp(v, lo, hi)))(jnp.asarray(x))
    np.testing.assert_array_equal(np.asarray(grad), [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
    assert np.isnan(float(clamp(jnp.float64(np.nan), lo, hi)))


def test_sincos_once_and_materialize_keep_the_values_and_gradients():
    """``_numerics.sincos_once``: for each angle the sine and cosine against NumPy's (the
    few-ulp bound of the test above), on a batch under ``vmap`` and ``jit``, with the analytic
    gradients (cos, -sin, each angle's own only); ``materialize`` hands back its inputs."""
    from jaxflight._numerics import materialize, sincos_once

    rng = np.random.default_rng(7)
    angles = rng.uniform(-4.0, 4.0, size=(5, 64))
    sines, cosines = jax.jit(jax.vmap(lambda *a: sincos_once(*a)))(*(jnp.asarray(a) for a in angles))
    for k in range(5):
        assert _ulps(sines[k], np.sin(angles[k]), np.float64).max() <= 2.5
        assert _ulps(cosines[k], np.cos(angles[k]), np.float64).max() <= 2.5

    def weighted(a):  # sum_k w_k sin(a_k) + v_k cos(a_k)
        s, c = sincos_once(*a)
        return sum((k + 1.0) * s[k] - (k + 0.5) * c[k] for k in range(5))

    point = jnp.asarray(angles[:, 3])
    grad = jax.grad(weighted)(point)
    k = np.arange(5)
    np.testing.assert_allclose(grad, (k + 1.0) * np.cos(angles[:, 3]) + (k + 0.5) * np.sin(angles[:, 3]), rtol=1e-13)
    x = [jnp.asarray(a) for a in angles[:3]]
    for got, want in zip(materialize(*x), x):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
