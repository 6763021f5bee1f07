"""Solving a :class:`~jaxflight.optimize.Problem`: the host loop, results, checkpoints.

:func:`solve` runs the jitted interior-point iteration in chunks, shows a
progress bar (iteration, objective, constraint violation), writes a checkpoint
between chunks when asked, and returns a :class:`Solution` in SI units.
:func:`solve_batch` solves a batch of problems (a batch of ``data``) in one
vmapped program.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight.optimize import _solver
from jaxflight.optimize._problem import MIN_LEG, Problem, Transcription, node_times, segment_rollout, transcribe
from jaxflight.optimize._solver import Options, SolveStatus

_COMPILED: dict[int, tuple[Problem, Transcription, Any]] = {}


def _compiled(problem: Problem):
    """The transcription of ``problem`` and its jitted (single, batched) chunk functions, made once."""
    entry = _COMPILED.get(id(problem))
    if entry is None or entry[0] is not problem:
        tr = transcribe(problem)
        program = tr.program

        def start(states, controls, horizon, data, options):
            s, c = tr.pack(states, controls, horizon)
            return _solver.initial_state(program, s, c, data, options)

        def chunk(state, data, options, n):
            return _solver.advance(program, data, options, state, n)

        def finish(state, data):
            return _finish(problem, tr, state.x.s, state.x.c, data)

        # one compiled program each, so that a first solve compiles these four and nothing eager
        fns = {
            "start": jax.jit(start, static_argnums=4),
            "chunk": jax.jit(chunk, static_argnums=2),
            "finish": jax.jit(finish),
            "start_batch": jax.jit(jax.vmap(start, in_axes=(0, 0, 0, 0, None)), static_argnums=4),
            "chunk_batch": jax.jit(jax.vmap(chunk, in_axes=(0, 0, None, None)), static_argnums=2),
            "finish_batch": jax.jit(jax.vmap(finish)),
        }
        entry = (problem, tr, fns)
        _COMPILED[id(problem)] = entry
    return entry[1], entry[2]


@dataclasses.dataclass(frozen=True)
class Solution:
    """An optimal-control solution (SI units).

    Attributes:
        time: node times (N+1,) (s).
        states: states at the nodes (N+1, n_state), integrated from the initial state
            through every segment (continuous to the solver's tolerance).
        controls: controls at the nodes (N+1, n_control).
        horizon: the horizon T (s).
        objective: the cost (unscaled).
        status: a :class:`SolveStatus`.
        iterations: interior-point iterations.
        max_violation, rms_violation: of the scaled constraints at the end.
        optimality: scaled dual infeasibility at the end.
        history: per-iteration objective (scaled), violations, optimality, mu, step.
        worst_constraint: the name of the most violated constraint and its scaled value.
        solve_seconds: wall time of the solve, compilation included.
        problem_name: the problem's name.
        leg_durations: the legs' durations (n_legs,) (s) of a problem of several legs
            (:attr:`Problem.legs`); for one leg, the horizon alone.
    """

    time: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    horizon: float
    objective: float
    status: SolveStatus
    iterations: int
    max_violation: float
    rms_violation: float
    optimality: float
    history: dict
    worst_constraint: tuple[str, float]
    solve_seconds: float
    problem_name: str = ""
    leg_durations: np.ndarray | None = None

    @property
    def converged(self) -> bool:
        return self.status == SolveStatus.CONVERGED

    def message(self) -> str:
        """One line: status, objective, violation and the most violated constraint."""
        name, value = self.worst_constraint
        text = (
            f"{self.problem_name}: {self.status.name.lower().replace('_', ' ')} after {self.iterations} iterations; "
            f"objective {self.objective:.6g}, horizon {self.horizon:.6g} s, max violation {self.max_violation:.2e}"
        )
        if not self.converged:
            text += f"; most violated: {name} ({value:.3g} scaled)"
        return text


def _constraint_names(problem: Problem) -> tuple[list[str], list[str]]:
    """Names of the equality rows and of the inequality rows, in the solver's order."""
    p = problem
    L, S, nx = p.intervals_per_segment, p.segments, p.n_state
    fixed = [i for i in range(nx) if i not in p.initial_free]
    eq = [f"initial {p.state_names[i]}" for i in fixed]
    eq += [f"initial {n}" for n in p.control_names] if p.initial_control is not None else []
    eq += ["fixed horizon"] if p.horizon is not None else []
    legs = ["horizon copy"] if p.n_legs == 1 else [f"duration of leg {i + 1} copy" for i in range(p.n_legs)]
    stage_state = list(p.state_names) + [f"{n} (node continuity)" for n in p.control_names] + legs
    for k in range(S):
        eq += [f"continuity of {n} at segment {k + 1}/{S}" for n in stage_state]
    eq += [f"terminal {n}" for n in p.terminal_names]

    def rows(names, lower, upper):
        return [f"{n} >= {lo:g}" for n, lo in zip(names, lower) if np.isfinite(lo)] + [
            f"{n} <= {hi:g}" for n, hi in zip(names, upper) if np.isfinite(hi)
        ]

    node = rows(p.control_names, p.control_lower, p.control_upper) + rows(p.path_names, p.path_lower, p.path_upper)
    rate = rows([f"rate of {n}" for n in p.control_names], -p.control_rate_limit, p.control_rate_limit)
    ends = [f"{n} <= 0" for n in p.leg_end_names]
    starts = set(np.cumsum(p.leg_segments)[:-1].tolist())
    ineq = []
    for k in range(S):
        for j in range(L):
            ineq += [f"{r} at node {k * L + j}" for r in node]
        for j in range(L):
            ineq += [f"{r} in interval {k * L + j}" for r in rate]
        if ends and p.n_legs > 1:
            leg = int(np.searchsorted(np.cumsum(p.leg_segments), k, side="right"))
            ineq += [f"{r} at the end of leg {leg}" if k in starts else f"(no leg ends at segment {k + 1}) {r}" for r in ends]
    ineq += [f"{r} at node {p.intervals}" for r in node]
    ineq += [f"{r} at the end of leg {p.n_legs}" for r in ends]
    if p.horizon is None:
        ineq += rows(["horizon"], [p.horizon_bounds[0]], [p.horizon_bounds[1]])
    if p.n_legs > 1:
        ineq += [f"duration of leg {i + 1} >= {MIN_LEG * p.time_scale:g}" for i in range(p.n_legs)]
    return eq, ineq


def _worst(problem: Problem, eq: np.ndarray, ineq: np.ndarray) -> tuple[str, float]:
    """The most violated constraint's name and scaled value, of the equality residuals ``eq`` and
    the inequality values ``ineq`` (violated where positive)."""
    eq_names, ineq_names = _constraint_names(problem)
    best = ("none", 0.0)
    if eq.size:
        i = int(np.nanargmax(np.abs(eq)))
        best = (eq_names[i], float(eq[i]))
    if ineq.size:
        j = int(np.nanargmax(ineq))
        if ineq[j] > abs(best[1]):
            best = (ineq_names[j], float(ineq[j]))
    return best


def guess_linear(problem: Problem, data, final_state, controls, horizon=None):
    """An initial guess: states straight from the initial state to ``final_state`` (SI), the
    controls (SI, (n_control,) or (N+1, n_control)) as given, the horizon (s; default the
    problem's fixed horizon or its ``time_scale``)."""
    p = problem
    x0 = jnp.asarray(p.initial_state(data))
    w = jnp.linspace(0.0, 1.0, p.intervals + 1)[:, None]
    states = x0[None] + w * (jnp.asarray(final_state, x0.dtype) - x0)[None]
    u = jnp.broadcast_to(jnp.asarray(controls, x0.dtype), (p.intervals + 1, p.n_control))
    T = p.horizon if p.horizon is not None else (horizon if horizon is not None else p.time_scale)
    return states, u, T


def guess_from(problem: Problem, solution):
    """An initial guess for ``problem`` from an earlier ``solution`` (a :class:`Solution`, or any
    object with ``time`` (n,) s, ``states`` (n, n_state) and ``controls`` (n, n_control), SI), e.g.
    of a coarser transcription of the same problem: its states and controls interpolated linearly
    onto ``problem``'s nodes, its horizon kept (for a problem of several legs, the solution's
    ``leg_durations``). A finer transcription (more RK4 steps per interval,
    or more intervals) then starts next to its optimum; solve it with a small ``Options.mu_init``
    (1e-3), so that the barrier does not push it away from its active bounds first."""
    t, x, u = (np.asarray(getattr(solution, k), float) for k in ("time", "states", "controls"))
    if t.ndim != 1 or x.shape != (t.size, problem.n_state) or u.shape != (t.size, problem.n_control):
        raise ValueError(
            f"the solution to start from has times {t.shape}, states {x.shape} and controls {u.shape}; {problem.name} needs "
            f"(n,), (n, {problem.n_state}) and (n, {problem.n_control}): another problem's"
        )  # fmt: skip
    if t.size < 2 or not np.all(np.diff(t) > 0) or not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise ValueError("the solution to start from needs increasing times and finite states and controls")
    horizon = float(t[-1] - t[0])
    if problem.n_legs > 1:
        legs = getattr(solution, "leg_durations", None)
        legs = None if legs is None else np.asarray(legs, float)
        if legs is None or legs.shape != (problem.n_legs,) or not abs(float(np.sum(legs)) - horizon) <= 1e-9 * horizon:
            raise ValueError(f"{problem.name} has {problem.n_legs} legs: the solution to start from needs their durations "
                             f"(leg_durations, ({problem.n_legs},) s, summing to its horizon), got {legs}")  # fmt: skip
        nodes = t[0] + np.asarray(node_times(problem, legs))
        horizon = legs
    else:
        nodes = t[0] + np.linspace(0.0, horizon, problem.intervals + 1)
    states = np.stack([np.interp(nodes, t, x[:, i]) for i in range(problem.n_state)], axis=1)
    controls = np.stack([np.interp(nodes, t, u[:, i]) for i in range(problem.n_control)], axis=1)
    return states, controls, horizon if problem.horizon is None else problem.horizon


def _check_guess(problem: Problem, states, controls, horizon):
    p = problem
    states, controls = np.asarray(states), np.asarray(controls)
    if states.shape[-2:] != (p.intervals + 1, p.n_state):
        raise ValueError(f"guess states must have shape (..., {p.intervals + 1}, {p.n_state}), got {states.shape}")
    if controls.shape[-2:] != (p.intervals + 1, p.n_control):
        raise ValueError(f"guess controls must have shape (..., {p.intervals + 1}, {p.n_control}), got {controls.shape}")
    for name, a in (("states", states), ("controls", controls), ("horizon", np.asarray(horizon))):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"guess {name} hold NaN or inf")


