"""Tests of the point-mass calibration: the initial guess against the rigid body's forces, the
time-constant fit, the loss's gradient against finite differences, checkpoint and resume
(SIGINT in-process, SIGKILL of a subprocess), and the calibration file."""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, f16
from jaxflight import point_mass as pm
from jaxflight.calibrate import _data, _fit
from jaxflight.calibrate._calibrate import calibrate_condition
from jaxflight.frames import body_to_wind
from jaxflight.point_mass import _file

H, V = 3000.0, 200.0


# --------------------------------------------------------------------------- initial guess


def test_wind_tunnel_guess_is_the_rigid_body_static_force_in_wind_axes():
    """Each table value equals the F-16's aerodynamic force (f16.outputs) at that alpha, beta, no rates,
    trim elevator, rotated into wind axes by E1 (a separately built rotation) and divided by q S."""
    params = _data.wind_tunnel_params(H, V, {"alpha": 0.4, "beta": 0.4, "phi": 0.45})
    rb = f16.default_params(jnp.float64)
    elevator = float(f16.trim(rb, V, H).state.elevator)
    alphas, betas = params.cl.row_axis.breakpoints, params.cl.col_axis.breakpoints

    @jax.jit
    def coefficients(a, b):
        z = jnp.zeros((), jnp.float64)
        x = f16.State(u=V * jnp.cos(a) * jnp.cos(b), v=V * jnp.sin(b), w=V * jnp.sin(a) * jnp.cos(b), p=z, q=z, r=z, phi=z,
                      theta=z, psi=z, x=z, y=z, h=z + H, power=z + 20.0, elevator=z + elevator, aileron=z, rudder=z)  # fmt: skip
        out = f16.outputs(rb, x, f16.Controls(z, z + elevator, z, z))
        wind_axes = body_to_wind(a, b) @ out.force_body / (out.dynamic_pressure * rb.wing_area)
        return -wind_axes[2], -wind_axes[0], -wind_axes[1]  # lift, drag, side force along -z, -x, -y

    for i, j in [(0, 0), (2, 3), (3, 5), (4, 1), (6, 6), (5, 2)]:
        cl, cd, cc = coefficients(jnp.asarray(alphas[i]), jnp.asarray(betas[j]))
        np.testing.assert_allclose([params.cl.values[i, j], params.cd.values[i, j], params.cc.values[i, j]], [cl, cd, cc],
                                   rtol=1e-10, atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("cg_shift", [0.0, 0.05])
def test_pitch_rate_lift_guess_is_the_rigid_body_lift_per_pitch_rate_at_moment_balance(cg_shift):
    """cl_q of the guess: the F-16's lift coefficient (f16.outputs, rotated into wind axes) per unit
    chord q / (2 V) with the elevator moved so that the pitching moment stays at its q = 0 value,
    by central differences in q, the elevator found here by Newton steps on the moment; also with
    the cg 5 % of the chord aft of the data's reference (C_m then gains C_Z (xcg_ref - xcg))."""
    rb = f16.default_params(jnp.float64)
    rb = rb.replace(xcg=rb.xcg + cg_shift)
    trim = f16.trim(rb, V, H)
    x0 = trim.state

    @jax.jit
    def lift_and_moment(q, elevator):
        x = x0.replace(q=q, p=jnp.zeros(()), r=jnp.zeros(()), elevator=elevator)
        out = f16.outputs(rb, x, f16.Controls(trim.controls.throttle, elevator, trim.controls.aileron, trim.controls.rudder))
        lift = -(body_to_wind(out.alpha, out.beta) @ out.force_body)[2] / (out.dynamic_pressure * rb.wing_area)
        return lift, out.moment_body[1], out.airspeed

    dm_de = jax.jit(jax.grad(lambda q, e: lift_and_moment(q, e)[1], argnums=1))
    e0 = x0.elevator
    _, m0, vt = lift_and_moment(jnp.zeros(()), e0)
    dq = 0.002  # rad/s
    lifts = []
    for q in (dq, -dq):
        e = e0
        for _ in range(4):
            e = e - (lift_and_moment(jnp.asarray(q), e)[1] - m0) / dm_de(jnp.asarray(q), e)
        lifts.append(float(lift_and_moment(jnp.asarray(q), e)[0]))
    want = (lifts[0] - lifts[1]) / (2 * float(rb.chord) * dq / (2 * float(vt)))
    alpha = float(f16.air_data(rb, x0).alpha)
    assert _data.pitch_rate_lift(rb, alpha, float(e0)) == pytest.approx(want, rel=1e-6)
    assert 15.0 < want < 35.0  # CZ_q about -30 per rad, less the elevator's share


def test_fit_second_order_lag_recovers_the_time_constants_of_a_simulated_bank_step():
    """A bank step of phi' = r, r' = ((phi_c - phi) / tau - r) / tau_rate flown here by RK4 (not the
    closed form the fit uses), from a banked start at rest, is fitted back to its tau and tau_rate."""
    dt, t_step = 0.01, 1.0
    t = np.arange(0.0, 6.0 + dt / 2, dt)
    for tau, rate, start, command in ((0.45, 0.12, 0.02, 0.8), (0.3, 0.3, -0.1, 0.5)):
        f = lambda x, c: np.array([x[1], ((c - x[0]) / tau - x[1]) / rate])  # noqa: E731, B023
        x, y = np.array([start, 0.0]), []
        for ti in t:
            y.append(x[0])
            c = command if ti >= t_step - 1e-9 else start
            k1 = f(x, c)
            k2 = f(x + dt / 2 * k1, c)
            k3 = f(x + dt / 2 * k2, c)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + dt * k3, c))
        got = _data.fit_second_order_lag(t, np.asarray(y), t_step)
        np.testing.assert_allclose(got, (tau, rate), rtol=0.01)
    with pytest.raises(ValueError, match="does not move"):
        _data.fit_second_order_lag(t, np.ones_like(t), 1.0)
    with pytest.raises(ValueError, match="edge of the searched"):  # a jump, no lag at all
        _data.fit_second_order_lag(t, np.where(t > 1.0 + 1e-9, 1.0, 0.0), 1.0)


