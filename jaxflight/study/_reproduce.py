"""``jaxflight reproduce``: every experiment, its figures, ``metrics.json`` and ``report.md``.

The output is assembled in a staging folder beside the target and moved into
place only when complete, so an interrupted or failed run never leaves a
folder that looks finished; a folder that ``jaxflight reproduce`` did not
write is never replaced.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np

from jaxflight._atomic import make_folder
from jaxflight import point_mass as pm
from jaxflight.study import _experiments as ex
from jaxflight.study import _plots
from jaxflight.study._catalogue import PAPER_MAX_HORIZONTAL_M
from jaxflight.study._metrics import path_differences, step_metrics, wrap_deg

MARKER = ".jaxflight-reproduce"
PAPER = {name: {"max_horizontal_distance_m": m} for name, m in PAPER_MAX_HORIZONTAL_M.items()}
PAPER["maneuver_3"]["alpha_hold_deg"] = 1.15
"""The paper's own figures (Sec. IV): the largest horizontal distance between
the models ('about 100 m', 'about 120 m', 'about 30 m') and the alpha that
holds 3000 m in maneuver 3."""
ALTITUDE_APART_M = 20.0
"""Largest vertical distance (m) between the models' altitude histories in
maneuvers 1-3 that the report still calls coinciding (the paper's figures
show no visible difference at a scale of hundreds of metres)."""
STEP_LIMITS = {"steady_state_error_pct": 1.0, "overshoot_pct": 10.0, "residual_oscillation_pct": 2.0, "lag_rms_pct": 10.0}
"""What the rigid body's step responses must show: steady-state
error under 1 % of the step, overshoot under 10 %, no sustained oscillation
(peak-to-peak over the last 2 s under 2 % of the step), and alpha, beta, phi
within 10 % RMS of the point-mass model's lags (first-order, or the
second-order bank response where the params have one)."""


def _tau(s: ex.Setup, name: str):
    """The point-mass lag of a step (s): tau, or (tau_phi, tau_phi_rate) for a second-order bank response."""
    if name not in ("alpha", "beta", "phi"):
        return None
    p = _trim_node(s)
    tau = float(getattr(p, f"tau_{name}"))
    return (tau, float(p.tau_phi_rate)) if name == "phi" and p.second_order_bank else tau


def _trim_node(s: ex.Setup) -> pm.Params:
    """The point-mass params at the study's condition (a schedule's there: the step responses
    stay at it)."""
    return pm.params_at(s.pm_params, ex.ALTITUDE, ex.AIRSPEED)


def _finite(x):
    """JSON cannot hold NaN: None stands for 'does not exist' (e.g. never settled). Floats are written
    to 12 significant digits (1.84, not the 1.8399999999999999 of float arithmetic)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float):
        return float(f"{x:.12g}") if math.isfinite(x) else None
    return x


UNITS = {
    "*_s": "s", "*_m": "m", "*_deg": "deg", "*_pct": "percent of the step", "*_m_s": "m/s",
    "steps.*.command": "the step's size: rad (alpha, beta, phi), m/s (speed), N (thrust)",
    "steps.*.*.initial, target": "the response's unit (steps.*.response: rad, m/s or percent power)",
    "engine.power.initial, target": "percent power",
    "checks.*.value, limit": "the unit of the quantity the check names",
}
"""What the numbers of ``metrics.json`` are in: a key's suffix names its unit; these are the rest."""


