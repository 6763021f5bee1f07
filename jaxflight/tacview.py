"""Tacview replay: trajectories as ACMI 2.2 text files.

ACMI is the flight-recording format of Tacview (Technical Reference, "ACMI flight recordings
2.2", tacview.net/documentation/acmi), which the reinforcement-learning flight simulators and
their users share. Any trajectory of either model -- a rollout, the comparison study, a sweep's
samples, an optimised trajectory -- becomes a :class:`Track` (position and body attitude at each
time), and :func:`write_acmi` writes any number of tracks to one file::

    path = f16.flight_path(params, result, wind)                # or point_mass.flight_path
    tacview.write_acmi("flight.acmi", [tacview.track("F-16", path)])

Positions: the models' flat-earth north and east (m) are placed about a reference point (latitude,
longitude; default 0, 0) with the WGS-84 radii of curvature there (meridional for north, normal
for east): exact at the reference point, within 0.1 % over a few hundred km. Altitudes are the
models' (m above sea level). Attitudes are the body's 3-2-1 Euler angles (Tacview's roll, pitch,
yaw, in degrees; yaw is the heading from true north).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from jaxflight.frames import body_euler_angles

__all__ = ["ATTITUDE_FIELDS", "Track", "WGS84_A", "WGS84_E2", "from_lat_lon", "to_lat_lon", "track", "write_acmi"]

WGS84_A = 6378137.0
"""WGS-84 semi-major axis (m)."""
WGS84_E2 = 6.69437999014e-3
"""WGS-84 first eccentricity squared."""
COLORS = ("Blue", "Red", "Green", "Orange", "Yellow", "Violet", "Cyan", "Grey")
"""Tacview's object colours, given to the tracks of a file in turn unless a track names its own."""


@dataclasses.dataclass(frozen=True)
class Track:
    """One aircraft's track: NumPy arrays of one value per time.

    Attributes:
        name: the aircraft's name in Tacview (any text).
        time: (n,) times (s), increasing.
        north, east: (n,) position (m) from the file's reference point.
        altitude: (n,) altitude above sea level (m).
        roll, pitch, yaw: (n,) the body's 3-2-1 Euler angles phi, theta, psi (rad).
        color: a Tacview colour name (:data:`COLORS`), or None for the next in turn.
        kind: Tacview's object type (default ``"Air+FixedWing"``).
        properties: more numeric ACMI properties per time, in ACMI's units (``"TAS"`` m/s,
            ``"AOA"`` and ``"AOS"`` degrees, ...).
    """

    name: str
    time: np.ndarray
    north: np.ndarray
    east: np.ndarray
    altitude: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    color: str | None = None
    kind: str = "Air+FixedWing"
    properties: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        n = np.shape(self.time)
        if len(n) != 1 or n[0] < 1:
            raise ValueError(f"track {self.name!r}: time must be a 1-D array of at least one value, got shape {n}")
        fields = {name: getattr(self, name) for name in ("north", "east", "altitude", "roll", "pitch", "yaw")}
        fields.update({f"properties[{k!r}]": v for k, v in self.properties.items()})
        for field, value in fields.items():
            if np.shape(value) != n:
                raise ValueError(f"track {self.name!r}: {field} has shape {np.shape(value)}, time has {n}: one value per time")
        if np.any(np.diff(np.asarray(self.time, float)) <= 0.0):
            raise ValueError(f"track {self.name!r}: time must increase")
        if self.color is not None and self.color not in COLORS:
            raise ValueError(f"track {self.name!r}: color must be one of {COLORS}, got {self.color!r}")


def track(name: str, path, time=None, *, color: str | None = None) -> Track:
    """A :class:`Track` of a :class:`~jaxflight.FlightPath` of either model over time (its fields
    1-D arrays: a trajectory's ``state`` after ``flight_path``, or a ``ClosedLoopResult.path``).

    Args:
        name: the aircraft's name in Tacview.
        path: the FlightPath, a Trajectory of FlightPaths (``f16.flight_path(...)``,
            ``point_mass.flight_path(...)``), whose ``time`` is then used, or a mapping of some
            of FlightPath's field names to arrays: at least ``x``, ``y``, ``h``, ``psi``,
            ``gamma``, ``phi``, ``alpha`` and ``beta`` (a sweep's saved states).
        time: (n,) times (s), required for a bare FlightPath or a mapping.
        color: a Tacview colour (:data:`COLORS`), or None for the next in turn.

    The attitude is the body's (:func:`jaxflight.frames.body_euler_angles` of the path's course,
    flight-path angle, bank, alpha and beta); TAS, AOA and AOS (the air-relative airspeed and
    angles: FlightPath's ``airspeed``, ``alpha_eff``, ``beta_eff``) are written as properties
    where the path has them.
    """
    if time is None:
        if not hasattr(path, "time"):
            raise TypeError("time (s) is required with a bare FlightPath or a mapping (a Trajectory of FlightPaths carries its own)")
        time, path = path.time, path.state
    if isinstance(path, Mapping):
        p = {k: np.asarray(v, dtype=float) for k, v in path.items()}
        missing = [k for k in ATTITUDE_FIELDS if k not in p]
        if missing:
            raise ValueError(f"track {name!r}: the path has no {', '.join(missing)}: a track needs {', '.join(ATTITUDE_FIELDS)}")
    else:
        p = {f.name: np.asarray(getattr(path, f.name), dtype=float) for f in dataclasses.fields(path)}
    roll, pitch, yaw = (np.asarray(a, float) for a in body_euler_angles(p["psi"], p["gamma"], p["phi"], p["alpha"], p["beta"]))
    properties = {"TAS": p.get("airspeed"), "AOA": p.get("alpha_eff"), "AOS": p.get("beta_eff")}
    properties = {k: (v if k == "TAS" else np.degrees(v)) for k, v in properties.items() if v is not None}
    return Track(
        name=name, time=np.asarray(time, float), north=p["x"], east=p["y"], altitude=p["h"], roll=roll, pitch=pitch,
        yaw=yaw, color=color, properties=properties,
    )  # fmt: skip