def test_fit_lag_recovers_a_first_order_time_constant():
    t = np.arange(0, 6.0, 0.01)
    for tau in (0.23, 0.4, 0.81):
        y = np.where(t >= 1.0, 0.05 * (1.0 - np.exp(-(t - 1.0) / tau)), 0.0) + 0.02
        assert abs(_data.fit_lag(t, y, 1.0, span=5.0) - tau) < 0.005 * tau
    with pytest.raises(ValueError, match="does not move"):
        _data.fit_lag(t, np.ones_like(t), 1.0)


# --------------------------------------------------------------------------- the fit


# The design, duration and window of notebooks/calibration.ipynb, which runs on the same
# worker after this module (tests/conftest.py): the same shapes, so the persistent
# compilation cache compiles the training rollouts and the loss's gradient once for both.
NOTEBOOK_MEMBERS = ("turn_30", "turn_-45", "alpha_steps", "sideslip_2.5", "sideslip_5", "flat_turn_7.5")
NOTEBOOK_DURATION = 10.0  # s


def _tiny_members():
    members = {m.name: m for m in _data.design(0.0237)}
    return tuple(members[n] for n in NOTEBOOK_MEMBERS)


TINY = dict(window=2.5, save_every=10, iterations=(2, 3))


@pytest.fixture(scope="module")
def tiny_data():
    """Six closed-loop rigid-body rollouts of 10 s: coordinated turns, alpha steps, sideslip steps, a flat turn."""
    return _data.training_data(H, V, duration=NOTEBOOK_DURATION, members=_tiny_members())


@pytest.mark.slow
def test_calibration_loss_gradient_matches_central_differences(tiny_data):
    options = _fit.FitOptions(**TINY)
    w = _fit.windows(tiny_data, options)
    base = pm.default_params(jnp.float64, tables="wind").replace(cl_q=jnp.asarray(25.0, jnp.float64), tau_phi_rate=jnp.asarray(0.15, jnp.float64))
    scales = jax.tree.map(jnp.asarray, {"V": 0.1, "gamma": 1e-3, "psi": 1e-3, "x": 0.3, "y": 0.3, "h": 0.3})
    rng = np.random.default_rng(0)
    theta = jax.tree.map(lambda a: jnp.asarray(1e-3 * rng.standard_normal(a.shape)), _fit.initial_theta((7, 7)))
    weights = jnp.asarray(np.linspace(0.5, 1.0, w.coordinated.shape[0]))
    # the same compiled function gives the values for the differences
    loss = lambda th: float(_fit.loss_and_grad(th, base, w, weights, scales, options)[0])  # noqa: E731
    grad = _fit.loss_and_grad(theta, base, w, weights, scales, options)[1]
    eps = 1e-6
    # table values at and between breakpoints, the per-row corrections and the time constants
    for name, index in [("cl", (3, 3)), ("cl", (4, 3)), ("cd", (3, 4)), ("cc", (3, 5)), ("col_cl", (3,)), ("col_cc", (2,)),
                        ("log_tau", (0,)), ("log_tau", (1,)), ("log_tau", (2,)), ("cl_q", ()), ("log_tau_rate", ())]:  # fmt: skip
        plus = {**theta, name: theta[name].at[index].add(eps)}
        minus = {**theta, name: theta[name].at[index].add(-eps)}
        fd = (loss(plus) - loss(minus)) / (2 * eps)
        assert float(grad[name][index]) == pytest.approx(fd, rel=1e-5, abs=1e-7), (name, index)
    assert abs(float(grad["log_tau"][0])) > 1e-3  # the time constants are not invisible to the loss
    assert abs(float(grad["cl_q"])) > 1e-3  # nor the pitch-rate lift
    assert abs(float(grad["log_tau_rate"])) > 1e-4  # nor the bank-rate lag
    # another budget and learning rate: the same loss, from the same compiled program
    compiled = _fit._loss_and_grad._cache_size()
    # (and for a stride given as the window's length: the same windows)
    for other in (_fit.FitOptions(**{**TINY, "iterations": (7, 9), "learning_rate": 0.01}), _fit.FitOptions(**TINY, stride=2.5)):
        assert float(_fit.loss_and_grad(theta, base, w, weights, scales, other)[0]) == loss(theta)
        assert _fit._loss_and_grad._cache_size() == compiled


