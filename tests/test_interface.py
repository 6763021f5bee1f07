"""The public model interface: one shape for both models and both closed loops, the rules that keep
the steps fast (no library trigonometry, a stated number of fusion barriers and kernels), the
frames against rotations built here in NumPy, the package's import discipline, and the README's
worked example."""

from __future__ import annotations

import ast
import inspect
import math
import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Wind, autopilot, f16, frames, integrate
from jaxflight import point_mass as pm

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxflight"


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def rigid():
    params = f16.default_params()
    return params, f16.trim(params, 200.0, 3000.0)


@pytest.fixture(scope="module")
def point():
    params = pm.calibrated_params(3000.0, 200.0)
    return params, pm.trim(params, 200.0, 3000.0)


@pytest.fixture(scope="module")
def steps(rigid, point):
    """The four steps (two models, open and closed loop) as (name, function, arguments)."""
    rb_params, rb_trim = rigid
    pm_params, pm_trim = point
    gains = autopilot.default_gains()
    sched = jax.tree.map(lambda a: a[0], autopilot.schedule(1.0, 0.01, alpha=0.05, speed=200.0, altitude=3000.0, altitude_hold=1.0))
    wind = Wind.constant(east=5.0)
    rb_loop = autopilot.ClosedLoopState(rb_trim.state, autopilot.rigid_body_autopilot_state(gains, rb_trim.inputs))
    pm_loop = autopilot.ClosedLoopState(pm_trim.state, autopilot.zero_autopilot_state(jnp.float64))
    return [
        ("f16.step", f16.step, (rb_params, rb_trim.state, rb_trim.inputs, 0.01, wind, 0.0)),
        ("point_mass.step", pm.step, (pm_params, pm_trim.state, pm_trim.inputs, 0.01, wind, 0.0)),
        ("autopilot.rigid_body_step", autopilot.rigid_body_step, (rb_params, gains, rb_loop, sched, 0.01, wind, 0.0)),
        ("autopilot.point_mass_step", autopilot.point_mass_step, (pm_params, gains, pm_loop, sched, 0.01, wind, 0.0)),
    ]


# --------------------------------------------------------------------------- one interface


def _parameters(fn):
    return list(inspect.signature(fn).parameters)


def test_both_models_have_the_same_interface():
    names = ("vector_field", "step", "loads", "rates", "envelope_status", "flight_path_at", "trim", "simulate", "fly",
             "flight_path", "derivatives", "outputs", "check_inputs", "Aux", "State", "TrimResult", "Outputs", "MIN_AIRSPEED")  # fmt: skip
    for name in names:
        assert hasattr(f16, name) and hasattr(pm, name), name
    inputs = {"controls": "inputs", "command": "inputs", "commands": "inputs"}
    for name in ("vector_field", "step", "envelope_status", "flight_path_at", "derivatives", "outputs", "simulate"):
        rb, pt = ([inputs.get(p, p) for p in _parameters(getattr(m, name))] for m in (f16, pm))
        assert rb == pt, name
    rb_trim, pm_trim = inspect.signature(f16.trim).parameters, inspect.signature(pm.trim).parameters
    for keyword in ("gamma", "turn_rate", "heading", "wind", "tol", "max_iter"):
        assert rb_trim[keyword].kind is inspect.Parameter.KEYWORD_ONLY and pm_trim[keyword].kind is inspect.Parameter.KEYWORD_ONLY
    assert list(rb_trim)[:3] == list(pm_trim)[:3] == ["params", "airspeed", "altitude"]
    fields = lambda cls: [f for f in cls.__dataclass_fields__]  # noqa: E731
    assert fields(f16.TrimResult) == fields(pm.TrimResult)


def test_vector_field_gives_the_rates_and_a_typed_aux(rigid, point):
    for model, (params, trim) in ((f16, rigid), (pm, point)):
        dstate, aux = model.vector_field(params, trim.state, trim.inputs)
        assert isinstance(dstate, model.State) and isinstance(aux, model.Aux)
        leaves = jax.tree.leaves(aux)
        assert leaves and all(isinstance(leaf, jax.Array) for leaf in leaves)
        # steady flight: the trim's rates vanish, the aux's thrust is the trim's
        assert max(abs(float(v)) for k, v in dstate.__dict__.items() if k not in ("x", "y", "psi") and v is not None) < 1e-9
        assert float(aux.thrust) == pytest.approx(float(model.outputs(params, trim.state, trim.inputs).thrust), rel=1e-12)
        # the two halves are the whole
        halves = model.rates(params, trim.state, trim.inputs, aux)
        assert jax.tree.all(jax.tree.map(lambda a, b: bool(a == b), halves, dstate))


