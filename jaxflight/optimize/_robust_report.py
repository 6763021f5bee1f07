"""``jaxflight optimize robust-approach --out DIR``: the robust approach, optimised, judged, reported.

In ``DIR``:

    nominal_schedule.json, robust_schedule.json   the two optimised schedules
                                                  (:meth:`RobustSchedule.to_json`), written as
                                                  each is done; a rerun reads them back
    judge_nominal/, judge_robust/                 the sweeps flying each on the fresh winds
                                                  (:func:`jaxflight.sweep.run` folders, resumable;
                                                  ``misses.npz`` in each)
    judge_nominal_rigid_body/, judge_robust_rigid_body/
                                                  the same on the first of those winds, flown by
                                                  the rigid-body F-16 under the autopilots of the
                                                  comparison study (``--rigid-body N``; 0: none)
    robust.json, report.md                        the figures of both, and the factor between them
    schedule.png, misses.png, convergence.png     the offsets over time; where the fresh flights
                                                  pass the threshold; the objective per iteration
    rigid_body.png                                both models' flights in the same winds, and
                                                  their misses
    robust_sweep.toml                             the sweep file flying the robust schedule
                                                  (``jaxflight sweep robust_sweep.toml --out ...``)

A killed run resumes: an optimisation from its checkpoint, a judging sweep from its chunks, and
what is finished is not done again (a folder holding another sweep's results is refused).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np

from jaxflight._atomic import write_bytes
from jaxflight.optimize._robust import (
    DEFAULT_BOUNDS,
    RIGID_BODY_DT,
    SCHEDULE_BOUNDS,
    RobustSchedule,
    flight_distances,
    judge_schedule,
    miss_statistics,
    robust_schedule,
    threshold_of,
)

NAMES = {"nominal": "calm-air optimum", "robust": "robust optimum"}


def _write_json(path: Path, data: dict) -> None:
    write_bytes(path, (json.dumps(data, indent=1) + "\n").encode())


def _optimised(base, out: Path, name: str, threshold, *, samples: int, max_iter: int, progress: bool,
               bounds: dict) -> RobustSchedule:
    """The schedule ``name`` (``"nominal"`` or ``"robust"``): read back if this run's settings wrote it, else optimised."""
    path = out / f"{name}_schedule.json"
    key = {"sweep": base.digest, "samples": samples if name == "robust" else 0, "max_iter": max_iter,
           "threshold": dataclasses.asdict(threshold), "bounds": bounds}  # fmt: skip
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("key") == key:
            return RobustSchedule.from_json(saved["schedule"])
    schedule = robust_schedule(
        base, samples=samples, nominal=name == "nominal", threshold=threshold, max_iter=max_iter, progress=progress,
        bounds=bounds, checkpoint=out / f"{name}_checkpoint_{'_'.join(bounds)}.npz",
    )  # fmt: skip
    _write_json(path, {"key": key, "schedule": schedule.to_json()})
    return schedule


def sweep_file(base, schedule: RobustSchedule) -> str:
    """The text of ``base``'s sweep file with its ``[maneuver]`` table replaced by ``schedule``'s."""
    text = Path(base.source).read_text()
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "[maneuver]")
    end = next((i for i in range(start + 1, len(lines)) if re.match(r"\s*\[(?!maneuver[.\]])", lines[i])), len(lines))
    new = ["# the [maneuver] table: the robust schedule of jaxflight optimize robust-approach", *schedule.maneuver_toml().splitlines(), ""]
    return "\n".join(lines[:start] + new + lines[end:]) + "\n"


