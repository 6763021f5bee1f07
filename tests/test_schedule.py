"""Point-mass params scheduled by altitude and airspeed (``point_mass.ScheduledParams``).

The references: ``point_mass.calibrated_params(h, v)``, which interpolates the shipped file in
NumPy (``_file._interpolate``, another implementation than the schedule's traced one), the
params of a node read straight from the JSON, the airspeed in a constant wind computed here from
the inertial velocity, and central differences for the gradients.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, Wind, autopilot, envelope
from jaxflight import point_mass as pm
from test_sweep import AUTOPILOT


@pytest.fixture(scope="module")
def schedule():
    return pm.calibrated_schedule(jnp.float64)


def _doc():
    return json.loads((resources.files("jaxflight") / "data" / "point_mass_calibration.json").read_text())


def _fields(p):
    out = {n: np.asarray(getattr(p, n).values) for n in ("cl", "cd", "cc")}
    out.update({n: np.asarray(getattr(p, n)) for n in ("tau_alpha", "tau_beta", "tau_phi", "cl_q", "tau_phi_rate")})
    return out


def test_grid_and_fields(schedule):
    doc = _doc()
    hs = sorted({c["altitude_m"] for c in doc["conditions"]})
    vs = sorted({c["airspeed_m_s"] for c in doc["conditions"]})
    assert schedule.altitude.breakpoints == tuple(hs) and schedule.airspeed.breakpoints == tuple(vs)
    assert set(schedule.nodes) == {"cl", "cd", "cc", "tau_alpha", "tau_beta", "tau_phi", "cl_q", "tau_phi_rate"}
    assert schedule.nodes["cl"].shape == (len(hs), len(vs)) + np.shape(doc["conditions"][0]["cl"])


@pytest.mark.parametrize("h, v", [(1000.0, 150.0), (5000.0, 200.0), (9000.0, 250.0), (3000.0, 250.0)])
def test_nodes_are_the_files(schedule, h, v):
    """At a node: that condition of the JSON, exactly."""
    record = next(c for c in _doc()["conditions"] if c["altitude_m"] == h and c["airspeed_m_s"] == v)
    got = _fields(schedule.at(h, v))
    for n in ("cl", "cd", "cc"):
        np.testing.assert_array_equal(got[n], np.asarray(record[n]))
    for k in ("alpha", "beta", "phi"):
        assert float(got[f"tau_{k}"]) == record["tau_s"][k]
    assert float(got["cl_q"]) == record["cl_q"] and float(got["tau_phi_rate"]) == record["tau_phi_rate_s"]


@pytest.mark.parametrize("h, v", [(3350.0, 200.0), (1234.5, 171.0), (8999.0, 151.0), (6000.0, 225.0)])
def test_between_nodes_as_calibrated_params(schedule, h, v):
    """Off the nodes: the NumPy bilinear interpolation of ``calibrated_params``."""
    got, want = _fields(schedule.at(h, v)), _fields(pm.calibrated_params(h, v))
    for n in want:
        np.testing.assert_allclose(got[n], want[n], rtol=1e-13, atol=1e-15, err_msg=n)


@pytest.mark.parametrize("interpolation", ["cubic", "smooth"])
def test_a_smoothed_schedule_is_the_smoothed_params_of_the_condition(schedule, interpolation):
    """``ScheduledParams.smooth``: at a condition between nodes, off the tables' breakpoints, the
    vector field is that of ``calibrated_params(h, v).smooth(...)`` (the NumPy interpolation of the
    nodes, then the same smoothing); the smoothing is linear in the values, so mixing smoothed
    nodes and smoothing the mixed tables agree. The splines differ from the bilinear schedule
    there (the rounded kinks may not: off their bands they are the bilinear tables)."""
    state, command = _air_state(schedule)
    h, v = float(state.h), float(state.V)
    assert h not in schedule.altitude.breakpoints
    smooth = schedule.smooth(interpolation)
    assert all(getattr(smooth.base, n).interpolation == interpolation for n in smooth.base.table_names)
    got, _ = pm.vector_field(smooth, state, command)
    want, _ = pm.vector_field(pm.calibrated_params(h, v).smooth(interpolation), state, command)
    bilinear, _ = pm.vector_field(schedule, state, command)
    for name in ("V", "gamma", "psi", "alpha", "beta", "phi", "phi_rate"):
        np.testing.assert_allclose(float(getattr(got, name)), float(getattr(want, name)), rtol=1e-11, atol=1e-13, err_msg=name)
    if interpolation == "cubic":
        assert abs(float(got.V) - float(bilinear.V)) > 1e-6  # the splines changed the drag here
    with pytest.raises(ValueError, match="interpolation must be"):
        schedule.smooth("quadratic")


def test_clamped_outside(schedule):
    """Outside the grid the edge's values (never extrapolated), and ``inside`` says so."""
    np.testing.assert_array_equal(_fields(schedule.at(12000.0, 300.0))["cd"], _fields(schedule.at(9000.0, 250.0))["cd"])
    np.testing.assert_array_equal(_fields(schedule.at(500.0, 100.0))["cd"], _fields(schedule.at(1000.0, 150.0))["cd"])
    assert bool(schedule.inside(9000.0, 250.0)) and not bool(schedule.inside(9010.0, 200.0)) and not bool(schedule.inside(3000.0, 149.0))


