"""The F-16's F100 engine: throttle gearing, power lag and thrust tables.

Stevens & Lewis, *Aircraft Control and Simulation*, Appendix A (functions
TGEAR, PDOT, RTAU, THRUST). The power state is in percent (0-100; 50 % is the
afterburner threshold); thrust comes from the idle, military and maximum
thrust tables over altitude and Mach, converted here to N and m. Both the
rigid-body and the point-mass model use this one engine.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxflight._numerics import clamp
from jaxflight._pytree import pytree_dataclass
from jaxflight._tables import Table2D, stack

AFTERBURNER_POWER = 50.0
"""Power (percent) at and above which the afterburner is lit."""


@pytree_dataclass
class EngineParams:
    """Thrust tables (N) over (altitude m, Mach).

    Attributes:
        idle, military, maximum: idle, military (maximum dry) and maximum
            (full afterburner) thrust in N; the book's tables span 0-15,240 m
            and Mach 0-1 and are extrapolated linearly beyond.
    """

    idle: Table2D
    military: Table2D
    maximum: Table2D

    def check(self) -> None:
        for table in (self.idle, self.military, self.maximum):
            table.check()


def commanded_power(throttle: jnp.ndarray) -> jnp.ndarray:
    """Commanded power (percent) for a throttle setting (0-1): book's TGEAR.

    Linear with slope 64.94 %/unit up to 0.77 (50 %, military power), then
    217.38 %/unit to 100 % at full throttle.
    """
    return jnp.where(throttle <= 0.77, 64.94 * throttle, 217.38 * throttle - 117.38)


def throttle_for_power(power: jnp.ndarray) -> jnp.ndarray:
    """Inverse of :func:`commanded_power`: the throttle (0-1) commanding ``power`` (%).

    The book's gearing is discontinuous at throttle 0.77 (50.0038 % from
    below, 50.0026 % from above); the lower branch is used up to its end.
    """
    return jnp.where(power <= 64.94 * 0.77, power * (1.0 / 64.94), (power + 117.38) * (1.0 / 217.38))


def _rtau(dp: jnp.ndarray) -> jnp.ndarray:
    """Reciprocal time constant (1/s) of the power lag for a power error dp (%)."""
    return clamp(1.9 - 0.036 * dp, 0.1, 1.0)


def power_rate(power: jnp.ndarray, command: jnp.ndarray) -> jnp.ndarray:
    """Rate of the power state (percent/s): book's PDOT.

    Args:
        power: current power state (%).
        command: commanded power (%), from :func:`commanded_power`.

    Crossing the afterburner threshold the power first heads for 60 % (up) or
    40 % (down); inside the afterburner region the lag is 0.2 s.
    """
    lit = power >= AFTERBURNER_POWER
    want_ab = command >= AFTERBURNER_POWER
    target = jnp.where(want_ab, jnp.where(lit, command, 60.0), jnp.where(lit, 40.0, command))
    rate = jnp.where(lit, 5.0, _rtau(target - power))
    return rate * (target - power)


def thrust_levels(engine: EngineParams, altitude: jnp.ndarray, mach: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """Idle, military and maximum thrust (N) at ``altitude`` (m) and ``mach``.

    One lookup of the three stacked tables; below sea level the sea-level row
    is used (the book substitutes 0.01 ft for negative altitudes; here 0).
    """
    altitude = jnp.where(altitude < 0.0, 0.0, altitude)  # book: "if alt < 0: alt = 0.01" (ft)
    tables = stack(engine.idle, engine.military, engine.maximum)
    t_idle, t_mil, t_max = tables.columns_at(tables.row_axis.cell(altitude), tables.col_axis.cell(mach))
    return t_idle, t_mil, t_max


def thrust_at(levels: tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray], power: jnp.ndarray) -> jnp.ndarray:
    """Thrust (N) at power state ``power`` (%) from :func:`thrust_levels`.

    Below 50 % power thrust blends idle to military, above it military to
    maximum, linearly in power.
    """
    t_idle, t_mil, t_max = levels
    dry = t_idle + (t_mil - t_idle) * power * 0.02
    wet = t_mil + (t_max - t_mil) * (power - AFTERBURNER_POWER) * 0.02
    return jnp.where(power < AFTERBURNER_POWER, dry, wet)


def power_at(levels: tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray], thrust_command: jnp.ndarray, *, limit: bool = True) -> jnp.ndarray:
    """The power state (%, 0-100) giving ``thrust_command`` (N): the inverse of
    :func:`thrust_at` in power. Commands below idle or above maximum thrust
    give 0 % or 100 % (the engine cannot do more; the gradient is zero there);
    with ``limit=False`` the end segments are extrapolated instead (trim uses
    this to find and report a thrust the engine cannot give)."""
    t_idle, t_mil, t_max = levels
    dry = 50.0 * (thrust_command - t_idle) / (t_mil - t_idle)
    wet = AFTERBURNER_POWER + 50.0 * (thrust_command - t_mil) / (t_max - t_mil)
    power = jnp.where(thrust_command < t_mil, dry, wet)
    return clamp(power, 0.0, 100.0) if limit else power


def throttle_at(levels: tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray], thrust_command: jnp.ndarray) -> jnp.ndarray:
    """The throttle (0-1) whose steady thrust is ``thrust_command`` (N), from
    :func:`thrust_levels`: :func:`power_at` through the inverse gearing."""
    return clamp(throttle_for_power(power_at(levels, thrust_command)), 0.0, 1.0)


def power_rate_for_thrust(levels: tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray], power: jnp.ndarray,
                          thrust_command: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The thrust command's chain, (power rate %/s, throttle 0-1): the throttle whose steady thrust
    at the levels of :func:`thrust_levels` is ``thrust_command`` (N), its commanded power and the
    power lag from the power state ``power`` (%). Both models' thrust commands go through it."""
    throttle = throttle_at(levels, thrust_command)
    return power_rate(power, commanded_power(throttle)), throttle


