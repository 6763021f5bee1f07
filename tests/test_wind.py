"""Winds: shear profile, Dryden turbulence, sums, and both models flying them.

References are computed here from the formulas of the sources (the power law;
MIL-F-8785C's Dryden autocorrelations), never from jaxflight's wind code.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, Wind, f16
from jaxflight import point_mass as pm
from jaxflight.wind import dryden_low_altitude, dryden_medium_high_altitude

FT = 0.3048


def test_shear_profile_against_hand_computation():
    # 12 m/s at 10 m from 240 deg (south-west of west): it blows towards 60 deg
    wind = Wind.shear(12.0, math.radians(240.0), reference_altitude=10.0, exponent=0.2, down=-1.5)
    for h in (10.0, 50.0, 300.0):
        speed = 12.0 * (h / 10.0) ** 0.2
        want = [speed * math.cos(math.radians(60.0)), speed * math.sin(math.radians(60.0)), -1.5]
        got = np.asarray(wind(jnp.asarray(3.0), jnp.array([100.0, -50.0, -h])))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # below the floor (and underground) the wind is the one at 0.1 m
    floor = 12.0 * (0.1 / 10.0) ** 0.2
    got = np.asarray(wind(0.0, jnp.array([0.0, 0.0, 2.0])))
    np.testing.assert_allclose(np.hypot(got[0], got[1]), floor, rtol=1e-12)
    # differentiable at the ground in the exponent and the altitude
    grads = jax.grad(lambda p, d: Wind.shear(12.0, 0.0, exponent=p)(0.0, jnp.array([0.0, 0.0, d]))[0], argnums=(0, 1))(0.2, 0.0)
    assert all(np.isfinite(float(g)) for g in grads)


def test_shear_rejects_a_negative_speed():
    with pytest.raises(ValueError, match="speed"):
        Wind.shear(-1.0, 0.0)


def test_dryden_low_altitude_scales():
    # MIL-F-8785C at 200 ft with W20 = 30 kt, by hand in ft and ft/s
    w20 = 30 * 1852 / 3600
    base = 0.177 + 0.000823 * 200.0
    sigma, length = dryden_low_altitude(200.0 * FT, w20)
    np.testing.assert_allclose(np.asarray(sigma), [0.1 * w20 / base**0.4] * 2 + [0.1 * w20], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(length), [200.0 / base**1.2 * FT] * 2 + [200.0 * FT], rtol=1e-12)
    sigma, length = dryden_medium_high_altitude(2.0)
    np.testing.assert_allclose(np.asarray(length), [1750 * FT] * 3)
    np.testing.assert_allclose(np.asarray(sigma), [2.0] * 3)


SIGMA = np.array([1.0, 2.0, 3.0])  # m/s
LENGTH = np.array([200.0, 100.0, 50.0])  # m
AIRSPEED = 100.0  # m/s
DT = 0.1  # s


def dryden_autocorrelation(tau):
    """MIL-F-8785C's Dryden autocorrelations of u, v, w at lag tau (s), (len(tau), 3)."""
    r = AIRSPEED * np.abs(np.asarray(tau))[:, None] / LENGTH[None, :]
    shape = np.concatenate([np.exp(-r[:, :1]), (1.0 - r[:, 1:] / 2.0) * np.exp(-r[:, 1:])], axis=1)
    return SIGMA**2 * shape


@pytest.fixture(scope="module")
def turbulence():
    """64 independent series of 400 s (heading north: u north, v east, w down)."""
    keys = jax.random.split(jax.random.key(7), 64)
    make = jax.jit(jax.vmap(lambda k: Wind.dryden(k, duration=400.0, airspeed=AIRSPEED, sigma=SIGMA, length=LENGTH, dt=DT)))
    return np.asarray(make(keys).data["series"])