def compute_metrics(results: dict) -> dict:
    """``metrics.json``'s content from :func:`jaxflight.study.run`'s results."""
    from jaxflight.status import describe

    s: ex.Setup = results["_setup"]
    metrics: dict = {"steps": {}, "maneuvers": {}, "checks": []}
    if "engine" in results:
        r = results["engine"]
        m = step_metrics(r["time"], r["power"], ex.STEP_TIME, float(r["power_command"][-1]))
        metrics["engine"] = {"power": {k: m[k] for k in ("initial", "target", "rise_time_s", "settling_time_s")}}
    coupled = {"alpha": ("V", "peak_speed_change_m_s", 1.0), "phi": ("beta", "peak_beta_deg", 180 / math.pi),
               "beta": ("phi", "peak_phi_change_deg", 180 / math.pi), "speed": ("alpha", "peak_alpha_change_deg", 180 / math.pi),
               "thrust": ("alpha", "peak_alpha_change_deg", 180 / math.pi)}  # fmt: skip
    for name in ex.STEPS:
        if name not in results:
            continue
        field = ex.STEP_RESPONSE[name]
        entry = {"response": field, "command": ex.STEP_TARGETS[name]}
        for model in ("rigid_body", "point_mass"):
            res = results[name][model]
            m = step_metrics(res.time, getattr(res.path, field), ex.STEP_TIME, ex.STEP_TARGETS[name], tau=_tau(s, name))
            cfield, key, scale = coupled[name]
            c = getattr(res.path, cfield)
            m[key] = float(np.max(np.abs(c - c[0]))) * scale
            m["status"] = describe(int(res.status))
            entry[model] = m
        metrics["steps"][name] = entry
        rb = entry["rigid_body"]
        for key, limit in STEP_LIMITS.items():
            if key in rb:
                value = rb[key]
                metrics["checks"].append({"what": f"{name} step, rigid body: {key} < {limit:g}", "value": value,
                                          "limit": limit, "holds": bool(value < limit)})  # fmt: skip
    for name in ex.MANEUVERS:
        if name not in results:
            continue
        a, b = results[name]["rigid_body"].path, results[name]["point_mass"].path
        m = path_differences(a.x, a.y, a.h, b.x, b.y, b.h)
        m["final_heading_difference_deg"] = wrap_deg(math.degrees(float(a.psi[-1] - b.psi[-1])))
        last = results[name]["rigid_body"].time >= results[name]["rigid_body"].time[-1] - 10.0
        m["final_altitude_m"] = {"rigid_body": float(a.h[-1]), "point_mass": float(b.h[-1])}
        m["mean_alpha_last_10s_deg"] = {"rigid_body": math.degrees(float(np.mean(a.alpha[last]))),
                                        "point_mass": math.degrees(float(np.mean(b.alpha[last])))}  # fmt: skip
        m["max_beta_eff_deg"] = {"rigid_body": math.degrees(float(np.max(np.abs(a.beta_eff)))),
                                 "point_mass": math.degrees(float(np.max(np.abs(b.beta_eff))))}  # fmt: skip
        m["final_lateral_offset_m"] = {"rigid_body": float(a.y[-1]), "point_mass": float(b.y[-1])}
        m["status"] = {model: describe(int(results[name][model].status)) for model in ("rigid_body", "point_mass")}
        if name in PAPER:
            m["paper"] = PAPER[name]
            limit = PAPER[name]["max_horizontal_distance_m"]
            metrics["checks"].append({"what": f"{name}: max horizontal distance <= paper's {limit:g} m",
                                      "value": m["max_horizontal_distance_m"], "limit": limit,
                                      "holds": bool(m["max_horizontal_distance_m"] <= limit)})  # fmt: skip
        metrics["maneuvers"][name] = m
    return metrics


def _fmt(x, digits=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}f}"


def write_replays(folder: Path, results: dict) -> list[str]:
    """One Tacview file (ACMI 2.2) per step response, maneuver and approach in ``results``, both
    aircraft in each (rigid body blue, point mass red), in ``folder``; returns the file names
    relative to its parent."""
    from jaxflight import tacview

    names = [n for n in (*ex.STEPS, *ex.MANEUVERS) if n in results]
    if not names:
        return []
    folder.mkdir()
    written = []
    for name in names:
        tracks = [tacview.track(f"F-16 {label}", results[name][model].path, results[name][model].time, color=color)
                  for model, label, color in (("rigid_body", "rigid body", "Blue"), ("point_mass", "point mass", "Red"))]  # fmt: skip
        tacview.write_acmi(folder / f"{name}.acmi", tracks, title=f"jaxflight reproduce: {ex.EXPERIMENTS[name].title}")
        written.append(f"{folder.name}/{name}.acmi")
    return written