def _air_state(schedule, h=3350.0):
    trim = pm.trim(schedule, 200.0, h, turn_rate=0.03)
    return trim.state.replace(alpha=trim.state.alpha + 0.01, beta=jnp.asarray(0.02), power=trim.state.power * 1.1), trim.command


def test_vector_field_uses_the_params_at_the_air_data(schedule):
    """In a constant wind the schedule is read at the airspeed (inertial velocity less the wind,
    computed here), not at the inertial speed."""
    state, command = _air_state(schedule)
    wind = Wind.constant(north=12.0, east=-7.0, down=1.5)
    g, p = float(state.gamma), float(state.psi)
    velocity = float(state.V) * np.array([math.cos(g) * math.cos(p), math.cos(g) * math.sin(p), -math.sin(g)])
    airspeed = float(np.linalg.norm(velocity - np.array([12.0, -7.0, 1.5])))
    assert abs(airspeed - float(state.V)) > 5.0
    got, _ = pm.vector_field(schedule, state, command, wind)
    want, _ = pm.vector_field(pm.calibrated_params(float(state.h), airspeed), state, command, wind)
    for name in ("V", "gamma", "psi", "alpha", "beta", "phi", "power", "phi_rate"):
        np.testing.assert_allclose(float(getattr(got, name)), float(getattr(want, name)), rtol=1e-11, atol=1e-13, err_msg=name)
    # the closed loop's two halves give the same rates
    aux = pm.loads(schedule, state, command.alpha, wind)
    halves = pm.rates(schedule, state, command, aux)
    for name in ("V", "gamma", "psi", "alpha", "phi_rate"):
        np.testing.assert_allclose(float(getattr(halves, name)), float(getattr(got, name)), rtol=1e-13, err_msg=name)


def test_trim_at_a_condition_between_nodes(schedule):
    """A trim with the schedule is the trim with the params interpolated at its altitude and airspeed."""
    got = pm.trim(schedule, 212.0, 4100.0, gamma=0.05, turn_rate=0.02)
    want = pm.trim(pm.calibrated_params(4100.0, 212.0), 212.0, 4100.0, gamma=0.05, turn_rate=0.02)
    assert int(got.status) == Status.OK
    for name in ("alpha", "phi", "power"):
        np.testing.assert_allclose(float(getattr(got.state, name)), float(getattr(want.state, name)), rtol=1e-10, err_msg=name)


def test_trim_refuses_a_condition_off_the_grid(schedule):
    with pytest.raises(ValueError, match="altitude.*grid of the scheduled params"):
        pm.trim(schedule, 200.0, 10000.0)
    with pytest.raises(ValueError, match="airspeed.*grid of the scheduled params"):
        pm.trim(schedule, 140.0, 3000.0)
    # traced: a status, not an error
    status = jax.vmap(lambda h: pm.trim(schedule, 200.0, h).status)(jnp.array([3000.0, 9500.0]))
    assert status.tolist() == [Status.OK, Status.LEFT_ENVELOPE]