def test_windows_start_every_stride_and_hold_the_rigid_body_there():
    """Windows of 2.5 s cut from two synthetic 10-s rollouts whose every channel is the time
    itself plus the member's index: by default one starting every 2.5 s, with a stride of
    1.25 s one every 1.25 s (overlapping), each starting from and compared with the rollout
    at its own times."""
    t = np.arange(0, 1001) * _data.DT
    names = ("a", "b")
    keys = ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "power")
    path = {k: np.stack([t + i for i in range(2)]) for k in keys}
    commands = {k: np.stack([t + 10 * i for i in range(2)]) for k in ("alpha", "beta", "phi", "thrust")}
    data = _data.TrainingData(altitude=H, airspeed=V, names=names, coordinated=np.array([True, False]), time=t,
                              path=path, commands=commands, status=np.zeros(2, int))  # fmt: skip
    for stride, starts in ((None, [0.0, 2.5, 5.0, 7.5]), (2.5, [0.0, 2.5, 5.0, 7.5]), (1.25, [0.0, 1.25, 2.5, 3.75, 5.0, 6.25, 7.5])):
        w = _fit.windows(data, _fit.FitOptions(window=2.5, stride=stride, save_every=10, bank_response="first"))
        want_start = np.concatenate([np.asarray(starts) + i for i in range(2)])
        np.testing.assert_allclose(np.asarray(w.start.V), want_start, atol=1e-12)
        np.testing.assert_allclose(np.asarray(w.start.power), want_start, atol=1e-12)
        # compared every 0.1 s through the window's end; commands one per 0.01-s step
        np.testing.assert_allclose(np.asarray(w.target["h"]), want_start[:, None] + np.arange(26) * 0.1, atol=1e-9)
        want_cmd = np.concatenate([np.asarray(starts) + 10 * i for i in range(2)])
        np.testing.assert_allclose(np.asarray(w.commands.thrust), want_cmd[:, None] + np.arange(250) * _data.DT, atol=1e-9)
        assert list(w.coordinated) == [True] * len(starts) + [False] * len(starts)
    for bad in (0.0, -1.0, 0.123, 5.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="stride must be a positive multiple of dt"):
            _fit.FitOptions(window=2.5, stride=bad).check()
    for bad in (float("inf"), float("nan"), -2.5):
        with pytest.raises(ValueError, match="window must be a positive multiple of dt"):
            _fit.FitOptions(window=bad).check()


def test_time_constants_stay_positive_and_options_are_checked():
    theta = {**_fit.initial_theta((7, 7)), "log_tau": jnp.asarray([-3.0, -5.0, -10.0])}
    p = _fit.apply(theta, pm.default_params(jnp.float64, tables="wind"))
    assert float(p.tau_alpha) > 0 and float(p.tau_beta) > 0 and float(p.tau_phi) > 0
    with pytest.raises(ValueError, match="multiple of dt"):
        _fit.FitOptions(window=0.123).check()
    with pytest.raises(ValueError, match="save_every"):
        _fit.FitOptions(window=0.25, save_every=10).check()
    with pytest.raises(ValueError, match="bank_response must be one of second, first"):
        _fit.FitOptions(bank_response="third").check()


# --------------------------------------------------------------------------- checkpoint and resume


def _guess():
    # cl_q and a bank-rate lag as the wind-tunnel guess has them: the notebook's program structure,
    # and both are fitted too
    return pm.default_params(jnp.float64, tables="wind").replace(cl_q=jnp.asarray(0.0, jnp.float64), tau_phi_rate=jnp.asarray(0.1, jnp.float64))


def _run(data, checkpoint, **kw):
    initial = _guess()
    return calibrate_condition(H, V, _fit.FitOptions(**TINY), checkpoint=checkpoint, checkpoint_every=1, data=data,
                               initial=initial, **kw)  # fmt: skip


@pytest.fixture(scope="module")
def tiny_calibration(tiny_data):
    """The tiny calibration run whole, without checkpoints."""
    return _run(tiny_data, None)


