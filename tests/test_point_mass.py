"""The point-mass model against independent computations.

The references here are built from scratch in numpy: rotation matrices from
elementary rotations, the force vectors in the inertial frame, Newton's law,
the kinematics of the velocity vector, table interpolation by ``np.interp``
(``helpers``) and the paper's Table 1 read from the package's JSON and
converted by Eqs. (36)-(38) written out here.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import interp2
from hypothesis import given
from hypothesis import strategies as st

from jaxflight import Status, Wind, f16, units
from jaxflight import point_mass as pm


@pytest.fixture(scope="module")
def params():
    """Table 1 in the wind-axis reading: C_L, C_D, C_C converted at the nodes."""
    return pm.default_params(jnp.float64, tables="wind")


@pytest.fixture(scope="module")
def body_params():
    """Table 1 as the paper reads it (the default): C_X, C_Y, C_Z converted at the current angles."""
    return pm.default_params(jnp.float64)


@pytest.fixture(scope="module")
def symmetric(params):
    """The paper's tables with C_C made odd in beta (no side force at beta_eff = 0)."""
    v = np.asarray(params.cc.values)
    return params.replace(cc=params.cc.replace(values=jnp.asarray(0.5 * (v - v[:, ::-1]))))


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def e1_paper(a, b):
    """Eq. (24) as printed."""
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    return np.array([[ca * cb, sb, sa * cb], [-ca * sb, cb, -sa * sb], [-sa, 0, ca]])


def e2_corrected(a, b):
    """Eq. (25) with the (3,2) sign corrected (EQUATION_NOTES)."""
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    return np.array([[ca * cb, -ca * sb, -sa], [sb, cb, 0], [sa * cb, -sa * sb, ca]])


def table1_body():
    """Table 1 as printed: its breakpoints (rad) and C_X, C_Y, C_Z."""
    raw = json.loads(resources.files("jaxflight").joinpath("data/paper_table1.json").read_text())
    a = np.radians(np.asarray(raw["axes"]["alpha_deg"], float))
    b = np.radians(np.asarray(raw["axes"]["beta_deg"], float))
    return a, b, *(np.asarray(raw[k], float) for k in ("CX", "CY", "CZ"))


def eqs_36_38(cx, cy, cz, a, b):
    """The paper's Eqs. (36)-(38), written out: C_L, C_D, C_C of C_X, C_Y, C_Z at (alpha, beta)."""
    cl = cx * np.sin(a) - cz * np.cos(a)
    cd = -cx * np.cos(a) * np.cos(b) - cy * np.sin(b) - cz * np.sin(a) * np.cos(b)
    cc = cx * np.cos(a) * np.sin(b) - cy * np.cos(b) + cz * np.sin(a) * np.sin(b)
    return cl, cd, cc


def table1_coefficients():
    """C_L, C_D, C_C at Table 1's breakpoints, from its C_X, C_Y, C_Z (Eqs. 36-38)."""
    a, b, cx, cy, cz = table1_body()
    return a, b, *eqs_36_38(cx, cy, cz, a[:, None], b[None, :])


def table1_wind_coefficients(params, alpha_eff, beta_eff):
    """C_L, C_D, C_C at (alpha_eff, beta_eff) in the reading of ``params``: the node-converted tables
    interpolated, or (body axes, as the paper reads Table 1) C_X, C_Y, C_Z interpolated and converted
    at these angles."""
    if params.body_axes:
        a_bp, b_bp, *body = table1_body()
        return eqs_36_38(*(float(interp2(a_bp, b_bp, t, alpha_eff, beta_eff)) for t in body), alpha_eff, beta_eff)
    a_bp, b_bp, *wind = table1_coefficients()
    return tuple(float(interp2(a_bp, b_bp, t, alpha_eff, beta_eff)) for t in wind)


def sl_atmosphere(h):
    """The book's atmosphere (Stevens & Lewis ADC), in its own units, to SI."""
    h_ft = h / units.FT
    tfac = 1.0 - 0.703e-5 * h_ft
    temp = 390.0 if h_ft >= 35000.0 else 519.0 * tfac
    rho = 2.377e-3 * tfac**4.14 * units.SLUG / units.FT**3
    sound = math.sqrt(1.4 * 1716.3 * temp) * units.FT
    return rho, sound


def engine_thrust_levels(params, h, mach):
    e = params.engine
    return [float(interp2(t.row_axis.breakpoints, t.col_axis.breakpoints, np.asarray(t.values), max(h, 0.0), mach))
            for t in (e.idle, e.military, e.maximum)]  # fmt: skip


