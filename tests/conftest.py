"""Strict settings for the whole test suite, applied before any test module runs.

* float64 on (``jax_enable_x64``): reference comparisons are made at float64
  round-off; a float32 test casts its inputs explicitly.
* rank promotion raises: an accidental broadcast of mismatched ranks inside
  jaxflight is an error, not a silent reshape.
* XLA's backend optimisation level 0 (compile time; see below).
* hypothesis: a modest default number of examples and no per-example deadline
  (the first call of a JAX function includes its compilation). Select another
  profile with ``HYPOTHESIS_PROFILE=thorough``.
"""

import os

# The suite is dominated by XLA compile time (long scans, their gradients);
# LLVM's backend optimisation is not what the tests check (XLA's own graph
# passes still run; float semantics are the same), and level 0 cut the
# point-mass and CLI tests from 177 s to 152 s. Benchmarks run at the default.
os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_backend_optimization_level=0".strip()

import jax  # noqa: E402
from hypothesis import settings  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

settings.register_profile("jaxflight", max_examples=50, deadline=None)
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "jaxflight"))
