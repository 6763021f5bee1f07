"""The F-16 problems of jaxflight.optimize: the point-mass model's optimum, flown by the rigid body.

Independent references: the minimum time of a 180 deg reversal lies above pi over the largest
turn rate that 7 g allows at 200 m/s (g sqrt(7^2 - 1) / V: 9.24 s) and below the 70 deg-bank level
turn of the initial guess (23 s); the rigid body flying the optimal commands must stay within the
issue's 50 m horizontally and 30 m vertically of the optimal path.
"""

import json

import numpy as np
import pytest

from jaxflight.optimize import cli as optimize_cli

G, V0 = 9.80665, 200.0


@pytest.fixture(scope="module")
def reversal(tmp_path_factory):
    from jaxflight import cli

    out = tmp_path_factory.mktemp("reversal")
    args = cli.build_parser().parse_args(
        ["optimize", "f16-reversal", "--out", str(out), "--intervals", "40", "--segments", "10", "--substeps", "20", "--quiet"]
    )
    code = args.run(args)
    return code, out


@pytest.mark.slow
def test_the_heading_reversal_converges_within_its_bounds(reversal):
    code, out = reversal
    record = json.loads((out / "solution.json").read_text())
    assert code == 0 and record["status"] == "converged", record
    assert record["max_violation"] < 1e-6
    fastest = np.pi / (G * np.sqrt(7.0**2 - 1.0) / V0)
    assert fastest < record["horizon_s"] < np.pi / (G * np.tan(np.radians(70.0)) / V0)
    with np.load(out / "solution.npz") as f:
        t, x, u = f["time_s"], f["states"], f["controls"]
    np.testing.assert_allclose(x[-1, [0, 1, 2, 5, 8]], [V0, 0.0, np.pi, 3000.0, 0.0], atol=1e-5)
    assert np.all(u[:, 0] <= np.radians(20.0) + 1e-9) and np.all(np.abs(u[:, 1]) <= np.pi + 1e-9)
    rates = np.abs(np.diff(u, axis=0)) / np.diff(t)[:, None]
    assert np.all(rates <= np.radians([20.0, 90.0]) * (1 + 1e-6) + 1e-9)


@pytest.mark.slow
def test_the_rigid_body_flies_the_optimal_reversal(reversal):
    _, out = reversal
    flight = json.loads((out / "rigid_body.json").read_text())
    assert flight["status"] == "ok" and flight["guided"] and abs(flight["lag_s"]) < 1.0, flight
    assert flight["max_horizontal_distance_m"] < 50.0 and flight["max_vertical_distance_m"] < 30.0, flight
    assert flight["peak_load_factor_g"] < 7.5  # the point mass held 7 g
    assert flight["terminal"]["psi (rad)"]["rigid_body"] == pytest.approx(0.0, abs=np.radians(1.8))  # 1 % of the reversal
    report = (out / "report.md").read_text()
    assert "rigid_body.png" in report and (out / "rigid_body.png").stat().st_size > 10_000
    from pyacmi import Acmi

    acmi = Acmi()
    acmi.load_acmi(filepath=str(out / "trajectory.acmi"))
    planes = {o.name: o for o in acmi.objects.values()}
    assert set(planes) == {"F-16 rigid body", "F-16 point mass (optimal)"}
    rigid = planes["F-16 rigid body"]
    assert rigid.roll(2.0) is not None and abs(rigid.roll(4.0)) > 30.0  # banked hard in the reversal


def test_a_too_coarse_f16_transcription_is_refused_before_compiling(tmp_path):
    from jaxflight import cli

    args = cli.build_parser().parse_args(["optimize", "f16-climb", "--out", str(tmp_path / "o"), "--intervals", "50"])
    with pytest.raises(ValueError, match="exceeds 0.02 s"):
        args.run(args)
    assert not (tmp_path / "o").exists()
    assert optimize_cli.MAX_RK4_DT["f16-climb"] == 0.02


# --------------------------------------------------------------------------- problem files

from pathlib import Path  # noqa: E402

from jaxflight.optimize import _file as problem_file  # noqa: E402