def reference_rates(params, s, c, wind_ned, extra_lift=0.0):
    """V', gamma', psi', x', y', h' and power' by Newton's law in the inertial frame (``extra_lift``:
    N added to the tables' lift)."""
    m, g, area = float(params.mass), float(params.g), float(params.wing_area)
    ned_to_wind = rx(s["phi"]) @ ry(s["gamma"]) @ rz(s["psi"])
    ned_to_body = e1_paper(s["alpha"], s["beta"]).T @ ned_to_wind
    velocity = ned_to_wind.T @ np.array([s["V"], 0.0, 0.0])
    air_body = ned_to_body @ (velocity - wind_ned)
    airspeed = np.linalg.norm(air_body)
    alpha_eff = math.atan2(air_body[2], air_body[0])
    beta_eff = math.asin(air_body[1] / airspeed)
    rho, sound = sl_atmosphere(s["h"])
    q_s = 0.5 * rho * airspeed**2 * area
    lift, drag, side = (q_s * c for c in table1_wind_coefficients(params, alpha_eff, beta_eff))
    lift += extra_lift
    ned_to_air = e1_paper(alpha_eff, beta_eff) @ ned_to_body  # the air-relative wind axes
    aero = ned_to_air.T @ np.array([-drag, -side, -lift])
    idle, mil, top = engine_thrust_levels(params, s["h"], airspeed / sound)
    p = s["power"]
    thrust = idle + (mil - idle) * p / 50.0 if p < 50.0 else mil + (top - mil) * (p - 50.0) / 50.0
    force = aero + ned_to_body.T @ np.array([thrust, 0.0, 0.0]) + np.array([0.0, 0.0, m * g])
    acc = force / m
    vn, ve, vd = velocity
    horizontal = math.hypot(vn, ve)
    v_dot = velocity @ acc / s["V"]
    gamma_dot = (-acc[2] * horizontal + vd * (vn * acc[0] + ve * acc[1]) / horizontal) / s["V"] ** 2
    psi_dot = (vn * acc[1] - ve * acc[0]) / horizontal**2
    # engine: thrust command -> power giving it -> throttle -> commanded power -> lag
    idle, mil, top = engine_thrust_levels(params, s["h"], airspeed / sound)
    want = c["thrust"]
    power_c = 50.0 * (want - idle) / (mil - idle) if want < mil else 50.0 + 50.0 * (want - mil) / (top - mil)
    power_c = min(max(power_c, 0.0), 100.0)
    throttle = power_c / 64.94 if power_c <= 64.94 * 0.77 else (power_c + 117.38) / 217.38
    return {
        "V": v_dot, "gamma": gamma_dot, "psi": psi_dot, "x": vn, "y": ve, "h": -vd,
        "alpha": (c["alpha"] - s["alpha"]) / 0.4, "beta": (c["beta"] - s["beta"]) / 0.4, "phi": (c["phi"] - s["phi"]) / 0.45,
        "_throttle": min(max(throttle, 0.0), 1.0), "_thrust": thrust,
        "_air": (airspeed, alpha_eff, beta_eff), "_forces": (lift, drag, side), "_q_s": q_s,
    }  # fmt: skip


# --- frames and the Table 1 conversion ----------------------------------------


