"""One flight condition calibrated end to end, with checkpoints that survive an interruption.

:func:`calibrate_condition` generates the rigid-body training data, builds the
wind-tunnel initial guess, runs the two stages of Adam steps and returns the
calibrated params with the losses. Every ``checkpoint_every`` steps (and at
each stage's end) it writes the parameters, the optimiser state, the stage,
the step and the loss history to a ``.npz`` checkpoint, atomically (a
temporary file and a rename): killed at any moment (SIGINT or SIGKILL), a
rerun with the same arguments continues from the last checkpoint and, the
computation being deterministic, reaches the same result as an uninterrupted
run. A checkpoint written for other arguments is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight._atomic import write_bytes
from jaxflight.calibrate import _data, _fit

CHECKPOINT_FORMAT = "jaxflight.calibrate.checkpoint/1"


def _require_x64() -> None:
    if not jax.config.jax_enable_x64:
        raise ValueError("calibration runs in float64: call jax.config.update('jax_enable_x64', True) first")


def _key(altitude: float, airspeed: float, options: _fit.FitOptions, duration: float, members: tuple[str, ...]) -> str:
    from jaxflight import __version__

    spec = {"altitude_m": altitude, "airspeed_m_s": airspeed, "options": dataclasses.asdict(options),
            "duration_s": duration, "members": list(members), "version": __version__}  # fmt: skip
    return json.dumps(spec, sort_keys=True)


def _data_digest(data: _data.TrainingData) -> str:
    """sha256 of the rigid-body paths: what a checkpoint was fitted to."""
    return hashlib.sha256(b"".join(np.ascontiguousarray(data.path[k]).tobytes() for k in sorted(data.path))).hexdigest()


def _save_checkpoint(path: Path, key: str, digest: str, stage: int, step: int, theta, opt_state, history: list) -> None:
    leaves = jax.tree.leaves((theta, opt_state))
    arrays = {f"leaf_{i}": np.asarray(a) for i, a in enumerate(leaves)}
    buf = io.BytesIO()
    np.savez(buf, format=CHECKPOINT_FORMAT, key=key, data=digest, stage=stage, step=step,
             history=np.asarray(history, float).reshape(-1, 2), **arrays)  # fmt: skip
    write_bytes(path, buf.getvalue())


class _Refused(ValueError):
    """A readable checkpoint that is not this calibration's (its message says why)."""


def _check_checkpoint(z, path: Path, key: str, digest: str | None) -> None:
    if "format" not in z.files or str(z["format"]) != CHECKPOINT_FORMAT:
        raise _Refused(f"{path}: not a jaxflight calibration checkpoint")
    if str(z["key"]) != key:
        raise _Refused(f"{path} is a checkpoint of a calibration with other arguments ({z['key']}); "
                       "delete it, or give another --checkpoint path")  # fmt: skip
    if digest is not None and ("data" not in z.files or str(z["data"]) != digest):
        raise _Refused(f"{path} is a checkpoint fitted to other rigid-body rollouts (the rigid body, its autopilot or "
                       "its gains have changed since it was written); delete it to start over")  # fmt: skip


def _load_checkpoint(path: Path, key: str, template=None, digest: str | None = None):
    """(stage, step, theta, opt_state, history) from ``path``; ``ValueError`` if it is not ours
    (other arguments or, with ``digest``, other training data). Without ``template``: only those
    checks (None)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            _check_checkpoint(z, path, key, digest)
            if template is None:
                return None
            leaves, treedef = jax.tree.flatten(template)
            new = [jnp.asarray(z[f"leaf_{i}"], dtype=jnp.result_type(a)) for i, a in enumerate(leaves)]
            if any(n.shape != jnp.shape(a) for n, a in zip(new, leaves)):
                raise _Refused(f"{path}: checkpoint arrays do not match this calibration's parameters")
            theta, opt_state = jax.tree.unflatten(treedef, new)
            return int(z["stage"]), int(z["step"]), theta, opt_state, [tuple(r) for r in np.asarray(z["history"])]
    except _Refused:
        raise
    except Exception as exc:  # OSError, KeyError, zipfile.BadZipFile, a bare .npy array, numpy's format and pickle errors
        raise ValueError(f"{path}: unreadable calibration checkpoint ({exc}); delete it to start over") from None


def check_checkpoint(altitude: float, airspeed: float, options: _fit.FitOptions, checkpoint, *, duration: float = _data.DURATION,
                     members: tuple[_data.Member, ...] | None = None) -> None:  # fmt: skip
    """``ValueError`` if ``checkpoint`` exists and is not a checkpoint of this calibration's
    arguments (or not readable), before anything is flown: the key the run writes, from the
    design's names (which do not depend on the trim alpha) and the rollouts' last time. The
    training data's own digest is checked when the run loads it."""
    path = Path(checkpoint)
    if path.exists():
        names = tuple(m.name for m in (members if members is not None else _data.design(0.0)))
        _load_checkpoint(path, _key(altitude, airspeed, options.check(), round(duration / _data.DT) * _data.DT, names))


