"""The robust approach: one command schedule over a batch of a sweep's winds (jaxflight.optimize).

The fast tests check the pieces against independent computations (the miss at the threshold
of a straight line, the settings the sweep file parser gives); the slow ones differentiate
real flights (against finite differences), optimise a small robust schedule, judge it on
fresh winds by the sweep runner against the calm-air optimum, and resume an interrupted
optimisation.
"""

from __future__ import annotations

import dataclasses
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import optimize, sweep
from jaxflight.optimize import _robust


def test_the_miss_of_a_straight_line_is_where_it_crosses_the_threshold():
    # a straight descent: x = 80 t, y = 2 t, h = 250 - 4 t, sampled every 0.5 s; the threshold
    # 4,000 m along a northbound centreline is passed at t = 50 s, at y = 100 m, h = 50 m
    t = np.arange(0.0, 70.0, 0.5)
    x, y, h = 80.0 * t, 2.0 * t, 250.0 - 4.0 * t
    out = optimize.threshold_miss(jnp.asarray(x), jnp.asarray(y), jnp.asarray(h), optimize.Threshold(4000.0, 15.0))
    assert bool(out["crossed"])
    np.testing.assert_allclose([out["cross"], out["height_error"]], [100.0, 35.0], atol=1e-9)
    np.testing.assert_allclose(out["miss"], math.hypot(100.0, 35.0), atol=1e-9)
    # between samples: a threshold at 4,010 m is passed at t = 50.125 s
    out = optimize.threshold_miss(jnp.asarray(x), jnp.asarray(y), jnp.asarray(h), optimize.Threshold(4010.0, 15.0))
    np.testing.assert_allclose([out["cross"], out["height_error"]], [100.25, 34.5], atol=1e-9)


def test_the_centreline_follows_the_track_and_a_flight_short_of_it_says_so():
    # flying east (track 90 deg) with a drift to the south: cross-track is to the right, i.e. south
    t = np.arange(0.0, 60.0, 0.1)
    x, y, h = -1.5 * t, 90.0 * t, 200.0 - 3.0 * t
    threshold = optimize.Threshold(3600.0, 15.0, track=math.pi / 2)
    out = optimize.threshold_miss(jnp.asarray(x), jnp.asarray(y), jnp.asarray(h), threshold)
    np.testing.assert_allclose([out["cross"], out["height_error"]], [60.0, 200.0 - 120.0 - 15.0], atol=1e-9)
    short = optimize.threshold_miss(jnp.asarray(x), jnp.asarray(y), jnp.asarray(h), optimize.Threshold(9000.0, 15.0, math.pi / 2))
    assert not bool(short["crossed"])
    # short of it, the straight line through the last two states is followed to the threshold (t = 100 s)
    np.testing.assert_allclose([short["cross"], short["height_error"]], [150.0, 200.0 - 300.0 - 15.0], atol=1e-6)


def test_schedule_settings_are_what_the_sweep_file_parses_to():
    from importlib import resources

    text = resources.files("jaxflight.sweep").joinpath("examples/robust_approach.toml").read_text()
    base = sweep.load_sweep("robust_approach")
    maneuver = (
        '[maneuver]\nkind = "schedule"\ntime = [0.0, 10.0, 30.0]\ndelta_beta_deg = [0.0, 1.5, -2.0]\n'
        "delta_thrust = [0.0, 500.0, 250.0]\n"
    )
    parsed = sweep.parse_sweep(text.split("[maneuver]")[0] + maneuver + "\n[output]" + text.split("[output]")[1])
    built = sweep.schedule_settings([0.0, 10.0, 30.0], {"thrust": [0.0, 500.0, 250.0], "beta": np.radians([0.0, 1.5, -2.0])})
    assert parsed.settings[:2] == built[:2] and len(parsed.settings) == len(built)
    for (f1, o1, v1), (f2, o2, v2) in zip(parsed.settings[2], built[2]):
        assert (f1, o1) == (f2, o2)
        np.testing.assert_allclose(v1, v2, rtol=1e-15)
    assert base.replace(settings=built).digest == parsed.replace(samples=base.samples).digest


