"""Bryson's minimum time to climb solved by CasADi + IPOPT: an independent cross-check.

The problem of ``jaxflight/data/bryson_min_time_climb.json`` (Bryson's F-4
interceptor with the dymos example's aerodynamic fits and thrust table),
written here from the file's equations with CasADi; nothing of
``jaxflight``'s model is imported (the data file is read directly), so the
optimum is a check on :mod:`jaxflight.bryson` and :mod:`jaxflight.optimize`,
not a copy of them. Benchmark-only: ``pip install casadi`` (or
``pip install ".[bench]"``).

Transcription: Hermite-Simpson direct collocation in separated form. Over N
equal intervals of the free final time t_f, the decision variables are the
states ``x = (r, h, v, gamma, m)`` and the control ``alpha`` at the N + 1 nodes
and at the N interval midpoints; the constraints per interval are

    x_mid = (x_k + x_k+1) / 2 + dt / 8 (f_k - f_k+1)
    x_k+1 - x_k = dt / 6 (f_k + 4 f_mid + f_k+1),          dt = t_f / N.

Bounds: alpha in [-8, 8] deg (nodes and midpoints), h in [100 m, 20 km] and
Mach in [0.1, 1.8] at the nodes; initial state from the file; final h = 20 km,
Mach 1, gamma 0; minimise t_f. Variables and defects are scaled to O(1).
Every solve starts cold from the same straight-line guess (no mesh
continuation), with IPOPT's defaults (MUMPS, exact Hessian, tol 1e-8).

The model, from the file:

* ISA 1976 at the geopotential altitude H = r0 h / (r0 + h), r0 = 6,356,766 m:
  T = 288.15 - 0.0065 H K to H = 11 km, 216.65 K above; p from the
  hydrostatic law; R = 8.31432 / 0.0289644, g0 = 9.80665, a = sqrt(1.4 R T).
* thrust: the lbf table over (geometric altitude in ft x 0.3048, Mach),
  interpolated by a tensor-product natural cubic spline (second derivative
  zero at each axis's end knots; the end cubics continue outside). Written
  here as casadi expressions (casadi's ``interpolant('bspline')`` is not a
  natural spline): the 1-D natural-spline second-derivative matrices are
  precomputed with NumPy and turned into the truncated-power basis
  ``1, t, t^2, t^3, max(t - t_i, 0)^3``, so that T = b_h(h)' C b_M(M) with a
  12 x 12 matrix C and no branches (a per-cell ``if_else`` form gave the same
  optimum with 3.5 times the expression, 3 times the set-up and 2.3 times
  the solve time at N = 100-200). The thrust is checked against
  ``scipy.interpolate.CubicSpline(bc_type='natural')`` along each axis and
  the atmosphere against the standard's tabulated values.
* CLa, CD0, kappa: the file's tanh/sech^2 fits, switching at M = 1.15.

Reported per N: t_f, IPOPT's iterations, return status and wall time (the
NLP set-up separately), the N = 1000 trajectory integrated open-loop with its
own alpha (scipy's RK45 on the midpoint-quadratic control) as a consistency
check, and the wall time of 100 solves in a row at N = 100 (timed) and for
the other meshes (extrapolated from the median of three solves; every solve
is timed three times, cold, and the best and the median are reported).

Run:
    python benchmarks/bryson_ipopt.py           # N = 100, 200, 400, 1000 (~1-2 minutes on 2 cores)
    python benchmarks/bryson_ipopt.py --quick   # N = 100, 200; 10 repeats
    python benchmarks/bryson_ipopt.py --json benchmarks/results/bryson_ipopt.json \\
        --trajectory benchmarks/results/bryson_ipopt_trajectory.npz
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "jaxflight" / "data" / "bryson_min_time_climb.json"
REFERENCE_KEY = "geometric h, natural cubic spline (dymos' conventions)"

# ISA 1976, lowest two layers (written from the standard, not from jaxflight.atmosphere)
R_AIR = 8.31432 / 0.0289644
G0 = 9.80665
R0 = 6356766.0
T0, P0, LAPSE, H_TROPO = 288.15, 101325.0, -0.0065, 11000.0
T_STRAT = T0 + LAPSE * H_TROPO
P_TROPO = P0 * (T_STRAT / T0) ** (-G0 / (LAPSE * R_AIR))
GAMMA_AIR = 1.4

STATE_NAMES = ("r_m", "h_m", "v_m_s", "gamma_rad", "m_kg")
STATE_SCALE = np.array([1e5, 1e4, 1e2, 1.0, 1e4])
ALPHA_SCALE = 0.1
TF_SCALE = 1e2


# ---------------------------------------------------------------- the model


def isa(h):
    """Density (kg/m^3) and speed of sound (m/s) at geometric altitude h (m); casadi or float."""
    geo = R0 * h / (R0 + h)
    t_tropo = T0 + LAPSE * geo
    in_tropo = geo < H_TROPO
    temperature = ca.if_else(in_tropo, t_tropo, T_STRAT)
    p_tropo = P0 * (ca.fmax(t_tropo, T_STRAT) / T0) ** (-G0 / (LAPSE * R_AIR))
    p_strat = P_TROPO * ca.exp(-G0 * (geo - H_TROPO) / (R_AIR * T_STRAT))
    pressure = ca.if_else(in_tropo, p_tropo, p_strat)
    return pressure / (R_AIR * temperature), ca.sqrt(GAMMA_AIR * R_AIR * temperature), pressure, temperature


def natural_second_derivatives(x: np.ndarray) -> np.ndarray:
    """K with M = K y: the second derivatives at the knots x of the natural cubic spline through y."""
    n = x.size
    dx = np.diff(x)
    lhs = np.zeros((n, n))
    rhs = np.zeros((n, n))
    lhs[0, 0] = lhs[-1, -1] = 1.0  # M_0 = M_n-1 = 0
    for i in range(1, n - 1):
        lhs[i, i - 1 : i + 2] = dx[i - 1] / 6.0, (dx[i - 1] + dx[i]) / 3.0, dx[i] / 6.0
        rhs[i, i - 1 : i + 2] = 1.0 / dx[i - 1], -1.0 / dx[i - 1] - 1.0 / dx[i], 1.0 / dx[i]
    return np.linalg.solve(lhs, rhs)


def truncated_power_matrix(knots: np.ndarray) -> np.ndarray:
    """P (n + 2, n) with spline(x) = basis(x) . (P y) for the natural cubic spline through y at the knots,
    in the truncated-power basis of :func:`spline_basis` (exact: a cubic spline on these knots is a
    cubic plus a multiple of (t - t_i)_+^3 per interior knot)."""
    K = natural_second_derivatives(knots)
    n = knots.size
    x0, span = knots[0], knots[-1] - knots[0]
    t = (knots - x0) / span
    dt = np.diff(t)
    P = np.zeros((n + 2, n))
    for j in range(n):
        y = np.eye(n)[j]
        M = K @ y * span**2  # second derivatives with respect to t
        # the first cell's cubic, s(t) = y0 A + y1 B + dt^2/6 ((A^3 - A) M0 + (B^3 - B) M1), A = (t1 - t)/dt, B = 1 - A
        ts = np.linspace(t[0], t[1], 4)
        A = (t[1] - ts) / dt[0]
        B = 1.0 - A
        vals = y[0] * A + y[1] * B + dt[0] ** 2 / 6.0 * ((A**3 - A) * M[0] + (B**3 - B) * M[1])
        P[:4, j] = np.polyfit(ts, vals, 3)[::-1]  # 1, t, t^2, t^3
        third = np.diff(M) / dt  # the third derivative in each cell
        P[4:, j] = np.diff(third) / 6.0  # its jumps at the interior knots
    return P


def spline_basis(knots: np.ndarray, x):
    """[1, t, t^2, t^3, (t - t_i)_+^3 for the interior knots], t = (x - x_0) / (x_n-1 - x_0); casadi."""
    x0, span = knots[0], knots[-1] - knots[0]
    t = (x - x0) / span
    inner = (knots[1:-1] - x0) / span
    return ca.vertcat(1.0, t, t**2, t**3, *[ca.fmax(t - ti, 0.0) ** 3 for ti in inner])


class Model:
    def __init__(self, data: dict):
        d = data["dynamics"]
        prop, const = d["propulsion"], d["constants"]
        tab, units = prop["max_thrust_lbf"], prop["units"]
        self.h_knots = np.array(tab["altitude_ft"], float) * units["ft_to_m"]
        self.m_knots = np.array(tab["mach"], float)
        self.table = np.array(tab["values"], float) * units["lbf_to_N"]  # [i_altitude][j_mach]
        assert tab["values_layout"] == "values[i_altitude][j_mach]"
        self.S, self.isp = const["S_m2"], prop["Isp_s"]
        self.g, self.g0 = const["g_m_s2"], const["g0_m_s2"]

        x = ca.SX.sym("x", 5)
        alpha = ca.SX.sym("alpha")
        hh, mm = ca.SX.sym("h"), ca.SX.sym("M")
        C = truncated_power_matrix(self.h_knots) @ self.table @ truncated_power_matrix(self.m_knots).T
        self.thrust = ca.Function(
            "thrust", [hh, mm], [ca.mtimes([spline_basis(self.h_knots, hh).T, ca.DM(C), spline_basis(self.m_knots, mm)])]
        )
        rho_s, a_s, p_s, t_s = isa(hh)
        self.atmosphere = ca.Function("isa", [hh], [rho_s, a_s, p_s, t_s])
        r, h, v, gam, m = ca.vertsplit(x)
        rho, a, _, _ = isa(h)
        mach = v / a
        q = 0.5 * rho * v**2
        cla, cd0, kappa = self.aero(mach)
        lift = q * self.S * cla * alpha
        drag = q * self.S * (cd0 + kappa * cla * alpha**2)
        T = self.thrust(h, mach)
        rhs = ca.vertcat(
            v * ca.cos(gam),
            v * ca.sin(gam),
            (T * ca.cos(alpha) - drag) / m - self.g * ca.sin(gam),
            (T * ca.sin(alpha) + lift) / (m * v) - (self.g / v) * ca.cos(gam),
            -T / (self.g0 * self.isp),
        )
        self.f = ca.Function("f", [x, alpha], [rhs])
        self.mach = ca.Function("mach", [x], [mach])

    @staticmethod
    def aero(M):
        sech2 = lambda z: 1.0 - ca.tanh(z) ** 2  # noqa: E731
        low = M < 1.15
        cla = ca.if_else(low, 3.44 + sech2((M - 1.0) / 0.06), 3.44 + sech2(0.15 / 0.06) - (0.96 / 0.63) * (M - 1.15))
        cd0 = ca.if_else(
            low, 0.013 + 0.0144 * (1 + ca.tanh((M - 0.98) / 0.06)), 0.013 + 0.0144 * (1 + math.tanh(0.17 / 0.06)) - 0.011 * (M - 1.15)
        )
        kappa = ca.if_else(
            low, 0.54 + 0.15 * (1 + ca.tanh((M - 0.9) / 0.06)), 0.54 + 0.15 * (1 + math.tanh(0.25 / 0.06)) + 0.14 * (M - 1.15)
        )
        return cla, cd0, kappa


def self_checks(model: Model) -> dict:
    """The spline against scipy's natural CubicSpline, the atmosphere against the standard's table."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(0)
    hs = rng.uniform(0.0, model.h_knots[-1], 200)
    ms = rng.uniform(0.0, model.m_knots[-1], 200)
    along_h = CubicSpline(model.h_knots, model.table, axis=0, bc_type="natural")(hs)  # (200, n_mach)
    ref = np.array([CubicSpline(model.m_knots, row, bc_type="natural")(mi) for row, mi in zip(along_h, ms)])
    ours = np.array([float(model.thrust(h, m)) for h, m in zip(hs, ms)])
    spline_err = float(np.max(np.abs(ours - ref)))
    at_knots = float(np.max(np.abs([float(model.thrust(h, m)) - model.table[i, j]
                                    for i, h in enumerate(model.h_knots) for j, m in enumerate(model.m_knots)])))
    # U.S. Standard Atmosphere 1976, Table I (geopotential H): p(11 km) = 22632.06 Pa, p(20 km) = 5474.889 Pa,
    # rho(0) = 1.2250 kg/m^3, a(0) = 340.294 m/s, a(11 km) = 295.070 m/s
    geom = lambda H: R0 * H / (R0 - H)  # noqa: E731
    rho0, a0, _, _ = (float(v) for v in model.atmosphere(0.0))
    _, a11, p11, t11 = (float(v) for v in model.atmosphere(geom(11000.0)))
    _, _, p20, t20 = (float(v) for v in model.atmosphere(geom(20000.0)))
    atm = {"rho_0": rho0, "a_0": a0, "a_11km": a11, "p_11km_geopotential": p11, "p_20km_geopotential": p20, "T_20km": t20}
    assert abs(rho0 - 1.2250) < 5e-5 and abs(a0 - 340.294) < 1e-3 and abs(a11 - 295.070) < 1e-3
    assert abs(p11 - 22632.06) < 0.05 and abs(p20 - 5474.889) < 0.01 and abs(t20 - 216.65) < 1e-9
    assert spline_err < 1e-5 and at_knots < 1e-5, (spline_err, at_knots)
    return {"thrust_vs_scipy_natural_max_abs_N": spline_err, "thrust_at_knots_max_abs_N": at_knots, "isa": atm}


