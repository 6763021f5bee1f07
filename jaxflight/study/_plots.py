"""Figures of the study: one PNG per paper figure, both models overlaid, SI
quantities shown in the units a reader expects (deg, m, m/s, kN)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

RB = dict(color="tab:blue", lw=1.6, label="rigid body (F-16, 6-DOF)")
PM = dict(color="tab:orange", lw=1.4, ls="--", label="point-mass model")
CMD = dict(color="0.35", lw=1.0, ls=":", label="command")
LAG = dict(color="tab:green", lw=1.0, ls="-.", label="point-mass lag (tau)")


def _figure(nrows=1, ncols=1, size=(7.0, 4.2)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    return plt, fig, axes.ravel()


def _save(plt, fig, path: Path, title: str) -> str:
    fig.suptitle(title, fontsize=11)
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def engine(out: Path, r: dict) -> list[str]:
    plt, fig, (ax,) = _figure()
    ax.plot(r["time"], r["power_command"], **{**CMD, "label": "power command P1 (%)"})
    ax.plot(r["time"], r["power"], color="tab:blue", lw=1.6, label="power state P3 (%)")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("power (%)")
    ax2 = ax.twinx()
    ax2.plot(r["time"], r["thrust"] / 1e3, color="tab:red", lw=1.0, label="thrust (kN)")
    ax2.set_ylabel("thrust T (kN)", color="tab:red")
    return [_save(plt, fig, out / "fig02_engine_step.png", f"Fig. 2: F100 engine step response (3000 m, Mach {r['mach']:.2f})")]


_STEP_UNITS = {"alpha": ("alpha (deg)", np.degrees), "phi": ("bank angle phi (deg)", np.degrees),
               "beta": ("sideslip beta (deg)", np.degrees), "V": ("speed V (m/s)", lambda a: a),
               "thrust": ("thrust T (kN)", lambda a: a / 1e3)}  # fmt: skip
_COUPLED = {"alpha": "V", "phi": "beta", "beta": "phi", "speed": "alpha", "thrust": "V"}
_FIG = {"alpha": 6, "phi": 7, "beta": 8, "speed": 9, "thrust": 10}


def step(out: Path, name: str, r: dict, field: str, target: float, tau, t_step: float, title: str) -> list[str]:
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
    return [_save(plt, fig, out / f"fig{_FIG[name]:02d}_{name}_step.png", f"Fig. {_FIG[name]}: {title}")]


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


def maneuver(out: Path, name: str, r: dict, title: str) -> list[str]:
    first, panels = _MANEUVER_FIGS[name]
    files = []
    for k, panel in enumerate(panels):
        number = first + k
        plt, fig, (ax,) = _figure(size=(7.0, 4.2) if panel != "xy" else (7.0, 5.5))
        if panel == "xy":
            _xy(ax, r)
            what = "trajectories in the x-y plane"
        else:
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
        files.append(_save(plt, fig, out / f"fig{number:02d}_{name}_{panel}.png", f"Fig. {number}: {what} ({title})"))
    return files


def approaches(out: Path, results: dict) -> list[str]:
    """Figs. 30-33 for the crab and wing-low approaches (whichever were run)."""
    names = [n for n in ("crab", "wing_low") if n in results]
    files = []
    plt, fig, axes = _figure(1, len(names), (5.5 * len(names), 5.5))
    for ax, n in zip(axes, names):
        _xy(ax, results[n])
        ax.axvline(0.0, color="0.6", lw=0.8, label="runway centreline")
        # body heading ticks along the rigid body's path
        p, x = results[n]["rigid_body"].path, results[n]["rigid_body"].trajectory.state.aircraft
        idx = np.linspace(0, len(p.x) - 1, 12).astype(int)
        ax.quiver(p.y[idx], p.x[idx], np.sin(x.psi[idx]), np.cos(x.psi[idx]), angles="xy", scale=25, width=0.004,
                  color="tab:blue", label="rigid body's nose (heading)")  # fmt: skip
        ax.set_title(n.replace("_", "-"), fontsize=10)
    files.append(_save(plt, fig, out / "fig30_31_approach_tracks.png", "Figs. 30-31: crosswind approaches, ground tracks"))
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
    files.append(_save(plt, fig, out / "fig32_approach_phi.png", "Fig. 32: bank angles in the crosswind approaches"))
    plt, fig, (ax1, ax2) = _figure(1, 2, (11.0, 4.2))
    series(ax1, _SERIES["beta_eff"][1], _SERIES["beta_eff"][0])
    series(ax2, _SERIES["beta"][1], "sideslip against the ground track beta (deg)")
    files.append(_save(plt, fig, out / "fig33_approach_beta_eff.png", "Fig. 33: sideslip angles in the crosswind approaches"))
    return files