def test_trim_grid_marks_conditions_off_the_grid(schedule):
    grid = pm.trim_grid(schedule, [140.0, 200.0], [3000.0, 9500.0])
    assert grid.status.tolist() == [[Status.LEFT_ENVELOPE] * 2, [Status.OK, Status.LEFT_ENVELOPE]]
    assert np.isnan(float(grid.state.alpha[0, 0])) and np.isfinite(float(grid.state.alpha[1, 0]))
    one = pm.trim(schedule, 200.0, 3000.0)
    np.testing.assert_allclose(float(grid.state.alpha[1, 0]), float(one.state.alpha), rtol=1e-12)


def test_climb_out_of_the_grid_ends_with_the_schedule_limit(schedule):
    """A climb through 9,000 m stops there with LEFT_ENVELOPE, limit "schedule"."""
    trim = pm.trim(schedule, 200.0, 8900.0, gamma=math.radians(10.0))
    traj = pm.simulate(schedule, trim.state, trim.command, duration=6.0, dt=0.01)
    assert int(traj.status) == Status.LEFT_ENVELOPE
    last = traj.final
    assert envelope.describe_limit(int(pm.envelope_limit(schedule, last))) == "schedule"
    # the same flight on the 9,000 m node's params goes on
    node = schedule.at(9000.0, 200.0)
    assert int(pm.simulate(node, trim.state, trim.command, duration=6.0, dt=0.01).status) == Status.OK


def test_a_climb_follows_the_schedule(schedule):
    """A 3,000 -> 3,700 m climb with the schedule: its rates at each altitude are those of the
    params interpolated there (checked at the end state), and they differ from the 3,000 m node's."""
    trim = pm.trim(schedule, 200.0, 3000.0, gamma=math.radians(6.0))
    traj = pm.simulate(schedule, trim.state, trim.command, duration=20.0, dt=0.01)
    assert int(traj.status) == Status.OK
    last = traj.final
    assert float(last.h) > 3300.0
    v_air = float(pm.flight_path_at(schedule, last).airspeed)
    got = pm.derivatives(schedule, last, trim.command)
    want = pm.derivatives(pm.calibrated_params(float(last.h), v_air), last, trim.command)
    node = pm.derivatives(schedule.at(3000.0, 200.0), last, trim.command)
    np.testing.assert_allclose(float(got.V), float(want.V), rtol=1e-11)
    assert abs(float(got.V) - float(node.V)) > 1e-4


def test_gradient_of_a_rollout_with_respect_to_the_nodes(schedule):
    """d(final altitude)/d(the drag tables of all nodes, scaled together), against a central difference."""
    trim = pm.trim(schedule, 200.0, 3000.0, gamma=math.radians(3.0))

    def final_h(scale):
        s = schedule.replace(nodes={**schedule.nodes, "cd": schedule.nodes["cd"] * scale})
        return pm.simulate(s, trim.state, trim.command, duration=5.0, dt=0.02).state.h[-1]

    g = jax.grad(final_h)(1.0)
    e = 1e-5
    fd = (final_h(1.0 + e) - final_h(1.0 - e)) / (2 * e)
    assert float(g) == pytest.approx(float(fd), rel=1e-5)
    assert abs(float(g)) > 0.1


def test_closed_loop_batched(schedule):
    """The point-mass closed loop steps with a schedule under jit and vmap (a batch of airspeeds)."""
    trims = jax.vmap(lambda v: pm.trim(schedule, v, 3000.0))(jnp.array([170.0, 230.0]))
    assert trims.status.tolist() == [Status.OK, Status.OK]
    gains = autopilot.default_gains()
    sched = jax.tree.map(lambda a: a[0], autopilot.schedule(0.1, 0.01, alpha=0.03, speed=200.0))

    def step(x):
        state = autopilot.ClosedLoopState(x, autopilot.zero_autopilot_state(jnp.float64))
        return autopilot.point_mass_step(schedule, gains, state, sched, 0.01).aircraft.V

    v = jax.jit(jax.vmap(step))(trims.state)
    assert np.all(np.isfinite(np.asarray(v)))
    np.testing.assert_allclose(np.asarray(v), [170.0, 230.0], atol=0.1)


