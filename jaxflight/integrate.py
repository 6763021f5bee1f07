"""Fixed-step RK4 rollouts as a ``lax.scan`` over a pure step.

One mechanism for both models: a vector field ``f(t, y, u) -> dy/dt`` over a
state PyTree ``y`` and a control PyTree ``u``, integrated with the classical
fourth-order Runge-Kutta method at a fixed step ``dt``; the control is held
constant over each step (zero-order hold). Controls come either as a PyTree of
arrays over the steps (leading axis ``n_steps``) or as a pure function
``(t, y) -> u`` (a feedback law). The time of step ``k`` is ``k * dt``
computed from the integer ``k``, never accumulated.

A per-sample :class:`~jaxflight.status.Status` is carried through the scan:
the first problem met (non-finite state, leaving the model's envelope) and the
step at which it happened. Nothing raises inside a batch.

For gradients through long horizons each step is rematerialised (nothing
of a step's interior is saved: its backward pass recomputes that step from
its saved state), so reverse mode keeps one state per step, no
intermediates. When states are saved less often than every step
(``save_every > 1``), or when an int ``checkpoint`` asks for it, the scan is
also split into segments, each wrapped in ``jax.checkpoint``: the backward
pass then stores only the state at segment boundaries and recomputes one
segment at a time, so memory grows with ``n / segment + segment`` steps
instead of ``n``, at the price of one more forward pass. With ``"auto"`` and
every state saved, the trajectory itself already holds a state per step, so
segments would bound nothing and only cost that extra pass.
"""

from __future__ import annotations

import functools
import math
import re
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxflight._pytree import pytree_dataclass
from jaxflight.status import Status

VectorField = Callable[[jnp.ndarray, Any, Any], Any]
CheckFn = Callable[[jnp.ndarray, Any], jnp.ndarray]

RK4_REAL_LIMIT = 2.785
"""|lambda dt| up to which RK4 damps a real decaying mode (the stability region's edge on the
negative real axis, 2.7853): a lag of time constant tau needs dt <= RK4_REAL_LIMIT tau."""


def rk4_stable(eigenvalues, dt: float) -> bool:
    """Whether RK4 at step ``dt`` (s) damps every mode with these eigenvalues
    (1/s) that decays (Re < 0): |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1, z = lambda dt."""
    z = np.asarray(eigenvalues)[np.real(eigenvalues) < -1e-3] * dt
    return bool(np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0 + 1e-12))


@pytree_dataclass
class Trajectory:
    """A rollout's result (for one aircraft; batched by ``vmap``).

    Attributes:
        time: (n_saved + 1,) times of the saved states (s), from the step index.
        state: the state PyTree with a leading axis of n_saved + 1 entries,
            the initial state first.
        control: the control PyTree applied from each saved time to the next,
            leading axis n_saved.
        status: int32 :class:`~jaxflight.status.Status` code of the first
            problem met (0 = ok).
        status_time: time (s) at which ``status`` was first set (NaN if ok).
    """

    time: jnp.ndarray
    state: Any
    control: Any
    status: jnp.ndarray
    status_time: jnp.ndarray

    @property
    def final(self) -> Any:
        """The state at the end of the rollout (also for a vmapped batch:
        the time axis is the one after the batch axes of ``time``)."""
        index = (slice(None),) * (jnp.ndim(self.time) - 1) + (-1,)
        return jax.tree.map(lambda a: a[index], self.state)


def rk4_step(f: Callable[[jnp.ndarray, Any], Any], t: jnp.ndarray, y: Any, dt: float) -> Any:
    """One classical Runge-Kutta step of ``dy/dt = f(t, y)`` over PyTrees."""

    def axpy(a, x, z):
        return jax.tree.map(lambda xi, zi: zi + a * xi, x, z)

    k1 = f(t, y)
    k2 = f(t + 0.5 * dt, axpy(0.5 * dt, k1, y))
    k3 = f(t + 0.5 * dt, axpy(0.5 * dt, k2, y))
    k4 = f(t + dt, axpy(dt, k3, y))
    return jax.tree.map(lambda yi, a, b, c, d: yi + (dt / 6.0) * (a + 2.0 * b + 2.0 * c + d), y, k1, k2, k3, k4)