def test_transformation_matrices_are_orthogonal_and_identity_in_still_air():
    rng = np.random.default_rng(0)
    for a, b, ae, be in rng.uniform(-0.4, 0.4, size=(20, 4)):
        for mat in (e1_paper(a, b), e2_corrected(ae, be)):
            np.testing.assert_allclose(mat @ mat.T, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(e2_corrected(ae, be), e1_paper(ae, be).T, atol=1e-15)
        np.testing.assert_allclose(e1_paper(a, b) @ e2_corrected(a, b), np.eye(3), atol=1e-15)  # still air: E = I


def test_still_air_forces_in_both_wind_frames_agree(params):
    state = pm.State(V=200.0, gamma=0.1, psi=0.3, x=0.0, y=0.0, h=3000.0, alpha=0.07, beta=0.04, phi=0.5, power=30.0)
    state = jax.tree.map(jnp.asarray, state)
    command = pm.Command(*map(jnp.asarray, (0.07, 0.04, 0.5, 2e4)))
    out = pm.outputs(params, state, command)
    np.testing.assert_allclose([out.L_prime, out.D_prime, out.C_prime], [out.L, out.D, out.C], rtol=1e-13)
    np.testing.assert_allclose([out.alpha_eff, out.beta_eff, out.airspeed], [0.07, 0.04, 200.0], rtol=1e-13)
    # in a wind the rotation E keeps the force's magnitude
    wind = Wind.constant(north=-12.0, east=25.0, down=4.0)
    out = pm.outputs(params, state, command, wind)
    np.testing.assert_allclose(np.linalg.norm([out.L_prime, out.D_prime, out.C_prime]), np.linalg.norm([out.L, out.D, out.C]), rtol=1e-13)


def test_default_tables_are_table1_converted(params):
    a_bp, b_bp, cl, cd, cc = table1_coefficients()
    np.testing.assert_allclose(params.cl.row_axis.breakpoints, a_bp, rtol=1e-15)
    np.testing.assert_allclose(params.cl.col_axis.breakpoints, b_bp, rtol=1e-15)
    for table, want in ((params.cl, cl), (params.cd, cd), (params.cc, cc)):
        np.testing.assert_allclose(table.values, want, rtol=1e-14, atol=1e-15)
    assert (float(params.tau_alpha), float(params.tau_beta), float(params.tau_phi)) == (0.4, 0.4, 0.45)
    # lift grows with alpha and drag is positive: the conversion's signs are right
    assert np.all(np.diff(np.asarray(params.cl.values)[:, 3]) > 0) and np.all(np.asarray(params.cd.values) > 0)


def test_default_params_hold_table1_as_printed_in_body_axes(body_params, params):
    a_bp, b_bp, cx, cy, cz = table1_body()
    assert body_params.body_axes and not params.body_axes and body_params.cl is None and params.cx is None
    for table, want in ((body_params.cx, cx), (body_params.cy, cy), (body_params.cz, cz)):
        np.testing.assert_array_equal(table.values, want)
        np.testing.assert_array_equal(table.row_axis.breakpoints, a_bp)
    # node by node, the two readings are the same model
    converted = body_params.wind_tables()
    for name in ("cl", "cd", "cc"):
        np.testing.assert_allclose(getattr(converted, name).values, getattr(params, name).values, rtol=1e-14, atol=1e-16)
    # one compiled program does not fly the other reading: they are different PyTrees
    assert jax.tree.structure(body_params) != jax.tree.structure(params)


def test_the_body_axis_reading_trims_with_the_rigid_bodys_thrust(body_params, params):
    """The level trim at the paper's condition (200 m/s, 3000 m): C_D 0.0217 and 11.0 kN read as the
    paper reads Table 1, against 0.0297 and 15.1 kN with the tables converted at the nodes (the
    straight-lined -C_Z sin(alpha) part of the drag); the rigid body needs 11.1 kN there."""
    rigid = f16.default_params(jnp.float64)
    rb = f16.trim(rigid, 200.0, 3000.0)
    rb_thrust = float(f16.vector_field(rigid, rb.state, rb.controls)[1].thrust)
    trims = {name: pm.trim(p, 200.0, 3000.0) for name, p in (("body", body_params), ("wind", params))}
    assert all(int(t.status) == Status.OK for t in trims.values())
    thrust = {k: float(t.command.thrust) for k, t in trims.items()}
    assert abs(thrust["body"] - rb_thrust) < 0.02 * rb_thrust, (thrust, rb_thrust)
    assert thrust["wind"] > 1.3 * rb_thrust
    # the drag coefficient at the trim, by Eqs. (36)-(38) at the trim's own alpha (computed here)
    alpha = float(trims["body"].state.alpha)
    _, cd, _ = table1_wind_coefficients(body_params, alpha, 0.0)
    aux = pm.vector_field(body_params, trims["body"].state, trims["body"].command)[1]
    assert float(aux.drag / (aux.air.dynamic_pressure * body_params.wing_area)) == pytest.approx(cd, rel=1e-10)
    assert cd == pytest.approx(0.0217, abs=5e-4)


def test_both_readings_jit_vmap_and_grad(body_params, params):
    state = pm.trim(body_params, 200.0, 3000.0).state.replace(alpha=jnp.asarray(0.061), beta=jnp.asarray(0.031))
    command = pm.Command(*map(jnp.asarray, (0.061, 0.031, 0.0, 2e4)))
    wind = Wind.constant(3.0, -8.0, 1.0)
    v_dot = jax.jit(lambda p, s: pm.derivatives(p, s, command, wind).V)
    a, b = float(v_dot(body_params, state)), float(v_dot(params, state))
    assert a != b  # off the nodes the readings differ, and one jitted function keeps them apart
    np.testing.assert_allclose(v_dot(body_params, state), a)  # and the first program is not reused for the second
    # the gradient with respect to the body-axis tables, against central differences
    grad = jax.grad(lambda cx: v_dot(body_params.replace(cx=body_params.cx.replace(values=cx)), state))(body_params.cx.values)
    i, j = 2, 4  # a node of the cell the state is in (alpha_eff about 3.5 deg, beta_eff about 1.5 deg)
    assert abs(float(grad[i, j])) > 1e-3
    eps = 1e-6
    bumped = [v_dot(body_params.replace(cx=body_params.cx.replace(values=body_params.cx.values.at[i, j].add(k * eps))), state) for k in (1, -1)]
    assert float(grad[i, j]) == pytest.approx((float(bumped[0]) - float(bumped[1])) / (2 * eps), rel=1e-6)
    states = jax.tree.map(lambda x: jnp.stack([x, x * 1.01]), state)
    np.testing.assert_allclose(jax.vmap(v_dot, in_axes=(None, 0))(body_params, states)[0], a, rtol=1e-12)


def test_a_mixed_or_missing_set_of_tables_is_refused(body_params, params):
    with pytest.raises(ValueError, match="give the tables cl, cd, cc .* or cx, cy, cz"):
        body_params.replace(cl=params.cl).check()
    with pytest.raises(ValueError, match="got cd, cl"):
        params.replace(cc=None).check()
    with pytest.raises(ValueError, match="tables must be one of"):
        pm.default_params(tables="stability")
    with pytest.raises(ValueError, match="calibration file holds C_L, C_D, C_C"):
        pm.condition_record(body_params, 3000.0, 200.0, {})
    from jaxflight.calibrate._calibrate import calibrate_condition

    with pytest.raises(ValueError, match="calibration corrects C_L, C_D, C_C"):  # before anything is flown
        calibrate_condition(3000.0, 200.0, initial=body_params)


# --- Newton's law, over random states, commands and winds ---------------------

angles = dict(
    V=st.floats(120.0, 300.0), gamma=st.floats(-0.5, 0.5), psi=st.floats(-3.1, 3.1), alpha=st.floats(-0.15, 0.3),
    beta=st.floats(-0.12, 0.12), phi=st.floats(-1.2, 1.2), h=st.floats(300.0, 12000.0), power=st.floats(0.0, 100.0),
)  # fmt: skip


@given(
    s=st.fixed_dictionaries(angles),
    c=st.fixed_dictionaries(dict(alpha=st.floats(-0.2, 0.3), beta=st.floats(-0.1, 0.1), phi=st.floats(-1.0, 1.0),
                                 thrust=st.floats(0.0, 1.3e5))),  # fmt: skip
    w=st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
)
def test_derivatives_follow_newtons_law(params, body_params, s, c, w):
    """Both readings of Table 1, each against Newton's law with its coefficients computed here."""
    for p in (params, body_params):
        _check_newtons_law(p, s, c, w)


def _check_newtons_law(params, s, c, w):
    wind_ned = np.asarray(w)
    want = reference_rates(params, s, c, wind_ned)
    state = pm.State(**{k: jnp.asarray(s.get(k, 0.0)) for k in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "power")})
    command = pm.Command(**{k: jnp.asarray(v) for k, v in c.items()})
    wind = Wind.constant(*w)
    got = _derivatives_jit(params, state, command, wind)
    for name in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi"):
        np.testing.assert_allclose(getattr(got, name), want[name], rtol=1e-9, atol=1e-11, err_msg=name)
    out = _outputs_jit(params, state, command, wind)
    np.testing.assert_allclose([out.airspeed, out.alpha_eff, out.beta_eff], want["_air"], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose([out.L, out.D, out.C], want["_forces"], rtol=1e-10, atol=1e-6)
    np.testing.assert_allclose(out.thrust, want["_thrust"], rtol=1e-11)
    # the power lag is the rigid body's, driven by the throttle that holds the commanded thrust
    rigid_rate = _rigid_power_rate_jit(_RIGID, jnp.asarray(s["h"]), jnp.asarray(s["power"]), jnp.asarray(want["_throttle"]))
    np.testing.assert_allclose(got.power, rigid_rate, rtol=1e-9, atol=1e-9)


_derivatives_jit = jax.jit(pm.derivatives)


def _wind_axes_pitch_rate(s, rates):
    """The y component of the wind axes' angular velocity (rad/s), from the time derivative of the
    NED-to-wind rotation (central differences along the rates): [w x] = -R' R^T."""
    def rotation(k):
        return rx(s["phi"] + k * rates["phi"]) @ ry(s["gamma"] + k * rates["gamma"]) @ rz(s["psi"] + k * rates["psi"])

    h = 1e-6
    skew = -(rotation(h) - rotation(-h)) / (2 * h) @ rotation(0.0).T
    return skew[0, 2]


def test_pitch_rate_lift_follows_the_wind_axes_rotation(params):
    """With cl_q, the lift gains Q S cl_q chord q / (2 V_a), q = cos(beta) q_w + alpha' and q_w the
    wind axes' pitch rate, which depends on that lift: here solved by fixed-point iteration of
    Newton's law with q_w from the rotation matrices' derivative."""
    cl_q = 25.0
    with_q = params.replace(cl_q=jnp.asarray(cl_q))
    chord = float(params.chord)
    rng = np.random.default_rng(7)
    for _ in range(6):
        s = {"V": rng.uniform(150, 260), "gamma": rng.uniform(-0.3, 0.3), "psi": rng.uniform(-3, 3), "alpha": rng.uniform(-0.05, 0.2),
             "beta": rng.uniform(-0.1, 0.1), "phi": rng.uniform(-1.1, 1.1), "h": rng.uniform(1000, 9000), "power": rng.uniform(10, 90)}
        c = {"alpha": s["alpha"] + rng.uniform(-0.05, 0.05), "beta": s["beta"], "phi": s["phi"] + rng.uniform(-0.3, 0.3),
             "thrust": 3e4}  # fmt: skip
        w = rng.uniform(-20, 20, 3)
        extra = 0.0
        for _ in range(60):
            want = reference_rates(params, s, c, w, extra_lift=extra)
            q = math.cos(s["beta"]) * _wind_axes_pitch_rate(s, want) + want["alpha"]
            extra = want["_q_s"] * cl_q * chord * q / (2 * want["_air"][0])
        assert abs(extra) > 1e-3 * abs(want["_forces"][0])  # the term is not vanishing here
        state = pm.State(**{k: jnp.asarray(s.get(k, 0.0)) for k in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "power")})
        command = pm.Command(**{k: jnp.asarray(v) for k, v in c.items()})
        got = _derivatives_jit(with_q, state, command, Wind.constant(*w))
        for name in ("V", "gamma", "psi", "alpha", "beta", "phi"):
            np.testing.assert_allclose(getattr(got, name), want[name], rtol=1e-8, atol=1e-10, err_msg=name)
        out = _outputs_jit(with_q, state, command, Wind.constant(*w))
        np.testing.assert_allclose(out.L, want["_forces"][0], rtol=1e-9)


