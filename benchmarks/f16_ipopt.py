"""The F-16 problems of jaxflight.optimize cross-checked with IPOPT: the same discrete problem, another solver.

jaxflight.optimize solves a problem by multiple shooting over segments of several control
intervals with its own interior-point method. Here the same discretisation (node controls linear
between nodes, the same RK4 steps, the same path, rate, bound and terminal constraints at the same
nodes) is handed to IPOPT 3.14 (through CasADi, with MUMPS and its limited-memory Hessian) in
another transcription: every control interval its own shooting interval, node states and controls
as the variables. The model and its integration are jaxflight's (`optimize.segment_rollout` of
one interval, evaluated and differentiated by JAX: forward-mode Jacobians per interval and per
node, assembled into the sparse constraint Jacobian), so what is checked is the solver and the
transcription: the two optima of one discrete problem must agree.

Each problem is solved first by jaxflight (BFGS Hessians, from its built-in guess), then by IPOPT
from the same guess, cold. Printed and saved: both horizons, their relative difference, IPOPT's
iterations, status and time, and the largest difference of the two state histories.

Run:
    pip install ".[bench]"      # or: pip install casadi
    python benchmarks/f16_ipopt.py --only reversal --json benchmarks/results/f16_ipopt.json   # about 5 minutes
    python benchmarks/f16_ipopt.py --only climb --verbose    # IPOPT had not finished after 20 minutes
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


def solve_ipopt(nlp: IntervalNLP, z0, max_iter=3000, print_level=0):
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

        def has_jacobian(self):
            return True

        def get_jacobian(self, name, inames, onames, opts):
            self._jacobian = Jacobian(name, opts)  # CasADi holds no reference to it
            return self._jacobian

    g = Constraints()
    z = ca.MX.sym("z", nlp.nz)
    scale = nlp.Ts / nlp.problem.cost_scale
    solver = ca.nlpsol("ipopt", "ipopt", {"x": z, "f": z[-1] * scale, "g": g(z)}, {
        "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8,
        "ipopt.print_level": print_level, "print_time": False,
    })  # fmt: skip
    t = time.perf_counter()
    out = solver(x0=z0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    seconds = time.perf_counter() - t
    stats = solver.stats()
    return np.asarray(out["x"]).ravel(), stats, seconds


def run(name: str, intervals: int, substeps: int, max_iter: int = 3000, print_level: int = 0) -> dict:
    problem, data, guess = problems.f16_problem(name, intervals, intervals // 5, substeps)
    t = time.perf_counter()
    ours = optimize.solve(problem, guess, data, options=optimize.Options(hessian="bfgs", max_iter=1500), progress=False)
    ours_s = time.perf_counter() - t
    nlp = IntervalNLP(problem, data)
    states, controls, horizon = (np.asarray(a) for a in guess)
    z, stats, ipopt_s = solve_ipopt(nlp, nlp.pack(states, controls, horizon), max_iter=max_iter, print_level=print_level)
    X, U, T = nlp.split(z)
    g, _ = nlp.g(z)
    violation = np.max(np.maximum(np.maximum(nlp.lbg - g, g - nlp.ubg), 0.0))
    record = {
        "problem": problem.name, "intervals": intervals, "substeps": substeps, "rk4_steps": intervals * substeps,
        "jaxflight": {"status": ours.status.name.lower(), "iterations": ours.iterations, "horizon_s": ours.horizon,
                      "max_violation": ours.max_violation, "seconds_first_call": ours_s},
        "ipopt": {"status": stats["return_status"], "iterations": int(stats["iter_count"]), "horizon_s": float(T),
                  "max_violation_scaled": float(violation), "seconds": ipopt_s,
                  "hessian": "limited-memory", "transcription": "one shooting interval per control interval"},
        "horizon_relative_difference": float(T) / ours.horizon - 1.0,
        "max_state_difference": {n: float(np.max(np.abs(X[:, i] - ours.states[:, i])))
                                 for i, n in enumerate(problem.state_names)},
    }  # fmt: skip
    print(f"{problem.name}, {intervals} x {substeps} RK4 steps: jaxflight {ours.status.name.lower()} in {ours.iterations} "
          f"iterations, horizon {ours.horizon:.6f} s ({ours_s:.0f} s); IPOPT {stats['return_status']} in "
          f"{stats['iter_count']} iterations, horizon {float(T):.6f} s ({ipopt_s:.0f} s); difference "
          f"{100 * record['horizon_relative_difference']:+.5f} %")  # fmt: skip
    return record


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("reversal", "climb"))
    ap.add_argument("--max-iter", type=int, default=3000, help="IPOPT's iteration limit")
    ap.add_argument("--verbose", action="store_true", help="IPOPT's iteration log (print_level 5)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    result = {"benchmark": "f16_ipopt", "date": time.strftime("%Y-%m-%d"), "machine": _machine(), "jax": jax.__version__}
    import casadi

    result["casadi"] = casadi.__version__
    for name, intervals in (("reversal", 100), ("climb", 200)):
        if args.only in (None, name):
            result[name] = run(name, intervals, 10, max_iter=args.max_iter, print_level=5 if args.verbose else 0)
            write_json(args.json, result)  # each problem's record as soon as it is there
    return result


if __name__ == "__main__":
    main()
