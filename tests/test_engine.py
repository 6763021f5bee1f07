"""Tests of jaxflight.engine against independent re-implementations of the
book's TGEAR, PDOT/RTAU and THRUST (Stevens & Lewis, Appendix A, as written in
F16_MODEL_NOTES.md section 4), evaluated in the book's units (lbf, ft)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import engine, f16

FT = 0.3048  # m per ft (exact)
LBF = 0.45359237 * 9.80665  # N per lbf (exact by definition)

_JSON = Path(__file__).resolve().parents[1] / "jaxflight" / "data" / "f16_stevens_lewis_tables.json"
_ENGINE_JSON = json.loads(_JSON.read_text())["engine"]
T_IDLE = np.asarray(_ENGINE_JSON["thrust_idle"]["values"], dtype=float)  # [i_alt][j_mach], lbf
T_MIL = np.asarray(_ENGINE_JSON["thrust_mil"]["values"], dtype=float)
T_MAX = np.asarray(_ENGINE_JSON["thrust_max"]["values"], dtype=float)
TABLE_SCALE = max(np.max(np.abs(t)) for t in (T_IDLE, T_MIL, T_MAX))  # lbf


@pytest.fixture(scope="module")
def params():
    return f16.default_params()


# ------------------------------------------------------------------ TGEAR


def book_tgear(thtl: float) -> float:
    return 64.94 * thtl if thtl <= 0.77 else 217.38 * thtl - 117.38


def test_commanded_power_is_book_tgear():
    rng = np.random.default_rng(0)
    thr = np.concatenate([rng.uniform(0.0, 1.0, 300), [0.0, 0.5, 0.77 - 1e-12, 0.77, 0.77 + 1e-12, 0.9, 1.0]])
    got = np.asarray(engine.commanded_power(jnp.asarray(thr)))
    want = np.array([book_tgear(t) for t in thr])
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-13)
    assert float(engine.commanded_power(jnp.float64(1.0))) == pytest.approx(100.0, abs=1e-12)
    assert float(engine.commanded_power(jnp.float64(0.0))) == 0.0


# The book's TGEAR is not exactly continuous: 64.94 * 0.77 = 50.0038 but
# 217.38 * 0.77 - 117.38 = 50.0026. Powers in (50.0026, 50.0038] have two
# throttles; throttles just below/above 0.77 that command them cannot both
# be recovered by any inverse. Away from that sliver the two functions are
# exact inverses.
GAP_LOW, GAP_HIGH = 217.38 * 0.77 - 117.38, 64.94 * 0.77  # 50.0026, 50.0038


def test_throttle_round_trip():
    thr = np.linspace(0.0, 1.0, 2001)
    thr = thr[np.abs(thr - 0.77) > 1e-4]  # outside the sliver of the TGEAR jump
    back = np.asarray(engine.throttle_for_power(engine.commanded_power(jnp.asarray(thr))))
    np.testing.assert_allclose(back, thr, rtol=0, atol=1e-14)


def test_power_round_trip_outside_threshold_sliver():
    power = np.linspace(0.0, 100.0, 2001)
    power = power[(power <= 50.0) | (power > GAP_HIGH)]
    thr = np.asarray(engine.throttle_for_power(jnp.asarray(power)))
    assert np.all((thr >= 0.0) & (thr <= 1.0 + 1e-15))
    back = np.asarray(engine.commanded_power(jnp.asarray(thr)))
    np.testing.assert_allclose(back, power, rtol=0, atol=1e-12)


def test_power_round_trip_just_above_50_percent():
    """Every power in [0, 100] is commanded by some throttle; the inverse
    should return one: commanded_power(throttle_for_power(p)) == p."""
    power = np.linspace(50.0, GAP_HIGH, 201)[1:]
    back = np.asarray(engine.commanded_power(engine.throttle_for_power(jnp.asarray(power))))
    np.testing.assert_allclose(back, power, rtol=0, atol=1e-12)


# --------------------------------------------------------------- PDOT/RTAU


def book_rtau(dp: float) -> float:
    if dp <= 25.0:
        return 1.0
    if dp >= 50.0:
        return 0.1
    return 1.9 - 0.036 * dp


def book_pdot(p3: float, cpow: float) -> float:
    if cpow >= 50.0:
        if p3 >= 50.0:
            t, p2 = 5.0, cpow
        else:
            p2 = 60.0
            t = book_rtau(p2 - p3)
    else:
        if p3 >= 50.0:
            t, p2 = 5.0, 40.0
        else:
            p2 = cpow
            t = book_rtau(p2 - p3)
    return t * (p2 - p3)


def test_power_rate_matches_book_pdot():
    rng = np.random.default_rng(1)
    pairs = [tuple(p) for p in rng.uniform(0.0, 100.0, (600, 2))]
    # both sides of 50 %, each branch of RTAU, and the branch edges themselves
    pairs += [(p, c) for p in (0.0, 20.0, 49.999, 50.0, 50.001, 80.0, 100.0) for c in (0.0, 25.0, 45.0, 49.999, 50.0, 50.001, 60.0, 100.0)]
    pairs += [(20.0, 45.0), (10.0, 60.0), (0.0, 75.0), (30.0, 55.0), (5.0, 40.0), (40.0, 30.0)]  # dp = 25, 50, 60, 30, 35, -10
    p = np.array([a for a, _ in pairs])
    c = np.array([b for _, b in pairs])
    got = np.asarray(engine.power_rate(jnp.asarray(p), jnp.asarray(c)))
    want = np.array([book_pdot(a, b) for a, b in pairs])
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-12)
    # the sample covers all four branches of PDOT
    lit, want_ab = p >= 50.0, c >= 50.0
    for a in (True, False):
        for b in (True, False):
            assert np.any((lit == a) & (want_ab == b))


def test_power_rate_examples():
    """Hand-computed: 0 -> 100 % heads for 60 % with rtau(60) = 0.1: 6 %/s;
    lit at 70 % aiming at 100 %: 5 * 30 = 150 %/s; lit at 55 %, command 30 %:
    heads for 40 % at 5/s: -75 %/s; 20 -> 45 (dp = 25): 25 %/s."""
    cases = [(0.0, 100.0, 6.0), (70.0, 100.0, 150.0), (55.0, 30.0, -75.0), (20.0, 45.0, 25.0), (30.0, 65.0, 30.0 * (1.9 - 0.036 * 30.0))]
    for p, c, rate in cases:
        assert float(engine.power_rate(jnp.float64(p), jnp.float64(c))) == pytest.approx(rate, rel=1e-14)


# ------------------------------------------------------------------ THRUST


def book_thrust(power: float, alt_ft: float, mach: float, alt_floor: float = 0.01) -> float:
    """AeroBench/book THRUST in lbf. ``alt_floor``: the altitude used below 0
    (the book's 0.01 ft; 0.0 gives the exact sea-level row)."""
    if alt_ft < 0.0:
        alt_ft = alt_floor
    h = 1e-4 * alt_ft
    i = min(math.trunc(h), 4)
    dh = h - i
    rm = 5.0 * mach
    m = min(max(math.trunc(rm), 0), 4)
    dm = rm - m

    def look(t):
        s = t[i, m] * (1.0 - dh) + t[i + 1, m] * dh
        u = t[i, m + 1] * (1.0 - dh) + t[i + 1, m + 1] * dh
        return s + (u - s) * dm

    t_mil = look(T_MIL)
    if power < 50.0:
        t_idle = look(T_IDLE)
        return t_idle + (t_mil - t_idle) * power * 0.02
    t_max = look(T_MAX)
    return t_mil + (t_max - t_mil) * (power - 50.0) * 0.02


_thrust = jax.jit(jax.vmap(engine.thrust, in_axes=(None, 0, 0, 0)))


def _check_thrust(params, power, alt_ft, mach, ref_alt_floor=0.01):
    power, alt_ft, mach = (np.asarray(v, dtype=float) for v in (power, alt_ft, mach))
    got_lbf = np.asarray(_thrust(params.engine, jnp.asarray(power), jnp.asarray(alt_ft * FT), jnp.asarray(mach))) / LBF
    want = np.array([book_thrust(p, h, m, ref_alt_floor) for p, h, m in zip(power, alt_ft, mach)])
    # extrapolation multiplies the table values by up to (1 + |dh|)(1 + |dm|)
    growth = (1.0 + np.maximum(alt_ft - 50000.0, 0.0) / 10000.0) * (1.0 + np.maximum(mach - 1.0, 0.0) / 0.2)
    np.testing.assert_allclose(got_lbf, want, rtol=1e-12, atol=1e-12 * TABLE_SCALE * np.max(growth))


def test_thrust_matches_book_inside_grid(params):
    rng = np.random.default_rng(2)
    n = 400
    power = rng.uniform(0.0, 100.0, n)
    alt_ft = rng.uniform(0.0, 50000.0, n)
    mach = rng.uniform(0.0, 1.0, n)
    # grid nodes, 50 % exactly (afterburner side), and power 0 / 100
    nodes = [(p, h, m) for p in (0.0, 49.9, 50.0, 100.0) for h in (0.0, 10000.0, 30000.0, 50000.0) for m in (0.0, 0.2, 0.6, 1.0)]
    power = np.concatenate([power, [v[0] for v in nodes]])
    alt_ft = np.concatenate([alt_ft, [v[1] for v in nodes]])
    mach = np.concatenate([mach, [v[2] for v in nodes]])
    _check_thrust(params, power, alt_ft, mach)


def test_thrust_extrapolates_beyond_grid(params):
    """Above 50 000 ft and Mach 1 the book extrapolates the last segments linearly."""
    rng = np.random.default_rng(3)
    n = 200
    power = rng.uniform(0.0, 100.0, n)
    alt_ft = np.concatenate([rng.uniform(50000.0, 65000.0, n // 2), rng.uniform(0.0, 50000.0, n // 2)])
    mach = np.concatenate([rng.uniform(0.0, 1.4, n // 2), rng.uniform(1.0, 1.4, n // 2)])
    _check_thrust(params, power, alt_ft, mach)


def test_thrust_below_sea_level_uses_sea_level_row(params):
    rng = np.random.default_rng(4)
    n = 100
    power = rng.uniform(0.0, 100.0, n)
    alt_ft = -rng.uniform(1e-3, 3000.0, n)
    mach = rng.uniform(0.0, 1.2, n)
    _check_thrust(params, power, alt_ft, mach, ref_alt_floor=0.0)
    # The book substitutes 0.01 ft, not 0: the difference is the altitude slope
    # over 0.01 ft, at most max|row 1 - row 0| / 10000 ft * 0.01 ft (times 2 for
    # the power blend): ~1e-3 lbf on ~1e4 lbf.
    got_lbf = np.asarray(_thrust(params.engine, jnp.asarray(power), jnp.asarray(alt_ft * FT), jnp.asarray(mach))) / LBF
    book = np.array([book_thrust(p, h, m) for p, h, m in zip(power, alt_ft, mach)])
    slope = max(np.max(np.abs(t[1] - t[0])) for t in (T_IDLE, T_MIL, T_MAX)) / 10000.0
    assert np.all(np.abs(got_lbf - book) <= 2.0 * slope * 0.01 * (1 + np.maximum(mach - 1.0, 0.0) / 0.2))


def test_thrust_power_gradient(params):
    """d(thrust)/d(power) = 0.02 (T_mil - T_idle) below 50 %, 0.02 (T_max - T_mil) above."""
    g = jax.jit(jax.grad(engine.thrust, argnums=1))
    # at exactly 50 % the book takes the afterburner branch (``pow < 50`` is dry)
    for p, h_ft, m in [(20.0, 12000.0, 0.45), (75.0, 33000.0, 0.85), (0.0, 0.0, 0.0), (99.0, 52000.0, 1.1), (50.0, 20000.0, 0.7)]:
        got = float(g(params.engine, jnp.float64(p), jnp.float64(h_ft * FT), jnp.float64(m))) / LBF
        lo, hi = (0.0, 49.0) if p < 50 else (50.0, 100.0)
        want = (book_thrust(hi, h_ft, m) - book_thrust(lo, h_ft, m)) / (hi - lo)  # linear in power on each side
        np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize(
    "power0, throttle, settle, rate",
    [
        (20.0, 30.0 / 64.94, 30.0, 1.0),  # dry, |error| < 25 %: the book's 1/tau is 1 /s
        (60.0, 1.0, 100.0, 5.0),  # lit, full afterburner: 1/tau is 5 /s
    ],
)
def test_power_history_is_the_lags_exponential(power0, throttle, settle, rate):
    """Where the lag's time constant is constant, the power is an exponential: independent of
    the RK4 that tabulates it."""
    history = np.asarray(engine.power_history(jnp.asarray(power0, jnp.float64), throttle, 3.0, 1e-3))
    t = np.arange(history.size) * 1e-3
    np.testing.assert_allclose(history, settle + (power0 - settle) * np.exp(-rate * t), rtol=0, atol=1e-9)


def test_power_history_from_a_trim_lights_the_afterburner():
    history = np.asarray(engine.power_history(jnp.asarray(13.6, jnp.float64), 1.0, 12.0, 1e-3))
    assert history[0] == 13.6 and np.all(np.diff(history) >= 0)
    lit = np.argmax(history >= engine.AFTERBURNER_POWER) * 1e-3
    assert 1.0 < lit < 4.0 and abs(history[-1] - 100.0) < 1e-6
