"""The fidelity map: how far the point-mass model strays from the rigid body over the envelope.

The comparison study flies the paper's maneuvers at its one condition (3,000 m,
200 m/s). The map flies them at every node of a calibration grid and at the
centre of every cell between nodes (off-node: where the schedule interpolates
most), plus the crab and wing-low approaches at low altitude, and gives each
flight's largest and RMS horizontal and vertical distance between the models.

How each maneuver is flown away from the paper's condition
(:func:`jaxflight.study._experiments._maneuver_inputs`):

- maneuvers 1 and 2: the paper's bank and sideslip commands; the angle of
  attack command is :func:`~jaxflight.study._experiments.scaled_alpha`, the
  rigid body's level-trim alpha at the condition plus the paper's offset from
  its own trim alpha scaled by the dynamic pressures, so that it asks for the
  same load-factor change (the paper's alpha at the paper's condition);
- maneuver 3: as in the paper (heading 0, 30, 0 deg; altitude hold from
  alpha = 0), at the condition's altitude and airspeed, the altitude loop's
  gains scaled by the dynamic pressures (:func:`~jaxflight.study._experiments.scaled_gains`:
  a metre of altitude error asks for the same load-factor change as at the
  paper's condition; so do the approaches' altitude loops);
- the approaches (10 m/s crosswind, 3 deg glide slope): they start high enough
  to end :data:`APPROACH_CLEARANCE_M` above the grid's lowest altitude (the
  schedule has no nodes below it), at each airspeed of the grid and between.

A flight whose point mass leaves the grid (the edge nodes: a climb above the
top, a dip below the floor, a speed wander past 150 or 250 m/s) flies on the
edge's values there, never extrapolated, and its record says for how long and by
how much (:func:`grid_excursion`).

The map is written as it goes, one file per condition; a run that is killed
resumes where it stopped (:func:`fidelity_map`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from jaxflight.study._catalogue import APPROACH_START, CROSSWIND, GLIDE_SLOPE_DEG, PAPER_MAX_HORIZONTAL_M

MAP_VERSION = 2
"""Bumped when what a condition's flights are changes: a map folder of another version is not resumed."""
MANEUVERS = ("maneuver_1", "maneuver_2", "maneuver_3")
APPROACHES = ("crab", "wing_low")
APPROACH_CLEARANCE_M = 100.0
"""m: the approaches end this far above the grid's lowest altitude."""
DURATION_S = 65.0
"""s: every flight's length (the study's maneuver length)."""


@dataclasses.dataclass(frozen=True)
class Condition:
    """One condition of the map.

    Attributes:
        altitude: m, where both models trim and the flights start.
        airspeed: m/s.
        kind: ``"node"`` (a node of the grid), ``"off_node"`` (the centre of a cell) or
            ``"approach"`` (the approaches' start).
    """

    altitude: float
    airspeed: float
    kind: str

    @property
    def name(self) -> str:
        return f"{self.kind}-{self.altitude:g}m-{self.airspeed:g}mps"

    @property
    def maneuvers(self) -> tuple[str, ...]:
        return APPROACHES if self.kind == "approach" else MANEUVERS


def approach_start(airspeed: float, floor: float) -> float:
    """m: the altitude an approach at ``airspeed`` (m/s) starts from to end
    :data:`APPROACH_CLEARANCE_M` above ``floor`` (m) after :data:`DURATION_S`."""
    ground = math.sqrt(airspeed**2 - CROSSWIND**2)
    return floor + APPROACH_CLEARANCE_M + (DURATION_S - APPROACH_START) * ground * math.tan(math.radians(GLIDE_SLOPE_DEG))


def conditions(altitudes, airspeeds) -> list[Condition]:
    """The map's conditions over a grid of ``altitudes`` (m) by ``airspeeds`` (m/s), each at least
    2 values: every node, the centre of every cell, and the approaches at every airspeed of the grid
    and midway between them (starting at :func:`approach_start`)."""
    hs, vs = sorted(float(h) for h in altitudes), sorted(float(v) for v in airspeeds)
    if len(hs) < 2 or len(vs) < 2:
        raise ValueError(f"a fidelity map needs a grid of at least 2 altitudes and 2 airspeeds, got {hs} m x {vs} m/s")
    mid = lambda a: [(x + y) / 2 for x, y in zip(a[:-1], a[1:])]  # noqa: E731
    out = [Condition(h, v, "node") for h in hs for v in vs]
    out += [Condition(h, v, "off_node") for h in mid(hs) for v in mid(vs)]
    out += [Condition(round(approach_start(v, hs[0]), 1), v, "approach") for v in sorted(vs + mid(vs))]
    return out


