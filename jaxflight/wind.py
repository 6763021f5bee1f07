"""Wind: the air's velocity relative to the ground, in the inertial frame.

A :class:`Wind` is a PyTree: its array ``data`` is what ``vmap`` and ``grad``
see, its function ``fn`` is static. Evaluated at time ``t`` (s) and position
``(north, east, down)`` (m) it returns the wind velocity (north, east, down)
in m/s. Both models take the inertial velocity as state; the aerodynamics use
the velocity relative to the air, which is the inertial velocity minus the
wind. A wind that varies in time or space needs nothing else.

Three kinds are built in, and winds add (``mean + turbulence``):

* :meth:`Wind.constant`: uniform and steady.
* :meth:`Wind.shear`: a power-law boundary-layer profile, the speed growing
  with altitude as ``(h / h_ref) ** exponent``.
* :meth:`Wind.dryden`: Dryden turbulence (MIL-F-8785C, section 3.7.2.2),
  generated from an explicit ``jax.random`` key as a time series on a grid
  and interpolated linearly in time; :func:`dryden_low_altitude` and
  :func:`dryden_medium_high_altitude` give the specification's intensities
  and scale lengths.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jnp
from jax import lax

from jaxflight import units
from jaxflight._pytree import pytree_dataclass, static

WindFn = Callable[[Any, jnp.ndarray, jnp.ndarray], jnp.ndarray]


def _constant(data: jnp.ndarray, t: jnp.ndarray, position: jnp.ndarray) -> jnp.ndarray:
    del t, position
    return data


SHEAR_FLOOR = 0.1
"""Altitude (m) below which a shear profile holds the wind it has at this
height: the power law's derivative with respect to altitude is infinite at
the ground (and its value zero below it)."""

DRYDEN_MEDIUM_HIGH_ALTITUDE_LENGTH = 1750.0 * units.FT
"""Scale length (m) of all three Dryden components above 2,000 ft (609.6 m),
MIL-F-8785C 3.7.2.3: 1,750 ft."""


def _shear(data, t, position):
    del t
    # the profile's altitude, floored (SHEAR_FLOOR): ground and below hold its value
    height = jnp.maximum(-position[2], SHEAR_FLOOR)
    factor = jnp.power(height / data["reference_altitude"], data["exponent"])
    return jnp.stack([data["north"] * factor, data["east"] * factor, data["down"]])


def _series(data, t, position):
    """Linear interpolation in time of a (n, 3) series on the grid k * dt; held beyond its ends."""
    del position
    series = data["series"]
    n = series.shape[0]
    where = t / data["dt"]
    k = jnp.clip(jnp.floor(where), 0, n - 2)
    frac = jnp.clip(where - k, 0.0, 1.0)
    k = k.astype(jnp.int32)
    return series[k] * (1.0 - frac) + series[k + 1] * frac


def _as_float(value) -> jnp.ndarray:
    """``value`` as an array: floating arrays keep their dtype, numbers get JAX's default float."""
    arr = jnp.asarray(value)
    return arr if jnp.issubdtype(arr.dtype, jnp.floating) else arr.astype(jnp.result_type(float))


@dataclasses.dataclass(frozen=True)
class _Sum:
    """The static function of a sum of winds: the sum of its parts' functions."""

    fns: tuple

    def __call__(self, data, t, position):
        total = self.fns[0](data[0], t, position)
        for fn, part in zip(self.fns[1:], data[1:]):
            total = total + fn(part, t, position)
        return total


