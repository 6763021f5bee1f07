"""The comparison study and ``jaxflight reproduce`` (jaxflight.study)."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from jaxflight import cli, f16
from jaxflight import point_mass as pm
from jaxflight import study
from jaxflight.study import _plots

RUN = ("alpha", "maneuver_3", "crab", "wing_low")
"""What the tests run; notebooks/comparison.ipynb runs the same (one compilation, shared
through the session's persistent cache)."""


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "results"
    metrics = study.reproduce(out, only=RUN, progress=False)
    return out, metrics


@pytest.fixture(scope="module")
def histories(produced):
    # the same runs again, in memory (compiled already by the fixture above)
    return study.run(RUN)


def test_first_order_lag_figures_are_exact():
    tau, dt = 0.4, 0.001
    t = np.arange(0.0, 10.0, dt)
    y = np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / tau), 0.0)
    m = study.step_metrics(t, y, 1.0, 1.0, tau=tau)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=2 * dt)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50.0), abs=2 * dt)
    assert m["overshoot_pct"] == 0.0 and m["lag_rms_pct"] < 1e-9
    assert m["steady_state_error_pct"] < 1e-6


def test_second_order_overshoot_is_the_textbook_one():
    zeta, wn, dt = 0.5, 4.0, 0.0005
    t = np.arange(0.0, 12.0, dt)
    wd = wn * math.sqrt(1 - zeta**2)
    s = t - 1.0
    y = np.where(s >= 0, 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * s)), 0.0)
    m = study.step_metrics(t, y * 2.0 + 3.0, 1.0, 5.0)
    assert m["overshoot_pct"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-4)


@pytest.mark.slow
def test_metrics_json_has_the_documented_layout(produced):
    out, metrics = produced
    on_disk = json.loads((out / "metrics.json").read_text())
    assert set(on_disk["maneuvers"]) == {"maneuver_3", "crab", "wing_low"}
    for m in on_disk["maneuvers"].values():
        for key in ("max_horizontal_distance_m", "rms_horizontal_distance_m", "max_vertical_distance_m",
                    "rms_vertical_distance_m", "final_heading_difference_deg"):  # fmt: skip
            assert isinstance(m[key], float) and math.isfinite(m[key])
    rb = on_disk["steps"]["alpha"]["rigid_body"]
    for key in ("rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_pct"):
        assert isinstance(rb[key], float)
    assert on_disk["settings"]["dt_s"] == 0.01 and on_disk["settings"]["experiments"] == list(RUN)
    # the comparison flies the shipped calibration; the same maneuvers with Table 1 come beside it
    assert on_disk["settings"]["tables"] == "calibrated"
    paper = on_disk["maneuvers_paper_tables"]
    assert set(paper) == set(on_disk["maneuvers"])
    assert paper["maneuver_3"]["max_horizontal_distance_m"] != on_disk["maneuvers"]["maneuver_3"]["max_horizontal_distance_m"]
    # units stated, and no float noise: at most 12 significant digits
    assert on_disk["units"]["*_m"] == "m" and "steps.*.command" in on_disk["units"]
    import re

    digits = [len(re.sub(r"[^0-9]", "", m.split("e")[0]).lstrip("0")) for m in re.findall(r"-?\d+\.\d+(?:e-?\d+)?", (out / "metrics.json").read_text())]
    assert max(digits) <= 12, max(digits)


@pytest.mark.slow
def test_checks_say_what_they_measured(produced):
    _, metrics = produced
    (check,) = [c for c in metrics["checks"] if c["what"].startswith("maneuver_3")]
    assert check["value"] == metrics["maneuvers"]["maneuver_3"]["max_horizontal_distance_m"]
    assert check["holds"] == (check["value"] <= 30.0)


