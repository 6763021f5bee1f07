"""Differentiable table lookups (1-D and 2-D): piecewise linear, natural cubic splines, or piecewise linear with rounded kinks.

The Stevens & Lewis tables are interpolated linearly between breakpoints and
extrapolated linearly from the end segments (book, Appendix A; the Fortran
"index trick" is, mathematically, exactly this). A lookup finds the cell with
a clamped floor index ``k`` (0 .. n-2) and the offset ``f = (x - x_k) /
(x_{k+1} - x_k)``, which lies outside [0, 1] beyond the grid (extrapolation),
then reads the cell's corners:

    value = (1 - f) y_k + f y_{k+1}                             (1-D)
    value = sum over the 4 corners of the bilinear weights      (2-D)

One :class:`Cell` per axis serves every table sharing that axis.

Gradients:
  * with respect to the table values: the bilinear weights (exact);
  * with respect to ``x`` between breakpoints: the slope of the cell;
  * at a breakpoint: the slope of the cell to the right (one-sided), or of the
    last cell at the last breakpoint -- never zero, unlike the Fortran
    ``fix(1.1*sign(d))`` neighbour rule, whose index jumps there;
  * outside the grid: the slope of the end segment.

A 2-D table may instead be interpolated by natural cubic splines through the same
nodes (``Table2D(..., interpolation="cubic")``, tensor product, the end cubics
continued outside), or bilinearly with every breakpoint's kink rounded
(``interpolation="smooth"``): both twice continuously differentiable, for optimisers,
whose optima of piecewise-linear tables sit on breakpoints, where no derivative
exists. The splines depart from the bilinear surface between nodes by the tables'
curvature; the rounded surface equals it except within :data:`SMOOTH_WIDTH` of a cell
around each breakpoint.

Why a gather: it is the fastest of the lookup forms ``benchmarks/lookup.py``
measures (hat weights by matrix products or elementwise, one ``dynamic_slice``),
forward and for both gradients; the figures are in ``benchmarks/README.md``.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from jaxflight._pytree import pytree_dataclass, static

INTERPOLATIONS = ("linear", "cubic", "smooth")
"""How a :class:`Table2D` interpolates: bilinearly, by natural cubic splines (tensor product), or
bilinearly with the kinks at its breakpoints rounded (:meth:`Axis.smooth_weights`)."""

SMOOTH_WIDTH = 0.25
"""Half-width of the rounding of ``interpolation="smooth"`` at a breakpoint, as a fraction of the
narrower of the two cells beside it."""


def natural_spline_matrix(knots) -> np.ndarray:
    """The matrix K that maps values at ``knots`` to the second derivatives of their natural
    cubic spline (zero at both ends): ``m = K y``."""
    x = np.asarray(knots, float)
    n = x.size
    h = np.diff(x)
    a = np.zeros((n, n))
    b = np.zeros((n, n))
    a[0, 0] = a[-1, -1] = 1.0
    for i in range(1, n - 1):
        a[i, i - 1], a[i, i], a[i, i + 1] = h[i - 1] / 6.0, (h[i - 1] + h[i]) / 3.0, h[i] / 6.0
    b[1:-1] = slope_changes(x)
    return np.linalg.solve(a, b)


def slope_changes(knots) -> np.ndarray:
    """D (n - 2, n): ``D @ y`` is the change of slope s_k - s_{k-1} of the piecewise-linear
    interpolant of values ``y`` at each interior knot."""
    x = np.asarray(knots, float)
    n, h = x.size, np.diff(x)
    d = np.zeros((max(n - 2, 0), n))
    for k in range(1, n - 1):
        d[k - 1, k - 1], d[k - 1, k], d[k - 1, k + 1] = 1.0 / h[k - 1], -1.0 / h[k - 1] - 1.0 / h[k], 1.0 / h[k]
    return d


def spline_weights(knots, K, x):
    """Weights ``w`` (n,) with ``spline(x) = w @ y`` for the natural cubic spline through values
    ``y`` at ``knots`` (K from :func:`natural_spline_matrix`); the end cubics continue outside."""
    knots = jnp.asarray(knots, x.dtype)
    i = jnp.sum(x >= knots[1:-1])  # the cell, 0 .. n-2 (a compare and a sum: cheaper than searchsorted)
    return _cell_spline_weights(knots, K, i, (x - knots[i]) / (knots[i + 1] - knots[i]))


def _cell_spline_weights(knots, K, i, f):
    n = knots.shape[0]
    width = knots[i + 1] - knots[i]
    a = 1.0 - f
    b = f
    K = jnp.asarray(K, f.dtype)
    w = jnp.where(jnp.arange(n) == i, a, 0.0) + jnp.where(jnp.arange(n) == i + 1, b, 0.0)
    return w + (width**2 / 6.0) * ((a**3 - a) * K[i] + (b**3 - b) * K[i + 1])


@functools.lru_cache(maxsize=64)
def _spline_matrix(breakpoints: tuple[float, ...]) -> np.ndarray:
    return natural_spline_matrix(np.asarray(breakpoints))


def _rounded_ramp(t, w):
    """max(t, 0) rounded over |t| < w, twice continuously differentiable and through (0, 0): the
    ramp convolved with the triangular kernel of half-width ``w`` (area 1), less w / 6 times the
    bump (1 - (t / w)^2)^3 that puts it back through the breakpoint. Equal to the ramp for
    |t| >= w; between, at most 0.07 w from it."""
    u2 = (t / w) ** 2
    bump = (w / 6.0) * (1.0 - u2) ** 3
    below = (t + w) ** 3 / (6.0 * w * w) - bump
    above = t + (w - t) ** 3 / (6.0 * w * w) - bump
    return jnp.where(t <= -w, 0.0, jnp.where(t < 0.0, below, jnp.where(t < w, above, t)))


def lerp(lo: jnp.ndarray, hi: jnp.ndarray, f: jnp.ndarray) -> jnp.ndarray:
    """``(1 - f) lo + f hi``: the one interpolation formula of every lookup."""
    return (1.0 - f) * lo + f * hi


@pytree_dataclass
class Cell:
    """Where a value falls on an axis: the cell index and the offset in it.

    Attributes:
        index: int32 index k of the cell [x_k, x_{k+1}] (end cells outside).
        offset: (x - x_k) / (x_{k+1} - x_k); below 0 or above 1 outside the grid.
    """

    index: jnp.ndarray
    offset: jnp.ndarray


@pytree_dataclass
class Axis:
    """Breakpoints of one table axis (static: part of the PyTree structure).

    Attributes:
        breakpoints: strictly increasing breakpoint values, in SI units of the
            axis (rad for angles, m for altitude, 1 for Mach).
        name: what the axis is (for messages).
    """

    breakpoints: tuple[float, ...] = static()
    name: str = static(default="")

    def __post_init__(self) -> None:
        bp = np.asarray(self.breakpoints, dtype=float)
        if bp.ndim != 1 or bp.size < 2:
            raise ValueError(f"axis {self.name!r}: need at least 2 breakpoints, got {self.breakpoints!r}")
        if not np.all(np.isfinite(bp)) or not np.all(np.diff(bp) > 0):
            raise ValueError(f"axis {self.name!r}: breakpoints must be finite and strictly increasing, got {self.breakpoints!r}")
        object.__setattr__(self, "breakpoints", tuple(float(b) for b in bp))

    @property
    def size(self) -> int:
        return len(self.breakpoints)

    @property
    def lower(self) -> float:
        return self.breakpoints[0]

    @property
    def upper(self) -> float:
        return self.breakpoints[-1]

    def cell(self, x: jnp.ndarray) -> Cell:
        """The :class:`Cell` of a scalar ``x`` (in the axis' unit)."""
        bp = np.asarray(self.breakpoints)
        n = bp.size
        x = jnp.asarray(x)
        if not jnp.issubdtype(x.dtype, jnp.floating):
            x = x.astype(jnp.result_type(float))
        steps = np.diff(bp)
        if np.allclose(steps, steps[0], rtol=1e-12, atol=0.0):
            s = (x - float(bp[0])) * (1.0 / float(steps[0]))  # Python floats keep the dtype of x; a product fuses, a division may not
            # At a breakpoint the rounded quotient can fall a few ulps below
            # the integer, which would put x in the cell to its left. Choosing
            # the cell from s nudged up by 8 ulps makes every breakpoint start
            # its cell (points within those ulps left of one count as on it);
            # the offset uses the exact s, so values are unchanged.
            nudge = 8.0 * float(jnp.finfo(x.dtype).eps)
            k = jnp.clip(jnp.floor(s + jnp.abs(s) * nudge), 0, n - 2)
            return Cell(index=k.astype(jnp.int32), offset=s - k)
        k = jnp.sum(x >= jnp.asarray(bp[1:-1], x.dtype)).astype(jnp.int32)  # interior breakpoints <= x
        left = jnp.asarray(bp[:-1], x.dtype)[k]
        width = jnp.asarray(steps, x.dtype)[k]
        return Cell(index=k, offset=(x - left) / width)

    def smooth_weights(self, c: Cell) -> jnp.ndarray:
        """Weights (size,) of the piecewise-linear interpolant through this axis' nodes with the
        kink at each interior breakpoint x_k rounded over |x - x_k| < w_k (w_k =
        :data:`SMOOTH_WIDTH` times the narrower cell beside it): the interpolant's slope change
        there spread by a triangular kernel (its convolution with the kernel), less a bump that
        puts it back through the node (:func:`_rounded_ramp`). The result is twice continuously
        differentiable, passes through every node, equals the interpolant outside those bands
        (continued linearly beyond the ends) and differs from it inside them by at most 0.07 w_k
        times the slope change."""
        bp = np.asarray(self.breakpoints)
        h = np.diff(bp)
        n = bp.size
        dtype = c.offset.dtype
        x = jnp.asarray(bp[:-1], dtype)[c.index] + c.offset * jnp.asarray(h, dtype)[c.index]
        base = np.zeros((2, n))
        base[0, 0] = 1.0
        base[1, 0], base[1, 1] = -1.0 / h[0], 1.0 / h[0]  # y_0 + (x - x_0) (y_1 - y_0) / h_0
        weights = jnp.asarray(base[0], dtype) + (x - bp[0]) * jnp.asarray(base[1], dtype)
        if n > 2:
            width = SMOOTH_WIDTH * np.minimum(h[:-1], h[1:])
            ramps = _rounded_ramp(x - jnp.asarray(bp[1:-1], dtype), jnp.asarray(width, dtype))
            weights = weights + ramps @ jnp.asarray(slope_changes(bp), dtype)
        return weights

    def spline_weights(self, c: Cell) -> jnp.ndarray:
        """Weights (size,) of the natural cubic spline through this axis' nodes at cell ``c``."""
        knots = jnp.asarray(self.breakpoints, c.offset.dtype)
        return _cell_spline_weights(knots, _spline_matrix(self.breakpoints), c.index, c.offset)


@pytree_dataclass
class Table1D:
    """A table over one axis; ``values`` may carry trailing output columns.

    Attributes:
        axis: the breakpoints (static).
        values: array of shape ``(axis.size,)`` or ``(axis.size, m)`` for m
            quantities tabulated over the same axis (e.g. the nine damping
            derivatives). Units are those of the tabulated quantity.
    """

    values: jnp.ndarray
    axis: Axis = static()

    def check(self) -> None:
        """Raise ``ValueError`` if ``values`` does not fit the axis (call on
        unbatched tables; PyTree rebuilding skips this on purpose)."""
        shape = np.shape(self.values)
        if len(shape) not in (1, 2) or shape[0] != self.axis.size:
            raise ValueError(
                f"table over axis {self.axis.name!r}: values must have shape ({self.axis.size},) "
                f"or ({self.axis.size}, m), got {shape}"
            )
        if not np.all(np.isfinite(np.asarray(self.values))):
            raise ValueError(f"table over axis {self.axis.name!r}: values must be finite")

    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        return self.at(self.axis.cell(x))

    def at(self, c: Cell) -> jnp.ndarray:
        """Value at a precomputed :class:`Cell` of this table's axis."""
        v = self.values
        f = c.offset.reshape(c.offset.shape + (1,) * (v.ndim - 1))
        return lerp(v[c.index], v[c.index + 1], f)

    def columns_at(self, c: Cell) -> tuple[jnp.ndarray, ...]:
        """The trailing columns of :meth:`at`, one array each.

        The same values as unpacking ``at(c)``; the offset enters each column
        on its own, so the reverse pass has no slice of a stacked result to
        undo (one pad per column, each a separate kernel at small batch).
        """
        lo, hi = self.values[c.index], self.values[c.index + 1]
        return tuple(lerp(lo[..., k], hi[..., k], c.offset) for k in range(lo.shape[-1]))


@pytree_dataclass
class Table2D:
    """A table over two axes, interpolated bilinearly, by natural cubic splines (tensor product) or
    bilinearly with rounded kinks.

    Attributes:
        row_axis, col_axis: the breakpoints of the first and second axis.
        values: array of shape ``(row_axis.size, col_axis.size)``, or with
            trailing dimensions for several quantities over the same axes
            (one lookup then reads all of them).
        interpolation: ``"linear"`` (bilinear; the default and the book's), ``"cubic"``
            (natural cubic splines through the same nodes) or ``"smooth"`` (bilinear with the
            kinks at the breakpoints rounded, :meth:`Axis.smooth_weights`); static.
    """

    values: jnp.ndarray
    row_axis: Axis = static()
    col_axis: Axis = static()
    interpolation: str = static(default="linear")

    def check(self) -> None:
        """Raise ``ValueError`` if ``values`` does not fit the axes (call on
        unbatched tables; PyTree rebuilding skips this on purpose)."""
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"table interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        want = (self.row_axis.size, self.col_axis.size)
        if tuple(np.shape(self.values))[:2] != want:
            raise ValueError(
                f"table over ({self.row_axis.name!r}, {self.col_axis.name!r}): values must have shape "
                f"{want}, got {tuple(np.shape(self.values))}"
            )
        if not np.all(np.isfinite(np.asarray(self.values))):
            raise ValueError(f"table over ({self.row_axis.name!r}, {self.col_axis.name!r}): values must be finite")

    def __call__(self, a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
        return self.at(self.row_axis.cell(a), self.col_axis.cell(b))

    def at(self, ca: Cell, cb: Cell) -> jnp.ndarray:
        """Value at precomputed cells ``ca`` (rows) and ``cb`` (columns)."""
        v = self.values
        if self.interpolation != "linear":
            wa, wb = (self.row_axis.spline_weights(ca), self.col_axis.spline_weights(cb)) if self.interpolation == "cubic" else (
                self.row_axis.smooth_weights(ca), self.col_axis.smooth_weights(cb))  # fmt: skip
            return jnp.tensordot(wa, jnp.tensordot(wb, v, (0, 1)), (0, 0))
        i, j = ca.index, cb.index
        trailing = (1,) * (v.ndim - 2)
        fa, fb = ca.offset.reshape(ca.offset.shape + trailing), cb.offset.reshape(cb.offset.shape + trailing)
        return lerp(lerp(v[i, j], v[i, j + 1], fb), lerp(v[i + 1, j], v[i + 1, j + 1], fb), fa)

    def columns_at(self, ca: Cell, cb: Cell) -> tuple[jnp.ndarray, ...]:
        """The tables of a :func:`stack` at precomputed cells, one array each.

        The same values as unpacking ``at(ca, cb)`` along its last axis; the
        offsets enter each table's value on its own, so the reverse pass has
        no slice of a stacked result to undo.
        """
        v = self.values
        if self.interpolation != "linear":
            value = self.at(ca, cb)
            return tuple(value[..., k] for k in range(v.shape[-1]))
        i, j = ca.index, cb.index
        c00, c01, c10, c11 = v[i, j], v[i, j + 1], v[i + 1, j], v[i + 1, j + 1]
        fa, fb = ca.offset, cb.offset
        return tuple(
            lerp(lerp(c00[..., k], c01[..., k], fb), lerp(c10[..., k], c11[..., k], fb), fa) for k in range(c00.shape[-1])
        )


def stack(*tables: Table2D) -> Table2D:
    """One table holding several tables over the same axes (trailing axis).

    A lookup of the stacked table reads all of them with four gathers instead
    of four per table; the stacking is done once per call, outside any ``vmap`` batch.
    """
    first = tables[0]
    for t in tables[1:]:
        if (t.row_axis, t.col_axis, t.interpolation) != (first.row_axis, first.col_axis, first.interpolation):
            raise ValueError("stack: tables must share both axes and their interpolation")
    return Table2D(values=jnp.stack([t.values for t in tables], axis=-1), row_axis=first.row_axis, col_axis=first.col_axis,
                   interpolation=first.interpolation)