EXAMPLES = Path(problem_file.__file__).parent / "examples"


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('kind = "reversal"', 'kind = "loop"', r"reversal_5km.toml:5: \[problem\] kind: must be one of 'climb', 'reversal'"),
        ("altitude = 5000.0", "altitude = 20000.0", r":9: \[start\] altitude: must be within \[1000, 9000\] m"),
        ("max_load_factor = 6.0", "max_load_factor = \"six\"", r":13: \[limits\] max_load_factor: must be a number \(g\)"),
        ("segments = 20", "segments = 30", r":17: \[transcription\] segments: must divide intervals \(100\)"),
        ("[limits]", "[target]\naltitude = 6000.0\n[limits]", r":12: target: a reversal ends at its start's altitude"),
        ("max_load_factor = 6.0", "max_load_factor = 6.0\nflaps = 1", r"\[limits\] flaps: unknown field"),
        ("[start]", "[start\n", "not valid TOML"),
    ],
)  # fmt: skip
def test_problem_files_name_the_line_and_field(tmp_path, old, new, words):
    text = (EXAMPLES / "reversal_5km.toml").read_text()
    assert old in text
    path = tmp_path / "reversal_5km.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(problem_file.ProblemFileError, match=words):
        problem_file.load_problem(path)


def test_a_climb_must_climb_and_name_its_target(tmp_path):
    text = (EXAMPLES / "climb_to_7km.toml").read_text()
    for old, new, words in (("altitude = 7000.0", "altitude = 3050.0", r"\[target\] altitude: a climb must end above its start"),
                            ("[target]\naltitude = 7000.0    # m\n", "[target]\n", r"\[target\] altitude: is required")):  # fmt: skip
        assert old in text
        path = tmp_path / "climb.toml"
        path.write_text(text.replace(old, new, 1))
        with pytest.raises(problem_file.ProblemFileError, match=words):
            problem_file.load_problem(path)