@dataclasses.dataclass
class Calibration:
    """A calibrated flight condition.

    Attributes:
        altitude, airspeed: the condition (m, m/s).
        params: calibrated ``point_mass.Params`` (float64).
        initial: the wind-tunnel initial guess (``point_mass.Params``).
        history: (steps, 2) array of (stage, loss before the step).
        loss: {"initial": ..., "calibrated": ...} each with the trajectory-fit term ``fit``
            over all training windows and its per-channel RMS residuals ``rms`` (m/s, rad, m).
        step_taus: the time constants (s) fitted to the rigid body's step responses.
        data: provenance of the training data (design members, durations, windows, digest).
        seconds: wall time of the call (s).
    """

    altitude: float
    airspeed: float
    params: object
    initial: object
    history: np.ndarray
    loss: dict
    step_taus: dict
    data: dict
    seconds: float


def calibrate_condition(
    altitude: float, airspeed: float, options: _fit.FitOptions | None = None, *, checkpoint: str | Path | None = None,
    checkpoint_every: int = 10, duration: float = _data.DURATION, members: tuple[_data.Member, ...] | None = None,
    progress: Callable[[int, int, float], None] | None = None, note: Callable[[str], None] | None = None,
    data: _data.TrainingData | None = None, initial=None,
) -> Calibration:  # fmt: skip
    """Calibrate the point-mass model against the rigid body at ``altitude`` (m), ``airspeed`` (m/s).

    Args:
        options: :class:`~jaxflight.calibrate.FitOptions` (windows, steps per stage, weights).
        checkpoint: ``.npz`` path to resume from and write to (None: no checkpoints).
        checkpoint_every: Adam steps between checkpoints.
        duration: length of each training rollout (s).
        members: the training design (default :func:`~jaxflight.calibrate.design` at the trim alpha).
        progress: called after every Adam step with (steps done, steps in all, loss).
        note: called with a line of text at each phase.
        data: training data already flown (default: :func:`~jaxflight.calibrate.training_data`
            at the condition with ``duration`` and ``members``).
        initial: the initial guess (``point_mass.Params``; default :func:`~jaxflight.calibrate.wind_tunnel_params`
            with the time constants of the data's step responses); its bank response must be the kind
            ``options.bank_response`` names (``tau_phi_rate`` given for ``"second"``, None for ``"first"``).
    """
    _require_x64()
    t0 = time.perf_counter()
    options = (options or _fit.FitOptions()).check()
    note = note or (lambda _m: None)
    if initial is not None and initial.body_axes:
        raise ValueError("a calibration corrects C_L, C_D, C_C tables, and the initial guess holds body-axis C_X, C_Y, C_Z: "
                         "give initial.wind_tables() (Table 1 converted node by node: point_mass.default_params(tables='wind'))")  # fmt: skip
    if initial is not None and initial.tau_phi_rate is not None and not initial.second_order_bank:
        raise ValueError("the initial guess has tau_phi_rate = 0 (the first-order lag in the second-order PyTree), which "
                         "a fit cannot move: give tau_phi_rate None with FitOptions.bank_response 'first', or a positive one")  # fmt: skip
    if initial is not None and (initial.tau_phi_rate is None) != (options.bank_response == "first"):
        have = "first-order (tau_phi_rate None)" if initial.tau_phi_rate is None else "second-order (tau_phi_rate given)"
        raise ValueError(f"the initial guess has a {have} bank response, but FitOptions.bank_response is "
                         f"{options.bank_response!r}: give an initial guess of that kind, or the matching bank_response")  # fmt: skip
    path = None if checkpoint is None else Path(checkpoint)
    if data is None and path is not None:  # a foreign or broken checkpoint is refused before the rigid body is flown
        check_checkpoint(altitude, airspeed, options, path, duration=duration, members=members)
    note(f"rigid-body training rollouts at {altitude:g} m, {airspeed:g} m/s")
    if data is None:
        data = _data.training_data(altitude, airspeed, duration=duration, members=members)
    elif (data.altitude, data.airspeed) != (float(altitude), float(airspeed)):
        raise ValueError(f"the training data are of {data.altitude:g} m, {data.airspeed:g} m/s, not {altitude:g} m, {airspeed:g} m/s")
    if np.any(data.status != 0):
        bad = [n for n, s in zip(data.names, data.status) if s != 0]
        raise ValueError(f"training rollouts {bad} left the envelope at {altitude:g} m, {airspeed:g} m/s; choose another condition")
    taus = _data.step_taus(data, options.bank_response)
    if initial is None:
        note("wind-tunnel initial guess")
        initial = _data.wind_tunnel_params(altitude, airspeed, taus)
    duration = float(data.time[-1])
    key, digest = _key(altitude, airspeed, options, duration, data.names), _data_digest(data)
    theta = _fit.initial_theta(np.shape(initial.cl.values))
    opt = _fit.optimizer(options)
    opt_state = opt.init(theta)
    stage, done, history = 1, 0, []
    if path is not None and path.exists():  # before any compilation: a foreign checkpoint is refused at once
        stage, done, theta, opt_state, history = _load_checkpoint(path, key, (theta, opt_state), digest)
        note(f"resuming from {path}: stage {stage}, step {done}")
    w = _fit.windows(data, options)
    rms0 = _fit.channel_rms(initial, w, options.save_every)
    scales = jax.tree.map(jnp.asarray, _fit.scales_from(rms0))
    weights = {1: jnp.asarray(w.coordinated, jnp.float64), 2: jnp.ones(w.coordinated.shape, jnp.float64)}
    total = sum(options.iterations)
    while stage <= 2:
        n = options.iterations[stage - 1]
        mask = jax.tree.map(jnp.asarray, _fit.STAGE_MASKS[stage])
        if done == 0:
            note(f"stage {stage}: " + ("coordinated turns, beta = 0 column and time constants" if stage == 1 else "every window, full tables"))
        while done < n:
            theta, opt_state, value = _fit.adam_step(theta, opt_state, mask, initial, w, weights[stage], scales, options)
            history.append((stage, float(value)))
            done += 1
            if path is not None and (done % checkpoint_every == 0 or done == n):
                _save_checkpoint(path, key, digest, stage, done, theta, opt_state, history)
            if progress is not None:
                progress(len(history), total, float(value))
        stage, done = stage + 1, 0
        opt_state = opt.init(theta)
        if path is not None:
            _save_checkpoint(path, key, digest, stage, done, theta, opt_state, history)
    params = _fit.apply(theta, initial)
    rms1 = _fit.channel_rms(params, w, options.save_every)
    fit = lambda rms: float(np.mean([(rms[k] / float(scales[k])) ** 2 for k in _fit.CHANNELS]))  # noqa: E731
    provenance = {"members": list(data.names), "coordinated": [bool(c) for c in data.coordinated], "duration_s": duration,
                  "dt_s": _data.DT, "window_s": options.window,
                  "window_stride_s": options.window if options.stride is None else options.stride, "windows": int(w.coordinated.shape[0]),
                  "rigid_body_paths_sha256": digest}  # fmt: skip
    return Calibration(
        altitude=float(altitude), airspeed=float(airspeed), params=params, initial=initial,
        history=np.asarray(history, float).reshape(-1, 2),
        loss={"initial": {"fit": fit(rms0), "rms": rms0}, "calibrated": {"fit": fit(rms1), "rms": rms1}},
        step_taus=taus, data=provenance, seconds=time.perf_counter() - t0,
    )  # fmt: skip
