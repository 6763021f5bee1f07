"""Tests of jaxflight.atmosphere against published tables and independent formulas."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import atmosphere

# ---------------------------------------------------------------- ISA 1976
#
# U.S. Standard Atmosphere, 1976 (NOAA-S/T 76-1562), Table I, rows by GEOMETRIC
# altitude Z (m): T (K), p (Pa), rho (kg/m^3), as printed (T to 3 decimals,
# p and rho to 5 significant figures).
#
# Tolerance: one unit in the last printed digit. The table is rounded from the
# standard's own intermediate computation, and its last digit can differ by
# one from a fresh float64 evaluation of the same formulas (at 15 km the
# formulas give 12 111.8 Pa, the table prints 1.2111E+04; at 11 km 22 699.96 Pa,
# printed 2.2700E+04 in some transcriptions and 2.2699E+04 in others), so half
# a unit would be stricter than the table itself supports.
ISA_TABLE = [
    # Z (m)   T (K)    p (Pa)     rho (kg/m^3)
    (0.0, 288.150, 1.01325e5, 1.2250),
    (1000.0, 281.651, 8.9876e4, 1.1117),
    (3000.0, 268.659, 7.0121e4, 9.0925e-1),
    (5000.0, 255.676, 5.4048e4, 7.3643e-1),
    (10000.0, 223.252, 2.6500e4, 4.1351e-1),
    (11000.0, 216.774, 2.2700e4, 3.6480e-1),
    (15000.0, 216.650, 1.2111e4, 1.9476e-1),
    (20000.0, 216.650, 5.5293e3, 8.8910e-2),
]
# Speed of sound, same table (m/s, 3 decimals).
ISA_SOUND = [(0.0, 340.294), (11000.0, 295.154), (20000.0, 295.069)]


def _unit_of_last_digit(value: float, significant: int) -> float:
    return 10.0 ** (math.floor(math.log10(abs(value))) - significant + 1)


@pytest.mark.parametrize("z, t, p, rho", ISA_TABLE, ids=[f"{int(r[0])}m" for r in ISA_TABLE])
def test_isa1976_matches_published_table(z, t, p, rho):
    s = atmosphere.isa1976(jnp.float64(z))
    assert abs(float(s.temperature) - t) <= 1e-3
    assert abs(float(s.pressure) - p) <= _unit_of_last_digit(p, 5)
    assert abs(float(s.density) - rho) <= _unit_of_last_digit(rho, 5)


@pytest.mark.parametrize("z, a", ISA_SOUND)
def test_isa1976_speed_of_sound_matches_published_table(z, a):
    assert abs(float(atmosphere.isa1976(jnp.float64(z)).speed_of_sound) - a) <= 1e-3


# The standard's defining constants (written here, not read from jaxflight).
R_STAR = 8.31432  # J/(mol K), the 1976 standard's gas constant
M0 = 0.0289644  # kg/mol, sea-level mean molar mass
R_AIR = R_STAR / M0  # 287.0531 J/(kg K)
G0 = 9.80665
R0 = 6356766.0  # m, effective earth radius of the geopotential conversion
T0, P0, LAPSE = 288.15, 101325.0, -0.0065


def _isa_reference(z: np.ndarray):
    """The 1976 standard's two lowest layers in numpy (geometric z, m)."""
    z = np.asarray(z, dtype=float)
    h = R0 * z / (R0 + z)
    t11 = T0 + LAPSE * 11000.0
    p11 = P0 * (t11 / T0) ** (-G0 / (LAPSE * R_AIR))
    tropo = h < 11000.0
    t = np.where(tropo, T0 + LAPSE * h, t11)
    p = np.where(
        tropo,
        P0 * (np.where(tropo, T0 + LAPSE * h, T0) / T0) ** (-G0 / (LAPSE * R_AIR)),
        p11 * np.exp(-G0 * (h - 11000.0) / (R_AIR * t11)),
    )
    return t, p, p / (R_AIR * t), np.sqrt(1.4 * R_AIR * t)


def test_isa1976_matches_standard_formulas_densely():
    """Beyond the table's 5 digits: the defining formulas at float64 round-off."""
    z = np.linspace(0.0, 20000.0, 401)
    s = atmosphere.isa1976(jnp.asarray(z))
    for got, want in zip((s.temperature, s.pressure, s.density, s.speed_of_sound), _isa_reference(z)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-12)