def test_pitch_rate_lift_in_a_steady_turn(symmetric):
    """A level turn at bank phi: the pitch rate is (g / V) sin(phi) tan(phi), so with cl_q the lift is
    Q S (C_L(alpha) + cl_q chord q / (2 V)) and the trim alpha lower than without; both still make
    L + T sin(alpha) = m g / cos(phi)."""
    phi, v = math.radians(45.0), 200.0
    with_q = symmetric.replace(cl_q=jnp.asarray(25.0))
    plain, pitched = (pm.trim(p, v, 3000.0, bank=phi) for p in (symmetric, with_q))
    assert int(plain.status) == Status.OK and int(pitched.status) == Status.OK
    out = pm.outputs(with_q, pitched.state, pitched.command)
    a_bp, b_bp, cl, _, _ = table1_coefficients()
    rho, _ = sl_atmosphere(3000.0)
    q_s = 0.5 * rho * v**2 * float(symmetric.wing_area)
    q = float(symmetric.g) / v * math.sin(phi) * math.tan(phi)
    alpha = float(pitched.state.alpha)
    want = q_s * (float(interp2(a_bp, b_bp, cl, alpha, 0.0)) + 25.0 * float(symmetric.chord) * q / (2 * v))
    np.testing.assert_allclose(out.L, want, rtol=1e-9)
    weight = float(symmetric.mass) * float(symmetric.g)
    np.testing.assert_allclose(out.L + float(out.thrust) * math.sin(alpha), weight / math.cos(phi), rtol=1e-9)
    assert float(plain.state.alpha) - alpha > math.radians(0.05)


_RIGID = f16.default_params(jnp.float64, actuators=False)


@jax.jit
def _rigid_power_rate_jit(rigid, h, power, throttle):
    zero = jnp.zeros_like(h)
    state = f16.State(200.0 + zero, *(zero,) * 10, h, power, zero, zero, zero)
    return f16.derivatives(rigid, state, f16.Controls(throttle, zero, zero, zero)).power
_outputs_jit = jax.jit(pm.outputs)


# --- winds: effective angles and airspeed --------------------------------------


