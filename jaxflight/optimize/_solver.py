"""A primal-dual interior-point method for stage-structured nonlinear programs.

The program (every quantity scaled to order one by the transcription):

    minimise    sum_k l_k(v_k) + l_S(s_S),          v_k = (s_k, c_k), k = 0..S-1
    subject to  r0(s_0) = 0                           (initial conditions)
                s_{k+1} = phi_k(v_k)                  (continuity of the shooting segments)
                e(s_S) = 0                            (terminal conditions)
                g_k(v_k) <= 0,  g_S(s_S) <= 0         (path, bounds, rates)

is solved as IPOPT does in outline (Waechter & Biegler, Math. Prog. 106, 2006):
slacks on the inequalities, a log barrier whose weight mu falls as each barrier
problem is solved, Newton steps on the perturbed KKT conditions with IPOPT's
inertia correction, least-squares initial multipliers and the
fraction-to-the-boundary rule and IPOPT's filter line search (without its
second-order correction and restoration phase). What is particular here:

* the Newton system is block tridiagonal in the stages and is solved by block
  elimination over the stages (a ``lax.scan``; one small LU per stage), so an
  iteration costs O(S) and vmaps over a batch of problems;
* each stage's Hessian of the Lagrangian is exact (forward over reverse
  differentiation of the stage function; ``Options.hessian="exact"``) or a damped
  BFGS approximation kept per stage (``"bfgs"``: the partitioned quasi-Newton
  update of multiple-shooting SQP, Bock & Plitt 1984, with Powell's damping),
  which needs only the forward-mode Jacobians; the inertia of the Newton matrix
  is counted block by block and corrected as IPOPT does;
* everything is pure JAX: ``jit``, ``vmap`` over problems, any device.

The iteration runs in chunks (:func:`advance`) so that a host loop can show
progress and write checkpoints between them.
"""

from __future__ import annotations

import enum
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl


class SolveStatus(enum.IntEnum):
    """How a solve ended."""

    RUNNING = 0
    """Not finished (a chunk of iterations ended before the solve did)."""
    CONVERGED = 1
    """The KKT conditions hold to the tolerances."""
    ITERATION_LIMIT = 2
    """The iteration limit was reached before convergence."""
    INFEASIBLE = 3
    """The constraint violation stopped falling while still above tolerance:
    locally infeasible (or too hard from this initial guess)."""
    NONFINITE = 4
    """A function or derivative became NaN or infinite; the last finite iterate is kept."""


INERTIA_ZERO = 1e-14
"""Eigenvalues of a block below this fraction of its largest count as zero (a singular block);
larger values misjudge well-posed blocks whose Schur complements are small beside their slack terms."""


class StageProgram(NamedTuple):
    """A stage-structured program (see the module docstring). All callables are pure.

    stage(k, v, data) -> (s_next (ns,), g (ng,), cost ()): stage ``k``'s segment.
    terminal(s, data) -> (e (ne,), g (ngT,), cost ()).
    initial(s, data) -> r0 (n0,), affine in ``s``.
    """

    stage: Callable
    terminal: Callable
    initial: Callable
    n_stages: int
    n_state: int
    n_control: int


class Options(NamedTuple):
    """Solver settings (scaled units)."""

    tol: float = 1e-8
    """Tolerance on the scaled KKT error (dual infeasibility, complementarity)."""
    constraint_tol: float = 1e-8
    """Tolerance on the largest scaled constraint violation."""
    max_iter: int = 300
    mu_init: float = 0.1
    regularization_init: float = 1e-4
    """First multiple of the identity added to the Hessian when the Newton matrix has the wrong
    inertia (IPOPT's delta_w^0); later attempts grow it by 8 (100 the first time)."""
    stall_iterations: int = 25
    """Iterations over which a violation that falls by less than 1 % means infeasible."""
    hessian: str = "exact"
    """``"exact"``: each stage's Lagrangian Hessian by forward over reverse differentiation;
    ``"bfgs"``: a damped BFGS approximation per stage from the forward-mode Jacobians (cheaper
    iterations, usually more of them; for models whose second derivatives are costly)."""

    @classmethod
    def for_dtype(cls, dtype, **changes) -> "Options":
        """The default settings for a solve in ``dtype``: float32 tolerances of 1e-5 (its round-off
        leaves the scaled KKT error near 1e-6), float64 ones of 1e-8."""
        import numpy as np

        if np.dtype(dtype) == np.float32:
            changes = {"tol": 1e-5, "constraint_tol": 1e-5, **changes}
        return cls(**changes)


