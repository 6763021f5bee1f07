"""Rollouts of the rigid-body F-16: invariants, wind, status, gradients."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, Wind, f16
from jaxflight import point_mass as pm


@pytest.fixture(scope="module")
def params():
    return f16.default_params()


@pytest.fixture(scope="module")
def trimmed(params):
    return f16.trim(params, 200.0, 3000.0)


def test_trimmed_flight_holds_for_60_s(params):
    conditions = [(150.0, 1000.0), (200.0, 3000.0), (260.0, 8000.0)]
    trims = jax.vmap(lambda v, h: f16.trim(params, v, h))(*(jnp.asarray(c) for c in zip(*conditions)))
    traj = jax.vmap(lambda s, c: f16.simulate(params, s, c, duration=60.0))(trims.state, trims.controls)
    assert np.all(np.asarray(traj.status) == Status.OK)
    air = jax.vmap(jax.vmap(lambda s: f16.air_data(params, s)))(traj.state)
    for i, (speed, height) in enumerate(conditions):
        assert float(jnp.max(jnp.abs(air.airspeed[i] - speed))) < 0.01
        assert float(jnp.max(jnp.abs(traj.state.h[i] - height))) < 0.5
        # and it went somewhere: straight north at the trim speed
        assert float(traj.final.x[i]) == pytest.approx(speed * 60.0, rel=1e-6)


# Several tests fly the trimmed aircraft for SHORT steps of 0.01 s with constant
# controls in calm air: one compiled program serves them all (the suite is bound
# by compile time; a rollout compiles once per step count, dt and control form).
SHORT = 300


def test_time_axis_comes_from_the_step_index(params, trimmed):
    traj = f16.simulate(params, trimmed.state, trimmed.controls, n_steps=SHORT, dt=0.01)
    assert traj.time.shape == (SHORT + 1,)
    np.testing.assert_array_equal(np.asarray(traj.time), np.arange(SHORT + 1) * 0.01)
    assert float(traj.time[-1]) == 3.0
    assert sum([0.01] * SHORT) != 3.0  # what adding up the steps would have given instead


def test_crosswind_drift(params):
    """Trimmed relative to the air in a uniform 20 m/s crosswind, the aircraft
    keeps its air-relative state and its ground track drifts by the wind."""
    wind = Wind.constant(east=20.0)
    trim = f16.trim(params, 200.0, 3000.0, wind=wind)
    traj = f16.simulate(params, trim.state, trim.controls, duration=60.0, wind=wind)
    assert int(traj.status) == Status.OK
    air = jax.vmap(lambda s: f16.air_data(params, s, wind))(traj.state)
    assert float(jnp.max(jnp.abs(air.airspeed - 200.0))) < 0.01
    assert float(jnp.max(jnp.abs(air.alpha - air.alpha[0]))) < 1e-6
    assert float(jnp.max(jnp.abs(air.beta))) < 1e-6
    t = np.asarray(traj.time)
    # the air mass moves east at 20 m/s; the aircraft flies north through it at 200 m/s
    error = np.hypot(np.asarray(traj.state.x) - 200.0 * t, np.asarray(traj.state.y) - 20.0 * t)
    assert error.max() < 1.0
    assert float(jnp.max(jnp.abs(traj.state.h - 3000.0))) < 0.5


def test_wind_varying_with_position(params, trimmed):
    """A wind that is a function of position: a linear shear in altitude."""
    def shear(data, t, position):
        return jnp.stack([jnp.zeros(()), data * (-position[2]) / 3000.0, jnp.zeros(())])

    wind = Wind.from_function(shear, data=jnp.asarray(10.0))
    traj = f16.simulate(params, trimmed.state, trimmed.controls, n_steps=SHORT, wind=wind)
    calm = f16.simulate(params, trimmed.state, trimmed.controls, n_steps=SHORT)
    assert int(traj.status) == Status.OK
    # a sudden 10 m/s sideways air velocity: the aircraft sees sideslip
    beta = f16.air_data(params, trimmed.state, wind).beta
    assert float(beta) == pytest.approx(-math.asin(10.0 / math.hypot(200.0, 10.0)), rel=1e-9)
    assert float(jnp.abs(traj.final.psi - calm.final.psi)) > 1e-3


def test_control_forms_agree(params, trimmed):
    c = trimmed.controls
    n = SHORT
    const = f16.simulate(params, trimmed.state, c, n_steps=n)
    arrays = f16.simulate(params, trimmed.state, jax.tree.map(lambda a: jnp.full((n,), a), c))
    feedback = f16.simulate(params, trimmed.state, lambda t, s: c, n_steps=n)
    # Python lists over the steps are arrays (to JAX a list is a PyTree of n separate values)
    lists = f16.simulate(params, trimmed.state, c.replace(throttle=[float(c.throttle)] * n, elevator=(float(c.elevator),) * n))
    for other in (arrays, feedback, lists):
        for name in ("u", "w", "q", "theta", "x", "h"):
            np.testing.assert_array_equal(getattr(other.state, name), getattr(const.state, name))


def test_feedback_controls_see_time_and_state(params, trimmed):
    """A pitch-rate damper holding q ~ 0 after an elevator doublet ends."""
    c0 = trimmed.controls

    def law(t, s):
        doublet = jnp.where(t < 1.0, 0.02, jnp.where(t < 2.0, -0.02, 0.0))
        return c0.replace(elevator=c0.elevator + doublet - 0.5 * s.q)

    traj = f16.simulate(params, trimmed.state, law, duration=4.0)
    np.testing.assert_allclose(np.asarray(traj.control.elevator[:50]), float(c0.elevator) + 0.02 - 0.5 * np.asarray(traj.state.q[:50]), rtol=1e-12)
    assert float(jnp.max(jnp.abs(traj.state.q))) > 1e-3


def test_save_every_and_checkpointing_do_not_change_values(params, trimmed):
    doublet = jax.tree.map(lambda a: jnp.full((600,), a), trimmed.controls)
    doublet = doublet.replace(elevator=doublet.elevator.at[:100].add(0.03))
    full = f16.simulate(params, trimmed.state, doublet, checkpoint=None)
    sparse = f16.simulate(params, trimmed.state, doublet, save_every=20, checkpoint=7)
    np.testing.assert_array_equal(np.asarray(sparse.time), np.asarray(full.time)[::20])
    for name in ("u", "q", "theta", "h"):
        np.testing.assert_array_equal(getattr(sparse.state, name), getattr(full.state, name)[::20])


def test_actuator_follows_first_order_lag_and_rate_limit(params, trimmed):
    small = f16.simulate(params, trimmed.state, trimmed.controls.replace(elevator=trimmed.controls.elevator + 0.01), duration=0.3, dt=0.001)
    t = np.asarray(small.time)
    expected = float(trimmed.controls.elevator) + 0.01 * (1.0 - np.exp(-20.2 * t))  # 0.2 rad/s peak rate: unlimited
    np.testing.assert_allclose(np.asarray(small.state.elevator), expected, atol=1e-9)
    big = f16.simulate(params, trimmed.state, trimmed.controls.replace(elevator=jnp.asarray(0.5)), duration=0.3, dt=0.001)
    rate = np.diff(np.asarray(big.state.elevator)) / 0.001
    np.testing.assert_allclose(rate[:100], math.radians(60.0), rtol=1e-9)  # rate-limited at 60 deg/s
    long = f16.simulate(params, trimmed.state, trimmed.controls.replace(elevator=jnp.asarray(0.5)), n_steps=SHORT, dt=0.01)
    assert float(jnp.max(long.state.elevator)) <= math.radians(25.0) + 1e-12  # position limit


def test_status_is_per_sample_and_never_raises(params, trimmed):
    s = trimmed.state
    good = s
    nan = s.replace(q=jnp.asarray(jnp.nan))
    dive = s.replace(theta=jnp.asarray(-0.6), h=jnp.asarray(150.0))  # reaches the ground
    batch = jax.tree.map(lambda *a: jnp.stack(a), good, nan, dive)
    traj = jax.vmap(lambda st: f16.simulate(params, st, trimmed.controls, duration=5.0))(batch)
    assert list(np.asarray(traj.status)) == [Status.OK, Status.NONFINITE, Status.LEFT_ENVELOPE]
    assert math.isnan(float(traj.status_time[0]))
    assert float(traj.status_time[1]) == pytest.approx(0.01)
    ground = np.argmax(np.asarray(traj.state.h[2]) < 0.0)
    assert 0 < ground and float(traj.status_time[2]) == pytest.approx(float(traj.time[2, ground]))


def _loss(params, trimmed, n_steps, checkpoint):
    def loss(delta):
        controls = trimmed.controls.replace(elevator=trimmed.controls.elevator + delta[0], throttle=trimmed.controls.throttle + delta[1])
        traj = f16.simulate(params, trimmed.state, controls, n_steps=n_steps, checkpoint=checkpoint)
        return jnp.mean((traj.state.h - 3000.0) ** 2) + jnp.mean(traj.state.q**2)

    return loss


# The gradient tests share one rollout configuration (100 steps, default
# checkpointing) and one compiled gradient, batched: jit(vmap(grad)) over
# DELTAS, compiled once for the module (the suite is bound by compile time; an
# un-jitted jax.grad compiles its forward and backward halves apart, and slower).
GRADIENT_STEPS = 100
DELTAS = jnp.asarray([[0.0005, 0.01], [-0.0004, -0.008], [5e-3, 0.05]])
"""Elevator (rad) and throttle offsets from the trim. The first two are small
enough that alpha stays inside one table cell (1.0-1.4 deg): the loss is then
smooth and central differences converge to the gradient. The third, larger,
is for the float32 comparison."""


@pytest.fixture(scope="module")
def rollout_grads(params, trimmed):
    return np.asarray(jax.jit(jax.vmap(jax.grad(_loss(params, trimmed, GRADIENT_STEPS, "auto"))))(DELTAS))


def test_batched_rollout_gradient_matches_finite_differences_per_element(params, trimmed, rollout_grads):
    """Each lane of vmap(grad) is its own element's gradient: checked against central
    differences of the unbatched loss at that element."""
    loss = jax.jit(_loss(params, trimmed, GRADIENT_STEPS, "auto"))
    eps = 1e-5  # the throttle component is small: below this, round-off dominates the differences
    for k in (0, 1):
        delta, grad = DELTAS[k], rollout_grads[k]
        fd = [(loss(delta.at[i].add(eps)) - loss(delta.at[i].add(-eps))) / (2 * eps) for i in range(2)]
        # relative to the gradient's size: over 1 s the throttle component is
        # 2,000 times smaller than the elevator's and its differences carry more round-off
        np.testing.assert_allclose(grad, np.asarray(fd), rtol=1e-6, atol=1e-7 * np.max(np.abs(grad)), err_msg=f"element {k}")
    assert np.all(np.abs(rollout_grads[0] - rollout_grads[1]) > 1e-6 * np.abs(rollout_grads[0]))  # the lanes differ
    # that checkpointing does not change a gradient is the integrator's, tested in test_integrate.py


def test_float32_gradient_is_finite_and_close(params, trimmed, rollout_grads):
    """The same loss in float32 (params and trim cast), unbatched, against the float64 gradient."""
    cast = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, jnp.float32) if jnp.issubdtype(jnp.result_type(a), jnp.floating) else a, tree)  # noqa: E731
    params32 = f16.default_params(jnp.float32)
    trim32 = f16.trim(params32, 200.0, 3000.0)
    assert trim32.state.u.dtype == jnp.float32
    # an offset large enough that the altitude error is far above float32's
    # resolution of 3000 m (2.4e-4 m)
    delta = np.asarray(DELTAS[2])
    g32 = jax.jit(jax.grad(_loss(params32, cast(trim32), GRADIENT_STEPS, "auto")))(jnp.asarray(delta, jnp.float32))
    assert g32.dtype == jnp.float32 and bool(jnp.all(jnp.isfinite(g32)))
    np.testing.assert_allclose(np.asarray(g32, float), rollout_grads[2], rtol=1e-2)


def test_bad_rollout_input(params, trimmed):
    s, c = trimmed.state, trimmed.controls
    with pytest.raises(ValueError, match="duration"):
        f16.simulate(params, s, c)
    with pytest.raises(ValueError, match="whole number of steps"):
        f16.simulate(params, s, c, duration=1.005, dt=0.01)
    with pytest.raises(ValueError, match="different lengths"):
        f16.simulate(params, s, c.replace(throttle=jnp.ones(10), elevator=jnp.zeros(12)))
    with pytest.raises(ValueError, match="cover 10 steps"):
        f16.simulate(params, s, c.replace(throttle=jnp.ones(10)), n_steps=20)
    with pytest.raises(ValueError, match=r"shape \(n_steps,\)"):
        f16.simulate(params, s, c.replace(throttle=jnp.ones((10, 2))))
    with pytest.raises(TypeError, match="must return jaxflight.f16.Controls"):
        f16.simulate(params, s, lambda t, st: (0.5, 0.0, 0.0, 0.0), duration=1.0)
    with pytest.raises(TypeError, match="controls must be"):
        f16.simulate(params, s, [0.5, 0.0, 0.0, 0.0], duration=1.0)
    for bad in (["idle", "full"], [[0.5, 0.5], 0.5]):  # was a raw error from inside the rollout's trace
        with pytest.raises(TypeError, match=r"controls.throttle must be a number or an array over the steps"):
            f16.simulate(params, s, c.replace(throttle=bad))
    with pytest.raises(ValueError, match="dt must be"):
        f16.simulate(params, s, c, duration=1.0, dt=-0.01)
    with pytest.raises(ValueError, match="save_every"):
        f16.simulate(params, s, c, n_steps=10, save_every=3)
    with pytest.raises(ValueError, match="checkpoint"):
        f16.simulate(params, s, c, n_steps=10, checkpoint=0)
    with pytest.raises(ValueError, match="vmap"):
        f16.simulate(params, jax.tree.map(lambda a: jnp.stack([a, a]), s), c, n_steps=10)


def test_a_dt_too_long_for_the_actuators_is_refused(params, trimmed):
    """RK4 damps the actuators' lag (20.2 rad/s) only for dt <= 2.785 / 20.2 = 0.1379 s; beyond it the
    surfaces oscillate about their commands. The limit is computed here from RK4's stability region."""
    limit = 2.785 / float(params.actuators.bandwidth)
    with pytest.raises(ValueError, match=r"too long for the actuators' lag .* dt <= 0\.1379 s"):
        f16.simulate(params, trimmed.state, trimmed.controls, duration=2.0, dt=0.2)
    ok = f16.simulate(params, trimmed.state, trimmed.controls, n_steps=10, dt=0.95 * limit)
    assert int(ok.status) == Status.OK
    direct = f16.default_params(actuators=False)  # no lag: no limit from it
    f16.simulate(direct, f16.trim(direct, 200.0, 3000.0).state, trimmed.controls, duration=2.0, dt=0.2)
    from jaxflight import autopilot

    sched = autopilot.schedule(2.0, 0.2, alpha=0.02, speed=200.0)
    with pytest.raises(ValueError, match="too long for the actuators' lag"):
        autopilot.fly_rigid_body(params, autopilot.default_gains(), trimmed.state, sched, dt=0.2)


