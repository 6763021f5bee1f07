"""How well the shipped calibration's drag matches the rigid body's: level-trim thrust of both models.

At every node of the calibration grid (1-9 km, 150-250 m/s) and at 300 m/s (beyond the grid, where
the F-16 climb's optimum dives), the rigid-body F-16 (:func:`jaxflight.f16.trim`) and the point
mass with the shipped calibration at that condition (:func:`jaxflight.point_mass.calibrated_params`,
clamped to the grid's 250 m/s) are trimmed level; a level trim's thrust is its drag (over
cos alpha), so their ratio is the point mass's drag error there. Also the params the F-16 climb
uses (6,000 m, 225 m/s) at the climb's conditions.

Run:
    python benchmarks/trim_drag.py --json benchmarks/results/trim_drag.json      # about 1 minute
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: trims in float64

import jax.numpy as jnp  # noqa: E402
from optimize_bryson import _machine, write_json  # noqa: E402

from jaxflight import f16  # noqa: E402
from jaxflight import point_mass as pm  # noqa: E402
from jaxflight.optimize.problems import F16_CLIMB_PARAMS_AT  # noqa: E402

ALTITUDES = (1000.0, 3000.0, 5000.0, 7000.0, 9000.0)
AIRSPEEDS = (150.0, 200.0, 250.0, 300.0)


def thrusts(rb, params, airspeed: float, altitude: float) -> tuple[float, float]:
    """(rigid-body, point-mass) level-trim thrust (N) at ``airspeed`` (m/s), ``altitude`` (m)."""
    trim = f16.trim(rb, airspeed, altitude)
    rb_thrust = float(f16.outputs(rb, trim.state, trim.controls).thrust)
    return rb_thrust, float(pm.trim(params, airspeed, altitude).command.thrust)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rb = f16.default_params(jnp.float64)
    rows = []
    print("point-mass level-trim thrust against the rigid body's (%), shipped calibration at each condition")
    print("altitude m  " + "  ".join(f"{v:>7.0f} m/s" for v in AIRSPEEDS))
    for h in ALTITUDES:
        line = []
        for v in AIRSPEEDS:
            a, b = thrusts(rb, pm.calibrated_params(h, min(v, 250.0), dtype=jnp.float64), v, h)
            rows.append({"altitude_m": h, "airspeed_m_s": v, "rigid_body_thrust_n": a, "point_mass_thrust_n": b,
                         "relative_difference": b / a - 1.0})  # fmt: skip
            line.append(f"{100 * (b / a - 1):+11.1f}")
        print(f"{h:10.0f}  " + "  ".join(line))
    climb = pm.calibrated_params(*F16_CLIMB_PARAMS_AT, dtype=jnp.float64).smooth()
    climb_rows = []
    for h, v in ((3000.0, 200.0), (2600.0, 300.0), (6000.0, 225.0), (9000.0, 250.0)):
        a, b = thrusts(rb, climb, v, h)
        climb_rows.append({"altitude_m": h, "airspeed_m_s": v, "rigid_body_thrust_n": a, "point_mass_thrust_n": b,
                           "relative_difference": b / a - 1.0})  # fmt: skip
        print(f"climb params {F16_CLIMB_PARAMS_AT}, at {h:.0f} m, {v:.0f} m/s: {100 * (b / a - 1):+.1f} %")
    result = {"benchmark": "trim_drag", "date": time.strftime("%Y-%m-%d"), "machine": _machine(), "jax": jax.__version__,
              "grid": rows, "climb_params_at": list(F16_CLIMB_PARAMS_AT), "climb": climb_rows}  # fmt: skip
    write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