def test_one_program_for_any_node_values(schedule):
    """Other values in a schedule of the same grid compile nothing new."""
    trim = pm.trim(schedule, 200.0, 3000.0)
    f = jax.jit(lambda s: pm.step(s, trim.state, trim.command, 0.01).V)
    f(schedule)
    other = schedule.replace(nodes={**schedule.nodes, "cd": schedule.nodes["cd"] * 1.1})
    assert float(f(other)) < float(f(schedule))
    assert f._cache_size() == 1


def test_bad_schedules():
    base = pm.calibrated_params(3000.0, 200.0)
    nodes = {(i, j): base for i in range(2) for j in range(2)}
    with pytest.raises(ValueError, match="at least 2 altitudes"):
        pm.schedule_of({(0, 0): base}, [3000.0], [200.0])
    with pytest.raises(ValueError, match="missing"):
        pm.schedule_of({k: v for k, v in nodes.items() if k != (1, 1)}, [1000.0, 3000.0], [150.0, 200.0])
    with pytest.raises(ValueError, match="do not have the fields"):
        pm.schedule_of({**nodes, (1, 1): base.replace(cl_q=None)}, [1000.0, 3000.0], [150.0, 200.0])
    s = pm.schedule_of(nodes, [1000.0, 3000.0], [150.0, 200.0])
    with pytest.raises(ValueError, match="positive time constants"):
        s.replace(nodes={**s.nodes, "tau_alpha": -s.nodes["tau_alpha"]}).check()
    with pytest.raises(ValueError, match="must have shape"):
        s.replace(nodes={**s.nodes, "cd": s.nodes["cd"][0]}).check()


def test_load_schedule_of_one_condition_refused(tmp_path):
    record = pm.condition_record(pm.calibrated_params(3000.0, 200.0), 3000.0, 200.0, {"source": "test"})
    path = pm.save_calibration(tmp_path / "one.json", [record])
    with pytest.raises(ValueError, match="a schedule needs at least 2 of each"):
        pm.load_schedule(path)
    assert isinstance(pm.load_params(path), pm.Params)


def test_step_size_checked_at_the_shortest_node(schedule):
    shortest = float(jnp.min(schedule.nodes["tau_phi_rate"]))
    trim = pm.trim(schedule, 200.0, 3000.0)
    with pytest.raises(ValueError, match="shortest node of the schedule"):
        pm.simulate(schedule, trim.state, trim.command, n_steps=3, dt=5.0 * shortest)


# --- sweeps -----------------------------------------------------------------------

# the closed-loop sweep of test_sweep.py, on the schedule, with a 300 m climb
SWEEP = AUTOPILOT.replace("""kind = "autopilot"
time = [0.0, 2.0]
heading_deg = [0.0, 20.0]
delta_altitude = [0.0, 0.0]""", """kind = "autopilot"
tables = "scheduled"
interpolation = "linear"
time = [0.0, 2.0, 12.0]
heading_deg = [0.0, 20.0, 20.0]
delta_altitude = [0.0, 0.0, 300.0]""")
assert SWEEP != AUTOPILOT


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('tables = "scheduled"', 'tables = "paper"', ["[maneuver] tables", "'table1', 'scheduled'"]),
        ("[maneuver]", "[params]\ntau_alpha = 0.4\n\n[maneuver]", ["[params] tau_alpha", "cannot be dispersed", "table1"]),
        ("altitude = 3000.0", "altitude = 250.0", ["[initial] altitude", "outside the grid", "1000-9000 m"]),
        ("airspeed = 200.0", "airspeed = { distribution = \"uniform\", low = 120.0, high = 200.0 }", ["[initial] airspeed", "120 m/s"]),
        ('model = "point_mass"', 'model = "rigid_body"', ["[maneuver] tables", "unknown field"]),
    ],
    ids=["unknown-tables", "tau-dispersion", "altitude-off-grid", "airspeed-range-off-grid", "rigid-body"],
)  # fmt: skip
def test_bad_scheduled_sweeps(old, new, words):
    from jaxflight import sweep as sw

    text = SWEEP.replace(old, new)
    assert text != SWEEP
    with pytest.raises(sw.SweepConfigError) as err:
        sw.parse_sweep(text, "scheduled.toml")
    for word in words:
        assert word in str(err.value), str(err.value)