def test_a_sea_level_trim_does_not_leave_the_envelope_by_round_off(params):
    """The book's sea-level trim (502 ft/s at 0 ft) flown for 5 s: round-off takes h a hair below 0,
    which is not a landing; a metre below it is."""
    from jaxflight import units

    trim = f16.trim(params, 502.0 * units.FT, 0.0)
    traj = f16.simulate(params, trim.state, trim.controls, duration=5.0)
    assert int(traj.status) == Status.OK, float(np.min(np.asarray(traj.state.h)))
    assert int(f16.envelope_status(params, trim.state.replace(h=jnp.asarray(-1.0)))) == Status.LEFT_ENVELOPE


def test_controls_out_of_their_range_are_refused_or_held_at_the_stops(params, trimmed):
    s, c = trimmed.state, trimmed.controls
    with pytest.raises(ValueError, match=r"controls.throttle = 5 is outside the throttle's range 0-1"):
        f16.simulate(params, s, c.replace(throttle=5.0), duration=1.0)
    with pytest.raises(ValueError, match="controls.throttle"):
        f16.vector_field(params, s, c.replace(throttle=-0.1))
    # traced, the lever's stops hold it: the power rate of throttle 5 is that of full throttle
    rate = jax.jit(lambda thr: f16.derivatives(params, s, c.replace(throttle=thr)).power)
    assert float(rate(jnp.asarray(5.0))) == float(rate(jnp.asarray(1.0))) > 0
    p = pm.default_params()
    t = pm.trim(p, 200.0, 3000.0)
    with pytest.raises(ValueError, match=r"command.thrust = -1000 N is negative"):
        pm.simulate(p, t.state, t.inputs.replace(thrust=-1000.0), duration=1.0)
