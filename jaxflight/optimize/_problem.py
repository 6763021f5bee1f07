"""Optimal-control problems and their direct multiple-shooting transcription.

A :class:`Problem` is a continuous model ``xdot = dynamics(x, u, t, data)`` on flat
arrays in SI units, controls on ``intervals + 1`` nodes (piecewise linear or
piecewise constant per interval), a fixed or free horizon, and constraints and
costs as pure functions. :func:`transcribe` turns it into the stage-structured
program of :mod:`jaxflight.optimize._solver`:

* the horizon is cut into ``segments`` shooting segments of ``intervals /
  segments`` control intervals each; a segment is integrated by RK4 with
  ``substeps`` steps per interval, and all segments run at once (``vmap``);
* the stage state is (segment start state, its first control node, horizon),
  the stage controls are the segment's other control nodes, so the segments
  are joined by continuity constraints and the Newton system stays block
  tridiagonal;
* control bounds and control-rate bounds hold at every control node, path
  constraints at every node after the initial one (which is given, unless some
  of its components are free); terminal constraints at the end;
* the horizon may be cut into legs of whole segments (``Problem.legs``), each with
  a duration of its own (free, its intervals evenly spaced in it): a course through
  waypoints in minimum time, the waypoints held by ``Problem.leg_end`` at the end of
  every leg; the stage state then carries the legs' durations in place of the horizon;
* every variable and constraint is divided by its scale.

``data`` is any PyTree the user's functions read (model params, a wind, a
target altitude); a batch of problems is a batch of ``data``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight.integrate import rk4_step
from jaxflight.optimize._solver import StageProgram


def _vector(value, n: int, name: str, default: float | None = None) -> np.ndarray:
    if value is None:
        if default is None:
            raise ValueError(f"{name} is required")
        value = default
    array = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 else np.asarray(value, float)
    if array.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {array.shape}")
    if np.any(np.isnan(array)):
        raise ValueError(f"{name} holds NaN: {array.tolist()}")
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """An optimal-control problem (SI units throughout; see the module docstring).

    Attributes:
        dynamics: ``f(x, u, t, data) -> xdot``: x (n_state,), u (n_control,), t (s).
        state_names, control_names: names (with units) of the state and control
            components; their lengths fix ``n_state`` and ``n_control``.
        initial_state: ``x0(data) -> (n_state,)``: the initial state (SI).
        initial_free: components of the initial state left free (indices).
        initial_control: ``u0(data) -> (n_control,)``: the controls at t = 0 (SI), e.g. a trim's
            commands, so that a flight from steady flight starts without a jump in its
            commands; None (the default): free.
        state_scale, control_scale: typical magnitudes (SI) of each component.
        control_lower, control_upper: bounds on each control at every node (SI; +-inf: none).
        control_rate_limit: bound on ``|du/dt|`` per control (SI per s; inf: none).
        path: ``p(x, u, t, data) -> (n_path,)`` held within ``path_lower`` ..
            ``path_upper`` at every node; ``path_names``, ``path_scale`` per row.
        terminal: ``e(x, u, T, data) -> (n_terminal,)`` held at zero at the end
            (``terminal_names``, ``terminal_scale`` per row).
        running_cost: ``l(x, u, t, data) -> ()`` integrated over the horizon.
        terminal_cost: ``m(x, u, T, data) -> ()`` at the end.
        minimize_time: add the horizon ``T`` (s) to the cost.
        cost_scale: typical magnitude of the cost.
        horizon: fixed horizon (s), or None for a free one within ``horizon_bounds`` (s).
        time_scale: typical horizon (s); also its initial guess when free.
        intervals: number of control intervals N.
        segments: number of shooting segments (divides N).
        legs: the number of segments of each leg (summing to ``segments``), or empty (the
            default) for one leg. Each leg has a duration of its own (s), free and at least
            :data:`MIN_LEG` of ``time_scale``; its intervals are evenly spaced in it, and the
            horizon is the legs' sum. A fixed ``horizon`` fixes that sum.
        leg_end: ``c(x, u, t, leg, data) -> (n_leg_end,)`` held ``<= 0`` at the end of every leg
            (``leg`` 0 .. n_legs - 1, an integer array; the last leg ends at the horizon): e.g. a
            waypoint's capture radius (``leg_end_names``, ``leg_end_scale`` per row).
        substeps: RK4 steps per control interval.
        controls: ``"linear"`` (piecewise linear between nodes) or ``"constant"``.
    """

    dynamics: Callable
    state_names: Sequence[str]
    control_names: Sequence[str]
    initial_state: Callable
    state_scale: Any
    control_scale: Any
    time_scale: float
    intervals: int
    segments: int
    substeps: int = 1
    controls: str = "linear"
    initial_free: Sequence[int] = ()
    initial_control: Callable | None = None
    control_lower: Any = None
    control_upper: Any = None
    control_rate_limit: Any = None
    path: Callable | None = None
    path_names: Sequence[str] = ()
    path_lower: Any = None
    path_upper: Any = None
    path_scale: Any = None
    terminal: Callable | None = None
    terminal_names: Sequence[str] = ()
    terminal_scale: Any = None
    running_cost: Callable | None = None
    terminal_cost: Callable | None = None
    minimize_time: bool = False
    cost_scale: float = 1.0
    horizon: float | None = None
    horizon_bounds: tuple[float, float] = (0.0, np.inf)
    legs: Sequence[int] = ()
    leg_end: Callable | None = None
    leg_end_names: Sequence[str] = ()
    leg_end_scale: Any = None
    name: str = "problem"

    def __post_init__(self):
        nx, nu = len(self.state_names), len(self.control_names)
        if nx == 0 or nu == 0:
            raise ValueError("a problem needs at least one state and one control (state_names, control_names)")
        if self.controls not in ("linear", "constant"):
            raise ValueError(f"controls must be 'linear' or 'constant', got {self.controls!r}")
        for field in ("intervals", "segments", "substeps"):
            value = getattr(self, field)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{field} must be a positive integer, got {value!r}")
        if self.intervals % self.segments:
            raise ValueError(f"segments ({self.segments}) must divide intervals ({self.intervals})")
        set_ = object.__setattr__
        set_(self, "state_scale", _vector(self.state_scale, nx, "state_scale"))
        set_(self, "control_scale", _vector(self.control_scale, nu, "control_scale"))
        for name in ("state_scale", "control_scale"):
            if np.any(getattr(self, name) <= 0) or not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name).tolist()}")
        set_(self, "control_lower", _vector(self.control_lower, nu, "control_lower", -np.inf))
        set_(self, "control_upper", _vector(self.control_upper, nu, "control_upper", np.inf))
        set_(self, "control_rate_limit", _vector(self.control_rate_limit, nu, "control_rate_limit", np.inf))
        if np.any(self.control_lower > self.control_upper):
            raise ValueError(
                f"control bounds cross: lower {self.control_lower.tolist()} > upper {self.control_upper.tolist()}"
            )
        if np.any(self.control_rate_limit <= 0):
            raise ValueError(f"control_rate_limit must be positive, got {self.control_rate_limit.tolist()}")
        n_path = len(self.path_names)
        if (self.path is None) != (n_path == 0):
            raise ValueError("path and path_names go together: give both or neither")
        set_(self, "path_lower", _vector(self.path_lower, n_path, "path_lower", -np.inf))
        set_(self, "path_upper", _vector(self.path_upper, n_path, "path_upper", np.inf))
        set_(self, "path_scale", _vector(self.path_scale, n_path, "path_scale", 1.0))
        if np.any(self.path_lower > self.path_upper):
            bad = [n for n, lo, hi in zip(self.path_names, self.path_lower, self.path_upper) if lo > hi]
            raise ValueError(f"path bounds cross for {bad}")
        n_term = len(self.terminal_names)
        if (self.terminal is None) != (n_term == 0):
            raise ValueError("terminal and terminal_names go together: give both or neither")
        set_(self, "terminal_scale", _vector(self.terminal_scale, n_term, "terminal_scale", 1.0))
        lo, hi = self.horizon_bounds
        if self.horizon is None and not (0.0 <= lo < hi):
            raise ValueError(f"horizon_bounds must satisfy 0 <= lower < upper, got {self.horizon_bounds}")
        if self.horizon is not None and not self.horizon > 0:
            raise ValueError(f"horizon must be positive (s), got {self.horizon}")
        if not (self.minimize_time or self.running_cost or self.terminal_cost):
            raise ValueError("the problem has no cost: set minimize_time, running_cost or terminal_cost")
        free = tuple(int(i) for i in self.initial_free)
        if any(not 0 <= i < nx for i in free):
            raise ValueError(f"initial_free indices must lie in 0..{nx - 1}, got {free}")
        set_(self, "initial_free", free)
        legs = tuple(self.legs)
        if any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 for n in legs):
            raise ValueError(f"legs must be positive numbers of segments, got {legs}")
        if legs and sum(legs) != self.segments:
            raise ValueError(f"the legs' segments {legs} sum to {sum(legs)}, not to segments ({self.segments})")
        set_(self, "legs", tuple(int(n) for n in legs))
        n_end = len(self.leg_end_names)
        if (self.leg_end is None) != (n_end == 0):
            raise ValueError("leg_end and leg_end_names go together: give both or neither")
        set_(self, "leg_end_scale", _vector(self.leg_end_scale, n_end, "leg_end_scale", 1.0))

    @property
    def leg_segments(self) -> tuple[int, ...]:
        """The number of segments of each leg (one leg: all of them)."""
        return self.legs or (self.segments,)

    @property
    def n_legs(self) -> int:
        return len(self.leg_segments)

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def n_control(self) -> int:
        return len(self.control_names)

    @property
    def intervals_per_segment(self) -> int:
        return self.intervals // self.segments


MIN_LEG = 1e-3
"""The shortest a leg may last, as a fraction of ``Problem.time_scale``."""

BOUND_RELAXATION = 1e-8
"""Every inequality is relaxed by this much (scaled units), as IPOPT's ``bound_relax_factor``:
a bound that a terminal condition makes active (a ceiling equal to the final altitude) keeps
a strictly interior slack."""


def _trailing(a, like):
    """The 1-D constant ``a`` shaped to broadcast over the last axis of ``like`` (explicitly: the
    package runs with rank promotion raising)."""
    return jnp.reshape(jnp.asarray(a, like.dtype), (1,) * (jnp.ndim(like) - 1) + (-1,))


def _bound_rows(q, lower, upper, scale):
    """``q`` (..., n) against finite bounds as rows ``<= 0``, divided by ``scale``, each relaxed by
    :data:`BOUND_RELAXATION`."""
    lo, hi = np.isfinite(lower), np.isfinite(upper)
    rows = []
    if lo.any():
        ql = q[..., lo]
        rows.append((_trailing(lower[lo], ql) - ql) / _trailing(scale[lo], ql))
    if hi.any():
        qh = q[..., hi]
        rows.append((qh - _trailing(upper[hi], qh)) / _trailing(scale[hi], qh))
    if not rows:
        return jnp.zeros(q.shape[:-1] + (0,), q.dtype)
    return jnp.concatenate(rows, axis=-1) - BOUND_RELAXATION


@dataclasses.dataclass(frozen=True, eq=False)
class Transcription:
    """A problem's multiple-shooting program and the maps between it and SI quantities."""

    problem: Problem
    program: StageProgram

    def durations(self, s):
        """The legs' durations (n_legs,) (s) of the stage variables ``s`` (one leg: the horizon)."""
        p = self.problem
        return s[-1, p.n_state + p.n_control :] * p.time_scale

    def unpack(self, s, c):
        """Stage variables to (node controls (N+1, nu), segment start states (S+1, nx), T (s)), SI."""
        p = self.problem
        nx, nu, L = p.n_state, p.n_control, p.intervals_per_segment
        first = s[:-1, nx : nx + nu][:, None, :]
        rest = c.reshape(c.shape[0], L, nu)
        nodes = jnp.concatenate([first, rest[:, :-1]], axis=1).reshape(-1, nu)
        nodes = jnp.concatenate([nodes, s[-1:, nx : nx + nu]], axis=0)
        starts = s[:, :nx]
        return nodes * _trailing(p.control_scale, nodes), starts * _trailing(p.state_scale, starts), jnp.sum(self.durations(s))

    def pack(self, node_states, node_controls, horizon):
        """SI node states (N+1, nx), node controls (N+1, nu) and horizon (s) to stage variables.

        For a problem of several legs, ``horizon`` is their durations (n_legs,) (s), or the
        horizon, shared among the legs in proportion to their intervals."""
        p = self.problem
        L = p.intervals_per_segment
        xs = jnp.asarray(node_states)[::L]
        xs = xs / _trailing(p.state_scale, xs)
        us = jnp.asarray(node_controls)
        us = us / _trailing(p.control_scale, us)
        horizon = jnp.asarray(horizon, xs.dtype)
        if horizon.ndim == 0:
            horizon = horizon * jnp.asarray(p.leg_segments, xs.dtype) / p.segments
        tau = jnp.broadcast_to(_durations(p, horizon) / p.time_scale, (xs.shape[0], p.n_legs))
        s = jnp.concatenate([xs, us[::L], tau], axis=1)
        c = us[1:].reshape(p.segments, L, -1)[:, :, :].reshape(p.segments, -1)
        return s, c


