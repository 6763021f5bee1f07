"""Tests of jaxflight._tables against independent numpy references (tests/helpers.py).

Tolerances: float64 comparisons use ``rtol=1e-12`` with an absolute floor of
``1e-12`` times the table's magnitude (round-off of a handful of operations is
~1e-15 of it); where a tighter statement holds (exact arithmetic on dyadic
grids) equality is asserted.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from helpers import cell_index, interp1, interp2, slope1, weights1, weights2
from jaxflight._tables import Axis, Cell, Table1D, Table2D, stack

EPS = np.finfo(np.float64).eps
DEG = math.pi / 180.0  # written here, not taken from jaxflight.units

# Grids: uniform with exactly representable steps, non-uniform, random.
_rng = np.random.default_rng(20240611)
GRIDS = {
    "uniform_dyadic": tuple(np.arange(-2.0, 2.01, 0.5)),
    "uniform_decimal": tuple(0.1 * i for i in range(11)),
    "nonuniform": (-3.0, -1.0, 0.0, 0.5, 2.0, 7.0),
    "nonuniform_random": tuple(np.sort(_rng.uniform(-50.0, 50.0, 8))),
    "two_points": (1.0, 3.0),
}
# Uniform grids whose breakpoints are not exact multiples of the step in
# floating point (degrees in rad as the F-16 alpha axis, and the engine's
# Mach axis). See test_grad_at_breakpoints_is_right_slope.
INEXACT_UNIFORM_GRIDS = {
    "alpha_deg_in_rad": tuple(d * DEG for d in range(-10, 50, 5)),  # eager and jit: 15 deg; jit also 5, 20, 25
    "mach_0_to_1": (0.0, 0.2, 0.4, 0.6, 0.8, 1.0),  # eager: Mach 0.6
    "integer_step_103": (0.0, 103.0, 206.0, 309.0),  # jit (x / 103 compiled as x * (1/103)): 103, 206
}


def _values(n: int, *trailing: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(scale=10.0, size=(n,) + trailing)


def _monotone_values(n: int, seed: int = 0) -> np.ndarray:
    """Strictly increasing values: every cell has a non-zero slope."""
    return np.cumsum(np.random.default_rng(seed).uniform(0.5, 3.0, n))


def _points(bp, count: int = 40, seed: int = 1) -> np.ndarray:
    """Random points inside and up to half a span outside the grid, plus the
    breakpoints themselves."""
    lo, hi = bp[0], bp[-1]
    span = hi - lo
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(lo - 0.5 * span, hi + 0.5 * span, count), np.asarray(bp)])


def _off_breakpoints(bp, count: int = 30, seed: int = 2, margin: float = 1e-3) -> np.ndarray:
    """Random points at least ``margin`` * span away from every breakpoint."""
    bp = np.asarray(bp)
    span = bp[-1] - bp[0]
    x = np.random.default_rng(seed).uniform(bp[0] - 0.5 * span, bp[-1] + 0.5 * span, 4 * count)
    far = np.min(np.abs(x[:, None] - bp[None, :]), axis=1) > margin * span
    return x[far][:count]


def _close(actual, expected, scale: float) -> None:
    np.testing.assert_allclose(np.asarray(actual), expected, rtol=1e-12, atol=1e-12 * scale)


# Jitted wrappers (the table is a traced argument; its static axes key the
# compilation cache), so that checking many points costs one compile each.
_look = jax.jit(lambda t, *x: t(*x))
_grad1 = jax.jit(lambda t, x: jax.grad(t)(x))
_grad2 = jax.jit(lambda t, a, b: jax.grad(t, argnums=(0, 1))(a, b))
_cell = jax.jit(lambda t, x: t.axis.cell(x))
_grad_values = jax.jit(lambda t, *x: jax.grad(lambda tt: tt(*x))(t).values)


def _grid_params(grids):
    return [pytest.param(bp, id=name) for name, bp in grids.items()]


ALL_GRIDS = _grid_params({**GRIDS, **INEXACT_UNIFORM_GRIDS})


# --------------------------------------------------------------------- values


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_1d_lookup_matches_numpy_interpolation(bp):
    y = _values(len(bp))
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    for x in _points(bp):
        _close(_look(table, jnp.float64(x)), interp1(bp, y, x), np.max(np.abs(y)))
    for x in _points(bp, count=3, seed=9):  # and without jit
        _close(table(jnp.float64(x)), interp1(bp, y, x), np.max(np.abs(y)))


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_1d_lookup_with_trailing_columns(bp):
    y = _values(len(bp), 4, seed=3)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    for x in _points(bp, count=15):
        out = _look(table, jnp.float64(x))
        assert out.shape == (4,)
        _close(out, interp1(bp, y, x), np.max(np.abs(y)))


def test_1d_lookup_far_outside_extrapolates_end_segments():
    bp = GRIDS["nonuniform"]
    y = _values(len(bp))
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    for x in (-1000.0, -3.5, 7.25, 1000.0):
        end = (0, 1) if x < bp[0] else (-2, -1)
        line = y[end[0]] + (x - bp[end[0]]) * (y[end[1]] - y[end[0]]) / (bp[end[1]] - bp[end[0]])
        _close(_look(table, jnp.float64(x)), line, np.max(np.abs(y)) * abs(x))


ROW_GRIDS = [GRIDS["nonuniform"], GRIDS["uniform_dyadic"], INEXACT_UNIFORM_GRIDS["alpha_deg_in_rad"]]
COL_GRIDS = [GRIDS["uniform_dyadic"], GRIDS["nonuniform_random"], INEXACT_UNIFORM_GRIDS["mach_0_to_1"]]


def _points2(rows, cols, count: int = 30, seed: int = 4):
    a = _points(rows, count, seed)
    b = _points(cols, count, seed + 1)
    m = min(a.size, b.size)
    pairs = list(zip(a[:m], b[:m]))
    pairs += [(ra, cb) for ra in rows[::2] for cb in cols[::2]]  # on breakpoints of both axes
    return pairs


@pytest.mark.parametrize("rows, cols", list(zip(ROW_GRIDS, COL_GRIDS)), ids=["nonuni_x_uni", "uni_x_rand", "deg_x_mach"])
def test_2d_lookup_matches_numpy_bilinear(rows, cols):
    v = np.random.default_rng(5).normal(scale=10.0, size=(len(rows), len(cols)))
    table = Table2D(values=jnp.asarray(v), row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    for a, b in _points2(rows, cols):
        _close(_look(table, jnp.float64(a), jnp.float64(b)), interp2(rows, cols, v, a, b), np.max(np.abs(v)))
    a, b = _points2(rows, cols)[0]  # and without jit
    _close(table(jnp.float64(a), jnp.float64(b)), interp2(rows, cols, v, a, b), np.max(np.abs(v)))


def test_2d_lookup_with_trailing_dims_and_stack():
    rows, cols = GRIDS["nonuniform"], GRIDS["uniform_dyadic"]
    ra, ca = Axis(rows, "r"), Axis(cols, "c")
    rng = np.random.default_rng(6)
    vs = [rng.normal(scale=10.0, size=(len(rows), len(cols))) for _ in range(3)]
    stacked = stack(*(Table2D(values=jnp.asarray(v), row_axis=ra, col_axis=ca) for v in vs))
    assert stacked.values.shape == (len(rows), len(cols), 3)
    assert (stacked.row_axis, stacked.col_axis) == (ra, ca)
    trailing = rng.normal(size=(len(rows), len(cols), 2, 3))
    t4 = Table2D(values=jnp.asarray(trailing), row_axis=ra, col_axis=ca)
    for a, b in _points2(rows, cols, count=15):
        out = _look(stacked, jnp.float64(a), jnp.float64(b))
        assert out.shape == (3,)
        want = np.array([interp2(rows, cols, v, a, b) for v in vs])
        _close(out, want, 10.0 * max(np.max(np.abs(v)) for v in vs))
        out4 = _look(t4, jnp.float64(a), jnp.float64(b))
        assert out4.shape == (2, 3)
        _close(out4, interp2(rows, cols, trailing, a, b), 10.0 * np.max(np.abs(trailing)))


def test_columns_at_are_the_columns_of_the_lookup_and_their_gradients():
    """``columns_at`` (one array per stacked table or trailing column) gives the
    numpy bilinear/linear values of each column, and the same input gradients
    (reverse and forward mode) as the stacked lookup's columns."""
    rows, cols = GRIDS["nonuniform"], INEXACT_UNIFORM_GRIDS["mach_0_to_1"]
    ra, ca = Axis(rows, "r"), Axis(cols, "c")
    rng = np.random.default_rng(16)
    vs = [rng.normal(scale=10.0, size=(len(rows), len(cols))) for _ in range(3)]
    stacked = stack(*(Table2D(values=jnp.asarray(v), row_axis=ra, col_axis=ca) for v in vs))
    y = _values(len(rows), 4, seed=17)
    t1 = Table1D(values=jnp.asarray(y), axis=ra)

    def by_columns2(a, b):
        return jnp.stack(stacked.columns_at(ra.cell(a), ca.cell(b)))

    def by_lookup2(a, b):
        return stacked.at(ra.cell(a), ca.cell(b))

    def by_columns1(a):
        return jnp.stack(t1.columns_at(ra.cell(a)))

    for a, b in _points2(rows, cols, count=12):
        a, b = jnp.float64(a), jnp.float64(b)
        out = jax.jit(by_columns2)(a, b)
        _close(out, np.array([interp2(rows, cols, v, float(a), float(b)) for v in vs]), 10.0 * max(np.max(np.abs(v)) for v in vs))
        _close(jax.jit(by_columns1)(a), interp1(rows, y, float(a)), np.max(np.abs(y)))
        for argnums in (0, 1):
            np.testing.assert_allclose(jax.jacrev(by_columns2, argnums)(a, b), jax.jacrev(by_lookup2, argnums)(a, b), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(jax.jacfwd(by_columns2, argnums)(a, b), jax.jacrev(by_lookup2, argnums)(a, b), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(jax.jacrev(by_columns1)(a), jax.jacrev(lambda x: t1(x))(a), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("bp", _grid_params(GRIDS))
def test_cell_index_and_offset(bp):
    axis = Axis(bp, "x")
    for x in _off_breakpoints(bp):
        c = axis.cell(jnp.float64(x))
        assert isinstance(c, Cell)
        assert c.index.dtype == jnp.int32
        k = cell_index(bp, x)
        assert int(c.index) == k
        _close(c.offset, (x - bp[k]) / (bp[k + 1] - bp[k]), 1.0)


def test_integer_input_is_promoted_to_float():
    bp = GRIDS["uniform_dyadic"]
    y = _values(len(bp))
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    out = table(jnp.asarray(1, dtype=jnp.int32))
    assert jnp.issubdtype(out.dtype, jnp.floating)
    _close(out, interp1(bp, y, 1.0), np.max(np.abs(y)))


def test_jit_matches_expected():
    bp = GRIDS["nonuniform_random"]
    y = _values(len(bp))
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    f = jax.jit(lambda t, x: t(x))
    for x in _points(bp, count=10):
        _close(f(table, jnp.float64(x)), interp1(bp, y, x), np.max(np.abs(y)))


# ------------------------------------------------------------------ gradients


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_grad_between_breakpoints_is_cell_slope(bp):
    y = _values(len(bp), seed=7)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    for x in _off_breakpoints(bp):
        _close(_grad1(table, jnp.float64(x)), slope1(bp, y, x), np.max(np.abs(y)) / np.min(np.diff(bp)))
    x = _off_breakpoints(bp)[0]  # and without jit
    _close(jax.grad(table)(jnp.float64(x)), slope1(bp, y, x), np.max(np.abs(y)) / np.min(np.diff(bp)))


@pytest.mark.parametrize(
    "bp",
    _grid_params(GRIDS)
    + [pytest.param(bp, id=name) for name, bp in INEXACT_UNIFORM_GRIDS.items()],
)
def test_grad_at_breakpoints_is_right_slope(bp):
    """At breakpoint i the gradient is the slope of cell [x_i, x_{i+1}]; at the
    last breakpoint the last cell's. With strictly increasing values it is
    never zero (unlike the Fortran neighbour rule)."""
    y = _monotone_values(len(bp), seed=8)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    scale = np.max(np.abs(y)) / np.min(np.diff(bp))
    for i, x in enumerate(bp):
        k = min(i, len(bp) - 2)
        want = (y[k + 1] - y[k]) / (bp[k + 1] - bp[k])
        for got in (float(_grad1(table, jnp.float64(x))), float(jax.grad(table)(jnp.float64(x)))):  # jit, eager
            assert got != 0.0
            _close(got, want, scale)


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_grad_outside_grid_is_end_slope(bp):
    y = _values(len(bp), seed=9)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    g = lambda x: _grad1(table, x)  # noqa: E731
    span = bp[-1] - bp[0]
    low = (y[1] - y[0]) / (bp[1] - bp[0])
    high = (y[-1] - y[-2]) / (bp[-1] - bp[-2])
    scale = np.max(np.abs(y)) / np.min(np.diff(bp))
    for frac in (1e-3, 0.3, 5.0):
        _close(g(jnp.float64(bp[0] - frac * span)), low, scale)
        _close(g(jnp.float64(bp[-1] + frac * span)), high, scale)


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_grad_matches_central_differences(bp):
    """Away from breakpoints the lookup is linear over +-step, so a central
    difference is exact up to round-off: |error| <= ~2 eps max|y| / step."""
    y = _values(len(bp), seed=10)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    span = bp[-1] - bp[0]
    step = 1e-4 * span
    for x in _off_breakpoints(bp, margin=2e-4):
        fd = (float(_look(table, jnp.float64(x + step))) - float(_look(table, jnp.float64(x - step)))) / (2 * step)
        bound = 8 * EPS * np.max(np.abs(y)) * (1 + abs(x - bp[0]) / span) / step
        assert abs(float(_grad1(table, jnp.float64(x))) - fd) <= bound


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_grad_wrt_values_is_interpolation_weights(bp):
    table = Table1D(values=jnp.asarray(_values(len(bp), seed=11)), axis=Axis(bp, "x"))
    for x in _points(bp, count=15):
        # at a breakpoint the right-hand and left-hand cells give the same weights
        _close(_grad_values(table, jnp.float64(x)), weights1(bp, x), 1.0 + abs(x - bp[0]) / (bp[-1] - bp[0]))


def test_jacobian_with_trailing_columns():
    bp = GRIDS["nonuniform"]
    axis = Axis(bp, "x")
    y = _values(len(bp), 3, seed=12)
    table = Table1D(values=jnp.asarray(y), axis=axis)
    scale = np.max(np.abs(y)) / np.min(np.diff(bp))
    jac_x = jax.jit(lambda t, x: jax.jacrev(t)(x))
    jac_v = jax.jit(lambda t, x: jax.jacrev(lambda tt: tt(x))(t).values)
    for x in list(_off_breakpoints(bp, count=5)) + list(bp):
        _close(jac_x(table, jnp.float64(x)), slope1(bp, y, x), scale)
        jv = jac_v(table, jnp.float64(x))
        assert jv.shape == (3, len(bp), 3)
        want = np.einsum("n,ij->inj", weights1(bp, x), np.eye(3))
        _close(jv, want, 1.0)


def _slopes2(rows, cols, v, a, b):
    per_row = interp1(cols, v.T, b)  # values along the rows at column coordinate b
    per_col = interp1(rows, v, a)  # values along the columns at row coordinate a
    return slope1(rows, per_row, a), slope1(cols, per_col, b)


@pytest.mark.parametrize("rows, cols", [(GRIDS["nonuniform"], GRIDS["uniform_dyadic"]), (GRIDS["uniform_dyadic"], GRIDS["nonuniform_random"])], ids=["nonuni_x_uni", "uni_x_rand"])
def test_2d_grad_at_and_between_breakpoints(rows, cols):
    v = np.random.default_rng(13).normal(scale=10.0, size=(len(rows), len(cols)))
    table = Table2D(values=jnp.asarray(v), row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    g = lambda a, b: _grad2(table, a, b)  # noqa: E731
    scale = np.max(np.abs(v)) / min(np.min(np.diff(rows)), np.min(np.diff(cols)))
    a_off, b_off = _off_breakpoints(rows, count=6), _off_breakpoints(cols, count=6, seed=3)
    pairs = [(a, b) for a in rows for b in cols]  # both on breakpoints
    pairs += [(a, b) for a in rows for b in b_off[:2]] + [(a, b) for a in a_off[:2] for b in cols]  # one of them
    pairs += list(zip(a_off, b_off))  # neither
    for a, b in pairs:
        da, db = g(jnp.float64(a), jnp.float64(b))
        want_a, want_b = _slopes2(rows, cols, v, a, b)
        _close(da, want_a, scale * 3)
        _close(db, want_b, scale * 3)


def test_2d_grad_at_breakpoints_never_zero():
    rows, cols = GRIDS["nonuniform"], GRIDS["uniform_dyadic"]
    # strictly increasing in both directions: every cell slope is positive
    v = np.add.outer(_monotone_values(len(rows), 1), 2.0 * _monotone_values(len(cols), 2))
    table = Table2D(values=jnp.asarray(v), row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    g = lambda a, b: _grad2(table, a, b)  # noqa: E731
    for a in rows:
        for b in cols:
            da, db = g(jnp.float64(a), jnp.float64(b))
            assert float(da) > 0.0 and float(db) > 0.0


def test_2d_grad_wrt_values_is_bilinear_weights():
    rows, cols = GRIDS["nonuniform_random"], GRIDS["uniform_dyadic"]
    v = jnp.asarray(np.random.default_rng(14).normal(size=(len(rows), len(cols))))
    table = Table2D(values=v, row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    for a, b in _points2(rows, cols, count=10):
        _close(_grad_values(table, jnp.float64(a), jnp.float64(b)), weights2(rows, cols, a, b), 4.0)


# ------------------------------------------------------------- vmap, fwd/rev


def test_vmap_equals_stacked_single_calls():
    bp = GRIDS["nonuniform_random"]
    axis = Axis(bp, "x")
    y = jnp.asarray(_values(len(bp), 2, seed=15))
    table = Table1D(values=y, axis=axis)
    xs = jnp.asarray(_points(bp, count=20))
    batched = jax.jit(jax.vmap(lambda t, x: t(x), in_axes=(None, 0)))(table, xs)
    single = jnp.stack([_look(table, x) for x in xs])
    assert batched.shape == (xs.size, 2)
    np.testing.assert_allclose(batched, single, rtol=1e-14, atol=1e-14 * float(jnp.max(jnp.abs(y))))
    # a batch of tables (values batched, axis shared) at a batch of points
    ys = jnp.stack([y, 2.0 * y + 1.0, -y])
    xs3 = xs[:3]
    out = jax.jit(jax.vmap(lambda v, x: Table1D(values=v, axis=axis)(x)))(ys, xs3)
    for i in range(3):
        _close(out[i], interp1(bp, np.asarray(ys[i]), float(xs3[i])), 3 * float(jnp.max(jnp.abs(y))))


def test_vmap_2d_equals_stacked_single_calls():
    rows, cols = GRIDS["nonuniform"], GRIDS["uniform_dyadic"]
    v = jnp.asarray(np.random.default_rng(16).normal(size=(len(rows), len(cols), 2)))
    table = Table2D(values=v, row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    pts = np.asarray(_points2(rows, cols, count=15))
    a, b = jnp.asarray(pts[:, 0]), jnp.asarray(pts[:, 1])
    batched = jax.jit(jax.vmap(lambda t, p, q: t(p, q), in_axes=(None, 0, 0)))(table, a, b)
    single = jnp.stack([_look(table, ai, bi) for ai, bi in zip(a, b)])
    np.testing.assert_allclose(batched, single, rtol=1e-14, atol=1e-14 * float(jnp.max(jnp.abs(v))))
    grads = jax.jit(jax.vmap(jax.grad(lambda p, q: table(p, q)[0], argnums=(0, 1))))(a, b)
    for i in range(a.size):
        want = _slopes2(rows, cols, np.asarray(v[..., 0]), float(a[i]), float(b[i]))
        _close(grads[0][i], want[0], 100.0)
        _close(grads[1][i], want[1], 100.0)


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_forward_mode_equals_reverse_mode_1d(bp):
    y = _values(len(bp), seed=17)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    fwd = jax.jit(lambda t, x: jax.jacfwd(t)(x))
    for x in _points(bp, count=8):
        x = jnp.float64(x)
        np.testing.assert_allclose(fwd(table, x), _grad1(table, x), rtol=1e-14, atol=0.0)


def test_forward_mode_equals_reverse_mode_2d():
    rows, cols = GRIDS["nonuniform"], GRIDS["uniform_dyadic"]
    v = np.random.default_rng(18).normal(size=(len(rows), len(cols)))
    table = Table2D(values=jnp.asarray(v), row_axis=Axis(rows, "r"), col_axis=Axis(cols, "c"))
    jf = jax.jit(lambda t, a, b: jax.jacfwd(t, argnums=(0, 1))(a, b))
    for a, b in _points2(rows, cols, count=8):
        a, b = jnp.float64(a), jnp.float64(b)
        fwd = jf(table, a, b)
        rev = _grad2(table, a, b)
        for f, r in zip(fwd, rev):
            np.testing.assert_allclose(f, r, rtol=1e-14, atol=0.0)


# ---------------------------------------------------------------------- dtype


@pytest.mark.parametrize("bp", ALL_GRIDS)
def test_float32_in_float32_out_1d(bp):
    y = _values(len(bp), 2, seed=19).astype(np.float32)
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    eps32 = float(np.finfo(np.float32).eps)
    step = np.min(np.diff(bp))
    xs = _points(bp, count=5).astype(np.float32)
    for x in xs:
        x = jnp.float32(x)
        out = _look(table, x)
        assert out.dtype == jnp.float32
        assert _cell(table, x).offset.dtype == jnp.float32
        # float32 accuracy: the offset carries the rounding of x - x_k and of
        # the float32 breakpoints relative to the step; the blend its own.
        ref = interp1(bp, y, float(x))
        f = np.abs(weights1(bp, float(x))).sum()
        delta = 4 * eps32 * (abs(float(x)) + np.max(np.abs(bp))) / step
        bound = delta * np.max(np.abs(np.diff(y, axis=0))) + 4 * eps32 * f * np.max(np.abs(y))
        assert np.all(np.abs(np.asarray(out, dtype=float) - ref) <= bound)
    x = jnp.float32(xs[0])
    assert table(x).dtype == jnp.float32  # without jit too
    g = jax.jit(jax.grad(lambda t, x: t(x)[0], argnums=1))(table, x)
    assert g.dtype == jnp.float32
    assert jax.jit(jax.vmap(lambda t, x: t(x), in_axes=(None, 0)))(table, jnp.stack([x, x])).dtype == jnp.float32


def test_float32_in_float32_out_2d_and_stack():
    rows, cols = GRIDS["nonuniform"], INEXACT_UNIFORM_GRIDS["mach_0_to_1"]
    ra, ca = Axis(rows, "r"), Axis(cols, "c")
    rng = np.random.default_rng(20)
    tables = [Table2D(values=jnp.asarray(rng.normal(size=(len(rows), len(cols))), jnp.float32), row_axis=ra, col_axis=ca) for _ in range(3)]
    st_ = stack(*tables)
    assert st_.values.dtype == jnp.float32
    a, b = jnp.float32(0.3), jnp.float32(1.3)
    assert tables[0](a, b).dtype == jnp.float32
    assert st_(a, b).dtype == jnp.float32
    da, db = jax.grad(lambda p, q: st_(p, q)[1], argnums=(0, 1))(a, b)
    assert da.dtype == jnp.float32 and db.dtype == jnp.float32


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "bp",
    [
        (0.0, 2.0, 1.0),  # unsorted
        (0.0, 1.0, 1.0, 2.0),  # repeated: not strictly increasing
        (3.0, 2.0),  # decreasing
        (1.0,),  # too few
        (),  # none
        (0.0, float("nan"), 2.0),
        (0.0, 1.0, float("inf")),
        (-float("inf"), 0.0),
    ],
    ids=["unsorted", "repeated", "decreasing", "one", "empty", "nan", "inf", "minus_inf"],
)
def test_axis_rejects_bad_breakpoints(bp):
    with pytest.raises(ValueError, match="myaxis"):
        Axis(bp, "myaxis")


def test_axis_rejects_2d_breakpoints():
    with pytest.raises(ValueError):
        Axis(((0.0, 1.0), (2.0, 3.0)), "x")


def test_table1d_check():
    axis = Axis((0.0, 1.0, 2.0), "alpha")
    Table1D(values=jnp.zeros(3), axis=axis).check()
    Table1D(values=jnp.zeros((3, 4)), axis=axis).check()
    for bad in (jnp.zeros(4), jnp.zeros(2), jnp.zeros((4, 2)), jnp.zeros((3, 2, 2)), jnp.zeros(())):
        with pytest.raises(ValueError, match="alpha"):
            Table1D(values=bad, axis=axis).check()
    for value in (np.nan, np.inf):
        with pytest.raises(ValueError, match="alpha.*finite"):
            Table1D(values=jnp.asarray([0.0, value, 1.0]), axis=axis).check()


def test_table2d_check():
    ra, ca = Axis((0.0, 1.0, 2.0), "alpha"), Axis((-1.0, 1.0), "beta")
    Table2D(values=jnp.zeros((3, 2)), row_axis=ra, col_axis=ca).check()
    Table2D(values=jnp.zeros((3, 2, 5)), row_axis=ra, col_axis=ca).check()
    for bad in (jnp.zeros((2, 3)), jnp.zeros((3, 3)), jnp.zeros(3), jnp.zeros((4, 2, 1))):
        with pytest.raises(ValueError, match="alpha.*beta"):
            Table2D(values=bad, row_axis=ra, col_axis=ca).check()
    vals = np.zeros((3, 2))
    vals[1, 1] = np.nan
    with pytest.raises(ValueError, match="alpha.*beta.*finite"):
        Table2D(values=jnp.asarray(vals), row_axis=ra, col_axis=ca).check()


def test_stack_rejects_different_axes():
    ra, ca = Axis((0.0, 1.0, 2.0), "alpha"), Axis((-1.0, 1.0), "beta")
    other_rows = Axis((0.0, 1.0, 3.0), "alpha")
    other_cols = Axis((-1.0, 1.0), "elevator")  # same breakpoints, different axis
    t = Table2D(values=jnp.zeros((3, 2)), row_axis=ra, col_axis=ca)
    with pytest.raises(ValueError):
        stack(t, Table2D(values=jnp.zeros((3, 2)), row_axis=other_rows, col_axis=ca))
    with pytest.raises(ValueError):
        stack(t, Table2D(values=jnp.zeros((3, 2)), row_axis=ra, col_axis=other_cols))
    with pytest.raises(ValueError):
        stack(t, Table2D(values=jnp.zeros((2, 3)), row_axis=ca, col_axis=ra))


# ------------------------------------------------------------------ properties


@st.composite
def _tables(draw):
    n = draw(st.integers(2, 8))
    if draw(st.booleans()):  # uniform grid (the index is computed arithmetically)
        start = draw(st.floats(-100.0, 100.0))
        step = draw(st.floats(0.01, 20.0))
        bp = start + step * np.arange(n)
    else:
        bp = np.sort(np.asarray(draw(st.lists(st.floats(-100.0, 100.0), min_size=n, max_size=n, unique=True))))
        assume(np.min(np.diff(bp)) > 1e-3 * (bp[-1] - bp[0]))
    vals = st.lists(st.floats(-1e3, 1e3, allow_subnormal=False), min_size=n, max_size=n)
    y1, y2 = np.asarray(draw(vals)), np.asarray(draw(vals))  # (XLA flushes subnormals: none drawn)
    return tuple(float(b) for b in bp), y1, y2


_coef = st.floats(-10.0, 10.0, allow_subnormal=False)


@given(_tables(), _coef, _coef, st.floats(-0.5, 1.5))
def test_lookup_is_linear_in_values(tab, a, b, u):
    bp, y1, y2 = tab
    axis = Axis(bp, "x")
    x = jnp.float64(bp[0] + u * (bp[-1] - bp[0]))
    look = lambda y: float(_look(Table1D(values=jnp.asarray(y), axis=axis), x))  # noqa: E731
    lhs = look(a * y1 + b * y2)
    rhs = a * look(y1) + b * look(y2)
    # the cell and offset are the same on both sides; only the combination rounds
    w = np.sum(np.abs(weights1(bp, float(x))))
    # (+ a few smallest normals: XLA on CPU flushes subnormal results to zero)
    bound = 16 * EPS * w * np.max(abs(a) * np.abs(y1) + abs(b) * np.abs(y2)) + 8 * np.finfo(float).tiny
    assert abs(lhs - rhs) <= bound


@given(_tables())
def test_lookup_reproduces_values_at_breakpoints(tab):
    bp, y, _ = tab
    table = Table1D(values=jnp.asarray(y), axis=Axis(bp, "x"))
    # A uniform grid locates x arithmetically, s = (x - x_0) / step: the
    # breakpoints are multiples of the step only up to their own rounding, so
    # s is off by <~ 4 eps (n + max|x_i| / step); the value by that times the
    # cell's value change, plus the rounding of the blend.
    n, step = len(bp), np.min(np.diff(bp))
    delta = 4 * EPS * (n + np.max(np.abs(bp)) / step)
    bound = delta * np.max(np.abs(np.diff(y))) + 2 * EPS * np.max(np.abs(y)) + 4 * np.finfo(float).tiny
    for i, x in enumerate(bp):
        assert abs(float(_look(table, jnp.float64(x))) - y[i]) <= bound


# ---------------------------------------------------------------- natural cubic splines


def _natural_spline(knots, values, x):
    """The natural cubic spline through (knots, values) at x, from its moments M (S'' at the
    knots, zero at both ends) by the textbook tridiagonal system, written here independently."""
    k, y = np.asarray(knots, float), np.asarray(values, float)
    n, h = k.size, np.diff(k)
    a = np.zeros((n, n))
    r = np.zeros(n)
    a[0, 0] = a[-1, -1] = 1.0
    for i in range(1, n - 1):
        a[i, i - 1 : i + 2] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        r[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    m = np.linalg.solve(a, r)
    i = int(np.clip(np.searchsorted(k, x, side="right") - 1, 0, n - 2))
    hi, left, right = h[i], k[i + 1] - x, x - k[i]
    return (m[i] * left**3 + m[i + 1] * right**3) / (6 * hi) + (y[i] - m[i] * hi**2 / 6) * left / hi + (
        y[i + 1] - m[i + 1] * hi**2 / 6
    ) * right / hi


SPLINE_ROWS, SPLINE_COLS = (-10 * DEG, -5 * DEG, 0.0, 5 * DEG, 10 * DEG, 15 * DEG, 20 * DEG), (-0.13, -0.05, 0.0, 0.04, 0.13)


def _spline_table():
    values = np.random.default_rng(5).normal(size=(len(SPLINE_ROWS), len(SPLINE_COLS), 2))
    axes = dict(row_axis=Axis(SPLINE_ROWS, "alpha"), col_axis=Axis(SPLINE_COLS, "beta"))
    return values, Table2D(jnp.asarray(values), interpolation="cubic", **axes), Table2D(jnp.asarray(values), **axes)


@pytest.mark.parametrize("a, b", [(0.01, 0.02), (5 * DEG, 0.0), (-10 * DEG, -0.13), (0.33, 0.1), (17.3 * DEG, -0.09)])
def test_cubic_table_is_the_tensor_product_natural_spline(a, b):
    values, cubic, _ = _spline_table()
    for k in range(values.shape[-1]):
        along_cols = [_natural_spline(SPLINE_COLS, values[i, :, k], b) for i in range(len(SPLINE_ROWS))]
        want = _natural_spline(SPLINE_ROWS, along_cols, a)
        np.testing.assert_allclose(float(cubic(jnp.asarray(a), jnp.asarray(b))[k]), want, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.stack(cubic.columns_at(cubic.row_axis.cell(a), cubic.col_axis.cell(b))), cubic(a, b), rtol=1e-15)


def test_cubic_table_passes_through_the_nodes_and_is_smooth_across_them():
    values, cubic, linear = _spline_table()
    for i, a in enumerate(SPLINE_ROWS):
        for j, b in enumerate(SPLINE_COLS):
            np.testing.assert_allclose(np.asarray(cubic(a, b)), values[i, j], rtol=1e-12, atol=1e-13)
    # the slope in alpha just left and right of an interior breakpoint agrees (bilinear: it jumps)
    slope = jax.grad(lambda x, t: t(x, jnp.asarray(0.01))[0])
    at, e = 5 * DEG, 1e-7
    left, right = slope(jnp.asarray(at - e), cubic), slope(jnp.asarray(at + e), cubic)
    assert abs(float(left - right)) < 1e-4 * max(1.0, abs(float(left)))
    jump = slope(jnp.asarray(at + e), linear) - slope(jnp.asarray(at - e), linear)
    assert abs(float(jump)) > 1e-2


def test_an_unknown_interpolation_is_refused_and_stacks_must_agree():
    values, cubic, linear = _spline_table()
    with pytest.raises(ValueError, match="interpolation"):
        Table2D(jnp.asarray(values), Axis(SPLINE_ROWS), Axis(SPLINE_COLS), interpolation="quadratic").check()
    with pytest.raises(ValueError, match="interpolation"):
        stack(cubic, linear)
    assert stack(cubic, cubic).interpolation == "cubic"


# ---------------------------------------------------------------- rounded kinks ("smooth")


def _smooth_table():
    values = np.random.default_rng(7).normal(size=(len(SPLINE_ROWS), len(SPLINE_COLS), 2))
    axes = dict(row_axis=Axis(SPLINE_ROWS, "alpha"), col_axis=Axis(SPLINE_COLS, "beta"))
    return values, Table2D(jnp.asarray(values), interpolation="smooth", **axes), Table2D(jnp.asarray(values), **axes)


def _half_widths(bp):
    h = np.diff(bp)
    from jaxflight._tables import SMOOTH_WIDTH

    return SMOOTH_WIDTH * np.minimum(h[:-1], h[1:])


def _rounded_1d(bp, y, x):
    """The piecewise-linear interpolant of (bp, y) with each interior kink rounded as documented,
    computed here by numerical convolution: its slope change at x_k spread by the triangular kernel
    of half-width w_k (quadrature of the ramp against the kernel), less (w_k / 6)(1 - (t/w_k)^2)^3."""
    bp, y = np.asarray(bp, float), np.asarray(y, float)
    s = np.diff(y) / np.diff(bp)
    out = y[0] + s[0] * (x - bp[0])
    for k, w in zip(range(1, bp.size - 1), _half_widths(bp)):
        t = x - bp[k]
        # Gauss-Legendre on the pieces between the integrand's kinks (-w, 0, t, w): exact there
        cuts = np.unique(np.clip([-w, 0.0, t, w], -w, w))
        nodes, weights = np.polynomial.legendre.leggauss(4)
        ramp = 0.0
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            tau = 0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)
            ramp += 0.5 * (hi - lo) * np.sum(weights * np.maximum(t - tau, 0.0) * (w - np.abs(tau)) / w**2)
        bump = (w / 6.0) * (1.0 - (t / w) ** 2) ** 3 if abs(t) < w else 0.0
        out += (s[k] - s[k - 1]) * (ramp - bump)
    return out


def test_smooth_table_is_the_bilinear_one_away_from_its_breakpoints_and_at_its_nodes():
    values, smooth, linear = _smooth_table()
    wa, wb = _half_widths(np.array(SPLINE_ROWS)), _half_widths(np.array(SPLINE_COLS))
    rng = np.random.default_rng(3)
    checked = 0
    for a, b in zip(rng.uniform(-12 * DEG, 22 * DEG, 400), rng.uniform(-0.15, 0.15, 400)):
        if np.any(np.abs(a - np.array(SPLINE_ROWS[1:-1])) < wa) or np.any(np.abs(b - np.array(SPLINE_COLS[1:-1])) < wb):
            continue
        checked += 1
        want = [interp2(SPLINE_ROWS, SPLINE_COLS, values[:, :, k], a, b) for k in range(2)]
        np.testing.assert_allclose(np.asarray(smooth(jnp.asarray(a), jnp.asarray(b))), want, rtol=1e-12, atol=1e-12)
    assert checked > 100
    for i, a in enumerate(SPLINE_ROWS):
        for j, b in enumerate(SPLINE_COLS):
            np.testing.assert_allclose(np.asarray(smooth(a, b)), values[i, j], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("j", [0, 2, 4])
def test_smooth_table_rounds_each_kink_as_documented_and_stays_near_the_bilinear_surface(j):
    values, smooth, linear = _smooth_table()
    bp = np.array(SPLINE_ROWS)
    y = values[:, j, 0]
    slope_change = np.abs(np.diff(np.diff(y) / np.diff(bp)))
    for k, w in zip(range(1, bp.size - 1), _half_widths(bp)):
        for t in np.linspace(-1.2 * w, 1.2 * w, 13):
            x = bp[k] + t
            got = float(smooth(jnp.asarray(x), jnp.asarray(SPLINE_COLS[j]))[0])
            np.testing.assert_allclose(got, _rounded_1d(bp, y, x), rtol=0, atol=1e-9)
            bilinear = float(np.interp(x, bp, y))
            assert abs(got - bilinear) <= 0.0685 * w * slope_change[k - 1] + 1e-12


def test_smooth_table_is_twice_continuously_differentiable():
    _, smooth, _ = _smooth_table()
    b = jnp.asarray(0.02)
    d1 = jax.grad(lambda x: smooth(x, b)[0])
    d2 = jax.grad(d1)
    w = _half_widths(np.array(SPLINE_ROWS))[1]
    e = 1e-10  # the second derivative changes by e / w^2 times the slope change over e: below the tolerance
    for at in (5 * DEG, 5 * DEG - w, 5 * DEG + w):  # a breakpoint and the ends of its rounding
        for derivative in (d1, d2):
            left, right = float(derivative(jnp.asarray(at - e))), float(derivative(jnp.asarray(at + e)))
            assert abs(left - right) < 1e-4 * max(1.0, abs(left)), (at, left, right)
    # and the second derivative is finite everywhere in the band (no kink left)
    xs = jnp.linspace(5 * DEG - w, 5 * DEG + w, 50)
    assert np.all(np.isfinite(np.asarray(jax.vmap(d2)(xs))))
    values, smooth_, _ = _smooth_table()
    assert stack(smooth_, smooth_).interpolation == "smooth"
    np.testing.assert_allclose(np.stack(smooth_.columns_at(smooth_.row_axis.cell(0.03), smooth_.col_axis.cell(-0.02))),
                               smooth_(0.03, -0.02), rtol=1e-15)  # fmt: skip