def test_step_is_one_step_of_the_rollout_and_dt_may_be_traced(rigid, point):
    wind = Wind.constant(north=3.0, east=-4.0)
    for model, (params, trim) in ((f16, rigid), (pm, point)):
        inputs = trim.inputs.replace(**({"elevator": trim.inputs.elevator - 0.01} if model is f16 else {"alpha": trim.inputs.alpha + 0.01}))
        rolled = model.simulate(params, trim.state, inputs, n_steps=2, dt=0.02, wind=wind, check_envelope=False).final
        stepped = jax.jit(model.step)(params, trim.state, inputs, 0.02, wind, 0.0)  # dt traced
        stepped = jax.jit(model.step)(params, stepped, inputs, 0.02, wind, 0.02)
        for a, b in zip(jax.tree.leaves(rolled), jax.tree.leaves(stepped)):
            assert float(a) == pytest.approx(float(b), rel=1e-12, abs=1e-12)


def test_closed_loop_step_is_one_step_of_the_closed_loop_rollout(steps, rigid, point):
    gains = autopilot.default_gains()
    for (name, step, args), fly in zip(steps[2:], (autopilot.fly_rigid_body, autopilot.fly_point_mass)):
        params, _, state, sched, dt, wind, t = args
        per_step = jax.tree.map(lambda a: jnp.full((3,), a), sched)
        flown = fly(params, gains, state.aircraft, per_step, autopilot=state.autopilot, wind=wind, dt=dt)
        one = step(params, gains, state, sched, dt, wind, t)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(jax.tree.map(lambda a: a[1], flown.trajectory.state))):
            assert float(a) == pytest.approx(float(b), rel=1e-12, abs=1e-12), name


def test_gradient_through_a_users_scan_matches_finite_differences(point):
    params, trim = point

    def height_after(alpha_command):
        command = trim.inputs.replace(alpha=alpha_command)

        def body(state, k):
            return pm.step(params, state, command, 0.05, None, k * 0.05), None

        return jax.lax.scan(body, trim.state, jnp.arange(40))[0].h

    alpha = trim.inputs.alpha + 0.01
    grad = float(jax.grad(height_after)(alpha))
    h = 1e-6
    fd = (float(height_after(alpha + h)) - float(height_after(alpha - h))) / (2 * h)
    assert grad == pytest.approx(fd, rel=1e-6)
    assert grad > 0  # more alpha, more lift: it climbs


def _pitch_hold(gain, t, state):
    """A feedback law of the test's own: the elevator against the pitch rate."""
    del t
    return f16.Controls(jnp.asarray(0.3), -gain * state.q, jnp.zeros(()), jnp.zeros(()))


def test_a_partial_controller_compiles_once_for_every_gain(rigid):
    params, trim = rigid
    compiled = f16._simulate._rollout.compiled
    before = compiled._cache_size()
    finals = [
        f16.simulate(params, trim.state, jax.tree_util.Partial(_pitch_hold, jnp.asarray(gain)), n_steps=20).final.q
        for gain in (0.5, 2.0, 8.0)
    ]
    assert compiled._cache_size() == before + 1
    assert len({float(q) for q in finals}) == 3  # the gains did act


# --------------------------------------------------------------------------- bad input