def _durations(problem: Problem, horizon):
    """The legs' durations (n_legs,) (s) of ``horizon``: the horizon itself for one leg."""
    durations = jnp.reshape(jnp.asarray(horizon), (-1,))
    if durations.shape[0] != problem.n_legs:
        raise ValueError(
            f"{problem.name} has {problem.n_legs} legs: give their durations ({problem.n_legs},) (s), not {jnp.shape(horizon)}"
        )
    return durations


def segment_clock(problem: Problem, k, horizon):
    """(interval length, start time) (s) of segment ``k`` (an integer, or an integer array) over
    ``horizon``: the horizon (s), or for a problem of several legs their durations (n_legs,) (s)."""
    p = problem
    durations = _durations(p, horizon)
    counts = np.asarray(p.leg_segments)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = jnp.asarray(k)
    later = jnp.reshape(jnp.asarray(first[1:]), (1,) * k.ndim + (-1,))  # explicit: rank promotion may raise
    leg = jnp.sum(k[..., None] >= later, axis=-1) if p.n_legs > 1 else jnp.zeros_like(k)
    L = p.intervals_per_segment
    h_int = durations[leg] / (jnp.asarray(counts, durations.dtype)[leg] * L)
    before = jnp.concatenate([jnp.zeros(1, durations.dtype), jnp.cumsum(durations)[:-1]])
    return h_int, before[leg] + (k - jnp.asarray(first)[leg]) * L * h_int


