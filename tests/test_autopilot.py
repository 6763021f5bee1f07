"""Autopilots and closed-loop rollouts (jaxflight.autopilot).

Step figures are computed here with NumPy, independently of
jaxflight.study's metrics; references are first-order lags and hand-written
control laws.
"""

from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Wind, f16
from jaxflight import point_mass as pm
from jaxflight.autopilot import (
    Gains,
    default_gains,
    fly_point_mass,
    fly_rigid_body,
    gains_metadata,
    load_gains,
    save_gains,
    schedule,
)

DT = 0.01
STEP_AT = 1.0
STEPS = {"alpha": 0.0873, "phi": 1.0472, "beta": 0.1309}  # the paper's step commands, rad
TAU = {"alpha": 0.4, "beta": 0.4, "phi": 0.45}  # the point-mass model's lags, s
TURN_ALPHA, TURN_BANK = math.radians(2.5), math.radians(-45.0)  # maneuver 1's first turn
PM_DURATION = 4.0  # s: the short point-mass rollouts share one length (one compilation)


@pytest.fixture(scope="module")
def rb():
    params = f16.default_params()
    return params, f16.trim(params, 200.0, 3000.0)


@pytest.fixture(scope="module")
def pmodel():
    params = pm.default_params()
    return params, pm.trim(params, 200.0, 3000.0)


@pytest.fixture(scope="module")
def rb_steps(rb):
    """The rigid body's alpha, bank and sideslip steps (8 s), and maneuver 1's first turn (alpha 2.5 deg,
    bank -45 deg from STEP_AT), one vmapped batch."""
    params, trim = rb
    alpha0 = float(f16.air_data(params, trim.state).alpha)
    base = dict(alpha=alpha0, beta=0.0, phi=0.0, speed=200.0)
    scheds = []
    for name, value in STEPS.items():
        ch = dict(base)
        ch[name] = [(0.0, base[name]), (STEP_AT, value)]
        scheds.append(schedule(8.0, DT, **ch))
    scheds.append(schedule(8.0, DT, **{**base, "alpha": TURN_ALPHA, "phi": [(0.0, 0.0), (STEP_AT, TURN_BANK)]}))
    batch = jax.tree.map(lambda *a: jnp.stack(a), *scheds)
    out = jax.vmap(lambda s: fly_rigid_body(params, default_gains(), trim.state, s, dt=DT))(batch)
    return {name: jax.tree.map(lambda a: np.asarray(a[i]), out) for i, name in enumerate((*STEPS, "turn"))}


def _fraction(t, y, target):
    y0 = y[np.searchsorted(t, STEP_AT - 1e-9)]
    return (y - y0) / (target - y0)


@pytest.mark.parametrize("name", list(STEPS))
def test_rigid_body_steps_meet_the_specification(rb_steps, name):
    r = rb_steps[name]
    assert int(r.status) == 0
    t, y = r.time, getattr(r.path, name)
    frac = _fraction(t, y, STEPS[name])
    after = t >= STEP_AT
    assert np.max(frac) - 1.0 < 0.10  # overshoot under 10 % of the step
    assert abs(1.0 - np.mean(frac[t >= t[-1] - 1.0])) < 0.01  # steady-state error under 1 %
    assert np.ptp(frac[t >= t[-1] - 2.0]) < 0.02  # no sustained oscillation
    lag = 1.0 - np.exp(-(t[after] - STEP_AT) / TAU[name])
    assert np.sqrt(np.mean((frac[after] - lag) ** 2)) < 0.10  # within 10 % RMS of the point-mass lag


def test_bank_step_keeps_sideslip_small_and_sideslip_step_keeps_bank_small(rb_steps):
    # the canceling term and washout: cross-coupling under 15 % of the other channel's own step
    assert np.max(np.abs(rb_steps["phi"].path.beta)) < 0.15 * STEPS["beta"]
    assert np.max(np.abs(rb_steps["beta"].path.phi)) < 0.15 * STEPS["phi"]


