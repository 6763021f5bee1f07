"""The F-16 problems of jaxflight.optimize cross-checked with IPOPT: the same discrete problem, another solver.

jaxflight.optimize solves a problem by multiple shooting over segments of several control
intervals with its own interior-point method. Here the same discretisation (node controls linear
between nodes, the same RK4 steps, the same path, rate, bound and terminal constraints at the same
nodes) is handed to IPOPT 3.14 (through CasADi, with MUMPS) in another transcription: every
control interval its own shooting interval, node states and controls as the variables. The model
and its integration are jaxflight's (`optimize.segment_rollout` of one interval, evaluated and
differentiated by JAX: forward-mode Jacobians per interval and per node, assembled into the sparse
constraint Jacobian, whose pattern CasADi is told: without it CasADi and IPOPT took the Jacobian
as dense, 1.96 million entries for the reversal instead of 24,290), so what is checked is the
solver and the transcription: the two optima of one discrete problem must agree.

IPOPT's Hessian of the Lagrangian (``--hessian``): "exact" (the default) is computed by JAX too,
block by block (forward over reverse mode, the Hessian of the multiplier-weighted rows of each
interval, of each node's path rows and of the terminal rows, in the block's own variables), and
assembled into its sparse upper triangle, the blocks' entries on the horizon summed; it is handed
to CasADi as the "hess_lag" function. "limited-memory" is IPOPT's L-BFGS approximation. The
objective (the horizon) is linear and adds nothing to the Hessian. ``--check-hessian`` checks the
exact one against a dense ``jax.hessian`` of the whole Lagrangian and against central differences
of the sparse Jacobian on a small reversal (10 intervals of 2 RK4 steps), and does nothing else.
JAX compiles the Hessian's blocks on IPOPT's first Hessian call (2 to 3 minutes on 2 cores of
an AMD EPYC); that time is part of IPOPT's and is also saved on its own. There, with the exact
Hessian IPOPT took 21 iterations on the reversal and 21 on the climb (with compilation 232 s and
192 s), with the limited-memory one 49 and 57 (33 s and 41 s).

Each problem is solved first by jaxflight (BFGS Hessians, from its built-in guess), then by IPOPT
from the same guess, cold. Printed and saved: both horizons, their relative difference, IPOPT's
iterations, status, Hessian and time, and the largest difference of the two state histories.

Run:
    pip install ".[bench]"      # or: pip install casadi
    python benchmarks/f16_ipopt.py --check-hessian    # about 5 minutes, mostly JAX compiling
    python benchmarks/f16_ipopt.py --only reversal --json benchmarks/results/f16_ipopt.json   # about 7 minutes
    python benchmarks/f16_ipopt.py --only climb --json benchmarks/results/f16_ipopt_climb.json   # about 6 minutes
    python benchmarks/f16_ipopt.py --only reversal --hessian limited-memory --verbose   # IPOPT's L-BFGS
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: both solves in float64

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from optimize_bryson import _machine, write_json  # noqa: E402

from jaxflight import optimize  # noqa: E402
from jaxflight.optimize import problems  # noqa: E402


class IntervalNLP:
    """A :class:`~jaxflight.optimize.Problem` as an NLP over scaled node states, node controls and
    horizon: ``z = (X (N+1, nx) / state_scale, U (N+1, nu) / control_scale, T / time_scale)``.

    Rows of ``g(z)``, each with its bounds ``lbg`` .. ``ubg`` (scaled): the fixed initial state and
    control; per interval the continuity ``(Phi_k(X_k, U_k, U_k+1, T) - X_k+1) / state_scale`` and
    the control rates; per node 1..N the path constraints; the terminal conditions. The controls'
    bounds and the horizon's are bounds on ``z``."""

    def __init__(self, problem: optimize.Problem, data):
        p = self.problem = problem
        self.data = data
        self.one = dataclasses.replace(p, segments=p.intervals)  # segment k = interval k
        self.N, self.nx, self.nu = p.intervals, p.n_state, p.n_control
        self.xs, self.us, self.Ts = np.asarray(p.state_scale), np.asarray(p.control_scale), float(p.time_scale)
        self.nz = (self.N + 1) * (self.nx + self.nu) + 1
        self.fixed = np.array([i for i in range(self.nx) if i not in p.initial_free], dtype=int)
        self.rate = np.asarray(p.control_rate_limit)
        self.has_rate = np.isfinite(self.rate)
        self.n_path = len(p.path_names)
        self._build()

    def split(self, z):
        N, nx, nu = self.N, self.nx, self.nu
        X = z[: (N + 1) * nx].reshape(N + 1, nx) * self.xs
        U = z[(N + 1) * nx : (N + 1) * (nx + nu)].reshape(N + 1, nu) * self.us
        return X, U, z[-1] * self.Ts

    def pack(self, X, U, T):
        return np.concatenate([(np.asarray(X) / self.xs).ravel(), (np.asarray(U) / self.us).ravel(), [float(T) / self.Ts]])

    # the row blocks as functions of their own variables (scaled), for per-block Jacobians
    def _interval(self, k, xk, uk, uk1, zT):
        T = zT * self.Ts
        u_nodes = jnp.stack([uk, uk1]) * self.us
        end, _, _ = optimize.segment_rollout(self.one, k, xk * self.xs, u_nodes, T, self.data)
        rows = [end / self.xs]
        if self.has_rate.any():
            rate = (uk1 - uk)[self.has_rate] * self.us[self.has_rate] / (T / self.N)
            rows.append(rate / self.rate[self.has_rate])
        return jnp.concatenate(rows)

    def _node(self, k, xk, uk, zT):
        t = k * zT * self.Ts / self.N
        return jnp.asarray(self.problem.path(xk * self.xs, uk * self.us, t, self.data)) / self.problem.path_scale

    def _terminal(self, xN, uN, zT):
        e = self.problem.terminal(xN * self.xs, uN * self.us, zT * self.Ts, self.data)
        return jnp.asarray(e) / self.problem.terminal_scale

    def _build(self):
        p, N, nx, nu = self.problem, self.N, self.nx, self.nu
        ks = jnp.arange(N)
        nodes = jnp.arange(1, N + 1)
        ix = lambda k: np.arange(nx) + k * nx  # noqa: E731
        iu = lambda k: (N + 1) * nx + np.arange(nu) + k * nu  # noqa: E731
        iT = self.nz - 1
        n_rate = int(self.has_rate.sum())

        def blocks(z):
            zX = z[: (N + 1) * nx].reshape(N + 1, nx)
            zU = z[(N + 1) * nx : (N + 1) * (nx + nu)].reshape(N + 1, nu)
            zT = z[-1]
            interval = jax.vmap(self._interval, in_axes=(0, 0, 0, 0, None))
            val_i = interval(ks, zX[:-1], zU[:-1], zU[1:], zT)
            jac_i = jax.vmap(jax.jacfwd(self._interval, argnums=(1, 2, 3, 4)), in_axes=(0, 0, 0, 0, None))(
                ks, zX[:-1], zU[:-1], zU[1:], zT
            )
            out = {"interval": val_i, "interval_jac": jac_i}
            if self.n_path:
                out["node"] = jax.vmap(self._node, in_axes=(0, 0, 0, None))(nodes, zX[1:], zU[1:], zT)
                out["node_jac"] = jax.vmap(jax.jacfwd(self._node, argnums=(1, 2, 3)), in_axes=(0, 0, 0, None))(
                    nodes, zX[1:], zU[1:], zT
                )
            out["terminal"] = self._terminal(zX[-1], zU[-1], zT)
            out["terminal_jac"] = jax.jacfwd(self._terminal, argnums=(0, 1, 2))(zX[-1], zU[-1], zT)
            return out

        self._blocks = jax.jit(blocks)
        x0 = np.asarray(p.initial_state(self.data), float)
        u0 = None if p.initial_control is None else np.asarray(p.initial_control(self.data), float)

        # the sparsity pattern, row by row, and the values' sources in the same order
        rows, cols = [], []
        lbg, ubg = [], []
        r = 0

        def add(row_ids, col_ids):
            rr, cc = np.meshgrid(row_ids, col_ids, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())

        # initial: fixed states and controls (linear, unit entries)
        n0 = len(self.fixed) + (nu if u0 is not None else 0)
        self.initial_target = np.concatenate([x0[self.fixed] / self.xs[self.fixed]] + ([u0 / self.us] if u0 is not None else []))
        init_cols = np.concatenate([ix(0)[self.fixed]] + ([iu(0)] if u0 is not None else []))
        rows.append(np.arange(n0))
        cols.append(init_cols)
        lbg += [0.0] * n0
        ubg += [0.0] * n0
        r = n0
        self.n0 = n0
        # intervals: continuity (nx) then rates (n_rate); each depends on X_k, U_k, U_k+1, T; and -X_k+1
        self.interval_rows0 = r
        per = nx + n_rate
        for k in range(N):
            rid = r + np.arange(per)
            add(rid, np.concatenate([ix(k), iu(k), iu(k + 1), [iT]]))
            r += per
        self.neg_rows = np.concatenate([self.interval_rows0 + k * per + np.arange(nx) for k in range(N)])
        self.neg_cols = np.concatenate([ix(k + 1) for k in range(N)])
        rows.append(self.neg_rows)
        cols.append(self.neg_cols)
        lower_rate, upper_rate = -np.ones(n_rate), np.ones(n_rate)
        for k in range(N):
            lbg += [0.0] * nx + lower_rate.tolist()
            ubg += [0.0] * nx + upper_rate.tolist()
        # nodes 1..N: path rows, depending on X_k, U_k, T
        self.node_rows0 = r
        if self.n_path:
            for k in range(1, N + 1):
                add(r + np.arange(self.n_path), np.concatenate([ix(k), iu(k), [iT]]))
                r += self.n_path
                lbg += (np.asarray(p.path_lower) / p.path_scale).tolist()
                ubg += (np.asarray(p.path_upper) / p.path_scale).tolist()
        # terminal rows: X_N, U_N, T
        n_term = len(p.terminal_names)
        self.terminal_rows0 = r
        add(r + np.arange(n_term), np.concatenate([ix(N), iu(N), [iT]]))
        r += n_term
        lbg += [0.0] * n_term
        ubg += [0.0] * n_term
        self.ng = r
        self.lbg, self.ubg = np.asarray(lbg), np.asarray(ubg)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.order = np.lexsort((rows, cols))  # CasADi's compressed-column order
        self.rows, self.cols = rows[self.order], cols[self.order]
        self.colind = np.searchsorted(self.cols, np.arange(self.nz + 1))
        lbx = np.full(self.nz, -np.inf)
        ubx = np.full(self.nz, np.inf)
        for k in range(N + 1):
            lbx[iu(k)] = np.asarray(p.control_lower) / self.us
            ubx[iu(k)] = np.asarray(p.control_upper) / self.us
        lo, hi = (p.horizon, p.horizon) if p.horizon is not None else p.horizon_bounds
        lbx[iT], ubx[iT] = lo / self.Ts, hi / self.Ts
        self.lbx, self.ubx = lbx, ubx
        self._build_hessian()

    def _build_hessian(self):
        """The pattern of the Hessian of ``lam^T g(z)`` (its upper triangle, the one CasADi's IPOPT
        interface takes: row <= column, compressed by column) and a jitted function of its blocks.

        Each block is the dense Hessian of the lam-weighted rows of one interval (continuity and
        rates, in X_k, U_k, U_k+1, T), of one node's path rows (X_k, U_k, T) or of the terminal rows
        (X_N, U_N, T), in scaled variables like the rows themselves. Blocks overlap in shared node
        controls and in the horizon T, which couples them all: the entries of every block that fall on
        one entry of the Hessian are summed. The initial rows and the -X_k+1 of the continuity rows
        are linear and contribute nothing; the rate rows are not (they divide by T)."""
        N, nx, nu = self.N, self.nx, self.nu
        ix = lambda k: np.arange(nx) + k * nx  # noqa: E731
        iu = lambda k: (N + 1) * nx + np.arange(nu) + k * nu  # noqa: E731
        iT = self.nz - 1
        n_rate = int(self.has_rate.sum())
        per = nx + n_rate
        ks = jnp.arange(N)
        nodes = jnp.arange(1, N + 1)

        # each block's variables, as indices into z, in the order of the block's own variables
        index = [np.stack([np.concatenate([ix(k), iu(k), iu(k + 1), [iT]]) for k in range(N)])]
        if self.n_path:
            index.append(np.stack([np.concatenate([ix(k), iu(k), [iT]]) for k in range(1, N + 1)]))
        index.append(np.concatenate([ix(N), iu(N), [iT]])[None])
        sources, keys, offset = [], [], 0
        for idx in index:
            m = idx.shape[1]
            i, j = np.triu_indices(m)  # each pair of a block's variables once
            a, b = idx[:, i], idx[:, j]
            keys.append((np.maximum(a, b) * self.nz + np.minimum(a, b)).ravel())  # column * nz + row
            sources.append((offset + np.arange(idx.shape[0])[:, None] * m * m + i * m + j).ravel())
            offset += idx.size * m
        keys, self._hess_sources = np.concatenate(keys), np.concatenate(sources)
        unique, self._hess_slot = np.unique(keys, return_inverse=True)  # sorted: column-compressed order
        self.hess_rows, self.hess_cols = unique % self.nz, unique // self.nz
        self.hess_colind = np.searchsorted(self.hess_cols, np.arange(self.nz + 1))

        def weighted(fn, n_args):
            # lam . fn(k, variables...) as a function of the block's variables in one vector
            def value(k, v, lam):
                cuts = np.cumsum(n_args)[:-1]
                parts = jnp.split(v, cuts)
                return lam @ fn(k, *parts[:-1], parts[-1][0])

            return jax.vmap(jax.jacfwd(jax.grad(value, argnums=1), argnums=1))  # forward over reverse

        interval_hessian = weighted(self._interval, [nx, nu, nu, 1])
        node_hessian = weighted(self._node, [nx, nu, 1])
        terminal_hessian = weighted(lambda k, x, u, zT: self._terminal(x, u, zT), [nx, nu, 1])

        def blocks(z, lam):
            zX = z[: (N + 1) * nx].reshape(N + 1, nx)
            zU = z[(N + 1) * nx : (N + 1) * (nx + nu)].reshape(N + 1, nu)
            zT = jnp.broadcast_to(z[-1], (N, 1))
            lam_i = lam[self.interval_rows0 : self.interval_rows0 + N * per].reshape(N, per)
            out = [interval_hessian(ks, jnp.concatenate([zX[:-1], zU[:-1], zU[1:], zT], axis=1), lam_i).ravel()]
            if self.n_path:
                lam_n = lam[self.node_rows0 : self.node_rows0 + N * self.n_path].reshape(N, self.n_path)
                out.append(node_hessian(nodes, jnp.concatenate([zX[1:], zU[1:], zT], axis=1), lam_n).ravel())
            v_t = jnp.concatenate([zX[-1], zU[-1], z[-1:]])[None]
            out.append(terminal_hessian(jnp.array([N]), v_t, lam[self.terminal_rows0 :][None]).ravel())
            return jnp.concatenate(out)

        self._hess_blocks = jax.jit(blocks)

    def hessian_values(self, z, lam):
        """The nonzeros of the upper triangle of the Hessian of ``lam^T g(z)`` (``z`` scaled, ``lam``
        one multiplier per row of ``g``), in the order of ``hess_rows``, ``hess_cols``."""
        flat = np.asarray(jax.device_get(self._hess_blocks(jnp.asarray(z), jnp.asarray(lam))))
        return np.bincount(self._hess_slot, weights=flat[self._hess_sources], minlength=self.hess_rows.size)

    def hessian_dense(self, z, lam):
        """The whole symmetric Hessian of ``lam^T g(z)`` from :meth:`hessian_values` (for checks)."""
        H = np.zeros((self.nz, self.nz))
        H[self.hess_rows, self.hess_cols] = self.hessian_values(z, lam)
        return H + np.triu(H, 1).T

    def g(self, z):
        b = jax.device_get(self._blocks(jnp.asarray(z)))
        X = z[: (self.N + 1) * self.nx].reshape(self.N + 1, self.nx)
        U = z[(self.N + 1) * self.nx : (self.N + 1) * (self.nx + self.nu)].reshape(self.N + 1, self.nu)
        initial = np.concatenate([X[0, self.fixed]] + ([U[0]] if self.n0 > len(self.fixed) else [])) - self.initial_target
        interval = np.asarray(b["interval"]).copy()
        interval[:, : self.nx] -= X[1:]
        parts = [initial, interval.ravel()]
        if self.n_path:
            parts.append(np.asarray(b["node"]).ravel())
        parts.append(np.asarray(b["terminal"]).ravel())
        return np.concatenate(parts), b

    def jacobian_values(self, b):
        """The Jacobian's nonzeros, in CasADi's compressed-column order, from the blocks ``b``."""
        vals = [np.ones(self.n0)]
        jx, ju0, ju1, jT = (np.asarray(a) for a in b["interval_jac"])
        vals.append(np.concatenate([jx, ju0, ju1, jT[..., None]], axis=2).reshape(-1))
        vals.append(-np.ones(self.neg_rows.size))
        if self.n_path:
            nx_, nu_, nT = (np.asarray(a) for a in b["node_jac"])
            vals.append(np.concatenate([nx_, nu_, nT[..., None]], axis=2).reshape(-1))
        tx, tu, tT = (np.asarray(a) for a in b["terminal_jac"])
        vals.append(np.concatenate([tx, tu, tT[:, None]], axis=1).reshape(-1))
        return np.concatenate(vals)[self.order]