@pytest.mark.slow
def test_interrupted_calibration_resumes_to_the_same_result(tiny_data, tiny_calibration, tmp_path):
    whole = tiny_calibration
    ck = tmp_path / "ck.npz"

    def interrupt(i, n, loss):
        if i == 3:  # inside stage 2, after its first step
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(tiny_data, ck, progress=interrupt)
    assert ck.exists()
    resumed = _run(tiny_data, ck)
    np.testing.assert_array_equal(resumed.history, whole.history)
    for name in ("cl", "cd", "cc"):
        np.testing.assert_array_equal(getattr(resumed.params, name).values, getattr(whole.params, name).values)
    assert float(resumed.params.tau_phi) == float(whole.params.tau_phi)
    assert float(resumed.params.tau_phi_rate) == float(whole.params.tau_phi_rate) != 0.1
    assert float(resumed.params.cl_q) == float(whole.params.cl_q) != 0.0
    assert resumed.loss["calibrated"]["fit"] < resumed.loss["initial"]["fit"]

    # SIGKILL of a separate process in the middle of stage 1; this process finishes its run
    killed = tmp_path / "killed.npz"
    script = textwrap.dedent(f"""
        import os, signal, pickle, sys
        import jax
        jax.config.update("jax_enable_x64", True)
        from jaxflight.calibrate import _fit
        import jax.numpy as jnp
        from jaxflight import point_mass as pm
        from jaxflight.calibrate._calibrate import calibrate_condition
        data = pickle.load(open(sys.argv[1], "rb"))
        def kill(i, n, loss):
            if i == 1:
                os.kill(os.getpid(), signal.SIGKILL)
        calibrate_condition({H}, {V}, _fit.FitOptions(**{TINY!r}), checkpoint=sys.argv[2], checkpoint_every=1, data=data,
                            initial=pm.default_params(jnp.float64, tables="wind").replace(cl_q=jnp.asarray(0.0, jnp.float64),
                                                                           tau_phi_rate=jnp.asarray(0.1, jnp.float64)),
                            progress=kill)
    """)
    import pickle

    pickle.dump(tiny_data, open(tmp_path / "data.pkl", "wb"))
    env = {**os.environ, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")}
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "data.pkl"), str(killed)], env=env, timeout=300)
    assert proc.returncode == -9
    assert killed.exists()
    after_kill = _run(tiny_data, killed)
    np.testing.assert_array_equal(after_kill.history, whole.history)
    np.testing.assert_array_equal(after_kill.params.cc.values, whole.params.cc.values)

    # a checkpoint of other arguments is refused
    with pytest.raises(ValueError, match="other arguments"):
        calibrate_condition(H, V, _fit.FitOptions(**{**TINY, "iterations": (1, 1)}), checkpoint=ck, data=tiny_data,
                            initial=_guess())  # fmt: skip
    # without data given, the checkpoint is checked before the rigid body is flown, against the
    # key the run would write (the design's names and the rollouts' last time)
    notes = []
    with pytest.raises(ValueError, match="other arguments"):
        calibrate_condition(H, V, _fit.FitOptions(**{**TINY, "iterations": (1, 1)}), checkpoint=ck, members=_tiny_members(),
                            duration=NOTEBOOK_DURATION, note=notes.append)  # fmt: skip
    assert not any("rollouts" in n for n in notes), notes
    from jaxflight.calibrate._calibrate import _key

    early = _key(H, V, _fit.FitOptions(**TINY), round(NOTEBOOK_DURATION / _data.DT) * _data.DT, tuple(m.name for m in _tiny_members()))
    assert early == _key(H, V, _fit.FitOptions(**TINY), float(tiny_data.time[-1]), tiny_data.names)
    with pytest.raises(ValueError, match="unreadable calibration checkpoint"):
        (tmp_path / "broken.npz").write_bytes(b"not a zip")
        calibrate_condition(H, V, _fit.FitOptions(**TINY), checkpoint=tmp_path / "broken.npz", members=_tiny_members(),
                            duration=NOTEBOOK_DURATION)  # fmt: skip
    # a checkpoint of these arguments fitted to other rigid-body rollouts (the rigid body, its
    # autopilot or gains changed since) is refused when the rollouts are flown
    with np.load(ck) as z:
        fields = {k: z[k] for k in z.files}
    other = tmp_path / "other_data.npz"
    np.savez(other, **{**fields, "data": "0" * 64})
    with pytest.raises(ValueError, match="fitted to other rigid-body rollouts"):
        _run(tiny_data, other)
    # an initial guess with tau_phi_rate = 0 (the first-order lag in the second-order PyTree): no fit could move it
    with pytest.raises(ValueError, match="tau_phi_rate = 0"):
        calibrate_condition(H, V, _fit.FitOptions(**TINY), data=tiny_data, initial=_guess().replace(tau_phi_rate=jnp.asarray(0.0)))
    # so is an initial guess of another bank response than the options name, before any work
    with pytest.raises(ValueError, match="bank response"):
        calibrate_condition(H, V, _fit.FitOptions(**TINY), data=tiny_data, initial=pm.default_params(jnp.float64, tables="wind"))


