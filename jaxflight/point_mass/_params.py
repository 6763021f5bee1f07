"""Parameters of the four-control point-mass model.

The aerodynamic data are three tables over (alpha_eff, beta_eff): the lift,
drag and side-force coefficients C_L, C_D, C_C of the paper's Eqs. (19)-(21).
The default tables are the paper's Table 1 (body-axis C_X, C_Y, C_Z of the
F-16 at h = 3000 m, V = 200 m/s; ``jaxflight/data/paper_table1.json``)
converted by Eqs. (36)-(38) at each breakpoint; the time constants are
tau_alpha = 0.4 s, tau_beta = 0.4 s, tau_phi = 0.45 s (same source). Mass,
wing area, g and the engine are the rigid-body F-16's (Stevens & Lewis), so
the two models share everything the point mass does not replace.
"""

from __future__ import annotations

import functools
import json
from importlib import resources

import jax.numpy as jnp
import numpy as np

from jaxflight import atmosphere, units
from jaxflight._pytree import pytree_dataclass, static
from jaxflight._tables import Axis, Table2D, stack
from jaxflight._validate import concrete
from jaxflight.engine import EngineParams
from jaxflight.frames import WindToBody

TAU_NAMES = ("tau_alpha", "tau_beta", "tau_phi")
MAX_CL_Q = 100.0
"""Largest |Params.cl_q| accepted: aircraft have 5-40; near 4 m / (rho S chord) (316 for the F-16 at
sea level) the pitch-rate lift's solution becomes singular."""