def test_bad_input_names_the_argument(rigid, point):
    rb_params, rb_trim = rigid
    pm_params, pm_trim = point
    with pytest.raises(TypeError, match="state must be jaxflight.f16.State"):
        f16.step(rb_params, pm_trim.state, rb_trim.inputs, 0.01)
    with pytest.raises(TypeError, match="command must be jaxflight.point_mass.Command"):
        pm.vector_field(pm_params, pm_trim.state, rb_trim.inputs)
    with pytest.raises(ValueError, match=r"state.h must be a scalar .* jax.vmap"):
        pm.step(pm_params, pm_trim.state.replace(h=jnp.zeros(3)), pm_trim.inputs, 0.01)
    f32 = jax.tree.map(lambda a: a.astype(jnp.float32), rb_trim.state)
    with pytest.raises(TypeError, match=r"state.u is float32 but the params are float64"):
        f16.simulate(rb_params, f32, rb_trim.inputs, duration=1.0)
    with pytest.raises(TypeError, match=r"state.V is float32 but the params are float64"):
        pm.vector_field(pm_params, jax.tree.map(lambda a: a.astype(jnp.float32), pm_trim.state), pm_trim.inputs)
    with pytest.raises(TypeError, match="gains must be jaxflight.autopilot.Gains"):
        autopilot.point_mass_vector_field(pm_params, {}, None, None)
    with pytest.raises(ValueError, match="schedule fields must be scalars"):
        loop = autopilot.ClosedLoopState(pm_trim.state, autopilot.zero_autopilot_state(jnp.float64))
        autopilot.point_mass_vector_field(pm_params, autopilot.default_gains(), loop, autopilot.schedule(1.0, 0.01, alpha=0.05, speed=200.0))


def test_a_traced_duration_is_refused_with_the_way_out(point):
    params, trim = point
    with pytest.raises(TypeError, match=r"duration .* static"):
        jax.jit(lambda d: pm.simulate(params, trim.state, trim.inputs, duration=d).final.h)(1.0)


# --------------------------------------------------------------------------- performance rules


_TRIG = re.compile(r"\b(stablehlo\.(sine|cosine|tan|atan2)|chlo\.(asin|acos|atan|tan|sinh|cosh)|math\.(sin|cos|atan2|asin|acos))\b")


def test_steps_lower_to_no_library_trigonometry(steps):
    """XLA lowers library sin, cos, tan, atan2, asin, acos to scalar calls that do not vectorise:
    every step, open and closed loop, uses the arithmetic ones of jaxflight._fastmath."""
    for name, fn, args in steps:
        text = jax.jit(fn).lower(*args).as_text()
        found = sorted({m.group(0) for m in _TRIG.finditer(text)})
        assert not found, f"{name} lowers to library trigonometry: {found}"


# fusion barriers (identity products of jaxflight._numerics.materialize) per RK4 step: three per
# evaluation of the field (the attitude's sines and cosines, the air data, the rates), four
# evaluations per step
BARRIERS_PER_STEP = {name: 12 for name in ("f16.step", "point_mass.step", "autopilot.rigid_body_step", "autopilot.point_mass_step")}


def test_barriers_per_step_are_the_stated_number(steps):
    for name, fn, args in steps:
        text = jax.jit(fn).lower(*args).as_text()
        assert text.count("stablehlo.dot_general") == BARRIERS_PER_STEP[name], name


# XLA kernels of one RK4 step of the point-mass model in a scanned rollout (XLA's CPU backend with the
# suite's flags, float64, batch 1): each kernel is a pass over the batch, so their number sets the
# step's cost at small batch (benchmarks/point_mass.py reports it with XLA's default flags). Measured
# 162 on jax 0.10.2 (2026-12-18); the budget leaves 5 % for XLA's version-to-version changes.
KERNEL_BUDGET = 170


def test_point_mass_step_compiles_to_its_kernel_budget(point):
    params, trim = point
    n = 50

    def run(state):
        return jax.lax.scan(lambda s, k: (pm.step(params, s, trim.inputs, 0.01, None, k * 0.01), None), state, jnp.arange(n))[0]

    counts = integrate.loop_kernels(jax.jit(run).lower(trim.state).compile(), n)
    assert counts is not None
    assert counts["kernels_per_step"] <= KERNEL_BUDGET, counts


def test_the_trigonometry_test_catches_a_library_call(steps):
    """The pattern above finds the lowering of each library function it bans."""
    x = jnp.asarray(0.3)
    for fn in (jnp.sin, jnp.cos, jnp.tan, jnp.arcsin, jnp.arccos, lambda v: jnp.arctan2(v, 1.0)):
        assert _TRIG.search(jax.jit(fn).lower(x).as_text())