def test_isa1976_continues_isothermal_above_20km():
    """Documented: above the standard's second layer (geopotential 20 km) the
    isothermal layer is continued; values and gradients stay finite (no NaN
    from the troposphere branch, whose temperature would go negative near 44 km
    geopotential)."""
    z = np.array([21000.0, 30000.0, 50000.0, 80000.0])
    s = atmosphere.isa1976(jnp.asarray(z))
    for got, want in zip((s.temperature, s.pressure, s.density, s.speed_of_sound), _isa_reference(z)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-12)
    for field in ("density", "pressure"):
        g = jax.vmap(jax.grad(lambda h: getattr(atmosphere.isa1976(h), field)))(jnp.asarray(z))
        assert np.all(np.isfinite(np.asarray(g))) and np.all(np.asarray(g) < 0.0), field


def test_isa1976_ideal_gas_law():
    """p = rho R T with R = R*/M0 of the 1976 standard (287.0531 J/(kg K)).

    Note: 287.05287 J/(kg K) is ICAO's value (M0 = 28.964420 kg/kmol); it
    differs from the U.S. 1976 R*/M0 by 7e-7 relative, which the 5-digit table
    cannot tell apart.
    """
    z = jnp.asarray(np.linspace(0.0, 20000.0, 41))
    s = atmosphere.isa1976(z)
    np.testing.assert_allclose(np.asarray(s.pressure), np.asarray(s.density * R_AIR * s.temperature), rtol=1e-13)


def test_isa1976_continuous_at_tropopause():
    """T and p are continuous at geopotential 11 km (geometric 11 019.06 m)."""
    z11 = R0 * 11000.0 / (R0 - 11000.0)
    below, above = atmosphere.isa1976(jnp.float64(z11 - 1e-6)), atmosphere.isa1976(jnp.float64(z11 + 1e-6))
    assert abs(float(below.temperature) - 216.65) < 1e-8
    assert abs(float(above.temperature) - 216.65) < 1e-12
    # dp/dz ~ -3.6 Pa/m: over 2 um the pressure moves by < 1e-5 Pa
    assert abs(float(below.pressure) - float(above.pressure)) < 1e-5
    assert abs(float(below.density) - float(above.density)) < 1e-9


# ------------------------------------------------------- Stevens & Lewis
#
# The book's ADC in its own units (ft, slug/ft^3, deg R), converted with exact
# factors: 0.3048 m/ft; 1 lbf = 0.45359237 kg * 9.80665 m/s^2, so
# 1 slug = lbf s^2/ft = 14.593902937... kg; 5/9 K per deg R.
FT = 0.3048
SLUG = 0.45359237 * 9.80665 / FT  # kg
LBF_PER_FT2 = 0.45359237 * 9.80665 / FT**2  # Pa


def _book_adc(h_ft: float):
    """(rho slug/ft^3, T deg R, a ft/s, p lbf/ft^2) as the book computes them."""
    tfac = 1.0 - 0.703e-5 * h_ft
    t = 390.0 if h_ft >= 35000.0 else 519.0 * tfac
    rho = 2.377e-3 * tfac**4.14
    a = math.sqrt(1.4 * 1716.3 * t)
    return rho, t, a, rho * 1716.3 * t


BOOK_ALTITUDES_FT = [0.0, 1000.0, 10000.0, 25000.0, 34999.0, 35000.0, 35001.0, 40000.0, 50000.0, 65000.0]


@pytest.mark.parametrize("h_ft", BOOK_ALTITUDES_FT)
def test_stevens_lewis_matches_book_formulas(h_ft):
    rho, t, a, p = _book_adc(h_ft)
    s = atmosphere.stevens_lewis(jnp.float64(h_ft * FT))
    np.testing.assert_allclose(float(s.density), rho * SLUG / FT**3, rtol=1e-12)
    np.testing.assert_allclose(float(s.temperature), t * 5.0 / 9.0, rtol=1e-12)
    np.testing.assert_allclose(float(s.speed_of_sound), a * FT, rtol=1e-12)
    np.testing.assert_allclose(float(s.pressure), p * LBF_PER_FT2, rtol=1e-12)


def test_stevens_lewis_tropopause_switch():
    """T switches to 390 R at 35 000 ft (book: ``if alt >= 35000``)."""
    below = atmosphere.stevens_lewis(jnp.float64(34999.9 * FT))
    at = atmosphere.stevens_lewis(jnp.float64(35000.0 * FT))
    np.testing.assert_allclose(float(at.temperature), 390.0 * 5 / 9, rtol=1e-14)
    np.testing.assert_allclose(float(below.temperature), 519.0 * (1 - 0.703e-5 * 34999.9) * 5 / 9, rtol=1e-12)


# -------------------------------------------------------------- by name