@pytest.mark.parametrize(
    "wind, airspeed, alpha_eff, beta_eff",
    [
        (dict(north=-20.0), 220.0, 0.05, 0.0),  # headwind
        (dict(north=20.0), 180.0, 0.05, 0.0),  # tailwind
        (dict(east=30.0), math.hypot(200.0, 30.0), 0.05, -math.asin(30.0 / math.hypot(200.0, 30.0))),  # from the left
        (dict(down=10.0), None, None, 0.0),  # sinking air: the relative wind comes from below
    ],
)
def test_wind_gives_expected_air_data(params, wind, airspeed, alpha_eff, beta_eff):
    state = jax.tree.map(jnp.asarray, pm.State(V=200.0, gamma=0.0, psi=0.0, x=0.0, y=0.0, h=3000.0, alpha=0.05, beta=0.0, phi=0.0, power=20.0))
    command = pm.Command(*map(jnp.asarray, (0.05, 0.0, 0.0, 1e4)))
    out = pm.outputs(params, state, command, Wind.constant(**wind))
    if airspeed is None:  # body velocity (200 cos a, 0, 200 sin a) - (wind down in body axes)
        u, w = 200.0 * math.cos(0.05) + 10.0 * math.sin(0.05), 200.0 * math.sin(0.05) - 10.0 * math.cos(0.05)
        airspeed, alpha_eff = math.hypot(u, w), math.atan2(w, u)
        assert alpha_eff < 0.05
    np.testing.assert_allclose([out.airspeed, out.alpha_eff, out.beta_eff], [airspeed, alpha_eff, beta_eff], rtol=1e-12, atol=1e-14)
    rho, _ = sl_atmosphere(3000.0)
    np.testing.assert_allclose(out.dynamic_pressure, 0.5 * rho * airspeed**2, rtol=1e-12)  # Eq. (32) with V_a


# --- trims and steady flight ------------------------------------------------------


