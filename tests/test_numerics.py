"""The fusion barrier (``_numerics.materialize``, ``sincos_once``): its precision and special values."""

from __future__ import annotations

import contextlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight._fastmath import sincos
from jaxflight._numerics import materialize, sincos_once

UINT = {np.float32: np.uint32, np.float64: np.uint64}


def _bits(a, dtype):
    return np.asarray(a).astype(dtype).view(UINT[dtype])


@pytest.mark.parametrize("fn", [materialize, sincos_once], ids=["materialize", "sincos_once"])
@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_barrier_is_one_highest_precision_product(fn, dtype):
    """Every barrier lowers to one ``dot_general`` at HIGHEST precision (not DEFAULT, which a GPU
    may run in TF32), also when a caller lowers the default matmul precision, and is still a
    product (no ``optimization_barrier``)."""
    x = jnp.linspace(-1.0, 1.0, 7, dtype=dtype)
    for context in (contextlib.nullcontext(), jax.default_matmul_precision("float32"), jax.default_matmul_precision("bfloat16")):
        with context:
            text = jax.jit(lambda a: fn(a, 2.0 * a, a + 1.0)).lower(x).as_text()
        dots = [line for line in text.splitlines() if "stablehlo.dot_general" in line]
        assert len(dots) == 1, dots
        assert re.search(r"precision = \[HIGHEST, HIGHEST\]", dots[0]), dots[0]
        assert "optimization_barrier" not in text


def _finite_values(dtype, rng, size):
    """Normal numbers of both signs over the whole exponent range, and signed zeros' neighbours."""
    info = np.finfo(dtype)
    exponents = rng.uniform(np.log2(info.tiny), np.log2(info.max) - 1, size=size)
    signs = rng.choice([-1.0, 1.0], size=size)
    values = (signs * np.exp2(exponents) * rng.uniform(1.0, 2.0, size=size)).astype(dtype)
    values[:4] = [info.max, -info.max, info.tiny, -info.tiny]
    return values


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_finite_values_come_back_bit_for_bit_under_jit_and_vmap(dtype):
    rng = np.random.default_rng(3)
    xs = [_finite_values(dtype, rng, 257) for _ in range(5)]
    assert all(np.isfinite(x).all() and (x != 0).all() for x in xs)
    outs = {
        "eager": materialize(*map(jnp.asarray, xs)),
        "jit": jax.jit(materialize)(*map(jnp.asarray, xs)),
        "vmap": jax.jit(jax.vmap(materialize))(*map(jnp.asarray, xs)),
        "2-d": jax.jit(materialize)(*(jnp.asarray(x[:256].reshape(16, 16)) for x in xs)),
    }
    for how, out in outs.items():
        for got, want in zip(out, xs):
            assert got.dtype == dtype, how
            np.testing.assert_array_equal(_bits(got, dtype).ravel(), _bits(want, dtype).ravel()[: np.size(got)], err_msg=how)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sincos_once_is_bit_for_bit_the_stacked_sincos(dtype):
    """The barrier adds no rounding to ``sincos_once`` (float32 included): its values are the
    fast sine and cosine's own, per angle, under jit and vmap."""
    rng = np.random.default_rng(4)
    angles = [jnp.asarray(rng.uniform(-6.0, 6.0, size=129).astype(dtype)) for _ in range(4)]
    sines, cosines = jax.jit(jax.vmap(sincos_once))(*angles)
    for k, a in enumerate(angles):
        s, c = jax.jit(sincos)(a)
        np.testing.assert_array_equal(_bits(sines[k], dtype), _bits(s, dtype))
        np.testing.assert_array_equal(_bits(cosines[k], dtype), _bits(c, dtype))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_negative_zero_comes_back_positive(dtype):
    """-0.0 becomes +0.0, whatever the signs of the rest of its column (all negative, where
    a plain sum of the products would stay -0.0, or mixed); +0.0 stays +0.0."""
    a = np.array([-0.0, -0.0, -0.0, 0.0], dtype)
    b = np.array([-1.0, 2.0, -0.0, -3.0], dtype)
    c = np.array([-2.0, -5.0, -0.0, -0.0], dtype)
    for out in (jax.jit(materialize)(a, b, c), jax.jit(jax.vmap(materialize))(a, b, c)):
        got = np.stack([np.asarray(o) for o in out])
        want = np.stack([a, b, c])
        np.testing.assert_array_equal(got, want)  # == ignores the sign of zero
        assert not np.signbit(got[want == 0]).any()
        np.testing.assert_array_equal(np.signbit(got[want != 0]), np.signbit(want[want != 0]))
    (s,), (c0,) = jax.jit(sincos_once)(jnp.asarray(np.array([-0.0, 0.5], dtype)))
    assert float(s[0]) == 0.0 and not np.signbit(np.asarray(s)[0]) and float(c0[0]) == 1.0


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_non_finite_value_spoils_its_column_only(dtype):
    """inf and NaN: the other values of the same element of the other inputs become NaN
    (0 * inf, 0 * NaN); an inf alone in its column stays inf, two become NaN; every other
    column comes back exact."""
    a = np.array([1.5, np.inf, 3.0, -np.inf, 5.0, np.inf], dtype)
    b = np.array([-2.5, 4.0, np.nan, 6.0, 7.0, np.inf], dtype)
    c = np.array([0.25, -1.0, 8.0, 9.0, -3.0, 1.0], dtype)
    nan = np.nan
    want = {
        "a": [1.5, np.inf, nan, -np.inf, 5.0, nan],
        "b": [-2.5, nan, nan, nan, 7.0, nan],
        "c": [0.25, nan, nan, nan, -3.0, nan],
    }
    for how, out in (("jit", jax.jit(materialize)(a, b, c)), ("vmap", jax.jit(jax.vmap(materialize))(a, b, c))):
        for got, name in zip(out, "abc"):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want[name], dtype), err_msg=f"{how} {name}")


def test_under_vmap_one_non_finite_aircraft_leaves_the_others_exact():
    """A batch of aircraft, each materializing its own five values: the aircraft with an inf
    angle gets NaN for all its sines and cosines (one column), the others their exact values."""
    rng = np.random.default_rng(5)
    angles = rng.uniform(-3.0, 3.0, size=(5, 8))
    bad = angles.copy()
    bad[2, 3] = np.inf  # the third angle of aircraft 3
    f = jax.jit(jax.vmap(sincos_once))
    clean = f(*map(jnp.asarray, angles))
    spoilt = f(*map(jnp.asarray, bad))
    for got, ref in zip((*spoilt[0], *spoilt[1]), (*clean[0], *clean[1])):
        got, ref = np.asarray(got), np.asarray(ref)
        assert np.isnan(got[3])
        others = np.arange(8) != 3
        np.testing.assert_array_equal(_bits(got[others], np.float64), _bits(ref[others], np.float64))
