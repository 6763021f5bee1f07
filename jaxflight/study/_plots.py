"""Figures of the study: one PNG per paper figure, both models overlaid, SI
quantities shown in the units a reader expects (deg, m, m/s, kN).

Every figure carries a caption line at its foot: which point-mass tables, which
dtype and step, and which wind it shows (:func:`caption`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

RB = dict(color="tab:blue", lw=1.6, label="rigid body (F-16, 6-DOF)")
PM = dict(color="tab:orange", lw=1.4, ls="--", label="point-mass model")
CMD = dict(color="0.35", lw=1.0, ls=":", label="command")
LAG = dict(color="tab:green", lw=0, marker="o", ms=3.0, markevery=0.04, label="point-mass lag (tau)")
"""The lag the point mass should follow, as markers: drawn as a line it lies under the point-mass
curve (the two agree to the width of a line) and hides it."""


def caption(tables: str | None, dtype: str, dt: float, wind: str) -> str:
    """The line at a figure's foot: the point-mass tables (None: a figure without the point
    mass), dtype and RK4 step ``dt`` (s), wind."""
    parts = ([] if tables is None else [f"point mass: {tables}"]) + [f"{dtype}, dt = {dt:g} s", f"wind: {wind}"]
    return "  |  ".join(parts)


def _figure(nrows=1, ncols=1, size=(7.0, 4.2)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    return plt, fig, axes.ravel()


def _save(plt, fig, path: Path, title: str, caption: str, legend: str = "axes") -> str:
    """Title, grid, legends and the caption line; ``legend``: ``"axes"`` (one per axes that has
    labels) or ``"figure"`` (one for the whole figure, below the axes: for twin axes, whose two
    legends would otherwise overlap each other and the curves)."""
    fig.suptitle(title, fontsize=11)
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    bottom = 0.05
    if legend == "figure":
        handles = [h for ax in fig.axes for h in ax.get_legend_handles_labels()[0]]
        fig.legend(handles=handles, fontsize=8, loc="lower center", ncol=min(len(handles), 3), bbox_to_anchor=(0.5, 0.04))
        bottom = 0.14
    else:
        for ax in fig.axes:
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8, loc="best")
    fig.text(0.5, 0.005, caption, ha="center", va="bottom", fontsize=7, color="0.35")
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.savefig(path, dpi=110, metadata={"Title": title, "Description": caption})  # the caption readable by tools too
    plt.close(fig)
    return path.name


def engine(out: Path, r: dict, caption: str) -> list[str]:
    plt, fig, (ax,) = _figure()
    ax.plot(r["time"], r["power_command"], **{**CMD, "label": "power command P1 (%)"})
    ax.plot(r["time"], r["power"], color="tab:blue", lw=1.6, label="power state P3 (%)")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("power (%)")
    ax2 = ax.twinx()
    ax2.plot(r["time"], r["thrust"] / 1e3, color="tab:red", lw=1.0, label="thrust (kN)")
    ax2.set_ylabel("thrust T (kN)", color="tab:red")
    return [_save(plt, fig, out / "fig02_engine_step.png", f"Fig. 2: F100 engine step response (3000 m, Mach {r['mach']:.2f})",
                  caption, "figure")]


_STEP_UNITS = {"alpha": ("alpha (deg)", np.degrees), "phi": ("bank angle phi (deg)", np.degrees),
               "beta": ("sideslip beta (deg)", np.degrees), "V": ("speed V (m/s)", lambda a: a),
               "thrust": ("thrust T (kN)", lambda a: a / 1e3)}  # fmt: skip
_COUPLED = {"alpha": "V", "phi": "beta", "beta": "phi", "speed": "alpha", "thrust": "V"}
_FIG = {"alpha": 6, "phi": 7, "beta": 8, "speed": 9, "thrust": 10}


def step(out: Path, name: str, r: dict, field: str, target: float, tau, t_step: float, title: str, caption: str) -> list[str]:
    """The step figure; ``tau``: the point-mass lag's time constant (s), a pair (tau_phi, tau_phi_rate)
    for a second-order bank response, or None (no lag drawn)."""
    plt, fig, (ax, ax2) = _figure(1, 2, (11.0, 4.0))
    label, conv = _STEP_UNITS[field]
    for model, style in (("rigid_body", RB), ("point_mass", PM)):
        res = r[model]
        ax.plot(res.time, conv(getattr(res.path, field)), **style)
    t = r["rigid_body"].time
    ax.plot(t, conv(np.where(t >= t_step, target, np.nan)), **CMD)
    if tau is not None:
        from jaxflight.point_mass import step_response

        y0 = getattr(r["rigid_body"].path, field)[np.argmax(t >= t_step)]
        pair = isinstance(tau, tuple)
        lag = y0 + (target - y0) * step_response(np.clip(t - t_step, 0, None), *(tau if pair else (tau,)))
        what = f"bank lag, tau {tau[0]:.3g} s, tau_phi_rate {tau[1]:.3g} s" if pair else f"first-order lag, tau {tau:.3g} s"
        ax.plot(t, conv(np.where(t >= t_step, lag, np.nan)), **{**LAG, "label": f"point-mass {what}"})
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(label)
    coupled = _COUPLED[name]
    clabel, cconv = _STEP_UNITS[coupled]
    for model, style in (("rigid_body", RB), ("point_mass", PM)):
        res = r[model]
        ax2.plot(res.time, cconv(getattr(res.path, coupled)), **style)
    ax2.set_xlabel("time t (s)")
    ax2.set_ylabel(clabel)
    ax2.set_title("cross-coupling", fontsize=9)
    return [_save(plt, fig, out / f"fig{_FIG[name]:02d}_{name}_step.png", f"Fig. {_FIG[name]}: {title}", caption)]


_MANEUVER_FIGS = {
    "maneuver_1": (11, ("xy", "h", "alpha", "beta", "phi", "thrust")),
    "maneuver_2": (17, ("xy", "h", "alpha", "beta", "phi", "thrust")),
    "maneuver_3": (23, ("xy", "h", "psi", "alpha", "beta", "phi", "thrust")),
}
_SERIES = {
    "h": ("altitude h (m)", lambda p: p.h, "altitude_hold", lambda s: s.altitude),
    "psi": ("azimuth (course) psi (deg)", lambda p: np.degrees(p.psi), "heading_hold", lambda s: np.degrees(s.heading)),
    "alpha": ("angle of attack alpha (deg)", lambda p: np.degrees(p.alpha), None, None),
    "beta": ("sideslip beta (deg)", lambda p: np.degrees(p.beta), None, None),
    "phi": ("bank angle phi (deg)", lambda p: np.degrees(p.phi), None, None),
    "thrust": ("thrust T (kN)", lambda p: p.thrust / 1e3, None, None),
    "beta_eff": ("sideslip against the air beta_eff (deg)", lambda p: np.degrees(p.beta_eff), None, None),
}
_COMMANDS = {"alpha": lambda c: np.degrees(c.alpha), "beta": lambda c: np.degrees(c.beta), "phi": lambda c: np.degrees(c.phi),
             "thrust": lambda c: c.thrust / 1e3}  # fmt: skip


def _xy(ax, r):
    for model, style in (("rigid_body", RB), ("point_mass", PM)):
        p = r[model].path
        ax.plot(p.y, p.x, **style)
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    ax.set_aspect("equal", adjustable="datalim")


def _distance(ax, r):
    """The distance between the two models' paths against time (m): what a plan view of a track
    kilometres long cannot show."""
    a, b = r["rigid_body"], r["point_mass"]
    n = min(len(a.time), len(b.time))
    pa, pb = a.path, b.path
    ax.plot(a.time[:n], np.hypot(pa.x[:n] - pb.x[:n], pa.y[:n] - pb.y[:n]), color="tab:purple", lw=1.4, label="horizontal")
    ax.plot(a.time[:n], np.abs(pa.h[:n] - pb.h[:n]), color="tab:green", lw=1.2, ls="--", label="vertical")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("distance between the models (m)")


def _body_heading(path) -> np.ndarray:
    """The body's heading (deg, the 3-2-1 yaw) of a FlightPath of either model."""
    from jaxflight.frames import body_euler_angles

    return np.degrees(np.asarray(body_euler_angles(path.psi, path.gamma, path.phi, path.alpha, path.beta)[2]))


