"""Parameters of the Stevens & Lewis F-16: tables, airframe, engine, actuators.

Everything is loaded from ``jaxflight/data/f16_stevens_lewis_tables.json`` (the
published data of Stevens & Lewis, *Aircraft Control and Simulation*,
Appendix A; aerodynamics from NASA TP-1538; CL's alpha = 15-25 deg columns as the book
prints them, not as AeroBench has them) and converted to SI once, here:
breakpoints in rad and m, forces in N, inertia terms in kg m^2. Table values
and physical constants are arrays (``grad`` reaches them); breakpoints and
model choices are static.
"""

from __future__ import annotations

import functools
import json
import math
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight import atmosphere, units
from jaxflight._pytree import pytree_dataclass, static
from jaxflight._tables import Axis, Table1D, Table2D
from jaxflight.engine import EngineParams

DAMPING_NAMES = ("CXq", "CYr", "CYp", "CZq", "Clr", "Clp", "Cmq", "Cnr", "Cnp")
"""Column order of :attr:`AeroTables.damping` (per rad of nondimensional rate)."""

AILERON_FULL = 20.0 * units.DEG
"""Aileron deflection (rad) at which the book's aileron derivatives are given."""
RUDDER_FULL = 30.0 * units.DEG
"""Rudder deflection (rad) at which the book's rudder derivatives are given."""
ELEVATOR_CZ_FULL = 25.0 * units.DEG
"""Elevator deflection (rad) of the book's CZ elevator term -0.19 (el / 25 deg)."""
CZ_BETA_SCALE = (180.0 / math.pi) / 57.3
"""The book's CZ sideslip factor is (1 - (beta_deg / 57.3)^2); 57.3 is its
rounded degrees per radian, kept: CZ = CZ(alpha) (1 - (CZ_BETA_SCALE beta)^2)."""


@pytree_dataclass
class AeroTables:
    """The aerodynamic data (book's Appendix A), angles in rad.

    Attributes:
        cx: CX(alpha, elevator), body x force coefficient.
        cz: CZ(alpha), body z force coefficient at zero sideslip and elevator.
        cm: Cm(alpha, elevator), pitching moment about the reference cg.
        cl: Cl(alpha, beta), rolling moment; the book's table for |beta| is
            mirrored here onto signed beta (odd in beta), which gives right
            gradients at beta = 0 where the |beta| sign(beta) trick does not.
        cn: Cn(alpha, beta), yawing moment, mirrored like ``cl``.
        dlda, dldr, dnda, dndr: rolling and yawing moment per full aileron
            (20 deg) and full rudder (30 deg), over (alpha, beta).
        damping: (alpha) -> 9 rate derivatives in the order DAMPING_NAMES.
        cy_beta: side force per rad of sideslip (book: -0.02 per deg).
        cy_aileron, cy_rudder: side force per full aileron / rudder.
        cz_elevator: z force per 25 deg elevator (book: -0.19).
    """

    cx: Table2D
    cz: Table1D
    cm: Table2D
    cl: Table2D
    cn: Table2D
    dlda: Table2D
    dldr: Table2D
    dnda: Table2D
    dndr: Table2D
    damping: Table1D
    cy_beta: jnp.ndarray
    cy_aileron: jnp.ndarray
    cy_rudder: jnp.ndarray
    cz_elevator: jnp.ndarray

    def tables(self) -> dict[str, Table1D | Table2D]:
        return {n: getattr(self, n) for n in ("cx", "cz", "cm", "cl", "cn", "dlda", "dldr", "dnda", "dndr", "damping")}


@pytree_dataclass
class InertiaTerms:
    """The nine inertia combinations c1..c9 of the book's moment equations.

    With Gamma = Ixx Izz - Ixz^2 (kg^2 m^4): c1 = ((Iyy - Izz) Izz - Ixz^2)/Gamma,
    c2 = (Ixx - Iyy + Izz) Ixz/Gamma, c3 = Izz/Gamma, c4 = Ixz/Gamma,
    c5 = (Izz - Ixx)/Iyy, c6 = Ixz/Iyy, c7 = 1/Iyy,
    c8 = (Ixx (Ixx - Iyy) + Ixz^2)/Gamma, c9 = Ixx/Gamma (book, Eq. 1.4-xx).
    c1, c2, c5, c6, c8 are dimensionless; c3, c4, c7, c9 are in 1/(kg m^2).
    """

    c1: jnp.ndarray
    c2: jnp.ndarray
    c3: jnp.ndarray
    c4: jnp.ndarray
    c5: jnp.ndarray
    c6: jnp.ndarray
    c7: jnp.ndarray
    c8: jnp.ndarray
    c9: jnp.ndarray

    @classmethod
    def from_inertia(cls, ixx, iyy, izz, ixz) -> "InertiaTerms":
        """From the moments and product of inertia (kg m^2), body axes."""
        gam = ixx * izz - ixz**2
        return cls(
            c1=((iyy - izz) * izz - ixz**2) / gam,
            c2=(ixx - iyy + izz) * ixz / gam,
            c3=izz / gam,
            c4=ixz / gam,
            c5=(izz - ixx) / iyy,
            c6=ixz / iyy,
            c7=1.0 / iyy,
            c8=(ixx * (ixx - iyy) + ixz**2) / gam,
            c9=ixx / gam,
        )