def _figures(out: Path, schedules: dict, misses: dict, bounds: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    channels = list(schedules["robust"].commands)
    units = {"alpha": ("deg", math.degrees(1.0)), "beta": ("deg", math.degrees(1.0)), "phi": ("deg", math.degrees(1.0)),
             "thrust": ("kN", 1e-3)}  # fmt: skip
    fig, axes = plt.subplots(len(channels), 1, figsize=(7, 1.9 * len(channels)), sharex=True, squeeze=False)
    for ax, field in zip(axes[:, 0], channels):
        unit, k = units[field]
        for name, style in (("nominal", "--"), ("robust", "-")):
            s = schedules[name]
            ax.plot(s.times, np.asarray(s.commands.get(field, np.zeros(len(s.times)))) * k, style, marker=".", label=NAMES[name])
        for b in (-bounds[field], bounds[field]):
            ax.axhline(b * k, color="k", linewidth=0.7, linestyle=":")
        ax.set_ylabel(f"delta {field} ({unit})", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "schedule.png", dpi=120)
    plt.close(fig)

    fig, (ax, ax_cdf) = plt.subplots(1, 2, figsize=(11, 4.4))
    for name, colour in (("nominal", "tab:red"), ("robust", "tab:blue")):
        m = misses[name]
        ax.scatter(m["cross"], m["height_error"], s=2, alpha=0.25, color=colour, label=NAMES[name])
        ax_cdf.plot(np.sort(m["miss"]), np.linspace(0, 1, m["miss"].size), color=colour, label=NAMES[name])
        ax_cdf.axvline(np.percentile(m["miss"], 95), color=colour, linestyle=":", linewidth=0.9)
    ax.plot([0], [0], "k+", markersize=14)
    ax.set_xlabel("cross-track at the threshold (m, right of the centreline)")
    ax.set_ylabel("height above the aim point (m)")
    ax.legend(fontsize=8, markerscale=4)
    ax_cdf.set_xlabel("miss at the threshold (m); dotted: 95th percentile")
    ax_cdf.set_ylabel("fraction of the fresh winds")
    ax_cdf.legend(fontsize=8)
    for a in (ax, ax_cdf):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "misses.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name in ("nominal", "robust"):
        h = schedules[name].history["objective"]
        if h.size:
            ax.semilogy(np.arange(h.size), np.maximum(h, 1e-12), marker=".", label=NAMES[name])
    ax.set_xlabel("L-BFGS iteration")
    ax.set_ylabel("objective on the training winds (m)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=120)
    plt.close(fig)
    return ["schedule", "misses", "convergence"]


def _rigid_body_figure(out: Path, threshold, folders: dict) -> None:
    """rigid_body.png: the first flights of the robust schedule on both models (cross-track and
    height against the distance to go), and the miss's distribution on each model and schedule."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxflight import sweep as sw

    c, s = math.cos(threshold.track), math.sin(threshold.track)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    colours = {"point_mass": "tab:blue", "rigid_body": "tab:orange"}
    labels = {"point_mass": "point mass", "rigid_body": "rigid body"}
    loaded = {model: sw.load(folders[("robust", model)]) for model in ("point_mass", "rigid_body")}
    n = min(20, *(len(r["index"]) for r in loaded.values()))  # the same winds on both
    for model, r in loaded.items():
        x, y, h = (np.asarray(r[f"trajectory_{k}"], np.float64)[:n] for k in ("x", "y", "h"))
        to_go = threshold.distance - (x * c + y * s)
        cross = -x * s + y * c
        for i in range(n):
            kw = {"label": f"{labels[model]} (first {n} winds)"} if i == 0 else {}
            axes[0].plot(to_go[i], cross[i], color=colours[model], linewidth=0.6, alpha=0.7, **kw)
            axes[1].plot(to_go[i], h[i], color=colours[model], linewidth=0.6, alpha=0.7, **kw)
    for ax, what in ((axes[0], "cross-track (m, right of the centreline)"), (axes[1], "altitude (m)")):
        ax.axvline(0.0, color="k", linewidth=0.7)
        ax.invert_xaxis()
        ax.set_xlabel("distance to the threshold (m)")
        ax.set_ylabel(what)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("the robust schedule, in the same winds", fontsize=9)
    for (name, model), folder in folders.items():
        with np.load(Path(folder) / "misses.npz") as f:
            m = np.sort(f["miss"])
        axes[2].plot(m, np.linspace(0, 1, m.size), color=colours[model], linestyle="-" if name == "robust" else "--",
                     label=f"{NAMES[name]}, {labels[model]}")
    axes[2].set_xlabel("miss at the threshold (m)")
    axes[2].set_ylabel("fraction of the fresh winds")
    axes[2].legend(fontsize=8)
    axes[2].grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "rigid_body.png", dpi=120)
    plt.close(fig)


def run(base, out: Path, *, samples: int, judge: int, max_iter: int, progress: bool, rigid_body: int = 1000,
        bounds: dict | None = None) -> int:
    """Optimise the nominal and robust schedules of ``base`` (the channels and bounds ``bounds``,
    default :data:`DEFAULT_BOUNDS`), judge both on ``judge`` fresh samples, and on the first
    ``rigid_body`` of them flown by the rigid-body F-16 (0: not), and write the report in ``out``.
    Returns 0 if both optimisations converged, else 1."""
    bounds = dict(DEFAULT_BOUNDS if bounds is None else bounds)
    rigid_body = min(int(rigid_body), judge)
    threshold = threshold_of(base)
    print(f"threshold: {threshold.distance:.1f} m along the track, aim height {threshold.height:g} m")
    schedules = {name: _optimised(base, out, name, threshold, samples=samples, max_iter=max_iter, progress=progress,
                                  bounds=bounds)
                 for name in ("nominal", "robust")}  # fmt: skip
    judged, misses = {}, {}
    for name, s in schedules.items():
        judged[name] = judge_schedule(s, base, out / f"judge_{name}", samples=judge)
        with np.load(out / f"judge_{name}" / "misses.npz") as f:
            misses[name] = {k: f[k] for k in f.files}
    factor = judged["nominal"]["p95_m"] / judged["robust"]["p95_m"]
    flown = {}
    if rigid_body:
        for name, s in schedules.items():
            folder = out / f"judge_{name}_rigid_body"
            flown[name] = judge_schedule(s, base, folder, samples=rigid_body, model="rigid_body")
            d = flight_distances(out / f"judge_{name}", folder)
            flown[name]["from_point_mass"] = {k: v for k, v in d.items() if k.endswith("_m")}
            with np.load(out / f"judge_{name}" / "misses.npz") as g:  # in sample order: the same winds first
                flown[name]["point_mass_same_winds"] = miss_statistics({k: g[k][:rigid_body] for k in g.files})
    record = {
        "sweep": base.name, "sweep_source": base.source, "threshold": dataclasses.asdict(threshold), "judge_samples": judge,
        "judge_seed": base.seed, "p95_factor": factor,
        **{name: {"status": s.status, "iterations": s.iterations, "optimisation_s": s.seconds, "objective_m": s.objective,
                  "training_samples": len(s.samples), "training_seed": s.seed, "training": s.training, "judged": judged[name],
                  "times_s": list(s.times), "commands": {f: list(v) for f, v in s.commands.items()}}
           for name, s in schedules.items()},
    }  # fmt: skip
    if flown:
        record["rigid_body_samples"] = rigid_body
        record["p95_factor_rigid_body"] = flown["nominal"]["p95_m"] / flown["robust"]["p95_m"]
        for name in schedules:
            record[name]["rigid_body"] = flown[name]
    record["bounds"] = bounds
    _write_json(out / "robust.json", record)
    write_bytes(out / "robust_sweep.toml", sweep_file(base, schedules["robust"]).encode())
    figures = _figures(out, schedules, misses, schedules["robust"].bounds or SCHEDULE_BOUNDS)
    rows = [("mean miss", "mean_m"), ("standard deviation", "std_m"), ("median", "median_m"), ("95th percentile", "p95_m"),
            ("largest", "max_m"), ("cross-track, mean", "cross_mean_m"), ("height error, mean", "height_error_mean_m")]  # fmt: skip
    rigid_lines = []
    if flown:
        _rigid_body_figure(out, threshold, {(name, model): out / (f"judge_{name}" + ("_rigid_body" if model == "rigid_body" else ""))
                                            for name in schedules for model in ("point_mass", "rigid_body")})  # fmt: skip
        figures.append("rigid_body")
        same = {name: flown[name]["point_mass_same_winds"] for name in schedules}
        rigid_lines = [
            f"## Flown by the rigid-body F-16 (the first {rigid_body} of the fresh winds)", "",
            "Each schedule's offsets added to the rigid body's own trim in the same mean wind (alpha, sideslip and bank "
            "followed by the inner loops of the comparison study, thrust in place of the speed law), at dt "
            f"{RIGID_BODY_DT:g} s, in the same winds, turbulence and masses as the point mass's first {rigid_body} flights.", "",
            "| | calm-air optimum: point mass | rigid body | robust optimum: point mass | rigid body |", "|---|---|---|---|---|",
            *(f"| {label} | {same['nominal'][k]:.1f} m | {flown['nominal'][k]:.1f} m | {same['robust'][k]:.1f} m | "
              f"{flown['robust'][k]:.1f} m |" for label, k in rows),
            "| largest distance between the two models' flights, median / largest: horizontal | | "
            f"{flown['nominal']['from_point_mass']['horizontal_median_m']:.1f} / "
            f"{flown['nominal']['from_point_mass']['horizontal_max_m']:.1f} m | | "
            f"{flown['robust']['from_point_mass']['horizontal_median_m']:.1f} / "
            f"{flown['robust']['from_point_mass']['horizontal_max_m']:.1f} m |",
            "| the same, vertical | | "
            f"{flown['nominal']['from_point_mass']['vertical_median_m']:.1f} / "
            f"{flown['nominal']['from_point_mass']['vertical_max_m']:.1f} m | | "
            f"{flown['robust']['from_point_mass']['vertical_median_m']:.1f} / "
            f"{flown['robust']['from_point_mass']['vertical_max_m']:.1f} m |",
            f"| peak load factor | {judged['nominal']['peak_load_factor']:.2f} g | {flown['nominal']['peak_load_factor']:.2f} g | "
            f"{judged['robust']['peak_load_factor']:.2f} g | {flown['robust']['peak_load_factor']:.2f} g |",
            "| largest elevator / aileron / rudder command | | "
            + " / ".join(f"{flown['nominal']['peak_surfaces_deg'][k]:.1f}" for k in ("elevator", "aileron", "rudder"))
            + " deg | | " + " / ".join(f"{flown['robust']['peak_surfaces_deg'][k]:.1f}" for k in ("elevator", "aileron", "rudder"))
            + " deg |",
            f"| flights inside the envelope | | {flown['nominal']['status_ok']} | | {flown['robust']['status_ok']} |", "",
            f"On the rigid body the robust schedule's 95th-percentile miss is {record['p95_factor_rigid_body']:.2f} times "
            "the calm-air optimum's lower (below 1: higher). The point mass's peak load factor is over all "
            f"{judge} fresh winds.", "",
        ]  # fmt: skip
    lines = [
        f"# The robust approach: {base.name}", "",
        f"One open-loop schedule of command offsets ({', '.join(bounds)}; knots every 5 s), optimised for the mean plus one standard "
        f"deviation of the miss at the threshold ({threshold.distance:.0f} m along the track, aim height "
        f"{threshold.height:g} m) over {samples} drawn winds (seed {schedules['robust'].seed}), against the schedule "
        f"optimised for calm air; both flown on {judge} fresh winds (seed {base.seed}) by the sweep runner.", "",
        "| | calm-air optimum | robust optimum |", "|---|---|---|",
        *(f"| {label} (fresh winds) | {judged['nominal'][k]:.1f} m | {judged['robust'][k]:.1f} m |" for label, k in rows),
        f"| optimisation | {schedules['nominal'].status}, {schedules['nominal'].iterations} iterations, "
        f"{schedules['nominal'].seconds:.0f} s | {schedules['robust'].status}, {schedules['robust'].iterations} iterations, "
        f"{schedules['robust'].seconds:.0f} s |", "",
        f"The robust schedule's 95th-percentile miss is {factor:.2f} times lower.", "", *rigid_lines,
        *(f"![{name}]({name}.png)" for name in figures), "",
        "The robust schedule as a sweep file: `robust_sweep.toml` (`jaxflight sweep robust_sweep.toml --out DIR`).",
    ]  # fmt: skip
    (out / "report.md").write_text("\n".join(lines) + "\n")
    for name in ("nominal", "robust"):
        j = judged[name]
        print(f"{NAMES[name]}: {schedules[name].status} in {schedules[name].iterations} iterations; on {judge} fresh winds "
              f"mean {j['mean_m']:.1f} m, p95 {j['p95_m']:.1f} m, largest {j['max_m']:.1f} m")  # fmt: skip
    print(f"95th-percentile miss {factor:.2f}x lower with the robust schedule")
    for name in flown:
        j = flown[name]
        print(f"{NAMES[name]}, flown by the rigid body on {rigid_body} of them: mean {j['mean_m']:.1f} m, p95 {j['p95_m']:.1f} m, "
              f"largest {j['max_m']:.1f} m; {j['from_point_mass']['horizontal_median_m']:.1f} m from the point mass's flight "
              "(median of the largest horizontal distance)")  # fmt: skip
    print(f"wrote {out}/report.md, robust.json, figures")
    return 0 if all(s.status == "converged" for s in schedules.values()) else 1
