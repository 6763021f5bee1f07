"""Tuning the rigid body's inner loops by gradient descent through the closed loop.

The point-mass model replaces the rigid body's closed inner loops by
first-order lags (tau_alpha, tau_beta, tau_phi; Eqs. 33-35). The inner-loop
gains are chosen so the rigid body behaves like those lags: the cost is the
mean squared difference, over a step response, between the rigid body's
alpha, bank and sideslip and the first-order lag's, divided by the step
squared, plus the cross-coupling (beta during the bank step, bank during the
sideslip step, each per unit of its own step) and a small price on surface
travel. The gradient comes from ``jax.grad`` through the closed-loop RK4
rollouts (three steps, vmapped); optax's Adam takes the steps, on the
logarithms of the positive gains.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import optax

from jaxflight import point_mass as pm
from jaxflight.autopilot._closed_loop import ClosedLoopState, _run, rigid_body_autopilot_state
from jaxflight.autopilot._gains import Gains
from jaxflight.autopilot._schedule import schedule
from jaxflight.wind import Wind

INNER_GAINS = ("k_alpha", "k_alpha_i", "k_q", "k_phi", "k_phi_i", "k_p", "k_beta", "k_beta_i", "k_r", "washout", "k_ari")
SIGNED = ("k_ari",)
STEPS = {name: value for name, value in pm.paper_step_commands().items() if name in ("alpha", "phi", "beta")}
"""The paper's step commands (rad): Figs. 6-8."""
STEP_TIME = 1.0
DURATION = 8.0
COUPLING_WEIGHT = 0.5
SURFACE_WEIGHT = 1e-3


def tuning_problem(params, trim, tau: dict[str, float], dt: float = 0.01) -> Callable[[Gains], jnp.ndarray]:
    """The cost of a gain set: ``cost(gains) -> scalar`` (differentiable).

    Args:
        params: ``f16.F16Params``.
        trim: an ``f16.TrimResult`` (straight and level) to start from.
        tau: the point-mass model's lags {"alpha", "beta", "phi"} (s).
        dt: RK4 step (s).
    """
    from jaxflight import f16

    dtype = jnp.result_type(trim.state.u)
    alpha0 = float(f16.air_data(params, trim.state).alpha)
    base = dict(alpha=alpha0, beta=0.0, phi=0.0, speed=float(jnp.hypot(trim.state.u, trim.state.w)))
    schedules, refs, sizes = [], [], []
    t = jnp.arange(round(DURATION / dt) + 1) * dt
    for name, value in STEPS.items():
        channels = dict(base)
        channels[name] = [(0.0, base[name]), (STEP_TIME, value)]
        schedules.append(schedule(DURATION, dt, **channels))
        size = value - base[name]
        lag = jnp.where(t >= STEP_TIME, 1.0 - jnp.exp(-(t - STEP_TIME) / tau[name]), 0.0)
        refs.append(base[name] + size * lag)
        sizes.append(size)
    stacked = jax.tree.map(lambda *a: jnp.stack(a).astype(dtype), *schedules)
    refs = jnp.stack(refs).astype(dtype)

    def cost(gains: Gains) -> jnp.ndarray:
        ap0 = rigid_body_autopilot_state(gains, trim.controls)
        initial = ClosedLoopState(trim.state, ap0)

        def one(s):
            return _run(params, gains, initial, s, Wind.calm(), model="rigid_body", dt=dt, save_every=1, checkpoint="auto",
                        check_envelope=False)  # fmt: skip

        out = jax.vmap(one)(stacked)
        path, cmd = out.path, out.commands
        total = 0.0
        for i, name in enumerate(STEPS):
            y = getattr(path, name)[i]
            total = total + jnp.mean(((y - refs[i]) / sizes[i]) ** 2)
        total = total + COUPLING_WEIGHT * jnp.mean((path.beta[1] / STEPS["beta"]) ** 2)  # beta in the bank step
        total = total + COUPLING_WEIGHT * jnp.mean((path.phi[2] / STEPS["phi"]) ** 2)  # bank in the sideslip step
        surfaces = jnp.stack([cmd.elevator, cmd.aileron, cmd.rudder])
        total = total + SURFACE_WEIGHT * jnp.mean(surfaces**2) / 0.1**2
        return total

    return cost


