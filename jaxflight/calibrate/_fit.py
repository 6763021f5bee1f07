"""The fit: the point-mass model against rigid-body rollouts by multiple shooting.

Each training rollout is cut into windows of ``window`` s. In every window
the point-mass model starts from the rigid body's flight path at the window's
start (V, gamma, psi, x, y, h, alpha, beta, phi and the engine's power state)
and is given the commands the rigid body's autopilot was given (alpha, beta,
phi, thrust; the speed law is not re-closed, so drag errors are not hidden by
it). The loss compares V, gamma, psi, x, y, h as the paper does, each channel
divided by a scale (its RMS residual with the initial guess, floored), so that
no channel dominates:

    J = mean over windows, samples, channels of ((pm - rb) / scale)^2
        + smoothness * sum (second differences of the table corrections)^2
        + ridge * sum (table corrections)^2

where the corrections are the tables minus the initial guess (the wind-tunnel
shape is kept where the data do not reach) and the time constants are
exp(log tau) (always positive). Stages as the paper's: (1) coordinated
windows only, the time constants and a correction of the beta = 0 column (the
same alpha-wise correction applied across beta, keeping the wind-tunnel beta
shape); (2) every window, every table value and the time constants. Both
stages also fit the pitch-rate lift derivative cl_q and the bank-rate lag
tau_phi_rate (beyond the paper; see ``point_mass.Params``), where the initial
guess has them; the windows of a second-order bank response start from the
rigid body's bank rate (central differences of its recorded bank angle).
Optimised with optax Adam, float64, deterministic.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxflight import point_mass as pm
from jaxflight._pytree import pytree_dataclass
from jaxflight.frames import wrap_angle
from jaxflight.calibrate._data import DT, TrainingData, check_bank_response

CHANNELS = ("V", "gamma", "psi", "x", "y", "h")
SCALE_FLOORS = {"V": 0.05, "gamma": 2e-4, "psi": 2e-4, "x": 0.2, "y": 0.2, "h": 0.2}
"""Smallest scale per channel (m/s, rad, m): a channel the initial guess already fits is not blown up."""
TABLE_STEP = 1.0
"""Table corrections are the parameters themselves (dimensionless coefficients)."""
TAU_STEP = 10.0
"""log tau = log tau_0 + TAU_STEP * parameter: the time constants move about as fast as the tables under Adam."""
CL_Q_STEP = 200.0
"""cl_q = cl_q_0 + CL_Q_STEP * parameter: the pitch-rate lift derivative (about 25 for the F-16)
moves by up to 0.4 per Adam step, so stage 1 takes it there from the static guess's 0."""