def maneuver(out: Path, name: str, r: dict, title: str, caption: str) -> list[str]:
    first, panels = _MANEUVER_FIGS[name]
    files = []
    for k, panel in enumerate(panels):
        number = first + k
        if panel == "xy":
            plt, fig, (ax, ax_d) = _figure(1, 2, (11.5, 5.0))
            _xy(ax, r)
            _distance(ax_d, r)
            what = "trajectories in the x-y plane, and the distance between them"
        else:
            plt, fig, (ax,) = _figure()
            label, get, hold, cmd = _SERIES[panel]
            for model, style in (("rigid_body", RB), ("point_mass", PM)):
                res = r[model]
                ax.plot(res.time, get(res.path), **style)
            sched = r["schedule"]
            if hold is not None and np.any(getattr(sched, hold) > 0):
                n = len(cmd(sched))
                ax.plot(r["point_mass"].time[:n], cmd(sched), **CMD)
            elif panel in _COMMANDS:
                res = r["point_mass"]
                ax.plot(res.time, _COMMANDS[panel](res.commands), **{**CMD, "label": "command (point-mass run)"})
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(label)
            what = label.split(" (")[0] + " histories"
        files.append(_save(plt, fig, out / f"fig{number:02d}_{name}_{panel}.png", f"Fig. {number}: {what} ({title})", caption))
    return files