def _pack(gains: Gains) -> dict[str, jnp.ndarray]:
    return {n: getattr(gains, n) if n in SIGNED else jnp.log(getattr(gains, n)) for n in INNER_GAINS}


def _unpack(theta: dict[str, jnp.ndarray], gains: Gains) -> Gains:
    return gains.replace(**{n: theta[n] if n in SIGNED else jnp.exp(theta[n]) for n in INNER_GAINS})


def tune(
    cost: Callable[[Gains], jnp.ndarray],
    gains: Gains,
    *,
    iterations: int = 60,
    learning_rate: float = 0.05,
    callback: Callable[[int, float], None] | None = None,
) -> tuple[Gains, list[float]]:
    """Adam (optax) on the inner-loop gains, from ``gains``; returns the best
    gains met and the cost history (one entry per iteration, before its step).

    ``callback(iteration, cost)`` is called after each evaluation (e.g. a
    progress bar). The outer-loop gains and the speed gain are not changed.
    """
    theta = _pack(gains)
    optimizer = optax.adam(learning_rate)
    state = optimizer.init(theta)
    value_and_grad = jax.jit(jax.value_and_grad(lambda th: cost(_unpack(th, gains))))
    history, best = [], (float("inf"), theta)
    for i in range(iterations):
        value, grad = value_and_grad(theta)
        value = float(value)
        history.append(value)
        if value < best[0]:
            best = (value, theta)
        if callback is not None:
            callback(i, value)
        if not all(bool(jnp.isfinite(g)) for g in jax.tree.leaves(grad)):
            break
        updates, state = optimizer.update(grad, state)
        theta = optax.apply_updates(theta, updates)
    return _unpack(best[1], gains), history


def tune_and_save(path, iterations: int = 60, learning_rate: float = 0.05, dt: float = 0.01, progress=None) -> dict:
    """Tune from the shipped gains at the paper's condition (3000 m, 200 m/s)
    and write the result with its provenance to ``path``; returns the record.

    Runs in float64: ``ValueError`` when JAX is in 32-bit mode (call
    ``jax.config.update("jax_enable_x64", True)`` first; the command line does).
    """
    if not jax.config.jax_enable_x64:
        raise ValueError("tune_and_save tunes the shipped gains in float64: call jax.config.update('jax_enable_x64', True) first")
    from jaxflight import __version__, f16
    from jaxflight.autopilot._gains import default_gains, save_gains

    params = f16.default_params()
    trim = f16.trim(params, 200.0, 3000.0)
    tau = pm.paper_time_constants()
    cost = tuning_problem(params, trim, tau, dt)
    start = time.perf_counter()
    gains0 = default_gains()
    initial_cost = float(cost(gains0))
    gains, history = tune(cost, gains0, iterations=iterations, learning_rate=learning_rate, callback=progress)
    final_cost = float(cost(gains))
    from jaxflight.autopilot._closed_loop import stability_limit

    pm_params = pm.calibrated_params(3000.0, 200.0)
    limit, fastest = stability_limit(gains, (params, trim.state), (pm_params, pm.trim(pm_params, 200.0, 3000.0).state))
    record = dict(
        note="inner loops tuned by jaxflight tune-autopilot (Adam on log-gains through the closed loop)",
        condition={"altitude_m": 3000.0, "airspeed_m_s": 200.0}, tau_s=tau, dt_s=dt, iterations=len(history),
        learning_rate=learning_rate, cost_initial=initial_cost, cost_final=final_cost,
        cost_terms="mean squared (rigid body - first-order lag)/step over alpha, bank, sideslip steps of Figs. 6-8; "
        f"cross-coupling weight {COUPLING_WEIGHT}; surface weight {SURFACE_WEIGHT}",
        seconds=round(time.perf_counter() - start, 1), jaxflight_version=__version__,
        rk4_stability={"limit_s": limit, "fastest_mode_per_s": [fastest.real, fastest.imag],
                       "how": "closed loops of both models linearised at the trim (jax.jacfwd), RK4 stability region"},
    )  # fmt: skip
    save_gains(path, gains, **record)
    return record