def write_report(path: Path, metrics: dict, figures: dict[str, list[str]], settings: dict, replays: list[str] = ()) -> None:
    """``report.md``: settings, the checks, the tables beside the paper's figures, the figures and
    the Tacview replays."""
    lines = ["# jaxflight reproduce: the point-mass model against the rigid-body F-16", ""]
    lines += [f"Generated by `jaxflight reproduce` (jaxflight {settings['jaxflight_version']}) on {settings['date']}, "
              f"dt = {settings['dt_s']:g} s, {settings['dtype']}, in {settings['seconds']:.0f} s. "
              f"Flight condition: 3000 m, 200 m/s (the paper's Table 1). Point-mass model: {settings['point_mass']}. "
              f"Autopilot gains: {settings['gains']}.", ""]  # fmt: skip
    checks = metrics["checks"]
    if checks:
        short = [c for c in checks if not c["holds"]]
        lines += ["## Checks", "", f"{len(checks) - len(short)} of {len(checks)} hold." + (
            " **Falling short:** " + "; ".join(f"{c['what']} (measured {_fmt(c['value'])})" for c in short) + "." if short else ""), ""]
        lines += ["| check | measured | limit | holds |", "|---|---|---|---|"]
        lines += [f"| {c['what']} | {_fmt(c['value'])} | {c['limit']:g} | {'yes' if c['holds'] else '**no**'} |" for c in checks]
        lines.append("")
    if metrics["steps"]:
        lines += ["## Step responses (Figs. 6-10)", "",
                  "Each model starts from its own trim; the step is at t = 1 s. Times in s, errors in % of the step.", "",
                  "| step | model | rise 10-90 % | overshoot % | settling 2 % | steady-state error % | RMS vs the point-mass lag % | cross-coupling |",
                  "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, entry in metrics["steps"].items():
            for model in ("rigid_body", "point_mass"):
                m = entry[model]
                cross = next((f"{k} {_fmt(v)}" for k, v in m.items() if k.startswith("peak_")), "")
                lines.append(f"| {name} | {model.replace('_', ' ')} | {_fmt(m['rise_time_s'])} | {_fmt(m['overshoot_pct'])} | "
                             f"{_fmt(m['settling_time_s'])} | {_fmt(m['steady_state_error_pct'])} | {_fmt(m.get('lag_rms_pct'))} | {cross} |")  # fmt: skip
        lines.append("")
    if metrics["maneuvers"]:
        lines += ["## Maneuvers (Figs. 11-33)", "",
                  "| maneuver | max horizontal distance (m) | paper | RMS horizontal (m) | max vertical (m) | RMS vertical (m) | final heading difference (deg) | mean alpha, last 10 s (deg): rigid body / point mass |",
                  "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, m in metrics["maneuvers"].items():
            paper = m.get("paper", {}).get("max_horizontal_distance_m")
            alpha = m["mean_alpha_last_10s_deg"]
            lines.append(f"| {name} | {_fmt(m['max_horizontal_distance_m'], 1)} | {'about ' + format(paper, 'g') if paper else '—'} | "
                         f"{_fmt(m['rms_horizontal_distance_m'], 1)} | {_fmt(m['max_vertical_distance_m'], 1)} | "
                         f"{_fmt(m['rms_vertical_distance_m'], 1)} | {_fmt(m['final_heading_difference_deg'])} | "
                         f"{_fmt(alpha['rigid_body'])} / {_fmt(alpha['point_mass'])} |")  # fmt: skip
        apart = {n: metrics["maneuvers"][n]["max_vertical_distance_m"] for n in PAPER if n in metrics["maneuvers"]}
        apart = {n: v for n, v in apart.items() if v is not None and v > ALTITUDE_APART_M}
        if apart:
            lines += ["", "**Falling short:** the altitude histories of " + ", ".join(f"{n} ({v:.0f} m apart at most)" for n, v in apart.items())
                      + " do not coincide as the paper's do (see the h figures). Where alpha is held with no altitude loop, "
                      "each model climbs or sinks with its own lift at that alpha and sideslip, and small differences add up "
                      "over 65 s; maneuver 3 closes the altitude loop on both."]  # fmt: skip
            if "maneuver_1" in apart and settings.get("tables") == "calibrated":
                lines[-1] += (" In the bank-angle turns of maneuver 1 the gap came mostly from the roll-ins and reversals: the "
                              "rigid body's bank loop starts each roll later and ends it sooner than a first-order lag "
                              "(with the first-order bank lag of the paper's model the altitudes parted by 110 m; the "
                              "shipped calibration's second-order bank response, tau_phi_rate, brought that to 41 m, "
                              "measured on 2026-12-16), and from the rigid body's alpha, which dips in each roll while "
                              "the point mass holds its command: the rigid body's yaw damper on the stability-axis yaw "
                              "rate (2026-12-17) took the dip at the reversals from 0.83 to 0.54 deg and its sideslip "
                              "from 1.9 to 1.45 deg, and the gap, with the schedule refitted, to about 23 m. The rest "
                              "opens after the last reversal (README, Autopilots).")  # fmt: skip
            if settings.get("tables") == "calibrated" and {"maneuver_1", "maneuver_2"} & set(apart):
                lines[-1] += (" How far to read these figures: calibrations of this condition that differ only in "
                              "their shooting windows put maneuver 1's largest vertical distance anywhere in 9-106 m "
                              "and maneuver 2's in 8-33 m (2026-12-17; README, Calibration, and "
                              "benchmarks/calibration_windows.py): the 20 m line is within that scatter.")  # fmt: skip
        if "maneuver_3" in metrics["maneuvers"]:
            lines += ["", f"The paper needs alpha = 1.15 deg to hold 3000 m in maneuver 3; here the rigid body settles at "
                      f"{_fmt(metrics['maneuvers']['maneuver_3']['mean_alpha_last_10s_deg']['rigid_body'])} deg and the "
                      f"point-mass model at {_fmt(metrics['maneuvers']['maneuver_3']['mean_alpha_last_10s_deg']['point_mass'])} deg."]  # fmt: skip
        lines.append("")
    if metrics.get("maneuvers_paper_tables"):
        lines += ["### The same maneuvers with the paper's Table 1", "",
                  "The point-mass model with the tables as printed (tau = 0.4, 0.4, 0.45 s), the rigid body unchanged:", "",
                  "| maneuver | max horizontal distance (m) | paper | RMS horizontal (m) | max vertical (m) |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for name, m in metrics["maneuvers_paper_tables"].items():
            paper = m.get("paper", {}).get("max_horizontal_distance_m")
            lines.append(f"| {name} | {_fmt(m['max_horizontal_distance_m'], 1)} | {'about ' + format(paper, 'g') if paper else '—'} | "
                         f"{_fmt(m['rms_horizontal_distance_m'], 1)} | {_fmt(m['max_vertical_distance_m'], 1)} |")  # fmt: skip
        lines.append("")
    lines += ["## What explains the differences", "", *settings["notes"], ""]
    lines += ["## Experiments", ""] + [f"- **{e.name}** ({e.paper_figures}): {e.description}." for e in ex.EXPERIMENTS.values()
                                       if e.name in figures]  # fmt: skip
    lines += ["", "## Figures", ""]
    for name, files in figures.items():
        lines += [f"### {ex.EXPERIMENTS[name].title} ({ex.EXPERIMENTS[name].paper_figures})" if name in ex.EXPERIMENTS
                  else "### Crosswind approaches (Figs. 30-33)", ""]  # fmt: skip
        lines += [f"![{f}]({f})" for f in files] + [""]
    if replays:
        lines += ["## Replays", "", "Each flight of both models as a Tacview file (ACMI 2.2 text; rigid body blue, point mass red):", ""]
        lines += [f"- [{f}]({f})" for f in replays] + [""]
    path.write_text("\n".join(lines))


def _tables_description(s: ex.Setup) -> str:
    p = _trim_node(s)
    tau = ", ".join(f"{float(getattr(p, f'tau_{k}')):.3g}" for k in ("alpha", "beta", "phi"))
    if s.tables == "paper":
        return (f"the paper's Table 1 read as the paper reads it (body-axis C_X, C_Y, C_Z converted to C_L, C_D, C_C by "
                f"Eqs. 36-38 at the current alpha_eff, beta_eff), tau = {tau} s (uncalibrated)")
    cl_q = "" if p.cl_q is None else f", the pitch-rate lift derivative cl_q = {float(p.cl_q):.3g} (beyond the paper)"
    if p.second_order_bank:
        cl_q += f" and a second-order bank response, tau_phi_rate = {float(p.tau_phi_rate):.3g} s (beyond the paper)"
    if s.tables == "scheduled":
        return (f"the shipped calibration `jaxflight/data/point_mass_calibration.json` scheduled by altitude and airspeed "
                f"(C_L, C_D, C_C, the time constants{', cl_q' if p.cl_q is not None else ''} and tau_phi_rate interpolated "
                f"bilinearly at the current altitude and airspeed at every RK4 stage; at 3000 m, 200 m/s tau = {tau} s{cl_q}), "
                "fitted by `jaxflight calibrate` to rigid-body rollouts at each node; maneuvers 1-3 were not used in the fit")  # fmt: skip
    return (f"the shipped calibration at 3000 m, 200 m/s (a node of the schedule `jaxflight/data/point_mass_calibration.json`: "
            f"C_L, C_D, C_C, tau = {tau} s{cl_q} fitted by `jaxflight calibrate` to rigid-body rollouts of coordinated turns, alpha "
            "and sideslip steps and flat turns; maneuvers 1-3 were not used in the fit); `--tables paper` flies Table 1 as printed")  # fmt: skip


_CALIBRATED_NOTES = [
    "- The paper calibrated its point-mass tables against its own rigid body (Sec. II); Table 1 is the result for that "
    "aircraft. This package does the same against its F-16 with `jaxflight calibrate`, and the comparison above flies "
    "the calibrated tables. The distances with Table 1 as printed are in the table above; what makes them large:",
]
_TABLE1_NOTES = [
    "- The point-mass model flies the paper's Table 1 as printed. Its side force is far from odd in beta (at alpha = 0: "
    "C_Y = +0.160 at beta = -5 deg but -0.058 at +5 deg), while the F-16's is nearly linear in beta; so in the "
    "sideslip turns of maneuver 2 the point-mass model turns much harder to the right than to the left and the "
    "rigid body does not. `jaxflight calibrate` fits the tables to the rigid body (the default tables of this report).",
    "- Lift: the rigid body trims level at alpha = 1.36 deg, the point-mass model with Table 1 at 1.52 deg (the paper "
    "quotes 1.15 deg). At a commanded alpha the models therefore climb or sink at different rates where no altitude "
    "loop is closed (maneuvers 1 and 2), and the horizontal distance grows with the altitude difference.",
]
_LOOP_NOTE = (
    "- Maneuver 3 and the approaches close the altitude loop on each model and the lateral-position loop on the rigid "
    "body, so their differences are the loops' residual errors."
)
NOTES = {"paper": [*_TABLE1_NOTES, _LOOP_NOTE], "calibrated": [*_CALIBRATED_NOTES, *("  " + n for n in _TABLE1_NOTES), _LOOP_NOTE], "scheduled": [*_CALIBRATED_NOTES, *("  " + n for n in _TABLE1_NOTES), _LOOP_NOTE]}


class _Background:
    """``fn(*args, **kwargs)`` run in a daemon thread (an interrupt of the main thread is not held
    up by it); :meth:`result` waits for it and returns its value or raises its exception."""

    def __init__(self, fn, *args, **kwargs):
        import threading

        self._value, self._error = None, None

        def target():
            try:
                self._value = fn(*args, **kwargs)
            except BaseException as exc:  # handed to the caller by result()
                self._error = exc

        self._thread = threading.Thread(target=target, name="jaxflight-reproduce", daemon=True)
        self._thread.start()

    def result(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def reproduce(out: str | os.PathLike = "jaxflight-results", only: tuple[str, ...] | None = None, dt: float = 0.01,
              float32: bool = False, progress: bool = True, tables: str = "calibrated") -> dict:  # fmt: skip
    """Run the experiments and write figures, ``metrics.json`` and ``report.md`` to ``out``.

    Args:
        out: the output folder (created; replaced if an earlier run wrote it).
        only: experiment names (default all; see ``EXPERIMENTS``).
        dt: RK4 step (s); one that would make the closed loops unstable is refused.
        float32: compute in float32 (default float64).
        progress: show a progress bar on stderr.
        tables: the point-mass model's tables (``jaxflight.study.TABLES``):
            ``"calibrated"`` (default; the shipped calibration against this
            F-16, as the paper calibrated its tables against its rigid body)
            , ``"paper"`` (Table 1 as printed) or ``"scheduled"`` (the shipped calibration
            interpolated at the current altitude and airspeed). With ``"calibrated"`` or
            ``"scheduled"`` the maneuvers are flown once more with Table 1, and ``metrics.json``
            holds those distances under ``"maneuvers_paper_tables"``.

    Returns:
        The metrics (as written to ``metrics.json``).

    Raises ``ValueError`` when JAX is in 32-bit mode (both models are trimmed
    in float64, also with ``float32=True``: call
    ``jax.config.update("jax_enable_x64", True)`` first; the command line
    does), for an unknown experiment, a bad dt, or an output folder that
    cannot be written or holds something else; nothing is left half-written.
    """
    import datetime

    import jax

    if not jax.config.jax_enable_x64:
        raise ValueError("reproduce trims both models in float64, also with float32=True: "
                         "call jax.config.update('jax_enable_x64', True) first")  # fmt: skip

    from jaxflight import __version__
    from jaxflight.autopilot import gains_metadata

    names = tuple(ex.EXPERIMENTS) if not only else tuple(dict.fromkeys(only))
    unknown = [n for n in names if n not in ex.EXPERIMENTS]
    if unknown:
        raise ValueError(f"unknown experiment(s) {', '.join(unknown)}; choose from {', '.join(ex.EXPERIMENTS)}")
    if tables not in ex.TABLES:
        raise ValueError(f"unknown tables {tables!r}; choose from {', '.join(ex.TABLES)}")
    ex.check_dt(dt)
    ex.check_dt_stable(dt)
    out = Path(out).absolute()
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MARKER).exists())):
        raise ValueError(f"{out} exists and was not written by jaxflight reproduce; choose another --out or remove it")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = make_folder(out.parent, f".{out.name}.partial-")
    except OSError as exc:
        raise ValueError(f"cannot write the output folder {out}: {exc.strerror or exc}") from exc

    start = time.perf_counter()
    stages = ["trim", *(["engine"] if "engine" in names else []), *(["steps"] if set(names) & set(ex.STEPS) else []),
              *(["maneuvers"] if set(names) & set(ex.MANEUVERS) else []), "figures", "report"]  # fmt: skip
    maneuvers = tuple(n for n in names if n in ex.MANEUVERS)
    if maneuvers and tables != "paper":
        stages[-2] = "maneuvers with Table 1, and figures"
    try:
        from tqdm import tqdm

        bar = tqdm(total=len(stages), desc="jaxflight reproduce", unit="stage", disable=not progress,
                   bar_format="{desc}: {n_fmt}/{total_fmt} stages |{bar:20}| {elapsed} {postfix}")  # fmt: skip

        def note(message):
            if bar.n < len(stages) and note.started:
                bar.update(1)
            note.started = True
            bar.set_postfix_str(message)

        note.started = False
        results = ex.run(names, dt=dt, float32=float32, progress=note, tables=tables)
        paper_tables = None
        if not (maneuvers and tables != "paper"):
            note("figures")
        else:
            note("maneuvers with the paper's Table 1, and the figures beside them")
            # mostly XLA compilation, which leaves the interpreter free: the figures are drawn meanwhile
            paper_tables = _Background(ex.run, maneuvers, dt=dt, float32=float32, tables="paper")
        figures: dict[str, list[str]] = {}
        dtype = "float32" if float32 else "float64"
        pm_tables = {"paper": "Table 1 as printed", "scheduled": "the shipped calibration, scheduled by altitude and airspeed"}.get(
            tables, "the shipped calibration (3000 m, 200 m/s node)")  # fmt: skip
        calm = _plots.caption(pm_tables, dtype, dt, "none (calm air)")
        if "engine" in results:
            figures["engine"] = _plots.engine(staging, results["engine"], _plots.caption(None, dtype, dt, "none (the engine alone)"))
        s = results["_setup"]
        for name in ex.STEPS:
            if name in results:
                figures[name] = _plots.step(staging, name, results[name], ex.STEP_RESPONSE[name], ex.STEP_TARGETS[name],
                                            _tau(s, name), ex.STEP_TIME, ex.EXPERIMENTS[name].title, calm)  # fmt: skip
        for name in ("maneuver_1", "maneuver_2", "maneuver_3"):
            if name in results:
                figures[name] = _plots.maneuver(staging, name, results[name], ex.EXPERIMENTS[name].title, calm)
        if "crab" in results or "wing_low" in results:
            crosswind = _plots.caption(pm_tables, dtype, dt, f"{ex.CROSSWIND:g} m/s steady crosswind from the east")
            figures["approaches"] = _plots.approaches(staging, results, crosswind)
        replays = write_replays(staging / "tacview", results)
        if paper_tables is not None:
            paper_tables = paper_tables.result()
        note("report")
        metrics = compute_metrics(results)
        if paper_tables is not None:
            metrics["maneuvers_paper_tables"] = compute_metrics(paper_tables)["maneuvers"]
        meta = gains_metadata()
        settings = {
            "jaxflight_version": __version__, "date": datetime.date.today().isoformat(), "dt_s": dt,
            "dtype": "float32" if float32 else "float64", "experiments": list(names),
            # the cost as tuned, then the same gains' cost after each later change to the laws (cost_after_<change>)
            "gains": f"jaxflight/data/autopilot_gains.json ({meta.get('note', '')}; tuning cost {meta.get('cost_final', float('nan')):.4g}"
                     + "".join(f", {v['cost']:.4g} after the {k.removeprefix('cost_after_').replace('_', ' ')}"
                               for k, v in meta.items() if k.startswith("cost_after_")) + ")",
            "tables": tables, "point_mass": _tables_description(results["_setup"]), "notes": NOTES[tables],
        }  # fmt: skip
        settings["seconds"] = time.perf_counter() - start
        metrics["settings"] = {k: v for k, v in settings.items() if k != "notes"}
        (staging / "metrics.json").write_text(json.dumps(_finite({"units": UNITS, **metrics}), indent=2) + "\n")
        write_report(staging / "report.md", metrics, figures, settings, replays)
        (staging / MARKER).write_text("written by jaxflight reproduce\n")
        bar.update(1)
        bar.close()
        # move into place: the old result goes only once the new one is complete
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            out.rename(old)
            staging.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            staging.rename(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if "bar" in locals():
            bar.close()
        raise
    return metrics