def _trajectory(problem: Problem, tr: Transcription, s, c, data):
    """Node times, states (integrated segment by segment from the solved start states), controls."""
    nodes_u, starts, T = tr.unpack(s, c)
    L = problem.intervals_per_segment
    u_seg = jnp.concatenate([nodes_u[:-1].reshape(problem.segments, L, -1), nodes_u[L::L][:, None]], axis=1)
    ks = jnp.arange(problem.segments)
    durations = tr.durations(s)
    _, states, _ = jax.vmap(segment_rollout, in_axes=(None, 0, 0, 0, None, None))(problem, ks, starts[:-1], u_seg, durations, data)
    node_states = jnp.concatenate([states[:, :-1].reshape(-1, problem.n_state), states[-1, -1:]], axis=0)
    return node_times(problem, tr.durations(s)), node_states, nodes_u, T


def _finish(problem: Problem, tr: Transcription, s, c, data) -> dict:
    """What a :class:`Solution` reports of the iterate ``(s, c)``: the scaled objective, the
    equality residuals and inequality values (scaled), and the trajectory."""
    ev = _solver.evaluate(tr.program, s, c, data)
    t, states, controls, T = _trajectory(problem, tr, s, c, data)
    return {"objective": _solver._objective(ev), "eq": _solver._equalities(ev, s), "ineq": jnp.concatenate([ev.g.ravel(), ev.gT]),
            "time": t, "states": states, "controls": controls, "horizon": T, "legs": tr.durations(s)}  # fmt: skip