def field_step(field: Callable[[Any, jnp.ndarray], tuple[Any, Any]], y: Any, dt, t=0.0) -> Any:
    """One RK4 step of ``dy/dt = field(y, t)[0]`` (a model's vector field, which also returns its
    aux) from ``y`` at time ``t`` (s) over ``dt`` (s; either may be traced), both cast to the
    state's dtype."""
    dtype = jnp.result_type(*jax.tree.leaves(y))
    return rk4_step(lambda tt, yy: field(yy, tt)[0], jnp.asarray(t, dtype), y, jnp.asarray(dt, dtype))


def model_step(vector_field: Callable, check: Callable) -> Callable:
    """The RK4 ``step(params, state, inputs, dt, wind=None, t=0.0) -> state`` of a model whose
    ``vector_field(params, state, inputs, wind, t)`` returns ``(dstate, aux)``: one step of ``dt``
    (s; may be traced) from time ``t`` (s), the inputs held over the step; ``check(params, state,
    inputs)`` refuses bad input at the call. Pure: ``jit``, ``vmap``, ``grad``, ``lax.scan``."""
    from jaxflight.wind import check_wind

    def step(params, state, inputs, dt, wind=None, t=0.0):
        wind = check_wind(wind)
        check(params, state, inputs)
        return field_step(lambda y, tt: vector_field(params, y, inputs, wind, tt), state, dt, t)

    return step


def finite_status(y: Any) -> jnp.ndarray:
    """``Status.NONFINITE`` if any leaf of ``y`` is NaN or infinite, else ``OK``."""
    leaves = jax.tree.leaves(y)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in leaves]))
    return jnp.where(finite, Status.OK, Status.NONFINITE).astype(jnp.int32)