class Iterate(NamedTuple):
    s: jnp.ndarray  # (S+1, ns)
    c: jnp.ndarray  # (S, nc)
    lam0: jnp.ndarray  # (n0,)
    lam: jnp.ndarray  # (S, ns)
    lamT: jnp.ndarray  # (ne,)
    sig: jnp.ndarray  # (S, ng)
    nu: jnp.ndarray  # (S, ng)
    sigT: jnp.ndarray  # (ngT,)
    nuT: jnp.ndarray  # (ngT,)


class History(NamedTuple):
    """Per-iteration records (NaN beyond the last iteration)."""

    objective: jnp.ndarray
    max_violation: jnp.ndarray
    rms_violation: jnp.ndarray
    optimality: jnp.ndarray
    """Scaled dual infeasibility: the first-order optimality measure."""
    complementarity: jnp.ndarray
    mu: jnp.ndarray
    step: jnp.ndarray
    regularization: jnp.ndarray
    """The multiple of the identity added to the Hessian (0: none)."""
    max_step: jnp.ndarray
    """The largest step the fraction-to-the-boundary rule allowed."""


FILTER_SIZE = 64
"""Entries the line-search filter holds (the oldest is replaced when it is full)."""


class Filter(NamedTuple):
    """IPOPT's line-search filter: pairs (constraint violation, barrier objective) that a trial
    point must not be dominated by, and the violation's upper and switching limits."""

    theta: jnp.ndarray
    phi: jnp.ndarray
    next: jnp.ndarray
    theta_max: jnp.ndarray
    theta_min: jnp.ndarray


class QuasiNewton(NamedTuple):
    """The per-stage BFGS approximations and the point and Jacobians they were last updated at."""

    B: jnp.ndarray  # (S, nv, nv)
    BT: jnp.ndarray  # (ns, ns)
    v: jnp.ndarray  # (S, nv)
    sS: jnp.ndarray  # (ns,)
    jac: jnp.ndarray  # (S, n_out, nv)
    jacT: jnp.ndarray  # (n_outT, ns)
    started: jnp.ndarray  # (S + 1,) bool: the approximation has been scaled by a first update


class SolverState(NamedTuple):
    x: Iterate
    mu: jnp.ndarray
    delta: jnp.ndarray
    """The Hessian regularisation of the last iteration (0: none was needed)."""
    filter: Filter
    iteration: jnp.ndarray
    status: jnp.ndarray
    history: History
    qn: QuasiNewton | None = None
    """The BFGS approximations (``Options.hessian="bfgs"``); None with exact Hessians."""


class Evaluation(NamedTuple):
    s_next: jnp.ndarray
    g: jnp.ndarray
    cost: jnp.ndarray
    e: jnp.ndarray
    gT: jnp.ndarray
    costT: jnp.ndarray
    r0: jnp.ndarray


def _evaluate(program: StageProgram, s, c, data) -> Evaluation:
    ks = jnp.arange(program.n_stages)
    v = jnp.concatenate([s[:-1], c], axis=1)
    s_next, g, cost = jax.vmap(program.stage, in_axes=(0, 0, None))(ks, v, data)
    e, gT, costT = program.terminal(s[-1], data)
    return Evaluation(s_next, g, cost, e, gT, costT, program.initial(s[0], data))


def _equalities(ev: Evaluation, s) -> jnp.ndarray:
    return jnp.concatenate([ev.r0, (ev.s_next - s[1:]).ravel(), ev.e])


def _inequality_residual(ev: Evaluation, x: Iterate) -> jnp.ndarray:
    return jnp.concatenate([(ev.g + x.sig).ravel(), ev.gT + x.sigT])


def _objective(ev: Evaluation) -> jnp.ndarray:
    return jnp.sum(ev.cost) + ev.costT


def _value_and_jacobian(fn, v):
    """``fn(v)`` and its Jacobian by forward mode, the value computed once."""
    basis = jnp.eye(v.shape[0], dtype=v.dtype)
    value, columns = jax.vmap(lambda t: jax.jvp(fn, (v,), (t,)), out_axes=(None, 1))(basis)
    return value, columns


def _jacobian_and_hessian(outputs, multipliers, v):
    """``outputs(v)``, its Jacobian and the Hessian of ``multipliers @ outputs(v)``, in one
    forward-over-reverse pass (the Jacobian is the tangent of the primal outputs, so it needs
    no pass of its own)."""

    def value_and_gradient(vv):
        out, pullback = jax.vjp(outputs, vv)
        return out, pullback(multipliers)[0]

    basis = jnp.eye(v.shape[0], dtype=v.dtype)
    (out, _), (jac, hess) = jax.vmap(lambda t: jax.jvp(value_and_gradient, (v,), (t,)), out_axes=(None, 1))(basis)
    return out, jac, hess


def _stage_multipliers(x: Iterate):
    """The multipliers of each stage's outputs (s_next, g, cost) and of the terminal ones."""
    one = jnp.ones((x.lam.shape[0], 1), x.lam.dtype)
    return jnp.concatenate([x.lam, x.nu, one], axis=1), jnp.concatenate([x.lamT, x.nuT, one[0]])


