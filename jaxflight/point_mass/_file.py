"""The calibration file: point-mass tables and time constants per flight condition, with provenance.

A JSON document::

    {"format": "jaxflight.point_mass.calibration", "version": 3,
     "sha256": <hex digest of the canonical JSON of "conditions">,
     "conditions": [{"altitude_m", "airspeed_m_s", "alpha_eff_rad": [...], "beta_eff_rad": [...],
                     "cl": [[...]], "cd": [[...]], "cc": [[...]],
                     "tau_s": {"alpha", "beta", "phi"}, "cl_q": <number or null>,
                     "tau_phi_rate_s": <number or null>, "provenance": {...}}, ...]}

``cl_q`` (from version 2) is the pitch-rate lift derivative (``Params.cl_q``;
null: none) and ``tau_phi_rate_s`` (version 3) the time constant (s) of the
second-order bank response (``Params.tau_phi_rate``; null: the paper's
first-order lag), each of the same kind in every condition of a file.
Version 1 and 2 files, which lack them, are still read (as null).

Several conditions on a rectangular altitude x airspeed grid form a schedule
that :func:`load_params` interpolates (bilinearly, clamped at the grid's
edges). Anything else -- another format tag or version, a wrong digest, a
missing field, wrong shapes, non-finite values, non-positive time constants
-- is refused with a ``ValueError`` that says what is wrong; the model never
falls back to other tables.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from jaxflight._atomic import write_text

FORMAT = "jaxflight.point_mass.calibration"
VERSION = 3
READS_VERSIONS = (1, 2, 3)
_OPTIONAL = {"cl_q": (2, False, "cl_q must be a finite number (lift per unit chord q / (2 V_a))"),
             "tau_phi_rate_s": (3, True, "tau_phi_rate_s must be a positive number of seconds")}
"""Optional numbers of a condition: the file version that has them (null: not in the model), whether
they must be positive, and what they must be."""
_FIELDS = ("altitude_m", "airspeed_m_s", "alpha_eff_rad", "beta_eff_rad", "cl", "cd", "cc", "tau_s", "provenance")


def _digest(conditions: list) -> str:
    return hashlib.sha256(json.dumps(conditions, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def condition_record(params, altitude: float, airspeed: float, provenance: dict) -> dict:
    """One condition's entry from point-mass ``params`` calibrated at ``altitude`` (m), ``airspeed`` (m/s).

    A calibration file holds C_L, C_D, C_C tables: params in the body-axis reading are refused
    (``params.wind_tables()`` converts them node by node, which is another model between the nodes)."""
    if params.body_axes:
        raise ValueError("a calibration file holds C_L, C_D, C_C tables, and these params hold body-axis C_X, C_Y, C_Z: "
                         "save params.wind_tables() (converted node by node; between the nodes another model)")  # fmt: skip
    return {
        "altitude_m": float(altitude),
        "airspeed_m_s": float(airspeed),
        "alpha_eff_rad": [float(a) for a in params.cl.row_axis.breakpoints],
        "beta_eff_rad": [float(b) for b in params.cl.col_axis.breakpoints],
        **{n: np.asarray(getattr(params, n).values, float).tolist() for n in ("cl", "cd", "cc")},
        "tau_s": {"alpha": float(params.tau_alpha), "beta": float(params.tau_beta), "phi": float(params.tau_phi)},
        "cl_q": None if params.cl_q is None else float(params.cl_q),
        "tau_phi_rate_s": float(params.tau_phi_rate) if params.second_order_bank else None,  # 0 is the first-order lag: null
        "provenance": provenance,
    }


def save_calibration(path, conditions: list[dict]) -> Path:
    """Write the calibration file (atomically) from :func:`condition_record` entries; returns the path."""
    path = Path(path)
    check_conditions(conditions, str(path))
    doc = {"format": FORMAT, "version": VERSION, "sha256": _digest(conditions), "conditions": conditions}
    write_text(path, json.dumps(doc, indent=1))
    return path


def check_conditions(conditions, where: str, version: int = VERSION) -> None:
    """``ValueError`` naming the problem if the condition entries are not a usable schedule (of a
    file of ``version``)."""
    if not isinstance(conditions, list) or not conditions:
        raise ValueError(f"{where}: 'conditions' must be a non-empty list of calibrated flight conditions")
    fields = (*_FIELDS, *(k for k, (since, _, _) in _OPTIONAL.items() if version >= since))
    axes, given = None, {k: set() for k in _OPTIONAL}
    for i, c in enumerate(conditions):
        label = f"{where}: condition {i}"
        if not isinstance(c, dict):
            raise ValueError(f"{label} is not an object")
        missing = [k for k in fields if k not in c]
        if missing:
            raise ValueError(f"{label} lacks {missing}")
        try:
            a, b = np.asarray(c["alpha_eff_rad"], float), np.asarray(c["beta_eff_rad"], float)
            tables = {n: np.asarray(c[n], float) for n in ("cl", "cd", "cc")}
            tau = {k: float(c["tau_s"][k]) for k in ("alpha", "beta", "phi")}
            h, v = float(c["altitude_m"]), float(c["airspeed_m_s"])
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f"{label}: a field is not numeric or has the wrong layout ({exc})") from None
        if a.ndim != 1 or b.ndim != 1 or a.size < 2 or b.size < 2 or np.any(np.diff(a) <= 0) or np.any(np.diff(b) <= 0):
            raise ValueError(f"{label}: alpha_eff_rad and beta_eff_rad must be increasing lists of at least 2 breakpoints")
        for n, t in tables.items():
            if t.shape != (a.size, b.size):
                raise ValueError(f"{label}: {n} must have shape ({a.size}, {b.size}) (alpha_eff x beta_eff), got {t.shape}")
            if not np.all(np.isfinite(t)):
                raise ValueError(f"{label}: {n} holds non-finite values")
        for k, t in tau.items():
            if not (np.isfinite(t) and t > 0):
                raise ValueError(f"{label}: tau_s.{k} must be a positive number of seconds, got {t!r}")
        if not (np.isfinite(h) and np.isfinite(v) and v > 0):
            raise ValueError(f"{label}: altitude_m and airspeed_m_s must be finite (airspeed positive)")
        for k, (since, positive, what) in _OPTIONAL.items():
            if version < since and k in c:
                raise ValueError(f"{label}: {k} is not part of a version-{version} file (from version {since}); "
                                 "the file was edited or written by another program")  # fmt: skip
            x = c.get(k)
            bad = x is not None and (isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x))
            if bad or (positive and x is not None and not x > 0):
                raise ValueError(f"{label}: {what} or null, got {x!r}")
            given[k].add(x is not None)
            if len(given[k]) > 1:
                raise ValueError(f"{label}: {k} must be given in every condition or in none")
        if axes is None:
            axes = (a, b)
        elif not (np.array_equal(axes[0], a) and np.array_equal(axes[1], b)):
            raise ValueError(f"{label}: every condition must use the same alpha_eff and beta_eff breakpoints")
    grid_of(conditions, where)


def grid_of(conditions: list[dict], where: str = "calibration") -> tuple[np.ndarray, np.ndarray, dict]:
    """(altitudes m, airspeeds m/s, {(i, j): condition}) of a rectangular schedule; ``ValueError`` otherwise."""
    hs = sorted({float(c["altitude_m"]) for c in conditions})
    vs = sorted({float(c["airspeed_m_s"]) for c in conditions})
    cells = {}
    for c in conditions:
        key = (hs.index(float(c["altitude_m"])), vs.index(float(c["airspeed_m_s"])))
        if key in cells:
            raise ValueError(f"{where}: the condition {c['altitude_m']} m, {c['airspeed_m_s']} m/s appears twice")
        cells[key] = c
    if len(cells) != len(hs) * len(vs):
        raise ValueError(f"{where}: the conditions must fill a rectangular altitude x airspeed grid "
                         f"({len(hs)} altitudes x {len(vs)} airspeeds need {len(hs) * len(vs)}, got {len(cells)})")  # fmt: skip
    return np.asarray(hs), np.asarray(vs), cells


def read_calibration(path) -> dict:
    """The checked document of a calibration file; ``ValueError`` (saying why) if it is not one."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such calibration file (write one with `jaxflight calibrate --out {path}`)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a jaxflight calibration file (not valid JSON: {exc}); it may be truncated or corrupt") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}: not a jaxflight calibration file (format tag {got!r}, expected {FORMAT!r})")
    if doc.get("version") not in READS_VERSIONS:
        raise ValueError(f"{path}: calibration file version {doc.get('version')!r}; this jaxflight reads versions "
                         f"{', '.join(map(str, READS_VERSIONS))}")  # fmt: skip
    check_conditions(doc.get("conditions"), str(path), doc["version"])
    if doc.get("sha256") != _digest(doc["conditions"]):
        raise ValueError(f"{path}: the calibration data do not match their sha256 digest: the file is corrupt or was edited")
    return doc