def _solution(problem, state, finished: dict, seconds) -> Solution:
    """The :class:`Solution` of a final solver ``state`` and its :func:`_finish` (NumPy)."""
    f = {k: np.asarray(v) for k, v in finished.items()}
    n = int(state.iteration)
    history = {k: np.asarray(v)[: max(n, 1)] for k, v in state.history._asdict().items()}
    status = SolveStatus(int(state.status))
    if status == SolveStatus.RUNNING:
        status = SolveStatus.ITERATION_LIMIT
    objective = float(f["objective"]) * problem.cost_scale
    eq, ineq = f["eq"], f["ineq"]
    viol = np.concatenate([eq, np.maximum(ineq, 0.0)])
    t, states, controls, T = f["time"], f["states"], f["controls"], f["horizon"]
    return Solution(
        time=np.asarray(t), states=np.asarray(states), controls=np.asarray(controls), horizon=float(T),
        objective=objective, status=status, iterations=n,
        max_violation=float(np.max(np.abs(viol))) if viol.size else 0.0,
        rms_violation=float(np.sqrt(np.mean(viol**2))) if viol.size else 0.0,
        optimality=float(history["optimality"][-1]) if n else float("nan"), history=history,
        worst_constraint=_worst(problem, eq, ineq), solve_seconds=seconds, problem_name=problem.name,
        leg_durations=np.asarray(f["legs"]),
    )  # fmt: skip


