"""Parameters of the four-control point-mass model.

The aerodynamic data are three tables over (alpha_eff, beta_eff), in one of two
readings (a static choice: params of the two readings are different PyTrees,
so one compiled program never silently flies the other):

* body axes, as the paper reads its Table 1 (the text above Eqs. 36-38):
  ``cx``, ``cy``, ``cz``, the body-axis force coefficients C_X, C_Y, C_Z,
  looked up at the current (alpha_eff, beta_eff) and converted to the lift,
  drag and side-force coefficients C_L, C_D, C_C of Eqs. (19)-(21) by Eqs.
  (36)-(38) at those same angles. :func:`default_params` holds Table 1 so.
* wind axes: ``cl``, ``cd``, ``cc``, the C_L, C_D, C_C tables themselves,
  interpolated directly. Calibrations (``jaxflight calibrate``, the shipped
  schedule) fit and store these; ``default_params(tables="wind")`` is Table 1
  converted node by node, exact at the nodes, straight-lined between them.

Table 1 (body-axis C_X, C_Y, C_Z of the F-16 at h = 3000 m, V = 200 m/s;
``jaxflight/data/paper_table1.json``) comes with tau_alpha = 0.4 s, tau_beta =
0.4 s, tau_phi = 0.45 s (same source). Mass, wing area, g and the engine are
the rigid-body F-16's (Stevens & Lewis), so the two models share everything
the point mass does not replace.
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
            over (alpha_eff, beta_eff) in rad (the wind-axis reading), or
            None where ``cx``, ``cy``, ``cz`` are given; the three tables
            share their breakpoints. Lift acts along -z, drag along -x and
            side force along -y of the air-relative wind axes. Their values
            are arrays that ``grad`` reaches.
        cx, cy, cz: body-axis force coefficients C_X, C_Y, C_Z (dimensionless)
            over (alpha_eff, beta_eff) in rad (the body-axis reading, the
            paper's: converted to C_L, C_D, C_C by Eqs. 36-38 at the current
            angles), or None (the default) where ``cl``, ``cd``, ``cc`` are
            given. Exactly one of the two sets is given.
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

    cl: Table2D | None
    cd: Table2D | None
    cc: Table2D | None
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
    cx: Table2D | None = None
    cy: Table2D | None = None
    cz: Table2D | None = None
    atmosphere: str = static(default=atmosphere.STEVENS_LEWIS)

    @property
    def body_axes(self) -> bool:
        """Whether the tables are body-axis C_X, C_Y, C_Z (converted at the current angles, as the
        paper reads Table 1) rather than C_L, C_D, C_C."""
        return self.cx is not None

    @property
    def table_names(self) -> tuple[str, str, str]:
        """The fields holding the tables: ``("cx", "cy", "cz")`` or ``("cl", "cd", "cc")``."""
        return ("cx", "cy", "cz") if self.body_axes else ("cl", "cd", "cc")

    @property
    def alpha_axis(self) -> Axis:
        """The tables' alpha_eff breakpoints (rad)."""
        return getattr(self, self.table_names[0]).row_axis

    @property
    def beta_axis(self) -> Axis:
        """The tables' beta_eff breakpoints (rad)."""
        return getattr(self, self.table_names[0]).col_axis

    def wind_coefficients(self, alpha_eff, beta_eff) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
        """C_L, C_D, C_C at (alpha_eff, beta_eff) (rad; arrays of one shape) in either reading."""
        if not self.body_axes:
            return self.cl(alpha_eff, beta_eff), self.cd(alpha_eff, beta_eff), self.cc(alpha_eff, beta_eff)
        return body_to_wind_coefficients(self.cx(alpha_eff, beta_eff), self.cy(alpha_eff, beta_eff),
                                         self.cz(alpha_eff, beta_eff), alpha_eff, beta_eff)  # fmt: skip

    def wind_tables(self) -> "Params":
        """These params in the wind-axis reading: body-axis tables converted to C_L, C_D, C_C node
        by node (Eqs. 36-38 at each breakpoint; the same coefficients at the nodes, straight lines
        between them, where the body-axis reading curves); wind-axis params unchanged. What a
        calibration corrects and a calibration file stores."""
        if not self.body_axes:
            return self
        a, b = jnp.meshgrid(jnp.asarray(self.alpha_axis.breakpoints), jnp.asarray(self.beta_axis.breakpoints), indexing="ij")
        dtype = jnp.result_type(self.cx.values)
        converted = body_to_wind_coefficients(self.cx.values, self.cy.values, self.cz.values, a.astype(dtype), b.astype(dtype))
        cl, cd, cc = (self.cx.replace(values=c) for c in converted)
        return self.replace(cl=cl, cd=cd, cc=cc, cx=None, cy=None, cz=None)

    @property
    def second_order_bank(self) -> bool:
        """Whether the bank response is second order: ``tau_phi_rate`` given and not 0 (a traced
        value counts as second order; ``None`` and 0 are Eq. (35)'s first-order lag)."""
        if self.tau_phi_rate is None:
            return False
        value = concrete(self.tau_phi_rate)
        return value is None or float(value) != 0.0

    def smooth(self, interpolation: str = "cubic") -> "Params":
        """These params with C_L, C_D, C_C (or C_X, C_Y, C_Z) twice continuously differentiable in
        alpha_eff and beta_eff, for trajectory optimisation (an optimum of piecewise-linear tables
        sits on a breakpoint, where the derivatives jump and Newton's method does not converge).

        ``interpolation`` (``Table2D``'s):

        * ``"cubic"`` (the default, the F-16 problems' tables): natural cubic splines through the
          nodes. They depart from the bilinear tables between nodes by the tables' curvature:
          the calibrated drag polar is convex, the splines run below its chords, and the shipped
          calibration's level-trim drag is 0.1-14.3 % below the bilinear params' (more than 8 %
          at 21 of 35 conditions of the grid; ``tests/test_optimize_f16.py``).
        * ``"smooth"``: the bilinear tables with the kink at every breakpoint rounded over a
          quarter of the narrower cell beside it, equal to them elsewhere: the calibrated
          aircraft's drag (level trims within 3.0 % of the bilinear params' at the same 35
          conditions, 20 of them equal). Its curvature is concentrated at the breakpoints, and BFGS did not
          converge the F-16 climb on it in 1,500 iterations (``benchmarks/README.md``)."""
        if interpolation not in ("cubic", "smooth"):
            raise ValueError(f"Params.smooth: interpolation must be 'cubic' or 'smooth', got {interpolation!r}")
        return self.replace(**{n: getattr(self, n).replace(interpolation=interpolation) for n in self.table_names})

    def coefficients(self) -> Table2D:
        """The three tables as one with a trailing axis of 3 (one lookup): C_L, C_D, C_C, or in the
        body-axis reading C_X, C_Y, C_Z (:attr:`body_axes`)."""
        return stack(*(getattr(self, n) for n in self.table_names))

    def check(self) -> Params:
        """Raise ``ValueError`` naming the field if the params are not usable.

        Shapes are checked always (also on traced params); values (finite,
        positive time constants and masses) when they are concrete.
        """
        atmosphere.check_model(self.atmosphere)
        given = {n for n in ("cl", "cd", "cc", "cx", "cy", "cz") if getattr(self, n) is not None}
        if given not in ({"cl", "cd", "cc"}, {"cx", "cy", "cz"}):
            raise ValueError(f"Params: give the tables cl, cd, cc (wind axes) or cx, cy, cz (body axes), all three of one "
                             f"set and none of the other; got {', '.join(sorted(given)) or 'none'}")  # fmt: skip
        names = self.table_names
        for name in names:
            table = getattr(self, name)
            if not isinstance(table, Table2D):
                raise TypeError(f"Params.{name} must be a jaxflight Table2D over (alpha_eff, beta_eff), got {type(table).__name__}")
            want = (table.row_axis.size, table.col_axis.size)
            if tuple(jnp.shape(table.values)) != want:
                raise ValueError(
                    f"Params.{name}: values must have shape {want} to match its breakpoints "
                    f"({table.row_axis.size} alpha_eff x {table.col_axis.size} beta_eff), got {tuple(jnp.shape(table.values))}"
                )
        first, second, third = (getattr(self, n) for n in names)
        if not (first.row_axis == second.row_axis == third.row_axis and first.col_axis == second.col_axis == third.col_axis):
            raise ValueError(f"Params.{names[0]}, {names[1]} and {names[2]} must share their alpha_eff and beta_eff breakpoints")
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
        for name in names:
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
    with lift, drag and side force counted along -z, -x and -y (NumPy or JAX arrays)."""
    xp = np if all(isinstance(v, (np.ndarray, float, int)) for v in (cx, cy, cz, alpha, beta)) else jnp
    return rotate_coefficients(WindToBody(xp.sin(alpha), xp.cos(alpha), xp.sin(beta), xp.cos(beta)), cx, cy, cz)


def rotate_coefficients(e1: WindToBody, cx, cy, cz):
    """Eqs. (36)-(38) with the sines and cosines of (alpha, beta) given (``e1``): C_L, C_D, C_C
    of the body-axis C_X, C_Y, C_Z (no trigonometry: what the model's step calls)."""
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


def default_params(dtype=None, *, atmosphere_model: str = atmosphere.STEVENS_LEWIS, tables: str = "body") -> Params:
    """The paper's point-mass F-16: Table 1, its time constants, and the rigid-body F-16's mass,
    wing area, g, engine and chord; no pitch-rate lift (``cl_q`` None), as in the paper.

    Args:
        dtype: floating dtype of every array (default: JAX's default float).
        atmosphere_model: ``"stevens_lewis"`` (the book's) or ``"isa1976"``.
        tables: ``"body"`` (default): Table 1 as the paper reads it, body-axis C_X, C_Y, C_Z
            looked up at the current (alpha_eff, beta_eff) and converted by Eqs. (36)-(38) at those
            angles; ``"wind"``: Table 1 converted to C_L, C_D, C_C node by node (the same at the
            nodes; between them the curved -C_Z sin(alpha) part of the drag straight-lined: at the
            level trim of 200 m/s, 3000 m, C_D 0.0297 against the body-axis reading's 0.0217).
    """
    from jaxflight.f16 import default_params as f16_params  # the shared airframe and engine

    if tables not in TABLE_READINGS:
        raise ValueError(f"tables must be one of {', '.join(map(repr, TABLE_READINGS))}, got {tables!r}")
    dtype = jnp.result_type(float) if dtype is None else jnp.dtype(dtype)
    table = paper_table1()
    alpha_axis = Axis(tuple(table["alpha"]), "alpha_eff")
    beta_axis = Axis(tuple(table["beta"]), "beta_eff")
    cx, cy, cz = (Table2D(values=jnp.asarray(table[k], dtype), row_axis=alpha_axis, col_axis=beta_axis) for k in ("CX", "CY", "CZ"))
    rigid = f16_params(dtype, atmosphere_model=atmosphere_model)
    tau = _table1()["time_constants_s"]
    params = Params(
        cl=None, cd=None, cc=None, cx=cx, cy=cy, cz=cz,
        tau_alpha=jnp.asarray(tau["tau_alpha"], dtype), tau_beta=jnp.asarray(tau["tau_beta"], dtype),
        tau_phi=jnp.asarray(tau["tau_phi"], dtype),
        mass=rigid.mass, wing_area=rigid.wing_area, g=rigid.g, engine=rigid.engine, chord=rigid.chord,
        atmosphere=atmosphere.check_model(atmosphere_model),
    )  # fmt: skip
    if tables == "wind":  # node by node in float64, then cast
        a, b = np.meshgrid(table["alpha"], table["beta"], indexing="ij")
        cl, cd, cc = (Table2D(values=jnp.asarray(c, dtype), row_axis=alpha_axis, col_axis=beta_axis)
                      for c in body_to_wind_coefficients(table["CX"], table["CY"], table["CZ"], a, b))  # fmt: skip
        params = params.replace(cl=cl, cd=cd, cc=cc, cx=None, cy=None, cz=None)
    return params.check()


TABLE_READINGS = ("body", "wind")
"""How :func:`default_params` reads Table 1: ``"body"`` (C_X, C_Y, C_Z converted at the current
angles, as the paper does) or ``"wind"`` (converted to C_L, C_D, C_C at the nodes)."""