def _interpolate(hs, vs, cells, altitude, airspeed):
    """Bilinear weights over the grid cell holding (altitude, airspeed), clamped at the edges."""

    def bracket(grid, x):
        if grid.size == 1:
            return 0, 0, 0.0
        k = int(np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2))
        f = float(np.clip((x - grid[k]) / (grid[k + 1] - grid[k]), 0.0, 1.0))
        return k, k + 1, f

    i0, i1, fh = bracket(hs, altitude)
    j0, j1, fv = bracket(vs, airspeed)
    return [((i0, j0), (1 - fh) * (1 - fv)), ((i0, j1), (1 - fh) * fv), ((i1, j0), fh * (1 - fv)), ((i1, j1), fh * fv)]


def load_params(path, altitude: float | None = None, airspeed: float | None = None, dtype=None):
    """Point-mass params from a calibration file (``jaxflight calibrate --out``).

    Args:
        path: the file.
        altitude, airspeed: the flight condition (m, m/s) at which to evaluate a schedule of
            several conditions (bilinear in altitude and airspeed, clamped at the grid's edges);
            may be left out for a file of one condition.
        dtype: floating dtype (default JAX's default float).

    Returns:
        ``point_mass.Params``: the calibrated C_L, C_D, C_C tables, time constants, cl_q and
        tau_phi_rate (each None where the file has none); mass, wing area, g, engine and chord as
        :func:`jaxflight.point_mass.default_params`.

    Raises:
        ValueError: the file is missing, corrupt or foreign, or a schedule is asked for no condition.
    """
    return _params_from(read_calibration(path), str(path), altitude, airspeed, dtype)


