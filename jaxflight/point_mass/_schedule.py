"""Point-mass params scheduled by altitude and airspeed: a calibration grid followed along a flight.

A :class:`ScheduledParams` holds the calibrated fields of every node of an altitude x airspeed
grid (the aerodynamic tables, the time constants, ``cl_q``, ``tau_phi_rate``) and the fields the
nodes share (mass, wing area, engine, ...). The model interpolates it bilinearly in altitude and
airspeed at the current state, at every evaluation of the vector field (every RK4 stage), inside
the compiled program, differentiably; everything that takes point-mass params takes one
(:func:`~jaxflight.point_mass.vector_field`, ``step``, ``simulate``, ``trim``, ``trim_grid``,
``linearize``, the closed loops, the sweeps).

It is never extrapolated: the values are those of the nearest edge outside the grid, and
``envelope_status`` reports ``LEFT_ENVELOPE`` there (limit ``"schedule"``,
:data:`jaxflight.envelope.LIMITS`), so that a rollout that leaves the grid ends with that status.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxflight._pytree import pytree_dataclass
from jaxflight import envelope as _envelope
from jaxflight._tables import Axis, lerp
from jaxflight._validate import concrete
from jaxflight.point_mass._params import MAX_CL_Q, Params

SCHEDULED = ("cl", "cd", "cc", "cx", "cy", "cz", "tau_alpha", "tau_beta", "tau_phi", "cl_q", "tau_phi_rate")
"""The fields of :class:`~jaxflight.point_mass.Params` a schedule interpolates (each where the
params have it); the tables by their values, on the breakpoints every node shares."""
TAU_FIELDS = ("tau_alpha", "tau_beta", "tau_phi", "tau_phi_rate")
"""The scheduled time constants (s)."""
SCHEDULE_TOLERANCE = 1e-6
"""Relative tolerance (of each axis' span) of the grid's edges in ``envelope_status``: round-off
at an edge node is not leaving the grid."""


@pytree_dataclass
class ScheduledParams:
    """Point-mass params that follow the flight: bilinear in altitude and airspeed between the nodes
    of a grid.

    Attributes:
        base: the params of one node: the fields the nodes share (mass, wing area, g, engine,
            chord, atmosphere) and the structure of the scheduled ones (the tables' breakpoints,
            which of the optional fields exist). Its scheduled fields are not used.
        nodes: for each name of :data:`SCHEDULED` that ``base`` has, the values at every node,
            shape ``(altitudes, airspeeds) + the field's shape`` (tables dimensionless, time
            constants s, cl_q dimensionless).
        altitude: the grid's altitudes (m), a table ``Axis`` (``jaxflight._tables``) of at least 2.
        airspeed: the grid's true airspeeds (m/s), an Axis of at least 2.
    """

    base: Params
    nodes: dict
    altitude: Axis
    airspeed: Axis

    # the fields every node shares, read through
    mass = property(lambda self: self.base.mass, doc="aircraft mass (kg)")
    wing_area = property(lambda self: self.base.wing_area, doc="reference area (m^2)")
    g = property(lambda self: self.base.g, doc="gravitational acceleration (m/s^2)")
    engine = property(lambda self: self.base.engine, doc="the F100 thrust tables")
    chord = property(lambda self: self.base.chord, doc="mean aerodynamic chord (m)")
    atmosphere = property(lambda self: self.base.atmosphere, doc="the atmosphere model's name")
    body_axes = property(lambda self: self.base.body_axes, doc="whether the tables are C_X, C_Y, C_Z")
    alpha_axis = property(lambda self: self.base.alpha_axis, doc="the tables' alpha_eff axis (rad)")
    beta_axis = property(lambda self: self.base.beta_axis, doc="the tables' beta_eff axis (rad)")
    second_order_bank = property(lambda self: self.base.second_order_bank, doc="whether State.phi_rate is a state")
    tau_phi_rate = property(
        lambda self: None if self.base.tau_phi_rate is None else self.nodes["tau_phi_rate"],
        doc="None (the first-order bank lag) or the nodes' tau_phi_rate (s)",
    )

    def at(self, altitude, airspeed) -> Params:
        """The params at ``altitude`` (m) and true ``airspeed`` (m/s): bilinear between the four
        nodes around them, the edge's values outside the grid (clamped, never extrapolated).
        Traceable and differentiable (inside the grid)."""
        return self._at(altitude, airspeed, self.nodes)

    def scalars_at(self, altitude, airspeed) -> Params:
        """As :meth:`at` for the scalar fields (time constants, cl_q); the tables are ``base``'s,
        not interpolated: for a caller that looks them up with :meth:`coefficients_at`."""
        return self._at(altitude, airspeed, {n: v for n, v in self.nodes.items() if n not in self.base.table_names})

    def _at(self, altitude, airspeed, nodes: dict) -> Params:
        (i, j), (fh, fv) = self._cell(altitude, airspeed)

        def mix(a):  # the four nodes around (h, v), one slice, bilinear
            extra = (1,) * (a.ndim - 2)
            wh, wv = jnp.reshape(fh, extra), jnp.reshape(fv, extra)
            c = lax.dynamic_slice(a, (i, j) + (jnp.int32(0),) * (a.ndim - 2), (2, 2) + a.shape[2:])
            return lerp(lerp(c[0, 0], c[0, 1], wv), lerp(c[1, 0], c[1, 1], wv), wh)

        changes = {}
        for name, values in nodes.items():
            field = getattr(self.base, name)
            changes[name] = field.replace(values=mix(values)) if hasattr(field, "values") else mix(values)
        return self.base.replace(**changes)

    def _cell(self, altitude, airspeed):
        h = jnp.clip(altitude, self.altitude.lower, self.altitude.upper)
        v = jnp.clip(airspeed, self.airspeed.lower, self.airspeed.upper)
        ch, cv = self.altitude.cell(h), self.airspeed.cell(v)
        return (ch.index, cv.index), (ch.offset, cv.offset)

    def coefficients_at(self, altitude, airspeed, alpha_cell, beta_cell) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
        """The three aerodynamic coefficients (``base.table_names``' order) at ``altitude`` (m),
        ``airspeed`` (m/s) and the tables' cells of alpha_eff and beta_eff (``Axis.cell``):
        the same values as looking them up in :meth:`at`'s tables, from the 16 nodes around the
        point alone (one slice of the stacked tables, not whole tables per aircraft)."""
        if getattr(self.base, self.base.table_names[0]).interpolation != "linear":  # splines: whole tables
            return self.at(altitude, airspeed).coefficients().columns_at(alpha_cell, beta_cell)
        (i, j), (fh, fv) = self._cell(altitude, airspeed)
        ka, kb, fa, fb = alpha_cell.index, beta_cell.index, alpha_cell.offset, beta_cell.offset
        stacked = jnp.stack([self.nodes[n] for n in self.base.table_names], axis=-1)
        zero = jnp.int32(0)
        c = lax.dynamic_slice(stacked, (i, j, ka.astype(jnp.int32), kb.astype(jnp.int32), zero), (2, 2, 2, 2, 3))
        c = lerp(c[0], c[1], fh)  # altitude
        c = lerp(c[0], c[1], fv)  # airspeed
        c = lerp(c[:, 0], c[:, 1], fb)  # beta_eff
        c = lerp(c[0], c[1], fa)  # alpha_eff
        return c[0], c[1], c[2]

    def smooth(self, interpolation: str = "cubic") -> "ScheduledParams":
        """This schedule with every node's tables made smooth in alpha_eff and beta_eff as
        :meth:`Params.smooth` makes them (``"cubic"`` or ``"smooth"``); altitude and airspeed stay
        bilinear between the nodes. The values are unchanged, so the nodes' tables are those of
        ``calibrated_params(h, v).smooth(interpolation)``."""
        return self.replace(base=self.base.smooth(interpolation))

    def inside(self, altitude, airspeed) -> jnp.ndarray:
        """Whether ``altitude`` (m) and ``airspeed`` (m/s) lie on the grid (its edges included, give or
        take :data:`SCHEDULE_TOLERANCE` of each span)."""
        slack = lambda axis: SCHEDULE_TOLERANCE * (axis.upper - axis.lower)  # noqa: E731
        return _envelope.within(altitude, self.altitude, slack(self.altitude)) & _envelope.within(airspeed, self.airspeed, slack(self.airspeed))

    def check(self) -> "ScheduledParams":
        """Check the shared params (:meth:`Params.check`), the nodes' fields and shapes, and that
        concrete time constants are positive and finite at every node; returns self."""
        if not isinstance(self.base, Params):
            raise TypeError(f"ScheduledParams.base must be jaxflight.point_mass.Params, got {type(self.base).__name__}")
        self.base.check()
        expected = set(_scheduled_names(self.base))
        if set(self.nodes) != expected:
            raise ValueError(f"ScheduledParams.nodes must hold {sorted(expected)} (the scheduled fields these params have), "
                             f"got {sorted(self.nodes)}")  # fmt: skip
        grid = (self.altitude.size, self.airspeed.size)
        for name, values in self.nodes.items():
            want = grid + jnp.shape(_field_values(self.base, name))
            if tuple(jnp.shape(values)) != want:
                raise ValueError(f"ScheduledParams.nodes[{name!r}] must have shape {want} (altitudes, airspeeds, ...), "
                                 f"got {tuple(jnp.shape(values))}")  # fmt: skip
        for name, values in self.nodes.items():
            v = concrete(values)
            if v is None:  # traced: checked where the values are concrete
                continue
            if not np.all(np.isfinite(v)):
                raise ValueError(f"ScheduledParams.nodes[{name!r}]: values must be finite")
            if name in TAU_FIELDS and (np.any(v < 0) or (name != "tau_phi_rate" and np.any(v == 0))):
                raise ValueError(f"ScheduledParams.nodes[{name!r}] must be positive time constants (s), got {v.ravel()}")
            if name == "cl_q" and np.any(np.abs(v) > MAX_CL_Q):
                raise ValueError(f"ScheduledParams.nodes['cl_q'] must lie within +-{MAX_CL_Q:g}, got {v.ravel()}")
        return self

    def shortest(self, name: str):
        """The smallest concrete value of the time constant ``name`` (s) over the nodes, or None if
        traced or absent (for the step-size check)."""
        v = concrete(self.nodes[name]) if name in self.nodes else None
        return None if v is None else float(np.min(v))


def _field_values(params: Params, name: str):
    field = getattr(params, name)
    return field.values if hasattr(field, "values") else field


def _scheduled_names(params: Params) -> list[str]:
    return [n for n in SCHEDULED if getattr(params, n) is not None]


def params_at(params, altitude, airspeed) -> Params:
    """``params`` itself (:class:`Params`) or a :class:`ScheduledParams` evaluated at ``altitude``
    (m) and ``airspeed`` (m/s)."""
    return params.at(altitude, airspeed) if isinstance(params, ScheduledParams) else params


def schedule_of(nodes: dict, altitudes, airspeeds) -> ScheduledParams:
    """A :class:`ScheduledParams` from ``{(i, j): Params}``, one per node of the grid
    ``altitudes`` (m) x ``airspeeds`` (m/s) (each increasing, at least 2 values). The nodes must
    share everything :data:`SCHEDULED` does not hold, and the tables' breakpoints."""
    hs, vs = (tuple(float(x) for x in np.asarray(a, float).ravel()) for a in (altitudes, airspeeds))
    if len(hs) < 2 or len(vs) < 2:
        raise ValueError(f"a schedule needs at least 2 altitudes and 2 airspeeds, got {len(hs)} x {len(vs)}; "
                         "a single condition is plain point_mass.Params")  # fmt: skip
    missing = [(i, j) for i in range(len(hs)) for j in range(len(vs)) if (i, j) not in nodes]
    if missing:
        raise ValueError(f"a schedule needs params at every node; missing {missing}")
    base = nodes[0, 0]
    names = _scheduled_names(base)
    for key, p in nodes.items():
        if _scheduled_names(p) != names or p.table_names != base.table_names or p.atmosphere != base.atmosphere:
            raise ValueError(f"the params of node {key} do not have the fields of node (0, 0) ({names}, tables {base.table_names})")
        for t in base.table_names:
            if getattr(p, t).row_axis != getattr(base, t).row_axis or getattr(p, t).col_axis != getattr(base, t).col_axis:
                raise ValueError(f"the {t} table of node {key} has other breakpoints than node (0, 0)'s: a schedule interpolates values")
    stacked = {
        n: jnp.stack([jnp.stack([jnp.asarray(_field_values(nodes[i, j], n)) for j in range(len(vs))]) for i in range(len(hs))])
        for n in names
    }
    return ScheduledParams(base=base, nodes=stacked, altitude=Axis(hs, "altitude"), airspeed=Axis(vs, "airspeed")).check()
