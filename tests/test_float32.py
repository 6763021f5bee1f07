"""float32 works end to end; its deviation from float64 is measured and bounded.
(The float32 gradient of a rollout is in test_simulate.py, beside the float64 one it is compared with.)

Measured on the development machine (60 s at dt 0.01 s, trimmed at 200 m/s
and 3000 m): level flight deviates from float64 by 0.19 m/s in airspeed,
4.3 m in altitude and 1.3 m in horizontal position; the rounding of float32
state updates (ulp(200 m/s) = 1.5e-5 m/s per step) excites the phugoid
slightly. The bounds below are about twice those figures; the README states them.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import pytest

from jaxflight import Status, f16

BOUNDS = {"airspeed_m_s": 0.4, "altitude_m": 9.0, "position_m": 3.0}


def _fly(dtype, turn_rate):
    params = f16.default_params(dtype)
    trim = f16.trim(params, 200.0, 3000.0, turn_rate=turn_rate)
    traj = f16.simulate(params, trim.state, trim.controls, duration=60.0)
    air = jax.vmap(lambda s: f16.air_data(params, s))(traj.state)
    return trim, traj, air


@pytest.mark.parametrize("turn_rate", [0.0, math.radians(3.0)], ids=["level", "turn"])
def test_float32_tracks_float64_over_60_s(turn_rate):
    trim32, t32, a32 = _fly(jnp.float32, turn_rate)
    trim64, t64, a64 = _fly(jnp.float64, turn_rate)
    assert trim32.state.u.dtype == jnp.float32 and t32.state.h.dtype == jnp.float32 and a32.alpha.dtype == jnp.float32
    assert int(trim32.status) == Status.OK and int(t32.status) == Status.OK and int(t64.status) == Status.OK
    assert float(trim32.controls.throttle) == pytest.approx(float(trim64.controls.throttle), rel=1e-4)
    deviation = {
        "airspeed_m_s": float(jnp.max(jnp.abs(a32.airspeed - a64.airspeed))),
        "altitude_m": float(jnp.max(jnp.abs(t32.state.h - t64.state.h))),
        "position_m": float(jnp.max(jnp.hypot(t32.state.x - t64.state.x, t32.state.y - t64.state.y))),
    }
    for key, bound in BOUNDS.items():
        assert deviation[key] < bound, (key, deviation)
