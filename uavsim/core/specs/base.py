"""Typed spec of a scenario's core keys: run settings, ``[origin]``, ``[[aircraft]]``, ``[routes.NAME]``.

These are the keys every scenario has; :func:`uavsim.core.scenario.parse_scenario` parses the
file's core keys into :class:`ScenarioFile` (checking types, bounds and unknown keys from the
field declarations), then expands it into :class:`uavsim.core.scenario.Scenario`.

Bounds keep every accepted scenario's cost sane (issue 16): ``dt_s`` >= 1 ms (a 1e-9 s step
never ends), at most a day of sim time, positions within 1000 km of the origin (the ENU frame
is a local tangent plane), heights below 15 km (above the airframes' ceiling trim fails anyway).
Conventions: positions ENU [m] about ``origin``; ``heading_deg`` in the paper's convention
(0 = east, counter-clockwise positive) [deg]; speeds true airspeed [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uavsim.core.sections import ROOT

Vec3 = tuple[float, float, float]

#: Horizontal extent of the local ENU frame accepted for any position or offset [m].
MAX_RANGE_M = 1.0e6
#: Highest height above the origin accepted for an aircraft or waypoint [m].
MAX_HEIGHT_M = 15_000.0
#: Longest run accepted [s] (one day of sim time).
MAX_DURATION_S = 86_400.0
#: Highest aircraft id. Ids 1..MAVLINK_MAX_SYSID are also the aircraft's MAVLink system ids
#: (one byte on the wire, 255 being the GCS's); a fleet may go beyond them, and the aircraft
#: above are then in the MCAP log and the live view but not on a MAVLink link.
MAX_AIRCRAFT_ID = 9999
#: Highest aircraft id that is also a MAVLink system id.
MAVLINK_MAX_SYSID = 250
#: Smallest JSBSim step accepted [s].
MIN_DT_S = 1.0e-3

_POS = {"item_min": -MAX_RANGE_M, "item_max": MAX_RANGE_M}


def _vec_check(v: Vec3, key: str) -> None:
    if v[2] > MAX_HEIGHT_M:
        raise ValueError(f"{key}: height must be <= {MAX_HEIGHT_M:g} m, got {v[2]!r}")


@dataclass(frozen=True)
class OriginSpec:
    """``[origin]``: the geodetic origin of the local ENU frame (WGS-84)."""

    lat_deg: float = field(metadata={"unit": "deg", "min": -89.0, "max": 89.0, "doc": "Latitude."})
    lon_deg: float = field(metadata={"unit": "deg", "min": -180.0, "max": 180.0, "doc": "Longitude."})
    alt_m: float = field(
        default=0.0,
        metadata={
            "unit": "m",
            "min": -500.0,
            "max": 9000.0,
            "doc": "Height of the origin above the WGS-84 ellipsoid; aircraft heights add to it.",
        },
    )


@dataclass(frozen=True)
class RouteEntry:
    """``[routes.NAME]``: a named route."""

    waypoints_enu_m: tuple[Vec3, ...] = field(
        metadata={
            "unit": "m",
            "min_items": 2,
            "max_items": 1000,
            **_POS,
            "doc": "Waypoints [e, n, u]; legs must be >= 1 m.",
        }
    )
    speed_mps: float = field(
        metadata={
            "unit": "m/s",
            "min": 0.0,
            "min_exclusive": True,
            "max": 100.0,
            "doc": "Commanded airspeed.",
        }
    )
    loop: bool = field(
        default=False, metadata={"doc": "Closed route: after the last waypoint fly to the first."}
    )

    def __post_init__(self) -> None:
        for j, w in enumerate(self.waypoints_enu_m):
            _vec_check(w, f"waypoints_enu_m[{j}]")
        for j in range(1, len(self.waypoints_enu_m)):
            a, b = self.waypoints_enu_m[j - 1], self.waypoints_enu_m[j]
            if sum((x - y) ** 2 for x, y in zip(a, b)) < 1.0:
                raise ValueError(f"waypoints_enu_m[{j}]: repeats the previous waypoint (legs must be >= 1 m)")


@dataclass(frozen=True)
class AircraftEntry:
    """``[[aircraft]]``: one aircraft, or ``count`` of them spaced by ``spacing_enu_m``."""

    type: str = field(metadata={"doc": "Airframe name under aircraft/ (ew_uav, strike_uav)."})
    position_enu_m: Vec3 = field(
        metadata={
            "unit": "m",
            **_POS,
            "doc": "Initial position [e, n, u]; u is height above the origin, > 50 m.",
        }
    )
    speed_mps: float = field(
        metadata={"unit": "m/s", "min": 10.0, "max": 100.0, "doc": "Initial (trim) true airspeed."}
    )
    id: int | None = field(
        default=None,
        metadata={
            "min": 1,
            "max": MAX_AIRCRAFT_ID,
            "doc": "Aircraft id, also its MAVLink system id up to 250 (default: next in file order); not with count > 1.",
            "default_doc": "next free",
        },
    )
    heading_deg: float = field(
        default=0.0,
        metadata={
            "unit": "deg",
            "min": -360.0,
            "max": 360.0,
            "doc": "Initial heading (0 = east, CCW positive).",
        },
    )
    route: str | None = field(
        default=None, metadata={"doc": "Name of the route it flies (none: holds heading)."}
    )
    route_offset_enu_m: Vec3 = field(
        default=(0.0, 0.0, 0.0),
        metadata={"unit": "m", **_POS, "doc": "Offset added to every waypoint of its route."},
    )
    group: str | None = field(default=None, metadata={"doc": "Formation group name."})
    count: int = field(
        default=1, metadata={"min": 1, "max": MAX_AIRCRAFT_ID, "doc": "Number of aircraft this entry makes."}
    )
    spacing_enu_m: Vec3 = field(
        default=(0.0, 0.0, 0.0),
        metadata={
            "unit": "m",
            "item_min": -1e5,
            "item_max": 1e5,
            "doc": "Position (and route offset) step per copy.",
        },
    )
    fuel_fraction: float = field(
        default=1.0,
        metadata={
            "min": 0.0,
            "min_exclusive": True,
            "max": 1.0,
            "doc": "Initial fuel as a fraction of full tanks.",
        },
    )

    def __post_init__(self) -> None:
        if self.position_enu_m[2] <= 50.0:
            raise ValueError(
                f"position_enu_m: aircraft start airborne: height must be > 50 m, got {self.position_enu_m[2]}"
            )
        last = tuple(p + (self.count - 1) * s for p, s in zip(self.position_enu_m, self.spacing_enu_m))
        _vec_check(self.position_enu_m, "position_enu_m")
        if max(abs(last[0]), abs(last[1])) > MAX_RANGE_M or last[2] > MAX_HEIGHT_M or last[2] <= 50.0:
            raise ValueError(f"spacing_enu_m: the last of {self.count} aircraft would start at {last}")
        if self.count > 1 and self.id is not None:
            raise ValueError("id: cannot set an id on an entry with count > 1 (ids are assigned in order)")


@dataclass(frozen=True)
class ScenarioFile:
    """The core keys of a scenario file (the optional sections are registered separately)."""

    duration_s: float = field(
        metadata={
            "unit": "s",
            "min": 0.0,
            "min_exclusive": True,
            "max": MAX_DURATION_S,
            "doc": "Sim time to fly.",
        }
    )
    origin: OriginSpec = field(metadata={"doc": "Origin of the local ENU frame."})
    aircraft: tuple[AircraftEntry, ...] = field(
        metadata={"min_items": 1, "max_items": MAX_AIRCRAFT_ID, "doc": "The aircraft."}
    )
    name: str | None = field(default=None, metadata={"doc": "Run name.", "default_doc": "file stem"})
    description: str = field(default="", metadata={"doc": "Free text."})
    seed: int = field(
        default=0, metadata={"min": 0, "max": 2**63 - 1, "doc": "Seed of the run's one random generator."}
    )
    dt_s: float = field(
        default=1.0 / 120.0,
        metadata={
            "unit": "s",
            "min": MIN_DT_S,
            "max": 0.01,
            "doc": "JSBSim step (inner loops run at >= 100 Hz).",
        },
    )
    guidance_hz: float = field(
        default=20.0, metadata={"unit": "Hz", "min": 10.0, "max": 50.0, "doc": "Outer-loop (guidance) rate."}
    )
    log_hz: float = field(
        default=10.0,
        metadata={
            "unit": "Hz",
            "min": 0.0,
            "min_exclusive": True,
            "max": 50.0,
            "doc": "Summary sampling rate; <= guidance_hz.",
        },
    )
    routes: dict[str, RouteEntry] = field(
        default_factory=dict, metadata={"max_items": 1000, "doc": "Named routes ([routes.NAME])."}
    )

    def __post_init__(self) -> None:
        if self.log_hz > self.guidance_hz:
            raise ValueError(f"log_hz: cannot exceed guidance_hz ({self.guidance_hz}), got {self.log_hz}")


ROOT[:] = [ScenarioFile]