def test_evaluate_picks_model_by_name():
    h = 9000.0  # m, where the two models differ clearly
    sl = atmosphere.evaluate("stevens_lewis", jnp.float64(h))
    isa = atmosphere.evaluate("isa1976", jnp.float64(h))
    rho_b, t_b, a_b, _ = _book_adc(h / FT)
    np.testing.assert_allclose(float(sl.density), rho_b * SLUG / FT**3, rtol=1e-12)
    np.testing.assert_allclose(float(sl.temperature), t_b * 5 / 9, rtol=1e-12)
    t_i, p_i, rho_i, a_i = _isa_reference(np.float64(h))
    np.testing.assert_allclose(float(isa.density), rho_i, rtol=1e-12)
    np.testing.assert_allclose(float(isa.temperature), t_i, rtol=1e-12)
    assert abs(float(sl.temperature) - float(isa.temperature)) > 0.1  # the choice matters here


def test_evaluate_unknown_name_lists_choices():
    with pytest.raises(ValueError, match=r"(?s)unknown atmosphere.*'standard'.*stevens_lewis.*isa1976"):
        atmosphere.evaluate("standard", jnp.float64(0.0))
    with pytest.raises(ValueError, match="stevens_lewis"):
        atmosphere.check_model("ISA1976")  # names are case-sensitive
    assert atmosphere.check_model("isa1976") == "isa1976"


# ---------------------------------------------------- gradients and vmap


@pytest.mark.parametrize("model", ["isa1976", "stevens_lewis"])
@pytest.mark.parametrize("h", [0.0, 3000.0, 10000.0, 10500.0, 12000.0, 15000.0, 19000.0])
def test_density_gradient_matches_finite_differences(model, h):
    """Central differences with a 0.5 m step: the truncation error is
    ~(step/H)^2/6 ~ 1e-9 relative for scale heights H of 6-9 km, round-off
    ~eps rho / step ~ 1e-16 relative, so 1e-7 has a wide margin for both; the
    points are > 500 m from the ISA tropopause kink and, for the book's model,
    where the density formula is smooth (it has no kink at 35 000 ft)."""
    rho = lambda z: atmosphere.evaluate(model, z).density  # noqa: E731
    g = float(jax.grad(rho)(jnp.float64(h)))
    step = 0.5
    fd = (float(rho(jnp.float64(h + step))) - float(rho(jnp.float64(h - step)))) / (2 * step)
    assert np.isfinite(g) and g < 0.0
    np.testing.assert_allclose(g, fd, rtol=1e-7)


def test_stevens_lewis_density_gradient_analytic():
    """d(rho)/dh = rho0 4.14 tfac^3.14 (-0.703e-5) per ft, in SI."""
    for h_ft in (0.0, 20000.0, 35000.0, 45000.0):
        g = float(jax.grad(lambda z: atmosphere.stevens_lewis(z).density)(jnp.float64(h_ft * FT)))
        tfac = 1.0 - 0.703e-5 * h_ft
        want = 2.377e-3 * 4.14 * tfac**3.14 * (-0.703e-5) * SLUG / FT**3 / FT
        np.testing.assert_allclose(g, want, rtol=1e-12)


@pytest.mark.parametrize("model", ["isa1976", "stevens_lewis"])
def test_gradients_finite_everywhere_in_range(model):
    """No NaN from an unselected branch of a ``where`` (e.g. at the layer
    boundary or in the isothermal layer)."""
    z11 = R0 * 11000.0 / (R0 - 11000.0)
    hs = jnp.asarray([0.0, 1.0, z11, 35000.0 * FT, 15000.0, 20000.0])
    for field in ("density", "temperature", "pressure", "speed_of_sound"):
        g = jax.vmap(jax.grad(lambda z: getattr(atmosphere.evaluate(model, z), field)))(hs)
        assert np.all(np.isfinite(np.asarray(g))), field


def test_vmap_matches_references():
    hs = np.linspace(0.0, 20000.0, 23)
    isa = jax.vmap(atmosphere.isa1976)(jnp.asarray(hs))
    for got, want in zip((isa.temperature, isa.pressure, isa.density, isa.speed_of_sound), _isa_reference(hs)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-12)
    sl = jax.vmap(lambda z: atmosphere.evaluate("stevens_lewis", z))(jnp.asarray(hs))
    book = np.array([_book_adc(h / FT) for h in hs])
    np.testing.assert_allclose(np.asarray(sl.density), book[:, 0] * SLUG / FT**3, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(sl.temperature), book[:, 1] * 5 / 9, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(sl.speed_of_sound), book[:, 2] * FT, rtol=1e-12)


def test_float32_preserved():
    for model in atmosphere.MODELS:
        s = atmosphere.evaluate(model, jnp.float32(3000.0))
        for field in ("density", "temperature", "pressure", "speed_of_sound"):
            assert getattr(s, field).dtype == jnp.float32, (model, field)
