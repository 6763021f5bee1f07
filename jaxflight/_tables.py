"""Differentiable piecewise-linear table lookups (1-D and 2-D).

The Stevens & Lewis tables are interpolated linearly between breakpoints and
extrapolated linearly from the end segments (book, Appendix A; the Fortran
"index trick" is, mathematically, exactly this). Here a lookup is written as a
weight vector over the breakpoints of each axis,

    value = sum_i w_i(x) y_i                       (1-D)
    value = sum_ij wa_i(a) Y_ij wb_j(b)            (2-D, tensor product)

with ``w`` nonzero only at the two ends of the cell that holds ``x`` (the end
cells when ``x`` is outside the grid, so the weights extrapolate). The weights
are built elementwise over the breakpoints by comparison with an integer cell
index: no gather. Under ``vmap`` this is several times faster on a CPU than
index arithmetic followed by a gather (``benchmarks/lookup.py`` measures it),
and one weight vector serves every table that shares the axis.

Gradients:
  * with respect to the table values: the weights themselves (exact);
  * with respect to ``x`` between breakpoints: the slope of the cell;
  * at a breakpoint: the slope of the cell to the right (one-sided), or of the
    last cell at the last breakpoint. Never zero because of the index trick;
  * outside the grid: the slope of the end segment.
"""

from __future__ import annotations

from typing import Sequence

import jax.numpy as jnp
import numpy as np

from jaxflight._pytree import pytree_dataclass, static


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

    def weights(self, x: jnp.ndarray) -> jnp.ndarray:
        """Interpolation weights over the breakpoints for a scalar ``x``.

        Returns an array of shape ``(size,)`` whose dot product with the
        table values along this axis is the interpolated (or linearly
        extrapolated) value.
        """
        return interp_weights(self.breakpoints, x)


def _is_uniform(bp: np.ndarray) -> bool:
    steps = np.diff(bp)
    return bool(np.allclose(steps, steps[0], rtol=1e-12, atol=0.0))


def interp_weights(breakpoints: Sequence[float], x: jnp.ndarray) -> jnp.ndarray:
    """Piecewise-linear interpolation weights of scalar ``x`` over ``breakpoints``.

    ``breakpoints`` must be a static, strictly increasing sequence. The cell
    index ``k`` (0 .. n-2) is the cell whose left end is the last breakpoint
    not above ``x``, clamped to the end cells; the weights are ``1 - f`` at
    ``k`` and ``f`` at ``k + 1`` with ``f = (x - x_k) / (x_{k+1} - x_k)``,
    which may lie outside [0, 1] (linear extrapolation).
    """
    bp = np.asarray(breakpoints, dtype=float)
    n = bp.size
    x = jnp.asarray(x)
    dtype = x.dtype if jnp.issubdtype(x.dtype, jnp.floating) else jnp.result_type(float)
    x = x.astype(dtype)
    idx = jnp.arange(n, dtype=dtype)
    if _is_uniform(bp):
        step = float(bp[1] - bp[0])
        s = (x - float(bp[0])) / step
        k = jnp.clip(jnp.floor(s), 0, n - 2)
        frac = s - k
    else:
        # number of interior breakpoints at or below x = index of the cell
        interior = jnp.asarray(bp[1:-1], dtype=dtype)
        k = jnp.sum((x >= interior).astype(dtype))
        left = jnp.asarray(bp[:-1], dtype=dtype)
        width = jnp.asarray(np.diff(bp), dtype=dtype)
        in_cell = idx[:-1] == k
        x_k = jnp.sum(jnp.where(in_cell, left, 0.0))
        h_k = jnp.sum(jnp.where(in_cell, width, 0.0))
        frac = (x - x_k) / h_k
    return jnp.where(idx == k, 1.0 - frac, 0.0) + jnp.where(idx == k + 1, frac, 0.0)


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
        return self.at(self.axis.weights(x))

    def at(self, w: jnp.ndarray) -> jnp.ndarray:
        """Value for precomputed weights ``w`` of this table's axis."""
        return jnp.tensordot(w, self.values, axes=(0, 0))


@pytree_dataclass
class Table2D:
    """A table over two axes, interpolated bilinearly (tensor product).

    Attributes:
        row_axis, col_axis: the breakpoints of the first and second axis.
        values: array of shape ``(row_axis.size, col_axis.size)``.
    """

    values: jnp.ndarray
    row_axis: Axis = static()
    col_axis: Axis = static()

    def check(self) -> None:
        """Raise ``ValueError`` if ``values`` does not fit the axes (call on
        unbatched tables; PyTree rebuilding skips this on purpose)."""
        want = (self.row_axis.size, self.col_axis.size)
        if tuple(np.shape(self.values)) != want:
            raise ValueError(
                f"table over ({self.row_axis.name!r}, {self.col_axis.name!r}): values must have shape "
                f"{want}, got {tuple(np.shape(self.values))}"
            )
        if not np.all(np.isfinite(np.asarray(self.values))):
            raise ValueError(f"table over ({self.row_axis.name!r}, {self.col_axis.name!r}): values must be finite")

    def __call__(self, a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
        return self.at(self.row_axis.weights(a), self.col_axis.weights(b))

    def at(self, wa: jnp.ndarray, wb: jnp.ndarray) -> jnp.ndarray:
        """Value for precomputed weights ``wa`` (rows) and ``wb`` (columns)."""
        return wa @ self.values @ wb
