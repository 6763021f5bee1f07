"""Trim of the rigid-body F-16 against the reference trims and physics."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, Wind, f16, units

TRIMS = json.loads((Path(__file__).parent / "data" / "f16_trim_reference.json").read_text())["trims"]


@pytest.fixture(scope="module")
def params():
    return f16.default_params()


@pytest.mark.parametrize("case", TRIMS, ids=[c["name"] for c in TRIMS])
def test_matches_reference_trims(params, case):
    assert case["xcg"] == 0.35
    result = f16.trim(params, case["airspeed_ft_s"] * units.FT, case["altitude_ft"] * units.FT, gamma=case["flight_path_angle_rad"])
    assert int(result.status) == Status.OK
    air = f16.air_data(params, result.state)
    checks = {
        "alpha_rad": float(air.alpha),
        "theta_rad": float(result.state.theta),
        "elevator_deg": math.degrees(float(result.controls.elevator)),
        "throttle": float(result.controls.throttle),
        "power_percent": float(result.state.power),
    }
    for key, value in checks.items():
        assert value == pytest.approx(case[key], rel=1e-6), key
    assert float(jnp.max(jnp.abs(result.residual))) < 1e-10


def test_converges_from_cold_start_over_the_envelope(params):
    speeds, heights = np.meshgrid(np.linspace(120.0, 300.0, 7), np.linspace(0.0, 12000.0, 7))
    results = jax.vmap(lambda v, h: f16.trim(params, v, h))(jnp.asarray(speeds.ravel()), jnp.asarray(heights.ravel()))
    assert np.all(np.asarray(results.status) == Status.OK), np.asarray(results.status)
    assert float(jnp.max(jnp.abs(results.residual))) < 1e-10
    assert int(jnp.max(results.iterations)) <= 10


def test_trimmed_derivatives_vanish_independently(params):
    """Re-evaluate the derivative at the trim: all accelerations zero, the
    climb rate V sin(gamma), the turn rate psi' as asked (independent of the
    solver's own residual)."""
    gamma, omega = 0.05, math.radians(4.0)
    result = f16.trim(params, 210.0, 4000.0, gamma=gamma, turn_rate=omega)
    assert int(result.status) == Status.OK
    d = f16.derivatives(params, result.state, result.controls)
    for name in ("u", "v", "w", "p", "q", "r", "phi", "theta", "power"):
        assert abs(float(getattr(d, name))) < 1e-9, name
    assert float(d.psi) == pytest.approx(omega, rel=1e-10)
    assert float(d.h) == pytest.approx(210.0 * math.sin(gamma), rel=1e-10)
    air = f16.air_data(params, result.state)
    assert abs(float(air.beta)) < 1e-12  # coordinated: no sideslip
    assert float(air.airspeed) == pytest.approx(210.0, rel=1e-12)


def test_level_turn_bank_angle(params):
    """In a level coordinated turn the bank angle satisfies, to first order,
    tan(phi) = omega V / g; thrust and side force tilt it slightly (< 1 %)."""
    omega, speed = math.radians(6.0), 200.0
    result = f16.trim(params, speed, 3000.0, turn_rate=omega)
    expected = math.atan(omega * speed / float(params.g))
    assert float(result.state.phi) == pytest.approx(expected, rel=1e-2)


def test_trim_is_differentiable_in_the_flight_condition(params):
    def theta(v, h):
        return f16.trim(params, v, h).state.theta

    grad = jax.grad(theta, argnums=(0, 1))(200.0, 3000.0)
    eps_v, eps_h = 1e-3, 1e-1
    fd_v = (theta(200.0 + eps_v, 3000.0) - theta(200.0 - eps_v, 3000.0)) / (2 * eps_v)
    fd_h = (theta(200.0, 3000.0 + eps_h) - theta(200.0, 3000.0 - eps_h)) / (2 * eps_h)
    assert float(grad[0]) == pytest.approx(float(fd_v), rel=1e-6)
    assert float(grad[1]) == pytest.approx(float(fd_h), rel=1e-5)
    assert float(grad[0]) < 0  # faster flight needs less pitch


def test_trim_in_wind_is_relative_to_the_air(params):
    wind = Wind.constant(north=-15.0, east=20.0, down=0.0)
    calm = f16.trim(params, 200.0, 3000.0)
    windy = f16.trim(params, 200.0, 3000.0, wind=wind)
    air = f16.air_data(params, windy.state, wind)
    assert float(air.airspeed) == pytest.approx(200.0, rel=1e-12)
    assert float(air.alpha) == pytest.approx(float(calm.state.theta), rel=1e-12)
    np.testing.assert_allclose(float(windy.controls.throttle), float(calm.controls.throttle), rtol=1e-12)
    out = f16.outputs(params, windy.state, windy.controls, wind)
    np.testing.assert_allclose(np.asarray(out.ground_velocity)[:2], [200.0 - 15.0, 20.0], rtol=1e-12)


def test_a_level_trims_drag_balances_its_thrust(params):
    """``Outputs.drag``, the aerodynamic force along -x of the air-relative wind axes: in steady
    level flight the forces along the velocity balance, D = T cos(alpha) cos(beta) (thrust along
    body x), in calm air and, relative to the air, in a constant wind."""
    for wind in (None, Wind.constant(north=-15.0, east=20.0, down=0.0)):
        trim = f16.trim(params, 200.0, 3000.0, wind=wind)
        out = f16.outputs(params, trim.state, trim.controls, wind)
        want = float(out.thrust) * np.cos(float(out.alpha)) * np.cos(float(out.beta))
        assert float(out.drag) == pytest.approx(want, rel=1e-8)
        assert 5e3 < float(out.drag) < 5e4  # an F-16's drag at 200 m/s, not a lift or side force


def test_unflyable_condition_reports_control_limit(params):
    result = f16.trim(params, 120.0, 15000.0)  # would need throttle ~1.9
    assert int(result.status) == Status.CONTROL_LIMIT
    assert float(result.controls.throttle) > 1.0


def test_not_converged_is_reported(params):
    result = f16.trim(params, 200.0, 3000.0, max_iter=1)
    assert int(result.status) == Status.NOT_CONVERGED


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"airspeed": 10.0, "altitude": 3000.0}, "airspeed must be within"),
        ({"airspeed": 200.0, "altitude": -5.0}, "altitude must be within"),
        ({"airspeed": 200.0, "altitude": 20000.0}, "thrust tables end"),
        ({"airspeed": 500.0, "altitude": 11000.0}, "Mach"),
        ({"airspeed": float("nan"), "altitude": 3000.0}, "airspeed must be finite"),
        ({"airspeed": 200.0, "altitude": 3000.0, "gamma": 1.2}, "gamma must be within"),
        ({"airspeed": 200.0, "altitude": 3000.0, "turn_rate": 2.0}, "turn_rate must be within"),
    ],
)
def test_outside_the_envelope_raises(params, kwargs, match):
    with pytest.raises(ValueError, match=match):
        f16.trim(params, **kwargs)


def test_batched_input_without_vmap_raises(params):
    with pytest.raises(ValueError, match="vmap"):
        f16.trim(params, jnp.asarray([150.0, 200.0]), 3000.0)