@pytest.mark.slow
def test_report_shows_every_figure_and_the_paper_figures(produced):
    out, metrics = produced
    report = (out / "report.md").read_text()
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs, "no figures written"
    for name in pngs:
        assert f"]({name})" in report
        assert (out / name).stat().st_size > 15_000  # a drawn figure, not an empty canvas
    assert "about 30" in report and "1.15 deg" in report
    assert "issue" not in report.lower()  # the project's internal issue numbers mean nothing to a reader
    m3 = metrics["maneuvers"]["maneuver_3"]
    assert f"{m3['max_horizontal_distance_m']:.1f}" in report
    if m3["max_horizontal_distance_m"] > 30.0:
        assert "Falling short" in report


@pytest.mark.slow
def test_every_figure_says_its_tables_dtype_and_wind_and_the_replays_are_listed(produced):
    from PIL import Image
    from pyacmi import Acmi

    out, _ = produced
    report = (out / "report.md").read_text()
    for png in sorted(out.glob("fig*.png")):
        with Image.open(png) as image:
            caption = image.info["Description"]  # the line drawn at the figure's foot, also in the PNG's text
        assert "float64, dt = 0.01 s" in caption and "wind: " in caption, (png.name, caption)
        if png.name.startswith("fig02"):
            assert "point mass" not in caption  # the engine alone
        else:
            assert "point mass: the shipped calibration" in caption, (png.name, caption)
        assert ("10 m/s steady crosswind from the east" in caption) == png.name.startswith("fig3"), (png.name, caption)
    replays = sorted((out / "tacview").glob("*.acmi"))
    assert [p.stem for p in replays] == sorted(n for n in RUN if n != "engine")
    for path in replays:
        assert f"](tacview/{path.name})" in report
        acmi = Acmi()
        acmi.load_acmi(filepath=str(path))
        assert sorted(o.name for o in acmi.objects.values()) == ["F-16 point mass", "F-16 rigid body"]


def test_fig2_has_one_legend_below_its_axes(monkeypatch, tmp_path):
    """Fig. 2's twin axes drew two legends, one over the other and over the command line."""
    import matplotlib.pyplot as plt

    from jaxflight.study import _plots

    kept = []
    monkeypatch.setattr(plt, "close", kept.append)
    t = np.linspace(0.0, 10.0, 101)
    r = {"time": t, "power_command": np.where(t > 1, 100.0, 50.0), "power": np.minimum(100.0, 50 + 10 * t),
         "thrust": 4e4 + 0 * t, "mach": 0.62}  # fmt: skip
    _plots.engine(tmp_path, r, _plots.caption(None, "float64", 0.01, "none"))
    (fig,) = kept
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["power command P1 (%)", "power state P3 (%)", "thrust (kN)"]
    fig.canvas.draw()
    box = legend.get_window_extent()
    assert all(box.y1 <= ax.get_window_extent().y0 + 1 for ax in fig.axes)  # below the axes, not over a curve


@pytest.mark.slow
def test_maneuver_3_holds_altitude_and_returns_to_heading_zero(histories):
    for model in ("rigid_body", "point_mass"):
        p = histories["maneuver_3"][model].path
        assert int(histories["maneuver_3"][model].status) == 0
        assert abs(float(p.h[-1]) - 3000.0) < 5.0
        assert abs(math.degrees(float(p.psi[-1]))) < 2.0
        assert math.degrees(float(np.max(p.psi))) == pytest.approx(30.0, abs=2.0)


@pytest.mark.slow
def test_altitude_hold_finds_each_models_trim_alpha(histories):
    # the loop starts from alpha = 0; at the end (wings level again, 3000 m) each model must fly at
    # the alpha of its own level trim, found here independently by the trim routines
    # (the study flies the calibrated point-mass tables, which trim 0.19 deg below Table 1)
    params, p = f16.default_params(), pm.calibrated_params()
    rb_alpha = float(f16.air_data(params, f16.trim(params, 200.0, 3000.0).state).alpha)
    pm_alpha = float(pm.trim(p, 200.0, 3000.0).command.alpha)
    for model, alpha in (("rigid_body", rb_alpha), ("point_mass", pm_alpha)):
        a = histories["maneuver_3"][model].path.alpha[-1]
        assert float(a) == pytest.approx(alpha, abs=math.radians(0.1))