# ---------------------------------------------------------------- the NLP


def build_nlp(model: Model, data: dict, N: int):
    prob = data["problem"]
    init, final, path = prob["initial"], prob["final"], prob["path"]
    nx = 5
    # layout: tf | X (nx, N+1) | Xm (nx, N) | U (N+1) | Um (N), all scaled
    z = ca.MX.sym("z", 1 + nx * (N + 1) + nx * N + (N + 1) + N)
    i = 0
    tf_s = z[i]; i += 1  # noqa: E702
    X_s = ca.reshape(z[i : i + nx * (N + 1)], nx, N + 1); i += nx * (N + 1)  # noqa: E702
    Xm_s = ca.reshape(z[i : i + nx * N], nx, N); i += nx * N  # noqa: E702
    U_s = z[i : i + N + 1].T; i += N + 1  # noqa: E702
    Um_s = z[i : i + N].T; i += N  # noqa: E702
    scale = ca.DM(STATE_SCALE)
    X, Xm = X_s * ca.repmat(scale, 1, N + 1), Xm_s * ca.repmat(scale, 1, N)
    U, Um = U_s * ALPHA_SCALE, Um_s * ALPHA_SCALE
    tf = tf_s * TF_SCALE
    dt = tf / N

    F = model.f.map(N + 1)(X, U)  # (nx, N+1)
    Fm = model.f.map(N)(Xm, Um)
    xk, xk1, fk, fk1 = X[:, :-1], X[:, 1:], F[:, :-1], F[:, 1:]
    inv = ca.repmat(ca.DM(1.0 / STATE_SCALE), 1, N)
    mid_defect = (Xm - 0.5 * (xk + xk1) - dt / 8.0 * (fk - fk1)) * inv
    simpson_defect = (xk1 - xk - dt / 6.0 * (fk + 4.0 * Fm + fk1)) * inv
    mach = model.mach.map(N + 1)(X)
    g = ca.vertcat(ca.vec(mid_defect), ca.vec(simpson_defect), mach.T, mach[-1])
    ng_def = 2 * nx * N
    lbg = np.concatenate([np.zeros(ng_def), np.full(N + 1, path["M"][0]), [final["M"]]])
    ubg = np.concatenate([np.zeros(ng_def), np.full(N + 1, path["M"][1]), [final["M"]]])

    # box bounds (physical), then scaled
    big = np.inf
    lo_x = np.array([-big, path["h_m"][0], 10.0, -math.pi / 2, 1000.0])  # v > 10 m/s, |gamma| < 90 deg, m > 1 t: never active
    hi_x = np.array([big, path["h_m"][1], big, math.pi / 2, big])
    LX = np.tile(lo_x[:, None], (1, N + 1))
    HX = np.tile(hi_x[:, None], (1, N + 1))
    x0 = np.array([init[k] for k in ("r", "h", "v", "gamma", "m")])
    LX[:, 0] = HX[:, 0] = x0
    LX[1, -1] = HX[1, -1] = final["h"]
    LX[3, -1] = HX[3, -1] = final["gamma"]
    LXm = np.tile(np.array([-big, -big, 10.0, -math.pi / 2, 1000.0])[:, None], (1, N))  # midpoints: only the safety bounds
    HXm = np.tile(np.array([big, big, big, math.pi / 2, big])[:, None], (1, N))
    amax = math.radians(path["alpha_deg"][1])
    amin = math.radians(path["alpha_deg"][0])

    def pack(tf_, Xa, Xma, Ua, Uma):
        return np.concatenate([[tf_ / TF_SCALE], (Xa / STATE_SCALE[:, None]).ravel(order="F"),
                               (Xma / STATE_SCALE[:, None]).ravel(order="F"), Ua / ALPHA_SCALE, Uma / ALPHA_SCALE])

    lbx = pack(1.0, LX, LXm, np.full(N + 1, amin), np.full(N, amin))
    ubx = pack(2000.0, HX, HXm, np.full(N + 1, amax), np.full(N, amax))

    # straight-line guess: t_f = 300 s, h and v from the initial to the final point, gamma = 0, alpha = 0
    a_final = float(model.atmosphere(final["h"])[1])
    s = np.linspace(0.0, 1.0, N + 1)
    sm = 0.5 * (s[:-1] + s[1:])
    line = lambda t: np.stack([1e5 * t, x0[1] + (final["h"] - x0[1]) * t, x0[2] + (final["M"] * a_final - x0[2]) * t,  # noqa: E731
                               0.0 * t, x0[4] - 2000.0 * t])
    guess = pack(300.0, line(s), line(sm), np.zeros(N + 1), np.zeros(N))

    def unpack(zv):
        zv = np.asarray(zv).ravel()
        j = 0
        tf_ = zv[j] * TF_SCALE; j += 1  # noqa: E702
        Xa = zv[j : j + nx * (N + 1)].reshape(N + 1, nx).T * STATE_SCALE[:, None]; j += nx * (N + 1)  # noqa: E702
        Xma = zv[j : j + nx * N].reshape(N, nx).T * STATE_SCALE[:, None]; j += nx * N  # noqa: E702
        Ua = zv[j : j + N + 1] * ALPHA_SCALE; j += N + 1  # noqa: E702
        Uma = zv[j : j + N] * ALPHA_SCALE
        return tf_, Xa, Xma, Ua, Uma

    nlp = {"x": z, "f": tf_s, "g": g}
    bounds = {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "x0": guess}
    return nlp, bounds, unpack


