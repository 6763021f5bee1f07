"""How much the held-out comparison depends on the calibration's shooting windows.

At 3000 m, 200 m/s, with the same rigid-body training data, the point-mass
model is calibrated once per window setting (length, and the time between
window starts: ``FitOptions.window``, ``FitOptions.stride``), and each fit is
flown through

* the paper's maneuvers 1-3 (held out, as ``jaxflight reproduce`` flies
  them), and
* four validation maneuvers of the same kinds as maneuvers 1 and 2 but with
  other commands (alpha held, no altitude loop; bank-angle turns and
  sideslip turns, 65 s; the point-mass model first, then the rigid body with
  the commands it produced), which are neither in the training data nor
  the held-out set: the set on which a window could fairly be chosen.

Printed and written per setting: the trajectory-fit loss (its own windows,
so not comparable across settings), the maximum and RMS horizontal and the
maximum vertical distance (m) in every maneuver, and the seconds the fit
took. Results are written after each setting; a rerun skips the settings
already in the JSON file (``--json``), so an interrupted run resumes.

Run:
    python benchmarks/calibration_windows.py --json benchmarks/results/calibration_windows.json
    python benchmarks/calibration_windows.py --settings 2.5,5/2.5   # window[/stride] in s
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)


from jaxflight.calibrate import FitOptions, calibrate_condition, training_data, validate  # noqa: E402

ALTITUDE, AIRSPEED = 3000.0, 200.0
DEFAULT_SETTINGS = "2.5,2.5/1.25,4,5,5/2.5,5/1.25,10"
_d = math.radians
VALIDATION = {
    "bank_30": dict(alpha=_d(2.0), beta=0.0, phi=[(0.0, 0.0), (3.0, _d(30)), (25.0, _d(-30)), (47.0, _d(30))]),
    "bank_60": dict(alpha=_d(3.0), beta=0.0, phi=[(0.0, 0.0), (5.0, _d(60)), (35.0, 0.0)]),
    "sideslip_3": dict(alpha=_d(1.5), phi=0.0, beta=[(0.0, 0.0), (5.0, _d(3)), (30.0, _d(-3)), (50.0, 0.0)]),
    "sideslip_7": dict(alpha=_d(1.0), phi=0.0, beta=[(0.0, 0.0), (10.0, _d(-7)), (40.0, 0.0)]),
}
"""Validation maneuvers (schedule channels, rad and s; 65 s at 200 m/s from level trim, flown by
``calibrate.validate`` as maneuvers 1 and 2 are), like maneuvers 1 and 2 with other commands."""


def _distances(r: dict) -> dict:
    keys = ("max_horizontal_distance_m", "rms_horizontal_distance_m", "max_vertical_distance_m")
    return {k: round(float(r[k]), 2) for k in keys}


def _setting(text: str) -> tuple[float, float | None]:
    window, _, stride = text.partition("/")
    return float(window), (float(stride) if stride else None)


def main() -> None:
    parser = argparse.ArgumentParser(description="Held-out and validation distances of calibrations with other shooting windows.")
    parser.add_argument("--settings", default=DEFAULT_SETTINGS, help=f"window[/stride] in s, comma-separated (default {DEFAULT_SETTINGS})")
    parser.add_argument("--json", metavar="FILE", help="write (and resume from) the records in FILE")
    args = parser.parse_args()
    settings = [_setting(s) for s in args.settings.split(",") if s.strip()]
    path = Path(args.json) if args.json else None
    records = json.loads(path.read_text()) if path is not None and path.exists() else []
    done = {(r["window_s"], r["stride_s"]) for r in records}
    machine = {"machine": platform.processor() or platform.machine(), "jax": jax.__version__, "date": time.strftime("%Y-%m-%d")}
    data = training_data(ALTITUDE, AIRSPEED)
    for window, stride in settings:
        stride_s = window if stride is None else stride
        if (window, stride_s) in done:
            print(f"window {window:g} s, stride {stride_s:g} s: in {path} already")
            continue
        options = FitOptions(window=window, stride=stride)
        start = time.perf_counter()
        cal = calibrate_condition(ALTITUDE, AIRSPEED, options, data=data)
        fit_s = time.perf_counter() - start
        record = {
            "window_s": window, "stride_s": stride_s, "windows": cal.data["windows"], "fit_seconds": round(fit_s, 1),
            "loss": round(cal.loss["calibrated"]["fit"], 5),
            "tau_s": {k: round(float(getattr(cal.params, f"tau_{k}")), 4) for k in ("alpha", "beta", "phi", "phi_rate")},
            "cl_q": round(float(cal.params.cl_q), 3),
            "held_out": {k: _distances(v) for k, v in validate(cal.params).items()},
            "validation": {k: _distances(v) for k, v in validate(cal.params, tuple(VALIDATION), commands=VALIDATION).items()},
            **machine,
        }  # fmt: skip
        records.append(record)
        held = "  ".join(f"{k[-1]}: {v['max_horizontal_distance_m']:.1f}/{v['rms_horizontal_distance_m']:.1f}/{v['max_vertical_distance_m']:.1f}"
                         for k, v in record["held_out"].items())  # fmt: skip
        val = "  ".join(f"{k}: {v['max_horizontal_distance_m']:.1f}/{v['max_vertical_distance_m']:.1f}" for k, v in record["validation"].items())
        print(f"window {window:g} s, stride {stride_s:g} s ({record['windows']} windows, {fit_s:.0f} s): "
              f"held-out max h / RMS h / max v (m) {held}; validation max h / max v {val}", flush=True)  # fmt: skip
        if path is not None:
            path.write_text(json.dumps(records, indent=1))


if __name__ == "__main__":
    main()