# --------------------------------------------------------------------------- frames


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize("seed", range(5))
def test_frames_against_rotations_built_in_numpy(seed):
    rng = np.random.default_rng(seed)
    phi, theta, psi = rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)
    alpha, beta = rng.uniform(-0.5, 0.8), rng.uniform(-0.5, 0.5)
    euler = _rx(phi) @ _ry(theta) @ _rz(psi)
    e1 = _rz(beta) @ _ry(-alpha)
    np.testing.assert_allclose(frames.Euler321.of(jnp.asarray(phi), jnp.asarray(theta), jnp.asarray(psi)).matrix(), euler, atol=1e-15)
    np.testing.assert_allclose(frames.body_to_wind(alpha, beta), e1, atol=1e-15)
    v = rng.normal(size=3)
    rot = frames.Euler321.of(jnp.asarray(phi), jnp.asarray(theta), jnp.asarray(psi))
    np.testing.assert_allclose(rot.to_ned(*rot.to_frame(*v)), v, atol=1e-14)
    np.testing.assert_allclose(frames.wrap_angle(jnp.asarray(psi + 6 * math.pi)), math.atan2(math.sin(psi), math.cos(psi)), atol=1e-13)

    # path angles of a velocity against an attitude, the definitions written out here
    body_velocity = np.array([rng.uniform(100, 250), rng.normal() * 20, rng.normal() * 20])
    ned = euler.T @ body_velocity
    speed = np.linalg.norm(ned)
    gamma, course = math.asin(-ned[2] / speed), math.atan2(ned[1], ned[0])
    a, b = math.atan2(body_velocity[2], body_velocity[0]), math.asin(body_velocity[1] / speed)
    bank = _rz(b) @ _ry(-a) @ euler @ (_ry(gamma) @ _rz(course)).T  # = Rx(phi_w)
    got = frames.path_angles(tuple(jnp.asarray(body_velocity)), rot.to_ned)
    np.testing.assert_allclose([got.speed, got.gamma, got.psi, got.alpha, got.beta, got.phi],
                               [speed, gamma, course, a, b, math.atan2(bank[1, 2], bank[1, 1])], rtol=1e-12, atol=1e-13)  # fmt: skip
    np.testing.assert_allclose(np.asarray(got.wind_axes.matrix()), _rx(float(got.phi)) @ _ry(gamma) @ _rz(course), atol=1e-13)


# --------------------------------------------------------------------------- the package's imports


def _private_imports_across_subpackages(package: pathlib.Path = PACKAGE) -> list[str]:
    """``from jaxflight.x._y import ...`` or ``from jaxflight.x import _y`` in a module outside
    ``jaxflight/x/`` (top-level ``jaxflight._z`` modules are the package's shared internals)."""
    found = []
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package).with_suffix("").parts
        home = parts[0] if len(parts) > 1 else None
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("jaxflight."):
                module = node.module.split(".")[1:]
                names = [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                hits = [a.name.split(".")[1:] for a in node.names if a.name.startswith("jaxflight.")]
                if not hits:
                    continue
                module, names = hits[0], []
            else:
                continue
            sub = module[0]
            if sub.startswith("_") or sub == home:
                continue
            private = [m for m in module[1:] if m.startswith("_")] + [n for n in names if n.startswith("_")]
            if private:
                found.append(f"{path.relative_to(package.parent)}:{node.lineno} imports {'.'.join(['jaxflight', *module])} {names}")
    return found


def test_no_module_imports_another_subpackages_private_names():
    assert _private_imports_across_subpackages() == []


def test_the_import_check_finds_a_private_import(tmp_path):
    fake = tmp_path / "jaxflight"
    (fake / "study").mkdir(parents=True)
    (fake / "f16").mkdir()
    (fake / "study" / "x.py").write_text("from jaxflight.f16._model import State\nfrom jaxflight.f16 import _model\nimport jaxflight._numerics\n")
    (fake / "f16" / "y.py").write_text("from jaxflight.f16._model import State\n")  # its own package: fine
    assert len(_private_imports_across_subpackages(fake)) == 2


# --------------------------------------------------------------------------- the README's example


@pytest.mark.slow
def test_the_readme_example_runs():
    """The README's "Using jaxflight inside your own JAX code" example, as written."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Using jaxflight inside your own JAX code", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "._" not in code  # public names only
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert np.all(np.isfinite(np.asarray(namespace["heights"])))
    assert np.isfinite(float(namespace["slope"]))