def test_rigid_body_holds_its_bank_in_a_turn(rb_steps):
    """Maneuver 1's first turn: the bank settles on its command. The bank integral's reference term
    keeps the roll-in from winding up the slow integrator, which otherwise held the bank 0.3 deg
    beyond the command for the whole turn."""
    r = rb_steps["turn"]
    assert int(r.status) == 0
    late = r.time >= STEP_AT + 5.0
    error = np.degrees(r.path.phi[late] - TURN_BANK)
    assert np.max(np.abs(error)) < 0.15, error


def test_yaw_damper_leaves_a_roll_about_the_velocity_alone(rb):
    """The rudder's yaw-rate term takes the stability-axis yaw rate r cos(alpha) - p sin(alpha), so
    a roll about the velocity (p = p_s cos alpha, r = p_s sin alpha) leaves it at zero, and the
    damper does not resist the yaw rate such a roll needs; a yaw about the body's z axis alone is
    damped by k_r r cos(alpha). (With the body's r, maneuver 1's roll reversals slipped the rigid
    body by 1.9 deg.) The law evaluated once, outside any rollout."""
    from jaxflight.autopilot import ClosedLoopState, rigid_body_autopilot_state, rigid_body_vector_field

    params, trim = rb
    gains = default_gains()
    alpha = float(f16.air_data(params, trim.state).alpha)
    now = jax.tree.map(lambda a: a[0], schedule(1.0, DT, alpha=alpha, beta=0.0, phi=0.0, speed=200.0))
    ap = rigid_body_autopilot_state(gains, trim.controls)

    def rudder_less_interconnect(p, r):  # rad: the sideslip and yaw-rate terms of the rudder law
        x = trim.state.replace(p=jnp.asarray(p), r=jnp.asarray(r))
        c = rigid_body_vector_field(params, gains, ClosedLoopState(x, ap), now, Wind.calm(), jnp.zeros(()))[1]
        return float(c.rudder) - float(gains.k_ari) * float(c.aileron)

    still = rudder_less_interconnect(0.0, 0.0)
    roll = 0.5  # rad/s about the velocity
    assert rudder_less_interconnect(roll * math.cos(alpha), roll * math.sin(alpha)) == pytest.approx(still, abs=1e-12)
    assert rudder_less_interconnect(0.0, 0.1) - still == pytest.approx(float(gains.k_r) * 0.1 * math.cos(alpha), rel=1e-9)


def test_rigid_body_at_trim_stays_at_trim(rb_steps):
    # before the step the commands equal the trim: the integrators start at the trim surfaces.
    # (An integrator started at zero would move the elevator by its whole trim value, 0.014 rad;
    # what is left is the trim's 1e-10 residual, integrated: 1e-8 rad after 1 s.)
    r = rb_steps["alpha"]
    before = r.time < STEP_AT
    assert np.max(np.abs(r.path.alpha[before] - r.path.alpha[0])) < 1e-7
    assert np.max(np.abs(r.path.V[before] - 200.0)) < 1e-7
    assert np.max(np.abs(r.commands.elevator[before] - r.trajectory.state.aircraft.elevator[0])) < 1e-7


def test_speed_law_at_trim_is_the_trim_thrust(pmodel):
    params, trim = pmodel
    s = schedule(PM_DURATION, DT, alpha=float(trim.command.alpha), phi=float(trim.command.phi), speed=200.0)
    r = fly_point_mass(params, default_gains(), trim.state, s, dt=DT)
    np.testing.assert_allclose(float(r.commands.thrust[0]), float(trim.command.thrust), rtol=1e-9)
    assert np.max(np.abs(np.asarray(r.path.V) - 200.0)) < 1e-7