@pytree_dataclass
class Wind:
    """An inertial wind field.

    Attributes:
        data: PyTree of arrays the wind function reads (e.g. the constant
            wind vector); batched along a leading axis for sweeps.
        fn: static function ``fn(data, t, position) -> (3,)`` giving the wind
            (north, east, down) in m/s at time ``t`` (s) and inertial
            position ``(north, east, down)`` (m).
        name: a label for messages.
    """

    data: Any
    fn: WindFn = static()
    name: str = static(default="wind")

    def __call__(self, t: jnp.ndarray, position: jnp.ndarray) -> jnp.ndarray:
        """Wind velocity (north, east, down), m/s, at ``t`` (s) and ``position`` (m, NED)."""
        return self.fn(self.data, t, position)

    @classmethod
    def constant(cls, north: float = 0.0, east: float = 0.0, down: float = 0.0) -> "Wind":
        """A uniform, steady wind with the given velocity components (m/s).

        ``north`` is the velocity *towards* north: a wind from the west at
        10 m/s is ``Wind.constant(east=10.0)``. Arrays of equal shape give a
        batch of winds to ``vmap`` over (leading axis).
        """
        n, e, d = jnp.broadcast_arrays(*(jnp.asarray(c, dtype=jnp.result_type(float)) for c in (north, east, down)))
        return cls(data=jnp.stack([n, e, d], axis=-1), fn=_constant, name="constant")

    @classmethod
    def shear(
        cls,
        speed,
        direction_from,
        *,
        reference_altitude=10.0,
        exponent=1.0 / 7.0,
        down=0.0,
    ) -> "Wind":
        """A horizontal wind growing with altitude by a power law (wind shear).

        At altitude ``h`` (m) the horizontal wind is
        ``speed * (h / reference_altitude) ** exponent``, blowing *from* the
        azimuth ``direction_from``; the vertical component ``down`` is
        uniform. Below :data:`SHEAR_FLOOR` the wind is the one at that height.
        ``exponent=1/7`` is the classic neutral-atmosphere profile over open
        country; 0 gives a constant wind.

        Args:
            speed: horizontal wind speed (m/s) at ``reference_altitude``; >= 0.
            direction_from: azimuth the wind blows from (rad, clockwise from
                north; meteorological convention: pi/2 is a wind from the east,
                blowing towards the west).
            reference_altitude: altitude (m) at which the speed is ``speed``; > 0.
            exponent: the power-law exponent (dimensionless), >= 0.
            down: vertical wind (m/s), positive downwards (a downdraft).

        Arrays of equal shape give a batch of winds (leading axis) to ``vmap``.
        """
        from jaxflight._validate import check_range

        check_range("Wind.shear speed", speed, 0.0, math.inf, "m/s")
        check_range("Wind.shear reference_altitude", reference_altitude, 1e-3, math.inf, "m")
        check_range("Wind.shear exponent", exponent, 0.0, 10.0, "(dimensionless)")
        speed, direction_from, reference_altitude, exponent, down = jnp.broadcast_arrays(
            *(_as_float(v) for v in (speed, direction_from, reference_altitude, exponent, down))
        )
        data = {
            # the wind blows towards direction_from + pi
            "north": -speed * jnp.cos(direction_from),
            "east": -speed * jnp.sin(direction_from),
            "down": down,
            "reference_altitude": reference_altitude,
            "exponent": exponent,
        }
        return cls(data=data, fn=_shear, name="shear")

    @classmethod
    def dryden(
        cls,
        key: jax.Array,
        *,
        duration: float,
        airspeed,
        sigma,
        length,
        dt: float = 0.05,
        heading=0.0,
    ) -> "Wind":
        """Dryden turbulence: a reproducible random gust time series.

        The three components (u along ``heading``, v to its right, w down)
        are independent stationary Gaussian processes with the Dryden
        spectra of MIL-F-8785C (3.7.2.2), as met flying at ``airspeed``
        through frozen turbulence (Taylor's hypothesis), over time lag tau:

            R_u(tau) = sigma_u^2 exp(-V |tau| / L_u)
            R_v(tau) = sigma_v^2 (1 - V |tau| / (2 L_v)) exp(-V |tau| / L_v)   (w alike)

        i.e. one-sided PSDs over circular frequency omega (rad/s)
        ``sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)`` and
        ``sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2``.
        Each component is generated on the grid ``k * dt`` by the exact
        discretisation of its shaping filter (a first-order and a
        second-order Gauss-Markov process started in their stationary
        distribution, ``lax.scan``), so the grid values have exactly these
        autocorrelations; between grid points the wind is interpolated
        linearly in time, and it is held beyond ``duration``.

        Args:
            key: a ``jax.random`` key; the same key gives the same series.
                ``vmap`` over a batch of keys gives a batch of winds.
            duration: the time (s) the series covers (a Python float; the
                grid has ``ceil(duration / dt) + 1`` points).
            airspeed: the flight speed V (m/s) through the frozen turbulence, > 0.
            sigma: (sigma_u, sigma_v, sigma_w) intensities (m/s), >= 0.
            length: (L_u, L_v, L_w) scale lengths (m), > 0.
            dt: the grid step (s), a Python float; a few per L / V.
            heading: azimuth (rad, clockwise from north) of the u component
                (the aircraft's course).

        Returns:
            A :class:`Wind` whose data hold the (n, 3) NED series and its step.
        """
        from jaxflight._validate import check_range

        duration, dt = float(duration), float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"Wind.dryden dt must be a positive number of seconds, got {dt!r}")
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"Wind.dryden duration must be a positive number of seconds, got {duration!r}")
        check_range("Wind.dryden airspeed", airspeed, 1e-3, math.inf, "m/s")
        check_range("Wind.dryden sigma", sigma, 0.0, math.inf, "m/s")
        check_range("Wind.dryden length", length, 1e-3, math.inf, "m")
        sigma, length = _as_float(sigma), _as_float(length)
        if sigma.shape != (3,) or length.shape != (3,):
            raise ValueError(
                f"Wind.dryden sigma and length must be (u, v, w) triples of shape (3,), got {sigma.shape} and {length.shape}; "
                "batch winds with jax.vmap"
            )
        dtype = jnp.result_type(sigma, length)
        n = math.ceil(duration / dt - 1e-9) + 1
        s = jnp.asarray(airspeed, dtype) * dt / length  # beta dt of each component, dimensionless
        noise = jax.random.normal(key, (n, 5), dtype)  # u, then two states each for v and w
        gusts = _dryden_series(s, noise) * sigma[None, :]
        heading = jnp.asarray(heading, dtype)
        ch, sh = jnp.cos(heading), jnp.sin(heading)
        north = gusts[:, 0] * ch - gusts[:, 1] * sh
        east = gusts[:, 0] * sh + gusts[:, 1] * ch
        series = jnp.stack([north, east, gusts[:, 2]], axis=-1)
        return cls(data={"series": series, "dt": jnp.asarray(dt, dtype)}, fn=_series, name="dryden")

    @classmethod
    def sum(cls, *winds: "Wind") -> "Wind":
        """The sum of several winds (e.g. a mean wind and turbulence); also ``a + b``."""
        if not winds:
            raise ValueError("Wind.sum needs at least one wind")
        for i, w in enumerate(winds):
            if not isinstance(w, Wind):
                raise TypeError(f"Wind.sum: argument {i} must be a jaxflight.Wind, got {type(w).__name__}")
        fns = tuple(f for w in winds for f in (w.fn.fns if isinstance(w.fn, _Sum) else (w.fn,)))
        data = tuple(d for w in winds for d in (w.data if isinstance(w.fn, _Sum) else (w.data,)))
        return cls(data=data, fn=_Sum(fns), name=" + ".join(w.name for w in winds))

    def __add__(self, other: "Wind") -> "Wind":
        if not isinstance(other, Wind):
            return NotImplemented
        return Wind.sum(self, other)

    @classmethod
    def calm(cls) -> "Wind":
        """No wind."""
        return cls.constant()

    @classmethod
    def from_function(cls, fn: WindFn, data: Any = None, name: str = "custom") -> "Wind":
        """A wind given by ``fn(data, t, position) -> (north, east, down)`` m/s.

        ``fn`` must be a pure JAX function; ``data`` holds its parameters as
        arrays (so a batch of them can be ``vmap``ped and differentiated).
        """
        if not callable(fn):
            raise TypeError(f"Wind.from_function: fn must be callable, got {type(fn).__name__}")
        return cls(data=data, fn=fn, name=name)


