"""Problem files: an F-16 optimal-control problem of one of the built-in kinds, written as TOML.

``jaxflight optimize FILE --out DIR`` solves it as it solves the built-in problems (the
optimum flown by the rigid body too). ``FILE`` is a path, or the name of an example shipped
with the package (:func:`problem_examples`; the repository's ``jaxflight/optimize/examples``)::

    [problem]
    kind = "climb"            # "climb" (minimum time to a level target) or "reversal" (180 deg, same altitude and speed)
    title = "climb to 7 km"   # optional, for the report

    [start]                   # trimmed level flight, heading north
    altitude = 3000.0         # m, 1,000-9,000 (the shipped calibration's grid)
    airspeed = 200.0          # m/s, 150-250

    [target]                  # "climb" only: the level flight to reach
    altitude = 7000.0         # m, above the start's, at most 12,000
    airspeed = 230.0          # m/s, 150-300

    [limits]
    max_load_factor = 7.0     # g, 2-9 (default 7)

    [model]                   # optional
    params_at = [5000.0, 215.0]  # (m, m/s): where the shipped calibration is taken (default: the
                                 # start for a reversal, the middle of a climb); the params do not follow the flight

    [transcription]           # optional; the command line's options override it
    intervals = 300
    segments = 60
    substeps = 10
    guess_horizon = 50.0      # s, the initial guess's duration

Every problem raises :class:`ProblemFileError` naming the file, the line, the table and the
field, before anything is compiled.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from jaxflight._toml import ConfigError, Locator, check_keys, loads, parse_number, resolve

EXAMPLES_DIR = Path(__file__).parent / "examples"
"""The example problem files shipped with the package."""
KINDS = ("climb", "reversal")
GRID = {"altitude": (1000.0, 9000.0, "m"), "airspeed": (150.0, 250.0, "m/s")}
"""The shipped calibration's grid: where a problem may start and take its params."""


class ProblemFileError(ConfigError):
    """A problem file that cannot be used; the message names file, line and field."""


@dataclasses.dataclass(frozen=True)
class ProblemFile:
    """A validated problem file (SI units).

    Attributes:
        source: the file it was read from.
        kind: ``"climb"`` or ``"reversal"``.
        title: a title for the report ("" if none).
        altitude, airspeed: the trimmed level start (m, m/s).
        final_altitude, final_airspeed: a climb's level target (m, m/s); a reversal's are the start's.
        max_load_factor: the path constraint (g).
        params_at: (altitude m, airspeed m/s) of the shipped calibration the point mass flies.
        intervals, segments, substeps: the transcription (None: the kind's defaults).
        guess_horizon: the initial guess's duration (s; None: the kind's default).
    """

    source: str
    kind: str
    title: str
    altitude: float
    airspeed: float
    final_altitude: float
    final_airspeed: float
    max_load_factor: float
    params_at: tuple[float, float]
    intervals: int | None = None
    segments: int | None = None
    substeps: int | None = None
    guess_horizon: float | None = None

    @property
    def builtin(self) -> str:
        """The built-in problem of the same kind (``"f16-climb"``, ``"f16-reversal"``)."""
        return f"f16-{self.kind}"


def problem_examples() -> tuple[str, ...]:
    """The names of the example problem files shipped with the package."""
    return tuple(sorted(p.stem for p in EXAMPLES_DIR.glob("*.toml")))


def load_problem(path: str | Path) -> ProblemFile:
    """Read and validate a problem file (the module notes give its tables): a path, or the name of
    a shipped example (:func:`problem_examples`) where no such file exists."""
    return parse_problem(*resolve(path, EXAMPLES_DIR, "problem file", ProblemFileError))


def _table(raw: dict, loc: Locator, name: str, allowed: set, what: str, required: bool) -> dict:
    if name not in raw:
        if required:
            raise ProblemFileError(f"{loc.source}: the [{name}] table is missing ({what})")
        return {}
    return check_keys(loc, (name,), raw[name], allowed, f"[{name}]")


def _required(loc: Locator, table: dict, path: tuple[str, ...], lower: float, upper: float, unit: str) -> float:
    if path[-1] not in table:
        raise loc.error(path, f"is required ({unit})")
    return parse_number(loc, path, table[path[-1]], lower, upper, unit)


