"""Independent numpy references for the tests (no jaxflight code inside).

Piecewise-linear interpolation with linear extrapolation from the end
segments, written with ``np.interp`` (inside the grid) and explicit end-segment
lines (outside); the interpolation weights and one-sided slopes are located
with ``np.searchsorted``. Everything is float64.
"""

from __future__ import annotations

import numpy as np


def interp1(bp, y, x) -> np.ndarray:
    """Piecewise-linear interpolation of ``y`` (shape (n, ...)) over the
    breakpoints ``bp`` at ``x`` (any shape), extrapolating the end segments.
    Returns shape ``x.shape + y.shape[1:]``."""
    bp = np.asarray(bp, dtype=float)
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    cols = y.reshape(bp.size, -1)
    low_slope = (cols[1] - cols[0]) / (bp[1] - bp[0])
    high_slope = (cols[-1] - cols[-2]) / (bp[-1] - bp[-2])
    out = np.empty(x.shape + (cols.shape[1],))
    for j in range(cols.shape[1]):
        inside = np.interp(x, bp, cols[:, j])
        below = cols[0, j] + (x - bp[0]) * low_slope[j]
        above = cols[-1, j] + (x - bp[-1]) * high_slope[j]
        out[..., j] = np.where(x < bp[0], below, np.where(x > bp[-1], above, inside))
    return out.reshape(x.shape + y.shape[1:])


def interp2(row_bp, col_bp, v, a, b) -> np.ndarray:
    """Bilinear (tensor-product) interpolation of ``v`` (shape (nr, nc, ...))
    at the scalar point (``a``, ``b``): first along the columns in every row,
    then along the rows. Returns shape ``v.shape[2:]``."""
    v = np.asarray(v, dtype=float)
    per_row = interp1(col_bp, np.moveaxis(v, 1, 0), float(b))  # (nr, ...)
    return interp1(row_bp, per_row, float(a))


def cell_index(bp, x: float) -> int:
    """Index k of the cell [bp_k, bp_{k+1}] holding ``x``; at a breakpoint the
    cell to its right, at or beyond the last breakpoint the last cell, below
    the grid the first cell."""
    bp = np.asarray(bp, dtype=float)
    return int(np.clip(np.searchsorted(bp, x, side="right") - 1, 0, bp.size - 2))


def weights1(bp, x: float) -> np.ndarray:
    """Interpolation weights (n,) of the breakpoints at scalar ``x``: the
    lookup is ``weights1(bp, x) @ y``."""
    bp = np.asarray(bp, dtype=float)
    k = cell_index(bp, x)
    f = (x - bp[k]) / (bp[k + 1] - bp[k])
    w = np.zeros(bp.size)
    w[k] = 1.0 - f
    w[k + 1] = f
    return w


def weights2(row_bp, col_bp, a: float, b: float) -> np.ndarray:
    """Bilinear weights (nr, nc) at the scalar point (a, b)."""
    return np.outer(weights1(row_bp, a), weights1(col_bp, b))


def slope1(bp, y, x: float) -> np.ndarray:
    """d(lookup)/dx at scalar ``x``: the slope of the cell :func:`cell_index`
    picks (one-sided, from the right, at a breakpoint). Shape ``y.shape[1:]``."""
    bp = np.asarray(bp, dtype=float)
    y = np.asarray(y, dtype=float)
    k = cell_index(bp, x)
    return (y[k + 1] - y[k]) / (bp[k + 1] - bp[k])