def _segment_length(n_blocks: int, save_every: int, checkpoint: int | str | None) -> int | None:
    """Saved blocks per checkpointed segment, or None for no segments."""
    if checkpoint is None:
        return None
    if checkpoint == "auto":
        if save_every == 1:
            # every state is an output anyway: segments would not bound memory
            # (one state per step either way), only add a forward pass
            return None
        # about sqrt(n) steps per segment; a divisor of n if one is near, so
        # that no separate tail segment has to be compiled
        root = max(1, math.isqrt(n_blocks))
        near = [d for d in range(max(1, root // 2), 2 * root + 1) if n_blocks % d == 0]
        return min(near, key=lambda d: abs(d - root)) if near else root
    if isinstance(checkpoint, bool) or not isinstance(checkpoint, int) or checkpoint < 1:
        raise ValueError(f"checkpoint must be None, 'auto' or a positive int (steps per segment), got {checkpoint!r}")
    return min(checkpoint, n_blocks)


def rollout(
    vector_field: VectorField,
    initial: Any,
    controls: Any,
    *,
    dt: float,
    n_steps: int,
    check: CheckFn | None = None,
    save_every: int = 1,
    checkpoint: int | str | None = "auto",
) -> Trajectory:
    """Integrate ``dy/dt = vector_field(t, y, u)`` for ``n_steps`` RK4 steps.

    Args:
        vector_field: pure function ``(t, y, u) -> dy/dt`` (same PyTree as y).
        initial: the initial state PyTree at t = 0.
        controls: a PyTree of arrays with leading axis ``n_steps`` (one
            control per step), or a pure function ``(t, y) -> u``.
        dt: the step (s), a positive number (may be traced).
        n_steps: number of steps (static).
        check: optional ``(t, y) -> int32 status`` for model envelopes; a
            non-finite check is always made.
        save_every: keep every ``save_every``-th state (must divide n_steps).
        checkpoint: reverse-mode memory against time. ``"auto"``: each
            step rematerialised, so the backward pass keeps one state per
            step (the size of the trajectory when ``save_every`` is 1); with
            ``save_every > 1`` also segments of about sqrt(number of saved
            states) saved states each, recomputed in the backward pass. An
            int: segments of that many saved states, each step
            rematerialised (memory ``n / segment + segment`` states; bounds
            it where the batch is large). ``None``: store every step's
            intermediates (memory grows with the horizon times the model's
            size). No effect on the forward values.

    Returns:
        A :class:`Trajectory` with ``n_steps // save_every + 1`` states.
    """
    if not isinstance(n_steps, int) or isinstance(n_steps, bool) or n_steps < 1:
        raise ValueError(f"n_steps must be a positive int, got {n_steps!r}")
    if not isinstance(save_every, int) or save_every < 1 or n_steps % save_every:
        raise ValueError(f"save_every must be a positive int dividing n_steps={n_steps}, got {save_every!r}")
    if not isinstance(dt, jax.core.Tracer):  # a traced dt (one compiled program for every step size) is the caller's to check
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive, finite number of seconds, got {dt!r}")

    dtype = jnp.result_type(*jax.tree.leaves(initial))
    feedback = callable(controls)
    steps = jnp.arange(n_steps, dtype=jnp.int32)
    xs = steps if feedback else (steps, controls)

    def step(carry, x):
        y, status, status_step = carry
        if feedback:
            k = x
            t = k.astype(dtype) * dt
            u = controls(t, y)
        else:
            k, u = x
            t = k.astype(dtype) * dt
        y_next = rk4_step(lambda tt, yy: vector_field(tt, yy, u), t, y, dt)
        t_next = (k + 1).astype(dtype) * dt
        code = finite_status(y_next)
        if check is not None:
            code = jnp.where(code == Status.OK, check(t_next, y_next).astype(jnp.int32), code)
        first = (status == Status.OK) & (code != Status.OK)
        status = jnp.where(first, code, status)
        status_step = jnp.where(first, k + 1, status_step)
        return (y_next, status, status_step), u

    n_blocks = n_steps // save_every
    if checkpoint is not None:
        # each step rematerialised too: a segment's backward pass recomputes one step at a
        # time from its saved state instead of stacking every step's intermediates (less
        # memory and compile time, the same speed: benchmarks/README.md)
        step = jax.checkpoint(step, policy=jax.checkpoint_policies.nothing_saveable)

    def block(carry, xs_block):
        if save_every == 1:  # one step per saved state: no inner loop
            carry, u = step(carry, jax.tree.map(lambda a: a[0], xs_block))
            return carry, (carry[0], u)
        carry, us = lax.scan(step, carry, xs_block)
        return carry, (carry[0], jax.tree.map(lambda a: a[0], us))

    blocked = jax.tree.map(lambda a: a.reshape((n_blocks, save_every) + a.shape[1:]), xs)
    seg = _segment_length(n_blocks, save_every, checkpoint)

    def segment(carry, xs_seg):
        return lax.scan(block, carry, xs_seg)

    if seg is None:
        seg = n_blocks
    else:
        segment = jax.checkpoint(segment)
    n_seg, tail = divmod(n_blocks, seg)

    carry = (initial, jnp.int32(Status.OK), jnp.int32(-1))
    head = jax.tree.map(lambda a: a[: n_seg * seg].reshape((n_seg, seg) + a.shape[1:]), blocked)
    carry, (ys, us) = lax.scan(segment, carry, head)
    ys, us = jax.tree.map(lambda a: a.reshape((n_seg * seg,) + a.shape[2:]), (ys, us))
    if tail:
        rest = jax.tree.map(lambda a: a[n_seg * seg :], blocked)
        carry, (ys_t, us_t) = segment(carry, rest)
        ys, us = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), (ys, us), (ys_t, us_t))

    _, status, status_step = carry
    states = jax.tree.map(lambda y0, a: jnp.concatenate([jnp.asarray(y0)[None], a]), initial, ys)
    time = (jnp.arange(n_blocks + 1) * save_every).astype(dtype) * dt  # step index first, then one product
    status_time = jnp.where(status_step >= 0, status_step.astype(dtype) * dt, jnp.nan)
    return Trajectory(time=time, state=states, control=us, status=status, status_time=status_time)


def compiled_rollout(derivatives: Callable, envelope: Callable) -> Callable:
    """A jitted rollout of a model, from its pieces.

    Args:
        derivatives: ``(params, state, inputs, wind, t) -> (dstate, extras)``.
        envelope: ``(params, state, wind, t) -> int32 status``.

    Returns:
        ``run(params, initial, schedule, wind, input_fn, n_steps, dt,
        save_every, checkpoint, check_envelope)`` with either per-step
        ``schedule`` arrays or a feedback ``input_fn`` (the other None);
        ``n_steps``, ``save_every``, ``checkpoint`` and ``check_envelope`` are static
        (compiled once per setting), ``dt`` is traced (one program for every step). A
        feedback function is compiled once per function object, or, given as a
        ``jax.tree_util.Partial(fn, *arrays)``, once per ``fn``: its arrays are traced, so
        controllers that differ only in their gains share one program.
    """

    @functools.partial(jax.jit, static_argnums=(5, 7, 8, 9))
    def compiled(params, initial, schedule, wind, input_fn, n_steps, dt, save_every, checkpoint, check_envelope):
        def field(t, y, u):
            return derivatives(params, y, u, wind, t)[0]

        def check(t, y):
            return envelope(params, y, wind, t)

        return rollout(
            field, initial, schedule if input_fn is None else input_fn, dt=dt, n_steps=n_steps,
            check=check if check_envelope else None, save_every=save_every, checkpoint=checkpoint,
        )  # fmt: skip

    def run(params, initial, schedule, wind, input_fn, n_steps, dt, save_every, checkpoint, check_envelope):
        if input_fn is not None and not isinstance(input_fn, jax.tree_util.Partial):
            input_fn = jax.tree_util.Partial(input_fn)  # a PyTree without leaves: compiled per function object
        return compiled(params, initial, schedule, wind, input_fn, n_steps, dt, save_every, checkpoint, check_envelope)

    run.compiled = compiled  # the jitted program (its cache tells how many have been compiled)
    return run


_NOT_KERNELS = {"parameter", "get-tuple-element", "tuple", "constant", "bitcast"}


def loop_kernels(compiled, n_steps: int) -> dict | None:
    """The XLA kernels of one step of a compiled rollout (a diagnostic for performance work):
    the instructions of the loop body (``compiled.as_text()``, the while loop whose known trip
    count is ``n_steps``) other than parameters, tuples, constants and bitcasts, i.e. the
    fusions, matrix products and the like that the CPU runtime launches one after another,
    each a pass over the batch. ``{"kernels_per_step", "fusions_per_step"}``, or None if the
    program has no such single loop."""
    text = compiled.as_text()
    bodies = re.findall(r"while\(.*?body=(%[\w.\-]+).*?\"known_trip_count\":\{\"n\":\"(\d+)\"\}", text)
    names = [name for name, n in bodies if int(n) == n_steps]
    if len(names) != 1:
        return None
    block = re.search(re.escape(names[0]) + r" \(.*?\n\}", text, re.S)
    if block is None:
        return None
    ops = re.findall(r"^\s+%\S+ = .*? ([a-z][\w\-]*)\(", block.group(0), re.M)
    kernels = [op for op in ops if op not in _NOT_KERNELS]
    return {"kernels_per_step": len(kernels), "fusions_per_step": kernels.count("fusion")}