def thrust(engine: EngineParams, power: jnp.ndarray, altitude: jnp.ndarray, mach: jnp.ndarray) -> jnp.ndarray:
    """Engine thrust (N, along body x through the cg): book's THRUST.

    Args:
        engine: the thrust tables.
        power: power state (%).
        altitude: geometric altitude (m).
        mach: Mach number.
    """
    return thrust_at(thrust_levels(engine, altitude, mach), power)


def power_for_thrust(engine: EngineParams, thrust_command: jnp.ndarray, altitude: jnp.ndarray, mach: jnp.ndarray) -> jnp.ndarray:
    """The power state (percent, 0-100) at which the engine gives
    ``thrust_command`` (N) at ``altitude`` (m) and ``mach`` (see :func:`power_at`)."""
    return power_at(thrust_levels(engine, altitude, mach), thrust_command)


def throttle_for_thrust(engine: EngineParams, thrust_command: jnp.ndarray, altitude: jnp.ndarray, mach: jnp.ndarray) -> jnp.ndarray:
    """The throttle setting (0-1) whose steady thrust at ``altitude`` (m) and
    ``mach`` is ``thrust_command`` (N): :func:`power_for_thrust` through the
    inverse gearing. The engine's power lag then acts as for any throttle."""
    return throttle_at(thrust_levels(engine, altitude, mach), thrust_command)


def power_history(power0, throttle, duration: float, dt: float = 1e-3) -> jnp.ndarray:
    """The power state (%) at times ``0, dt, 2 dt, ...`` up to ``duration`` (s) from ``power0``
    (%) at a held ``throttle`` (0-1), by RK4 of :func:`power_rate` (in the dtype of ``power0``).

    At a held throttle the power lag depends on the power and its command alone, not on the
    flight, so the power is a known function of time: a trajectory optimiser that holds the
    throttle (full afterburner in a minimum-time problem) can take it as one, and the lag's
    switches (the afterburner lighting at 50 %) do not enter its derivatives."""
    import jax

    power0 = jnp.asarray(power0)
    command = commanded_power(jnp.asarray(throttle, power0.dtype))
    n = int(math.ceil(duration / dt))

    def step(p, _):
        k1 = power_rate(p, command)
        k2 = power_rate(p + 0.5 * dt * k1, command)
        k3 = power_rate(p + 0.5 * dt * k2, command)
        k4 = power_rate(p + dt * k3, command)
        return p + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), p

    last, history = jax.lax.scan(step, power0, None, length=n)
    return jnp.concatenate([history, last[None]])