def _circle_radius(x, y):
    """Least-squares circle through the points (algebraic fit)."""
    a = np.column_stack([x, y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(a, x**2 + y**2, rcond=None)
    cx, cy = sol[0] / 2.0, sol[1] / 2.0
    return math.sqrt(sol[2] + cx**2 + cy**2)


@pytest.mark.parametrize("bank_deg", [20.0, 45.0])
def test_bank_angle_turn_radius(symmetric, bank_deg):
    phi = math.radians(bank_deg)
    trim = pm.trim(symmetric, 200.0, 3000.0, bank=phi)
    assert int(trim.status) == Status.OK
    traj = pm.simulate(symmetric, trim.state, trim.command, duration=40.0, save_every=10)
    assert int(traj.status) == Status.OK
    v = float(trim.state.V)
    radius = v**2 / (float(symmetric.g) * math.tan(phi))
    fitted = _circle_radius(np.asarray(traj.state.x), np.asarray(traj.state.y))
    assert abs(fitted / radius - 1.0) < 1e-3
    np.testing.assert_allclose(traj.state.h, 3000.0, atol=0.05)
    np.testing.assert_allclose(traj.state.V, v, rtol=1e-7)


def test_sideslip_turn_rate_comes_from_the_side_force(params):
    beta = math.radians(5.0)
    trim = pm.trim(params, 200.0, 3000.0, bank=0.0, sideslip=beta)
    assert int(trim.status) == Status.OK
    traj = pm.simulate(params, trim.state, trim.command, duration=40.0, save_every=10)  # as the bank turns: one compile
    a_bp, b_bp, _, _, cc = table1_coefficients()
    alpha = float(trim.state.alpha)
    rho, _ = sl_atmosphere(3000.0)
    side = 0.5 * rho * 200.0**2 * float(params.wing_area) * float(interp2(a_bp, b_bp, cc, alpha, beta))
    thrust = float(trim.command.thrust)
    rate = -(side + thrust * math.cos(alpha) * math.sin(beta)) / (float(params.mass) * 200.0)  # y row of Newton's law
    assert rate < 0.0  # positive sideslip: the side force and thrust turn it left
    psi = np.unwrap(np.asarray(traj.state.psi))
    measured = np.polyfit(np.asarray(traj.time), psi, 1)[0]
    np.testing.assert_allclose(measured, rate, rtol=1e-6)
    radius = _circle_radius(np.asarray(traj.state.x), np.asarray(traj.state.y))
    np.testing.assert_allclose(radius, 200.0 / abs(rate), rtol=1e-4)


def test_trim_converges_over_the_envelope(params):
    for v in (140.0, 200.0, 260.0):
        for h in (500.0, 3000.0, 8000.0):
            r = pm.trim(params, v, h)
            assert int(r.status) == Status.OK and int(r.iterations) <= 8, (v, h)
            assert np.max(np.abs(r.residual)) < 1e-10
            d = pm.derivatives(params, r.state, r.command)
            np.testing.assert_allclose([d.V, d.gamma, d.psi, d.alpha, d.beta, d.phi, d.power], 0.0, atol=1e-9)


def test_climbing_trim_and_given_turn_rate(params):
    r = pm.trim(params, 200.0, 3000.0, gamma=math.radians(5.0))
    assert int(r.status) == Status.OK
    d = pm.derivatives(params, r.state, r.command)
    np.testing.assert_allclose(d.h, 200.0 * math.sin(math.radians(5.0)), rtol=1e-12)
    r = pm.trim(params, 200.0, 3000.0, turn_rate=0.05)
    assert int(r.status) == Status.OK
    np.testing.assert_allclose(pm.derivatives(params, r.state, r.command).psi, 0.05, rtol=1e-9)


def test_trim_in_constant_wind_keeps_airspeed_and_drifts(params):
    wind = Wind.constant(north=-18.0, east=24.0)  # 30 m/s
    calm = pm.trim(params, 200.0, 3000.0, heading=0.4)
    windy = pm.trim(params, 200.0, 3000.0, heading=0.4, wind=wind)
    assert int(windy.status) == Status.OK
    n = 6000
    a = pm.fly(params, calm.state, calm.command, n_steps=n, save_every=100)
    b = pm.fly(params, windy.state, windy.command, n_steps=n, save_every=100, wind=wind)
    assert int(b.status) == Status.OK
    np.testing.assert_allclose(b.state.airspeed, 200.0, rtol=1e-9)
    np.testing.assert_allclose(b.state.alpha_eff, a.state.alpha_eff, atol=1e-9)
    t = np.asarray(b.time)
    np.testing.assert_allclose(b.state.x - a.state.x, -18.0 * t, atol=1e-5)
    np.testing.assert_allclose(b.state.y - a.state.y, 24.0 * t, atol=1e-5)
    np.testing.assert_allclose(b.state.h, a.state.h, atol=1e-6)


def test_trim_reports_what_the_engine_cannot_do(params):
    r = pm.trim(params, 200.0, 12000.0, gamma=math.radians(20.0))
    assert int(r.status) == Status.CONTROL_LIMIT
    assert float(r.state.power) > 100.0


def test_trim_gradient_matches_finite_differences(params):
    def alpha(v):
        return pm.trim(params, v, 3000.0).state.alpha

    g = jax.grad(alpha)(jnp.asarray(200.0))
    fd = (alpha(jnp.asarray(200.01)) - alpha(jnp.asarray(199.99))) / 0.02
    np.testing.assert_allclose(g, fd, rtol=1e-5)


# --- rollouts, batches, gradients ------------------------------------------------


def test_lags_follow_their_commands(params):
    trim = pm.trim(params, 200.0, 3000.0)
    cmd = trim.command.replace(phi=jnp.asarray(0.6), beta=jnp.asarray(0.05), alpha=trim.command.alpha + 0.02)
    traj = pm.simulate(params, trim.state, cmd, duration=2.0, save_every=10)
    t = np.asarray(traj.time)
    s0 = trim.state
    np.testing.assert_allclose(traj.state.phi, 0.6 + (float(s0.phi) - 0.6) * np.exp(-t / 0.45), atol=1e-9)
    np.testing.assert_allclose(traj.state.beta, 0.05 * (1.0 - np.exp(-t / 0.4)), atol=1e-9)


def test_second_order_bank_response_solves_its_linear_ode(params):
    """With Params.tau_phi_rate the bank and bank rate follow phi' = r, r' = ((phi_c - phi) / tau_phi
    - r) / tau_phi_rate: the solution by the matrix exponential (scipy), from the trim's bank at rest;
    as tau_phi_rate -> 0 the response tends to Eq. (35)'s exponential."""
    from scipy.linalg import expm

    tau, rate, target = 0.45, 0.2, 0.6
    p = params.replace(tau_phi_rate=jnp.asarray(rate))
    trim = pm.trim(p, 200.0, 3000.0)
    assert float(trim.state.phi_rate) == 0.0
    first = pm.trim(params, 200.0, 3000.0)  # the bank response does not change a steady trim
    np.testing.assert_allclose([float(trim.command.alpha), float(trim.state.phi)], [float(first.command.alpha), float(first.state.phi)], rtol=1e-12)
    cmd = trim.command.replace(phi=jnp.asarray(target))
    traj = pm.simulate(p, trim.state, cmd, duration=3.0, save_every=10)
    a = np.array([[0.0, 1.0], [-1.0 / (tau * rate), -1.0 / rate]])
    x0 = np.array([float(trim.state.phi) - target, 0.0])  # about the commanded bank
    want = np.array([expm(a * t) @ x0 for t in np.asarray(traj.time)])
    np.testing.assert_allclose(traj.state.phi, target + want[:, 0], atol=1e-8)
    np.testing.assert_allclose(traj.state.phi_rate, want[:, 1], atol=1e-7)
    # a small bank-rate lag (dt / 2.5, about the shortest RK4 integrates stably; the same compiled
    # rollout): Eq. (35)'s lag, late by about tau_phi_rate
    small = 0.004
    fast = pm.simulate(p.replace(tau_phi_rate=jnp.asarray(small)), trim.state, cmd, duration=3.0, save_every=10)
    t = np.asarray(fast.time)
    lag = target + (float(trim.state.phi) - target) * np.exp(-t / tau)
    assert np.max(np.abs(np.asarray(fast.state.phi) - lag)) < 1.5 * small / tau * abs(target - float(trim.state.phi))
    # tau_phi_rate = 0: Eq. (35)'s lag exactly (to RK4's error), the bank-rate state held; still
    # the same compiled rollout
    exact = pm.simulate(p.replace(tau_phi_rate=jnp.asarray(0.0)), trim.state, cmd, duration=3.0, save_every=10)
    np.testing.assert_allclose(exact.state.phi, lag, atol=1e-9)
    assert np.all(np.asarray(exact.state.phi_rate) == 0.0)
    np.testing.assert_allclose(pm.step_response(t, tau, 0.0), 1.0 - np.exp(-t / tau), rtol=0, atol=0)


def test_bank_rate_state_and_params_must_agree(params):
    trim = pm.trim(params, 200.0, 3000.0)
    assert trim.state.phi_rate is None  # the paper's model has no bank-rate state
    p = params.replace(tau_phi_rate=jnp.asarray(0.2))
    with pytest.raises(ValueError, match="state.phi_rate is None"):
        pm.simulate(p, trim.state, trim.command, duration=1.0)
    with pytest.raises(ValueError, match="state.phi_rate is given"):
        pm.derivatives(params, trim.state.replace(phi_rate=jnp.zeros(())), trim.command)
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="Params.tau_phi_rate must be a positive, finite number .s. or 0"):
            params.replace(tau_phi_rate=jnp.asarray(bad)).check()
    # 0 is the first-order lag itself, in the second-order PyTree: the same rates as without it
    zero = params.replace(tau_phi_rate=jnp.asarray(0.0)).check()
    assert not zero.second_order_bank and not params.second_order_bank and params.replace(tau_phi_rate=jnp.asarray(0.2)).second_order_bank
    cmd = trim.command.replace(phi=trim.command.phi + 0.3)
    first, held = pm.derivatives(params, trim.state, cmd), pm.derivatives(zero, trim.state.replace(phi_rate=jnp.asarray(0.05)), cmd)
    for name in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "power"):
        assert float(getattr(held, name)) == float(getattr(first, name)), name
    assert float(held.phi_rate) == 0.0 and float(first.phi) == pytest.approx((0.3 + float(trim.command.phi) - float(trim.state.phi)) / float(params.tau_phi))
    # the closed loop refuses the same, before compiling anything
    from jaxflight.autopilot import default_gains, fly_point_mass, schedule

    with pytest.raises(ValueError, match="state.phi_rate is None"):
        fly_point_mass(p, default_gains(), trim.state, schedule(1.0, alpha=0.02, speed=200.0))
    # a lag too short for the step: RK4 would blow it up
    with pytest.raises(ValueError, match="Params.tau_phi_rate = 0.002 s is too short for dt = 0.01 s"):
        pm.simulate(params.replace(tau_phi_rate=jnp.asarray(0.002)), pm.trim(p, 200.0, 3000.0).state, trim.command, duration=1.0)
    with pytest.raises(ValueError, match="Params.tau_alpha = 0.001 s is too short"):
        pm.simulate(params.replace(tau_alpha=jnp.asarray(0.001)), trim.state, trim.command, duration=1.0)
    with pytest.raises(ValueError, match="tau_rate must be positive"):
        pm.step_response([1.0], 0.4, -0.1)