def test_speed_law_is_drag_plus_gravity_plus_proportional_error(pmodel):
    params, trim = pmodel
    gains = default_gains()
    s = schedule(PM_DURATION, DT, alpha=float(trim.command.alpha), phi=float(trim.command.phi), speed=[(0.0, 200.0), (1.0, 205.0)])
    r = fly_point_mass(params, gains, trim.state, s, dt=DT)
    k = 250  # t = 2.5 s
    x = jax.tree.map(lambda a: a[k], r.trajectory.state.aircraft)
    out = pm.outputs(params, x, pm.Command(x.alpha, x.beta, x.phi, jnp.zeros(())))
    along = np.cos(float(x.alpha)) * np.cos(float(x.beta))  # the thrust's share along the velocity
    expected = (out.D_prime + params.mass * params.g * np.sin(float(x.gamma))) / along + float(gains.k_speed) * (205.0 - float(x.V))
    np.testing.assert_allclose(float(r.commands.thrust[k]), float(expected), rtol=1e-10)


def test_point_mass_holds_speed_altitude_and_heading(pmodel):
    params, trim = pmodel
    s = schedule(60.0, DT, alpha=0.0, speed=200.0, altitude=3000.0, altitude_hold=1.0, heading_hold=1.0,
                 heading=[(0.0, 0.0), (5.0, np.radians(20.0))])  # fmt: skip
    x0 = trim.state.replace(alpha=jnp.zeros(()), phi=jnp.zeros(()))
    r = fly_point_mass(params, default_gains(), x0, s, dt=DT)
    p = r.path
    assert int(r.status) == 0
    late = r.time >= 50.0
    assert np.max(np.abs(np.degrees(p.psi[late]) - 20.0)) < 1.5
    # starting at alpha = 0 it sinks first (about 24 m) until the loop has found the lift
    assert np.max(np.abs(p.h - 3000.0)) < 40.0
    assert np.max(np.abs(p.h[r.time >= 40.0] - 3000.0)) < 2.0
    assert np.max(np.abs(p.V[late] - 200.0)) < 0.5
    # the altitude loop finds the trim alpha by itself (integral action), from alpha = 0
    np.testing.assert_allclose(np.mean(p.alpha[late]), float(trim.command.alpha), atol=np.radians(0.15))


def test_closed_loop_derivative_matches_finite_differences(pmodel):
    # forward mode (jax.jvp): the same derivative rules as reverse mode at half the compile time
    # of jax.grad here; reverse mode through the rigid body's closed loop is what tune() uses.
    params, trim = pmodel
    # a small speed step: the engine stays dry. Crossing into the afterburner (50 % power) the
    # power lag switches discontinuously, and no derivative of the trajectory sees that jump
    s = schedule(PM_DURATION, DT, alpha=float(trim.command.alpha), phi=float(trim.command.phi), speed=[(0.0, 200.0), (0.5, 202.0)])
    g0 = default_gains()

    def final_speed(k_speed):
        r = fly_point_mass(params, g0.replace(k_speed=k_speed), trim.state, s, dt=DT, checkpoint=None)
        return r.trajectory.state.aircraft.V[-1]

    k = jnp.asarray(5000.0)
    value, slope = jax.jvp(final_speed, (k,), (jnp.ones(()),))
    eps = 5.0
    fd = (float(final_speed(k + eps)) - float(final_speed(k - eps))) / (2 * eps)
    assert float(slope) > 0.0  # a stiffer speed loop gets closer to 202 m/s
    np.testing.assert_allclose(float(slope), fd, rtol=1e-5)


