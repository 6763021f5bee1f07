"""The jaxflight command line."""

from __future__ import annotations

import pytest

from jaxflight import cli


def test_fly_default_prints_a_trimmed_flight(capsys):
    assert cli.main(["fly", "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert "Trimmed F-16 at 200 m/s, 3000 m" in out
    assert "status: ok" in out


def test_no_arguments_runs_fly(capsys, monkeypatch):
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