@pytest.mark.slow
def test_crab_points_into_the_wind_and_wing_low_along_the_runway(histories):
    crab, wing = histories["crab"], histories["wing_low"]
    late = crab["point_mass"].time >= 20.0
    # crab: no sideslip against the air, nose into the wind (from the east: heading east of north)
    assert np.max(np.abs(np.degrees(crab["point_mass"].path.beta_eff[late]))) < 0.05
    assert np.max(np.abs(np.degrees(crab["rigid_body"].path.beta_eff[late]))) < 1.0
    beta_crab, heading, _ = study.crab_sideslip(200.0, -10.0)
    assert heading == pytest.approx(math.asin(10.0 / 200.0), rel=1e-12) and beta_crab == -heading
    crab_heading = np.degrees(crab["rigid_body"].trajectory.state.aircraft.psi[late])
    assert np.mean(crab_heading) == pytest.approx(math.degrees(heading), abs=0.5)  # 2.87 deg
    # wing-low: the body along the runway, the crosswind taken as sideslip, banked into the wind (right wing down)
    wing_heading = np.degrees(wing["rigid_body"].trajectory.state.aircraft.psi[late])
    assert abs(np.mean(wing_heading)) < 0.75 and np.max(np.abs(wing_heading)) < 2.0
    assert np.min(np.degrees(wing["point_mass"].path.beta_eff[late])) > 2.0
    assert np.min(np.degrees(wing["point_mass"].path.phi[late])) > 5.0
    for r in (crab, wing):  # both follow the glide path and stay near the centreline
        for model in ("rigid_body", "point_mass"):
            p = r[model].path
            assert abs(float(p.h[-1]) - float(r["schedule"].altitude[-1])) < 5.0
            assert np.max(np.abs(p.y)) < 100.0


@pytest.mark.slow
def test_the_output_folder_has_the_usual_permissions(produced):
    """Not the private 0700 of a temporary folder: 0777 less the umask, like any folder made here."""
    out, _ = produced
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask


@pytest.mark.slow
def test_a_second_run_replaces_the_first(produced, tmp_path):
    out, _ = produced
    before = (out / "metrics.json").stat().st_mtime_ns
    study.reproduce(out, only=("engine",), progress=False)
    assert (out / "metrics.json").stat().st_mtime_ns != before
    assert sorted(p.name for p in out.glob("*.png")) == ["fig02_engine_step.png"]
    assert not list(out.parent.glob(f".{out.name}.*"))  # no staging or old folders left


def test_a_foreign_folder_is_refused_and_untouched(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--only", "engine", "--quiet"]) == 2
    assert "was not written by jaxflight reproduce" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--only", "maneuver_9"], "unknown experiment(s) maneuver_9"),
        (["--dt", "0.125"], "would make the integration unstable"),
        (["--dt", "0.03"], "must divide the experiments' times"),
    ],
)
def test_bad_options_exit_nonzero_with_a_message(tmp_path, capsys, args, message):
    out = tmp_path / "res"
    assert cli.main(["reproduce", "--out", str(out), "--quiet", *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_unknown_tables_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["reproduce", "--out", str(tmp_path / "res"), "--tables", "mine"])
    assert exit_.value.code == 2 and "invalid choice: 'mine'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown tables 'mine'; choose from calibrated, paper"):
        study.reproduce(tmp_path / "res", tables="mine")
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_an_interrupted_run_leaves_nothing_that_looks_finished(produced, monkeypatch, tmp_path):
    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(_plots, "engine", boom)
    out = tmp_path / "res"
    with pytest.raises(KeyboardInterrupt):
        study.reproduce(out, only=("engine",), progress=False)
    assert not list(tmp_path.iterdir())
    # and an earlier complete result is kept as it was
    done, _ = produced
    before = sorted(p.name for p in Path(done).iterdir())
    with pytest.raises(KeyboardInterrupt):
        study.reproduce(done, only=("engine",), progress=False)
    assert sorted(p.name for p in Path(done).iterdir()) == before