@pytest.mark.slow
def test_cli_removes_its_checkpoints_after_a_finished_run(tiny_calibration, tmp_path, monkeypatch, capsys):
    """A finished ``jaxflight calibrate`` leaves no checkpoint behind (a rerun would resume a run that
    is done); the calibration itself is the tiny one of the tests, handed in for the real one."""
    from jaxflight.calibrate import _calibrate
    from jaxflight.cli import main

    def calibrate_condition(h, v, options, *, checkpoint, progress, **kwargs):
        Path(checkpoint).write_bytes(b"written along the way")
        for i in (1, 2, 3):  # the bar: its rate counts from the first step (which held the compilation)
            progress(i, 3, 0.5 / i)
        return tiny_calibration

    monkeypatch.setattr(_calibrate, "calibrate_condition", calibrate_condition)
    out = tmp_path / "cal.json"
    assert main(["calibrate", "--altitude", f"{H:g}", "--airspeed", f"{V:g}", "--out", str(out), "--no-validation"]) == 0
    assert out.exists() and (tmp_path / "cal-report" / "report.md").exists()
    assert not list(tmp_path.glob("*.checkpoint*")), list(tmp_path.iterdir())
    captured = capsys.readouterr()
    err = captured.err
    assert "flying the rigid body, then compiling the fit" in err and "3/3" in err
    assert "stage 1 objective 0.50000" in err  # what the bar shows while it fits, named for what it is
    # when done the bar, the summary line and report.md give the same number: every window's fit, after the last step
    fit = f"{tiny_calibration.loss['calibrated']['fit']:.5f}"
    assert f"trajectory-fit loss {fit}" in err.rsplit("\r", 1)[-1] and f"trajectory-fit loss 1.00000 -> {fit}" in captured.out
    assert f"-> {tiny_calibration.loss['calibrated']['fit']:.5f}" in (tmp_path / "cal-report" / "report.md").read_text()


@pytest.mark.slow
def test_cli_maps_the_fidelity_of_a_grid(tiny_calibration, tmp_path, monkeypatch, capsys):
    """A grid calibration ends with its fidelity map (the tiny calibration handed in at every node,
    the map flown for real), summarised in report.md and report.json."""
    import dataclasses

    from jaxflight.calibrate import _calibrate
    from jaxflight.cli import main

    def calibrate_condition(h, v, options, *, checkpoint, progress, **kwargs):
        progress(1, 1, 0.5)
        return dataclasses.replace(tiny_calibration, altitude=h, airspeed=v)

    monkeypatch.setattr(_calibrate, "calibrate_condition", calibrate_condition)
    out = tmp_path / "grid.json"
    assert main(["calibrate", "--altitude", "5000,7000", "--airspeed", "200,250", "--out", str(out), "--quiet"]) == 0
    report = tmp_path / "grid-report"
    doc = json.loads((report / "report.json").read_text())
    fidelity = json.loads((report / "fidelity" / "fidelity.json").read_text())
    assert doc["fidelity"]["summary"] == fidelity["summary"]
    assert {(r["altitude_m"], r["airspeed_m_s"]) for r in fidelity["records"] if r["kind"] == "off_node"} == {(6000.0, 225.0)}
    assert fidelity["grid"] == {"altitude_m": [5000.0, 7000.0], "airspeed_m_s": [200.0, 250.0]}
    assert "## Fidelity map of the grid" in (report / "report.md").read_text()
    assert "validation" not in doc  # the paper's condition is not on this grid