def node_times(problem: Problem, horizon):
    """The times (N+1,) (s) of the control nodes over ``horizon`` (the horizon, or the legs'
    durations: see :func:`segment_clock`)."""
    p = problem
    L = p.intervals_per_segment
    i = jnp.arange(p.intervals + 1)
    k = jnp.minimum(i // L, p.segments - 1)
    h_int, t0 = segment_clock(p, k, horizon)
    return t0 + (i - k * L) * h_int


def segment_rollout(problem: Problem, k, x0, u_nodes, horizon, data):
    """Integrate segment ``k`` from ``x0`` (SI) with node controls ``u_nodes`` (L+1, nu; SI) over
    ``horizon``: the horizon (s), or for a problem of several legs their durations (n_legs,) (s).
    Returns (end state, states at the segment's nodes (L+1, nx), running cost)."""
    p = problem
    L, M = p.intervals_per_segment, p.substeps
    h_int, t_start = segment_clock(p, k, horizon)
    dt = h_int / M
    linear = p.controls == "linear"
    running = p.running_cost

    def field(t_local, y, ua, ub, t0):
        xx, _ = y
        u = ua + (t_local / h_int) * (ub - ua) if linear else ua
        t = t0 + t_local
        cost = running(xx, u, t, data) if running is not None else jnp.zeros((), xx.dtype)
        return p.dynamics(xx, u, t, data), cost

    def substep(y, i):
        # one scan over all L * M steps (one loop to differentiate, not two nested ones)
        j, m = i // M, i % M
        ua, ub = u_nodes[j], u_nodes[j + 1]
        y = rk4_step(lambda tt, yy: field(tt, yy, ua, ub, t_start + j * h_int), m * dt, y, dt)
        return y, y[0]

    (x_end, J), every = jax.lax.scan(substep, (x0, jnp.zeros((), x0.dtype)), jnp.arange(L * M))
    states = every[M - 1 :: M]
    return x_end, jnp.concatenate([x0[None], states], axis=0), J


def transcribe(problem: Problem) -> Transcription:
    """The stage-structured program of ``problem`` (see the module docstring)."""
    p = problem
    nx, nu, L = p.n_state, p.n_control, p.intervals_per_segment
    Ts = p.time_scale
    rate_scale = np.where(np.isfinite(p.control_rate_limit), p.control_rate_limit, 1.0)
    fixed = np.array([i for i in range(nx) if i not in p.initial_free], dtype=int)

    def node_rows(x, u, t, data, given=None):
        """Control bounds and path constraints at nodes; the path rows of the node ``given`` (the
        initial state, which is not optimised) are held at -1."""
        rows = [_bound_rows(u, p.control_lower, p.control_upper, p.control_scale)]
        if p.path is not None:
            q = jax.vmap(p.path, in_axes=(0, 0, 0, None))(x, u, t, data)
            path_rows = _bound_rows(q, p.path_lower, p.path_upper, p.path_scale)
            if given is not None:
                path_rows = jnp.where(given[:, None], -1.0, path_rows)
            rows.append(path_rows)
        return jnp.concatenate(rows, axis=-1)

    m = p.n_legs
    n_s = nx + nu + m
    counts = np.asarray(p.leg_segments)
    leg_starts = np.zeros(p.segments, bool)
    leg_starts[np.cumsum(counts)[:-1]] = True  # the segments whose first node ends the leg before
    leg_of = np.repeat(np.arange(m), counts)
    ends = p.leg_end is not None

    def leg_end_rows(x, u, t, leg, data):
        c = jnp.asarray(p.leg_end(x, u, t, jnp.asarray(leg), data), x.dtype)
        return c / jnp.asarray(p.leg_end_scale, x.dtype) - BOUND_RELAXATION

    def stage(k, v, data):
        xs, us = jnp.asarray(p.state_scale, v.dtype), jnp.asarray(p.control_scale, v.dtype)  # not float64 constants
        s, c = v[:n_s], v[n_s:]
        x0 = s[:nx] * xs
        u_nodes = jnp.concatenate([s[nx : nx + nu][None], c.reshape(L, nu)], axis=0) * us[None]
        durations = s[nx + nu :] * Ts
        x_end, states, J = segment_rollout(p, k, x0, u_nodes, durations, data)
        h_int, t0 = segment_clock(p, k, durations)
        t_nodes = t0 + jnp.arange(L) * h_int
        given = (k == 0) & (jnp.arange(L) == 0) if not p.initial_free else None
        g = [node_rows(states[:-1], u_nodes[:-1], t_nodes, data, given).ravel()]
        if np.isfinite(p.control_rate_limit).any():
            rate = (u_nodes[1:] - u_nodes[:-1]) / h_int
            g.append(_bound_rows(rate, -p.control_rate_limit, p.control_rate_limit, rate_scale).ravel())
        if ends and m > 1:  # the end of the leg before, where this segment starts one
            rows = leg_end_rows(x0, u_nodes[0], t0, jnp.maximum(jnp.asarray(leg_of)[k] - 1, 0), data)
            g.append(jnp.where(jnp.asarray(leg_starts)[k], rows, -1.0))
        s_next = jnp.concatenate([x_end / xs, c[-nu:], s[nx + nu :]])
        return s_next, jnp.concatenate(g), J / p.cost_scale

    def terminal(s, data):
        xs, us = jnp.asarray(p.state_scale, s.dtype), jnp.asarray(p.control_scale, s.dtype)
        durations = s[nx + nu :] * Ts
        x, u, T = s[:nx] * xs, s[nx : nx + nu] * us, jnp.sum(durations)
        if p.terminal is not None:
            e = jnp.asarray(p.terminal(x, u, T, data), s.dtype) / jnp.asarray(p.terminal_scale, s.dtype)
        else:
            e = jnp.zeros((0,), s.dtype)
        g = [node_rows(x[None], u[None], T[None], data).ravel()]
        if ends:
            g.append(leg_end_rows(x, u, T, m - 1, data))
        if p.horizon is None:
            g.append(_bound_rows(T[None], np.array([p.horizon_bounds[0]]), np.array([p.horizon_bounds[1]]), np.array([Ts])))
        if m > 1:
            g.append(_bound_rows(durations, np.full(m, MIN_LEG * Ts), np.full(m, np.inf), np.full(m, Ts)))
        cost = jnp.zeros((), s.dtype)
        if p.minimize_time:
            cost = cost + T
        if p.terminal_cost is not None:
            cost = cost + p.terminal_cost(x, u, T, data)
        return e, jnp.concatenate(g), cost / p.cost_scale

    def initial(s, data):
        xs = jnp.asarray(p.state_scale, s.dtype)
        x0 = jnp.asarray(p.initial_state(data), s.dtype)
        r = [s[fixed] - x0[fixed] / xs[fixed]]
        if p.initial_control is not None:
            us = jnp.asarray(p.control_scale, s.dtype)
            r.append(s[nx : nx + nu] - jnp.asarray(p.initial_control(data), s.dtype) / us)
        if p.horizon is not None:
            r.append(jnp.sum(s[nx + nu :], keepdims=True) - p.horizon / Ts)
        return jnp.concatenate(r)

    program = StageProgram(stage, terminal, initial, p.segments, n_s, L * nu)
    return Transcription(problem, program)