def solve_ipopt(nlp: IntervalNLP, z0, max_iter=3000, print_level=0, hessian="exact"):
    """IPOPT on ``nlp`` from ``z0``: (z, CasADi's stats, seconds). ``hessian``: "exact" (the Hessian of
    the Lagrangian from :meth:`IntervalNLP.hessian_values`) or "limited-memory" (IPOPT's L-BFGS)."""
    import casadi as ca

    sparsity = ca.Sparsity(nlp.ng, nlp.nz, nlp.colind.tolist(), nlp.rows.tolist())
    cache = {}

    def evaluate(z):
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = nlp.g(z)
        return cache[key]

    class Jacobian(ca.Callback):
        def __init__(self, name, opts):
            ca.Callback.__init__(self)
            self.construct(name, opts)

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(nlp.nz, 1) if i == 0 else ca.Sparsity(nlp.ng, 1)

        def get_sparsity_out(self, i):
            return sparsity

        def eval(self, arg):
            _, b = evaluate(np.asarray(arg[0]).ravel())
            return [ca.DM(sparsity, nlp.jacobian_values(b))]

    class Constraints(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("g", {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(nlp.nz, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(nlp.ng, 1)

        def eval(self, arg):
            return [evaluate(np.asarray(arg[0]).ravel())[0]]

        def has_jac_sparsity(self, oind, iind):
            return True

        def get_jac_sparsity(self, oind, iind, symmetric):
            return sparsity  # without it CasADi takes the Jacobian as dense, and so does IPOPT

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts):
            self._jacobian = Jacobian(name, opts)  # CasADi holds no reference to it
            return self._jacobian

    timing = {}
    hess_sparsity = ca.Sparsity(nlp.nz, nlp.nz, nlp.hess_colind.tolist(), nlp.hess_rows.tolist())

    class Hessian(ca.Callback):
        """CasADi's "hess_lag": (z, p, sigma, lam) -> the upper triangle of the Hessian of
        sigma f(z) + lam^T g(z); f is linear in z, so only the constraints' part is there."""

        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("hess_lag", {})

        def get_n_in(self):
            return 4

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return (ca.Sparsity.dense(nlp.nz, 1), ca.Sparsity(0, 1), ca.Sparsity.dense(1, 1), ca.Sparsity.dense(nlp.ng, 1))[i]

        def get_sparsity_out(self, i):
            return hess_sparsity

        def eval(self, arg):
            t = time.perf_counter()
            values = nlp.hessian_values(np.asarray(arg[0]).ravel(), np.asarray(arg[3]).ravel())
            timing.setdefault("hessian_first_call_s", time.perf_counter() - t)  # with JAX's compilation
            return [ca.DM(hess_sparsity, values)]

    g = Constraints()
    z = ca.MX.sym("z", nlp.nz)
    scale = nlp.Ts / nlp.problem.cost_scale
    opts = {"ipopt.max_iter": max_iter, "ipopt.tol": 1e-8, "ipopt.print_level": print_level, "print_time": False}
    if hessian == "exact":
        h = Hessian()  # held here for as long as the solver runs: CasADi holds no reference to it
        opts["hess_lag"] = h
    else:
        opts["ipopt.hessian_approximation"] = "limited-memory"
    solver = ca.nlpsol("ipopt", "ipopt", {"x": z, "f": z[-1] * scale, "g": g(z)}, opts)
    t = time.perf_counter()
    out = solver(x0=z0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    seconds = time.perf_counter() - t
    stats = dict(solver.stats(), **timing)
    return np.asarray(out["x"]).ravel(), stats, seconds


def run(name: str, intervals: int, substeps: int, max_iter: int = 3000, print_level: int = 0,
        hessian: str = "exact") -> dict:  # fmt: skip
    problem, data, guess = problems.f16_problem(name, intervals, intervals // 5, substeps)
    t = time.perf_counter()
    ours = optimize.solve(problem, guess, data, options=optimize.Options(hessian="bfgs", max_iter=1500), progress=False)
    ours_s = time.perf_counter() - t
    nlp = IntervalNLP(problem, data)
    states, controls, horizon = (np.asarray(a) for a in guess)
    z, stats, ipopt_s = solve_ipopt(nlp, nlp.pack(states, controls, horizon), max_iter=max_iter, print_level=print_level,
                                    hessian=hessian)  # fmt: skip
    X, U, T = nlp.split(z)
    g, _ = nlp.g(z)
    violation = np.max(np.maximum(np.maximum(nlp.lbg - g, g - nlp.ubg), 0.0))
    record = {
        "problem": problem.name, "intervals": intervals, "substeps": substeps, "rk4_steps": intervals * substeps,
        "jaxflight": {"status": ours.status.name.lower(), "iterations": ours.iterations, "horizon_s": ours.horizon,
                      "max_violation": ours.max_violation, "seconds_first_call": ours_s},
        "ipopt": {"status": stats["return_status"], "iterations": int(stats["iter_count"]), "horizon_s": float(T),
                  "max_violation_scaled": float(violation), "seconds": ipopt_s,
                  "hessian": hessian, "transcription": "one shooting interval per control interval"}
                 | ({"seconds_first_hessian_call": stats["hessian_first_call_s"]} if "hessian_first_call_s" in stats else {}),
        "horizon_relative_difference": float(T) / ours.horizon - 1.0,
        "max_state_difference": {n: float(np.max(np.abs(X[:, i] - ours.states[:, i])))
                                 for i, n in enumerate(problem.state_names)},
    }  # fmt: skip
    print(f"{problem.name}, {intervals} x {substeps} RK4 steps: jaxflight {ours.status.name.lower()} in {ours.iterations} "
          f"iterations, horizon {ours.horizon:.6f} s ({ours_s:.0f} s); IPOPT {stats['return_status']} in "
          f"{stats['iter_count']} iterations, horizon {float(T):.6f} s ({ipopt_s:.0f} s); difference "
          f"{100 * record['horizon_relative_difference']:+.5f} %")  # fmt: skip
    return record


def check_hessian(name: str = "reversal", intervals: int = 10, substeps: int = 2, seed: int = 0) -> dict:
    """The exact Hessian of ``lam^T g(z)`` (:meth:`IntervalNLP.hessian_values`) against two dense ones
    on a small problem, at the guess perturbed at random (1 % of each variable's scale) with random
    multipliers: ``jax.hessian`` of the whole Lagrangian (``g`` written again as one JAX function
    of ``z``), and central differences (step 1e-6) of ``J(z)^T lam`` from the sparse Jacobian
    (:meth:`IntervalNLP.jacobian_values`). Also: the dense Hessian's largest entry outside the pattern
    (must be 0). Prints and returns the largest differences, absolute and relative to the largest entry."""
    problem, data, guess = problems.f16_problem(name, intervals, max(intervals // 5, 1), substeps)
    nlp = IntervalNLP(problem, data)
    rng = np.random.default_rng(seed)
    z = nlp.pack(*(np.asarray(a) for a in guess)) + 0.01 * rng.standard_normal(nlp.nz)
    lam = rng.standard_normal(nlp.ng)
    N, nx, nu = nlp.N, nlp.nx, nlp.nu
    ks, nodes = jnp.arange(N), jnp.arange(1, N + 1)

    def lagrangian(z):
        zX = z[: (N + 1) * nx].reshape(N + 1, nx)
        zU = z[(N + 1) * nx : (N + 1) * (nx + nu)].reshape(N + 1, nu)
        zT = z[-1]
        initial = jnp.concatenate([zX[0, nlp.fixed]] + ([zU[0]] if nlp.n0 > len(nlp.fixed) else [])) - nlp.initial_target
        interval = jax.vmap(nlp._interval, in_axes=(0, 0, 0, 0, None))(ks, zX[:-1], zU[:-1], zU[1:], zT)
        parts = [initial, interval.at[:, :nx].add(-zX[1:]).ravel()]
        if nlp.n_path:
            parts.append(jax.vmap(nlp._node, in_axes=(0, 0, 0, None))(nodes, zX[1:], zU[1:], zT).ravel())
        parts.append(nlp._terminal(zX[-1], zU[-1], zT))
        return jnp.asarray(lam) @ jnp.concatenate(parts)

    ours = nlp.hessian_dense(z, lam)
    dense = np.asarray(jax.hessian(lagrangian)(jnp.asarray(z)))
    if not np.allclose(nlp.g(z)[0] @ lam, float(lagrangian(jnp.asarray(z))), rtol=1e-12, atol=1e-12):
        raise AssertionError("the dense check's g(z) is not the benchmark's")
    jac = np.zeros((nlp.ng, nlp.nz))

    def gradient(zz):  # J(zz)^T lam, the Jacobian dense
        jac[nlp.rows, nlp.cols] = nlp.jacobian_values(nlp.g(zz)[1])
        return jac.T @ lam

    step = 1e-6
    fd = np.empty((nlp.nz, nlp.nz))
    for j in range(nlp.nz):
        e = np.zeros(nlp.nz)
        e[j] = step
        fd[:, j] = (gradient(z + e) - gradient(z - e)) / (2 * step)
    inside = np.zeros((nlp.nz, nlp.nz), bool)
    inside[nlp.hess_rows, nlp.hess_cols] = inside[nlp.hess_cols, nlp.hess_rows] = True
    biggest = float(np.max(np.abs(dense)))
    out = {
        "problem": problem.name, "intervals": intervals, "substeps": substeps, "nz": nlp.nz, "ng": nlp.ng,
        "hessian_nonzeros_upper": int(nlp.hess_rows.size), "largest_entry": biggest,
        "max_difference_jax_hessian": float(np.max(np.abs(ours - dense))),
        "max_difference_finite_differences": float(np.max(np.abs(ours - fd))),
        "max_entry_outside_pattern": float(np.max(np.abs(np.where(inside, 0.0, dense)))),
    }  # fmt: skip
    print(f"{problem.name}, {intervals} x {substeps} RK4 steps: {nlp.nz} variables, {out['hessian_nonzeros_upper']} "
          f"nonzeros in the Hessian's upper triangle, largest entry {biggest:.3e}; largest difference against "
          f"jax.hessian {out['max_difference_jax_hessian']:.3e} ({out['max_difference_jax_hessian'] / biggest:.1e} of it), "
          f"against central differences of the Jacobian {out['max_difference_finite_differences']:.3e} "
          f"({out['max_difference_finite_differences'] / biggest:.1e}); largest entry outside the pattern "
          f"{out['max_entry_outside_pattern']:.1e}")  # fmt: skip
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("reversal", "climb"))
    ap.add_argument("--max-iter", type=int, default=3000, help="IPOPT's iteration limit")
    ap.add_argument("--verbose", action="store_true", help="IPOPT's iteration log (print_level 5)")
    ap.add_argument("--hessian", choices=("exact", "limited-memory"), default="exact",
                    help="IPOPT's Hessian of the Lagrangian: exact (by JAX) or its L-BFGS approximation")
    ap.add_argument("--check-hessian", action="store_true",
                    help="only check the exact Hessian against dense ones on a small reversal (10 intervals x 2 RK4 steps)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if args.check_hessian:
        return check_hessian()
    result = {"benchmark": "f16_ipopt", "date": time.strftime("%Y-%m-%d"), "machine": _machine(), "jax": jax.__version__}
    import casadi

    result["casadi"] = casadi.__version__
    for name, intervals in (("reversal", 100), ("climb", 200)):
        if args.only in (None, name):
            result[name] = run(name, intervals, 10, max_iter=args.max_iter, print_level=5 if args.verbose else 0,
                               hessian=args.hessian)  # fmt: skip
            write_json(args.json, result)  # each problem's record as soon as it is there
    return result


if __name__ == "__main__":
    main()
