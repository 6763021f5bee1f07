"""Step-response and model-comparison figures, computed with NumPy from saved histories."""

from __future__ import annotations

import math

import numpy as np


def step_metrics(t: np.ndarray, y: np.ndarray, t_step: float, target: float, *, tau=None,
                 band: float = 0.02) -> dict[str, float]:  # fmt: skip
    """Figures of a step response ``y(t)`` to a step at ``t_step`` (s) towards ``target``.

    The step is measured from ``y`` at ``t_step``; the steady state is the
    mean over the last second.

    Returns (NaN where a figure does not exist, e.g. a response that never
    reaches 90 %):
        rise_time_s: 10 % to 90 % of the step (s).
        overshoot_pct: peak beyond the target, % of the step (0 if none).
        settling_time_s: from the step until y stays within ``band`` of the
            step around the target (s).
        steady_state_error_pct: |target - steady state| in % of the step.
        residual_oscillation_pct: peak-to-peak of y over the last 2 s, % of
            the step (a sustained oscillation shows here).
        lag_rms_pct: with ``tau`` (s), the RMS difference from the point-mass
            model's lag y0 + step r(t - t_step) after the step, % of the step:
            r = 1 - exp(-t / tau), the first-order lag, or for ``tau`` a pair
            (tau_phi, tau_phi_rate) the second-order bank response
            (:func:`jaxflight.point_mass.step_response`).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    after = t >= t_step - 1e-9
    y0 = float(y[np.argmax(after)])
    size = target - y0
    if size == 0.0:
        raise ValueError("step_metrics: the step has zero size")
    frac = (y - y0) / size  # 0 at the step, 1 at the target
    ta, fa = t[after], frac[after]

    def first(level):
        idx = np.nonzero(fa >= level)[0]
        return float(ta[idx[0]]) if idx.size else math.nan

    rise = first(0.9) - first(0.1)
    overshoot = max(0.0, float(np.max(fa)) - 1.0) * 100.0
    outside = np.nonzero(np.abs(fa - 1.0) > band)[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == fa.size - 1:
        settling = math.nan
    else:
        settling = float(ta[outside[-1] + 1] - t_step)
    last = t >= t[-1] - 1.0
    steady = float(np.mean(frac[last]))
    tail = t >= t[-1] - 2.0
    out = {
        "initial": y0,
        "target": float(target),
        "rise_time_s": rise,
        "overshoot_pct": overshoot,
        "settling_time_s": settling,
        "steady_state_error_pct": abs(1.0 - steady) * 100.0,
        "residual_oscillation_pct": float(np.ptp(frac[tail])) * 100.0,
    }
    if tau is not None:
        from jaxflight.point_mass import step_response

        lag = step_response(ta - t_step, *tau) if isinstance(tau, tuple) else step_response(ta - t_step, tau)
        out["lag_rms_pct"] = float(np.sqrt(np.mean((fa - lag) ** 2))) * 100.0
    return out


def path_differences(x1, y1, h1, x2, y2, h2) -> dict[str, float]:
    """Horizontal and vertical distance (m) between two trajectories at the same times."""
    horizontal = np.hypot(np.asarray(x1) - np.asarray(x2), np.asarray(y1) - np.asarray(y2))
    vertical = np.abs(np.asarray(h1) - np.asarray(h2))
    return {
        "max_horizontal_distance_m": float(np.max(horizontal)),
        "rms_horizontal_distance_m": float(np.sqrt(np.mean(horizontal**2))),
        "final_horizontal_distance_m": float(horizontal[-1]),
        "max_vertical_distance_m": float(np.max(vertical)),
        "rms_vertical_distance_m": float(np.sqrt(np.mean(vertical**2))),
    }


def wrap_deg(angle_deg: float) -> float:
    """An angle difference (deg) wrapped to [-180, 180)."""
    return (angle_deg + 180.0) % 360.0 - 180.0
