"""jaxflight.optimize: the multiple-shooting transcription and the interior-point solver.

The oracle is the brachistochrone, whose minimum time has a closed form (the cycloid through
both end points, solved here by bisection on its parameter): independent of the solver.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import optimize
from jaxflight.optimize import _driver, _problem, _solver

G = 9.80665
X_F, Y_F = 10.0, -5.0


def _dynamics(x, u, t, data):
    theta, v = u[0], x[2]
    return jnp.stack([v * jnp.sin(theta), -v * jnp.cos(theta), G * jnp.cos(theta)])


TARGET = jnp.asarray([X_F, Y_F])


def brachistochrone(intervals=60, segments=12, **kw) -> optimize.Problem:
    """Fastest descent from rest at the origin to the point ``data`` (x, y) (m)."""
    args = dict(
        dynamics=_dynamics, state_names=["x (m)", "y (m)", "v (m/s)"], control_names=["theta (rad)"],
        initial_state=lambda data: jnp.zeros(3), state_scale=[10.0, 10.0, 10.0], control_scale=[1.0], time_scale=2.0,
        intervals=intervals, segments=segments, control_lower=[0.0], control_upper=[np.pi],
        terminal=lambda x, u, T, data: x[:2] - data, terminal_names=["x (m)", "y (m)"], terminal_scale=[10.0, 10.0],
        minimize_time=True, name="brachistochrone",
    )  # fmt: skip
    args.update(kw)
    return optimize.Problem(**args)


def cycloid(x_f, y_f):
    """Minimum descent time from rest at the origin to (x_f, y_f < 0) and the radius R of the
    cycloid x = R (p - sin p), y = -R (1 - cos p) through the end point (p = t sqrt(g / R)), its
    parameter found by bisection."""
    lo, hi = 1e-9, 2.0 * np.pi - 1e-9
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (mid - np.sin(mid)) / (1.0 - np.cos(mid)) < x_f / -y_f:
            lo = mid
        else:
            hi = mid
    radius = x_f / (lo - np.sin(lo))
    return lo * np.sqrt(radius / G), radius


@pytest.fixture(scope="module")
def problem():
    return brachistochrone()


@pytest.fixture(scope="module")
def solution(problem):
    guess = optimize.guess_linear(problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    return optimize.solve(problem, guess, TARGET, progress=False)


def test_brachistochrone_matches_the_cycloid(solution):
    assert solution.status == optimize.SolveStatus.CONVERGED, solution.message()
    assert solution.max_violation < 1e-7
    # 60 RK4 intervals: the discretisation error is far below this
    time, radius = cycloid(X_F, Y_F)
    assert solution.horizon == pytest.approx(time, rel=1e-6)
    # the optimal path ends where asked, starting at rest
    np.testing.assert_allclose(solution.states[-1, :2], [X_F, Y_F], atol=1e-6)
    np.testing.assert_allclose(solution.states[0], 0.0, atol=1e-12)
    # the speed is sqrt(2 g |y|) (energy); on the cycloid the path angle from the vertical is
    # p / 2, so theta turns at sqrt(g / R) / 2 (away from the start, where v = 0 leaves theta free)
    np.testing.assert_allclose(solution.states[:, 2], np.sqrt(2.0 * G * -solution.states[:, 1]), rtol=1e-5, atol=1e-5)
    rate = np.diff(solution.controls[:, 0]) / np.diff(solution.time)
    np.testing.assert_allclose(rate[5:-5], 0.5 * np.sqrt(G / radius), rtol=1e-4)


def test_history_and_message(solution):
    h = solution.history
    assert len(h["objective"]) == solution.iterations
    assert np.all(np.isfinite(h["max_violation"]))
    assert h["max_violation"][-1] < h["max_violation"][0]
    assert "converged" in solution.message()


def test_stage_jacobians_match_finite_differences(problem):
    tr = optimize.transcribe(problem)
    guess = optimize.guess_linear(problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    s, c = tr.pack(*guess)
    v = jnp.concatenate([s[3], c[3]]) + 0.01 * jnp.sin(jnp.arange(s.shape[1] + c.shape[1]))

    def outputs(vv):
        s_next, g, cost = tr.program.stage(3, vv, TARGET)
        return jnp.concatenate([s_next, g, cost[None]])

    value, jacobian = _solver._value_and_jacobian(outputs, v)
    h = 1e-6
    fd = np.stack([(outputs(v.at[i].add(h)) - outputs(v.at[i].add(-h))) / (2 * h) for i in range(v.shape[0])], axis=1)
    np.testing.assert_allclose(value, outputs(v), rtol=0, atol=0)
    np.testing.assert_allclose(jacobian, fd, rtol=1e-6, atol=1e-8)


def test_block_newton_step_equals_a_dense_solve(problem):
    """The stage-wise elimination solves the same KKT system as a dense solve of it."""
    tr = optimize.transcribe(brachistochrone(intervals=8, segments=4))
    program = tr.program
    guess = optimize.guess_linear(tr.problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    s, c = tr.pack(*guess)
    state = _solver.initial_state(program, s, c, TARGET, _solver.Options())
    out, jac, hess, outT, jacT, hessT, r0, C0 = _solver._derivatives(program, state.x, TARGET)
    ng, ne = state.x.sig.shape[1], state.x.lamT.shape[0]
    (s_next, g, _, e, _, _), (A, Gm, dl, E, GT, dlT) = _solver._split(program, out, jac, outT, jacT, ng, ne)
    rng = np.random.default_rng(0)
    S, ns, nv = A.shape[0], program.n_state, A.shape[2]
    Q = np.stack([m @ m.T + np.eye(nv) for m in rng.normal(size=(S, nv, nv))])
    QT = np.eye(ns) * 2.0
    q, qT = rng.normal(size=(S, nv)), rng.normal(size=ns)
    d = np.asarray(s_next - s[1:])
    (dv, dsS, dlam0, dlam, dlamT), (pos, neg) = _solver._solve_blocks(program, Q, q, A, d, QT, qT, E, e, C0, r0)
    # the dense system over z = (v_0 .. v_{S-1}, s_S) and the multipliers (r0, dynamics, terminal)
    nz = S * nv + ns
    H = np.zeros((nz, nz))
    rhs = np.zeros(nz)
    for k in range(S):
        H[k * nv : (k + 1) * nv, k * nv : (k + 1) * nv] = Q[k]
        rhs[k * nv : (k + 1) * nv] = q[k]
    H[S * nv :, S * nv :] = QT
    rhs[S * nv :] = qT
    rows = [np.concatenate([np.asarray(C0), np.zeros((C0.shape[0], nz - ns))], axis=1)]
    for k in range(S):
        row = np.zeros((ns, nz))
        row[:, k * nv : (k + 1) * nv] = A[k]
        row[:, (k + 1) * nv : (k + 1) * nv + ns] -= np.eye(ns)
        rows.append(row)
    rows.append(np.concatenate([np.zeros((ne, nz - ns)), np.asarray(E)], axis=1))
    J = np.concatenate(rows)
    K = np.block([[H, J.T], [J, np.zeros((J.shape[0], J.shape[0]))]])
    sol = np.linalg.solve(K, -np.concatenate([rhs, np.asarray(r0), d.ravel(), np.asarray(e)]))
    np.testing.assert_allclose(np.concatenate([np.ravel(dv), dsS]), sol[:nz], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(np.concatenate([dlam0, np.ravel(dlam), dlamT]), sol[nz:], rtol=1e-9, atol=1e-10)
    eig = np.linalg.eigvalsh(K)
    assert (int(pos), int(neg)) == (int(np.sum(eig > 0)), int(np.sum(eig < 0)))


def test_an_unreachable_target_is_not_reported_as_solved(problem):
    """From rest no path rises: a target above the start is infeasible."""
    target = jnp.asarray([10.0, 2.0])
    guess = optimize.guess_linear(problem, target, [10.0, 2.0, 5.0], [1.0], 2.0)
    sol = optimize.solve(problem, guess, target, options=optimize.Options(max_iter=60), progress=False)
    assert sol.status in (optimize.SolveStatus.INFEASIBLE, optimize.SolveStatus.ITERATION_LIMIT)
    assert sol.max_violation > 1e-3
    assert "most violated" in sol.message()
    assert np.all(np.isfinite(sol.states))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"control_lower": [1.0], "control_upper": [0.0]}, "control bounds cross"),
        ({"segments": 7}, "must divide intervals"),
        ({"state_scale": [10.0, 0.0, 1.0]}, "state_scale must be positive"),
        ({"state_scale": [1.0, 1.0]}, r"state_scale must have shape \(3,\)"),
        ({"controls": "cubic"}, "controls must be 'linear' or 'constant'"),
        ({"minimize_time": False}, "has no cost"),
        ({"horizon_bounds": (10.0, 1.0)}, "horizon_bounds"),
        ({"legs": (4, 4, 5)}, r"sum to 13, not to segments \(12\)"),
        ({"legs": (6, 0, 6)}, "legs must be positive"),
        ({"leg_end": lambda x, u, t, leg, data: x[:1]}, "leg_end and leg_end_names go together"),
    ],
)
def test_malformed_problems_are_refused_at_construction(change, match):
    kw = dict(intervals=60, segments=12)
    kw.update(change)
    intervals, segments = kw.pop("intervals"), kw.pop("segments")
    with pytest.raises(ValueError, match=match):
        if "minimize_time" in kw:
            optimize.Problem(
                dynamics=_dynamics, state_names=["x", "y", "v"], control_names=["theta"], initial_state=lambda d: jnp.zeros(3),
                state_scale=[1.0] * 3, control_scale=[1.0], time_scale=1.0, intervals=intervals, segments=segments,
            )  # fmt: skip
        else:
            brachistochrone(intervals=intervals, segments=segments, **kw)


def test_bad_guesses_are_refused(problem):
    states, controls, T = optimize.guess_linear(problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    with pytest.raises(ValueError, match="guess states must have shape"):
        optimize.solve(problem, (states[:-1], controls, T), TARGET, progress=False)
    with pytest.raises(ValueError, match="NaN or inf"):
        optimize.solve(problem, (states.at[3, 1].set(jnp.nan), controls, T), TARGET, progress=False)


def test_a_killed_solve_resumes_from_its_checkpoint(problem, solution, tmp_path):
    path = tmp_path / "solve.npz"
    guess = optimize.guess_linear(problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    _, fns = optimize._driver._compiled(problem)
    # run 5 iterations and leave their checkpoint, as a killed solve would
    states, controls, horizon = guess
    state = fns["start"](jnp.asarray(states), jnp.asarray(controls), jnp.asarray(horizon, jnp.float64), TARGET, optimize.Options())
    state = fns["chunk"](state, TARGET, optimize.Options(), jnp.asarray(5))
    optimize._driver.save_checkpoint(path, state)
    resumed = optimize.solve(problem, guess, TARGET, progress=False, checkpoint=path)
    assert resumed.status == optimize.SolveStatus.CONVERGED
    assert resumed.iterations == solution.iterations  # neither lost nor repeated
    assert resumed.horizon == pytest.approx(solution.horizon, rel=1e-12)
    assert not path.exists()


def test_a_batch_of_problems_in_one_call(problem, solution):
    targets = jnp.asarray([[X_F, Y_F], [8.0, -6.0]])
    guesses = [optimize.guess_linear(problem, t, [t[0], t[1], 10.0], [1.0], 2.0) for t in targets]
    batched = tuple(jnp.stack([g[i] for g in guesses]) for i in range(2)) + (jnp.asarray([2.0, 2.0]),)
    sols = optimize.solve_batch(problem, batched, targets, progress=False)
    assert [s.status for s in sols] == [optimize.SolveStatus.CONVERGED] * 2
    assert sols[0].horizon == pytest.approx(solution.horizon, rel=1e-8)  # the batch solves each problem as alone
    assert sols[1].horizon == pytest.approx(cycloid(8.0, -6.0)[0], rel=1e-6)


def test_the_report_of_a_solution(problem, solution, tmp_path):
    import json

    from jaxflight.optimize import cli

    cli.write_outputs(tmp_path, problem, solution, {"intervals": 60, "segments": 12, "substeps": 1, "rk4_dt_s": 0.03})
    record = json.loads((tmp_path / "solution.json").read_text())
    assert record["status"] == "converged" and record["horizon_s"] == pytest.approx(solution.horizon)
    with np.load(tmp_path / "solution.npz") as f:
        np.testing.assert_array_equal(f["states"], solution.states)
        assert f["history_max_violation"].shape == (solution.iterations,)
    for name in ("states", "controls", "convergence"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    assert "converged" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--intervals", "100", "--substeps", "1"], "RK4 step 3.500 s .* exceeds 0.1 s: use --substeps 35"),
        (["--segments", "7"], "--segments 7 must divide --intervals 1000"),
    ],
)
def test_the_command_refuses_a_bad_transcription_before_compiling(argv, match, tmp_path):
    from jaxflight import cli

    # the command's own function, without the CLI's process-wide JAX settings (main() makes them)
    args = cli.build_parser().parse_args(["optimize", "bryson", "--out", str(tmp_path / "out"), *argv])
    with pytest.raises(ValueError, match=match):
        args.run(args)
    assert not (tmp_path / "out").exists()  # nothing written


@pytest.mark.slow
def test_bryson_minimum_time_to_climb_from_the_command_line(tmp_path):
    """The external check: Bryson's problem (250 intervals x 14 RK4 steps, dt 0.09 s) against the
    independent CasADi + IPOPT solutions of the data file (324.57 s for its conventions) and the
    published 321-325 s."""
    import json

    from jaxflight import bryson, cli

    out = tmp_path / "bryson"
    args = cli.build_parser().parse_args(
        ["optimize", "bryson", "--out", str(out), "--intervals", "250", "--segments", "50", "--substeps", "14", "--quiet"]
    )
    code = args.run(args)
    record = json.loads((out / "solution.json").read_text())
    assert code == 0, record
    assert record["status"] == "converged"
    assert record["max_violation"] < 1e-6
    reference = bryson.data()["problem"]["reference_solutions_s"]["geometric h, natural cubic spline (dymos' conventions)"]
    assert record["horizon_s"] == pytest.approx(reference, rel=5e-3)
    lo, hi = bryson.data()["problem"]["expected_final_time_s"]
    assert lo * 0.99 <= record["horizon_s"] <= hi * 1.01
    with np.load(out / "solution.npz") as f:
        x = f["states"]
    np.testing.assert_allclose(x[-1, 1], 20000.0, atol=1e-2)  # the final altitude
    assert bryson.mach_number(x[-1, 1], x[-1, 2]) == pytest.approx(1.0, abs=1e-6)
    assert abs(x[-1, 3]) < 1e-6
    assert not (out / "checkpoint.npz").exists()


def test_float32_solves_to_its_stated_accuracy(problem):
    """In float32 the default tolerances are 1e-5 (scaled); t_f is then within 1e-5 of the cycloid."""
    target = TARGET.astype(jnp.float32)
    states, controls, T = optimize.guess_linear(problem, target, [X_F, Y_F, 10.0], [1.0], 2.0)
    sol = optimize.solve(problem, (states.astype(jnp.float32), controls.astype(jnp.float32), T), target, progress=False)
    assert sol.status == optimize.SolveStatus.CONVERGED, sol.message()
    assert sol.states.dtype == np.float32 and sol.controls.dtype == np.float32
    assert sol.max_violation < 1e-4
    assert sol.horizon == pytest.approx(cycloid(X_F, Y_F)[0], rel=1e-5)


def test_bfgs_hessians_reach_the_cycloid_too(problem):
    """The partitioned BFGS approximation (forward-mode Jacobians only) converges to the same
    optimum as exact Hessians, in more iterations."""
    guess = optimize.guess_linear(problem, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    bfgs = optimize.solve(problem, guess, TARGET, options=optimize.Options(hessian="bfgs", max_iter=400), progress=False)
    assert bfgs.converged, bfgs.message()
    t_f, _ = cycloid(X_F, Y_F)
    assert abs(bfgs.horizon - t_f) < 1e-6 * t_f
    with pytest.raises(ValueError, match="hessian"):
        optimize.solve(problem, guess, TARGET, options=optimize.Options(hessian="newton"), progress=False)


def test_initial_controls_are_held_when_given(problem):
    """``initial_control`` fixes the first node's controls (here a steep start the optimum does
    not take), and the constraint is named."""
    fixed = brachistochrone(initial_control=lambda data: jnp.asarray([0.2]))
    guess = optimize.guess_linear(fixed, TARGET, [X_F, Y_F, 10.0], [1.0], 2.0)
    sol = optimize.solve(fixed, guess, TARGET, progress=False)
    assert sol.converged, sol.message()
    assert abs(sol.controls[0, 0] - 0.2) < 1e-9
    t_f, _ = cycloid(X_F, Y_F)
    assert sol.horizon > t_f + 1e-4  # a constrained start costs time


# ----------------------------------------------------------------------------- legs and waypoints

WAYPOINTS, CAPTURE, FINISH = np.array([[3.0, 4.0], [8.0, 2.0]]), 0.5, np.array([10.0, 6.0])


def _course(**kw) -> optimize.Problem:
    """A point at unit speed, its heading the control (piecewise constant, so that each leg's
    optimum, a straight line, is exactly representable): from the origin through a circle of
    radius CAPTURE about each waypoint to FINISH, in minimum time; one leg per waypoint, its
    capture held at the leg's end (the last leg's rows -1, FINISH a terminal condition)."""

    def leg_end(x, u, t, leg, data):
        w = jnp.asarray(WAYPOINTS)[jnp.minimum(leg, 1)]
        return jnp.where(leg < 2, jnp.sqrt(jnp.sum((x[:2] - w) ** 2)) - CAPTURE, -1.0)[None]

    args = dict(
        dynamics=lambda x, u, t, data: jnp.stack([jnp.cos(u[0]), jnp.sin(u[0])]), state_names=["x (m)", "y (m)"],
        control_names=["heading (rad)"], initial_state=lambda data: jnp.zeros(2), state_scale=[10.0, 10.0],
        control_scale=[1.0], time_scale=10.0, intervals=12, segments=6, controls="constant",
        terminal=lambda x, u, T, data: x - jnp.asarray(FINISH), terminal_names=["x (m)", "y (m)"], terminal_scale=[10.0, 10.0],
        minimize_time=True, legs=(2, 2, 2), leg_end=leg_end, leg_end_names=["distance - capture radius (m)"],
        name="course",
    )  # fmt: skip
    args.update(kw)
    return optimize.Problem(**args)


def _shortest_course():
    """The shortest path from the origin through both capture circles to FINISH, independently:
    a polyline through one point on each circle, found by alternating exact searches over each
    circle's angle (a fine grid, then a finer one about its best)."""
    points = WAYPOINTS.copy()

    def on_circle(centre, before, after):
        best = 0.0
        for span, n in ((np.pi, 20001), (1e-3, 20001), (1e-6, 20001)):
            angles = best + np.linspace(-span, span, n)
            p = centre + CAPTURE * np.stack([np.cos(angles), np.sin(angles)], axis=1)
            best = angles[np.argmin(np.linalg.norm(p - before, axis=1) + np.linalg.norm(after - p, axis=1))]
        return centre + CAPTURE * np.array([np.cos(best), np.sin(best)])

    for _ in range(40):
        points[0] = on_circle(WAYPOINTS[0], np.zeros(2), points[1])
        points[1] = on_circle(WAYPOINTS[1], points[0], FINISH)
    path = np.concatenate([np.zeros((1, 2)), points, FINISH[None]])
    return np.linalg.norm(np.diff(path, axis=0), axis=1), points


