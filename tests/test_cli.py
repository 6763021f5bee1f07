"""The jaxflight command line."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from jaxflight import cli


def _fresh(code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter (nothing imported yet, as in the ``jaxflight`` command)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300, env=env)


def test_help_imports_no_jax():
    """``jaxflight --help``, every command's ``--help`` and a bare ``jaxflight`` (which prints the
    help, exit 0) build the parser without importing JAX (it took 2.2 s of a 2.2-s ``--help``)."""
    result = _fresh(
        """
        import contextlib, io, re, sys
        from jaxflight import cli

        commands = re.search(r"[{]([^}]*)[}]", cli.build_parser().format_usage()).group(1).split(",")
        assert commands == ["fly", "reproduce", "tune-autopilot", "sweep", "calibrate", "fidelity", "optimize"], commands
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert cli.main([]) == 0
            for argv in (["--help"], *([c, "--help"] for c in commands)):
                try:
                    cli.main(argv)
                except SystemExit as exc:
                    assert exc.code == 0, argv
                else:
                    raise AssertionError(f"{argv}: no help")
        assert out.getvalue().startswith("usage: jaxflight [-h]") and "--compile-cache DIR" in out.getvalue()
        assert "maneuver_3" in out.getvalue()  # reproduce --help lists the experiments
        print("jax imported:", sorted(m for m in sys.modules if m == "jax" or m.startswith("jax.")) or "no")
        """
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip() == "jax imported: no", result.stdout


def test_bare_command_prints_the_help(capsys, monkeypatch):
    monkeypatch.setattr("sys.argv", ["jaxflight"])
    assert cli.main() == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: jaxflight") and "fly" in out and "sweep" in out


def test_fly_default_prints_a_trimmed_flight(capsys, tmp_path):
    assert cli.main(["fly", "--duration", "2", "--acmi", str(tmp_path / "fly.acmi")]) == 0
    out = capsys.readouterr().out
    assert "Trimmed F-16 at 200 m/s, 3000 m" in out
    assert "status: ok" in out
    assert "Tacview replay:" in out
    from pyacmi import Acmi

    acmi = Acmi()
    acmi.load_acmi(filepath=str(tmp_path / "fly.acmi"))
    (plane,) = acmi.objects.values()
    assert plane.name == "F-16 rigid body" and len(plane.data["Altitude"]) == 201  # every RK4 step of 2 s at 0.01 s
    assert plane.altitude(2.0) == pytest.approx(3000.0, abs=0.5)


def test_options_without_a_command_fly(capsys, monkeypatch):
    # the same flight as above (compiled once); float32 is covered by tests/test_float32.py
    # without switching the process-wide x64 flag off under the other tests
    monkeypatch.setattr("sys.argv", ["jaxflight", "--duration", "2"])
    assert cli.main() == 0
    assert "Flew 2 s" in capsys.readouterr().out


def test_out_of_envelope_is_a_clear_error(capsys):
    assert cli.main(["fly", "--altitude", "20000", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "altitude must be within [0, 15240] m" in err


def test_bad_numbers_are_rejected_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["fly", "--duration", "-3"])
    assert exc.value.code == 2
    assert "must be a positive number" in capsys.readouterr().err


def test_unflyable_trim_exits_nonzero(capsys):
    assert cli.main(["fly", "--airspeed", "120", "--altitude", "15000", "--duration", "1"]) == 1
    assert "trim failed" in capsys.readouterr().err


def test_fly_point_mass_in_a_wind(capsys):
    assert cli.main(["fly", "--model", "point-mass", "--duration", "2", "--wind-east", "20"]) == 0
    out = capsys.readouterr().out
    assert "Trimmed point-mass model at 200 m/s, 3000 m" in out and "status: ok" in out
    assert "east 40.0 m" in out  # 2 s of drift in a 20 m/s wind
    assert "did not stay at its trim" not in out


def test_a_turn_in_a_wind_that_leaves_its_trim_says_so(capsys):
    """Held commands in a wind keep a turn steady only at t = 0: the flight leaves its trim (by
    16 m/s and 325 m in 30 s) and the command must not report that as a plain ok."""
    cli.main(["fly", "--model", "point-mass", "--turn-rate-deg", "3", "--wind-east", "10", "--duration", "30"])
    out = capsys.readouterr().out
    assert "warning: the flight did not stay at its trim" in out and "relative to the air mass" in out


def test_sideslip_is_for_the_point_mass_model(capsys):
    assert cli.main(["fly", "--sideslip-deg", "3", "--duration", "1"]) == 2
    assert "point-mass" in capsys.readouterr().err


def test_fly_point_mass_runs_in_float64_by_default():
    """In a fresh process (x64 off, as a user's): the point-mass branch turned float64 on too, so its
    trim residual is at float64 round-off (it was 6.8e-6 in float32 with five truncation warnings)."""
    import re
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "jaxflight.cli", "fly", "--model", "point-mass", "--duration", "1"],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr
    residual = float(re.search(r"largest residual ([0-9.e+-]+)", run.stdout).group(1))
    assert residual < 1e-10
    assert "truncated" not in run.stderr


# --- the persistent compilation cache and the host devices, set at the edge ------------------


def _args(*argv: str):
    return cli.build_parser().parse_args(["fly", *argv])


def test_compile_cache_folder_and_its_order(monkeypatch, tmp_path):
    """--no-compile-cache, --compile-cache, $JAXFLIGHT_COMPILE_CACHE, JAX's own
    $JAX_COMPILATION_CACHE_DIR (left to JAX), then the user's cache directory."""
    for name in ("JAXFLIGHT_COMPILE_CACHE", "JAX_COMPILATION_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cli.compile_cache(_args()) == tmp_path / ".cache" / "jaxflight" / "xla"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/is/ignored")
    assert cli.compile_cache(_args()) == tmp_path / ".cache" / "jaxflight" / "xla"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cli.compile_cache(_args()) == tmp_path / "xdg" / "jaxflight" / "xla"
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax-own"))
    assert cli.compile_cache(_args()) == "jax"
    monkeypatch.setenv("JAXFLIGHT_COMPILE_CACHE", str(tmp_path / "env"))
    assert cli.compile_cache(_args()) == tmp_path / "env"
    assert cli.compile_cache(_args("--compile-cache", str(tmp_path / "option"))) == tmp_path / "option"
    assert cli.compile_cache(_args("--no-compile-cache")) is None
    monkeypatch.setenv("JAXFLIGHT_COMPILE_CACHE", "OFF")
    assert cli.compile_cache(_args()) is None
    assert cli.compile_cache(_args("--compile-cache", str(tmp_path / "option"))) == tmp_path / "option"
    with pytest.raises(SystemExit):
        _args("--compile-cache", "x", "--no-compile-cache")


def test_commands_keep_their_programs_in_the_cache(tmp_path):
    """In a fresh process, a command turns JAX's persistent cache on in the user's cache
    directory (every program kept, also those compiled in under JAX's 1 s); off turns it off."""
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", "JAXFLIGHT_COMPILE_CACHE")}
    code = """
        import pathlib, jax
        from jaxflight import cli

        assert cli.main(["tune-autopilot", "--out", "no/such/folder/gains.json", "--quiet"]) == 2  # stops after the setup
        print(jax.config.jax_enable_compilation_cache, jax.config.jax_compilation_cache_dir)
        jax.jit(lambda x: x * 3.0 + 1.0)(2.0)
        print(len(list(pathlib.Path(jax.config.jax_compilation_cache_dir or "-").glob("*"))))
        """
    on = _fresh(code, env={**env, "XDG_CACHE_HOME": str(tmp_path)})
    assert on.returncode == 0, on.stderr[-3000:]
    enabled, folder = on.stdout.split()[:2]
    assert (enabled, folder) == ("True", str(tmp_path / "jaxflight" / "xla"))
    assert int(on.stdout.split()[2]) >= 1  # the small program is kept
    off = _fresh(code, env={**env, "XDG_CACHE_HOME": str(tmp_path / "other"), "JAXFLIGHT_COMPILE_CACHE": "off"})
    assert off.returncode == 0, off.stderr[-3000:]
    assert off.stdout.split()[0] == "False" and not (tmp_path / "other").exists()


def test_host_devices_one_per_core_unless_set():
    flag = "--xla_force_host_platform_device_count"
    cores = os.cpu_count() or 1
    assert cli.host_device_flags("", None, jax_started=False) == f"{flag}={cores}"
    assert cli.host_device_flags("--xla_cpu_use_fusion_emitters=false", 3, jax_started=False) == (
        f"--xla_cpu_use_fusion_emitters=false {flag}=3"
    )
    assert cli.host_device_flags(f"{flag}=4", None, jax_started=False) == f"{flag}=4"  # the user's own count stands
    assert cli.host_device_flags(f"{flag}=4", 4, jax_started=False) == f"{flag}=4"
    with pytest.raises(ValueError, match="--devices 2 disagrees with XLA_FLAGS"):
        cli.host_device_flags(f"{flag}=4", 2, jax_started=False)
    assert cli.host_device_flags("", None, jax_started=True) == ""  # a caller that started JAX keeps its devices
    with pytest.raises(ValueError, match="before JAX starts"):
        cli.host_device_flags("", 2, jax_started=True)