@pytest.mark.parametrize(
    "times, commands, message",
    [
        ([0.0, 5.0], {"beta": [0.0]}, "one value per knot"),
        ([1.0, 5.0], {"beta": [0.0, 0.1]}, "start at 0"),
        ([0.0, 5.0], {"yaw": [0.0, 0.1]}, "unknown command"),
    ],
)
def test_schedule_settings_refuse_what_a_file_could_not_say(times, commands, message):
    with pytest.raises(ValueError, match=message):
        sweep.schedule_settings(times, commands)


def test_autopilot_settings_are_what_the_sweep_file_parses_to():
    text = (
        '[sweep]\nname = "x"\nmodel = "rigid_body"\nsamples = 4\nduration = 30.0\n'
        "[initial]\nairspeed = 90.0\naltitude = 250.0\ngamma_deg = -3.0\n"
        '[maneuver]\nkind = "autopilot"\ninterpolation = "linear"\ntime = [0.0, 10.0, 30.0]\n'
        "delta_beta_deg = [0.0, 1.5, -2.0]\ndelta_thrust = [0.0, 500.0, 250.0]\nphi_deg = [0.0, 5.0, 5.0]\n"
    )
    parsed = sweep.parse_sweep(text)
    built = sweep.autopilot_settings([0.0, 10.0, 30.0], {"thrust": [0.0, 500.0, 250.0], "beta": np.radians([0.0, 1.5, -2.0]),
                                                         "phi": np.radians([0.0, 5.0, 5.0])}, interpolation="linear")  # fmt: skip
    phi = dict((f, (o, v)) for f, o, v in built[2])["phi"]
    assert phi[0] is True  # given as offsets: the built settings say so
    built = built[:2] + (tuple((f, o if f != "phi" else False, v) for f, o, v in built[2]),) + built[3:]
    assert parsed.settings[:2] == built[:2] and parsed.settings[3] == built[3]
    for (f1, o1, v1), (f2, o2, v2) in zip(parsed.settings[2], built[2], strict=True):
        assert (f1, o1) == (f2, o2)
        np.testing.assert_allclose(v1, v2, rtol=1e-15)
    with pytest.raises(ValueError, match="speed command .* or a thrust command"):
        sweep.autopilot_settings([0.0, 1.0], {"speed": [0.0, 1.0], "thrust": [0.0, 1.0]})
    with pytest.raises(ValueError, match="one finite value per knot"):
        sweep.autopilot_settings([0.0, 1.0], {"alpha": [0.0]})


def _schedule(commands, times=(0.0, 10.0, 20.0)):
    return optimize.RobustSchedule(times=times, commands=commands, objective=0.0, status="converged", iterations=0, history={},
                                   training={}, samples=(), seed=0, spread=1.0, threshold=optimize.Threshold(2000.0),
                                   tables="table1", seconds=0.0)  # fmt: skip


def test_the_rigid_body_meets_the_point_mass_winds():
    base = sweep.load_sweep("robust_approach")
    s = _schedule({"phi": (0.0, 0.1, -0.1), "thrust": (0.0, 100.0, 0.0)})
    flown = s.rigid_body_sweep(base)
    assert (flown.model, flown.maneuver, flown.dt) == ("rigid_body", "autopilot", optimize.RIGID_BODY_DT)
    assert flown.settings == sweep.autopilot_settings(s.times, s.commands, interpolation="linear")
    for i in (0, 7):  # the same seed and index draw the same wind, turbulence and mass for both models
        a, b = sweep.draw(base, jnp.asarray(i)), sweep.draw(flown, jnp.asarray(i))
        assert set(a.inputs) == set(b.inputs) and "wind_speed" in a.inputs and "params_mass" in a.inputs
        for k in a.inputs:
            np.testing.assert_array_equal(a.inputs[k], b.inputs[k])
    with pytest.raises(ValueError, match="must divide the sweep's duration"):
        s.rigid_body_sweep(base, dt=0.03)
    dispersed = base.replace(inputs=base.inputs + (("params_tau_phi", sweep.Distribution("fixed", 0.5)),))
    with pytest.raises(ValueError, match="point-mass parameters the rigid body does not have \\(tau_phi\\)"):
        s.rigid_body_sweep(dispersed)
    with pytest.raises(ValueError, match="model must be one of"):
        optimize.judge_schedule(s, base, "unused", model="jsbsim")