def _exp_tail3(x: jnp.ndarray) -> jnp.ndarray:
    """sum_{k >= 3} x^k / k! = expm1(x) - x - x^2 / 2 for x >= 0, without the
    cancellation of that formula at small x (a series below 0.5)."""
    small = x < 0.5
    xs = jnp.where(small, x, 0.0)
    term = xs**3 / 6.0
    total = term
    for k in range(4, 14):  # the next term is below 1e-13 of the sum
        term = term * xs / k
        total = total + term
    xl = jnp.where(small, 1.0, x)
    return jnp.where(small, total, jnp.expm1(xl) - xl - 0.5 * xl * xl)


def _dryden_series(s: jnp.ndarray, noise: jnp.ndarray) -> jnp.ndarray:
    """Unit-variance Dryden components on a grid: (n, 3) for u, v, w.

    ``s`` is (3,) V dt / L per component; ``noise`` is (n, 5) standard normal.
    u is the first-order process x' = -beta x + white noise, exactly
    discretised: x_{k+1} = a x_k + sqrt(1 - a^2) n_k, a = exp(-s). v and w
    are the output y = (z1 + sqrt(3) z2) / 2 of the second-order filter
    (s + beta)^-2 (1 + sqrt(3) s / beta), its two states z scaled to unit
    stationary covariance: z_{k+1} = A z_k + chol(I - A A^T) n_k with
    A = exp(-s) [[1 + s, s], [-s, 1 - s]]; its autocorrelation is then
    (1 - beta tau / 2) exp(-beta tau), Dryden's.
    """
    a_u = jnp.exp(-s[0])
    b_u = jnp.sqrt(-jnp.expm1(-2.0 * s[0]))

    def second_order(si):
        e = jnp.exp(-si)
        a = e * jnp.array([[1.0 + si, si], [-si, 1.0 - si]])
        # I - A A^T = exp(-2s) [[T3, 2 s^2], [2 s^2, 4 s + T3]], T3 = sum_{k>=3} (2s)^k / k!
        e2, tail = e * e, _exp_tail3(2.0 * si)
        q11, q12, q22 = e2 * tail, e2 * 2.0 * si**2, e2 * (4.0 * si + tail)
        l11 = jnp.sqrt(q11)
        l21 = q12 / l11
        l22 = jnp.sqrt(jnp.maximum(q22 - l21**2, 0.0))
        return a, jnp.array([[l11, 0.0 * l11], [l21, l22]])

    (a_v, l_v), (a_w, l_w) = second_order(s[1]), second_order(s[2])

    def step(carry, n_k):
        u, zv, zw = carry
        u = a_u * u + b_u * n_k[0]
        zv = a_v @ zv + l_v @ n_k[1:3]
        zw = a_w @ zw + l_w @ n_k[3:5]
        return (u, zv, zw), (u, zv, zw)

    # the first grid point from the stationary distribution (unit variance, unit covariance)
    first = (noise[0, 0], noise[0, 1:3], noise[0, 3:5])
    _, (u, zv, zw) = lax.scan(step, first, noise[1:])
    u = jnp.concatenate([first[0][None], u])
    zv = jnp.concatenate([first[1][None], zv])
    zw = jnp.concatenate([first[2][None], zw])
    root3 = math.sqrt(3.0)
    return jnp.stack([u, 0.5 * (zv[:, 0] + root3 * zv[:, 1]), 0.5 * (zw[:, 0] + root3 * zw[:, 1])], axis=-1)