def test_schedule_breakpoints_are_piecewise_constant():
    s = schedule(2.0, 0.01, alpha=[(0.0, 0.01), (0.5, 0.02), (1.25, 0.03)], speed=200.0)
    t = np.arange(200) * 0.01
    expected = np.where(t < 0.5 - 1e-12, 0.01, np.where(t < 1.25 - 1e-12, 0.02, 0.03))
    np.testing.assert_array_equal(np.asarray(s.alpha), expected)
    assert s.n_steps == 200 and float(s.speed_hold[0]) == 1.0 and float(s.heading_hold[0]) == 0.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(alpha=0.0, speed=200.0, bank=0.1), "unknown channel"),
        (dict(alpha=[(0.5, 0.0)], speed=200.0), "must start at t = 0"),
        (dict(alpha=0.0, speed=200.0, heading_hold=2.0), "weight in [0, 1]"),
        (dict(alpha=0.0, speed=-5.0), "speed must be positive"),
        (dict(alpha=np.zeros(7), speed=200.0), "shape (100,)"),
        (dict(alpha=float("nan"), speed=200.0), "non-finite"),
        (dict(alpha=0.0, speed=200.0, altitude_hold=1.0), "altitude channel is required"),
    ],
)
def test_bad_schedules_are_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        schedule(1.0, 0.01, **kwargs)


def test_bad_closed_loop_arguments_are_clear_errors(rb, pmodel):
    params, trim = rb
    s = schedule(1.0, DT, alpha=0.02, speed=200.0)
    with pytest.raises(TypeError, match="gains must be jaxflight.autopilot.Gains"):
        fly_rigid_body(params, {"k_alpha": 1.0}, trim.state, s)
    with pytest.raises(TypeError, match="initial must be jaxflight.f16.State"):
        fly_rigid_body(params, default_gains(), pmodel[1].state, s)
    batch = jax.tree.map(lambda a: jnp.stack([a, a]), s)
    with pytest.raises(ValueError, match="vmap for a batch"):
        fly_rigid_body(params, default_gains(), trim.state, batch)
    with pytest.raises(ValueError, match="washout must be positive"):
        fly_rigid_body(params, default_gains().replace(washout=jnp.asarray(0.0)), trim.state, s)
    with pytest.raises(ValueError, match="k_q is nan"):
        fly_point_mass(pmodel[0], default_gains().replace(k_q=jnp.asarray(float("nan"))), pmodel[1].state, s)


def test_gains_files_round_trip_and_bad_files_are_refused(tmp_path):
    g = default_gains()
    path = tmp_path / "gains.json"
    save_gains(path, g.replace(k_alpha=jnp.asarray(1.25)), note="test")
    loaded = load_gains(path)
    assert isinstance(loaded, Gains) and float(loaded.k_alpha) == 1.25 and float(loaded.k_q) == float(g.k_q)
    assert gains_metadata(path)["note"] == "test"
    (tmp_path / "corrupt.json").write_text('{"format": "jaxflight-autopilot-gains", "gains": {')
    with pytest.raises(ValueError, match="corrupt.json is not valid JSON"):
        load_gains(tmp_path / "corrupt.json")
    (tmp_path / "foreign.json").write_text(json.dumps({"format": "something-else", "gains": {}}))
    with pytest.raises(ValueError, match="not a jaxflight autopilot gains file"):
        load_gains(tmp_path / "foreign.json")
    doc = json.loads(path.read_text())
    del doc["gains"]["k_q"]
    (tmp_path / "short.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"missing \['k_q'\]"):
        load_gains(tmp_path / "short.json")


def test_shipped_gains_record_how_they_were_tuned():
    meta = gains_metadata()
    assert meta["cost_final"] < meta["cost_initial"]
    assert meta["rk4_stability"]["limit_s"] > 0.05


def test_wind_reaches_the_closed_loop(pmodel):
    # in a steady crosswind with the heading loop open, the point-mass model drifts with the wind
    params, trim = pmodel
    wind = Wind.constant(east=10.0)
    s = schedule(PM_DURATION, DT, alpha=float(trim.command.alpha), phi=float(trim.command.phi), speed=200.0)
    calm = fly_point_mass(params, default_gains(), trim.state, s, dt=DT)
    windy = fly_point_mass(params, default_gains(), trim.state, s, dt=DT, wind=wind)
    assert float(windy.path.beta_eff[1]) != pytest.approx(float(calm.path.beta_eff[1]), abs=1e-3)