@pytree_dataclass
class Params:
    """Everything the point-mass model needs besides its state and command.

    Attributes:
        cl, cd, cc: lift, drag and side-force coefficients (dimensionless)
            over (alpha_eff, beta_eff) in rad; the three tables share their
            breakpoints. Lift acts along -z, drag along -x and side force
            along -y of the air-relative wind axes. Their values are arrays
            that ``grad`` reaches.
        tau_alpha, tau_beta, tau_phi: time constants (s) of the first-order
            lags of alpha, beta and bank angle behind their commands
            (Eqs. 33-35).
        mass: aircraft mass (kg).
        wing_area: reference area S (m^2).
        g: gravitational acceleration (m/s^2).
        engine: the F100 thrust tables (N over altitude m, Mach), shared with
            the rigid-body model.
        cl_q: optional pitch-rate lift derivative (dimensionless, per unit of
            the nondimensional pitch rate chord q / (2 V_a)), beyond the
            paper's model: lift coefficient C_L(alpha_eff, beta_eff) +
            cl_q chord q / (2 V_a), q the body's pitch rate as the point
            mass knows it (the pitch rate of the wind axes plus alpha',
            see :mod:`jaxflight.point_mass`). ``None`` (the default and the
            paper's model) leaves it out of the computation. Physical values
            (the F-16's is about 25) are far below 4 m / (rho S chord), where
            the solved pitch rate's denominator passes zero (for the F-16
            about 316 at sea level, 425 at 3000 m); ``check`` refuses
            |cl_q| above :data:`MAX_CL_Q`.
        chord: mean aerodynamic chord (m), the rigid-body F-16's; used only
            with ``cl_q``.
        tau_phi_rate: optional time constant (s) of a second-order bank
            response, beyond the paper's model: the bank rate lags the rate
            of Eq. (35), (phi_c - phi) / tau_phi, by tau_phi_rate
            (``State.phi_rate`` is then a state; see
            :mod:`jaxflight.point_mass`). ``None`` (the default and the
            paper's model): the first-order bank lag. ``0``: that lag
            exactly (the limit tau_phi_rate -> 0: phi' = (phi_c - phi) /
            tau_phi), with ``State.phi_rate`` carried but held; such params
            share a PyTree, and so compiled programs and ``vmap`` batches,
            with second-order ones.
        atmosphere: static name, ``"stevens_lewis"`` or ``"isa1976"``.
    """

    cl: Table2D
    cd: Table2D
    cc: Table2D
    tau_alpha: jnp.ndarray
    tau_beta: jnp.ndarray
    tau_phi: jnp.ndarray
    mass: jnp.ndarray
    wing_area: jnp.ndarray
    g: jnp.ndarray
    engine: EngineParams
    cl_q: jnp.ndarray | None = None
    chord: jnp.ndarray | None = None
    tau_phi_rate: jnp.ndarray | None = None
    atmosphere: str = static(default=atmosphere.STEVENS_LEWIS)

    @property
    def second_order_bank(self) -> bool:
        """Whether the bank response is second order: ``tau_phi_rate`` given and not 0 (a traced
        value counts as second order; ``None`` and 0 are Eq. (35)'s first-order lag)."""
        if self.tau_phi_rate is None:
            return False
        value = concrete(self.tau_phi_rate)
        return value is None or float(value) != 0.0

    def smooth(self) -> "Params":
        """These params with C_L, C_D, C_C interpolated by natural cubic splines through the same
        nodes instead of bilinearly: twice continuously differentiable in alpha_eff and beta_eff,
        for trajectory optimisation (an optimum of piecewise-linear tables sits on a breakpoint,
        where the derivatives jump and Newton's method does not converge). Between nodes the
        coefficients differ from the bilinear ones by the tables' curvature."""
        return self.replace(**{n: getattr(self, n).replace(interpolation="cubic") for n in ("cl", "cd", "cc")})

    def coefficients(self) -> Table2D:
        """C_L, C_D, C_C as one table with a trailing axis of 3 (one lookup)."""
        return stack(self.cl, self.cd, self.cc)

    def check(self) -> Params:
        """Raise ``ValueError`` naming the field if the params are not usable.

        Shapes are checked always (also on traced params); values (finite,
        positive time constants and masses) when they are concrete.
        """
        atmosphere.check_model(self.atmosphere)
        for name in ("cl", "cd", "cc"):
            table = getattr(self, name)
            if not isinstance(table, Table2D):
                raise TypeError(f"Params.{name} must be a jaxflight Table2D over (alpha_eff, beta_eff), got {type(table).__name__}")
            want = (table.row_axis.size, table.col_axis.size)
            if tuple(jnp.shape(table.values)) != want:
                raise ValueError(
                    f"Params.{name}: values must have shape {want} to match its breakpoints "
                    f"({table.row_axis.size} alpha_eff x {table.col_axis.size} beta_eff), got {tuple(jnp.shape(table.values))}"
                )
        if not (self.cl.row_axis == self.cd.row_axis == self.cc.row_axis and self.cl.col_axis == self.cd.col_axis == self.cc.col_axis):
            raise ValueError("Params.cl, cd and cc must share their alpha_eff and beta_eff breakpoints")
        optional = ("tau_phi_rate",) if self.tau_phi_rate is not None else ()
        for name in (*TAU_NAMES, *optional, "mass", "wing_area", "g"):
            value = getattr(self, name)
            if jnp.shape(value) != ():
                raise ValueError(f"Params.{name} must be a scalar, got shape {jnp.shape(value)}; batch params with jax.vmap")
            value_np = concrete(value)
            if name == "tau_phi_rate" and value_np is not None and value_np == 0:
                continue  # the first-order lag exactly
            if value_np is not None and not (np.isfinite(value_np) and value_np > 0):
                unit = "s" if name.startswith("tau") else {"mass": "kg", "wing_area": "m^2", "g": "m/s^2"}[name]
                zero = " or 0 (the first-order bank lag exactly)" if name == "tau_phi_rate" else ""
                raise ValueError(f"Params.{name} must be a positive, finite number ({unit}){zero}, got {float(value_np)!r}")
        for name in ("cl", "cd", "cc"):
            value_np = concrete(getattr(self, name).values)
            if value_np is not None and not np.all(np.isfinite(value_np)):
                raise ValueError(f"Params.{name}: table values must be finite")
        if self.cl_q is not None:
            if self.chord is None:
                raise ValueError("Params.cl_q needs Params.chord (m), the chord that makes the pitch rate nondimensional")
            if jnp.shape(self.cl_q) != ():
                raise ValueError(f"Params.cl_q must be a scalar, got shape {jnp.shape(self.cl_q)}; batch params with jax.vmap")
            value_np = concrete(self.cl_q)
            if value_np is not None and not (np.isfinite(value_np) and abs(value_np) <= MAX_CL_Q):
                raise ValueError(f"Params.cl_q must be a finite number within +-{MAX_CL_Q:g} (lift per unit chord q / (2 V_a); "
                                 f"aircraft have 5-40), got {float(value_np)!r}")  # fmt: skip
        if self.chord is not None:
            if jnp.shape(self.chord) != ():
                raise ValueError(f"Params.chord must be a scalar, got shape {jnp.shape(self.chord)}")
            value_np = concrete(self.chord)
            if value_np is not None and not (np.isfinite(value_np) and value_np > 0):
                raise ValueError(f"Params.chord must be a positive, finite length (m), got {float(value_np)!r}")
        return self