def make_solver(nlp, print_level=0):
    opts = {"expand": True, "print_time": False, "record_time": True,
            "ipopt": {"print_level": print_level, "max_iter": 3000, "sb": "yes"}}
    return ca.nlpsol("bryson", "ipopt", nlp, opts)


def ipopt_banner(nlp, bounds) -> str:
    """IPOPT's own version line (printed to the C stdout, captured through the file descriptor)."""
    solver = ca.nlpsol("banner", "ipopt", nlp, {"expand": True, "print_time": False,
                                                 "ipopt": {"print_level": 5, "max_iter": 0}})
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            solver(**bounds)
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read()
    for line in text.splitlines():
        if "Ipopt version" in line:
            return line.strip()
    return "unknown"


def check_trajectory(model: Model, tf, X, Xm, U, Um) -> dict:
    """Fly the optimal alpha open-loop (RK45, the quadratic through each interval's node, midpoint and
    node controls) from the initial state and compare the final state with the collocation's."""
    from scipy.integrate import solve_ivp

    N = U.size - 1
    f = model.f
    dt = tf / N

    def alpha_at(t):
        k = min(int(t / dt), N - 1)
        s = t / dt - k
        a0, am, a1 = U[k], Um[k], U[k + 1]
        return a0 * (1 - s) * (1 - 2 * s) + 4 * am * s * (1 - s) + a1 * s * (2 * s - 1)

    sol = solve_ivp(lambda t, x: np.asarray(f(x, alpha_at(t))).ravel(), (0.0, tf), X[:, 0], rtol=1e-10, atol=1e-8,
                    max_step=dt)
    xf = sol.y[:, -1]
    machf = float(model.mach(xf))
    return {"integrator": "scipy RK45, rtol 1e-10, max_step = one interval",
            "final_h_m": float(xf[1]), "final_mach": machf, "final_gamma_deg": math.degrees(xf[3]),
            "final_state_minus_collocation": dict(zip(STATE_NAMES, (xf - X[:, -1]).tolist()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, nargs="+", default=[100, 200, 400, 1000], help="numbers of intervals")
    parser.add_argument("--repeats", type=int, default=100, help="solves in a row timed at --repeat-mesh")
    parser.add_argument("--repeat-mesh", type=int, default=100, help="the mesh whose repeated solves are timed")
    parser.add_argument("--timings", type=int, default=3, help="cold-start solves timed per mesh (best and median)")
    parser.add_argument("--quick", action="store_true", help="N = 100, 200 and 10 repeats")
    parser.add_argument("--json", type=Path, default=None, help="write the records to this file")
    parser.add_argument("--trajectory", type=Path, default=None, help="write the finest mesh's optimum (.npz)")
    args = parser.parse_args()
    if args.quick:
        args.meshes, args.repeats = [100, 200], 10

    data = json.loads(DATA.read_text())
    reference = data["problem"]["reference_solutions_s"][REFERENCE_KEY]
    model = Model(data)
    checks = self_checks(model)
    print(f"model checks: thrust vs scipy natural spline {checks['thrust_vs_scipy_natural_max_abs_N']:.2e} N, "
          f"p(20 km geopotential) {checks['isa']['p_20km_geopotential']:.3f} Pa")

    try:
        cpu = subprocess.run("lscpu | grep 'Model name'", shell=True, capture_output=True, text=True).stdout
        cpu = cpu.split(":", 1)[1].strip() if ":" in cpu else platform.processor()
    except OSError:
        cpu = platform.processor()
    nlp0, bounds0, _ = build_nlp(model, data, 10)
    banner = ipopt_banner(nlp0, bounds0)
    meta = {"machine": cpu, "cpus": os.cpu_count(), "casadi": ca.__version__, "ipopt": banner,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "transcription": "Hermite-Simpson direct collocation, separated form, equal intervals, free t_f",
            "guess": "straight line (t_f 300 s, h and v linear, gamma 0, alpha 0), cold start for every N",
            "ipopt_options": "defaults (MUMPS, exact Hessian, tol 1e-8), max_iter 3000",
            "reference_t_f_s": reference, "reference": REFERENCE_KEY, "model_checks": checks}
    print(f"{cpu}, casadi {ca.__version__}, {banner}")

    records = []
    best = None
    for N in args.meshes:
        t0 = time.perf_counter()
        nlp, bounds, unpack = build_nlp(model, data, N)
        solver = make_solver(nlp)
        setup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = solver(**bounds)
        wall = time.perf_counter() - t0
        st = solver.stats()
        tf, X, Xm, U, Um = unpack(sol["x"])
        rec = {"benchmark": "bryson_ipopt", "N": N, "t_f_s": tf, "iterations": st["iter_count"],
               "status": st["return_status"], "success": bool(st["success"]), "solve_wall_s": wall,
               "ipopt_wall_s": st.get("t_wall_total"),
               "nlp_functions_wall_s": sum(v for k, v in st.items() if k.startswith("t_wall_nlp_")),
               "hessian_wall_s": st.get("t_wall_nlp_hess_l"), "setup_s": setup_s,
               "relative_to_reference": tf / reference - 1.0,
               "final_range_m": float(X[0, -1]), "final_mass_kg": float(X[4, -1]),
               "max_h_m": float(X[1].max()), "max_mach": float(np.max(model.mach.map(N + 1)(X).full())),
               "alpha_deg_range": [math.degrees(U.min()), math.degrees(U.max())]}
        walls = [wall]
        for _ in range(args.timings - 1):  # the same cold-start solve again: the shared machine's noise
            t0 = time.perf_counter()
            solver(**bounds)
            walls.append(time.perf_counter() - t0)
        rec["solve_wall_s_each"] = walls
        rec["solve_wall_s_best"] = min(walls)
        rec["solve_wall_s_median"] = float(np.median(walls))
        print(f"N = {N:5d}: t_f = {tf:.4f} s ({100 * rec['relative_to_reference']:+.4f} % vs {reference}), "
              f"{rec['iterations']} iterations, {min(walls):.2f} s best of {len(walls)} "
              f"(median {np.median(walls):.2f} s; set-up {setup_s:.2f} s), {rec['status']}")
        if N == args.repeat_mesh and args.repeats > 0:
            t0 = time.perf_counter()
            iters = []
            for _ in range(args.repeats):
                solver(**bounds)
                iters.append(solver.stats()["iter_count"])
            total = time.perf_counter() - t0
            rec["repeats"] = {"solves": args.repeats, "total_s": total, "per_solve_s": total / args.repeats,
                              "iterations_each": sorted(set(iters)), "measured": True}
            print(f"         {args.repeats} solves in a row: {total:.1f} s ({total / args.repeats:.3f} s each)")
        else:
            med = rec["solve_wall_s_median"]
            rec["repeats"] = {"solves": 100, "total_s": 100 * med, "per_solve_s": med, "measured": False,
                              "note": f"extrapolated: 100 x the median of {len(walls)} solves"}
        records.append(rec)
        best = (N, tf, X, Xm, U, Um)

    N, tf, X, Xm, U, Um = best
    consistency = check_trajectory(model, tf, X, Xm, U, Um)
    meta["open_loop_check_finest_mesh"] = {"N": N, **consistency}
    print(f"open-loop flight of the N = {N} alpha: final h {consistency['final_h_m']:.2f} m, "
          f"Mach {consistency['final_mach']:.5f}, gamma {consistency['final_gamma_deg']:.4f} deg")
    meta["load_average_1min_at_end"] = os.getloadavg()[0]

    if args.trajectory:
        t = np.linspace(0.0, tf, N + 1)
        args.trajectory.parent.mkdir(parents=True, exist_ok=True)
        np.savez(args.trajectory, t_s=t, states=X.T, alpha_rad=U, t_mid_s=0.5 * (t[:-1] + t[1:]), states_mid=Xm.T,
                 alpha_mid_rad=Um, t_f_s=np.float64(tf), N=np.int64(N), state_names=np.array(STATE_NAMES),
                 transcription=np.array("Hermite-Simpson, separated form; states (N+1, 5) at the nodes, "
                                        "*_mid at the interval midpoints"))
        print(f"wrote {args.trajectory}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"meta": meta, "records": records}, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