def parse_problem(text: str, source: str = "<problem>") -> ProblemFile:
    """Validate a problem given as TOML text (``source`` names it in errors)."""
    raw, loc = loads(text, source, ProblemFileError)
    check_keys(loc, (), raw, {"problem", "start", "target", "limits", "model", "transcription"}, "a problem file")
    problem = _table(raw, loc, "problem", {"kind", "title"}, "kind = \"climb\" or \"reversal\"", True)
    kind = problem.get("kind")
    if kind not in KINDS:
        raise loc.error(("problem", "kind"), f"must be one of {', '.join(map(repr, KINDS))}, got {kind!r}")
    title = problem.get("title", "")
    if not isinstance(title, str):
        raise loc.error(("problem", "title"), "must be text")
    start = _table(raw, loc, "start", {"altitude", "airspeed"}, "the trimmed start: altitude (m), airspeed (m/s)", True)
    h0, v0 = (_required(loc, start, ("start", k), *GRID[k]) for k in ("altitude", "airspeed"))
    if kind == "climb":
        target = _table(raw, loc, "target", {"altitude", "airspeed"}, "a climb's level target: altitude (m), airspeed (m/s)", True)
        h1 = _required(loc, target, ("target", "altitude"), 1000.0, 12000.0, "m")
        v1 = _required(loc, target, ("target", "airspeed"), 150.0, 300.0, "m/s")
        if h1 <= h0 + 100.0:
            raise loc.error(("target", "altitude"), f"a climb must end above its start: at least {h0 + 100.0:g} m "
                                                    f"(the start is at {h0:g} m); kind = \"reversal\" keeps the altitude")  # fmt: skip
        default_at = (0.5 * (h0 + min(h1, GRID["altitude"][1])), 0.5 * (v0 + min(v1, GRID["airspeed"][1])))
    else:
        if "target" in raw:
            raise loc.error(("target",), "a reversal ends at its start's altitude and airspeed, heading the other way: "
                                         "leave [target] out (or kind = \"climb\")")  # fmt: skip
        h1, v1, default_at = h0, v0, (h0, v0)
    limits = _table(raw, loc, "limits", {"max_load_factor"}, "", False)
    n_max = parse_number(loc, ("limits", "max_load_factor"), limits.get("max_load_factor", 7.0), 2.0, 9.0, "g")
    model = _table(raw, loc, "model", {"params_at"}, "", False)
    params_at = default_at
    if "params_at" in model:
        at = model["params_at"]
        if not (isinstance(at, list) and len(at) == 2):
            raise loc.error(("model", "params_at"), "must be [altitude, airspeed] (m, m/s)")
        params_at = tuple(parse_number(loc, ("model", "params_at"), a, *GRID[k]) for a, k in zip(at, ("altitude", "airspeed")))
    tr = _table(raw, loc, "transcription", {"intervals", "segments", "substeps", "guess_horizon"}, "", False)
    counts = {k: parse_number(loc, ("transcription", k), tr[k], 1, 100000, "", integer=True)
              for k in ("intervals", "segments", "substeps") if k in tr}  # fmt: skip
    if "intervals" in counts and "segments" in counts and counts["intervals"] % counts["segments"]:
        raise loc.error(("transcription", "segments"), f"must divide intervals ({counts['intervals']})")
    horizon = None if "guess_horizon" not in tr else parse_number(loc, ("transcription", "guess_horizon"), tr["guess_horizon"],
                                                                   1.0, 600.0, "s")  # fmt: skip
    return ProblemFile(source=source, kind=kind, title=title, altitude=h0, airspeed=v0, final_altitude=h1, final_airspeed=v1,
                       max_load_factor=n_max, params_at=params_at, guess_horizon=horizon, **counts)  # fmt: skip


def build_problem(spec: ProblemFile, intervals: int, segments: int, substeps: int, horizon: float):
    """(problem, data, guess) of a problem file with this transcription and guess horizon (s)."""
    from jaxflight.optimize import problems

    data = problems.f16_data(spec.altitude, spec.airspeed, params_at=spec.params_at)
    if spec.kind == "reversal":
        problem = problems.f16_heading_reversal(intervals, segments, substeps, max_load_factor=spec.max_load_factor,
                                                altitude=spec.altitude, airspeed=spec.airspeed)  # fmt: skip
        return problem, data, problems.f16_reversal_guess(problem, data, horizon)
    problem = problems.f16_min_time_climb(intervals, segments, substeps, final_altitude=spec.final_altitude,
                                          final_airspeed=spec.final_airspeed, max_load_factor=spec.max_load_factor)  # fmt: skip
    return problem, data, problems.f16_climb_guess(problem, data, spec.final_altitude, spec.final_airspeed, horizon)