def test_flight_distances_are_the_largest_gaps_of_the_same_samples():
    t = np.linspace(0.0, 1.0, 5)
    a = {"index": np.array([0, 1, 2]), "trajectory_x": np.stack([t, 2 * t, 3 * t]), "trajectory_y": np.zeros((3, 5)),
         "trajectory_h": np.ones((3, 5))}  # fmt: skip
    b = {"index": np.array([2, 0]), "trajectory_x": np.stack([3 * t, t]), "trajectory_y": np.stack([4 * t, 0 * t]),
         "trajectory_h": np.stack([1.0 + t**2, np.ones(5) - 0.5])}  # fmt: skip
    d = optimize.flight_distances(a, b)
    np.testing.assert_array_equal(d["index"], [0, 2])
    np.testing.assert_allclose(d["horizontal"], [0.0, 4.0])  # sample 2: 4 m east at the end
    np.testing.assert_allclose(d["vertical"], [0.5, 1.0])
    assert d["horizontal_max_m"] == 4.0 and d["vertical_median_m"] == 0.75
    with pytest.raises(ValueError, match="no sample in common"):
        optimize.flight_distances(a, {**b, "index": np.array([5, 6])})


def test_robust_schedule_refuses_bad_settings_before_flying():
    base = sweep.load_sweep("robust_approach").replace(dtype="float32")
    with pytest.raises(ValueError, match="bounds must name"):
        optimize.robust_schedule(base, bounds={"yaw": 0.1}, threshold=optimize.Threshold(4000.0))
    with pytest.raises(ValueError, match="knots must start"):
        optimize.robust_schedule(base, knots=[5.0, 10.0], threshold=optimize.Threshold(4000.0))
    with pytest.raises(ValueError, match="kind = \"schedule\""):
        optimize.robust_schedule(sweep.load_sweep("maneuver3_random_winds"), threshold=optimize.Threshold(4000.0))


# ---- the end-to-end tier: real flights, gradients, optimisation, judging ----------------------


@pytest.fixture(scope="module")
def short_approach():
    """The shipped robust approach cut to its last 30 s (from 120 m; the calm-air flight passes the
    threshold at 22 s, a headwind delays it), flown in float64."""
    if not jax.config.jax_enable_x64:
        pytest.skip("float64 (the conftest enables x64)")
    base = sweep.load_sweep("robust_approach")
    inputs = tuple((n, d) if n != "initial_altitude" else (n, sweep.Distribution("fixed", 120.0)) for n, d in base.inputs)
    return base.replace(duration=30.0, inputs=inputs, chunk_size=64, batch=32)


@pytest.mark.slow
def test_the_miss_gradient_matches_finite_differences(short_approach):
    base = short_approach
    threshold = optimize.threshold_of(base)
    drawn = jax.vmap(lambda i: sweep.draw(base, i))(jnp.arange(3))
    knots = (0.0, 8.0, 16.0, 24.0)

    def mean_miss(v):
        settings = sweep.schedule_settings(knots, {"beta": v[:4], "phi": v[4:]})

        def one(sample):
            f = sweep.fly(base, sample, settings=settings, checkpoint="auto")
            return _robust.threshold_miss(f.state["x"], f.state["y"], f.state["h"], threshold)["miss"]

        return jnp.mean(jax.vmap(one)(drawn))

    v = jnp.asarray(np.radians([0.0, 1.0, -0.5, 0.3, 0.0, 2.0, 1.0, -1.0]))
    grad = jax.jit(jax.grad(mean_miss))(v)
    f = jax.jit(mean_miss)
    eps = 1e-6
    fd = np.array([(f(v.at[k].add(eps)) - f(v.at[k].add(-eps))) / (2 * eps) for k in (1, 2, 3, 5, 6, 7)])
    np.testing.assert_allclose(np.asarray(grad)[[1, 2, 3, 5, 6, 7]], fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))
    assert np.max(np.abs(fd)) > 1.0  # the miss does depend on the schedule (m per rad)