@pytree_dataclass
class Actuators:
    """First-order control-surface actuators with position and rate limits.

    Attributes:
        bandwidth: reciprocal time constant (1/s), book: 20.2.
        limits: (3,) position limits of elevator, aileron, rudder (rad),
            book: 25, 21.5, 30 deg.
        rate_limits: (3,) rate limits (rad/s), book: 60, 80, 120 deg/s.
        enabled: static; when False the surfaces follow their commands
            instantly and unlimited (the book's plant function) and the
            surface states in :class:`~jaxflight.f16.State` stay constant.
    """

    bandwidth: jnp.ndarray
    limits: jnp.ndarray
    rate_limits: jnp.ndarray
    enabled: bool = static(default=True)


@pytree_dataclass
class F16Params:
    """Everything the rigid-body F-16 needs besides its state and controls.

    Attributes:
        aero: aerodynamic tables and coefficients.
        engine: thrust tables (N over altitude m, Mach).
        mass: (kg), book: 636.94 slug = 9295.4 kg.
        wing_area: reference area S (m^2), book: 300 ft^2.
        span: wing span b (m), book: 30 ft.
        chord: mean aerodynamic chord c (m), book: 11.32 ft.
        inertia: the c1..c9 inertia terms (see :class:`InertiaTerms`).
        engine_momentum: engine angular momentum along body x (kg m^2/s),
            book: 160 slug ft^2/s; 0 removes the gyroscopic terms.
        xcg: centre-of-gravity position (fraction of chord), book: 0.35.
        xcg_ref: reference cg of the moment data (fraction of chord): 0.35.
        g: gravitational acceleration (m/s^2), book: 32.17 ft/s^2.
        sensor_offset: accelerometer position ahead of the cg (m) for the
            ``nz_sensor``, ``ny_sensor`` outputs, book: 15 ft.
        actuators: surface actuator model.
        atmosphere: static name, ``"stevens_lewis"`` (book) or ``"isa1976"``.
    """

    aero: AeroTables
    engine: EngineParams
    mass: jnp.ndarray
    wing_area: jnp.ndarray
    span: jnp.ndarray
    chord: jnp.ndarray
    inertia: InertiaTerms
    engine_momentum: jnp.ndarray
    xcg: jnp.ndarray
    xcg_ref: jnp.ndarray
    g: jnp.ndarray
    sensor_offset: jnp.ndarray
    actuators: Actuators
    atmosphere: str = static(default=atmosphere.STEVENS_LEWIS)

    def check(self) -> "F16Params":
        """Raise ``ValueError`` naming the field if the params are not usable."""
        atmosphere.check_model(self.atmosphere)
        for name, table in self.aero.tables().items():
            try:
                table.check()
            except ValueError as exc:
                raise ValueError(f"F16Params.aero.{name}: {exc}") from None
        self.engine.check()
        for name in ("mass", "wing_area", "span", "chord", "g"):
            value = np.asarray(getattr(self, name))
            if value.shape != () or not np.isfinite(value) or value <= 0:
                raise ValueError(f"F16Params.{name} must be a positive finite scalar, got {value!r}")
        act = self.actuators
        for name, want in (("bandwidth", ()), ("limits", (3,)), ("rate_limits", (3,))):
            value = np.asarray(getattr(act, name))
            if value.shape != want or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ValueError(f"F16Params.actuators.{name} must be positive with shape {want}, got {value!r}")
        return self


@functools.lru_cache(maxsize=1)
def _raw() -> dict:
    text = resources.files("jaxflight").joinpath("data/f16_stevens_lewis_tables.json").read_text()
    return json.loads(text)


def _deg_axis(spec: dict, name: str) -> Axis:
    return Axis(tuple(b * units.DEG for b in spec["breakpoints"]), name)


def _mirror_odd(values: np.ndarray) -> np.ndarray:
    """Extend a table over |beta| = 0, 5, ... to signed beta, odd in beta."""
    if not np.all(values[:, 0] == 0.0):
        raise ValueError("a table odd in beta must be zero at beta = 0")
    return np.concatenate([-values[:, :0:-1], values], axis=1)


def _thrust_table(spec: dict) -> Table2D:
    alt, mach = spec["axes"]
    return Table2D(
        values=np.asarray(spec["values"], dtype=float) * units.LBF,
        row_axis=Axis(tuple(a * units.FT for a in alt["breakpoints"]), "altitude"),
        col_axis=Axis(tuple(mach["breakpoints"]), "mach"),
    )


