"""Gradient-based calibration of the point-mass model against rigid-body rollouts (issue 5).

The paper's Sec. II hand loop, automated with ``jax.grad`` and optax:

1. initial guess (:func:`wind_tunnel_params`): the F-16's static coefficients
   at its trim elevator over the tables' alpha-beta grid, and time constants
   from the rigid body's closed-loop step responses (:func:`step_taus`);
2. training data (:func:`training_data`): closed-loop rigid-body rollouts
   under a designed set of commands (:func:`design`), in one vmapped call;
3. the fit (:func:`calibrate_condition`): multiple shooting over short
   windows, a scaled loss on V, gamma, psi, x, y, h, smoothness
   regularisation, positive time constants, two stages, float64, with
   checkpoints that resume after an interruption;
4. the file (:func:`save_calibration`, :func:`jaxflight.point_mass.load_params`)
   of one condition or an altitude x airspeed schedule, refused when corrupt
   or foreign;
5. ``jaxflight calibrate`` (report, ``report.json``, held-out maneuvers 1-3,
   :func:`validate`).
"""

from jaxflight import _lazy

__all__ = [
    "BANK_RESPONSES", "CHANNELS", "Calibration", "FORMAT", "FitOptions", "HELD_OUT", "Member", "PAPER_MAX_HORIZONTAL_M", "TrainingData",
    "VERSION", "Windows", "apply", "calibrate_condition", "calibration_loss", "check_checkpoint", "condition_record", "design", "fit_lag", "fit_second_order_lag",
    "initial_theta", "load_params", "loss_terms", "pitch_rate_lift", "read_calibration", "rigid_body_cl_q", "save_calibration",
    "static_coefficients",
    "step_taus", "training_data", "validate", "wind_tunnel_params", "windows",
]  # fmt: skip

# imported when first used, so that ``jaxflight calibrate --help`` does not import JAX
__getattr__, __dir__ = _lazy.attach(
    __name__,
    names={
        "jaxflight.calibrate._calibrate": ("Calibration", "calibrate_condition", "check_checkpoint"),
        "jaxflight.calibrate._data": (
            "BANK_RESPONSES", "Member", "TrainingData", "design", "fit_lag", "fit_second_order_lag", "pitch_rate_lift",
            "rigid_body_cl_q", "static_coefficients", "step_taus", "training_data", "wind_tunnel_params",
        ),
        "jaxflight.point_mass": ("FORMAT", "VERSION", "condition_record", "load_params", "read_calibration", "save_calibration"),
        "jaxflight.calibrate._fit": ("CHANNELS", "FitOptions", "Windows", "apply", "calibration_loss", "initial_theta", "loss_terms",
                                     "windows"),
        "jaxflight.calibrate._validate": ("HELD_OUT", "validate"),
        "jaxflight.study": ("PAPER_MAX_HORIZONTAL_M",),
    },
)  # fmt: skip
