"""The PyTree dataclasses' ``replace``: a number put in place of an array keeps that array's dtype."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import f16
from jaxflight import point_mass as pm


def test_a_python_number_or_weak_scalar_takes_the_replaced_fields_dtype():
    for dtype in (jnp.float64, jnp.float32):
        p = f16.default_params(dtype)
        for value in (0.35, 1, jnp.asarray(0.35)):
            q = p.replace(xcg=value)
            assert q.xcg.dtype == dtype and not q.xcg.weak_type, (dtype, value)
        # the copy has the original's types, leaf for leaf: the same compiled program
        assert jax.tree.map(lambda a: (a.dtype, a.weak_type), q) == jax.tree.map(lambda a: (a.dtype, a.weak_type), p)
    p = pm.default_params(jnp.float64)
    assert float(p.replace(tau_phi=0.5).tau_phi) == 0.5


def test_arrays_bools_and_fields_without_an_array_are_left_as_given():
    p = pm.default_params(jnp.float64)
    strong = jnp.asarray([0.4, 0.5], jnp.float32)  # a batch of another dtype, given on purpose
    assert p.replace(tau_alpha=strong).tau_alpha is strong
    assert p.cl_q is None and p.replace(cl_q=25.0).cl_q == 25.0  # no array to follow
    n = np.float64(0.3)
    assert p.replace(tau_beta=n).tau_beta is n  # a NumPy scalar has its own dtype
    s = pm.trim(p, 200.0, 3000.0).state
    assert s.replace(V=True).V is True


def test_replace_inside_jit_casts_the_traced_value():
    p = pm.default_params(jnp.float32)

    @jax.jit
    def tau(x):
        return p.replace(tau_phi=x).tau_phi

    assert tau(0.5).dtype == jnp.float32