def grid_excursion(path, dt: float, altitudes, airspeeds) -> dict:
    """How far the point mass's flight ``path`` (a FlightPath of NumPy histories) left the grid
    ``altitudes`` (m) x ``airspeeds`` (m/s): the time outside (s; 0 if never) and the largest
    distance beyond it in altitude (m) and airspeed (m/s)."""
    h, v = np.asarray(path.h), np.asarray(path.airspeed)
    lo_h, hi_h, lo_v, hi_v = min(altitudes), max(altitudes), min(airspeeds), max(airspeeds)
    beyond_h = np.maximum(np.maximum(h - hi_h, lo_h - h), 0.0)
    beyond_v = np.maximum(np.maximum(v - hi_v, lo_v - v), 0.0)
    outside = (beyond_h > 1e-6 * (hi_h - lo_h)) | (beyond_v > 1e-6 * (hi_v - lo_v))
    return {"time_outside_grid_s": float(np.sum(outside) * dt), "beyond_grid_altitude_m": float(np.max(beyond_h)),
            "beyond_grid_airspeed_m_s": float(np.max(beyond_v))}  # fmt: skip


def fly(setup, condition: Condition, grid: tuple | None) -> list[dict]:
    """The records of one condition's flights with the study's ``setup`` at that condition
    (:func:`jaxflight.study.setup`); ``grid``: the schedule's (altitudes, airspeeds) for
    :func:`grid_excursion`, or None."""
    from jaxflight.study._experiments import run_maneuvers
    from jaxflight.study._metrics import path_differences

    runs = run_maneuvers(setup, condition.maneuvers)
    records = []
    for name in condition.maneuvers:
        r = runs[name]
        a, b = r["rigid_body"].path, r["point_mass"].path
        rec = {"maneuver": name, "altitude_m": condition.altitude, "airspeed_m_s": condition.airspeed, "kind": condition.kind,
               **path_differences(a.x, a.y, a.h, b.x, b.y, b.h),
               "alpha_command_deg": float(np.degrees(r["schedule"].alpha[0])) if name in ("maneuver_1", "maneuver_2") else None,
               "point_mass_altitude_range_m": [float(np.min(b.h)), float(np.max(b.h))],
               "rigid_body_status": int(r["rigid_body"].status), "point_mass_status": int(r["point_mass"].status)}  # fmt: skip
        if grid is not None:
            rec.update(grid_excursion(b, setup.dt, *grid))
        finite = all(math.isfinite(rec[k]) for k in ("max_horizontal_distance_m", "max_vertical_distance_m"))
        if not finite:
            rec["note"] = "a model's flight went non-finite"
        records.append(rec)
    return records