def test_vmap_over_winds_commands_states_and_params(params):
    trim = pm.trim(params, 200.0, 3000.0)
    winds = Wind.constant(east=jnp.array([0.0, 10.0, -20.0]))
    commands = jax.tree.map(lambda a: jnp.stack([a, a, a]), trim.command).replace(phi=jnp.array([0.0, 0.3, -0.2]))
    states = jax.tree.map(lambda a: jnp.stack([a, a, a]), trim.state).replace(h=jnp.array([3000.0, 3100.0, 2900.0]))
    taus = jnp.array([0.4, 0.3, 0.6])

    def run(w, c, s, tau):
        return pm.simulate(params.replace(tau_phi=tau), s, c, n_steps=300, wind=w, save_every=300).final

    batched = jax.vmap(run)(winds, commands, states, taus)
    for i in range(3):
        one = run(jax.tree.map(lambda a: a[i], winds), jax.tree.map(lambda a: a[i], commands),
                  jax.tree.map(lambda a: a[i], states), taus[i])  # fmt: skip
        for name in ("x", "y", "h", "psi", "phi"):
            np.testing.assert_allclose(getattr(batched, name)[i], getattr(one, name), rtol=1e-12, atol=1e-9)


def test_rollout_gradient_wrt_tables_and_time_constants(params):
    trim = pm.trim(params, 200.0, 3000.0)
    n = 400
    t = jnp.arange(n) * 0.01
    cmd = pm.Command(
        alpha=trim.command.alpha + 0.03 * jnp.sin(t), beta=0.02 * jnp.sin(2.0 * t), phi=0.5 * jnp.sin(0.8 * t),
        thrust=trim.command.thrust + 0.0 * t,
    )  # fmt: skip

    def loss(cl, cc, taus):
        p = params.replace(cl=params.cl.replace(values=cl), cc=params.cc.replace(values=cc),
                           tau_alpha=taus[0], tau_beta=taus[1], tau_phi=taus[2])  # fmt: skip
        traj = pm.simulate(p, trim.state, cmd, n_steps=n, checkpoint=20)
        return jnp.mean((traj.state.h - 3000.0) ** 2) + jnp.mean(traj.state.y**2) * 1e-2

    args = (params.cl.values, params.cc.values, jnp.array([0.4, 0.4, 0.45]))
    rng = np.random.default_rng(3)
    direction = tuple(jnp.asarray(rng.normal(size=np.shape(a))) for a in args)
    grads = jax.jit(jax.grad(loss, argnums=(0, 1, 2)))(*args)
    along = sum(float(jnp.vdot(g, d)) for g, d in zip(grads, direction))
    f = jax.jit(loss)
    eps = 1e-5
    plus = f(*(a + eps * d for a, d in zip(args, direction)))
    minus = f(*(a - eps * d for a, d in zip(args, direction)))
    np.testing.assert_allclose(along, (plus - minus) / (2 * eps), rtol=1e-6)
    assert all(float(jnp.max(jnp.abs(g))) > 0 for g in grads)
    # the time constants' own gradient, one at a time
    for i in range(3):
        e = jnp.zeros(3).at[i].set(1e-6)
        fd = (f(args[0], args[1], args[2] + e) - f(args[0], args[1], args[2] - e)) / 2e-6
        np.testing.assert_allclose(grads[2][i], fd, rtol=1e-5)


@pytest.mark.parametrize("tables", pm.TABLE_READINGS)
def test_float32_rollout_accuracy(tables):
    params, p32 = (pm.default_params(dtype, tables=tables) for dtype in (jnp.float64, jnp.float32))
    trim = pm.trim(params, 200.0, 3000.0, bank=math.radians(30.0))
    cast = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), tree)  # noqa: E731
    a = pm.simulate(params, trim.state, trim.command, duration=60.0, save_every=100)
    b = pm.simulate(p32, cast(trim.state), cast(trim.command), duration=60.0, save_every=100)
    assert b.state.V.dtype == jnp.float32 and int(b.status) == Status.OK
    # measured (both readings): 0.33 m in position, speed and altitude unchanged (the README's
    # figures); the bounds are about twice that
    dv, dh = (float(jnp.max(jnp.abs(getattr(b.state, k) - getattr(a.state, k)))) for k in ("V", "h"))
    dxy = float(jnp.max(jnp.hypot(b.state.x - a.state.x, b.state.y - a.state.y)))
    print(f"float32 against float64, {tables} axes, 60 s: V {dv:.2e} m/s, h {dh:.2e} m, position {dxy:.3f} m")
    assert dv < 1e-3 and dh < 0.02 and dxy < 0.7


# --- the two models side by side --------------------------------------------------