def approaches(out: Path, results: dict, caption: str) -> list[str]:
    """Figs. 30-33 for the crab and wing-low approaches (whichever were run)."""
    names = [n for n in ("crab", "wing_low") if n in results]
    files = []
    # the tracks lie within metres of the centreline over kilometres: the lateral offset against the
    # distance flown, on axes of their own (an equal-aspect plan view shows two straight lines), and
    # the nose's heading, which tells a crab (into the wind) from a wing-low approach (along the runway)
    plt, fig, axes = _figure(2, len(names), (5.8 * len(names), 7.5))
    for k, n in enumerate(names):
        ax, ax_h = axes[k], axes[len(names) + k]
        for model, style in (("rigid_body", RB), ("point_mass", PM)):
            res = results[n][model]
            ax.plot(res.path.x / 1e3, res.path.y, **style)
            ax_h.plot(res.time, _body_heading(res.path), **style)
        ax.axhline(0.0, color="0.6", lw=0.8, label="runway centreline")
        ax.set_xlabel("distance north x (km)")
        ax.set_ylabel("lateral offset east y (m)")
        ax.set_title(f"{n.replace('_', '-')}: ground track", fontsize=10)
        ax_h.set_xlabel("time t (s)")
        ax_h.set_ylabel("heading of the nose (deg)")
        ax_h.set_title(f"{n.replace('_', '-')}: where the nose points", fontsize=10)
    files.append(_save(plt, fig, out / "fig30_31_approach_tracks.png", "Figs. 30-31: crosswind approaches, ground tracks and headings", caption))
    styles = {"crab": ("tab:blue", "tab:cyan"), "wing_low": ("tab:red", "tab:orange")}

    def series(ax, get, ylabel):
        for n in names:
            for model, ls in (("rigid_body", "-"), ("point_mass", "--")):
                res = results[n][model]
                ax.plot(res.time, get(res.path), color=styles[n][model == "point_mass"], ls=ls,
                        label=f"{n.replace('_', '-')}, {model.replace('_', ' ')}")  # fmt: skip
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(ylabel)

    plt, fig, (ax,) = _figure()
    series(ax, _SERIES["phi"][1], _SERIES["phi"][0])
    files.append(_save(plt, fig, out / "fig32_approach_phi.png", "Fig. 32: bank angles in the crosswind approaches", caption))
    plt, fig, (ax1, ax2) = _figure(1, 2, (11.0, 4.2))
    series(ax1, _SERIES["beta_eff"][1], _SERIES["beta_eff"][0])
    series(ax2, _SERIES["beta"][1], "sideslip against the ground track beta (deg)")
    files.append(_save(plt, fig, out / "fig33_approach_beta_eff.png", "Fig. 33: sideslip angles in the crosswind approaches", caption))
    return files