def test_table1_sweeps_keep_their_identity():
    """The option left out gives the settings (and so the sweep's hash) of before it existed."""
    from jaxflight import sweep as sw

    table1 = sw.parse_sweep(SWEEP.replace('tables = "scheduled"\n', ""), "a.toml")
    explicit = sw.parse_sweep(SWEEP.replace('tables = "scheduled"', 'tables = "table1"'), "b.toml")
    scheduled = sw.parse_sweep(SWEEP, "c.toml")
    assert table1.settings == explicit.settings and len(table1.settings) == 4
    assert scheduled.settings == table1.settings + ("scheduled",)


@pytest.mark.slow
def test_scheduled_sweep_flies_what_fly_point_mass_flies(tmp_path):
    """A sweep with tables = "scheduled": each sample's final state is that of
    autopilot.fly_point_mass with calibrated_schedule() in that sample's wind (a 300 m climb)."""
    from jaxflight import autopilot
    from jaxflight import sweep as sw

    sweep = sw.parse_sweep(SWEEP, "scheduled.toml")
    sw.run(sweep, tmp_path / "out")
    res = sw.load(tmp_path / "out")
    assert list(res["status"]) == [Status.OK, Status.OK]
    schedule = pm.calibrated_schedule(jnp.float64)
    gains = autopilot.default_gains()
    t = np.arange(1200) * 0.01  # the sweep's linear schedule, at each step's start
    for k in range(2):
        wind = Wind.constant(north=0.0, east=-float(res["wind_speed"][k]), down=0.0)
        trim = pm.trim(schedule, 200.0, 3000.0, heading=0.0, wind=wind)
        s = autopilot.schedule(
            12.0, 0.01, alpha=float(trim.command.alpha), beta=float(trim.command.beta), speed=float(trim.state.V),
            altitude=np.interp(t, [0.0, 2.0, 12.0], [3000.0, 3000.0, 3300.0]), altitude_hold=1.0,
            heading=np.interp(t, [0.0, 2.0, 12.0], [0.0, np.radians(20.0), np.radians(20.0)]),
            heading_hold=1.0,
        )  # fmt: skip
        ap = autopilot.zero_autopilot_state(jnp.float64).replace(heading_int=trim.command.phi / gains.k_psi_i)
        direct = autopilot.fly_point_mass(schedule, gains, trim.state, s, autopilot=ap, wind=wind, dt=0.01)
        for name in ("x", "y", "h", "psi", "V"):
            np.testing.assert_allclose(res[f"final_{name}"][k], getattr(direct.path, name)[-1], rtol=1e-9, atol=1e-6)
    assert np.all(res["final_h"] > 3150.0)


def test_float32_schedule_follows_float64():
    """A 30-deg banked climb through 3,000-3,480 m, 60 s, in float32 and float64 from the same
    trim: the positions agree to 0.3 m (0.084 m measured on 2026-12-20)."""
    t64 = pm.trim(pm.calibrated_schedule(jnp.float64), 200.0, 3000.0, bank=math.radians(30.0), gamma=0.05)
    runs = {}
    for dtype in (jnp.float64, jnp.float32):
        cast = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, dtype), tree)  # noqa: E731
        traj = pm.simulate(pm.calibrated_schedule(dtype), cast(t64.state), cast(t64.command), duration=60.0, save_every=100)
        assert int(traj.status) == Status.OK
        runs[dtype] = np.stack([np.asarray(getattr(traj.state, k), float) for k in ("x", "y", "h")])
    assert runs[jnp.float32].dtype == np.float64  # compared in float64
    gap = np.linalg.norm(runs[jnp.float64] - runs[jnp.float32], axis=0).max()
    assert gap < 0.3
    assert runs[jnp.float64][2, -1] > 3400.0
