"""JSBSim F-16 step-rate peer benchmark (single core, no jaxflight import).

What is measured: wall-clock rate of a plain Python loop of ``fdm.run()``
calls on JSBSim's stock ``f16`` model (aircraft data shipped in the jsbsim
pip package), after load, initial conditions, engine start and a full trim.
One ``fdm.run()`` advances the model by one step of dt = 1/rate_hz seconds;
the figure reported is simulated steps per wall-clock second, on the single
core the Python process runs on.

Units at the interface are SI: altitude in metres above sea level, true
airspeed in m/s, durations in seconds, rates in Hz / steps per second.
They are converted to JSBSim's feet and knots internally.
"""

import json
import statistics
import time

M_TO_FT = 1.0 / 0.3048
MPS_TO_KTS = 3600.0 / 1852.0


def measure_jsbsim_f16(altitude_m=3000.0, airspeed_mps=200.0, duration_s=65.0,
                       rate_hz=120.0, repeats=3):
    """Time ``duration_s * rate_hz`` JSBSim F-16 steps, ``repeats`` times.

    Returns a dict with best/median steps per second, trim status, JSBSim
    version, final altitude (m) and true airspeed (m/s) after the last
    repetition, and the setup (load + IC + trim) time in seconds.
    """
    try:
        import jsbsim
    except ImportError as exc:
        raise RuntimeError("jsbsim is not installed: pip install jsbsim") from exc

    t0 = time.perf_counter()
    jsbsim.FGJSBBase().debug_lvl = 0  # global level: also hides the start-up banner
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.disable_output()
    if not fdm.load_model("f16"):
        raise RuntimeError("JSBSim could not load model 'f16'")
    fdm.set_dt(1.0 / rate_hz)
    fdm["ic/h-sl-ft"] = altitude_m * M_TO_FT
    fdm["ic/vt-kts"] = airspeed_mps * MPS_TO_KTS
    fdm["ic/gamma-deg"] = 0.0
    if not fdm.run_ic():
        raise RuntimeError("JSBSim run_ic() failed")
    fdm["propulsion/set-running"] = -1
    trim_ok, trim_error = True, None
    try:
        fdm["simulation/do_simple_trim"] = 1  # full trim
    except Exception as exc:  # jsbsim.TrimFailureError on failure
        trim_ok, trim_error = False, f"{type(exc).__name__}: {exc}"
    setup_s = time.perf_counter() - t0

    n_steps = int(round(duration_s * rate_hz))
    rates = []
    for _ in range(repeats):
        run = fdm.run
        start = time.perf_counter()
        for _ in range(n_steps):
            run()
        rates.append(n_steps / (time.perf_counter() - start))

    return {
        "model": "f16",
        "jsbsim_version": jsbsim.__version__,
        "dt_s": 1.0 / rate_hz,
        "steps_per_repeat": n_steps,
        "repeats": repeats,
        "steps_per_s_best": max(rates),
        "steps_per_s_median": statistics.median(rates),
        "steps_per_s_all": rates,
        "trim_ok": trim_ok,
        "trim_error": trim_error,
        "setup_s": setup_s,
        "initial_altitude_m": altitude_m,
        "initial_airspeed_mps": airspeed_mps,
        "final_altitude_m": fdm["position/h-sl-ft"] * 0.3048,
        "final_airspeed_mps": fdm["velocities/vt-fps"] * 0.3048,
        "sim_time_s": fdm.get_sim_time(),
    }


if __name__ == "__main__":
    print(json.dumps(measure_jsbsim_f16(), indent=2))
