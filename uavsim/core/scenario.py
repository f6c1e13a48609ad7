"""Scenario files (TOML): loading, validation, overrides.

A scenario names the origin of the local ENU frame, the aircraft with their initial
state and route, the run's duration and rates, and the seed; optional sections
(``formation``, ``mission``, ``threats``, ``targets``, ``engagement``, ``events``,
``telemetry`` and those other modules register) follow. Every key is declared once, as a
field of a typed frozen spec (:mod:`uavsim.core.specs`); this module parses the file once
into those specs, checks types, bounds, cross-field and cross-section rules and rejects
keys it does not know, so a typo never passes silently. The key reference
(``docs/scenario-reference.md``) is generated from the same declarations.

Every error is a :class:`ScenarioError` whose message names the file, the key and the
reason on one line, e.g. ``route_demo.toml: aircraft[2].type: unknown aircraft type
'ew_uavv' (known: ew_uav, strike_uav)``.

Conventions: positions ENU [m] about ``origin``; ``heading_deg`` in the paper's convention
(0 = east, counter-clockwise positive) [deg]; speeds true airspeed [m/s].
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavsim.core import specs as _specs  # noqa: F401 - registers the optional sections
from uavsim.core.errors import ScenarioError
from uavsim.core.frames import Origin
from uavsim.core.resources import aircraft_dir, resolve_scenario, shipped_scenarios
from uavsim.core.sections import ARRAY_SECTIONS, SECTIONS, SectionError, declared_path, parse_spec
from uavsim.core.specs.base import MAX_AIRCRAFT_ID, MAX_HEIGHT_M, MAX_RANGE_M, ScenarioFile
from uavsim.core.specs.formation import check_formations
from uavsim.core.specs.mission import check_mission


@dataclass(frozen=True)
class RouteSpec:
    """A named route: waypoints ENU [m], commanded airspeed [m/s], closed or open."""

    name: str
    waypoints_enu_m: np.ndarray
    speed_mps: float
    loop: bool = False


@dataclass(frozen=True)
class AircraftSpec:
    """One aircraft of the scenario.

    Attributes
    ----------
    id : int
        System id, 1..N (MAVLink sysid).
    type : str
        Airframe name under ``aircraft/``.
    position_enu_m : ndarray (3,)
        Initial position [m]; the ``u`` component is height above the origin.
    heading_rad : float
        Initial heading, paper convention [rad].
    speed_mps : float
        Initial (trim) true airspeed [m/s].
    route : str | None
        Name of the route it flies (None: holds its initial heading).
    route_offset_enu_m : ndarray (3,)
        Offset added to every waypoint of the route [m] (lets several aircraft share one).
    group : str | None
        Formation group name, if any.
    fuel_fraction : float
        Initial fuel as a fraction of full tanks, (0, 1].
    """

    id: int
    type: str
    position_enu_m: np.ndarray
    heading_rad: float
    speed_mps: float
    route: str | None = None
    route_offset_enu_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    group: str | None = None
    fuel_fraction: float = 1.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``raw`` keeps the parsed TOML for the extension sections."""

    path: Path
    name: str
    description: str
    seed: int
    duration_s: float
    dt_s: float
    guidance_hz: float
    log_hz: float
    origin: Origin
    aircraft: tuple[AircraftSpec, ...]
    routes: dict[str, RouteSpec]
    raw: dict[str, Any]
    sections: Mapping[str, Any] = field(default_factory=dict)
    spec: ScenarioFile | None = None

    def section(self, name: str) -> Any:
        """The typed spec of optional section ``name`` (see :mod:`uavsim.core.sections`), or None when omitted.

        An array section (``[[targets]]``) is a tuple of specs.
        """
        if name not in SECTIONS:
            raise KeyError(f"no registered scenario section {name!r}")
        return self.sections.get(name)

    @property
    def steps_per_guidance(self) -> int:
        """JSBSim steps per guidance period (block length)."""
        return max(1, round(1.0 / (self.guidance_hz * self.dt_s)))

    def route_for(self, spec: AircraftSpec) -> RouteSpec | None:
        """The route ``spec`` flies, with its offset applied."""
        if spec.route is None:
            return None
        r = self.routes[spec.route]
        return RouteSpec(r.name, r.waypoints_enu_m + spec.route_offset_enu_m, r.speed_mps, r.loop)


# --------------------------------------------------------------------------------------
# validation helpers: each raises ScenarioError("<file>: <key>: <reason>")