def _derivatives(program: StageProgram, x: Iterate, data, exact: bool = True):
    """Values, Jacobians and (``exact``) Lagrangian Hessians of every stage and of the terminal
    stage; without ``exact`` the Hessians are None and only forward mode runs."""
    S = program.n_stages
    ks = jnp.arange(S)
    v = jnp.concatenate([x.s[:-1], x.c], axis=1)
    m, mT = _stage_multipliers(x)

    def stage_all(k, vk, mk):
        def outputs(vv):
            s_next, g, cost = program.stage(k, vv, data)
            return jnp.concatenate([s_next, g, cost[None]])

        return _jacobian_and_hessian(outputs, mk, vk) if exact else (*_value_and_jacobian(outputs, vk), None)

    out, jac, hess = jax.vmap(stage_all)(ks, v, m)

    def terminal_all(sS):
        def outputs(ss):
            e, g, cost = program.terminal(ss, data)
            return jnp.concatenate([e, g, cost[None]])

        return _jacobian_and_hessian(outputs, mT, sS) if exact else (*_value_and_jacobian(outputs, sS), None)

    outT, jacT, hessT = terminal_all(x.s[-1])
    r0 = program.initial(x.s[0], data)
    C0 = jax.jacfwd(lambda s0: program.initial(s0, data))(x.s[0])
    return out, jac, hess, outT, jacT, hessT, r0, C0


def _bfgs(B, step, change, started):
    """One damped BFGS update of ``B`` (n, n) with the step ``step`` and gradient change
    ``change``: Powell's damping keeps it positive definite, and the first update of a stage
    starts from (y'y / s'y) I (Shanno and Phua). A negligible step leaves ``B`` as it is."""
    yy, sy_raw = change @ change, step @ change
    first = ~started & (sy_raw > 0) & (yy > 0)
    Bk = B * jnp.where(first, yy / jnp.where(first, sy_raw, 1.0), 1.0)
    Bs = Bk @ step
    sBs = step @ Bs
    damped = sy_raw < 0.2 * sBs
    theta = jnp.where(damped, 0.8 * sBs / jnp.where(damped, sBs - sy_raw, 1.0), 1.0)
    y = theta * change + (1.0 - theta) * Bs
    sy = step @ y
    usable = (step @ step > 1e-24) & (sBs > 0) & (sy > 0) & jnp.isfinite(sy) & jnp.isfinite(sBs)
    new = Bk - jnp.outer(Bs, Bs) / jnp.where(usable, sBs, 1.0) + jnp.outer(y, y) / jnp.where(usable, sy, 1.0)
    return jnp.where(usable, 0.5 * (new + new.T), B), started | usable


def _quasi_newton(qn: QuasiNewton, x: Iterate, jac, jacT):
    """The BFGS approximations updated to the current point, with the gradient change of each
    stage's Lagrangian between the last point and this one at the current multipliers."""
    v = jnp.concatenate([x.s[:-1], x.c], axis=1)
    m, mT = _stage_multipliers(x)
    change = jnp.einsum("koi,ko->ki", jac - qn.jac, m)
    changeT = (jacT - qn.jacT).T @ mT
    B, started = jax.vmap(_bfgs)(qn.B, v - qn.v, change, qn.started[:-1])
    BT, startedT = _bfgs(qn.BT, x.s[-1] - qn.sS, changeT, qn.started[-1])
    return QuasiNewton(B, BT, v, x.s[-1], jac, jacT, jnp.concatenate([started, startedT[None]]))


def _split(program, out, jac, outT, jacT, ng, ne):
    ns = program.n_state
    s_next, g, cost = out[:, :ns], out[:, ns : ns + ng], out[:, -1]
    A, G, dl = jac[:, :ns], jac[:, ns : ns + ng], jac[:, -1]
    e, gT, costT = outT[:ne], outT[ne:-1], outT[-1]
    E, GT, dlT = jacT[:ne], jacT[ne:-1], jacT[-1]
    return (s_next, g, cost, e, gT, costT), (A, G, dl, E, GT, dlT)


def _lagrangian_gradients(program, x, A, G, dl, E, GT, dlT, C0):
    """Gradient of the Lagrangian with respect to every v_k and to s_S."""
    ns = program.n_state
    grad = dl + jnp.einsum("kij,ki->kj", A, x.lam) + jnp.einsum("kij,ki->kj", G, x.nu)
    coupling = jnp.concatenate([jnp.zeros((1, ns), grad.dtype), x.lam[:-1]], axis=0)
    grad = grad.at[:, :ns].add(-coupling)
    grad = grad.at[0, :ns].add(C0.T @ x.lam0)
    gradT = dlT + E.T @ x.lamT + GT.T @ x.nuT - x.lam[-1]
    return grad, gradT