def _check_options(options: Options) -> Options:
    if not isinstance(options, Options):
        raise TypeError(f"options must be jaxflight.optimize.Options, got {type(options).__name__}")
    if options.hessian not in ("exact", "bfgs"):
        raise ValueError(f"Options.hessian must be 'exact' or 'bfgs', got {options.hessian!r}")
    return options


def save_checkpoint(path: Path, state) -> None:
    """Write the PyTree ``state`` to the ``.npz`` ``path`` atomically (a temporary file, renamed)."""
    leaves = jax.tree.leaves(state)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, *[np.asarray(leaf) for leaf in leaves])
    os.replace(tmp, path)


def load_checkpoint(path: Path, like):
    """The PyTree written by :func:`save_checkpoint` at ``path``, in the structure and dtypes of
    ``like``; ``ValueError`` if its leaves do not match (another problem or setting)."""
    with np.load(path) as f:
        arrays = [f[f"arr_{i}"] for i in range(len(f.files))]
    leaves, treedef = jax.tree.flatten(like)
    if len(arrays) != len(leaves) or any(a.shape != np.shape(b) for a, b in zip(arrays, leaves)):
        raise ValueError(f"{path}: the checkpoint belongs to another problem or solver setting; delete it to start afresh")
    return jax.tree.unflatten(treedef, [jnp.asarray(a, jnp.asarray(b).dtype) for a, b in zip(arrays, leaves)])


