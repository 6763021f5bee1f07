"""The rigid-body F-16 derivative against the book's reference values and physics."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Wind, f16, units
from jaxflight.f16._compat import controls_from_book, state_from_book

REF = np.load(__import__("pathlib").Path(__file__).parent / "data" / "f16_xdot_reference.npz")
PQR = [6, 7, 8]


def _rel_err(out, ref):
    return np.abs(np.asarray(out) - ref) / np.maximum(1.0, np.abs(ref))


def test_reference_derivatives_book_inertia():
    out = f16.stevens_lewis_xdot(REF["states"], REF["controls"])
    assert out.shape == REF["xdot"].shape
    assert _rel_err(out, REF["xdot"]).max() <= 1e-6


def test_reference_derivatives_exact_inertia():
    err = _rel_err(f16.stevens_lewis_xdot(REF["states"], REF["controls"], book_inertia=False), REF["xdot"])
    others = [i for i in range(13) if i not in PQR]
    assert err[:, others].max() <= 1e-6
    assert err[:, PQR].max() <= 5e-4
    assert err[:, PQR].max() > 1e-6  # the book's rounding is really visible: the exact terms differ


def test_reference_accelerometers():
    params = f16.default_params(actuators=False, book_inertia=True)
    out = jax.vmap(lambda x, u: f16.outputs(params, state_from_book(x), controls_from_book(u)))(
        jnp.asarray(REF["states"]), jnp.asarray(REF["controls"])
    )
    assert _rel_err(out.nz_sensor, REF["Nz"]).max() <= 1e-6
    assert _rel_err(out.ny_sensor, REF["Ny"]).max() <= 1e-6


def test_compat_broadcasts_and_rejects_bad_shapes():
    one = f16.stevens_lewis_xdot(REF["states"][0], REF["controls"][0])
    assert one.shape == (13,)
    np.testing.assert_allclose(one, REF["xdot"][0], rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="13 entries"):
        f16.stevens_lewis_xdot(np.zeros(12), np.zeros(4))
    with pytest.raises(ValueError, match="4 entries"):
        f16.stevens_lewis_xdot(np.zeros(13), np.zeros(3))


# --- physics, checked against independent computations -----------------------


def _euler_matrix(phi, theta, psi):
    """NED -> body, built from three elementary rotations (numpy)."""
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])

    return rx(phi) @ ry(theta) @ rz(psi)


def _random_case(rng):
    state = f16.State(
        u=rng.uniform(120, 250), v=rng.uniform(-20, 20), w=rng.uniform(-10, 30),
        p=rng.uniform(-1, 1), q=rng.uniform(-0.5, 0.5), r=rng.uniform(-0.5, 0.5),
        phi=rng.uniform(-1.2, 1.2), theta=rng.uniform(-0.6, 0.6), psi=rng.uniform(-3, 3),
        x=rng.uniform(-1e3, 1e3), y=rng.uniform(-1e3, 1e3), h=rng.uniform(500, 9000),
        power=rng.uniform(5, 95),
        elevator=rng.uniform(-0.3, 0.3), aileron=rng.uniform(-0.3, 0.3), rudder=rng.uniform(-0.4, 0.4),
    )  # fmt: skip
    state = jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), state)
    controls = f16.Controls(*(jnp.asarray(v, jnp.float64) for v in rng.uniform([0, -0.3, -0.3, -0.4], [1, 0.3, 0.3, 0.4])))
    wind = Wind.constant(*rng.uniform(-25, 25, size=3))
    return state, controls, wind


@pytest.mark.parametrize("seed", range(6))
def test_newton_and_euler_equations(seed):
    """d/dt of the NED velocity equals (aero + thrust)/m + g, and the angular
    momentum balance holds, with rotation and inertia built independently."""
    rng = np.random.default_rng(seed)
    state, controls, wind = _random_case(rng)
    params = f16.default_params()
    d = f16.derivatives(params, state, controls, wind)
    out = f16.outputs(params, state, controls, wind)

    def v_ned(s):
        return _euler_matrix(float(s.phi), float(s.theta), float(s.psi)).T @ np.array([s.u, s.v, s.w], float)

    eps = 1e-6
    ahead = jax.tree.map(lambda a, b: a + eps * b, state, d)
    behind = jax.tree.map(lambda a, b: a - eps * b, state, d)
    accel = (v_ned(ahead) - v_ned(behind)) / (2 * eps)
    rot = _euler_matrix(float(state.phi), float(state.theta), float(state.psi))
    force = np.asarray(out.force_body) + np.array([float(out.thrust), 0.0, 0.0])
    expected = rot.T @ force / float(params.mass) + np.array([0.0, 0.0, float(params.g)])
    np.testing.assert_allclose(accel, expected, rtol=1e-7, atol=1e-6)

    # Euler: I w' + w x (I w + h) = M, inertia from the published values.
    ixx, iyy, izz, ixz = (v * units.SLUG_FT2 for v in (9496.0, 55814.0, 63100.0, 982.0))
    inertia = np.array([[ixx, 0, -ixz], [0, iyy, 0], [-ixz, 0, izz]])
    w = np.array([state.p, state.q, state.r], float)
    h_engine = np.array([160.0 * units.SLUG_FT2, 0, 0])
    w_dot = np.array([d.p, d.q, d.r], float)
    lhs = inertia @ w_dot + np.cross(w, inertia @ w + h_engine)
    np.testing.assert_allclose(lhs, np.asarray(out.moment_body), rtol=1e-9, atol=1e-6 * np.abs(lhs).max())

    # position rates are the NED velocity (h up)
    np.testing.assert_allclose([d.x, d.y, -d.h], v_ned(state), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_air_data_in_wind(seed):
    """alpha, beta, airspeed from the air-relative velocity (independent numpy)."""
    rng = np.random.default_rng(100 + seed)
    state, controls, wind = _random_case(rng)
    params = f16.default_params()
    air = f16.air_data(params, state, wind)
    rot = _euler_matrix(float(state.phi), float(state.theta), float(state.psi))
    rel = np.array([state.u, state.v, state.w], float) - rot @ np.asarray(wind(0.0, np.zeros(3)))
    vt = np.linalg.norm(rel)
    np.testing.assert_allclose(float(air.airspeed), vt, rtol=1e-13)
    np.testing.assert_allclose(float(air.alpha), math.atan2(rel[2], rel[0]), rtol=1e-12)
    np.testing.assert_allclose(float(air.beta), math.asin(rel[1] / vt), rtol=1e-12)
    rho = 2.377e-3 * (1 - 0.703e-5 * float(state.h) / units.FT) ** 4.14 * units.SLUG_PER_FT3
    np.testing.assert_allclose(float(air.dynamic_pressure), 0.5 * rho * vt**2, rtol=1e-12)


def test_energy_rate_equals_power_of_forces():
    """Still air: d/dt(V^2/2 + g h) = (aero + thrust) . v / m (gravity does no net work)."""
    rng = np.random.default_rng(7)
    state, controls, _ = _random_case(rng)
    params = f16.default_params()
    d = f16.derivatives(params, state, controls)
    out = f16.outputs(params, state, controls)
    v = np.array([state.u, state.v, state.w], float)
    lhs = v @ np.array([d.u, d.v, d.w], float) + float(params.g) * float(d.h)
    force = np.asarray(out.force_body) + np.array([float(out.thrust), 0, 0])
    np.testing.assert_allclose(lhs, force @ v / float(params.mass), rtol=1e-10)


def test_vmap_equals_stacked_single_calls():
    rng = np.random.default_rng(3)
    cases = [_random_case(rng) for _ in range(5)]
    params = f16.default_params()
    singles = [f16.derivatives(params, s, c) for s, c, _ in cases]
    states = jax.tree.map(lambda *a: jnp.stack(a), *[s for s, _, _ in cases])
    controls = jax.tree.map(lambda *a: jnp.stack(a), *[c for _, c, _ in cases])
    batched = jax.vmap(lambda s, c: f16.derivatives(params, s, c))(states, controls)
    for i, single in enumerate(singles):
        for name in f16.State.__dataclass_fields__:
            np.testing.assert_allclose(getattr(batched, name)[i], getattr(single, name), rtol=1e-14, atol=1e-14)


def _level_state(alpha, beta, el):
    vt = 200.0
    zero = jnp.zeros(())
    return f16.State(
        u=vt * jnp.cos(alpha) * jnp.cos(beta), v=vt * jnp.sin(beta), w=vt * jnp.sin(alpha) * jnp.cos(beta),
        p=zero + 0.1, q=zero + 0.05, r=zero - 0.08, phi=zero + 0.2, theta=zero + 0.05, psi=zero,
        x=zero, y=zero, h=zero + 3000.0, power=zero + 40.0, elevator=el, aileron=zero + 0.05, rudder=zero - 0.05,
    )  # fmt: skip


def _accel(params, alpha, beta, el):
    d = f16.derivatives(params, _level_state(alpha, beta, el), f16.Controls(*(jnp.zeros(()),) * 4))
    return jnp.stack([d.u, d.v, d.w, d.p, d.q, d.r])


@pytest.mark.parametrize(
    "point",
    [
        (math.radians(7.3), math.radians(3.1), math.radians(-4.2)),  # between breakpoints
        (math.radians(50.0), math.radians(-33.0), math.radians(27.0)),  # outside the tables
    ],
)
def test_derivative_gradient_matches_central_differences(point):
    params = f16.default_params()
    args = tuple(jnp.asarray(v) for v in point)
    jac = np.asarray(jax.jacrev(_accel, argnums=(1, 2, 3))(params, *args))
    eps = 1e-6
    for k in range(3):
        up = list(args)
        dn = list(args)
        up[k] = up[k] + eps
        dn[k] = dn[k] - eps
        fd = (np.asarray(_accel(params, *up)) - np.asarray(_accel(params, *dn))) / (2 * eps)
        np.testing.assert_allclose(jac[k], fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_derivative_gradient_at_breakpoints_is_one_sided():
    """At alpha = 5 deg, beta = 0, elevator = 0 (breakpoints of every table) the
    gradient is the right-hand slope: a forward difference, not zero."""
    params = f16.default_params()
    args = (jnp.asarray(math.radians(5.0)), jnp.asarray(0.0), jnp.asarray(0.0))
    jac = np.asarray(jax.jacfwd(_accel, argnums=(1, 2, 3))(params, *args))
    np.testing.assert_allclose(jac, np.asarray(jax.jacrev(_accel, argnums=(1, 2, 3))(params, *args)), rtol=1e-12, atol=1e-12)
    eps = 1e-7
    for k in range(3):
        up = list(args)
        up[k] = up[k] + eps
        fwd = (np.asarray(_accel(params, *up)) - np.asarray(_accel(params, *args))) / eps
        np.testing.assert_allclose(jac[k], fwd, rtol=1e-4, atol=1e-4 * np.abs(fwd).max())
        assert np.abs(jac[k]).max() > 0


def test_derivative_is_differentiable_in_params():
    state, controls, wind = _random_case(np.random.default_rng(11))
    params = f16.default_params()

    def qdot(cm_values):
        p = params.replace(aero=params.aero.replace(cm=params.aero.cm.replace(values=cm_values)))
        return f16.derivatives(p, state, controls, wind).q

    g = jax.grad(qdot)(params.aero.cm.values)
    assert g.shape == params.aero.cm.values.shape
    assert np.count_nonzero(np.asarray(g)) == 4  # the four corners of one cell
    # q_dot is linear in Cm: gradient times table equals the Cm contribution
    lin = float(jnp.sum(g * params.aero.cm.values))
    bumped = float(qdot(params.aero.cm.values * 2.0)) - float(qdot(params.aero.cm.values))
    np.testing.assert_allclose(bumped, lin, rtol=1e-10)


def test_actuators_switched_off_use_commands():
    state, controls, _ = _random_case(np.random.default_rng(5))
    on = f16.derivatives(f16.default_params(actuators=True), state, controls)
    off = f16.default_params(actuators=False)
    d_off = f16.derivatives(off, state, controls)
    assert float(d_off.elevator) == 0.0 and float(d_off.rudder) == 0.0
    same_surfaces = state.replace(elevator=controls.elevator, aileron=controls.aileron, rudder=controls.rudder)
    d_on_matched = f16.derivatives(f16.default_params(actuators=True), same_surfaces, controls)
    np.testing.assert_allclose(float(d_off.q), float(d_on_matched.q), rtol=1e-13)
    # actuator rate: first order towards the (limited) command, rate-limited
    act = f16.default_params().actuators
    want = np.clip(20.2 * (np.clip(float(controls.elevator), -math.radians(25), math.radians(25)) - float(state.elevator)),
                   -math.radians(60), math.radians(60))  # fmt: skip
    np.testing.assert_allclose(float(on.elevator), want, rtol=1e-13)
    assert float(act.bandwidth) == pytest.approx(20.2)


def test_isa_atmosphere_is_selectable():
    state, controls, _ = _random_case(np.random.default_rng(9))
    book = f16.air_data(f16.default_params(), state)
    isa = f16.air_data(f16.default_params(atmosphere_model="isa1976"), state)
    assert float(book.density) != float(isa.density)
    np.testing.assert_allclose(float(book.density), float(isa.density), rtol=0.02)  # two models of one sky
    with pytest.raises(ValueError, match="unknown atmosphere"):
        f16.default_params(atmosphere_model="mars")


# --- bad input ----------------------------------------------------------------


def test_bad_input_is_rejected_with_a_clear_message():
    params = f16.default_params()
    state, controls, wind = _random_case(np.random.default_rng(1))
    with pytest.raises(TypeError, match="state must be jaxflight.f16.State"):
        f16.derivatives(params, {"u": 1.0}, controls)
    with pytest.raises(TypeError, match="controls must be jaxflight.f16.Controls"):
        f16.derivatives(params, state, (0.5, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"state.u must be a scalar.*vmap"):
        f16.derivatives(params, state.replace(u=jnp.ones(3)), controls)
    with pytest.raises(TypeError, match="floating-point"):
        f16.derivatives(params, state.replace(h=jnp.asarray(3000, jnp.int32)), controls)
    with pytest.raises(TypeError, match="wind must be a jaxflight.Wind"):
        f16.derivatives(params, state, controls, wind=(0.0, 5.0, 0.0))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        f16.derivatives(params, state, controls, wind=Wind.constant(east=jnp.ones(4)))
    with pytest.raises(ValueError, match="evaluating the wind"):
        f16.derivatives(params, state, controls, wind=Wind.from_function(lambda data, t, pos: data["missing"], data={}))
    with pytest.raises(TypeError, match="params must be"):
        f16.derivatives(object(), state, controls)
    with pytest.raises(ValueError, match="F16Params.mass"):
        params.replace(mass=jnp.asarray(-1.0)).check()
    with pytest.raises(ValueError, match="F16Params.aero.cm"):
        params.replace(aero=params.aero.replace(cm=params.aero.cm.replace(values=jnp.zeros((3, 3))))).check()
