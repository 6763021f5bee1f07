"""Held-out validation: the paper's maneuvers 1-3 flown by the rigid body and the point-mass model.

The maneuvers are flown exactly as ``jaxflight reproduce`` flies them
(:mod:`jaxflight.study`): the point-mass model first, from its own trim, then
the rigid body with the commands it produced. Only the point-mass params
change. They are defined at the paper's condition (3000 m, 200 m/s).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxflight import f16
from jaxflight import point_mass as pm
from jaxflight import study as ex
from jaxflight.autopilot import default_gains
from jaxflight.status import Status, describe
from jaxflight.study import path_differences

HELD_OUT = ("maneuver_1", "maneuver_2", "maneuver_3")
PAPER_MAX_HORIZONTAL_M = {"maneuver_1": 100.0, "maneuver_2": 120.0, "maneuver_3": 30.0}
"""The paper's maximum horizontal distances between its two models (Figs. 11, 17, 23)."""


def validate(params: pm.Params, names: tuple[str, ...] = HELD_OUT, dt: float = 0.01, commands: dict | None = None) -> dict:
    """Horizontal (and vertical) distances (m) between the models in each maneuver with the
    point-mass ``params`` (float64), as :func:`jaxflight.study.path_differences` gives them.
    ``commands``: maneuvers of one's own by name (in ``names``), flown as maneuvers 1 and 2 are
    (from level trim, no outer loops) with these schedule channels (rad, s; see
    :func:`jaxflight.autopilot.schedule`)."""
    params = jax.tree.map(lambda a: jnp.asarray(a, jnp.float64) if hasattr(a, "dtype") else a, params)
    rb_params = f16.default_params(jnp.float64)
    rb_trim = f16.trim(rb_params, ex.AIRSPEED, ex.ALTITUDE)
    params = ex.same_program(params)
    pm_trim = pm.trim(params, ex.AIRSPEED, ex.ALTITUDE)
    if int(pm_trim.status) != Status.OK:
        raise ValueError(f"the point-mass model with these params does not trim at 3000 m, 200 m/s: {describe(pm_trim.status)}")
    s = ex.Setup(rb_params=rb_params, pm_params=params, gains=default_gains().astype(jnp.float64), rb_trim=rb_trim,
                 pm_trim=pm_trim, dtype=jnp.float64, dt=ex.check_dt(dt))  # fmt: skip
    runs = ex.run_maneuvers(s, tuple(names), commands)
    out = {}
    for name in names:
        a, b = runs[name]["rigid_body"].path, runs[name]["point_mass"].path
        out[name] = path_differences(a.x, a.y, a.h, b.x, b.y, b.h)
    return out
