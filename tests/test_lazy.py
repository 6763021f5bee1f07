"""The packages' public names, imported when first used (``jaxflight._lazy``)."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap

import pytest

import jaxflight

PACKAGES = ("jaxflight", "jaxflight.sweep", "jaxflight.calibrate", "jaxflight.study")


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_name_resolves(name):
    package = importlib.import_module(name)
    for public in package.__all__:
        assert getattr(package, public) is not None, f"{name}.{public}"
    assert set(package.__all__) <= set(dir(package))
    with pytest.raises(AttributeError, match=f"module '{name}' has no attribute 'no_such_name'"):
        package.no_such_name  # noqa: B018


def test_names_are_the_modules_own():
    from jaxflight import Wind, f16, point_mass
    from jaxflight.wind import Wind as wind_module_wind

    assert Wind is wind_module_wind and jaxflight.Wind is Wind
    assert f16 is importlib.import_module("jaxflight.f16") and point_mass is jaxflight.point_mass
    assert jaxflight.study.EXPERIMENTS is importlib.import_module("jaxflight.study._experiments").EXPERIMENTS


def test_importing_the_packages_imports_no_jax_until_a_name_is_used():
    code = """
        import sys
        import jaxflight, jaxflight.calibrate, jaxflight.study, jaxflight.sweep

        jax_loaded = lambda: "jax" in sys.modules
        print(jax_loaded())
        print(jaxflight.study.EXPERIMENTS["crab"].paper_figures, jax_loaded())  # the experiments as data
        print(sorted(jaxflight.sweep.task_names("point_mass")), jax_loaded())  # the built-in tasks registered
        print(jaxflight.Wind.__module__)
        """
    result = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.splitlines() == ["False", "Figs. 30, 32-33 False", "['autopilot', 'schedule'] True", "jaxflight.wind"]