def test_a_bad_problem_file_is_refused_before_anything_compiles(tmp_path, capsys):
    from jaxflight import cli

    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "reversal_5km.toml").read_text().replace("airspeed = 220.0", "airspeed = 400.0"))
    out = tmp_path / "out"
    assert cli.main(["optimize", str(bad), "--out", str(out), "--quiet"]) == 2
    assert "bad.toml:10: [start] airspeed: must be within [150, 250] m/s" in capsys.readouterr().err
    assert not out.exists()
    assert cli.main(["optimize", "no_such_problem", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no such problem file, and no shipped example of that name (examples: climb_to_7km, reversal_5km)" in err


def test_shipped_problem_files_build_the_problems_they_describe():
    """The reversal example starts in the level trim at 5,000 m, 220 m/s of the shipped calibration
    there (trimmed here independently), ends heading south at the same altitude and speed, and holds
    6 g; the climb example ends level at 7,000 m, 230 m/s."""
    import jax.numpy as jnp

    from jaxflight import optimize
    from jaxflight import point_mass as pm

    assert optimize.problem_examples() == ("climb_to_7km", "reversal_5km")
    spec = optimize.load_problem("reversal_5km")
    assert (spec.kind, spec.altitude, spec.airspeed, spec.max_load_factor, spec.params_at) == ("reversal", 5000.0, 220.0, 6.0, (5000.0, 220.0))
    problem, data, guess = optimize.build_problem(spec, 20, 4, 40, 15.0)
    trim = pm.trim(pm.calibrated_params(5000.0, 220.0).smooth(), 220.0, 5000.0)
    x0 = np.asarray(data["initial"])
    np.testing.assert_allclose(x0[[0, 1, 5, 6]], [220.0, 0.0, 5000.0, float(trim.state.alpha)], rtol=1e-9, atol=1e-12)
    assert problem.path_upper[0] == 6.0 and problem.path_names[0].startswith("load factor")
    south = jnp.asarray(x0).at[2].set(np.pi).at[8].set(0.0)  # heading south, wings level: every terminal residual 0
    np.testing.assert_allclose(problem.terminal(south, None, 10.0, data), 0.0, atol=1e-9)
    states, controls, horizon = guess
    assert states.shape == (21, 10) and float(horizon) == 15.0
    climb = optimize.load_problem("climb_to_7km")
    assert (climb.final_altitude, climb.final_airspeed, climb.params_at) == (7000.0, 230.0, (5000.0, 215.0))
    cproblem, cdata, _ = optimize.build_problem(climb, 20, 4, 40, 50.0)
    level = jnp.asarray(cdata["initial"]).at[0].set(230.0).at[5].set(7000.0).at[8].set(0.0)
    np.testing.assert_allclose(cproblem.terminal(level, None, 50.0, cdata), 0.0, atol=1e-9)


def test_the_problems_smoothed_params_trim_as_the_calibrated_tables_do():
    """Params.smooth("smooth") keeps the calibrated aircraft: where the level trim's alpha lies
    outside every rounding band, its trim thrust is the bilinear params'; the natural cubic
    splines through the nodes (smooth()'s default, the F-16 problems') lose 12-15 % of it there."""
    from jaxflight import point_mass as pm
    from jaxflight._tables import SMOOTH_WIDTH

    for h, v in ((6000.0, 225.0), (3000.0, 200.0), (9000.0, 250.0)):
        p = pm.calibrated_params(h, v)
        sharp, smooth = pm.trim(p, v, h), pm.trim(p.smooth("smooth"), v, h)
        bp = np.asarray(p.cd.row_axis.breakpoints)
        assert np.min(np.abs(float(sharp.state.alpha) - bp)) > SMOOTH_WIDTH * np.min(np.diff(bp))  # outside the bands
        np.testing.assert_allclose(float(smooth.command.thrust), float(sharp.command.thrust), rtol=1e-8)
        assert float(pm.trim(p.smooth(), v, h).command.thrust) < 0.92 * float(sharp.command.thrust)
    with pytest.raises(ValueError, match="'cubic' or 'smooth'"):
        p.smooth("linear")
    from jaxflight.optimize import problems

    assert problems.f16_data(tables="smooth")["params"].cd.interpolation == "smooth"
    assert problems.f16_data()["params"].cd.interpolation == "cubic"


def test_the_climb_on_the_schedule_flies_the_params_of_each_condition():
    """``f16_problem("climb", ..., schedule=True)``: the calibration scheduled along the flight.
    Its dynamics at a state of the climb (6,800 m, 280 m/s relative to the air: past the grid's
    250 m/s, so the 250 m/s edge) are those of the fixed params of that condition (NumPy
    interpolation, ``calibrated_params``), smoothed alike; with the fixed params of the climb's
    middle (6,000 m, 225 m/s) they are not."""
    import jax.numpy as jnp

    from jaxflight import point_mass as pm
    from jaxflight.optimize import problems

    problem, data, _ = problems.f16_problem("climb", 20, 4, 10, schedule=True)
    assert isinstance(data["params"], pm.ScheduledParams) and data["params"].base.cd.interpolation == "cubic"
    x = np.asarray(data["initial"]).copy()
    x[[0, 1, 5, 6]] = [280.0, 0.3, 6800.0, np.radians(2.5)]
    x, u, t = jnp.asarray(x), jnp.asarray([np.radians(3.0), 0.1]), jnp.asarray(4.0)
    got = np.asarray(problem.dynamics(x, u, t, data))
    fixed = dict(data, params=pm.calibrated_params(6800.0, 250.0).smooth())
    np.testing.assert_allclose(got, np.asarray(problem.dynamics(x, u, t, fixed)), rtol=1e-11, atol=1e-12)
    middle = dict(data, params=pm.calibrated_params(*problems.F16_CLIMB_PARAMS_AT).smooth())
    assert abs(got[0] - float(problem.dynamics(x, u, t, middle)[0])) > 1e-3  # dV/dt: another drag
    # the start is trimmed on the schedule's 3,000 m, 200 m/s node
    rates = np.asarray(problem.dynamics(data["initial"], data["initial_command"], jnp.asarray(0.0), data))
    np.testing.assert_allclose(rates[[0, 1, 2, 6, 7, 8]], 0.0, atol=1e-7)
    with pytest.raises(ValueError, match="without params or params_at"):
        problems.f16_data(params_at=problems.F16_CLIMB_PARAMS_AT, schedule=True)


@pytest.mark.slow
def test_the_flight_records_both_models_drag_where_the_rigid_body_flew():
    """``RigidBodyFlight.drag`` / ``point_mass_drag`` on 1 s of trimmed level flight (a
    "solution" that holds the point mass's trim, flown on its commands alone). References computed
    here: level and steady, the rigid body's drag is its thrust times cos(alpha) (the forces along
    the velocity balance; its trim has no sideslip); the point mass's is q S C_D(alpha_eff, 0) of
    its tables at the rigid body's alpha, with q from the 1976 atmosphere."""
    import types

    import jax.numpy as jnp

    from jaxflight import atmosphere, f16
    from jaxflight import optimize
    from jaxflight.optimize import problems

    problem = problems.f16_heading_reversal(10, 2, 10)
    data = problems.f16_data()
    x0, u0 = np.asarray(data["initial"]), np.asarray(data["initial_command"])
    t = np.linspace(0.0, 1.0, 11)
    hold = types.SimpleNamespace(time=t, states=np.tile(x0, (11, 1)), controls=np.tile(u0, (11, 1)), horizon=1.0,
                                 leg_durations=None)  # fmt: skip
    flight = optimize.fly_rigid_body(problem, hold, data, guidance=None)
    trim = f16.trim(f16.default_params(), V0, 3000.0)
    alpha = float(np.arctan2(trim.state.w, trim.state.u))
    thrust = float(f16.outputs(f16.default_params(), trim.state, trim.controls).thrust)
    assert flight.drag.shape == flight.point_mass_drag.shape == flight.time.shape
    assert flight.drag[0] == pytest.approx(thrust * np.cos(alpha), rel=1e-6)
    p = data["params"]
    rho = float(atmosphere.evaluate(p.atmosphere, jnp.asarray(3000.0)).density)
    q_s_cd = 0.5 * rho * V0**2 * float(p.wing_area) * float(p.cd(jnp.asarray(alpha), jnp.asarray(0.0)))
    assert flight.point_mass_drag[0] == pytest.approx(q_s_cd, rel=1e-6)
    e = flight.drag_error
    assert e["mean_n"] == pytest.approx(np.mean(flight.point_mass_drag - flight.drag)) and e["min_relative"] <= e["max_relative"]
    assert "point-mass drag where the rigid body flew" in flight.summary()


def _synthetic_flight(params, true_params, n=120, seed=3, alpha_deg=(-10.0, 20.0)):
    """A RigidBodyFlight whose 'rigid body' drags as the point mass with ``true_params`` (pm.loads,
    computed here) over alpha -10 to 20 deg, every other field a placeholder."""
    import dataclasses

    import jax
    import jax.numpy as jnp

    from jaxflight import FlightPath
    from jaxflight import point_mass as pm
    from jaxflight.optimize import RigidBodyFlight

    rng = np.random.default_rng(seed)
    f = lambda lo, hi: jnp.asarray(rng.uniform(lo, hi, n))  # noqa: E731
    alpha = jnp.radians(jnp.linspace(*alpha_deg, n))
    path = FlightPath(V=f(150.0, 300.0), gamma=f(-0.3, 0.5), psi=f(-1.0, 1.0), x=f(0.0, 1e4), y=f(0.0, 1e3), h=f(2000.0, 9000.0),
                      alpha=alpha, beta=f(-0.01, 0.01), phi=f(-0.5, 0.5), airspeed=jnp.zeros(n), alpha_eff=alpha,
                      beta_eff=jnp.zeros(n), thrust=jnp.zeros(n))  # fmt: skip
    path = path.replace(airspeed=path.V)
    power, time = f(20.0, 100.0), jnp.linspace(0.0, 40.0, n)

    def drag(p):
        def one(q, w, t):
            state = pm.State(V=q.V, gamma=q.gamma, psi=q.psi, x=q.x, y=q.y, h=q.h, alpha=q.alpha, beta=q.beta, phi=q.phi,
                             power=w, phi_rate=None if p.tau_phi_rate is None else jnp.zeros_like(q.V))  # fmt: skip
            return pm.loads(p, state, q.alpha, None, t).drag

        return np.asarray(jax.vmap(one)(path, power, time))

    fields = {fl.name: np.zeros(1) for fl in dataclasses.fields(RigidBodyFlight)}
    fields.update(lag=0.0, guided=True, terminal_names=(), peak_load_factor=0.0, status="ok", leg_end_names=(), time=np.asarray(time),
                  drag=drag(true_params), point_mass_drag=drag(params), flight_path=jax.tree.map(np.asarray, path),
                  power=np.asarray(power))  # fmt: skip
    return RigidBodyFlight(**fields)


@pytest.mark.parametrize("tables, offsets, smoothness", [
    ("cubic", [0.002 + 0.001 * j for j in range(7)], 1e-2),  # a straight line: no second differences to resist
    ("cubic", [0.004, -0.002, 0.003, 0.0, 0.005, -0.001, 0.002], 0.0),
    ("bilinear", [0.004, -0.002, 0.003, 0.0, 0.005, -0.001, 0.002], 0.0),
])  # fmt: skip
def test_fit_drag_recovers_a_known_drag_table_offset(tables, offsets, smoothness):
    """The 'rigid body' drags as the point mass with each alpha row of C_D offset by a known
    amount; fit_drag (without the ridge) finds those offsets from the two drags along the flight."""
    import jax.numpy as jnp

    from jaxflight import point_mass as pm
    from jaxflight.optimize import fit_drag

    base = pm.calibrated_params(6000.0, 225.0)
    params = base if tables == "bilinear" else base.smooth(tables)
    true = params.replace(cd=params.cd.replace(values=params.cd.values + jnp.asarray(offsets)[:, None]))
    flight = _synthetic_flight(params, true)
    fitted = fit_drag({"params": params}, flight, smoothness=smoothness, ridge=0.0)
    np.testing.assert_allclose(np.asarray(fitted.cd.values - params.cd.values), np.tile(np.asarray(offsets)[:, None], (1, 7)), atol=1e-7)
    assert fitted.cd.interpolation == params.cd.interpolation
    np.testing.assert_array_equal(np.asarray(fitted.cl.values), np.asarray(params.cl.values))


def test_fit_drag_leaves_the_rows_a_flight_does_not_reach_near_their_values():
    """A flight at alpha -10 to 2.5 deg only, the 'rigid body' 0.01 above the point mass there:
    with the default ridge the rows it reaches take about that offset, and the rows at 15 and 20
    deg, 12.5 deg and more beyond it, stay within a fifth of it (the spline between carries the
    offset down smoothly)."""
    from jaxflight import point_mass as pm
    from jaxflight.optimize import fit_drag

    params = pm.calibrated_params(6000.0, 225.0).smooth("cubic")
    true = params.replace(cd=params.cd.replace(values=params.cd.values + 0.01))
    flight = _synthetic_flight(params, true, alpha_deg=(-10.0, 2.5))
    offsets = np.asarray(fit_drag({"params": params}, flight).cd.values - params.cd.values)[:, 0]
    assert np.all(np.abs(offsets[:3] - 0.01) < 0.001), offsets
    assert np.all(np.abs(offsets[5:]) < 0.002), offsets


def test_fit_drag_refuses_what_it_cannot_correct():
    import dataclasses

    from jaxflight import point_mass as pm
    from jaxflight.optimize import fit_drag

    params = pm.calibrated_params(6000.0, 225.0)
    flight = _synthetic_flight(params, params, n=20)
    with pytest.raises(ValueError, match="schedule"):
        fit_drag({"params": pm.calibrated_schedule()}, flight)
    with pytest.raises(ValueError, match="body-axis"):
        fit_drag({"params": pm.default_params()}, flight)
    with pytest.raises(ValueError, match="smoothness"):
        fit_drag({"params": params}, flight, smoothness=-1.0)
    with pytest.raises(ValueError, match="ridge"):
        fit_drag({"params": params}, flight, ridge=float("nan"))
    with pytest.raises(ValueError, match="no air data"):
        fit_drag({"params": params}, dataclasses.replace(flight, flight_path=None))


@pytest.mark.slow
def test_a_problem_file_solves_from_the_command_line(tmp_path):
    """End to end on a few iterations: the solve starts where the file says, stops at the iteration
    limit it was given (status and exit code say so), and the outputs record the file."""
    from jaxflight import cli

    out = tmp_path / "reversal"
    code = cli.main(["optimize", "reversal_5km", "--out", str(out), "--intervals", "40", "--segments", "10", "--substeps", "20",
                     "--max-iter", "3", "--quiet"])  # fmt: skip
    record = json.loads((out / "solution.json").read_text())
    assert code == 1 and record["status"] == "iteration_limit" and record["iterations"] == 3
    assert record["transcription"]["problem_file"]["kind"] == "reversal"
    assert record["transcription"]["problem_file"]["source"].endswith("reversal_5km.toml")
    with np.load(out / "solution.npz") as f:
        np.testing.assert_allclose(f["states"][0, [0, 5]], [220.0, 5000.0], rtol=1e-12)
    assert (out / "rigid_body.json").exists() and (out / "trajectory.acmi").exists()


# --------------------------------------------------------------------------- path guidance


def test_the_path_guidance_steers_back_onto_the_path():
    """The guidance's corrections against the geometry of a straight, level path north at 3,000 m:
    an aircraft below it pitches up by m omega^2 e / (q S C_L_alpha); one to its left banks right by
    omega^2 e / (lift per unit mass), left instead under negative lift (a push-over); the path
    parameter runs at the aircraft's own speed along the path, slower while the path's point is
    ahead of it."""
    from types import SimpleNamespace

    import jax
    import jax.numpy as jnp

    from jaxflight import atmosphere, autopilot, f16
    from jaxflight.optimize import _rigid_body as rbf

    params = f16.default_params(jnp.float64)
    gains = autopilot.default_gains(jnp.float64)
    trim = f16.trim(params, V0, 3000.0)
    alpha0 = float(f16.air_data(params, trim.state).alpha)
    t = np.linspace(0.0, 10.0, 41)
    states = np.zeros((t.size, 10))
    states[:, 0], states[:, 3], states[:, 5], states[:, 6] = V0, V0 * t, 3000.0, alpha0
    controls = np.stack([np.full(t.size, alpha0), np.zeros(t.size)], axis=1)
    reference = rbf._reference(SimpleNamespace(time=t, states=states, controls=controls), G)
    np.testing.assert_allclose(reference["lift"], G, rtol=1e-12)  # level flight: 1 g of lift
    guidance = rbf.PathGuidance(omega=0.5, zeta=0.8, k_sigma=1.0)
    base = jax.tree.map(lambda a: jnp.asarray(a[0]), autopilot.schedule(0.01, 0.01, alpha=0.0, beta=0.0, phi=0.0, speed_hold=0.0,
                                                                        thrust=1e4))  # fmt: skip
    field = jax.jit(rbf._guided_field, static_argnums=2)

    def at(dx=0.0, dy=0.0, dh=0.0, ref=reference):
        x = trim.state.replace(x=jnp.asarray(2.0 * V0 + dx), y=jnp.asarray(dy), h=jnp.asarray(3000.0 + dh))
        ap = autopilot.rigid_body_autopilot_state(gains, trim.controls)
        (_, d_sigma), commands = field(params, gains, guidance, ref, base, None, 2.0, (autopilot.ClosedLoopState(x, ap), 2.0))
        return float(commands.alpha) - alpha0, float(commands.phi), float(d_sigma)

    d_alpha, d_bank, d_sigma = at()
    assert abs(d_alpha) < 1e-9 and abs(d_bank) < 1e-9 and d_sigma == pytest.approx(1.0, abs=1e-9)
    rho = float(atmosphere.stevens_lewis(jnp.asarray(2980.0)).density)
    d_alpha, d_bank, _ = at(dh=-20.0)
    expected = float(params.mass) * 0.5**2 * 20.0 / (0.5 * rho * V0**2 * float(params.wing_area) * rbf.LIFT_SLOPE)
    assert d_alpha == pytest.approx(expected, rel=1e-6) and abs(d_bank) < 1e-9
    _, d_bank, _ = at(dy=-5.0)
    assert d_bank == pytest.approx(0.5**2 * 5.0 / G, rel=1e-6)  # the path is to the right: bank right
    pushing = dict(reference, lift=-reference["lift"])
    _, d_bank, _ = at(dy=-5.0, ref=pushing)
    assert d_bank == pytest.approx(-(0.5**2) * 5.0 / G, rel=1e-6)  # negative lift: bank left to move right
    assert at(dy=-50.0)[1] == guidance.max_bank and at(dh=-500.0)[0] == guidance.max_alpha  # the limits
    _, _, d_sigma = at(dx=-50.0)
    assert d_sigma == pytest.approx(1.0 - 50.0 / V0, rel=1e-9)  # the path's point is ahead: it waits
    with pytest.raises(ValueError, match="PathGuidance.omega must be a positive number"):
        rbf.PathGuidance(omega=-1.0)


# --------------------------------------------------------------------------- refining a solution


def test_a_guess_from_a_solution_is_it_on_the_new_nodes():
    """Linear histories are reproduced exactly on any other node grid; another problem's solution
    is refused."""
    from types import SimpleNamespace

    from jaxflight import optimize
    from jaxflight.optimize import problems

    problem = problems.f16_heading_reversal(intervals=30, segments=6, substeps=2)
    t = np.linspace(0.0, 12.0, 11)
    x = np.outer(t, np.arange(1.0, 11.0)) + 5.0
    u = np.stack([0.1 - 0.01 * t, 0.2 * t], axis=1)
    states, controls, horizon = optimize.guess_from(problem, SimpleNamespace(time=t, states=x, controls=u))
    nodes = np.linspace(0.0, 12.0, 31)
    assert horizon == 12.0 and states.shape == (31, 10) and controls.shape == (31, 2)
    np.testing.assert_allclose(states, np.outer(nodes, np.arange(1.0, 11.0)) + 5.0, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(controls, np.stack([0.1 - 0.01 * nodes, 0.2 * nodes], axis=1), rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match=r"needs \(n,\), \(n, 10\) and \(n, 2\): another problem's"):
        optimize.guess_from(problem, SimpleNamespace(time=t, states=x[:, :5], controls=u))


def test_warm_from_is_refused_before_compiling_when_it_cannot_be_read(tmp_path, capsys):
    import json as json_

    from jaxflight import cli

    out = tmp_path / "out"
    assert cli.main(["optimize", "f16-reversal", "--out", str(out), "--warm-from", str(tmp_path / "none"), "--quiet"]) == 2
    assert "no solution.json there (the folder of an earlier jaxflight optimize run)" in capsys.readouterr().err
    other = tmp_path / "bryson"
    other.mkdir()
    (other / "solution.json").write_text(json_.dumps({"problem": "bryson_min_time_climb", "state_names": ["r (m)", "h (m)"]}))
    np.savez(other / "solution.npz", time_s=np.arange(3.0), states=np.zeros((3, 2)), controls=np.zeros((3, 1)))
    assert cli.main(["optimize", "f16-reversal", "--out", str(out), "--warm-from", str(other), "--quiet"]) == 2
    assert "is not of a f16-reversal problem" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_reversal_refined_from_its_coarser_optimum_converges(reversal, tmp_path):
    """Twice the RK4 steps per interval, started from the 40 x 20 optimum: converged, with the
    horizon of the same problem integrated more finely (within 1e-4 of the coarse one)."""
    from jaxflight import cli

    _, coarse = reversal
    out = tmp_path / "fine"
    code = cli.main(["optimize", "f16-reversal", "--out", str(out), "--intervals", "40", "--segments", "10", "--substeps", "40",
                     "--warm-from", str(coarse), "--quiet"])  # fmt: skip
    fine, first = (json.loads((d / "solution.json").read_text()) for d in (out, coarse))
    assert code == 0 and fine["status"] == "converged" and fine["transcription"]["warm_from"] == str(coarse.resolve())
    assert fine["horizon_s"] == pytest.approx(first["horizon_s"], rel=1e-4)
    assert fine["iterations"] < first["iterations"], (fine["iterations"], first["iterations"])


# --------------------------------------------------------------------------- the waypoint course


def test_the_course_starts_trimmed_in_its_crosswind():
    """The course's initial state is steady flight at 200 m/s relative to the air heading north in
    15 m/s from the west: its angles and speed do not move, and over the ground it flies 200 m/s
    north and 15 m/s east (the air's velocity plus the wind, computed here)."""
    import jax.numpy as jnp

    from jaxflight.optimize import problems

    problem = problems.f16_waypoint_course(30, 6, 10)
    data = problems.f16_course_data()
    x0, u0 = data["initial"], data["initial_command"]
    rates = np.asarray(problem.dynamics(x0, u0, jnp.asarray(0.0), data))
    np.testing.assert_allclose(rates[[0, 1, 2, 6, 7, 8, 9]], 0.0, atol=1e-7)
    np.testing.assert_allclose(rates[[3, 4, 5]], [V0, problems.COURSE_CROSSWIND, 0.0], atol=1e-7)
    assert np.degrees(float(x0[2])) == pytest.approx(np.degrees(np.arctan2(15.0, 200.0)), abs=1e-6)  # the drift
    # calm air: the same trim has no drift, and no wind in its data
    calm = problems.f16_data()
    assert "wind" not in calm and abs(float(calm["initial"][2])) < 1e-15


def test_waypoint_misses_follow_the_waypoints_in_order():
    """A track that passes the second waypoint first and the first later: each is searched from
    where the one before was passed."""
    from jaxflight.optimize import problems

    data = {"waypoints": np.array([[0.0, 100.0, 3000.0], [0.0, 0.0, 3000.0]])}
    east = np.linspace(-50.0, 200.0, 251)  # passes (0, 0) at index 50, then (0, 100) at index 150
    east = np.concatenate([east, east[::-1]])  # and back: the second waypoint again at index 451
    north = np.full_like(east, 3.0)
    h = 3000.0 + np.arange(east.size, dtype=float)
    miss, dh = problems.waypoint_misses(data, north, east, h)
    np.testing.assert_allclose(miss, [3.0, 3.0])
    np.testing.assert_allclose(dh, [150.0, 451.0])


@pytest.mark.slow
def test_the_course_runs_from_the_command_line(tmp_path):
    """``jaxflight optimize f16-course`` end to end on a few iterations (a converged course takes
    300-odd exact-Hessian iterations, minutes): the status and exit code say the limit, and the
    solution, the rigid body's flight, its waypoint passes (both flights, one per waypoint), the
    drag comparison, the report and the figures are written."""
    from jaxflight import cli
    from jaxflight.optimize import problems

    out = tmp_path / "course"
    code = cli.main(["optimize", "f16-course", "--out", str(out), "--intervals", "30", "--segments", "6", "--substeps", "10",
                     "--max-iter", "3", "--quiet"])  # fmt: skip
    record = json.loads((out / "solution.json").read_text())
    assert code == 1 and record["status"] == "iteration_limit" and record["iterations"] == 3
    with np.load(out / "solution.npz") as f:
        states, legs = f["states"], record["leg_durations_s"]
    # 31 nodes, three legs; after 3 iterations the equalities (the start among them) do not hold yet
    assert states.shape[0] == 31 and np.all(np.isfinite(states)) and len(legs) == 3 and min(legs) > 0
    flight = json.loads((out / "rigid_body.json").read_text())
    for who in ("point_mass", "rigid_body"):
        assert len(flight["waypoints"][who]["closest_horizontal_m"]) == len(problems.COURSE_WAYPOINTS)
    assert "drag_error" in flight and np.isfinite(flight["drag_error"]["mean_n"])
    report = (out / "report.md").read_text()
    assert "waypoint" in report and "iteration limit" in report.replace("_", " ")
    assert (out / "rigid_body.png").stat().st_size > 10_000 and (out / "trajectory.acmi").exists()


def test_the_course_refuses_legs_that_do_not_share_its_segments(tmp_path):
    from jaxflight import cli

    args = cli.build_parser().parse_args(["optimize", "f16-course", "--out", str(tmp_path / "o"), "--intervals", "50",
                                          "--segments", "10"])  # fmt: skip
    with pytest.raises(ValueError, match="--segments 10 must be a multiple of 3"):
        args.run(args)
    assert not (tmp_path / "o").exists()
