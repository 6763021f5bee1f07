"""``f16.stevens_lewis_xdot``, the book's 13-state interface: transformations, compilation, bad input.

Its values against the book's are in ``tests/test_f16.py`` (the reference derivatives).
"""

from __future__ import annotations

import logging
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import f16

REF = np.load(pathlib.Path(__file__).parent / "data" / "f16_xdot_reference.npz")
PQR = [6, 7, 8]
"""The rows of p, q, r: the only rates the cg position reaches (through the pitching and yawing moments)."""


def _rel_err(out, ref):
    return np.abs(np.asarray(out) - ref) / np.maximum(1.0, np.abs(ref))


def test_works_under_jit_and_vmap():
    states, controls = jnp.asarray(REF["states"]), jnp.asarray(REF["controls"])
    jitted = jax.jit(f16.stevens_lewis_xdot)(states, controls)
    assert _rel_err(jitted, REF["xdot"]).max() <= 1e-6
    mapped = jax.jit(jax.vmap(f16.stevens_lewis_xdot))(states, controls)
    assert mapped.shape == (45, 13)
    assert _rel_err(mapped, REF["xdot"]).max() <= 1e-6
    # xcg mapped too, and the exact inertia terms chosen under jit
    per_cg = jax.vmap(lambda c: f16.stevens_lewis_xdot(states[:3], controls[:3], c))(jnp.asarray([0.3, 0.35]))
    assert _rel_err(per_cg[1], REF["xdot"][:3]).max() <= 1e-6
    exact = jax.jit(lambda x, u: f16.stevens_lewis_xdot(x, u, book_inertia=False))(states, controls)
    assert _rel_err(exact[:, PQR], REF["xdot"][:, PQR]).max() > 1e-6  # the other inertia terms, really


def _central_differences(f, x, h):
    """d f / d x by central differences with per-component steps ``h`` (NumPy, no autodiff)."""
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h[i]
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2.0 * h[i]))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("case", [0, 41])  # a random state; the trimmed AeroBench point
def test_jacfwd_matches_central_differences(case):
    x, u = REF["states"][case], REF["controls"][case]
    jx = np.asarray(jax.jacfwd(f16.stevens_lewis_xdot)(jnp.asarray(x), jnp.asarray(u)))
    fd_x = _central_differences(lambda v: f16.stevens_lewis_xdot(v, u), x, 1e-6 * np.maximum(1.0, np.abs(x)))
    ju = np.asarray(jax.jacfwd(f16.stevens_lewis_xdot, argnums=1)(jnp.asarray(x), jnp.asarray(u)))
    fd_u = _central_differences(lambda v: f16.stevens_lewis_xdot(x, v), u, 1e-6 * np.maximum(1.0, np.abs(u)))
    assert jx.shape == (13, 13) and ju.shape == (13, 4)
    for got, want in ((jx, fd_x), (ju, fd_u)):
        scale = np.maximum(1.0, np.abs(want).max(axis=1, keepdims=True))  # per rate, its own size
        assert (np.abs(got - want) / scale).max() <= 1e-5


def test_the_cg_is_a_traced_argument_and_enters_the_moments_only():
    """The book's moments shift by the force coefficients times (xcg_ref - xcg): the rates are
    affine in xcg, only p, q, r move, and ``jacfwd`` with respect to xcg is that slope."""
    x, u = REF["states"][:4], REF["controls"][:4]
    at = {c: np.asarray(f16.stevens_lewis_xdot(x, u, xcg=c)) for c in (0.25, 0.35, 0.45)}
    others = [i for i in range(13) if i not in PQR]
    np.testing.assert_array_equal(at[0.25][:, others], at[0.35][:, others])
    np.testing.assert_array_equal(at[0.45][:, others], at[0.35][:, others])
    slope = (at[0.45] - at[0.25]) / 0.2
    assert np.abs(slope[:, 7]).min() > 1e-3  # pitch acceleration per unit of xcg: the cg is used
    np.testing.assert_allclose(at[0.35] - at[0.25], at[0.45] - at[0.35], rtol=1e-9, atol=1e-12)
    dxcg = np.asarray(jax.jacfwd(lambda c: f16.stevens_lewis_xdot(x, u, xcg=c))(0.35))
    np.testing.assert_allclose(dxcg, slope, rtol=1e-9, atol=1e-12)


def test_second_call_of_a_shape_and_dtype_does_not_compile(caplog):
    """One program per shape and dtype: a first call with a new shape compiles, later calls with
    other states, controls or cg of that shape and dtype compile nothing (``jax.log_compiles``)."""
    rng = np.random.default_rng(11)
    x = REF["states"][:6].reshape(2, 3, 13)
    u = REF["controls"][:6].reshape(2, 3, 4)

    def compiled(*args, **kwargs):
        caplog.clear()
        with caplog.at_level(logging.WARNING), jax.log_compiles():
            out = jax.block_until_ready(f16.stevens_lewis_xdot(*args, **kwargs))
        return out, [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]

    first, logged = compiled(x, u)
    assert logged, "the first call of a new shape compiles (else this test sees nothing)"
    for args, kwargs in (
        ((x * (1.0 + 0.01 * rng.normal(size=x.shape)), u), {}),
        ((x, u + 0.1), {"xcg": 0.3}),
        ((jnp.asarray(x), jnp.asarray(u)), {"xcg": jnp.asarray(0.4)}),
    ):
        out, logged = compiled(*args, **kwargs)
        assert out.shape == (2, 3, 13)
        assert not logged, logged
    np.testing.assert_array_equal(np.asarray(compiled(x, u)[0]), np.asarray(first))


def test_dtype_follows_the_inputs():
    x32, u32 = REF["states"][:2].astype(np.float32), REF["controls"][:2].astype(np.float32)
    out = f16.stevens_lewis_xdot(x32, u32)
    assert out.dtype == jnp.float32
    assert f16.stevens_lewis_xdot(x32, REF["controls"][:2]).dtype == jnp.float64
    assert f16.stevens_lewis_xdot(REF["states"][0].round().astype(int), np.array([1, 0, 0, 0])).dtype == jnp.float64


@pytest.mark.parametrize(
    "x, u, kwargs, error, match",
    [
        (np.zeros(12), np.zeros(4), {}, ValueError, "13 entries"),
        (np.zeros(13), np.zeros((2, 3)), {}, ValueError, "4 entries"),
        (np.zeros((3, 13)), np.zeros((2, 4)), {}, ValueError, "broadcast"),
        (np.zeros(13), np.zeros(4), {"xcg": [0.3, 0.4]}, ValueError, "xcg must be a scalar"),
        (["a"] * 13, np.zeros(4), {}, TypeError, "x must hold real numbers"),
        (np.zeros(13), np.zeros(4, complex), {}, TypeError, "u must hold real numbers"),
        (np.zeros(13), np.zeros(4), {"xcg": "aft"}, TypeError, "xcg must hold real numbers"),
    ],
)
def test_bad_input_is_named(x, u, kwargs, error, match):
    with pytest.raises(error, match=match):
        f16.stevens_lewis_xdot(x, u, **kwargs)
    if not isinstance(x, list) and x.dtype != object:
        with pytest.raises(error, match=match):  # the same at trace time under jit
            jax.jit(lambda a, b: f16.stevens_lewis_xdot(a, b, **kwargs))(x, u)