def test_fly_and_rigid_flight_path_share_fields(params):
    trim = pm.trim(params, 200.0, 3000.0)
    # one step each: the rigid body's rollout and flight path are then the programs of the next test
    point = pm.fly(params, trim.state, trim.command, n_steps=1)
    rigid_params = f16.default_params(jnp.float64)
    rigid_trim = f16.trim(rigid_params, 200.0, 3000.0)
    rigid = f16.flight_path(rigid_params, f16.simulate(rigid_params, rigid_trim.state, rigid_trim.controls, n_steps=1))
    diff = jax.tree.map(jnp.subtract, rigid.state, point.state)
    assert set(diff.__dict__) >= {"V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "thrust"}
    np.testing.assert_allclose(point.state.V, trim.state.V, rtol=1e-12)
    np.testing.assert_allclose(rigid.state.V, 200.0, rtol=1e-9)
    np.testing.assert_allclose(rigid.state.alpha, math.atan2(float(rigid_trim.state.w), float(rigid_trim.state.u)), rtol=1e-9)
    np.testing.assert_allclose(rigid.state.thrust, f16.outputs(rigid_params, rigid_trim.state, rigid_trim.controls).thrust, rtol=1e-9)


def test_rigid_flight_path_bank_angle_in_a_turn():
    """For the rigid body in a coordinated turn, the wind-axes bank angle from
    the Euler angles and the inertial velocity, by separate rotation matrices."""
    p = f16.default_params(jnp.float64)
    trim = f16.trim(p, 200.0, 3000.0, turn_rate=0.1)
    path = f16.flight_path(p, f16.simulate(p, trim.state, trim.controls, n_steps=1))
    s = trim.state
    ned_to_body = rx(float(s.phi)) @ ry(float(s.theta)) @ rz(float(s.psi))
    velocity = ned_to_body.T @ np.array([float(s.u), float(s.v), float(s.w)])
    gamma = math.asin(-velocity[2] / np.linalg.norm(velocity))
    course = math.atan2(velocity[1], velocity[0])
    vb = np.array([float(s.u), float(s.v), float(s.w)])
    alpha, beta = math.atan2(vb[2], vb[0]), math.asin(vb[1] / np.linalg.norm(vb))
    bank = e1_paper(alpha, beta) @ ned_to_body @ (ry(gamma) @ rz(course)).T  # = Rx(phi)
    np.testing.assert_allclose(bank[0], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(path.state.phi[0], math.atan2(bank[1, 2], bank[1, 1]), atol=1e-12)
    # a level coordinated turn: tan(bank) = V omega / g
    np.testing.assert_allclose(math.tan(float(path.state.phi[0])), 200.0 * 0.1 / float(p.g), rtol=2e-3)


# --- bad input ----------------------------------------------------------------------


def test_bad_input_gives_clear_errors(params):
    trim = pm.trim(params, 200.0, 3000.0)
    s, c = trim.state, trim.command
    with pytest.raises(TypeError, match="jaxflight.Wind"):
        pm.derivatives(params, s, c, wind=(0.0, 10.0, 0.0))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        pm.simulate(params, s, c, duration=1.0, wind=Wind.constant(east=jnp.zeros(4)))
    for name in pm.TAU_NAMES:
        for bad in (0.0, -0.4):
            with pytest.raises(ValueError, match=f"Params.{name} must be a positive"):
                pm.simulate(params.replace(**{name: jnp.asarray(bad)}), s, c, duration=1.0)
    with pytest.raises(ValueError, match="Params.cd: values must have shape"):
        pm.derivatives(params.replace(cd=params.cd.replace(values=params.cd.values[:, :5])), s, c)
    with pytest.raises(ValueError, match="below 30 m/s"):
        pm.derivatives(params, s.replace(V=jnp.asarray(0.0)), c)
    with pytest.raises(ValueError, match="state.h is nan"):
        pm.simulate(params, s.replace(h=jnp.asarray(jnp.nan)), c, duration=1.0)
    with pytest.raises(ValueError, match="must be a scalar for one aircraft"):
        pm.derivatives(params, s.replace(V=jnp.ones(3) * 200.0), c)
    with pytest.raises(ValueError, match="either bank"):
        pm.trim(params, 200.0, 3000.0, bank=0.1, turn_rate=0.1)
    with pytest.raises(ValueError, match="airspeed must be within"):
        pm.trim(params, 10.0, 3000.0)
    with pytest.raises(ValueError, match="Mach"):
        pm.trim(params, 400.0, 0.0)
    with pytest.raises(TypeError, match="Command"):
        pm.simulate(params, s, f16.Controls(*(jnp.zeros(()),) * 4), duration=1.0)


def test_python_lists_are_command_arrays(params):
    """A list over the steps is an array (to JAX a list is a PyTree of separate values: it gave a
    raw error from inside the rollout's trace); one that is no array of numbers is refused by name."""
    trim = pm.trim(params, 200.0, 3000.0)
    c = trim.command
    lists = pm.simulate(params, trim.state, c.replace(alpha=[float(c.alpha)], thrust=[float(c.thrust)]))
    held = pm.simulate(params, trim.state, c, n_steps=1)
    for name in ("V", "gamma", "x", "h", "power"):
        np.testing.assert_array_equal(getattr(lists.state, name), getattr(held.state, name))
    with pytest.raises(TypeError, match=r"commands.thrust must be a number or an array over the steps"):
        pm.fly(params, trim.state, c.replace(thrust=["full"]))


def test_near_zero_airspeed_in_a_batch_gives_a_status_not_nan(params):
    trim = pm.trim(params, 200.0, 3000.0)
    states = jax.tree.map(lambda a: jnp.stack([a, a]), trim.state).replace(V=jnp.array([200.0, 1e-3]))

    def run(s):
        return pm.simulate(params, s, trim.command, n_steps=50)

    traj = jax.vmap(run)(states)
    assert [int(v) for v in traj.status] == [Status.OK, Status.LEFT_ENVELOPE]
    assert bool(jnp.all(jnp.isfinite(traj.state.V[0])))
    assert float(traj.status_time[1]) == pytest.approx(0.01)
