"""Global JAX configuration is the command line's: no library function changes it.

A library function that needs float64 refuses in 32-bit mode (the way
``calibrate`` does); the command line turns float64 on at its edge
(``jaxflight/cli.py`` and the ``_cli.py`` modules of the subcommands).
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys
import textwrap

PACKAGE = pathlib.Path(__file__).parent.parent / "jaxflight"
EDGE = {"cli.py", "_cli.py"}


def _config_updates(path: pathlib.Path) -> list[str]:
    """``<...>config.update(...)`` calls in one module (``jax.config.update``, ``config.update``
    after ``from jax import config``, ...), as ``file:line``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "update":
            owner = node.func.value
            name = owner.attr if isinstance(owner, ast.Attribute) else getattr(owner, "id", None)
            if name == "config":
                found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}")
    return found


def test_no_library_module_updates_the_jax_config():
    modules = [p for p in sorted(PACKAGE.rglob("*.py")) if p.name not in EDGE]
    assert len(modules) > 20  # the walk really sees the package
    found = [hit for p in modules for hit in _config_updates(p)]
    assert not found, f"library modules change the global JAX config (leave it to the command line): {found}"
    edge = [hit for p in sorted(PACKAGE.rglob("*.py")) if p.name in EDGE for hit in _config_updates(p)]
    assert edge  # the detector finds the command line's own calls


def _run(code: str, tmp_path) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter (JAX's own defaults: 32-bit), so this process's x64 stays on."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, capture_output=True, text=True, timeout=300)


def test_float64_functions_refuse_in_32_bit_mode_before_compiling(tmp_path):
    """``study.reproduce`` (also with ``float32=True``: its trims run in float64) and
    ``autopilot._tune.tune_and_save`` raise a ValueError that says how to turn float64 on,
    leave the mode as it was, write nothing and compile nothing first."""
    result = _run(
        """
        import logging, pathlib
        import jax
        jax.config.update("jax_enable_x64", False)  # whatever the environment says
        from jaxflight import optimize, study, sweep
        from jaxflight.autopilot._tune import tune_and_save

        compiled = []
        class Catch(logging.Handler):
            def emit(self, record):
                if "Compiling" in record.getMessage():
                    compiled.append(record.getMessage())
        logging.getLogger("jax").addHandler(Catch())
        jax.config.update("jax_log_compiles", True)
        calls = {
            "reproduce": lambda: study.reproduce("out", only=("engine",), progress=False),
            "reproduce float32": lambda: study.reproduce("out", only=("engine",), float32=True, progress=False),
            "tune_and_save": lambda: tune_and_save("gains.json", iterations=1),
            "robust_schedule": lambda: optimize.robust_schedule(sweep.load_sweep("robust_approach"), samples=2, progress=False),
        }
        for name, call in calls.items():
            try:
                call()
            except ValueError as exc:
                assert "jax_enable_x64" in str(exc), (name, str(exc))
            else:
                raise AssertionError(name + " ran in 32-bit mode")
            assert not jax.config.jax_enable_x64, name + " turned x64 on"
        assert not compiled, compiled
        assert sorted(p.name for p in pathlib.Path(".").iterdir()) == [], list(pathlib.Path(".").iterdir())
        jax.jit(lambda x: x + 1)(1.0)
        assert compiled, "a compilation is seen (else this check sees nothing)"
        print("refused")
        """,
        tmp_path,
    )
    assert result.returncode == 0 and result.stdout.strip() == "refused", result.stderr[-3000:]


def test_the_command_line_turns_float64_on(tmp_path):
    """``jaxflight reproduce`` and ``jaxflight tune-autopilot`` turn x64 on before calling the
    library (here each stops at a cheap argument check after that)."""
    result = _run(
        """
        import jax
        jax.config.update("jax_enable_x64", False)  # whatever the environment says
        from jaxflight import cli

        assert cli.main(["reproduce", "--only", "no_such_experiment", "--quiet", "--float32"]) == 2
        assert jax.config.jax_enable_x64, "reproduce"
        jax.config.update("jax_enable_x64", False)
        assert cli.main(["tune-autopilot", "--out", "no/such/folder/gains.json", "--quiet"]) == 2
        assert jax.config.jax_enable_x64, "tune-autopilot"
        print("on")
        """,
        tmp_path,
    )
    assert result.returncode == 0 and result.stdout.strip() == "on", result.stderr[-3000:]