@dataclasses.dataclass(frozen=True)
class FitOptions:
    """Settings of the fit (part of the checkpoint key).

    Attributes:
        window: length of a shooting window (s).
        stride: time between the starts of consecutive windows (s); None (the default):
            the window's length, consecutive windows that do not overlap. Shorter: overlapping
            windows (each stretch of a rollout in window / stride of them).
        save_every: compare the models every this many RK4 steps.
        iterations: Adam steps per stage, (stage 1, stage 2).
        learning_rate: Adam step size (coefficient units per step).
        smoothness: weight of the squared second differences of the table corrections.
        ridge: weight of the squared table corrections.
        bank_response: ``"second"`` (the point mass's bank rate lags by a fitted
            ``Params.tau_phi_rate``) or ``"first"`` (the paper's first-order bank lag);
            see :data:`~jaxflight.calibrate.BANK_RESPONSES`.
    """

    window: float = 2.5
    stride: float | None = None
    save_every: int = 10
    iterations: tuple[int, int] = (60, 140)
    learning_rate: float = 2e-3
    smoothness: float = 30.0
    ridge: float = 1.0
    bank_response: str = "second"

    def check(self) -> "FitOptions":
        steps = self.window / DT
        if not (math.isfinite(self.window) and self.window > 0 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f"window must be a positive multiple of dt = {DT} s, got {self.window!r}")
        if round(steps) % self.save_every:
            raise ValueError(f"save_every ({self.save_every}) must divide the window's {round(steps)} steps")
        if self.stride is not None:
            stride = self.stride / DT
            if not (math.isfinite(self.stride) and self.stride > 0 and abs(stride - round(stride)) < 1e-9 and self.stride <= self.window):
                raise ValueError(f"stride must be a positive multiple of dt = {DT} s, at most the window ({self.window:g} s), "
                                 f"or None (the window: windows that do not overlap), got {self.stride!r}")
        if any(int(n) < 0 for n in self.iterations) or len(self.iterations) != 2:
            raise ValueError(f"iterations must be two non-negative step counts (stage 1, stage 2), got {self.iterations!r}")
        for name in ("learning_rate",):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("smoothness", "ridge"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        check_bank_response(self.bank_response)
        return self


@pytree_dataclass
class Windows:
    """Multiple-shooting windows cut from :class:`TrainingData` (jnp float64 arrays).

    Attributes:
        start: point_mass.State with a leading (windows,) axis: the rigid body at each window's start.
        commands: point_mass.Command with (windows, steps) arrays.
        target: dict of (windows, samples) rigid-body V, gamma, psi, x, y, h at the compared times.
        coordinated: (windows,) bool, from a coordinated-turn design member.
    """

    start: pm.State
    commands: pm.Command
    target: dict
    coordinated: np.ndarray


def windows(data: TrainingData, options: FitOptions) -> Windows:
    """Cut every training rollout into windows of ``options.window`` s, one starting every
    ``options.stride`` s (default: the window's length), from the rollout's start."""
    n = round(options.window / DT)
    stride = n if options.stride is None else round(options.stride / DT)
    total = data.time.shape[0] - 1
    starts = np.arange(0, total - n + 1, stride)
    members = np.arange(len(data.names))
    mi, si = np.meshgrid(members, starts, indexing="ij")
    mi, si = mi.ravel(), si.ravel()
    p, c = data.path, data.commands
    f64 = lambda a: jnp.asarray(a, jnp.float64)  # noqa: E731
    start = pm.State(**{k: f64(p[k][mi, si]) for k in ("V", "gamma", "psi", "x", "y", "h", "alpha", "beta", "phi", "power")})
    if options.bank_response == "second":  # the rigid body's bank rate, by central differences (one-sided at the ends)
        start = start.replace(phi_rate=f64(np.gradient(np.asarray(p["phi"], float), DT, axis=1)[mi, si]))
    steps = si[:, None] + np.arange(n)[None, :]
    commands = pm.Command(*(f64(c[k][mi[:, None], steps]) for k in ("alpha", "beta", "phi", "thrust")))
    saved = si[:, None] + np.arange(0, n + 1, options.save_every)[None, :]
    target = {k: f64(p[k][mi[:, None], saved]) for k in CHANNELS}
    return Windows(start=start, commands=commands, target=target, coordinated=np.asarray(data.coordinated)[mi])


def subset(w: Windows, keep: np.ndarray) -> Windows:
    """The windows where ``keep`` (bool, per window) is True."""
    idx = np.nonzero(np.asarray(keep))[0]
    take = lambda tree: jax.tree.map(lambda a: a[idx], tree)  # noqa: E731
    return Windows(take(w.start), take(w.commands), take(w.target), w.coordinated[idx])


def _residuals(params: pm.Params, w: Windows, save_every: int):
    """(windows, samples) residual pm - rb per channel, the course wrapped to (-pi, pi]."""

    def one(start, commands):
        # "auto": segments of saved states recomputed in the backward pass, each step rematerialised
        # (half the compile time of storing every step's intermediates: benchmarks/README.md)
        traj = pm.simulate(params, start, commands, dt=DT, save_every=save_every, checkpoint="auto", check_envelope=False)
        return {k: getattr(traj.state, k) for k in CHANNELS}

    flown = jax.vmap(one)(w.start, w.commands)
    out = {k: flown[k] - w.target[k] for k in CHANNELS}
    out["psi"] = wrap_angle(out["psi"])
    return out


@functools.partial(jax.jit, static_argnames="save_every")
def _mean_squares(params: pm.Params, w: Windows, save_every: int):
    res = _residuals(params, w, save_every)
    return {k: jnp.mean(v**2) for k, v in res.items()}


def channel_rms(params: pm.Params, w: Windows, save_every: int) -> dict[str, float]:
    """RMS residual per channel (m/s, rad, m) of ``params`` over the windows (one compilation
    per window layout; the params are an argument)."""
    ms = _mean_squares(params, w, save_every)
    return {k: float(np.sqrt(v)) for k, v in ms.items()}


def scales_from(rms: dict[str, float]) -> dict[str, float]:
    """Channel scales: the RMS residuals, floored by :data:`SCALE_FLOORS`."""
    return {k: max(float(rms[k]), SCALE_FLOORS[k]) for k in CHANNELS}


def _second_differences(c):
    return jnp.sum(jnp.diff(c, n=2, axis=0) ** 2) + jnp.sum(jnp.diff(c, n=2, axis=1) ** 2)


STAGE_MASKS = {
    1: {"col_cl": 1.0, "col_cd": 1.0, "col_cc": 1.0, "cl": 0.0, "cd": 0.0, "cc": 0.0, "log_tau": 1.0, "cl_q": 1.0,
        "log_tau_rate": 1.0},
    2: {"col_cl": 0.0, "col_cd": 0.0, "col_cc": 0.0, "cl": 1.0, "cd": 1.0, "cc": 1.0, "log_tau": 1.0, "cl_q": 1.0,
        "log_tau_rate": 1.0},
}
"""Which parameters each stage moves (1 free, 0 held)."""


def initial_theta(shape: tuple[int, int]) -> dict:
    """Zero parameters: per-row (``col_*``, stage 1) and per-value (stage 2) table corrections, log
    time constants, the pitch-rate lift correction and the log bank-rate lag."""
    z = jnp.zeros(shape, jnp.float64)
    return {"col_cl": z[:, 0], "col_cd": z[:, 0], "col_cc": z[:, 0], "cl": z, "cd": z, "cc": z,
            "log_tau": jnp.zeros(3, jnp.float64), "cl_q": jnp.zeros((), jnp.float64),
            "log_tau_rate": jnp.zeros((), jnp.float64)}  # fmt: skip


def apply(theta: dict, base: pm.Params) -> pm.Params:
    """``base`` (the initial guess) with the corrections ``theta``: each table plus its per-row
    correction (the same across beta) plus its per-value correction, each time constant times
    exp(TAU_STEP * log_tau), the pitch-rate lift derivative plus CL_Q_STEP * cl_q and the bank-rate
    lag times exp(TAU_STEP * log_tau_rate) (where ``base`` has them)."""

    def corrected(table, name):
        return table.replace(values=table.values + TABLE_STEP * (theta["col_" + name][:, None] + theta[name]))

    tau = jnp.exp(TAU_STEP * theta["log_tau"])
    return base.replace(
        cl=corrected(base.cl, "cl"), cd=corrected(base.cd, "cd"), cc=corrected(base.cc, "cc"),
        tau_alpha=base.tau_alpha * tau[0], tau_beta=base.tau_beta * tau[1], tau_phi=base.tau_phi * tau[2],
        cl_q=None if base.cl_q is None else base.cl_q + CL_Q_STEP * theta["cl_q"],
        tau_phi_rate=None if base.tau_phi_rate is None else base.tau_phi_rate * jnp.exp(TAU_STEP * theta["log_tau_rate"]),
    )  # fmt: skip


def loss_terms(theta: dict, base: pm.Params, w: Windows, weights, scales: dict, options: FitOptions) -> dict:
    """The loss's parts for the corrections ``theta`` of ``base`` (the initial guess): ``fit`` (the
    scaled trajectory mismatch, windows weighted by ``weights``), ``smoothness`` and ``ridge`` (of
    the table corrections), and ``total``."""
    params = apply(theta, base)
    res = _residuals(params, w, options.save_every)
    weights = jnp.asarray(weights, jnp.float64)
    norm = jnp.sum(weights) * res["V"].shape[1] * len(CHANNELS)
    fit = sum(jnp.sum(weights[:, None] * (res[k] / scales[k]) ** 2) for k in CHANNELS) / norm
    corrections = [getattr(params, n).values - getattr(base, n).values for n in ("cl", "cd", "cc")]
    smooth = sum(_second_differences(c) for c in corrections)
    ridge = sum(jnp.sum(c**2) for c in corrections)
    total = fit + options.smoothness * smooth + options.ridge * ridge
    return {"total": total, "fit": fit, "smoothness": smooth, "ridge": ridge}


def calibration_loss(theta: dict, base: pm.Params, w: Windows, weights, scales: dict, options: FitOptions):
    """The total loss (pure; ``jax.grad`` it with respect to ``theta``)."""
    return loss_terms(theta, base, w, weights, scales, options)["total"]


def optimizer(options: FitOptions) -> optax.GradientTransformation:
    return optax.adam(options.learning_rate)


def _loss_options(options: FitOptions) -> FitOptions:
    """``options`` with the fields the loss does not read (the step counts, the learning rate, the
    windows' stride, which only sets how many windows there are) at their defaults: the compiled
    loss is the same for every budget."""
    return dataclasses.replace(options, iterations=FitOptions.iterations, learning_rate=FitOptions.learning_rate,
                               stride=FitOptions.stride)  # fmt: skip


@functools.partial(jax.jit, static_argnames="options")
def _loss_and_grad(theta, base, w, weights, scales, options: FitOptions):
    return jax.value_and_grad(calibration_loss)(theta, base, w, weights, scales, options)


def loss_and_grad(theta, base, w, weights, scales, options: FitOptions):
    """(loss, gradient with respect to ``theta``) of :func:`calibration_loss`, compiled once per
    window layout and loss settings (not again for another number of steps or learning rate)."""
    return _loss_and_grad(theta, base, w, weights, scales, _loss_options(options))


@functools.partial(jax.jit, static_argnames="options")
def _update(theta, opt_state, grad, mask, options: FitOptions):
    grad = jax.tree.map(lambda g, m: g * m, grad, mask)
    updates, opt_state = optimizer(options).update(grad, opt_state, theta)
    return optax.apply_updates(theta, updates), opt_state


def adam_step(theta, opt_state, mask, base, w, weights, scales, options: FitOptions):
    """One Adam step on the parameters ``mask`` frees (1 free, 0 held): returns (theta,
    opt_state, loss before the step). One compilation serves both stages (the mask and the
    window weights are arguments)."""
    value, grad = loss_and_grad(theta, base, w, weights, scales, options)
    theta, opt_state = _update(theta, opt_state, grad, mask, options)
    return theta, opt_state, value