def _params_from(doc: dict, where: str, altitude, airspeed, dtype, refuse_outside: str | None = None):
    """Params of a read calibration document at (altitude, airspeed), clamped at the grid's
    edges, or, with ``refuse_outside`` (the schedule's name in the message), refused outside it."""
    import jax.numpy as jnp

    from jaxflight import point_mass as pm
    from jaxflight._tables import Axis, Table2D

    hs, vs, cells = grid_of(doc["conditions"], where)
    if refuse_outside is not None:
        for name, value, grid, unit in (("altitude", altitude, hs, "m"), ("airspeed", airspeed, vs, "m/s")):
            if not (np.isfinite(float(value)) and grid[0] <= float(value) <= grid[-1]):
                raise ValueError(
                    f"calibrated_params: {name} {float(value):g} {unit} is outside {refuse_outside} "
                    f"({grid[0]:g}-{grid[-1]:g} {unit}); calibrate that condition with `jaxflight calibrate` and "
                    "load it with point_mass.load_params, or use point_mass.default_params() (Table 1)"
                )  # fmt: skip
    if len(cells) > 1 and (altitude is None or airspeed is None):
        raise ValueError(f"{where} holds a schedule of {len(cells)} flight conditions: give altitude (m) and airspeed (m/s)")
    weights = _interpolate(hs, vs, cells, 0.0 if altitude is None else float(altitude), 1.0 if airspeed is None else float(airspeed))
    mix = lambda get: sum(w * np.asarray(get(cells[k]), float) for k, w in weights)  # noqa: E731
    first = doc["conditions"][0]
    base = pm.default_params(dtype, tables="wind")  # a calibration holds C_L, C_D, C_C
    dtype = jnp.result_type(base.mass)
    ax = Axis(tuple(first["alpha_eff_rad"]), "alpha_eff")
    bx = Axis(tuple(first["beta_eff_rad"]), "beta_eff")
    table = lambda n: Table2D(values=jnp.asarray(mix(lambda c: c[n]), dtype), row_axis=ax, col_axis=bx)  # noqa: E731
    tau = lambda k: jnp.asarray(mix(lambda c: c["tau_s"][k]), dtype)  # noqa: E731
    optional = lambda k: None if first.get(k) is None else jnp.asarray(mix(lambda c: c[k]), dtype)  # noqa: E731
    return base.replace(cl=table("cl"), cd=table("cd"), cc=table("cc"), tau_alpha=tau("alpha"), tau_beta=tau("beta"),
                        tau_phi=tau("phi"), cl_q=optional("cl_q"), tau_phi_rate=optional("tau_phi_rate_s")).check()  # fmt: skip


SHIPPED_CALIBRATION = "point_mass_calibration.json"
"""The calibration schedule shipped in ``jaxflight/data``: tables, time
constants and the pitch-rate lift derivative cl_q fitted by ``jaxflight calibrate`` to rigid-body rollouts
(coordinated turns, alpha and sideslip steps, flat turns; the paper's
maneuvers 1-3 held out) at each condition of a grid of altitudes and
airspeeds."""