ATTITUDE_FIELDS = ("x", "y", "h", "psi", "gamma", "phi", "alpha", "beta")
"""The FlightPath fields a :func:`track` needs: position (m) and the angles of the body's attitude (rad)."""


def _radii(latitude_deg: float) -> tuple[float, float]:
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    meridional = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    normal = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
    return meridional, normal


def to_lat_lon(north, east, latitude: float, longitude: float) -> tuple[np.ndarray, np.ndarray]:
    """(latitude, longitude) in degrees of the points ``north``, ``east`` (m) from the reference
    point (degrees), with the WGS-84 radii of curvature at the reference."""
    m, n = _radii(latitude)
    lat = latitude + np.degrees(np.asarray(north, float) / m)
    lon = longitude + np.degrees(np.asarray(east, float) / (n * math.cos(math.radians(latitude))))
    return lat, lon


def from_lat_lon(lat, lon, latitude: float, longitude: float) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`to_lat_lon`: (north, east) in m from the reference point."""
    m, n = _radii(latitude)
    return np.radians(np.asarray(lat, float) - latitude) * m, np.radians(np.asarray(lon, float) - longitude) * n * math.cos(math.radians(latitude))


def _text(value: str) -> str:
    """ACMI text: commas and line breaks escaped with a backslash."""
    return str(value).replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


def write_acmi(
    path: str | os.PathLike,
    tracks: Track | Sequence[Track],
    *,
    latitude: float = 0.0,
    longitude: float = 0.0,
    reference_time: str = "2000-01-01T00:00:00Z",
    title: str = "jaxflight",
) -> Path:
    """Write ``tracks`` to the ACMI 2.2 text file ``path`` (written to a temporary file and
    renamed: an interrupted write leaves no half file).

    Args:
        path: the file to write (``.acmi``; Tacview opens it directly).
        tracks: one :class:`Track` or several; they share the file's clock (each appears at its
            first time and is removed after its last).
        latitude, longitude: the reference point (degrees) that north = east = 0 m is placed at.
        reference_time: the UTC time of t = 0 (ISO 8601, ``YYYY-MM-DDTHH:MM:SSZ``).
        title: the recording's title.

    A track's samples from its first non-finite value on (a rollout that left the envelope) are
    left out. Returns the path written.
    """
    tracks = [tracks] if isinstance(tracks, Track) else list(tracks)
    if not tracks or not all(isinstance(t, Track) for t in tracks):
        raise TypeError("tracks must be a Track or a non-empty sequence of Tracks (tacview.track(name, flight_path))")
    if not (-90.0 < latitude < 90.0 and -180.0 <= longitude <= 180.0):
        raise ValueError(f"latitude must be within (-90, 90) and longitude within [-180, 180] degrees, got {latitude}, {longitude}")
    events: dict[int, list[str]] = {}  # lines of each frame, by its time in microseconds
    last: list[tuple[int, int]] = []
    for k, t in enumerate(tracks):
        ident = 0x101 + k
        values = [t.north, t.east, t.altitude, t.roll, t.pitch, t.yaw, *t.properties.values()]
        finite = np.all(np.isfinite(np.stack([np.asarray(v, float) for v in values])), axis=0)
        n = int(np.argmin(finite)) if not finite.all() else finite.size
        lat, lon = to_lat_lon(t.north[:n], t.east[:n], latitude, longitude)
        color = t.color or COLORS[k % len(COLORS)]
        for i in range(n):
            ms = int(round(float(t.time[i]) * 1e6))  # microseconds: the frames' key
            fields = [f"{ident:x}", "T=" + "|".join([f"{lon[i] - longitude:.8f}", f"{lat[i] - latitude:.8f}", f"{t.altitude[i]:.2f}",
                      f"{math.degrees(t.roll[i]):.3f}", f"{math.degrees(t.pitch[i]):.3f}", f"{math.degrees(t.yaw[i]) % 360.0:.3f}"])]  # fmt: skip
            if i == 0:
                fields += [f"Name={_text(t.name)}", f"Type={_text(t.kind)}", f"Color={color}"]
            fields += [f"{key}={float(v[i]):.4f}" for key, v in t.properties.items()]
            events.setdefault(ms, []).append(",".join(fields))
        if n:
            last.append((int(round(float(t.time[n - 1]) * 1e6)), ident))
    for ms, ident in last:
        events.setdefault(ms + 1, []).append(f"-{ident:x}")
    lines = [
        "FileType=text/acmi/tacview", "FileVersion=2.2", f"0,ReferenceTime={reference_time}",
        f"0,ReferenceLongitude={longitude:.8f}", f"0,ReferenceLatitude={latitude:.8f}", f"0,Title={_text(title)}",
        "0,DataSource=jaxflight",
    ]  # fmt: skip
    for ms in sorted(events):
        lines.append("#" + (f"{ms / 1e6:.6f}".rstrip("0").rstrip(".") or "0"))
        lines.extend(events[ms])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
