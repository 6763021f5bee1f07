"""Strict settings for the whole test suite, applied before any test module runs.

The suite has two tiers. A plain ``pytest`` runs the fast one (``addopts = -m 'not
slow'`` in ``pyproject.toml``): every module's unit, integration and gradient
tests. ``pytest -m slow`` runs the end-to-end tier: the notebooks, the study's
report, whole CLI solves and calibrations, sweeps over two devices and two
processes, SIGKILL and resume, the Tacview replay of a sweep. CI (``.ci/run``)
runs both, the second with the first's compilation cache.

* float64 on (``jax_enable_x64``): reference comparisons are made at float64
  round-off; a float32 test casts its inputs explicitly.
* rank promotion raises: an accidental broadcast of mismatched ranks inside
  jaxflight is an error, not a silent reshape.
* XLA's CPU backend without its newer fusion emitters
  (``--xla_cpu_use_fusion_emitters=false``): the suite is bound by compile
  time, and this compiles a 100-step F-16 rollout gradient in about 22 s
  instead of 29 s (forward 7.6 s instead of 9.2 s; the calibration notebook
  126 s instead of 153 s), with the same run times within the machine's noise.
  It changes code generation, not the operations: results agree to round-off.
  The package itself keeps XLA's defaults.
* a persistent XLA compilation cache for the session, shared with the
  notebook kernels the tests start (they inherit the environment), so a
  program the suite has compiled once is not compiled again there.
* hypothesis: a modest default number of examples and no per-example deadline
  (the first call of a JAX function includes its compilation). Select another
  profile with ``HYPOTHESIS_PROFILE=thorough``.
"""

import os

# JAX reads these when it starts; the directory lives as long as the session
import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # the xdist workers inherit the controller's
    _CACHE = tempfile.mkdtemp(prefix="jaxflight-test-xla-cache-")
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
_FLAGS = os.environ.get("XLA_FLAGS", "")
if "xla_cpu_use_fusion_emitters" not in _FLAGS:
    os.environ["XLA_FLAGS"] = f"{_FLAGS} --xla_cpu_use_fusion_emitters=false".strip()
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

import jax  # noqa: E402
from hypothesis import settings  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

settings.register_profile("jaxflight", max_examples=50, deadline=None)
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "jaxflight"))


import pytest  # noqa: E402


# The groups that take longest (seconds of one worker in a 2-worker run on the
# 2-core machine, measured with --durations), handed out first so that no
# worker is left with a long one at the end; the others follow in file order.
LONGEST_FIRST = (
    "test_sweep",  # ~250 s with its notebook, subprocess runs
    "test_calibrate",  # ~180 s with its notebook
    "test_optimize_f16",  # ~100 s: the F-16 reversal solved and flown by the rigid body
    "test_optimize",  # ~150-200 s with its notebook: Bryson's problem and the brachistochrone
    "test_simulate",  # ~140 s, many small F-16 tests
    "test_point_mass",  # ~150 s
    "test_study",  # ~95 s with its notebook
    "test_interface",  # ~95 s: rollouts and closed loops of both models, lowerings
    "test_autopilot",
)

NOTEBOOK_GROUPS = {
    "calibration.ipynb": "test_calibrate",
    "comparison.ipynb": "test_study",
    "sweep.ipynb": "test_sweep",
    "trajectory_optimisation.ipynb": "test_optimize",
}
"""The test module each notebook runs beside: the notebook flies the programs of
that module's tests (the same designs and shapes), so on the same worker, one
after the other, the persistent compilation cache compiles them once."""


def _group(item) -> str:
    module = item.module.__name__
    if not module.endswith("test_notebooks"):
        return module
    beside = NOTEBOOK_GROUPS.get(item.callspec.params["path"].name)
    return module.replace("test_notebooks", beside) if beside else item.nodeid


def _rank(group: str) -> int:
    return next((i for i, name in enumerate(LONGEST_FIRST) if name in group), len(LONGEST_FIRST))


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Groups for ``pytest -n auto --dist loadgroup`` (the README's command): a
    module's tests run on one worker, so its module fixtures are built once,
    and each notebook runs with the module of :data:`NOTEBOOK_GROUPS`. The
    longest groups come first, and within a group a notebook after the module's tests (a
    stable sort: a group's tests keep their order)."""
    for item in items:
        item.add_marker(pytest.mark.xdist_group(name=_group(item)))
    items.sort(key=lambda item: (_rank(_group(item)), item.module.__name__.endswith("test_notebooks")))