def solve(
    problem: Problem,
    guess,
    data=None,
    *,
    options: Options | None = None,
    chunk: int = 10,
    progress: bool = True,
    checkpoint: str | os.PathLike | None = None,
) -> Solution:
    """Solve ``problem`` from ``guess`` = (node states (N+1, n_state), node controls
    (N+1, n_control), horizon (s)), all SI (see :func:`guess_linear`).

    Args:
        data: the PyTree the problem's functions read.
        options: solver settings (:class:`Options`; default ``Options.for_dtype`` of the guess:
            tolerances 1e-8 in float64, 1e-5 in float32).
        chunk: iterations per jitted call, between which progress is shown and the checkpoint written.
        progress: show a progress bar (tqdm) with iteration, objective and violation.
        checkpoint: a ``.npz`` path: written after every chunk; a solve that finds it resumes
            from it (and it is removed once the solve ends).

    Returns:
        a :class:`Solution`; ``solution.status`` says whether it converged. A solve that does
        not converge returns its last iterate with its status, never raises.
    """
    states, controls, horizon = guess
    options = _check_options(options or Options.for_dtype(jnp.asarray(states).dtype))
    _check_guess(problem, states, controls, horizon)
    _, fns = _compiled(problem)
    t0 = time.perf_counter()
    dtype = jnp.asarray(states).dtype
    state = fns["start"](jnp.asarray(states), jnp.asarray(controls, dtype), jnp.asarray(horizon, dtype), data, options)
    path = Path(checkpoint) if checkpoint is not None else None
    if path is not None and path.exists():
        state = load_checkpoint(path, state)
    bar = _progress(problem, options, progress)
    while int(state.status) == SolveStatus.RUNNING:
        state = fns["chunk"](state, data, options, jnp.asarray(chunk))
        _show(bar, state, problem)
        if path is not None:
            save_checkpoint(path, state)
    if bar is not None:
        bar.close()
    finished = jax.device_get(fns["finish"](state, data))
    solution = _solution(problem, state, finished, time.perf_counter() - t0)
    if path is not None and path.exists():
        path.unlink()
    return solution


def solve_batch(problem: Problem, guesses, data, *, options: Options | None = None, chunk: int = 10, progress: bool = True):
    """Solve a batch of problems (``data`` and ``guesses`` batched on their leading axis) in one
    vmapped program. Returns a list of :class:`Solution` (one per problem; ``solve_seconds`` is
    the whole batch's)."""
    states, controls, horizon = guesses
    options = _check_options(options or Options.for_dtype(jnp.asarray(states).dtype))
    _check_guess(problem, states, controls, np.asarray(horizon))
    _, fns = _compiled(problem)
    t0 = time.perf_counter()
    dtype = jnp.asarray(states).dtype
    state = fns["start_batch"](jnp.asarray(states), jnp.asarray(controls, dtype), jnp.asarray(horizon, dtype), data, options)
    bar = _progress(problem, options, progress)
    while bool(np.any(np.asarray(state.status) == SolveStatus.RUNNING)):
        state = fns["chunk_batch"](state, data, options, jnp.asarray(chunk))
        if bar is not None:
            done = int(np.sum(np.asarray(state.status) != SolveStatus.RUNNING))
            bar.n = int(np.max(np.asarray(state.iteration)))
            bar.set_postfix_str(f"{done}/{np.shape(state.status)[0]} done")
            bar.refresh()
    if bar is not None:
        bar.close()
    finished = jax.device_get(fns["finish_batch"](state, data))
    seconds = time.perf_counter() - t0
    n = np.shape(state.status)[0]
    state = jax.device_get(state)
    return [_solution(problem, jax.tree.map(lambda a: a[i], state), jax.tree.map(lambda a: a[i], finished), seconds) for i in range(n)]


def _progress(problem, options, enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=options.max_iter, desc=f"optimize {problem.name}", unit="it", leave=False)


def _show(bar, state, problem):
    if bar is None:
        return
    i = int(state.iteration)
    h = state.history
    last = max(i - 1, 0)
    bar.n = i
    bar.set_postfix_str(
        f"objective {float(h.objective[last]) * problem.cost_scale:.6g}, violation {float(h.max_violation[last]):.1e}"
    )
    bar.refresh()