@pytest.mark.slow
def test_report_holds_the_figure_tables_and_json_of_the_run(tiny_calibration, tmp_path):
    from jaxflight.calibrate.cli import write_report

    c = tiny_calibration
    folder = tmp_path / "report"
    write_report(folder, [c], None, tmp_path / "cal.json")
    assert sorted(p.name for p in folder.iterdir()) == ["loss.png", "report.json", "report.md"]  # no temporaries
    assert (folder / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (folder / "report.md").read_text()
    assert "![loss history](loss.png)" in md and f"{c.loss['calibrated']['fit']:.5f}" in md
    doc = json.loads((folder / "report.json").read_text())
    (cond,) = doc["conditions"]
    assert (cond["altitude_m"], cond["airspeed_m_s"]) == (H, V)
    assert cond["tau_s"]["phi"] == float(c.params.tau_phi) and cond["cl_q"] == float(c.params.cl_q)
    assert cond["cl_q_initial"] == 0.0 and "validation" not in doc
    assert cond["tau_s"]["phi_rate"] == float(c.params.tau_phi_rate) and "tau_phi_rate (s)" in md


@pytest.mark.slow
def test_loss_figure_draws_each_stage_apart_and_the_reported_fit(tiny_calibration):
    from jaxflight.calibrate.cli import loss_figure

    c = tiny_calibration
    (ax,) = loss_figure([c]).axes
    lines = {line.get_label().split(": ", 1)[1]: line for line in ax.get_lines() if ": " in line.get_label()}
    assert set(lines) == {"stage 1 objective", "stage 2 objective", "trajectory fit, every window"}
    for stage in (1, 2):  # each stage's objective, step by step, on its own curve
        x, y = lines[f"stage {stage} objective"].get_data()
        np.testing.assert_array_equal(y, c.history[c.history[:, 0] == stage, 1])
        np.testing.assert_array_equal(x, np.flatnonzero(c.history[:, 0] == stage))
    # the markers are the numbers the summary and report.md give
    np.testing.assert_array_equal(lines["trajectory fit, every window"].get_data()[1],
                                  [c.loss["initial"]["fit"], c.loss["calibrated"]["fit"]])  # fmt: skip


# --------------------------------------------------------------------------- the calibration file


def _record(params, h=H, v=V, tag="test"):
    return _file.condition_record(params, h, v, {"data_set": tag})


def test_calibration_file_round_trip(tmp_path):
    p = pm.default_params(jnp.float64, tables="wind").replace(tau_beta=jnp.asarray(0.37))
    path = _file.save_calibration(tmp_path / "cal.json", [_record(p)])
    q = pm.load_params(path)
    for name in ("cl", "cd", "cc"):
        np.testing.assert_array_equal(getattr(q, name).values, getattr(p, name).values)
        assert getattr(q, name).row_axis == getattr(p, name).row_axis
    assert float(q.tau_beta) == 0.37
    assert q.cl_q is None  # none written, none read
    path = _file.save_calibration(tmp_path / "cal_q.json", [_record(p.replace(cl_q=jnp.asarray(21.5)))])
    assert float(pm.load_params(path).cl_q) == 21.5
    assert pm.load_params(path).tau_phi_rate is None
    path = _file.save_calibration(tmp_path / "cal_r.json", [_record(p.replace(tau_phi_rate=jnp.asarray(0.21)))])
    assert json.loads(path.read_text())["version"] == 3
    assert float(pm.load_params(path).tau_phi_rate) == 0.21
    # tau_phi_rate = 0 is the first-order lag itself: written as that (null), read back as None
    path = _file.save_calibration(tmp_path / "cal_0.json", [_record(p.replace(tau_phi_rate=jnp.asarray(0.0)))])
    assert json.loads(path.read_text())["conditions"][0]["tau_phi_rate_s"] is None
    assert pm.load_params(path).tau_phi_rate is None


SHIPPED_ALTITUDES = (1000.0, 3000.0, 5000.0, 7000.0, 9000.0)  # m
SHIPPED_AIRSPEEDS = (150.0, 200.0, 250.0)  # m/s


def _shipped():
    from importlib import resources

    with resources.as_file(resources.files("jaxflight").joinpath("data", _file.SHIPPED_CALIBRATION)) as path:
        return _file.read_calibration(path)


def test_shipped_schedule_covers_its_grid_and_states_its_provenance():
    doc = _shipped()
    cells = {(c["altitude_m"], c["airspeed_m_s"]): c for c in doc["conditions"]}
    assert sorted(cells) == sorted((h, v) for h in SHIPPED_ALTITUDES for v in SHIPPED_AIRSPEEDS)
    for (h, v), c in cells.items():
        assert c["provenance"]["condition"] == {"altitude_m": h, "airspeed_m_s": v}
        assert c["provenance"]["loss"]["calibrated"] < c["provenance"]["loss"]["initial"], (h, v)
        p = pm.calibrated_params(h, v)
        # at a grid node: that node's own tables and time constants, nothing mixed in
        for name in ("cl", "cd", "cc"):
            np.testing.assert_array_equal(np.asarray(getattr(p, name).values), np.asarray(c[name]))
        assert [float(p.tau_alpha), float(p.tau_beta), float(p.tau_phi)] == [c["tau_s"][k] for k in ("alpha", "beta", "phi")]
        assert float(p.cl_q) == c["cl_q"]
        assert float(p.tau_phi_rate) == c["tau_phi_rate_s"]  # the second-order bank response, at every node
        assert all(0.05 < t < 2.0 for t in (*c["tau_s"].values(), c["tau_phi_rate_s"])), (h, v, c["tau_s"])


def test_shipped_schedule_trims_where_the_rigid_body_does():
    """Level flight, which the fit never saw as such: at every node the calibrated
    point-mass model trims within 0.1 deg of alpha of the F-16's own trim (Table 1
    misses it by 0.16 deg at 3000 m, 200 m/s); and the fitted pitch-rate lift is
    within 30 % of the F-16's own at that trim (from its damping and elevator derivatives)."""
    rb = f16.default_params(jnp.float64)
    for h in SHIPPED_ALTITUDES:
        for v in SHIPPED_AIRSPEEDS:
            rb_trim = f16.trim(rb, v, h)
            rb_alpha = float(f16.air_data(rb, rb_trim.state).alpha)
            own = _data.pitch_rate_lift(rb, rb_alpha, float(rb_trim.state.elevator))
            p = pm.calibrated_params(h, v)
            assert abs(float(p.cl_q) / own - 1.0) < 0.3, (h, v, float(p.cl_q), own)
            trim = pm.trim(p, v, h)
            assert int(trim.status) == Status.OK, (h, v)
            assert abs(float(trim.command.alpha) - rb_alpha) < np.radians(0.1), (h, v, np.degrees(float(trim.command.alpha)), np.degrees(rb_alpha))


def test_shipped_schedule_interpolates_and_refuses_conditions_outside_it():
    cells = {(c["altitude_m"], c["airspeed_m_s"]): c for c in _shipped()["conditions"]}
    # midway between four nodes: their mean, computed here from the file's numbers
    q = pm.calibrated_params(4000.0, 175.0)
    corners = [(3000.0, 150.0), (3000.0, 200.0), (5000.0, 150.0), (5000.0, 200.0)]
    for name in ("cl", "cd", "cc"):
        want = np.mean([np.asarray(cells[k][name]) for k in corners], axis=0)
        np.testing.assert_allclose(np.asarray(getattr(q, name).values), want, rtol=1e-12, atol=1e-15)
    assert float(q.tau_beta) == pytest.approx(np.mean([cells[k]["tau_s"]["beta"] for k in corners]), rel=1e-12)
    assert float(q.cl_q) == pytest.approx(np.mean([cells[k]["cl_q"] for k in corners]), rel=1e-12)
    for h, v in ((12000.0, 200.0), (500.0, 200.0), (3000.0, 120.0), (3000.0, 260.0), (float("nan"), 200.0)):
        with pytest.raises(ValueError, match="outside the shipped calibration"):
            pm.calibrated_params(h, v)


def test_schedule_interpolates_bilinearly_between_conditions(tmp_path):
    base = pm.default_params(jnp.float64, tables="wind")
    recs = []
    for h in (1000.0, 5000.0):
        for v in (150.0, 250.0):
            # each condition's tables are Table 1 plus a known offset, its tau_phi a known value
            off = 0.001 * h / 1000 + 0.01 * v / 100
            recs.append(_record(base.replace(cl=base.cl.replace(values=base.cl.values + off), tau_phi=jnp.asarray(off),
                                             cl_q=jnp.asarray(1000.0 * off)), h, v))  # fmt: skip
    path = _file.save_calibration(tmp_path / "grid.json", recs)
    q = pm.load_params(path, altitude=2000.0, airspeed=225.0)
    expect = 0.001 * 2.0 + 0.01 * 2.25  # the offsets are linear in h and V, so bilinear interpolation is exact
    np.testing.assert_allclose(q.cl.values - base.cl.values, expect, atol=1e-15)
    assert float(q.tau_phi) == pytest.approx(expect, rel=1e-12)
    assert float(q.cl_q) == pytest.approx(1000.0 * expect, rel=1e-12)
    clamped = pm.load_params(path, altitude=9000.0, airspeed=100.0)
    assert float(clamped.tau_phi) == pytest.approx(0.001 * 5 + 0.01 * 1.5, rel=1e-12)
    with pytest.raises(ValueError, match="give altitude"):
        pm.load_params(path)
    with pytest.raises(ValueError, match="rectangular"):
        _file.save_calibration(tmp_path / "bad.json", recs[:3])


def test_corrupt_or_foreign_calibration_files_are_refused(tmp_path):
    path = _file.save_calibration(tmp_path / "cal.json", [_record(pm.default_params(jnp.float64, tables="wind"))])
    text = path.read_text()
    doc = json.loads(text)
    cases = {
        "truncated": (text[: len(text) // 2], "not valid JSON"),
        "foreign": (json.dumps({"format": "something.else", "conditions": []}), "format tag"),
        "list": (json.dumps([1, 2]), "not a jaxflight calibration file"),
        "version": (json.dumps({**doc, "version": 99}), "version 99"),
        "edited": (text.replace(f"{doc['conditions'][0]['cl'][0][0]!r}", "0.5", 1), "sha256"),
    }
    bad_shape = json.loads(text)
    bad_shape["conditions"][0]["cd"] = bad_shape["conditions"][0]["cd"][:-1]
    cases["shape"] = (json.dumps(bad_shape), "shape")
    bad_tau = json.loads(text)
    bad_tau["conditions"][0]["tau_s"]["alpha"] = -0.1
    cases["tau"] = (json.dumps(bad_tau), "tau_s.alpha")
    nan = json.loads(text)
    nan["conditions"][0]["cc"][2][2] = math.nan
    cases["nan"] = (json.dumps(nan), "non-finite")
    bad_cl_q = json.loads(text)
    bad_cl_q["conditions"][0]["cl_q"] = "25"
    cases["cl_q"] = (json.dumps(bad_cl_q), "cl_q must be a finite number")
    no_cl_q = json.loads(text)
    del no_cl_q["conditions"][0]["cl_q"]
    cases["no cl_q"] = (json.dumps(no_cl_q), r"lacks \['cl_q'\]")  # version 2 files must say, null for none
    two = [_record(pm.default_params(jnp.float64, tables="wind"), 1000.0), _record(pm.default_params(jnp.float64, tables="wind").replace(cl_q=jnp.asarray(20.0)), 2000.0)]
    cases["mixed cl_q"] = (json.dumps({**doc, "conditions": two}), "in every condition or in none")
    for bad in (-0.2, 0.0, "0.2"):
        bad_rate = json.loads(text)
        bad_rate["conditions"][0]["tau_phi_rate_s"] = bad
        cases[f"tau_phi_rate {bad!r}"] = (json.dumps(bad_rate), "tau_phi_rate_s must be a positive number")
    no_rate = json.loads(text)
    del no_rate["conditions"][0]["tau_phi_rate_s"]
    cases["no tau_phi_rate_s"] = (json.dumps(no_rate), r"lacks \['tau_phi_rate_s'\]")  # version 3 files must say
    early = json.loads(text)
    early["version"] = 2  # a version-2 file has no bank-rate lag; one that does was not written by jaxflight
    early["sha256"] = _file._digest(early["conditions"])
    cases["tau_phi_rate_s in version 2"] = (json.dumps(early), "not part of a version-2 file")
    for label, (content, message) in cases.items():
        f = tmp_path / f"{label}.json"
        f.write_text(content)
        with pytest.raises(ValueError, match=message):
            pm.load_params(f)
    with pytest.raises(ValueError, match="no such calibration file"):
        pm.load_params(tmp_path / "missing.json")


@pytest.mark.parametrize("version", [1, 2])
def test_older_files_still_load(tmp_path, version):
    """Files written before cl_q (version 1) and before tau_phi_rate_s (version 2) are read: no pitch-rate
    lift (version 1) and the first-order bank lag (both)."""
    rec = _record(pm.default_params(jnp.float64, tables="wind").replace(tau_beta=jnp.asarray(0.37), cl_q=jnp.asarray(22.0)))
    del rec["tau_phi_rate_s"]
    if version == 1:
        del rec["cl_q"]
    conditions = [rec]
    digest = hashlib.sha256(json.dumps(conditions, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    path = tmp_path / f"v{version}.json"
    path.write_text(json.dumps({"format": _file.FORMAT, "version": version, "sha256": digest, "conditions": conditions}))
    q = pm.load_params(path)
    assert q.tau_phi_rate is None and float(q.tau_beta) == pytest.approx(0.37)
    assert q.cl_q is None if version == 1 else float(q.cl_q) == 22.0


def test_cli_refuses_a_missing_output_folder(tmp_path, capsys):
    from jaxflight.cli import main

    assert main(["calibrate", "--out", str(tmp_path / "nowhere" / "cal.json"), "--quiet"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_checks_every_conditions_checkpoint_before_flying_any(tmp_path, capsys):
    from jaxflight.cli import main

    out = tmp_path / "grid.json"
    (tmp_path / "grid.json.checkpoint-5000m-200mps.npz").write_bytes(b"not a zip")  # the second condition's
    assert main(["calibrate", "--altitude", "3000,5000", "--airspeed", "200", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "grid.json.checkpoint-5000m-200mps.npz: unreadable calibration checkpoint" in err
    assert "training rollouts" not in err and not out.exists()


def test_cli_refuses_a_condition_outside_the_envelope_before_flying(tmp_path, capsys):
    from jaxflight.cli import main

    out = tmp_path / "cal.json"
    assert main(["calibrate", "--altitude", "3000,20000", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--altitude 20000 m is outside the envelope: it must be within [0, 15240] m; nothing was flown" in err
    assert "calibrating" not in err  # refused before any progress bar
    assert main(["calibrate", "--airspeed", "400", "--altitude", "0", "--out", str(out)]) == 2
    assert "Mach 1.18 at 0 m" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_refuses_a_bad_window_before_flying(tmp_path, capsys):
    from jaxflight.cli import main

    out = tmp_path / "cal.json"
    assert main(["calibrate", "--window", "2.5", "--window-stride", "3", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "stride must be a positive multiple of dt" in err and "at most the window (2.5 s)" in err
    assert main(["calibrate", "--window", "0.123", "--out", str(out), "--quiet"]) == 2
    assert "window must be a positive multiple of dt" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())