class Checker:
    def __init__(self, path: Path):
        self.file = path.name

    def fail(self, key: str, reason: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: {key}: {reason}")

    def get(self, table: dict, key: str, where: str, kind: type | tuple, default: Any = ...) -> Any:
        full = f"{where}.{key}" if where else key
        if key not in table:
            if default is ...:
                raise self.fail(full, "missing required key")
            return default
        value = table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds:
            raise self.fail(full, f"expected {_kind_name(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.fail(full, f"expected {_kind_name(kinds)}, got {type(value).__name__} {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(full, f"must be finite, got {value!r}")
        return value

    def positive(self, table: dict, key: str, where: str, default: Any = ...) -> float:
        value = self.get(table, key, where, float, default)
        if value is not None and value <= 0.0:
            raise self.fail(f"{where}.{key}" if where else key, f"must be > 0, got {value!r}")
        return value

    def vec3(self, table: dict, key: str, where: str, default: Any = ...) -> np.ndarray:
        value = self.get(table, key, where, list, default)
        full = f"{where}.{key}" if where else key
        return self.as_vec3(value, full)

    def as_vec3(self, value: Any, full: str) -> np.ndarray:
        if (
            not isinstance(value, list)
            or len(value) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        ):
            raise self.fail(full, f"expected [e, n, u] (three numbers in metres), got {value!r}")
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise self.fail(full, f"must be finite, got {value!r}")
        return arr

    def unknown_keys(self, table: dict, allowed: set[str], where: str) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            full = f"{where}.{extra[0]}" if where else extra[0]
            raise self.fail(full, f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _kind_name(kinds: tuple) -> str:
    names = {
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
        bool: "a boolean",
    }
    return " or ".join(names.get(k, k.__name__) for k in kinds)


# --------------------------------------------------------------------------------------


def known_aircraft_types(aircraft_dir: Path | None = None) -> list[str]:
    """Airframe names available under ``aircraft/`` (folders holding ``<name>/<name>.xml``)."""
    root = aircraft_dir or default_aircraft_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


def default_aircraft_dir() -> Path:
    """The JSBSim aircraft folder (see :mod:`uavsim.core.resources`)."""
    return aircraft_dir()


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; any failure becomes a one-line :class:`ScenarioError`."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a TOML scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{path.name}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path.name}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path.name}: malformed TOML: nested too deeply") from None


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file, or the name of a shipped scenario (``"mini_raid"``).
    overrides : dict, optional
        Dotted-key overrides applied before validation (see :func:`apply_overrides`).

    Raises
    ------
    ScenarioError
        On any problem, with file, key and reason in the message.
    """
    found = resolve_scenario(path)
    if found is None:
        shipped = ", ".join(shipped_scenarios()) or "none"
        raise ScenarioError(
            f"{path}: file not found, and no shipped scenario has that name (shipped: {shipped})"
        )
    path = found
    raw = read_toml(path)
    try:
        if overrides:
            raw = apply_overrides(raw, overrides, path.name)
        return parse_scenario(raw, path)
    except RecursionError:
        raise ScenarioError(f"{path.name}: a value is nested too deeply") from None


def apply_overrides(raw: dict[str, Any], overrides: dict[str, Any], file: str = "scenario") -> dict[str, Any]:
    """Return a copy of ``raw`` with dotted-path ``overrides`` set.

    A path names existing keys only (``duration_s``, ``aircraft.0.speed_mps``,
    ``engagement.jamming``); numeric parts index arrays. Setting a key that does not
    exist raises :class:`ScenarioError`, so a mistyped sweep never runs silently.
    """
    out = copy.deepcopy(raw)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node: Any = out
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            where = ".".join(parts[: i + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise ScenarioError(
                        f"{file}: {where}: override names no such array element "
                        f"(array has {len(node)} entries)"
                    )
                key: Any = int(part)
            elif isinstance(node, dict):
                if part not in node:
                    # A declared key of an optional section may be set although the file omits it.
                    if not declared_path(where):
                        raise ScenarioError(f"{file}: {where}: override names an unknown key")
                    if not last:
                        node[part] = {}
                key = part
            else:
                raise ScenarioError(f"{file}: {where}: override goes below a plain value")
            if last:
                node[key] = value
            else:
                node = node[key]
    return out


def parse_scenario(raw: dict[str, Any], path: Path) -> Scenario:
    """Validate a parsed TOML dict (see :func:`load_scenario`).

    The file is parsed once, here: the core keys into :class:`~uavsim.core.specs.base.ScenarioFile`
    and every registered section into its typed spec (``Scenario.sections``), then the rules
    across sections (group names, aircraft ids, run length) are checked.
    """
    c = Checker(path)
    core_keys = {f.name for f in dataclasses.fields(ScenarioFile)}
    c.unknown_keys(raw, core_keys | set(SECTIONS), "")
    try:
        spec = parse_spec(ScenarioFile, {k: v for k, v in raw.items() if k in core_keys}, "")
    except SectionError as exc:
        raise c.fail(exc.key, exc.reason) from None
    sections: dict[str, Any] = {}
    for sec_name, cls in SECTIONS.items():
        if sec_name not in raw:
            continue
        table = raw[sec_name]
        try:
            if sec_name in ARRAY_SECTIONS:
                if not isinstance(table, list):
                    raise c.fail(
                        sec_name, f"expected an array of tables ([[{sec_name}]]), got {type(table).__name__}"
                    )
                if len(table) > 10_000:
                    raise c.fail(sec_name, f"at most 10000 entries, got {len(table)}")
                items: list[Any] = []
                for i, t in enumerate(table):
                    if not isinstance(t, dict):
                        raise c.fail(f"{sec_name}[{i}]", f"expected a table, got {type(t).__name__}")
                    items.append(parse_spec(cls, t, f"{sec_name}[{i}]"))
                sections[sec_name] = tuple(items)
            else:
                if not isinstance(table, dict):
                    raise c.fail(sec_name, f"expected a table, got {type(table).__name__}")
                sections[sec_name] = parse_spec(cls, table, sec_name)
        except SectionError as exc:
            raise c.fail(exc.key, exc.reason) from None

    known = known_aircraft_types()
    routes = {
        n: RouteSpec(n, np.array([list(w) for w in r.waypoints_enu_m], dtype=float), r.speed_mps, r.loop)
        for n, r in spec.routes.items()
    }
    specs: list[AircraftSpec] = []
    seen: set[int] = set()
    entry_of: dict[int, int] = {}
    for i, a in enumerate(spec.aircraft):
        where = f"aircraft[{i}]"
        if a.type not in known:
            raise c.fail(
                f"{where}.type", f"unknown aircraft type {a.type!r} (known: {', '.join(known) or 'none'})"
            )
        if a.route is not None and a.route not in routes:
            raise c.fail(
                f"{where}.route", f"no route named {a.route!r} (routes: {', '.join(routes) or 'none'})"
            )
        pos = np.asarray(a.position_enu_m, dtype=float)
        offset = np.asarray(a.route_offset_enu_m, dtype=float)
        spacing = np.asarray(a.spacing_enu_m, dtype=float)
        heading = math.radians(a.heading_deg)
        for k in range(a.count):
            uid = a.id if a.id is not None else len(specs) + 1
            if not 1 <= uid <= MAX_AIRCRAFT_ID:
                raise c.fail(f"{where}.id", f"must be within 1..{MAX_AIRCRAFT_ID}, got {uid}")
            if uid in seen:
                raise c.fail(f"{where}.id", f"duplicate aircraft id {uid}")
            seen.add(uid)
            entry_of[uid] = i
            specs.append(
                AircraftSpec(
                    uid,
                    a.type,
                    pos + k * spacing,
                    heading,
                    a.speed_mps,
                    a.route,
                    offset + k * spacing,
                    a.group,
                    a.fuel_fraction,
                )
            )
    sc = Scenario(
        path,
        spec.name if spec.name is not None else path.stem,
        spec.description,
        spec.seed,
        spec.duration_s,
        spec.dt_s,
        spec.guidance_hz,
        spec.log_hz,
        Origin(spec.origin.lat_deg, spec.origin.lon_deg, spec.origin.alt_m),
        tuple(specs),
        routes,
        raw,
        sections,
        spec,
    )
    _check_routes(c, sc, entry_of)
    kinds: dict[str, dict[int, str]] = {}
    for ac in sc.aircraft:
        if ac.group:
            kinds.setdefault(ac.group, {})[ac.id] = ac.type
    for broken in (
        check_mission(sections, set(kinds), {a.id for a in sc.aircraft}),
        check_formations(sections, kinds, sc.duration_s),
    ):
        if broken is not None:
            raise c.fail(*broken)
    return sc


def _check_routes(c: Checker, sc: Scenario, entry_of: dict[int, int]) -> None:
    """Every route an aircraft flies, with its offset, stays inside the accepted extent."""
    for a in sc.aircraft:
        r = sc.route_for(a)
        if r is None:
            continue
        w = r.waypoints_enu_m
        if (
            np.max(np.abs(w[:, :2])) > MAX_RANGE_M
            or np.max(w[:, 2]) > MAX_HEIGHT_M
            or np.min(w[:, 2]) < -MAX_HEIGHT_M
        ):
            raise c.fail(
                f"aircraft[{entry_of[a.id]}].route_offset_enu_m",
                f"aircraft {a.id}: route {a.route!r} plus its offset leaves the accepted extent "
                f"(|e|, |n| <= {MAX_RANGE_M:g} m, |u| <= {MAX_HEIGHT_M:g} m)",
            )
