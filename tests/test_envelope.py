"""Which envelope limit a state is beyond (envelope_limit of both models): each limit crossed on its
own, from a trimmed state moved past it by hand."""

import math

import jax
import pytest

from jaxflight import Status, f16, point_mass as pm
from jaxflight.envelope import LIMITS, describe_limit


def _names(limit_fn, params, states):
    codes = jax.jit(jax.vmap(lambda s: limit_fn(params, s)))(jax.tree.map(lambda *a: jax.numpy.stack(a), *states))
    return [describe_limit(int(c)) for c in codes]


def test_f16_names_the_limit_it_crossed():
    params = f16.default_params()
    s = f16.trim(params, 200.0, 3000.0).state
    V = 200.0
    states = [
        s,
        s.replace(h=-1.0),  # below sea level (beyond the 1 mm of round-off allowed)
        s.replace(h=16000.0),  # above the thrust tables' 15,240 m
        s.replace(u=s.u * 1.8, w=s.w * 1.8),  # Mach 1.09 at 3,000 m
        s.replace(u=s.u * 0.1, w=s.w * 0.1),  # 20 m/s
        s.replace(u=V * math.cos(0.9), w=V * math.sin(0.9)),  # alpha 52 deg, beyond the tables' 45
        s.replace(v=V * math.sin(0.6), u=V * math.cos(0.6)),  # beta 34 deg, beyond 30
    ]
    assert _names(f16.envelope_limit, params, states) == ["none", "altitude_low", "altitude_high", "mach", "airspeed", "alpha", "beta"]
    # envelope_status is LEFT_ENVELOPE exactly where a limit is named
    status = jax.vmap(lambda st: f16.envelope_status(params, st))(jax.tree.map(lambda *a: jax.numpy.stack(a), *states))
    assert [int(c) for c in status] == [Status.OK] + [Status.LEFT_ENVELOPE] * 6


def test_point_mass_names_the_limit_it_crossed():
    params = pm.default_params()
    s = pm.trim(params, 200.0, 3000.0).state
    states = [s, s.replace(h=-1.0), s.replace(gamma=1.5), s.replace(alpha=0.9), s.replace(V=20.0)]
    assert _names(pm.envelope_limit, params, states) == ["none", "altitude_low", "gamma", "alpha", "airspeed"]


def test_limit_codes_are_named_and_bounded():
    assert [describe_limit(i + 1) for i in range(len(LIMITS))] == list(LIMITS)
    assert describe_limit(8) == "schedule"
    with pytest.raises(ValueError, match="limit code must be 0 to 8"):
        describe_limit(9)
