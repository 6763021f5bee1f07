"""The fidelity map (``jaxflight.study.fidelity_map``, ``jaxflight fidelity``).

The references: the approaches' start computed here from the glide slope, the crosswind and the
flight's length; the dynamic pressures from the 1976 standard atmosphere's published densities;
grid excursions and summaries of hand-made histories and records counted here; and, end to end,
the map's flights at the paper's condition against the comparison study's own run of the same
maneuvers (the study flies them through another entry point, ``study.run``).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import types

import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import cli
from jaxflight import point_mass as pm
from jaxflight.study import _experiments as ex
from jaxflight.study import _fidelity as fm

GRID = ((1000.0, 3000.0, 5000.0, 7000.0, 9000.0), (150.0, 200.0, 250.0))


def test_conditions_of_the_shipped_grid():
    cs = fm.conditions(*GRID)
    kinds = [c.kind for c in cs]
    assert kinds.count("node") == 15 and kinds.count("off_node") == 8 and kinds.count("approach") == 5
    nodes = {(c.altitude, c.airspeed) for c in cs if c.kind == "node"}
    assert (1000.0, 150.0) in nodes and (9000.0, 250.0) in nodes
    assert {(c.altitude, c.airspeed) for c in cs if c.kind == "off_node"} == {
        (h, v) for h in (2000.0, 4000.0, 6000.0, 8000.0) for v in (175.0, 225.0)}  # fmt: skip
    assert len({c.name for c in cs}) == len(cs)
    for c in cs:
        assert c.maneuvers == (("crab", "wing_low") if c.kind == "approach" else ("maneuver_1", "maneuver_2", "maneuver_3"))


@pytest.mark.parametrize("airspeed", [150.0, 175.0, 250.0])
def test_approaches_end_above_the_floor(airspeed):
    start = fm.approach_start(airspeed, 1000.0)
    # 60 s of descent (65 s flights, the descent from 5 s) at the ground speed in a 10 m/s crosswind on 3 deg
    descent = 60.0 * math.sqrt(airspeed**2 - 100.0) * math.tan(math.radians(3.0))
    assert start - descent == pytest.approx(1000.0 + 100.0, abs=1e-9)
    approach = [c for c in fm.conditions(*GRID) if c.kind == "approach" and c.airspeed == airspeed]
    assert approach and approach[0].altitude == pytest.approx(start, abs=0.05)


def test_a_grid_of_one_row_refused():
    with pytest.raises(ValueError, match="at least 2 altitudes and 2 airspeeds"):
        fm.conditions([3000.0], [150.0, 200.0])


def test_grid_excursion_counted():
    h = np.array([1000.0, 990.0, 985.0, 1000.0, 2000.0])  # 2 samples below the floor, by up to 15 m
    v = np.array([151.0, 151.0, 149.0, 200.0, 252.0])  # 1 below (also low), 1 above by 2 m/s
    out = fm.grid_excursion(types.SimpleNamespace(h=h, airspeed=v), 0.5, GRID[0], GRID[1])
    assert out["time_outside_grid_s"] == pytest.approx(3 * 0.5)
    assert out["beyond_grid_altitude_m"] == pytest.approx(15.0)
    assert out["beyond_grid_airspeed_m_s"] == pytest.approx(2.0)
    inside = fm.grid_excursion(types.SimpleNamespace(h=h[[0, 3]], airspeed=v[[0, 3]]), 0.5, GRID[0], GRID[1])
    assert inside == {"time_outside_grid_s": 0.0, "beyond_grid_altitude_m": 0.0, "beyond_grid_airspeed_m_s": 0.0}


def _record(name, horizontal, vertical=1.0, h=3000.0, v=200.0, outside=0.0):
    return {"maneuver": name, "altitude_m": h, "airspeed_m_s": v, "max_horizontal_distance_m": horizontal,
            "max_vertical_distance_m": vertical, "time_outside_grid_s": outside}  # fmt: skip


def test_summary_against_the_paper():
    records = [_record("maneuver_1", x, h=1000.0 * k) for k, x in enumerate([10.0, 20.0, 60.0, 101.0], 1)]
    records += [_record("maneuver_3", x, outside=o) for x, o in [(5.0, 0.0), (14.0, 2.0), (16.0, 0.0)]]
    s = fm.summarize(records)
    m1, m3 = s["maneuver_1"], s["maneuver_3"]
    assert m1["max_horizontal_distance_m"] == 101.0 and m1["median_horizontal_distance_m"] == pytest.approx(40.0)
    assert m1["worst_condition"] == {"altitude_m": 4000.0, "airspeed_m_s": 200.0}
    assert m1["flights_below_paper"] == 3 and not m1["all_below_paper"] and m1["median_below_half_paper"]
    assert m3["all_below_paper"] and m3["median_below_half_paper"] and m3["flights_left_grid"] == 1  # 14 < 15
    assert "maneuver_2" not in s and "crab" not in s
    lines = fm.fidelity_summary_lines({"summary": s})
    assert len(lines) == 2 and "3 of 4" in lines[0]


def test_scaled_alpha_asks_for_the_same_lift_change():
    """At the paper's condition the paper's alpha; elsewhere the trim alpha plus the offset times
    the dynamic pressures' ratio, with the densities of the rigid body's atmosphere (Stevens &
    Lewis's: rho = 2.377e-3 (1 - 0.703e-5 h_ft)^4.14 slug/ft^3) computed here."""
    paper = ex.Setup(rb_params=None, pm_params=None, gains=None, rb_trim=None, pm_trim=None, dtype=jnp.float64, dt=0.01)
    assert ex.scaled_alpha(paper, 0.04) == 0.04
    from jaxflight import f16

    rb = f16.default_params()

    class At(ex.Setup):
        rb_alpha = 0.1

    s = At(rb_params=rb, pm_params=None, gains=None, rb_trim=None, pm_trim=None, dtype=jnp.float64, dt=0.01,
           altitude=9000.0, airspeed=150.0, paper_alpha=0.03)  # fmt: skip
    rho = lambda h: 2.377e-3 * (1.0 - 0.703e-5 * h / 0.3048) ** 4.14 * 515.3788  # noqa: E731  kg/m^3
    q_ratio = (rho(3000.0) * 200.0**2) / (rho(9000.0) * 150.0**2)
    assert ex.scaled_alpha(s, 0.045) == pytest.approx(0.1 + 0.015 * q_ratio, rel=1e-6)


def test_away_from_the_paper_the_altitude_loop_asks_for_the_same_lift_per_metre():
    """``scaled_gains`` multiplies the altitude loop's two gains and nothing else; a setup at 9 km,
    150 m/s flies the shipped gains with those two times the dynamic pressures' ratio, with the
    densities of the rigid body's atmosphere (Stevens & Lewis's formula, computed here); at the
    paper's condition the shipped gains as they are."""
    from jaxflight.autopilot import GAIN_NAMES, default_gains

    g = default_gains()
    s = ex.scaled_gains(g, 2.5)
    for name in GAIN_NAMES:
        want = 2.5 * float(getattr(g, name)) if name in ("k_h", "k_h_i") else float(getattr(g, name))
        assert float(getattr(s, name)) == pytest.approx(want, rel=1e-15), name
    rho = lambda h: 2.377e-3 * (1.0 - 0.703e-5 * h / 0.3048) ** 4.14 * 515.3788  # noqa: E731  kg/m^3
    q_ratio = (rho(3000.0) * 200.0**2) / (rho(9000.0) * 150.0**2)
    away = ex.setup(altitude=9000.0, airspeed=150.0)
    for name in GAIN_NAMES:
        want = q_ratio * float(getattr(g, name)) if name in ("k_h", "k_h_i") else float(getattr(g, name))
        assert float(getattr(away.gains, name)) == pytest.approx(want, rel=1e-6), name
    paper = ex.setup()
    assert all(float(getattr(paper.gains, n)) == float(getattr(g, n)) for n in GAIN_NAMES)


def test_a_folder_of_another_map_refused(tmp_path):
    folder = tmp_path / "conditions"
    folder.mkdir()
    first = fm.conditions(*GRID)[0]
    (folder / f"{first.name}.json").write_text(json.dumps({"key": "0123456789abcdef", "records": []}))
    with pytest.raises(ValueError, match="holds a fidelity map of other params"):
        fm.fidelity_map(tmp_path, progress=lambda *a: pytest.fail("nothing may be flown"))


def test_cli_refusals(tmp_path, capsys):
    assert cli.main(["fidelity", str(tmp_path / "missing.json"), "--out", str(tmp_path / "m"), "--quiet"]) == 2
    assert "is not a file" in capsys.readouterr().err
    record = pm.condition_record(pm.calibrated_params(3000.0, 200.0), 3000.0, 200.0, {"source": "test"})
    one = pm.save_calibration(tmp_path / "one.json", [record])
    assert cli.main(["fidelity", str(one), "--out", str(tmp_path / "m"), "--quiet"]) == 2
    assert "a schedule needs at least 2 of each" in capsys.readouterr().err
    assert cli.main(["fidelity", "--dt", "0.03", "--out", str(tmp_path / "m"), "--quiet"]) == 2
    assert "must divide" in capsys.readouterr().err


@pytest.mark.slow
def test_map_resumes_after_sigkill_and_matches_the_study(tmp_path):
    """``jaxflight fidelity`` of a 2 x 2 calibration file (the shipped nodes at 3-5 km, 200-250 m/s),
    SIGKILLed after its first conditions and run again: the conditions written before the kill are
    kept as they were and not flown again; the map's flights at the paper's condition are the
    study's (``study.run``, another entry point)."""
    nodes = [(h, v) for h in (3000.0, 5000.0) for v in (200.0, 250.0)]
    records = [pm.condition_record(pm.calibrated_params(h, v), h, v, {"source": "the shipped nodes"}) for h, v in nodes]
    calibration = pm.save_calibration(tmp_path / "grid.json", records)
    out = tmp_path / "map"
    command = [sys.executable, "-m", "jaxflight.cli", "fidelity", str(calibration), "--out", str(out), "--quiet"]
    assert os.environ.get("JAX_COMPILATION_CACHE_DIR"), "tests/conftest.py sets the session's compilation cache"
    process = subprocess.Popen(command, env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while len(list((out / "conditions").glob("*.json"))) < 2 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    total = len(fm.conditions((3000.0, 5000.0), (200.0, 250.0)))
    before = {p.name: p.read_bytes() for p in (out / "conditions").glob("*.json")}
    assert 2 <= len(before) < total, "the kill came after the map had finished"
    assert not (out / "fidelity.json").exists()
    done = subprocess.run(command, env=dict(os.environ), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "below the paper's 100 m in" in done.stdout
    for name, data in before.items():
        assert (out / "conditions" / name).read_bytes() == data
    doc = json.loads((out / "fidelity.json").read_text())
    assert doc["conditions_flown_this_run"] == total - len(before)
    assert len(list((out / "conditions").glob("*.json"))) == total
    for f in ("fidelity.md", "fidelity_maneuver_1.png", "fidelity_maneuver_2.png", "fidelity_maneuver_3.png", "fidelity_approaches.png"):
        assert (out / f).stat().st_size > 0
    assert {(r["altitude_m"], r["airspeed_m_s"]) for r in doc["records"] if r["kind"] == "off_node"} == {(4000.0, 225.0)}
    assert all(r["point_mass_status"] in (0, 2) and r["rigid_body_status"] == 0 for r in doc["records"])
    study = ex.run(("maneuver_1", "maneuver_2", "maneuver_3"), params=pm.load_schedule(calibration, jnp.float64))
    from jaxflight.study import path_differences

    for name in ("maneuver_1", "maneuver_2", "maneuver_3"):
        a, b = study[name]["rigid_body"].path, study[name]["point_mass"].path
        want = path_differences(a.x, a.y, a.h, b.x, b.y, b.h)
        got = next(r for r in doc["records"] if r["maneuver"] == name and (r["altitude_m"], r["airspeed_m_s"]) == (3000.0, 200.0))
        for key in ("max_horizontal_distance_m", "max_vertical_distance_m", "rms_horizontal_distance_m"):
            assert got[key] == pytest.approx(want[key], rel=1e-9)
        # the paper's condition is this grid's corner: maneuver 2's descent (to about 2,300 m) leaves it below
        assert got["beyond_grid_altitude_m"] == pytest.approx(max(0.0, 3000.0 - float(np.min(b.h))), abs=1e-6)
    assert next(r for r in doc["records"] if r["maneuver"] == "maneuver_2" and r["altitude_m"] == 3000.0
                and r["airspeed_m_s"] == 200.0)["time_outside_grid_s"] > 10.0  # fmt: skip


@pytest.mark.slow
def test_maneuver_3_at_low_dynamic_pressure_is_the_papers_maneuver():
    """Maneuver 3 (altitude hold from alpha = 0) at 9 km, 150 m/s, where the dynamic pressure is
    3.5 times lower than the paper's: with the altitude loop scaled, the rigid body's dip and
    overshoot are within a factor of 2 of its own at the paper's condition (flown here too).
    Unscaled, the loop tuned at 3 km, 200 m/s swings it about 190 m down and 130 m up."""

    def excursion(s):
        path = ex.run_maneuvers(s, ("maneuver_3",))["maneuver_3"]["rigid_body"].path
        return s.altitude - float(np.min(path.h)), float(np.max(path.h)) - s.altitude

    dip0, rise0 = excursion(ex.setup())
    dip, rise = excursion(ex.setup(altitude=9000.0, airspeed=150.0))
    assert 10.0 < dip0 and 0.0 < rise0
    assert dip0 / 2 < dip < 2 * dip0 and rise < 2 * rise0, (dip0, rise0, dip, rise)