def _solve_blocks(program, Q, q, A, d, QT, qT, E, e, C0, r0, delta_c=0.0):
    """Solve the block-tridiagonal Newton system by elimination over the stages.

    The unknowns are grouped per stage as (dlam0, dv_0), (dlam_{k-1}, dv_k) for 0 < k < S and
    (dlam_{S-1}, ds_S, dlamT): each group holds a stage's variables and the multipliers of the
    constraints that fix its start, so that every group's matrix is nonsingular whenever the
    stage Hessians are positive definite and the initial and terminal constraints have full
    rank (a segment may have fewer controls than states). Eliminating the groups in order is a
    Riccati recursion; one LU per stage.

    Returns (dv (S, nv), dsS (ns,), dlam0, dlam (S, ns), dlamT) and the numbers of positive and
    negative eigenvalues of the whole matrix (the sums over the eliminated blocks, by Haynsworth's
    inertia additivity).
    """
    ns, nc = program.n_state, program.n_control
    nv = ns + nc
    n0, ne = r0.shape[0], e.shape[0]
    dtype = Q.dtype
    pick = jnp.concatenate([jnp.eye(ns, dtype=dtype), jnp.zeros((ns, nc), dtype)], axis=1)  # s_k out of v_k

    def block(first, n_first, Qk):
        """[[-delta_c I, first], [first^T, Qk]] for unknowns (multipliers (n_first,), stage variables)."""
        top = jnp.concatenate([-delta_c * jnp.eye(n_first, dtype=dtype), first], axis=1)
        bottom = jnp.concatenate([first.T, Qk], axis=1)
        return jnp.concatenate([top, bottom], axis=0)

    def inertia(M):
        # Sylvester: D M D has the inertia of M; equilibrated, its small eigenvalues (a constraint
        # beside a large slack term) keep their sign, which eigvalsh of M itself may not
        scale = jnp.max(jnp.abs(M), axis=1)
        dscale = jnp.where(scale > 0, 1.0 / jnp.sqrt(jnp.where(scale > 0, scale, 1.0)), 1.0)
        w = jnp.linalg.eigvalsh(dscale[:, None] * M * dscale[None, :])
        small = INERTIA_ZERO * jnp.max(jnp.abs(w))
        return jnp.sum(w > small), jnp.sum(w < -small)

    def factor(M, rhs, n_first):
        """LU of ``M``, the stage-variable part of ``M^{-1} rhs`` and of ``M^{-1}``."""
        lu = jsl.lu_factor(M)
        unit = jnp.zeros((M.shape[0], nv), dtype).at[n_first:].set(jnp.eye(nv, dtype=dtype))
        sol = jsl.lu_solve(lu, jnp.concatenate([rhs[:, None], unit], axis=1))
        W = sol[n_first:, 1:]
        return lu, sol[n_first:, 0], 0.5 * (W + W.T)

    C0p = jnp.concatenate([C0, jnp.zeros((n0, nc), dtype)], axis=1)
    M0 = block(C0p, n0, Q[0])
    rhs0 = jnp.concatenate([-r0, -q[0]])
    lu0, z0, W0 = factor(M0, rhs0, n0)
    pos0, neg0 = inertia(M0)

    def forward(carry, xs):
        z, W = carry
        A_prev, d_prev, Qk, qk = xs
        M = block(-pick, ns, Qk).at[:ns, :ns].add(-A_prev @ W @ A_prev.T)
        rhs = jnp.concatenate([-d_prev - A_prev @ z, -qk])
        lu, z_new, W_new = factor(M, rhs, ns)
        return (z_new, W_new), (lu, rhs, inertia(M))

    (z_last, W_last), (lus, rhss, (pos, neg)) = jax.lax.scan(forward, (z0, W0), (A[:-1], d[:-1], Q[1:], q[1:]))

    A_last = A[-1]
    first = jnp.concatenate([-jnp.eye(ns, dtype=dtype), jnp.zeros((ns, ne), dtype)], axis=1)
    inner = jnp.concatenate(
        [jnp.concatenate([QT, E.T], axis=1), jnp.concatenate([E, -delta_c * jnp.eye(ne, dtype=dtype)], axis=1)], axis=0
    )
    MT = block(first, ns, inner).at[:ns, :ns].add(-A_last @ W_last @ A_last.T)
    yT = jnp.linalg.solve(MT, jnp.concatenate([-d[-1] - A_last @ z_last, -qT, -e]))
    posT, negT = inertia(MT)
    positive, negative = pos0 + jnp.sum(pos) + posT, neg0 + jnp.sum(neg) + negT
    dlam_last, dsS, dlamT = yT[:ns], yT[ns : 2 * ns], yT[2 * ns :]

    def backward(dlam_next, xs):
        lu, rhs, A_k = xs
        y = jsl.lu_solve(lu, rhs.at[ns:].add(-A_k.T @ dlam_next))
        return y[:ns], y

    dlam_first, ys = jax.lax.scan(backward, dlam_last, (lus, rhss, A[1:]), reverse=True)
    y0 = jsl.lu_solve(lu0, rhs0.at[n0:].add(-A[0].T @ dlam_first))
    dv = jnp.concatenate([y0[None, n0:], ys[:, ns:]], axis=0)
    dlam = jnp.concatenate([ys[:, :ns], dlam_last[None]], axis=0)
    return (dv, dsS, y0[:n0], dlam, dlamT), (positive, negative)