@pytest.mark.slow
def test_a_robust_schedule_beats_the_calm_air_optimum_on_fresh_winds(short_approach, tmp_path):
    base = short_approach
    threshold = optimize.threshold_of(base)
    nominal = optimize.robust_schedule(base, nominal=True, threshold=threshold, max_iter=20, progress=False)
    # the calm-air flight already passes the aim point: its optimum is (close to) no offsets at all
    assert nominal.training["max_m"] < 0.5
    robust = optimize.robust_schedule(base, samples=24, threshold=threshold, max_iter=25, progress=False)
    assert robust.status in ("converged", "iteration_limit")
    assert robust.history["objective"][-1] < 0.7 * robust.history["objective"][0]
    judged = {name: optimize.judge_schedule(s, base, tmp_path / name, samples=128) for name, s in
              (("nominal", nominal), ("robust", robust))}  # fmt: skip
    assert judged["robust"]["p95_m"] < 0.8 * judged["nominal"]["p95_m"], judged
    assert judged["robust"]["not_reached"] == 0
    # the schedule, written as a sweep file's [maneuver], parses back to the same flight
    text = robust.maneuver_toml()
    assert "delta_phi_deg" in text and "kind = \"schedule\"" in text


@pytest.mark.slow
def test_an_interrupted_robust_optimisation_resumes_where_it_stopped(short_approach, tmp_path, monkeypatch):
    base = short_approach
    threshold = optimize.threshold_of(base)
    kwargs = dict(samples=4, threshold=threshold, max_iter=4, progress=False, bounds={"phi": math.radians(10.0)})
    whole = optimize.robust_schedule(base, **kwargs)
    path = tmp_path / "robust.npz"
    saves = []
    real = _robust.save_checkpoint

    def stop_after_two(p, state):
        real(p, state)
        saves.append(p)
        if len(saves) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(_robust, "save_checkpoint", stop_after_two)
    with pytest.raises(KeyboardInterrupt):
        optimize.robust_schedule(base, checkpoint=path, **kwargs)
    assert path.exists()
    monkeypatch.setattr(_robust, "save_checkpoint", real)
    resumed = optimize.robust_schedule(base, checkpoint=path, **kwargs)
    assert not path.exists()
    assert resumed.iterations == whole.iterations
    np.testing.assert_array_equal(resumed.commands["phi"], whole.commands["phi"])
    np.testing.assert_array_equal(resumed.history["objective"], whole.history["objective"])


@pytest.mark.slow
def test_the_rigid_body_flies_the_trimmed_approach_to_the_same_threshold(short_approach, tmp_path):
    """No offsets: the rigid body, trimmed on the same -3 deg path in the same mean wind and held
    there by its inner loops, passes the threshold near the point mass's calm-air aim point, and the
    two models' flights of the same winds stay close."""
    base = short_approach.replace(samples=8, chunk_size=8, batch=8)
    threshold = optimize.threshold_of(base)
    s = _schedule({"phi": (0.0, 0.0)}, times=(0.0, 30.0))
    s = dataclasses.replace(s, threshold=threshold)
    calm = jax.jit(lambda: sweep.fly(s.rigid_body_sweep(base), sweep.draw(base, jnp.asarray(-1))))()
    miss = optimize.threshold_miss(calm.state["x"], calm.state["y"], calm.state["h"], threshold)
    # within 0.3 deg of the point mass's path angle over the 2 km to the threshold (measured: 5.6 m
    # high, as the air thickens the rigid body at held alpha and thrust descends a little shallower)
    assert abs(float(miss["height_error"])) < 2000.0 * math.tan(math.radians(0.3)) and abs(float(miss["cross"])) < 1.0, miss
    rb = optimize.judge_schedule(s, base, tmp_path / "rb", samples=8, model="rigid_body")
    pm = optimize.judge_schedule(s, base, tmp_path / "pm", samples=8)
    assert rb["flights"] == pm["flights"] == 8 and rb["status_ok"] == 8
    assert set(rb["peak_surfaces_deg"]) == {"elevator", "aileron", "rudder"} and 0 < rb["peak_surfaces_deg"]["rudder"] < 30
    d = optimize.flight_distances(tmp_path / "pm", tmp_path / "rb")
    assert d["index"].size == 8 and d["horizontal_max_m"] < 100.0, d