def test_dryden_variance_and_autocorrelation_match_the_model(turbulence):
    # Each series gives one estimate; the 64 are independent, so their spread
    # gives the estimate's standard error. The tolerance is 4 standard errors,
    # and the standard errors are themselves small (a few percent of sigma^2).
    lags = np.array([0, 1, 3, 5, 10, 20])
    series = turbulence  # (64, n, 3)
    n = series.shape[1]
    estimates = np.stack([np.mean(series[:, : n - k] * series[:, k:], axis=1) for k in lags], axis=1)  # (64, lags, 3)
    mean = estimates.mean(axis=0)
    stderr = estimates.std(axis=0, ddof=1) / math.sqrt(series.shape[0])
    want = dryden_autocorrelation(lags * DT)
    assert np.all(stderr < 0.04 * SIGMA**2)
    np.testing.assert_array_less(np.abs(mean - want), 4.0 * stderr + 1e-12)
    # the negative lobe of v and w (lag 2 L / V and beyond) is there
    assert mean[-1, 2] < 0.0


def test_dryden_same_key_same_series_different_keys_differ(turbulence):
    key = jax.random.split(jax.random.key(7), 64)[3]
    make = jax.jit(lambda k: Wind.dryden(k, duration=400.0, airspeed=AIRSPEED, sigma=SIGMA, length=LENGTH, dt=DT).data["series"])
    once, twice = np.asarray(make(key)), np.asarray(make(jax.random.split(jax.random.key(7), 64)[3]))
    np.testing.assert_array_equal(once, twice)
    # the batched series is the same series (up to the round-off of another compilation)
    np.testing.assert_allclose(once, turbulence[3], rtol=1e-12, atol=1e-12)
    assert not np.allclose(turbulence[3], turbulence[4], atol=0.1)


def test_dryden_interpolates_linearly_in_time_and_holds_at_the_end(turbulence):
    heading = math.radians(90.0)  # u east, v south
    w = Wind.dryden(
        jax.random.split(jax.random.key(7), 64)[0], duration=400.0, airspeed=AIRSPEED, sigma=SIGMA, length=LENGTH, dt=DT, heading=heading
    )
    u, v, d = turbulence[0][12] * 0.75 + turbulence[0][13] * 0.25
    got = np.asarray(w(jnp.asarray(1.225), jnp.zeros(3)))
    np.testing.assert_allclose(got, [-v, u, d], atol=1e-12)
    end = turbulence[0][-1]
    np.testing.assert_allclose(np.asarray(w(jnp.asarray(1e4), jnp.zeros(3))), [-end[1], end[0], end[2]], atol=1e-12)


def test_both_models_fly_shear_plus_turbulence():
    key = jax.random.key(1)
    sigma, length = dryden_low_altitude(300.0, 15.0)
    gust = Wind.dryden(key, duration=2.0, airspeed=150.0, sigma=sigma, length=length, dt=0.05)
    wind = Wind.shear(10.0, math.radians(270.0), exponent=1 / 7) + gust
    assert wind.name == "shear + dryden"
    position = np.array([0.0, 0.0, -300.0])
    want = np.array([0.0, 10.0 * 30.0 ** (1 / 7), 0.0]) + np.asarray(gust.data["series"][0])  # from the west: towards east
    np.testing.assert_allclose(np.asarray(wind(jnp.asarray(0.0), jnp.asarray(position))), want, atol=1e-12)

    # trimmed heading north in calm air, then flown 2 s in the westerly (about 16 m/s): drifts east
    p = pm.default_params()
    trim = pm.trim(p, 150.0, 300.0)
    gusty = pm.simulate(p, trim.state, trim.command, duration=2.0, save_every=200, wind=wind)
    assert int(gusty.status) == Status.OK
    assert 2.0 < float(gusty.final.y) < 40.0

    params = f16.default_params()
    trim = f16.trim(params, 150.0, 300.0)
    gusty = f16.simulate(params, trim.state, trim.controls, duration=2.0, save_every=200, wind=wind)
    assert int(gusty.status) == Status.OK
    assert 2.0 < float(gusty.final.y) < 40.0