def _max_step(x, dx, tau):
    """Largest alpha in (0, 1] with x + alpha dx >= (1 - tau) x (x > 0)."""
    ratio = jnp.where(dx < 0, -tau * x / jnp.where(dx < 0, dx, -1.0), jnp.inf)
    return jnp.minimum(1.0, jnp.min(ratio, initial=jnp.inf))


def _l1(*arrays):
    return sum(jnp.sum(jnp.abs(a)) for a in arrays)


def initial_state(program: StageProgram, s, c, data, options: Options) -> SolverState:
    """A solver state at the initial guess ``(s, c)``: slacks pushed off zero, multipliers zero
    on the equalities and mu / slack on the inequalities."""
    ev = _evaluate(program, s, c, data)
    mu = jnp.asarray(options.mu_init, s.dtype)
    sig = jnp.maximum(-ev.g, 1e-2)
    sigT = jnp.maximum(-ev.gT, 1e-2)
    x = Iterate(
        s=s, c=c, lam0=jnp.zeros_like(ev.r0), lam=jnp.zeros_like(ev.s_next), lamT=jnp.zeros_like(ev.e),
        sig=sig, nu=mu / sig, sigT=sigT, nuT=mu / sigT,
    )  # fmt: skip
    nan = jnp.full((options.max_iter,), jnp.nan, s.dtype)
    qn = None
    if options.hessian == "bfgs":
        S, ns, nv = program.n_stages, program.n_state, program.n_state + program.n_control
        n_out, n_outT = ns + ev.g.shape[1] + 1, ev.e.shape[0] + ev.gT.shape[0] + 1
        qn = QuasiNewton(
            B=jnp.broadcast_to(jnp.eye(nv, dtype=s.dtype), (S, nv, nv)), BT=jnp.eye(ns, dtype=s.dtype),
            v=jnp.concatenate([s[:-1], c], axis=1), sS=s[-1], jac=jnp.zeros((S, n_out, nv), s.dtype),
            jacT=jnp.zeros((n_outT, ns), s.dtype), started=jnp.zeros((S + 1,), bool),
        )  # fmt: skip
    elif options.hessian != "exact":
        raise ValueError(f"Options.hessian must be 'exact' or 'bfgs', got {options.hessian!r}")
    return SolverState(
        x=x, mu=mu, delta=jnp.zeros((), s.dtype),
        filter=Filter(jnp.full((FILTER_SIZE,), jnp.inf, s.dtype), jnp.full((FILTER_SIZE,), jnp.inf, s.dtype), jnp.asarray(0),
                      jnp.asarray(jnp.nan, s.dtype), jnp.asarray(jnp.nan, s.dtype)),
        iteration=jnp.asarray(0), status=jnp.asarray(int(SolveStatus.RUNNING)),
        history=History(nan, nan, nan, nan, nan, nan, nan, nan, nan), qn=qn,
    )  # fmt: skip


def _errors(program, x, ev, grad, gradT, mu):
    """(max violation, rms violation, scaled dual infeasibility, complementarity error at mu)."""
    eq = _equalities(ev, x.s)
    ineq = _inequality_residual(ev, x)
    viol = jnp.concatenate([eq, ineq])
    n_mult = eq.shape[0] + ineq.shape[0]
    multipliers = _l1(x.lam0, x.lam, x.lamT, x.nu, x.nuT)
    s_d = jnp.maximum(100.0, multipliers / jnp.maximum(n_mult, 1)) / 100.0
    dual = jnp.maximum(jnp.max(jnp.abs(grad)), jnp.max(jnp.abs(gradT))) / s_d
    comp = jnp.max(jnp.abs(jnp.concatenate([(x.sig * x.nu).ravel(), x.sigT * x.nuT]) - mu), initial=0.0)
    return jnp.max(jnp.abs(viol)), jnp.sqrt(jnp.mean(viol**2)), dual, comp / s_d


