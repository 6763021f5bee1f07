"""Held-out validation: the paper's maneuvers 1-3 flown by the rigid body and the point-mass model.

The maneuvers are flown exactly as ``jaxflight reproduce`` flies them
(:mod:`jaxflight.study`): the point-mass model first, from its own trim, then
the rigid body with the commands it produced. Only the point-mass params
change. They are defined at the paper's condition (3000 m, 200 m/s).
"""

from __future__ import annotations

from jaxflight import point_mass as pm
from jaxflight import study as ex
from jaxflight.study import path_differences

HELD_OUT = ("maneuver_1", "maneuver_2", "maneuver_3")


def validate(params: pm.Params, names: tuple[str, ...] = HELD_OUT, dt: float = 0.01, commands: dict | None = None) -> dict:
    """Horizontal (and vertical) distances (m) between the models in each maneuver with the
    point-mass ``params`` (float64), as :func:`jaxflight.study.path_differences` gives them.
    ``commands``: maneuvers of one's own by name (in ``names``), flown as maneuvers 1 and 2 are
    (from level trim, no outer loops) with these schedule channels (rad, s; see
    :func:`jaxflight.autopilot.schedule`)."""
    s = ex.setup(dt, params=params)  # float64; refuses params that do not trim at the paper's condition
    runs = ex.run_maneuvers(s, tuple(names), commands)
    out = {}
    for name in names:
        a, b = runs[name]["rigid_body"].path, runs[name]["point_mass"].path
        out[name] = path_differences(a.x, a.y, a.h, b.x, b.y, b.h)
    return out