def calibrated_params(altitude: float = 3000.0, airspeed: float = 200.0, dtype=None):
    """Point-mass params with the shipped calibrated tables, time constants and
    pitch-rate lift derivative (``cl_q``) at a flight condition.

    :func:`~jaxflight.point_mass.default_params` holds the paper's Table 1,
    fitted by its authors to their rigid body; these are fitted to this
    package's F-16 (``jaxflight calibrate``) at each condition of the shipped
    schedule (:data:`SHIPPED_CALIBRATION`) and interpolated bilinearly in
    altitude and airspeed between them.

    Args:
        altitude: altitude (m), within the schedule (1000-9000 m); default the
            paper's 3000 m.
        airspeed: airspeed (m/s), within the schedule (150-250 m/s); default
            the paper's 200 m/s.
        dtype: floating dtype (default JAX's default float).

    Raises:
        ValueError: a condition outside the schedule (no extrapolation: fit
            your own with ``jaxflight calibrate`` and :func:`load_params`).
    """
    from importlib import resources

    path = resources.files("jaxflight") / "data" / SHIPPED_CALIBRATION
    with resources.as_file(path) as file:
        doc = read_calibration(file)  # once: the checks and the params come from the same reading
    return _params_from(doc, SHIPPED_CALIBRATION, altitude, airspeed, dtype, refuse_outside="the shipped calibration")


def _schedule_from(doc: dict, where: str, dtype):
    """The :class:`~jaxflight.point_mass.ScheduledParams` of a read calibration document."""
    import jax.numpy as jnp

    from jaxflight._tables import Axis
    from jaxflight.point_mass._schedule import ScheduledParams

    hs, vs, cells = grid_of(doc["conditions"], where)
    if hs.size < 2 or vs.size < 2:
        raise ValueError(f"{where} holds {hs.size} altitude(s) x {vs.size} airspeed(s): a schedule needs at least 2 of each; "
                         "point_mass.load_params gives the params of its conditions")  # fmt: skip
    base = _params_from(doc, where, hs[0], vs[0], dtype)  # node (0, 0): the shared fields and the structure
    dtype = jnp.result_type(base.mass)

    def stack(get):
        return jnp.asarray(np.array([[get(cells[i, j]) for j in range(vs.size)] for i in range(hs.size)], float), dtype)

    nodes = {n: stack(lambda c, n=n: c[n]) for n in ("cl", "cd", "cc")}
    nodes.update({f"tau_{k}": stack(lambda c, k=k: c["tau_s"][k]) for k in ("alpha", "beta", "phi")})
    if base.cl_q is not None:
        nodes["cl_q"] = stack(lambda c: c["cl_q"])
    if base.tau_phi_rate is not None:
        nodes["tau_phi_rate"] = stack(lambda c: c["tau_phi_rate_s"])
    return ScheduledParams(base=base, nodes=nodes, altitude=Axis(tuple(hs), "altitude"), airspeed=Axis(tuple(vs), "airspeed")).check()


def load_schedule(path, dtype=None):
    """Point-mass params that follow the flight, from a calibration file of several conditions
    (``jaxflight calibrate --out``): a :class:`~jaxflight.point_mass.ScheduledParams`, interpolated
    bilinearly in altitude and airspeed at every evaluation of the model; off the grid the
    status is ``LEFT_ENVELOPE`` (limit ``"schedule"``).

    Args:
        path: the file; it must hold a rectangular grid of at least 2 altitudes x 2 airspeeds.
        dtype: floating dtype (default JAX's default float).

    Raises:
        ValueError: the file is missing, corrupt or foreign, or holds fewer conditions than a grid.
    """
    return _schedule_from(read_calibration(path), str(path), dtype)


def calibrated_schedule(dtype=None):
    """The shipped calibration (:data:`SHIPPED_CALIBRATION`, 1,000-9,000 m x 150-250 m/s) as params
    that follow the flight: :func:`calibrated_params` at the current altitude and airspeed, at
    every RK4 stage (a :class:`~jaxflight.point_mass.ScheduledParams`). A flight that leaves the
    grid ends with status ``LEFT_ENVELOPE`` (limit ``"schedule"``), never on extrapolated tables.

    Args:
        dtype: floating dtype (default JAX's default float).
    """
    from importlib import resources

    path = resources.files("jaxflight") / "data" / SHIPPED_CALIBRATION
    with resources.as_file(path) as file:
        doc = read_calibration(file)
    return _schedule_from(doc, SHIPPED_CALIBRATION, dtype)
