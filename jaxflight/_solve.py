"""The damped Newton solver both models' trims use, differentiated implicitly.

``solve_trim(f, z0, tol, max_iter)`` finds z with f(z) = 0 from the guess
``z0`` by damped Newton iterations (a backtracking line search that halves
the step until the largest residual component decreases) and returns it
through ``lax.custom_root``: gradients of the solution with respect to
whatever ``f`` closes over (flight condition, params) come from the implicit
function theorem, dz = -J^-1 df, not from differentiating the iterations.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from jax import lax


def default_tol(dtype) -> float:
    """Tolerance on the largest residual component: 1e-10 in float64, 1e-4 in float32."""
    return 1e-10 if jnp.dtype(dtype) == jnp.float64 else 1e-4


def _newton(f, z0, tol, max_iter):
    """Damped Newton iteration on ``f(z) = 0``; returns (z, [iterations, converged])."""

    def norm(r):
        return jnp.max(jnp.abs(r))

    def body(carry):
        z, r, it = carry
        jac = jax.jacfwd(f)(z)
        step = jnp.linalg.solve(jac, -r)
        step = jnp.where(jnp.isfinite(step), step, 0.0)
        # backtracking: halve the step until the residual decreases
        def try_step(i, best):
            zb, rb = best
            zt = z + step * jnp.asarray(0.5, z.dtype) ** i
            rt = f(zt)
            better = jnp.isfinite(norm(rt)) & (norm(rt) < norm(rb))
            return jnp.where(better, zt, zb), jnp.where(better, rt, rb)

        z_new, r_new = lax.fori_loop(0, 12, lambda i, b: lax.cond(norm(b[1]) < norm(r), lambda: b, lambda: try_step(i, b)), (z, r))
        stalled = jnp.all(z_new == z)
        z_new = jnp.where(stalled, z + step, z_new)  # accept a full step rather than stop
        r_new = jnp.where(stalled, f(z_new), r_new)
        return z_new, r_new, it + 1

    def cond(carry):
        _, r, it = carry
        return (it < max_iter) & ~(norm(r) <= tol)

    r0 = f(z0)
    z, r, it = lax.while_loop(cond, body, (z0, r0, jnp.int32(0)))
    # diagnostics as floats: custom_root differentiates its auxiliary output
    return z, jnp.stack([it.astype(z.dtype), (norm(r) <= tol).astype(z.dtype)])



def solve_trim(f: Callable[[jnp.ndarray], jnp.ndarray], z0: jnp.ndarray, tol: float, max_iter: int):
    """Solve ``f(z) = 0`` from ``z0``; returns (z, iterations int32, converged bool).

    ``z0`` is not differentiated (it is a guess); z is, implicitly.
    """

    def solve(g, z_start):
        return _newton(g, z_start, tol, max_iter)

    def tangent_solve(g, y):
        return jnp.linalg.solve(jax.jacfwd(g)(y), y)

    z, diagnostics = lax.custom_root(f, lax.stop_gradient(z0), solve, tangent_solve, has_aux=True)
    diagnostics = lax.stop_gradient(diagnostics)
    return z, diagnostics[0].astype(jnp.int32), diagnostics[1] > 0.5
