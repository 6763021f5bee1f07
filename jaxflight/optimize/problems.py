"""Built-in optimal-control problems.

    bryson_min_time_climb: Bryson's minimum time to climb of a supersonic
        interceptor (:mod:`jaxflight.bryson`), the solver's external check.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxflight import bryson
from jaxflight.optimize._problem import Problem


def bryson_data(params: bryson.Params | None = None, initial_mass=None, final_altitude=None, dtype=jnp.float64) -> dict:
    """The data of a minimum-time climb: params, initial state (SI), final altitude (m) and Mach.

    ``initial_mass`` (kg) and ``final_altitude`` (m) default to the published problem's."""
    spec = bryson.data()["problem"]
    x0 = spec["initial"]
    mass = x0["m"] if initial_mass is None else initial_mass
    return {
        "params": params if params is not None else bryson.default_params(dtype),
        "initial": jnp.asarray([x0["r"], x0["h"], x0["v"], x0["gamma"], mass], dtype),
        "final_altitude": jnp.asarray(spec["final"]["h"] if final_altitude is None else final_altitude, dtype),
        "final_mach": jnp.asarray(spec["final"]["M"], dtype),
    }


def bryson_min_time_climb(intervals: int = 1000, segments: int = 50, substeps: int = 4) -> Problem:
    """Bryson's minimum time to climb (``jaxflight/data/bryson_min_time_climb.json``): from
    100 m, 135.964 m/s level to 20 km, Mach 1, level, alpha within +-8 deg, altitude within
    100 m .. 20 km and Mach within 0.1 .. 1.8 at every node; minimise the final time.

    The altitude ceiling is the final altitude of the problem's data (20 km unless changed).
    Pair it with :func:`bryson_data` and :func:`bryson_guess`."""
    spec = bryson.data()["problem"]
    h_lo, _ = spec["path"]["h_m"]
    m_lo, m_hi = spec["path"]["M"]
    a_lo, a_hi = np.radians(spec["path"]["alpha_deg"])

    def dynamics(x, u, t, data):
        return bryson.vector_field(data["params"], x, u[0])

    def path(x, u, t, data):
        return jnp.stack([x[1], x[1] - data["final_altitude"], bryson.mach_number(x[1], x[2])])

    def terminal(x, u, T, data):
        return jnp.stack(
            [x[1] - data["final_altitude"], bryson.mach_number(x[1], x[2]) - data["final_mach"], x[3]]
        )

    return Problem(
        dynamics=dynamics, state_names=bryson.STATE_NAMES, control_names=bryson.CONTROL_NAMES,
        initial_state=lambda data: data["initial"],
        state_scale=[1e5, 1e4, 300.0, 1.0, 2e4], control_scale=[0.1], time_scale=300.0,
        intervals=intervals, segments=segments, substeps=substeps,
        control_lower=[a_lo], control_upper=[a_hi],
        path=path, path_names=("h (m)", "h - final altitude (m)", "Mach"),
        path_lower=[h_lo, -np.inf, m_lo], path_upper=[np.inf, 0.0, m_hi], path_scale=[1e4, 1e4, 1.0],
        terminal=terminal, terminal_names=("h (m)", "Mach", "gamma (rad)"), terminal_scale=[1e4, 1.0, 1.0],
        minimize_time=True, cost_scale=300.0, horizon=None, horizon_bounds=(50.0, 1000.0),
        name="bryson_min_time_climb",
    )  # fmt: skip


def bryson_guess(problem: Problem, data: dict):
    """A straight-line guess (as the dymos example's): to the final altitude at Mach 0.96,
    110 km downrange, 15 % of the mass burnt, alpha 1 deg, 350 s."""
    x0 = data["initial"]
    final = jnp.stack([jnp.asarray(110e3, x0.dtype), data["final_altitude"], jnp.asarray(283.0, x0.dtype), 0.0 * x0[0], 0.85 * x0[4]])
    states = x0[None] + jnp.linspace(0.0, 1.0, problem.intervals + 1, dtype=x0.dtype)[:, None] * (final - x0)[None]
    controls = jnp.full((problem.intervals + 1, 1), np.radians(1.0), x0.dtype)
    return states, controls, jnp.asarray(350.0, x0.dtype)