@functools.lru_cache(maxsize=1)
def _table1() -> dict:
    return json.loads(resources.files("jaxflight").joinpath("data/paper_table1.json").read_text())


def body_to_wind_coefficients(cx, cy, cz, alpha, beta):
    """C_L, C_D, C_C from body-axis C_X, C_Y, C_Z at (alpha, beta) (rad): the
    paper's Eqs. (36)-(38), i.e. the body-axis force rotated into wind axes
    with lift, drag and side force counted along -z, -x and -y."""
    e1 = WindToBody(np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta))
    x, y, z = e1.body_to_wind(cx, cy, cz)
    return -z, -x, -y


def paper_time_constants() -> dict[str, float]:
    """The paper's time constants (s) of the alpha, beta and bank lags, ``{"alpha", "beta", "phi"}``
    (Table 1's source; ``jaxflight/data/paper_table1.json``)."""
    tau = _table1()["time_constants_s"]
    return {name: float(tau[f"tau_{name}"]) for name in ("alpha", "beta", "phi")}


def paper_step_commands() -> dict[str, float]:
    """The commands of the paper's step responses (Figs. 6-10), SI: ``alpha``, ``phi``, ``beta``
    (rad), ``speed`` (m/s), ``thrust`` (N) (``jaxflight/data/paper_table1.json``)."""
    steps = _table1()["step_commands"]
    return {"alpha": steps["alpha_rad"], "phi": steps["phi_rad"], "beta": steps["beta_rad"], "speed": steps["speed_m_s"],
            "thrust": steps["thrust_n"]}  # fmt: skip


def paper_table1() -> dict[str, np.ndarray]:
    """The paper's Table 1 in SI: ``alpha``, ``beta`` breakpoints (rad) and the
    body-axis ``CX``, ``CY``, ``CZ`` arrays (alpha x beta), float64."""
    raw = _table1()
    return {
        "alpha": np.asarray(raw["axes"]["alpha_deg"], float) * units.DEG,
        "beta": np.asarray(raw["axes"]["beta_deg"], float) * units.DEG,
        **{k: np.asarray(raw[k], float) for k in ("CX", "CY", "CZ")},
    }


def default_params(dtype=None, *, atmosphere_model: str = atmosphere.STEVENS_LEWIS) -> Params:
    """The paper's point-mass F-16: Table 1 converted to C_L, C_D, C_C, its
    time constants, and the rigid-body F-16's mass, wing area, g, engine and
    chord; no pitch-rate lift (``cl_q`` None), as in the paper.

    Args:
        dtype: floating dtype of every array (default: JAX's default float).
        atmosphere_model: ``"stevens_lewis"`` (the book's) or ``"isa1976"``.
    """
    from jaxflight.f16 import default_params as f16_params  # the shared airframe and engine

    dtype = jnp.result_type(float) if dtype is None else jnp.dtype(dtype)
    table = paper_table1()
    a, b = np.meshgrid(table["alpha"], table["beta"], indexing="ij")
    coefficients = body_to_wind_coefficients(table["CX"], table["CY"], table["CZ"], a, b)
    alpha_axis = Axis(tuple(table["alpha"]), "alpha_eff")
    beta_axis = Axis(tuple(table["beta"]), "beta_eff")
    cl, cd, cc = (Table2D(values=jnp.asarray(c, dtype), row_axis=alpha_axis, col_axis=beta_axis) for c in coefficients)
    rigid = f16_params(dtype, atmosphere_model=atmosphere_model)
    tau = _table1()["time_constants_s"]
    return Params(
        cl=cl, cd=cd, cc=cc,
        tau_alpha=jnp.asarray(tau["tau_alpha"], dtype), tau_beta=jnp.asarray(tau["tau_beta"], dtype),
        tau_phi=jnp.asarray(tau["tau_phi"], dtype),
        mass=rigid.mass, wing_area=rigid.wing_area, g=rigid.g, engine=rigid.engine, chord=rigid.chord,
        atmosphere=atmosphere.check_model(atmosphere_model),
    ).check()  # fmt: skip