@pytest.mark.slow
def test_maneuvers_of_ones_own_start_and_fly_as_maneuver_1(histories):
    """A maneuver given by its commands (calibrate.validate's ``commands``) gets maneuver 1's
    start, autopilot states and calm air, and only the schedule it was given; an unknown name
    without commands is refused."""
    import jax

    from jaxflight.study import _experiments as ex

    s = histories["_setup"]
    m1 = ex._maneuver_inputs(s, "maneuver_1")
    channels = {k: v for k, v in m1[0].items() if k != "speed"}
    mine = ex._maneuver_inputs(s, "mine", {"mine": channels})
    assert mine[0] == m1[0] and mine[5:] == m1[5:]
    for a, b in zip(mine[1:5], m1[1:5]):
        assert jax.tree.all(jax.tree.map(lambda u, v: bool(np.all(np.asarray(u) == np.asarray(v))), a, b))
    other = ex._maneuver_inputs(s, "maneuver_1", {"mine": {"alpha": 0.1}})  # a given maneuver changes no other
    assert other[0] == m1[0]
    with pytest.raises(KeyError, match=r"unknown maneuver\(s\) \['nope'\]"):
        ex.run_maneuvers(s, ("maneuver_1", "nope"))


def test_a_step_flown_longer_is_cut_to_its_length_and_keeps_only_its_own_problems():
    """The step responses are flown as long as the maneuvers (one compiled program for both) and
    cut to STEP_DURATION: the cut keeps the states up to it, and a problem met after it is none."""
    from jaxflight import integrate
    from jaxflight.autopilot import ClosedLoopResult
    from jaxflight.study import _experiments as ex

    n, keep, dt = 100, 40, 0.1
    time = np.arange(n + 1) * dt
    path = {"h": 3000.0 + time}
    for status_time, kept in ((7.5, 3), (2.5, 3)):  # a problem at 7.5 s (after the cut at 4 s), at 2.5 s (before)
        traj = integrate.Trajectory(time=time, state={"x": time * 2.0}, control={"u": time[:-1]},
                                    status=np.int32(3), status_time=np.float64(status_time))  # fmt: skip
        cut = ex._until(ClosedLoopResult(trajectory=traj, path=path, commands={"alpha": time * 0.0}), keep)
        assert cut.time.shape == (keep + 1,) and cut.time[-1] == pytest.approx(4.0)
        assert np.array_equal(cut.trajectory.state["x"], time[: keep + 1] * 2.0)
        assert cut.trajectory.control["u"].shape == (keep,) and cut.path["h"].shape == (keep + 1,)
        assert cut.commands["alpha"].shape == (keep + 1,)
        if status_time > keep * dt:
            assert int(cut.status) == 0 and np.isnan(cut.trajectory.status_time)
        else:
            assert int(cut.status) == kept and cut.trajectory.status_time == status_time


@pytest.mark.slow
def test_a_step_response_is_the_flight_of_its_own_length(histories):
    """The study flies the alpha step for 65 s and keeps 12 s: the same as flying 12 s."""
    from jaxflight.autopilot import fly_rigid_body, schedule
    from jaxflight.study import _experiments as ex

    s = ex.setup()
    alpha = float(f16.air_data(s.rb_params, s.rb_trim.state).alpha)
    sched = schedule(ex.STEP_DURATION, s.dt, alpha=[(0.0, alpha), (ex.STEP_TIME, ex.STEP_TARGETS["alpha"])], beta=0.0,
                     phi=0.0, speed=200.0, thrust=float(f16.outputs(s.rb_params, s.rb_trim.state, s.rb_trim.controls).thrust))  # fmt: skip
    direct = fly_rigid_body(s.rb_params, s.gains, s.rb_trim.state, sched, dt=s.dt)
    kept = histories["alpha"]["rigid_body"]
    assert kept.time.shape == direct.time.shape and kept.time[-1] == pytest.approx(ex.STEP_DURATION)
    assert int(kept.status) == int(direct.status) == 0
    for name in ("alpha", "V", "h", "x"):
        np.testing.assert_allclose(getattr(kept.path, name), np.asarray(getattr(direct.path, name)), rtol=1e-10, atol=1e-9)