def _iterate(program: StageProgram, data, options: Options, state: SolverState) -> SolverState:
    x, mu = state.x, state.mu
    ns = program.n_state
    ng, ne = x.sig.shape[1], x.lamT.shape[0]
    exact = options.hessian == "exact"
    out, jac, hess, outT, jacT, hessT, r0, C0 = _derivatives(program, x, data, exact)
    qn = state.qn
    if not exact:
        qn = _quasi_newton(qn, x, jac, jacT)
        hess, hessT = qn.B, qn.BT
    (s_next, g, cost, e, gT, costT), (A, G, dl, E, GT, dlT) = _split(program, out, jac, outT, jacT, ng, ne)
    ev = Evaluation(s_next, g, cost, e, gT, costT, r0)
    grad, gradT = _lagrangian_gradients(program, x, A, G, dl, E, GT, dlT, C0)
    f0 = _objective(ev)
    max_viol, rms_viol, dual, comp0 = _errors(program, x, ev, grad, gradT, 0.0)
    finite = jnp.isfinite(max_viol) & jnp.isfinite(dual) & jnp.all(jnp.isfinite(hess)) & jnp.all(jnp.isfinite(hessT))
    converged = (max_viol <= options.constraint_tol) & (dual <= options.tol) & (comp0 <= options.tol)

    # barrier update (monotone, as IPOPT's default): once the barrier problem is solved well enough
    _, _, dual_mu, comp_mu = _errors(program, x, ev, grad, gradT, mu)
    barrier_done = jnp.maximum(jnp.maximum(max_viol, dual_mu), comp_mu) <= 10.0 * mu
    mu_floor = jnp.minimum(options.tol, options.constraint_tol) / 10.0
    mu = jnp.where(barrier_done, jnp.maximum(mu_floor, jnp.minimum(0.2 * mu, mu**1.5)), mu)
    tau = jnp.maximum(0.99, 1.0 - mu)

    # the condensed Newton system
    Sg, SgT = x.nu / x.sig, x.nuT / x.sigT
    Q0 = hess + jnp.einsum("kgi,kg,kgj->kij", G, Sg, G)
    q = grad + jnp.einsum("kgi,kg->ki", G, mu / x.sig + Sg * (g + x.sig) - x.nu)
    QT0 = hessT + GT.T @ (SgT[:, None] * GT)
    qT = gradT + GT.T @ (mu / x.sigT + SgT * (gT + x.sigT) - x.nuT)
    d = s_next - x.s[1:]
    n_primal = Q0.shape[0] * Q0.shape[1] + QT0.shape[0]
    n_dual = r0.shape[0] + d.size + e.shape[0]
    eye_v, eye_s = jnp.eye(Q0.shape[1], dtype=Q0.dtype), jnp.eye(ns, dtype=Q0.dtype)

    # iteration 0 only estimates the equality multipliers, by least squares as IPOPT does:
    # [[I, J^T], [J, 0]] [w, lam] = [-(grad f + J_g^T nu), 0]; the same elimination solves it
    first_iteration = state.iteration == 0

    def at_start(ls, newton_value):
        return jnp.where(first_iteration, ls, newton_value)

    Q_sys = at_start(jnp.broadcast_to(eye_v, Q0.shape), Q0)
    QT_sys = at_start(eye_s, QT0)
    q_sys = at_start(dl + jnp.einsum("kgi,kg->ki", G, x.nu), q)
    qT_sys = at_start(dlT + GT.T @ x.nuT, qT)
    d_sys, e_sys, r0_sys = at_start(0.0 * d, d), at_start(0.0 * e, e), at_start(0.0 * r0, r0)

    def newton(delta, delta_c):
        step, (positive, negative) = _solve_blocks(
            program, Q_sys + delta * eye_v[None], q_sys, A, d_sys, QT_sys + delta * eye_s, qT_sys, E, e_sys, C0, r0_sys,
            delta_c,
        )  # fmt: skip
        ok = (positive == n_primal) & (negative == n_dual)
        return step, ok, positive + negative < n_primal + n_dual

    # IPOPT's inertia correction: no regularisation if the Newton matrix has the inertia of a
    # minimum (n_primal positive, n_dual negative eigenvalues); else the smallest delta tried,
    # and a small delta_c on the constraints once a zero eigenvalue shows them rank deficient.
    # One loop with one call of the elimination (each call site is compiled anew).
    def try_more(carry):
        return ~carry[3] & (carry[5] < 30)

    def more(carry):
        delta, delta_c, _, _, singular, n = carry
        first = jnp.where(state.delta > 0, jnp.maximum(1e-20, state.delta / 3.0), options.regularization_init)
        delta = jnp.where(n == 0, 0.0, jnp.where(n == 1, first, delta * jnp.where(state.delta > 0, 8.0, 100.0)))
        delta_c = jnp.where(singular, 1e-8 * mu**0.25, delta_c)
        step, ok, singular = newton(delta, delta_c)
        return delta, delta_c, step, ok, singular, n + 1

    zero = jnp.zeros((), Q0.dtype)
    no_step = (jnp.zeros_like(q), jnp.zeros_like(qT), jnp.zeros_like(r0), jnp.zeros_like(d), jnp.zeros_like(e))
    delta, _, (dv, dsS, dlam0, dlam, dlamT), inertia_ok, _, _ = jax.lax.while_loop(
        try_more, more, (zero, zero, no_step, jnp.asarray(False), jnp.asarray(False), 0)
    )
    lam0_ls, lam_ls, lamT_ls = dlam0, dlam, dlamT  # at iteration 0, where the multipliers are zero
    ls_ok = jnp.max(jnp.abs(jnp.concatenate([lam0_ls, lam_ls.ravel(), lamT_ls])), initial=0.0) <= 1e3
    ds = jnp.concatenate([dv[:, :ns], dsS[None]], axis=0)
    dc = dv[:, ns:]
    dsig = -(g + x.sig) - jnp.einsum("kgi,ki->kg", G, dv)
    dsigT = -(gT + x.sigT) - GT @ dsS
    dnu = mu / x.sig - x.nu - Sg * dsig
    dnuT = mu / x.sigT - x.nuT - SgT * dsigT

    alpha_max = jnp.minimum(_max_step(x.sig, dsig, tau), _max_step(x.sigT, dsigT, tau))
    alpha_dual = jnp.minimum(_max_step(x.nu, dnu, tau), _max_step(x.nuT, dnuT, tau))

    # the filter line search of IPOPT (Waechter & Biegler 2006, section 2.3): a trial point is
    # accepted if it improves the constraint violation theta or the barrier objective phi
    # enough and no earlier pair (theta, phi) in the filter dominates it; where the violation
    # is small and the step is a descent direction, it must instead satisfy Armijo on phi
    eq0, in0 = _equalities(ev, x.s), _inequality_residual(ev, x)
    theta0 = _l1(eq0, in0)
    phi0 = f0 - mu * (jnp.sum(jnp.log(x.sig)) + jnp.sum(jnp.log(x.sigT)))
    dphi = jnp.sum(dl * dv) + dlT @ dsS - mu * (jnp.sum(dsig / x.sig) + jnp.sum(dsigT / x.sigT))
    flt = state.filter
    reset = barrier_done | (state.iteration <= 1)  # a new barrier problem starts a new filter
    f_theta = jnp.where(reset, jnp.inf, flt.theta)
    f_phi = jnp.where(reset, jnp.inf, flt.phi)
    theta_max = jnp.where(jnp.isnan(flt.theta_max), 1e4 * jnp.maximum(1.0, theta0), flt.theta_max)
    theta_min = jnp.where(jnp.isnan(flt.theta_min), 1e-4 * jnp.maximum(1.0, theta0), flt.theta_min)

    def measures(alpha):
        s, c = x.s + alpha * ds, x.c + alpha * dc
        sig, sigT = x.sig + alpha * dsig, x.sigT + alpha * dsigT
        evt = _evaluate(program, s, c, data)
        theta = _l1(_equalities(evt, s), _inequality_residual(evt, x._replace(sig=sig, sigT=sigT)))
        phi = _objective(evt) - mu * (jnp.sum(jnp.log(sig)) + jnp.sum(jnp.log(sigT)))
        bad = ~(jnp.isfinite(theta) & jnp.isfinite(phi))
        return jnp.where(bad, jnp.inf, theta), jnp.where(bad, jnp.inf, phi)

    f_type = (dphi < 0) & (theta0 <= theta_min)

    def acceptable(alpha):
        theta, phi = measures(alpha)
        dominated = jnp.any((theta >= f_theta) & (phi >= f_phi))
        switching = f_type & (alpha * (-dphi) ** 2.3 > theta0**1.1)
        armijo = phi <= phi0 + 1e-4 * alpha * dphi
        better = (theta <= (1.0 - 1e-5) * theta0) | (phi <= phi0 - 1e-8 * theta0)
        ok = jnp.isfinite(phi) & (theta <= theta_max) & ~dominated & jnp.where(switching, armijo, better)
        return ok, switching & armijo

    def ls_cond(carry):
        return ~carry[1] & (carry[3] < 40)

    def ls_body(carry):
        alpha, _, _, n = carry
        alpha = 0.5 * alpha
        ok, armijo_step = acceptable(alpha)
        return alpha, ok, armijo_step, n + 1

    ok_first, armijo_first = acceptable(alpha_max)
    alpha, _, armijo_step, _ = jax.lax.while_loop(ls_cond, ls_body, (alpha_max, ok_first, armijo_first, 0))
    grow = ~armijo_step  # an h-type step (or a failed search) adds the current point to the filter
    slot = flt.next % FILTER_SIZE
    new_filter = Filter(
        theta=jnp.where(grow, f_theta.at[slot].set((1.0 - 1e-5) * theta0), f_theta),
        phi=jnp.where(grow, f_phi.at[slot].set(phi0 - 1e-8 * theta0), f_phi),
        next=flt.next + jnp.where(grow, 1, 0), theta_max=theta_max, theta_min=theta_min,
    )  # fmt: skip

    sig_new = x.sig + alpha * dsig
    sigT_new = x.sigT + alpha * dsigT
    nu_new = x.nu + alpha_dual * dnu
    nuT_new = x.nuT + alpha_dual * dnuT
    kappa = 1e10  # IPOPT's safeguard keeps each sig * nu within a factor kappa of mu
    nu_new = jnp.clip(nu_new, mu / (kappa * sig_new), kappa * mu / sig_new)
    nuT_new = jnp.clip(nuT_new, mu / (kappa * sigT_new), kappa * mu / sigT_new)
    x_new = Iterate(
        s=x.s + alpha * ds, c=x.c + alpha * dc, lam0=x.lam0 + alpha * dlam0, lam=x.lam + alpha * dlam,
        lamT=x.lamT + alpha * dlamT, sig=sig_new, nu=nu_new, sigT=sigT_new, nuT=nuT_new,
    )  # fmt: skip
    step_finite = jnp.all(jnp.array([jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree.leaves(x_new)]))

    i = state.iteration
    h = state.history
    history = History(
        objective=h.objective.at[i].set(f0), max_violation=h.max_violation.at[i].set(max_viol),
        rms_violation=h.rms_violation.at[i].set(rms_viol), optimality=h.optimality.at[i].set(dual),
        complementarity=h.complementarity.at[i].set(comp0), mu=h.mu.at[i].set(mu), step=h.step.at[i].set(alpha),
        regularization=h.regularization.at[i].set(delta), max_step=h.max_step.at[i].set(alpha_max),
    )  # fmt: skip
    past = jnp.maximum(i - options.stall_iterations, 0)
    stalled = (i >= options.stall_iterations) & (max_viol > 1e3 * options.constraint_tol) & (
        max_viol > 0.99 * jnp.nanmin(jnp.where(jnp.arange(options.max_iter) <= past, h.max_violation, jnp.inf))
    ) & (mu <= mu_floor * 1.0001)
    status = jnp.where(
        ~finite | ~step_finite, int(SolveStatus.NONFINITE),
        jnp.where(converged, int(SolveStatus.CONVERGED),
                  jnp.where(stalled, int(SolveStatus.INFEASIBLE),
                            jnp.where(i + 1 >= options.max_iter, int(SolveStatus.ITERATION_LIMIT), int(SolveStatus.RUNNING)))),
    )  # fmt: skip
    keep = converged | ~finite | ~step_finite
    x_out = jax.tree.map(lambda old, new: jnp.where(keep, old, new), x, x_new)
    x_init = x._replace(
        lam0=jnp.where(ls_ok, lam0_ls, 0.0), lam=jnp.where(ls_ok, lam_ls, 0.0), lamT=jnp.where(ls_ok, lamT_ls, 0.0)
    )
    x_out = jax.tree.map(lambda a, b: jnp.where(first_iteration & finite, a, b), x_init, x_out)
    status = jnp.where(first_iteration & finite, int(SolveStatus.RUNNING), status)
    keep = keep & ~(first_iteration & finite)
    return SolverState(x=x_out, mu=mu, delta=delta, filter=new_filter, iteration=i + jnp.where(keep, 0, 1), status=status,
                       history=history, qn=qn)  # fmt: skip


def advance(program: StageProgram, data, options: Options, state: SolverState, n_iterations) -> SolverState:
    """Run at most ``n_iterations`` more iterations (or until the solve ends). Pure; vmaps over
    problems (``data`` and ``state`` batched)."""
    stop = state.iteration + n_iterations

    def cond(st):
        return (st.status == int(SolveStatus.RUNNING)) & (st.iteration < stop)

    return jax.lax.while_loop(cond, lambda st: _iterate(program, data, options, st), state)


def evaluate(program: StageProgram, s, c, data) -> Evaluation:
    """The stage functions at ``(s, c)`` (no derivatives)."""
    return _evaluate(program, s, c, data)


def derivatives(program: StageProgram, s, c, data) -> Any:
    """Stage values and Jacobians at ``(s, c)``, for tests and benchmarks."""
    zeros = initial_state(program, s, c, data, Options()).x
    return _derivatives(program, zeros, data)