def dryden_low_altitude(altitude, wind_speed_6m) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Dryden intensities and scale lengths below 1,000 ft (MIL-F-8785C 3.7.2.3).

    With h the altitude in ft (clipped to the specification's 10-1,000 ft)
    and W20 the mean wind speed at 20 ft (6.1 m):
    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (ft). W20 is 15 knots
    (7.7 m/s) for light, 30 knots (15.4 m/s) for moderate and 45 knots
    (23.1 m/s) for severe turbulence.

    Args:
        altitude: altitude above ground (m).
        wind_speed_6m: W20, the wind speed (m/s) at 20 ft (6.1 m).

    Returns:
        ``(sigma, length)``: (3,) intensities (m/s) and (3,) scale lengths
        (m) of u, v, w, for :meth:`Wind.dryden`.
    """
    h_ft = jnp.clip(_as_float(altitude) / units.FT, 10.0, 1000.0)
    w20 = jnp.asarray(wind_speed_6m, h_ft.dtype)
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / base**0.4
    length_uv = h_ft / base**1.2 * units.FT
    return jnp.stack([sigma_uv, sigma_uv, sigma_w]), jnp.stack([length_uv, length_uv, h_ft * units.FT])


def dryden_medium_high_altitude(sigma) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Dryden intensities and scale lengths above 2,000 ft (MIL-F-8785C 3.7.2.3):
    isotropic, ``sigma`` (m/s) for all three components (the specification's
    Figure 7 gives it by altitude and probability of exceedance) and
    L = 1,750 ft (:data:`DRYDEN_MEDIUM_HIGH_ALTITUDE_LENGTH`).

    Returns:
        ``(sigma, length)``: (3,) intensities (m/s) and scale lengths (m).
    """
    sigma = _as_float(sigma)
    return jnp.stack([sigma, sigma, sigma]), jnp.full((3,), DRYDEN_MEDIUM_HIGH_ALTITUDE_LENGTH, sigma.dtype)


def check_wind(wind: Any, argument: str = "wind") -> Wind:
    """Return ``wind`` if it is a :class:`Wind` giving a (3,) vector, else raise.

    The check runs at trace time (shapes only), so it is free under ``jit``.
    """
    if wind is None:
        return Wind.calm()
    if not isinstance(wind, Wind):
        raise TypeError(
            f"{argument} must be a jaxflight.Wind (for example Wind.constant(north=0.0, east=10.0, down=0.0)), got {type(wind).__name__}"
        )
    try:
        out = jax.eval_shape(wind, jnp.zeros(()), jnp.zeros(3))
    except Exception as exc:  # report the user's function failing, with its own error
        raise ValueError(f"{argument}: evaluating the wind at t=0, position (0, 0, 0) failed: {exc}") from exc
    if getattr(out, "shape", None) != (3,):
        raise ValueError(
            f"{argument} must give a (north, east, down) vector of shape (3,) for one aircraft, got shape "
            f"{getattr(out, 'shape', type(out).__name__)}; batch winds with vmap rather than inside one Wind"
        )
    return wind
