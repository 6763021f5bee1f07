"""``jaxflight calibrate``: the calibration command, its report and ``report.json``.

Degrees appear only in the report's tables, for reading; everything else is SI.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

PAPER_CONDITION = (3000.0, 200.0)


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"give numbers separated by commas, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"give finite numbers separated by commas, got {text!r}")
    return values


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative whole number, got {text}")
    return value


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``calibrate`` on the ``jaxflight`` sub-command parsers."""
    p = subparsers.add_parser("calibrate", help="fit the point-mass tables and time constants to rigid-body rollouts (jax.grad, optax)")
    p.add_argument("--altitude", type=_floats, default=[3000.0], help="altitude(s), m, comma-separated for a grid (default 3000)")
    p.add_argument("--airspeed", type=_floats, default=[200.0], help="airspeed(s), m/s, comma-separated for a grid (default 200)")
    p.add_argument("--iterations", type=_count, nargs=2, default=[60, 140], metavar=("STAGE1", "STAGE2"),
                   help="Adam steps of stage 1 (coordinated turns) and stage 2 (full tables); default 60 140")  # fmt: skip
    p.add_argument("--out", default="point_mass_calibration.json", help="calibration file to write (default ./point_mass_calibration.json)")
    p.add_argument("--report", default=None, help="report folder (default: next to --out, named <out>-report)")
    p.add_argument("--checkpoint", default=None, help="checkpoint file prefix (default <out>.checkpoint); reruns resume from it")
    p.add_argument("--checkpoint-every", type=_count, default=10, help="Adam steps between checkpoints (default 10)")
    p.add_argument("--duration", type=float, default=20.0, help="length of each training rollout, s (default 20)")
    p.add_argument("--window", type=float, default=2.5, help="length of a shooting window, s (default 2.5)")
    p.add_argument("--window-stride", type=float, default=None,
                   help="time between the starts of consecutive windows, s (default: the window's length, no overlap)")
    p.add_argument("--bank-response", choices=("second", "first"), default="second",
                   help="point-mass bank response to fit: 'second' (the bank rate lags by a fitted tau_phi_rate; default) "
                        "or 'first' (the paper's first-order lag, Eq. 35)")  # fmt: skip
    p.add_argument("--no-validation", action="store_true",
                   help="skip the held-out maneuvers 1-3 (about a minute) and, for a grid, the fidelity map (about 2 minutes)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from tqdm import tqdm

    from jaxflight import __version__
    from jaxflight.calibrate import _fit
    from jaxflight.calibrate._calibrate import calibrate_condition, check_checkpoint
    from jaxflight.point_mass import condition_record, save_calibration

    out = Path(args.out)
    if not out.parent.is_dir():
        print(f"jaxflight calibrate: the folder of {out} does not exist", file=sys.stderr)
        return 2
    report = Path(args.report) if args.report else out.with_name(out.stem + "-report")
    options = _fit.FitOptions(window=args.window, stride=args.window_stride, iterations=tuple(args.iterations),
                              bank_response=args.bank_response).check()  # fmt: skip
    conditions, results = [], []
    say = (lambda m: None) if args.quiet else (lambda m: tqdm.write(f"jaxflight calibrate: {m}", file=sys.stderr))
    bad = _outside_envelope(args.altitude, args.airspeed)
    if bad:
        print(f"jaxflight calibrate: {bad}; nothing was flown", file=sys.stderr)
        return 2
    checkpoints = {(h, v): Path(f"{args.checkpoint or f'{out}.checkpoint'}-{h:g}m-{v:g}mps.npz") for h in args.altitude for v in args.airspeed}
    for (h, v), ck in checkpoints.items():  # every condition's checkpoint, before any condition is flown
        check_checkpoint(h, v, options, ck, duration=args.duration)
    for h in args.altitude:
        for v in args.airspeed:
            ck = checkpoints[(h, v)]
            bar = tqdm(total=sum(options.iterations), desc=f"calibrating {h:g} m {v:g} m/s", unit="step", disable=args.quiet,
                       postfix="flying the rigid body, then compiling the fit")  # fmt: skip
            timed = []

            def progress(i, n, loss, bar=bar, timed=timed):
                if not timed:  # the first step held the rollouts and the compilation: rate and ETA count from here
                    timed.append(i)
                    bar.reset(total=n)
                    bar.initial = i
                bar.n = i
                # the stage's objective (its windows' fit, smoothness, ridge), as loss.png draws it
                bar.set_postfix_str(f"stage {1 if i <= options.iterations[0] else 2} objective {loss:.5f}")
                bar.refresh()

            cal = calibrate_condition(h, v, options, checkpoint=ck, checkpoint_every=max(1, args.checkpoint_every),
                                      duration=args.duration, progress=progress, note=say)  # fmt: skip
            # the number the summary, report.md and loss.png give: every window's fit, after the last step
            bar.set_postfix_str(f"trajectory-fit loss {cal.loss['calibrated']['fit']:.5f}")
            bar.close()
            provenance = {"condition": {"altitude_m": h, "airspeed_m_s": v}, "data_set": cal.data,
                          "loss": {"initial": cal.loss["initial"]["fit"], "calibrated": cal.loss["calibrated"]["fit"]},
                          "rms_residuals": {k: cal.loss[k]["rms"] for k in ("initial", "calibrated")},
                          "iterations": list(options.iterations), "jaxflight_version": __version__, "seconds": cal.seconds}  # fmt: skip
            conditions.append(condition_record(cal.params, h, v, provenance))
            results.append(cal)
    save_calibration(out, conditions)
    say(f"wrote {out}")
    validation = None
    paper = next((c for c in results if (c.altitude, c.airspeed) == PAPER_CONDITION), None)
    if paper is not None and not args.no_validation:
        say("held-out maneuvers 1-3 with Table 1, the wind-tunnel guess and the calibration")
        validation = validate_all(paper)
    fidelity = None
    if len(args.altitude) >= 2 and len(args.airspeed) >= 2 and not args.no_validation:
        say(f"the fidelity map of the grid ({report / 'fidelity'}; resumes if killed)")
        fidelity = fidelity_of(out, report / "fidelity", quiet=args.quiet)
    write_report(report, results, validation, out, fidelity)
    say(f"wrote {report / 'report.md'} and {report / 'report.json'}")
    for ck in checkpoints.values():  # done: a rerun starts afresh instead of resuming a finished run
        ck.unlink(missing_ok=True)
    if not args.quiet:
        for c in results:
            print(f"{c.altitude:g} m, {c.airspeed:g} m/s: trajectory-fit loss {c.loss['initial']['fit']:.5f} -> {c.loss['calibrated']['fit']:.5f} "
                  f"in {c.seconds:.0f} s; tau alpha, beta, phi = {float(c.params.tau_alpha):.3f}, {float(c.params.tau_beta):.3f}, "
                  f"{float(c.params.tau_phi):.3f} s" + ("" if c.params.tau_phi_rate is None else
                                                        f", bank-rate lag {float(c.params.tau_phi_rate):.3f} s"))  # fmt: skip
    print(f"Load with jaxflight.point_mass.load_params({str(out)!r}).")
    return 0


def add_fidelity_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``fidelity`` (the fidelity map of an existing calibration) on the sub-command parsers."""
    p = subparsers.add_parser("fidelity", help="the fidelity map: maneuvers 1-3 and the approaches flown by both models over a "
                                               "calibration's altitude x airspeed grid (about 2 minutes)")  # fmt: skip
    p.add_argument("calibration", nargs="?", default=None,
                   help="calibration file of a grid (jaxflight calibrate --out), flown as params that follow the flight; "
                        "default the shipped calibration")  # fmt: skip
    p.add_argument("--tables", choices=("scheduled", "calibrated", "paper"), default="scheduled",
                   help="without a file: the shipped calibration followed along the flight (default), read at each "
                        "condition and held, or the paper's Table 1")  # fmt: skip
    p.add_argument("--out", default="fidelity-map", help="output folder (default ./fidelity-map); a rerun resumes in it")
    p.add_argument("--dt", type=float, default=0.01, help="RK4 step, s (default 0.01)")
    p.add_argument("--fresh", action="store_true", help="discard the folder's earlier flights instead of resuming")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run_fidelity)
    return p


def fidelity_of(calibration: Path | None, folder: Path, *, tables: str = "scheduled", dt: float = 0.01, fresh: bool = False,
                quiet: bool = False) -> dict:  # fmt: skip
    """The fidelity map (:func:`jaxflight.study.fidelity_map`) of a calibration file's grid (or, with
    None, of the shipped ``tables``) into ``folder``, with a progress bar."""
    import hashlib

    import jax.numpy as jnp
    from tqdm import tqdm

    from jaxflight import point_mass as pm
    from jaxflight.study import fidelity_map

    params, source = None, None
    if calibration is not None:
        params = pm.load_schedule(calibration, jnp.float64)
        source = hashlib.sha256(Path(calibration).read_bytes()).hexdigest()
    bar = tqdm(desc="fidelity map", unit="condition", disable=quiet, postfix="compiling both closed loops (a first run only)")

    def progress(done, total, name):
        bar.total = total
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()

    try:
        return fidelity_map(folder, params=params, tables=tables if calibration is None else f"scheduled ({Path(calibration).name})",
                            source=source, dt=dt, fresh=fresh, progress=progress)  # fmt: skip
    finally:
        bar.close()


def run_fidelity(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxflight.study import check_dt
    from jaxflight.study import fidelity_summary_lines

    check_dt(args.dt)
    if args.calibration is not None and not Path(args.calibration).is_file():
        print(f"jaxflight fidelity: {args.calibration} is not a file", file=sys.stderr)
        return 2
    out = Path(args.out)
    if not out.parent.is_dir():
        print(f"jaxflight fidelity: the folder of {out} does not exist", file=sys.stderr)
        return 2
    doc = fidelity_of(None if args.calibration is None else Path(args.calibration), out, tables=args.tables, dt=args.dt,
                      fresh=args.fresh, quiet=args.quiet)  # fmt: skip
    for line in fidelity_summary_lines(doc):
        print(line)
    print(f"Wrote {out / 'fidelity.md'}, fidelity.json and the figures.")
    return 0


def _outside_envelope(altitudes, airspeeds) -> str | None:
    """Why a condition of the grid cannot be calibrated (outside the rigid body's envelope), or None."""
    from jaxflight import atmosphere, envelope, f16

    params = f16.default_params()
    top = envelope.ceiling(params.engine, params.atmosphere)
    for h in altitudes:
        if not 0.0 <= h <= top:
            return f"--altitude {h:g} m is outside the envelope: it must be within [0, {top:g}] m"
    for v in airspeeds:
        if v < envelope.MIN_AIRSPEED:
            return f"--airspeed {v:g} m/s is below the envelope's {envelope.MIN_AIRSPEED:g} m/s"
        for h in altitudes:
            mach = v / float(atmosphere.evaluate(params.atmosphere, h).speed_of_sound)
            if mach > envelope.max_mach(params.engine):
                return f"--airspeed {v:g} m/s is Mach {mach:.2f} at {h:g} m, beyond the thrust tables' Mach {envelope.max_mach(params.engine):g}"
    return None


def validate_all(cal) -> dict:
    """Maneuvers 1-3 with the paper's Table 1, the wind-tunnel guess and the calibrated params."""
    import jax.numpy as jnp

    from jaxflight import point_mass as pm
    from jaxflight.calibrate._validate import validate

    return {"table1": validate(pm.default_params(jnp.float64)), "initial": validate(cal.initial), "calibrated": validate(cal.params)}


def _taus(params) -> dict[str, float]:
    """The time constants (s): alpha, beta, phi, and phi_rate where the bank response is second order."""
    taus = {k: float(getattr(params, f"tau_{k}")) for k in ("alpha", "beta", "phi")}
    if params.tau_phi_rate is not None:
        taus["phi_rate"] = float(params.tau_phi_rate)
    return taus


def _markdown_table(values, alpha_deg, beta_deg, fmt="{:+.4f}") -> list[str]:
    lines = ["| alpha \\ beta (deg) | " + " | ".join(f"{b:g}" for b in beta_deg) + " |", "|---" * (len(beta_deg) + 1) + "|"]
    for a, row in zip(alpha_deg, values):
        lines.append(f"| {a:g} | " + " | ".join(fmt.format(x) for x in row) + " |")
    return lines


def loss_figure(results: list):
    """The loss history of each condition: each stage's objective (the fit of that stage's windows,
    plus smoothness and ridge) as a curve of its own, and the trajectory-fit loss over every
    window (the number the summary and ``report.md`` give) before and after, as markers."""
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.4))
    ax = fig.subplots()
    for k, c in enumerate(results):
        color = f"C{k % 10}"
        steps = np.arange(len(c.history))
        for stage, ls in ((1, "-"), (2, "--")):
            at = c.history[:, 0] == stage
            if at.any():
                ax.semilogy(steps[at], c.history[at, 1], color=color, ls=ls,
                            label=f"{c.altitude:g} m, {c.airspeed:g} m/s: stage {stage} objective")  # fmt: skip
        ax.semilogy([0, len(c.history)], [c.loss["initial"]["fit"], c.loss["calibrated"]["fit"]], ls="none", marker="o",
                    color=color, mfc="white", label=f"{c.altitude:g} m, {c.airspeed:g} m/s: trajectory fit, every window")  # fmt: skip
    if results:
        first = int(np.sum(results[0].history[:, 0] == 1))
        ax.axvline(first, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("Adam step (stage 1: coordinated windows, beta = 0 column, time constants; stage 2: every window, full tables)")
    ax.xaxis.label.set_fontsize(8)
    ax.set_ylabel("loss")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_report(folder: Path, results: list, validation: dict | None, calibration_file: Path, fidelity: dict | None = None) -> None:
    """``report.md`` (loss history figure, fitted tables beside Table 1, time constants, the held-out
    maneuvers and, for a grid, the fidelity map's summary) and ``report.json``."""
    import jax.numpy as jnp
    import numpy as np

    from jaxflight import point_mass as pm
    from jaxflight._atomic import write_figure, write_text
    from jaxflight.study import PAPER_MAX_HORIZONTAL_M

    paper_tau = pm.paper_time_constants()

    folder.mkdir(parents=True, exist_ok=True)
    table1 = pm.default_params(jnp.float64, tables="wind")  # Table 1 at its nodes, beside the fitted C_L, C_D, C_C
    alpha_deg = np.degrees(table1.cl.row_axis.breakpoints)
    beta_deg = np.degrees(table1.cl.col_axis.breakpoints)
    write_figure(folder / "loss.png", loss_figure(results), dpi=100)
    md = ["# Point-mass calibration", "", f"Calibration file: `{calibration_file}`.", "", "![loss history](loss.png)", ""]
    doc: dict = {"calibration_file": str(calibration_file), "conditions": []}
    for c in results:
        md += [f"## {c.altitude:g} m, {c.airspeed:g} m/s", "",
               f"Trajectory-fit loss over {c.data['windows']} windows of {c.data['window_s']:g} s"
               + (f", one starting every {c.data['window_stride_s']:g} s" if c.data.get("window_stride_s", c.data["window_s"]) != c.data["window_s"] else "")
               + " "
               f"({len(c.data['members'])} rigid-body rollouts of {c.data['duration_s']:g} s): "
               f"{c.loss['initial']['fit']:.5f} (wind-tunnel guess) -> {c.loss['calibrated']['fit']:.5f} (the markers of "
               f"loss.png; its curves are each stage's objective, which adds smoothness and ridge and, in stage 1, counts "
               f"the coordinated windows only); {len(c.history)} Adam steps, {c.seconds:.0f} s.", "",
               "| channel | RMS residual, initial | calibrated |", "|---|---|---|"]  # fmt: skip
        for k, unit in (("V", "m/s"), ("gamma", "rad"), ("psi", "rad"), ("x", "m"), ("y", "m"), ("h", "m")):
            md.append(f"| {k} ({unit}) | {c.loss['initial']['rms'][k]:.4g} | {c.loss['calibrated']['rms'][k]:.4g} |")
        taus = _taus(c.params)
        md += ["", "| time constant | paper | rigid-body step response (initial) | calibrated | calibrated - paper |", "|---|---|---|---|---|"]
        for k in ("alpha", "beta", "phi"):
            md.append(f"| tau_{k} (s) | {paper_tau[k]:.3f} | {c.step_taus[k]:.3f} | {taus[k]:.3f} | {taus[k] - paper_tau[k]:+.3f} |")
        if "phi_rate" in taus:
            md.append(f"| tau_phi_rate (s) | - (first-order) | {c.step_taus['phi_rate']:.3f} | {taus['phi_rate']:.3f} | |")
            md += ["", "Bank response (beyond the paper's first-order lag, Eq. 35): phi' = phi_rate, phi_rate' = "
                   "((phi_c - phi) / tau_phi - phi_rate) / tau_phi_rate, fitted with the tables; the rigid body's bank step "
                   "is fitted by it (initial guess) with tau_phi and tau_phi_rate together."]  # fmt: skip
        cl_q = None if c.params.cl_q is None else float(c.params.cl_q)
        rb_cl_q = None
        if cl_q is not None:
            from jaxflight.calibrate._data import rigid_body_cl_q

            rb_cl_q = rigid_body_cl_q(c.altitude, c.airspeed)
            md += ["", f"Pitch-rate lift derivative cl_q (beyond the paper, which has none; lift per unit chord q / (2 V_a)): "
                   f"initial guess {float(c.initial.cl_q):.2f} (static coefficients have no rates), calibrated {cl_q:.2f}; "
                   f"the rigid body's own, from its damping and elevator derivatives (CL_q with the elevator that "
                   f"balances its pitch damping), {rb_cl_q:.2f}."]  # fmt: skip
        for name, label in (("cl", "C_L"), ("cd", "C_D"), ("cc", "C_C")):
            cal_v = np.asarray(getattr(c.params, name).values)
            ref = np.asarray(getattr(table1, name).values)
            ini = np.asarray(getattr(c.initial, name).values)
            md += ["", f"### {label}: calibrated", ""] + _markdown_table(cal_v, alpha_deg, beta_deg)
            md += ["", f"### {label}: calibrated minus the paper's Table 1 (converted by Eqs. 36-38)", ""]
            md += _markdown_table(cal_v - ref, alpha_deg, beta_deg)
            i, j = np.unravel_index(np.argmax(np.abs(cal_v - ref)), ref.shape)
            md += ["", f"Largest |calibrated - Table 1|: {abs(cal_v - ref)[i, j]:.4f} at alpha {alpha_deg[i]:g} deg, beta "
                   f"{beta_deg[j]:g} deg; largest |calibrated - wind-tunnel guess|: {np.max(np.abs(cal_v - ini)):.4f}."]  # fmt: skip
        md += ["", "Why the tables differ from Table 1 where they do: (1) Table 1's side force is far from odd in beta "
               "(C_Y(alpha=0) = +0.160 at beta = -5 deg against -0.058 at +5 deg), while the F-16's, and so the wind-tunnel "
               "guess and the fit, are nearly linear and odd; (2) the wind-tunnel guess holds the elevator at its trim "
               "deflection, whereas the rigid body re-trims the elevator at every alpha (C_Z depends on it), and the fit "
               "moves C_L and C_D towards the trimmed values where the training data reach (about -1 to 7 deg of alpha, "
               "|beta| up to 7.5 deg); (3) outside that range the values stay near the wind-tunnel guess (ridge and "
               "smoothness), which is not Table 1. The time constants are equivalent lags of the rigid body's closed "
               "inner loops, which are not first-order: the fitted tau_beta and tau_phi also absorb the overshoot and the "
               "beta-phi coupling of the rigid body's responses, so they need not equal its 63 % step times."]  # fmt: skip
        doc["conditions"].append({"altitude_m": c.altitude, "airspeed_m_s": c.airspeed, "loss": {k: c.loss[k]["fit"] for k in c.loss},
                                  "tau_s": taus, "step_response_tau_s": c.step_taus, "cl_q": cl_q,
                                  "cl_q_initial": None if c.initial.cl_q is None else float(c.initial.cl_q),
                                  "cl_q_rigid_body": rb_cl_q,
                                  "seconds": c.seconds})  # fmt: skip
    paper = next((c for c in results if (c.altitude, c.airspeed) == PAPER_CONDITION), None)
    if paper is not None:
        doc["tau_s"] = _taus(paper.params)
    if validation is not None:
        md += ["", "## Held-out maneuvers (never used in the fit)", "",
               "Horizontal distance between the rigid body and the point-mass model (m), maneuvers flown as in `jaxflight reproduce`.", "",
               "| maneuver | Table 1 RMS / max | wind-tunnel guess RMS / max | calibrated RMS / max | calibrated / guess (RMS) | paper's max |",
               "|---|---|---|---|---|---|"]  # fmt: skip
        doc["validation"] = {}
        for name, m in validation["calibrated"].items():
            t1, ini = validation["table1"][name], validation["initial"][name]
            pick = lambda d: {k: d[k] for k in ("rms_horizontal_distance_m", "max_horizontal_distance_m")}  # noqa: E731
            doc["validation"][name] = {"table1": pick(t1), "initial": pick(ini), "calibrated": pick(m)}
            ratio = m["rms_horizontal_distance_m"] / ini["rms_horizontal_distance_m"]
            md.append(f"| {name} | {t1['rms_horizontal_distance_m']:.1f} / {t1['max_horizontal_distance_m']:.1f} | "
                      f"{ini['rms_horizontal_distance_m']:.1f} / {ini['max_horizontal_distance_m']:.1f} | "
                      f"{m['rms_horizontal_distance_m']:.1f} / {m['max_horizontal_distance_m']:.1f} | {ratio:.2f} | "
                      f"{PAPER_MAX_HORIZONTAL_M[name]:g} |")  # fmt: skip
    if fidelity is not None:
        from jaxflight.study import fidelity_summary_lines

        md += ["", "## Fidelity map of the grid", "", "Maneuvers 1-3 at every node and every cell's centre, the approaches from "
               "low altitude, flown with the calibration as params that follow the flight: `fidelity/fidelity.md` has every "
               "flight and the figures.", ""] + [f"- {line}" for line in fidelity_summary_lines(fidelity)]  # fmt: skip
        doc["fidelity"] = {"summary": fidelity["summary"], "folder": "fidelity"}
    write_text(folder / "report.md", "\n".join(md) + "\n")
    write_text(folder / "report.json", json.dumps(doc, indent=1))