def _build(dtype) -> F16Params:
    raw = _raw()
    tab = raw["aero_tables"]
    arr = lambda v: jnp.asarray(np.asarray(v, dtype=float), dtype=dtype)  # noqa: E731
    alpha = _deg_axis(tab["CX"]["axes"][0], "alpha")
    elevator = _deg_axis(tab["CX"]["axes"][1], "elevator")
    beta10 = _deg_axis(tab["DLDA"]["axes"][1], "beta")
    abs_beta = np.asarray(tab["CL"]["axes"][1]["breakpoints"])
    beta5 = Axis(tuple(np.concatenate([-abs_beta[:0:-1], abs_beta]) * units.DEG), "beta")

    def t2(name: str, col: Axis, mirror: bool = False) -> Table2D:
        values = np.asarray(tab[name]["values"], dtype=float)
        return Table2D(values=arr(_mirror_odd(values) if mirror else values), row_axis=alpha, col_axis=col)

    formulas = raw["aero_formulas"]
    aero = AeroTables(
        cx=t2("CX", elevator),
        cz=Table1D(values=arr(tab["CZ"]["values"]), axis=alpha),
        cm=t2("CM", elevator),
        cl=t2("CL", beta5, mirror=True),
        cn=t2("CN", beta5, mirror=True),
        dlda=t2("DLDA", beta10),
        dldr=t2("DLDR", beta10),
        dnda=t2("DNDA", beta10),
        dndr=t2("DNDR", beta10),
        damping=Table1D(values=arr(tab["DAMP"]["values"]), axis=alpha),
        cy_beta=arr(formulas["CY"]["CY_beta_per_deg"] / units.DEG),
        cy_aileron=arr(formulas["CY"]["CY_dail_full"]),
        cy_rudder=arr(formulas["CY"]["CY_drdr_full"]),
        cz_elevator=arr(formulas["CZ_total"]["CZ_del_full"]),
    )
    eng = raw["engine"]
    engine = EngineParams(
        idle=_thrust_table(eng["thrust_idle"]),
        military=_thrust_table(eng["thrust_mil"]),
        maximum=_thrust_table(eng["thrust_max"]),
    )
    engine = jax.tree.map(arr, engine)
    af = raw["airframe"]
    inertia = InertiaTerms.from_inertia(
        *(arr(af[k] * units.SLUG_FT2) for k in ("Ixx_slugft2", "Iyy_slugft2", "Izz_slugft2", "Ixz_slugft2"))
    )
    deg = units.DEG
    return F16Params(
        aero=aero,
        engine=engine,
        mass=arr(af["mass_slug"] * units.SLUG),
        wing_area=arr(af["S_ft2"] * units.FT**2),
        span=arr(af["b_ft"] * units.FT),
        chord=arr(af["cbar_ft"] * units.FT),
        inertia=inertia,
        engine_momentum=arr(af["hx_engine_angular_momentum_slugft2_per_s"] * units.SLUG_FT2),
        xcg=arr(af["xcg_frac_cbar_aerobench"]),
        xcg_ref=arr(af["xcgr_frac_cbar"]),
        g=arr(af["g_ftps2"] * units.FT),
        sensor_offset=arr(af["xa_accel_sensor_ft"] * units.FT),
        actuators=Actuators(
            bandwidth=arr(20.2),
            limits=arr([25.0 * deg, 21.5 * deg, 30.0 * deg]),
            rate_limits=arr([60.0 * deg, 80.0 * deg, 120.0 * deg]),
        ),
    )


def book_inertia_terms(dtype=None) -> InertiaTerms:
    """The book code's rounded c1..c9 (4 printed digits), converted to SI.

    The book's Fortran (and AeroBench) hard-code these instead of computing
    them from Ixx, Iyy, Izz, Ixz; they differ from the exact combinations by
    up to 3e-4 relative. Use them to reproduce the book to round-off.
    """
    c = _raw()["airframe"]["c_constants"]
    per_inertia = {"c3", "c4", "c7", "c9"}  # 1/(slug ft^2) -> 1/(kg m^2)
    return InertiaTerms(
        **{k: jnp.asarray(v / units.SLUG_FT2 if k in per_inertia else v, dtype=dtype) for k, v in c.items()}
    )


def default_params(
    dtype=None,
    *,
    atmosphere_model: str = atmosphere.STEVENS_LEWIS,
    actuators: bool = True,
    xcg: float = 0.35,
    book_inertia: bool = False,
) -> F16Params:
    """The Stevens & Lewis F-16, in SI.

    Args:
        dtype: floating dtype of every array (default: JAX's default float,
            float32 unless ``jax_enable_x64`` is on).
        atmosphere_model: ``"stevens_lewis"`` (the book's) or ``"isa1976"``.
        actuators: model the surface actuators (True) or apply surface
            commands directly (False, the book's plant function).
        xcg: cg position, fraction of the mean aerodynamic chord.
        book_inertia: use the book code's rounded inertia terms (reproduces
            the book and AeroBench to round-off) instead of the exact
            combinations of the published inertias.
    """
    dtype = jnp.result_type(float) if dtype is None else jnp.dtype(dtype)
    params = _build(dtype)
    act = params.actuators.replace(enabled=bool(actuators))
    params = params.replace(
        atmosphere=atmosphere.check_model(atmosphere_model),
        actuators=act,
        xcg=jnp.asarray(xcg, dtype=dtype),
    )
    if book_inertia:
        params = params.replace(inertia=book_inertia_terms(dtype))
    return params.check()