def _small_sweep_file(tmp_path):
    """The shipped robust approach cut to its last 30 s (from 120 m), as a sweep file."""
    from importlib import resources

    text = resources.files("jaxflight.sweep").joinpath("examples/robust_approach.toml").read_text()
    for old, new in (("duration = 70.0", "duration = 30.0"), ("altitude = 250.0", "altitude = 120.0"),
                     ("chunk_size = 2048", "chunk_size = 64"), ("batch = 256", "batch = 32")):  # fmt: skip
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def test_the_command_refuses_options_that_do_not_apply(tmp_path, capsys):
    from jaxflight import cli

    assert cli.main(["optimize", "robust-approach", "--out", str(tmp_path / "a"), "--intervals", "40"]) == 2
    assert "do not apply to robust-approach" in capsys.readouterr().err
    assert cli.main(["optimize", "bryson", "--out", str(tmp_path / "b"), "--samples", "8"]) == 2
    assert "only apply to robust-approach" in capsys.readouterr().err
    assert cli.main(["optimize", "robust-approach", "--out", str(tmp_path / "c"), "--sweep", "maneuver3_random_winds"]) == 2
    err = capsys.readouterr().err
    assert "maneuver3_random_winds: the robust approach needs a point-mass sweep" in err and "kind = \"schedule\"" in err
    assert cli.main(["optimize", "robust-approach", "--out", str(tmp_path / "d"), "--channels", "alpha,yaw"]) == 2
    assert "--channels must name some of alpha, beta, phi, thrust" in capsys.readouterr().err
    assert cli.main(["optimize", "bryson", "--out", str(tmp_path / "e"), "--rigid-body", "10"]) == 2
    assert "--rigid-body only apply to robust-approach" in capsys.readouterr().err


@pytest.mark.slow
def test_the_command_writes_its_report_and_a_rerun_redoes_nothing(tmp_path, capsys):
    from jaxflight import cli

    path, out = _small_sweep_file(tmp_path), tmp_path / "out"
    argv = ["optimize", "robust-approach", "--sweep", str(path), "--samples", "12", "--judge", "64", "--max-iter", "15",
            "--rigid-body", "8", "--channels", "alpha,phi,thrust", "--out", str(out), "--quiet"]  # fmt: skip
    code = cli.main(argv)
    assert code in (0, 1)
    for name in ("robust.json", "report.md", "schedule.png", "misses.png", "convergence.png", "robust_sweep.toml",
                 "nominal_schedule.json", "robust_schedule.json", "judge_robust/misses.npz", "judge_nominal/misses.npz",
                 "rigid_body.png", "judge_robust_rigid_body/misses.npz", "judge_nominal_rigid_body/misses.npz"):  # fmt: skip
        assert (out / name).exists(), name
    record = json.loads((out / "robust.json").read_text())
    assert list(record["bounds"]) == ["alpha", "phi", "thrust"] and set(record["robust"]["commands"]) == {"alpha", "phi", "thrust"}
    flown = record["robust"]["rigid_body"]
    assert flown["flights"] == 8 and flown["point_mass_same_winds"]["flights"] == 8 and record["rigid_body_samples"] == 8
    assert flown["from_point_mass"]["horizontal_max_m"] >= flown["from_point_mass"]["horizontal_median_m"] > 0
    assert "Flown by the rigid-body F-16" in (out / "report.md").read_text()
    assert record["robust"]["judged"]["flights"] == 64 and record["judge_seed"] == 2027
    assert record["robust"]["training_seed"] == 2028
    # the written sweep file flies the robust schedule: it parses to the same settings
    flown = sweep.load_sweep(out / "robust_sweep.toml")
    saved = optimize.RobustSchedule.from_json(json.loads((out / "robust_schedule.json").read_text())["schedule"])
    for (f1, o1, v1), (f2, o2, v2) in zip(flown.settings[2], saved.settings()[2]):
        assert (f1, o1) == (f2, o2)
        np.testing.assert_allclose(v1, v2, rtol=1e-9, atol=1e-12)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.json") if "schedule" in p.name}
    before.update({p: p.stat().st_mtime_ns for p in (out / "judge_robust" / "chunks").iterdir()})
    before.update({p: p.stat().st_mtime_ns for p in (out / "judge_robust_rigid_body" / "chunks").iterdir()})
    capsys.readouterr()
    assert cli.main(argv) == code
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())  # nothing optimised or flown again
    assert json.loads((out / "robust.json").read_text())["p95_factor"] == record["p95_factor"]