def run_key(source: str, dt: float) -> str:
    """What a map folder holds: the point-mass params' ``source`` (a calibration file's SHA-256 or
    the shipped tables' name), ``dt`` (s) and :data:`MAP_VERSION`."""
    text = json.dumps({"source": source, "dt": dt, "map_version": MAP_VERSION}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _shipped_digest() -> str:
    """SHA-256 (first 16 digits) of the shipped point-mass data (the calibration and Table 1): a
    map of the shipped tables is not resumed across a change of them."""
    from importlib import resources

    digest = hashlib.sha256()
    for name in ("point_mass_calibration.json", "paper_table1.json"):
        digest.update((resources.files("jaxflight") / "data" / name).read_bytes())
    return digest.hexdigest()[:16]


def fidelity_map(out: str | Path, *, params=None, tables: str = "scheduled", source: str | None = None, dt: float = 0.01,
                 grid: tuple | None = None, fresh: bool = False,
                 progress: Callable[[int, int, str], None] | None = None) -> dict:  # fmt: skip
    """Fly the map and write it to ``out``: ``fidelity.json`` (every record and the summary),
    ``fidelity.md`` and one figure per maneuver (``fidelity_<maneuver>.png``, largest horizontal and
    vertical distance over altitude x airspeed) and ``fidelity_approaches.png``.

    Args:
        out: the folder (created). Each condition's records go to ``out/conditions/`` as they are
            flown; a rerun with the same params and ``dt`` flies only the conditions missing.
        params: point-mass params (float64; a :class:`~jaxflight.point_mass.ScheduledParams` for a
            calibration grid), or None for the study's ``tables`` (:data:`jaxflight.study.TABLES`).
        tables: the label of ``params``, or which shipped tables to fly when ``params`` is None.
        source: what identifies ``params`` across runs (a calibration file's SHA-256); default
            ``tables`` and the shipped data's digest. A folder that holds another source's map is refused.
        dt: RK4 step (s).
        grid: (altitudes, airspeeds) of the map (m, m/s); default the schedule's, or the shipped
            calibration's.
        fresh: discard a folder's earlier records instead of resuming.
        progress: called as ``progress(done, total, condition name)``.

    Returns the document written to ``fidelity.json``.
    """
    import jax.numpy as jnp

    from jaxflight import point_mass as pm
    from jaxflight._atomic import write_text
    from jaxflight.study import _experiments as ex

    out = Path(out)
    folder = out / "conditions"
    folder.mkdir(parents=True, exist_ok=True)
    schedule = params if isinstance(params, pm.ScheduledParams) else (pm.calibrated_schedule(jnp.float64) if params is None and tables == "scheduled" else None)
    if grid is None:
        ref = schedule if schedule is not None else pm.calibrated_schedule(jnp.float64)
        grid = (tuple(ref.altitude.breakpoints), tuple(ref.airspeed.breakpoints))
    scheduled_grid = None if schedule is None else (tuple(schedule.altitude.breakpoints), tuple(schedule.airspeed.breakpoints))
    if source is None:
        source = f"{tables}:{_shipped_digest()}"
    key = run_key(source, float(dt))
    todo = conditions(*grid)
    done: dict[str, list] = {}
    for c in todo:
        path = folder / f"{c.name}.json"
        if not path.exists():
            continue
        if fresh:
            path.unlink()
            continue
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            path.unlink()  # a file cut short cannot be: written atomically; anything else unreadable is flown again
            continue
        if doc.get("key") != key:
            raise ValueError(f"{out} holds a fidelity map of other params or another dt ({path.name}: key {doc.get('key')}, "
                             f"this run's {key}); give another folder, or fresh=True (--fresh) to discard it")  # fmt: skip
        done[c.name] = doc["records"]
    note = progress or (lambda *_: None)
    started = time.perf_counter()
    seconds = {}
    for c in todo:
        if c.name in done:
            note(len(done), len(todo), c.name)
            continue
        t0 = time.perf_counter()
        s = ex.setup(dt, tables=tables, altitude=c.altitude, airspeed=c.airspeed, params=params)
        records = fly(s, c, scheduled_grid)
        seconds[c.name] = time.perf_counter() - t0
        write_text(folder / f"{c.name}.json", json.dumps({"key": key, "records": records, "seconds": seconds[c.name]}, indent=1))
        done[c.name] = records
        note(len(done), len(todo), c.name)
    records = [r for c in todo for r in done[c.name]]
    doc = {"tables": tables, "source": source, "key": key, "dt_s": float(dt), "map_version": MAP_VERSION,
           "grid": {"altitude_m": list(grid[0]), "airspeed_m_s": list(grid[1])}, "summary": summarize(records),
           "seconds_this_run": time.perf_counter() - started, "conditions_flown_this_run": len(seconds),
           "records": records}  # fmt: skip
    write_text(out / "fidelity.json", json.dumps(doc, indent=1))
    write_figures(out, records, tables)
    write_text(out / "fidelity.md", "\n".join(markdown(doc)) + "\n")
    return doc


def summarize(records: list[dict]) -> dict:
    """Per maneuver, over the map: the largest and median of the flights' largest horizontal and
    vertical distances (m), where each occurs, and the paper's figure against them."""
    out = {}
    for name in MANEUVERS + APPROACHES:
        rs = [r for r in records if r["maneuver"] == name]
        if not rs:
            continue
        h = np.array([r["max_horizontal_distance_m"] for r in rs])
        v = np.array([r["max_vertical_distance_m"] for r in rs])
        worst = rs[int(np.nanargmax(h))]
        entry = {"flights": len(rs), "max_horizontal_distance_m": float(np.max(h)), "median_horizontal_distance_m": float(np.median(h)),
                 "max_vertical_distance_m": float(np.max(v)), "median_vertical_distance_m": float(np.median(v)),
                 "worst_condition": {"altitude_m": worst["altitude_m"], "airspeed_m_s": worst["airspeed_m_s"]},
                 "flights_left_grid": int(sum(r.get("time_outside_grid_s", 0.0) > 0 for r in rs))}  # fmt: skip
        paper = PAPER_MAX_HORIZONTAL_M.get(name)
        if paper is not None:
            entry.update(paper_max_horizontal_distance_m=paper, flights_below_paper=int(np.sum(h < paper)),
                         all_below_paper=bool(np.all(h < paper)), median_below_half_paper=bool(np.median(h) < paper / 2))  # fmt: skip
        out[name] = entry
    return out


def fidelity_summary_lines(doc: dict) -> list[str]:
    """One line per maneuver of a map's summary: largest and median horizontal distance against the paper's."""
    lines = []
    for name, e in doc["summary"].items():
        line = (f"{name}: largest horizontal distance {e['max_horizontal_distance_m']:.1f} m (at {e['worst_condition']['altitude_m']:g} m, "
                f"{e['worst_condition']['airspeed_m_s']:g} m/s), median {e['median_horizontal_distance_m']:.1f} m over {e['flights']} flights")
        if "paper_max_horizontal_distance_m" in e:
            line += (f"; below the paper's {e['paper_max_horizontal_distance_m']:g} m in {e['flights_below_paper']} of {e['flights']}, "
                     f"median {'below' if e['median_below_half_paper'] else 'not below'} half of it")
        lines.append(line + f"; largest vertical {e['max_vertical_distance_m']:.1f} m")
    return lines


def markdown(doc: dict) -> list[str]:
    """The lines of ``fidelity.md``."""
    grid = doc["grid"]
    md = ["# Fidelity map", "",
          f"Point-mass params: {doc['tables']} (source `{doc['source']}`); RK4 step {doc['dt_s']:g} s, float64. "
          f"Grid {', '.join(f'{h:g}' for h in grid['altitude_m'])} m x {', '.join(f'{v:g}' for v in grid['airspeed_m_s'])} m/s: "
          "maneuvers 1-3 at every node and every cell's centre (off-node), the approaches from low altitude. Each flight "
          f"lasts {DURATION_S:g} s; the distances are between the two models at the same times.", "",
          "Maneuvers 1 and 2 away from 3,000 m, 200 m/s: the paper's bank and sideslip commands; the alpha command is the "
          "rigid body's trim alpha plus the paper's offset scaled by the dynamic pressures (the same load-factor change).", "",
          "| maneuver | flights | largest horizontal (m) | median | paper's largest | all below paper | median below half | "
          "largest vertical (m) | median | worst at | flights leaving the grid |", "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, e in doc["summary"].items():
        paper = e.get("paper_max_horizontal_distance_m")
        md.append(f"| {name} | {e['flights']} | {e['max_horizontal_distance_m']:.1f} | {e['median_horizontal_distance_m']:.1f} | "
                  f"{'-' if paper is None else f'{paper:g}'} | {'-' if paper is None else ('yes' if e['all_below_paper'] else 'no')} | "
                  f"{'-' if paper is None else ('yes' if e['median_below_half_paper'] else 'no')} | "
                  f"{e['max_vertical_distance_m']:.1f} | {e['median_vertical_distance_m']:.1f} | "
                  f"{e['worst_condition']['altitude_m']:g} m, {e['worst_condition']['airspeed_m_s']:g} m/s | {e['flights_left_grid']} |")  # fmt: skip
    for name in MANEUVERS:
        md += ["", f"## {name}", "", f"![{name}](fidelity_{name}.png)", "",
               "| altitude (m) | airspeed (m/s) | kind | largest horizontal (m) | RMS | largest vertical (m) | alpha command (deg) | "
               "time off the grid (s) |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in (r for r in doc["records"] if r["maneuver"] == name):
            alpha = "-" if r["alpha_command_deg"] is None else f"{r['alpha_command_deg']:.2f}"
            md.append(f"| {r['altitude_m']:g} | {r['airspeed_m_s']:g} | {r['kind']} | {r['max_horizontal_distance_m']:.1f} | "
                      f"{r['rms_horizontal_distance_m']:.1f} | {r['max_vertical_distance_m']:.1f} | {alpha} | "
                      f"{r.get('time_outside_grid_s', 0.0):.1f} |")  # fmt: skip
    md += ["", "## Approaches", "", "![approaches](fidelity_approaches.png)", "",
           "| approach | start altitude (m) | airspeed (m/s) | largest horizontal (m) | largest vertical (m) | final horizontal (m) |",
           "|---|---|---|---|---|---|"]  # fmt: skip
    for r in (r for r in doc["records"] if r["maneuver"] in APPROACHES):
        md.append(f"| {r['maneuver']} | {r['altitude_m']:g} | {r['airspeed_m_s']:g} | {r['max_horizontal_distance_m']:.1f} | "
                  f"{r['max_vertical_distance_m']:.1f} | {r['final_horizontal_distance_m']:.1f} |")  # fmt: skip
    md += ["", "A flight whose point mass left the grid flew on the edge's values there (never extrapolated); "
           "`fidelity.json` gives each flight's time off the grid and its largest excursion beyond it."]  # fmt: skip
    return md


def write_figures(out: Path, records: list[dict], tables: str) -> None:
    """``fidelity_<maneuver>.png`` (largest horizontal and vertical distance at each condition,
    altitude over airspeed) and ``fidelity_approaches.png``."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    from jaxflight._atomic import write_figure

    for name in MANEUVERS:
        rs = [r for r in records if r["maneuver"] == name]
        fig = Figure(figsize=(10.0, 4.6))
        axes = fig.subplots(1, 2, sharey=True)
        paper = PAPER_MAX_HORIZONTAL_M[name]
        for ax, key, label in ((axes[0], "max_horizontal_distance_m", "largest horizontal distance (m)"),
                               (axes[1], "max_vertical_distance_m", "largest vertical distance (m)")):  # fmt: skip
            values = np.array([r[key] for r in rs])
            norm = Normalize(0.0, max(paper, float(np.nanmax(values))))
            cmap = colormaps["viridis"]
            for r, val in zip(rs, values):
                over = key == "max_horizontal_distance_m" and val >= paper
                ax.scatter(r["airspeed_m_s"], r["altitude_m"] / 1000.0, s=260, c=[cmap(norm(val))],
                           marker="s" if r["kind"] == "node" else "o", edgecolors="red" if over else "k",
                           linewidths=2.0 if over else 0.6)  # fmt: skip
                ax.annotate(f"{val:.0f}", (r["airspeed_m_s"], r["altitude_m"] / 1000.0), textcoords="offset points",
                            xytext=(0, 11), ha="center", fontsize=7)  # fmt: skip
            fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label)
            ax.set_xlabel("airspeed (m/s)")
            ax.set_title(f"{label.split(' (')[0]}: largest {np.nanmax(values):.0f} m, median {np.nanmedian(values):.0f} m", fontsize=9)
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel("altitude (km)")
        axes[0].margins(y=0.1)
        fig.suptitle(f"{name}: rigid body against the point mass ({tables}); squares nodes, circles off-node; "
                     f"red edge: at or above the paper's {paper:g} m", fontsize=9)  # fmt: skip
        fig.tight_layout()
        write_figure(out / f"fidelity_{name}.png", fig, dpi=100)
    rs = [r for r in records if r["maneuver"] in APPROACHES]
    fig = Figure(figsize=(7.0, 4.2))
    ax = fig.subplots()
    for name, color in zip(APPROACHES, ("C0", "C1")):
        a = sorted((r for r in rs if r["maneuver"] == name), key=lambda r: r["airspeed_m_s"])
        v = [r["airspeed_m_s"] for r in a]
        ax.plot(v, [r["max_horizontal_distance_m"] for r in a], "-o", color=color, label=f"{name}: largest horizontal")
        ax.plot(v, [r["max_vertical_distance_m"] for r in a], "--s", color=color, label=f"{name}: largest vertical")
    ax.set_xlabel("airspeed (m/s)")
    ax.set_ylabel("distance between the models (m)")
    ax.set_title(f"approaches, {CROSSWIND:g} m/s crosswind, ending {APPROACH_CLEARANCE_M:g} m above the grid's floor", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    write_figure(out / "fidelity_approaches.png", fig, dpi=100)