def test_a_course_in_legs_is_the_shortest_path_through_its_waypoints():
    """Each leg's duration is free: the minimum time at unit speed is the length of the shortest
    path through the capture circles, leg by leg, and the leg ends lie on those circles."""
    problem = _course()
    guess = optimize.guess_linear(problem, None, FINISH, [np.arctan2(6.0, 10.0)], 12.0)
    sol = optimize.solve(problem, guess, None, progress=False)
    lengths, points = _shortest_course()
    assert sol.converged, sol.message()
    assert sol.max_violation < 1e-8
    np.testing.assert_allclose(sol.horizon, lengths.sum(), rtol=1e-8)
    np.testing.assert_allclose(sol.leg_durations, lengths, rtol=1e-5)
    # the nodes sit evenly in each leg, and the leg ends are the waypoints' points of the path
    np.testing.assert_allclose(sol.time, np.concatenate([[0.0], np.cumsum(np.repeat(lengths / 4.0, 4))]), rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(sol.states[[4, 8]], points, atol=1e-4)
    # a finer transcription started from it keeps its legs
    finer = _course(intervals=24, segments=6)
    states, controls, legs = optimize.guess_from(finer, sol)
    np.testing.assert_allclose(legs, sol.leg_durations)
    np.testing.assert_allclose(states[8], sol.states[4], atol=1e-12)
    with pytest.raises(ValueError, match="needs their durations"):
        optimize.guess_from(finer, dataclasses.replace(sol, leg_durations=None))


def test_a_missed_waypoint_is_named_as_the_most_violated_constraint():
    """A consistent course (straight legs at unit speed, every equality held) that passes 2 m
    from the second waypoint, 1.5 m outside its capture circle: the report names that row, at
    the end of leg 2, with its value."""
    problem = _course()
    miss = WAYPOINTS[1] + np.array([0.0, 2.0])
    corners = np.stack([np.zeros(2), WAYPOINTS[0], miss, FINISH])
    legs = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    w = np.linspace(0.0, 1.0, 5)[:-1, None]
    states = np.concatenate([a + w * (b - a) for a, b in zip(corners[:-1], corners[1:])] + [FINISH[None]])
    headings = np.arctan2(*np.diff(corners, axis=0).T[::-1])
    controls = np.concatenate([np.repeat(headings, 4), headings[-1:]])[:, None]
    tr = optimize.transcribe(problem)
    s, c = tr.pack(jnp.asarray(states), jnp.asarray(controls), jnp.asarray(legs))
    f = _driver._finish(problem, tr, s, c, None)
    assert np.max(np.abs(np.asarray(f["eq"]))) < 1e-12
    name, value = _driver._worst(problem, np.asarray(f["eq"]), np.asarray(f["ineq"]))
    assert name == "distance - capture radius (m) <= 0 at the end of leg 2"
    np.testing.assert_allclose(value, 1.5 - _problem.BOUND_RELAXATION, rtol=1e-12)
