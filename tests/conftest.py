"""Strict settings for the whole test suite, applied before any test module runs.

* float64 on (``jax_enable_x64``): reference comparisons are made at float64
  round-off; a float32 test casts its inputs explicitly.
* rank promotion raises: an accidental broadcast of mismatched ranks inside
  jaxflight is an error, not a silent reshape.
* hypothesis: a modest default number of examples and no per-example deadline
  (the first call of a JAX function includes its compilation). Select another
  profile with ``HYPOTHESIS_PROFILE=thorough``.
"""

import os

import jax
from hypothesis import settings

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

settings.register_profile("jaxflight", max_examples=50, deadline=None)
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "jaxflight"))
