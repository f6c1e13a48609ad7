"""Typed specs of the mission sections: ``[mission]`` (with ``[mission.planner]`` and
``[[mission.groups]]``), ``[threats]``, ``[[targets]]``, ``[engagement]`` and ``[[events]]``.

The loader parses them once; :func:`uavsim.mission.spec.parse_mission` turns them into the
controller's :class:`~uavsim.mission.spec.MissionSpec` (SI units, :mod:`decision` objects).
Rules that need the rest of the scenario (group names, aircraft ids) are checked by
:func:`check_mission` when the scenario is loaded.

Planner bounds (issue 16): ``leg_m`` >= 200 m and ``min_leg_m`` >= 100 m; with ``leg_m =
min_leg_m = 1`` a 2 s run planned for minutes. The grid a plan searches grows as
(extent / leg_m)^2, which :mod:`uavsim.core.guard` bounds per run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from decision.errors import InvalidInput
from decision.threats import NoFlyZone, Radar, ThreatField, WeaponSite, WeatherZone
from uavsim.core.sections import register
from uavsim.core.specs.base import _POS, MAX_AIRCRAFT_ID, MAX_DURATION_S, MAX_RANGE_M, Vec3

_POSITIVE = {"min": 0.0, "min_exclusive": True}
_Z = {"unit": "m", "min": -1e9, "max": 1e9}
Polygon = tuple[tuple[float, float], ...]
_POLY = {"unit": "m", "min_items": 3, "max_items": 1000, **_POS}


def _decision(build: Any) -> Any:
    """Run a :mod:`decision` constructor; its InvalidInput becomes a ValueError for the loader."""
    try:
        return build()
    except InvalidInput as exc:
        raise ValueError(str(exc)) from None


@dataclass(frozen=True)
class PlannerSection:
    """``[mission.planner]``: decision.planning limits and search settings."""

    leg_m: float = field(
        default=2000.0,
        metadata={"unit": "m", "min": 200.0, "max": 1e5, "doc": "Planner grid step (leg length)."},
    )
    min_leg_m: float = field(
        default=1000.0, metadata={"unit": "m", "min": 100.0, "max": 1e5, "doc": "Shortest leg; <= leg_m."}
    )
    max_turn_deg: float = field(
        default=60.0, metadata={"unit": "deg", **_POSITIVE, "max": 180.0, "doc": "Largest turn between legs."}
    )
    max_climb_deg: float = field(
        default=5.0, metadata={"unit": "deg", **_POSITIVE, "max": 45.0, "doc": "Steepest climb (and dive)."}
    )
    z_min_m: float = field(
        default=300.0, metadata={"unit": "m", "min": -500.0, "max": 20_000.0, "doc": "Lowest planned height."}
    )
    z_max_m: float = field(
        default=4000.0, metadata={"unit": "m", **_POSITIVE, "max": 20_000.0, "doc": "Highest planned height."}
    )
    w_threat: float = field(
        default=5.0, metadata={"min": 0.0, "max": 1e4, "doc": "Weight of threat exposure against distance."}
    )
    weapon_buffer_m: float = field(
        default=0.0,
        metadata={
            "unit": "m",
            "min": 0.0,
            "max": 20_000.0,
            "doc": "Routes are planned as if every weapon site reached this much farther (r_max + "
            "buffer; the engagement keeps the true r_max). 0: the true envelopes, whose cost falls "
            "to zero at r_max, so a cheapest route may ride the edge.",
        },
    )

    def __post_init__(self) -> None:
        if self.leg_m < self.min_leg_m:
            raise ValueError(f"leg_m: must be >= min_leg_m ({self.min_leg_m}), got {self.leg_m}")
        if self.z_min_m >= self.z_max_m:
            raise ValueError(f"z_min_m: must be below z_max_m ({self.z_max_m}), got {self.z_min_m}")


@dataclass(frozen=True)
class GroupSection:
    """``[[mission.groups]]``: a formation group's ingress point and home."""

    group: str = field(metadata={"doc": "Group name (the aircraft's group)."})
    ingress_point_enu_m: Vec3 = field(metadata={"unit": "m", **_POS, "doc": "IP: the group splits here."})
    base_enu_m: Vec3 | None = field(
        default=None, metadata={"unit": "m", **_POS, "doc": "Home.", "default_doc": "launch centroid"}
    )
    munitions: int | None = field(
        default=None,
        metadata={
            "min": 1,
            "max": 16,
            "doc": "Weapons each striker of the group carries (re-attack when > 1).",
            "default_doc": "mission.munitions",
        },
    )


@register("mission")
@dataclass(frozen=True)
class MissionSection:
    """``[mission]``: the cooperative mission (allocation, planning, ETA, eqs. 1-6)."""

    groups: tuple[GroupSection, ...] = field(
        metadata={"min_items": 1, "max_items": 250, "doc": "One entry per formation group."}
    )
    rcs_m2: float = field(
        default=0.5, metadata={"unit": "m^2", **_POSITIVE, "max": 1e3, "doc": "Blue UAV radar cross-section."}
    )
    v_min_mps: float = field(
        default=34.0,
        metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "ETA speed band low end (eq. 5)."},
    )
    v_max_mps: float = field(
        default=50.0,
        metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "ETA speed band high end (eq. 5)."},
    )
    transit_speed_mps: float = field(
        default=38.0, metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "Leader speed on transit."}
    )
    release_range_m: float = field(
        default=250.0, metadata={"unit": "m", **_POSITIVE, "max": 1e5, "doc": "Striker release distance."}
    )
    home_radius_m: float = field(
        default=600.0,
        metadata={"unit": "m", **_POSITIVE, "max": 1e5, "doc": "Returned when this close to base."},
    )
    strike_deadline_s: float | None = field(
        default=None,
        metadata={
            "unit": "s",
            **_POSITIVE,
            "max": MAX_DURATION_S,
            "doc": "T_s: latest coordinated arrival (eq. 5).",
            "default_doc": "duration_s",
        },
    )
    eta_rule: str = field(
        default="min_cost",
        metadata={"choices": ("min_cost", "earliest"), "doc": "Arrival-time rule (eq. 6)."},
    )
    boldness: float = field(
        default=0.6, metadata={**_POSITIVE, "max": 100.0, "doc": "Satisficing boldness b (strike)."}
    )
    jammer_boldness: float = field(
        default=0.45, metadata={**_POSITIVE, "max": 100.0, "doc": "Satisficing boldness b (jammer -> radar)."}
    )
    jammers_per_radar: int = field(
        default=2, metadata={"min": 0, "max": 64, "doc": "Jammers each radar demands."}
    )
    jammer_standoff_m: float = field(
        default=14000.0,
        metadata={"unit": "m", **_POSITIVE, "max": MAX_RANGE_M, "doc": "Jamming station distance."},
    )
    jammer_orbit_radius_m: float = field(
        default=900.0, metadata={"unit": "m", **_POSITIVE, "max": 1e5, "doc": "Jamming station orbit radius."}
    )
    fuel_reserve_factor: float = field(
        default=1.3, metadata={**_POSITIVE, "max": 100.0, "doc": "Go home when fuel < factor x fuel home."}
    )
    c_fuel: float = field(
        default=1.0, metadata={"unit": "cu/m", **_POSITIVE, "max": 1e6, "doc": "C_f (eqs. 1-2)."}
    )
    c_low: float = field(
        default=1.0, metadata={"unit": "cu/s", **_POSITIVE, "max": 1e6, "doc": "C (eqs. 1-2)."}
    )
    c_high: float = field(
        default=20.0, metadata={"unit": "cu/s", **_POSITIVE, "max": 1e6, "doc": "C_h (eqs. 1-2)."}
    )
    planner: PlannerSection = field(default_factory=PlannerSection, metadata={"doc": "Planner settings."})
    allocator: str = field(
        default="satisficing",
        metadata={
            "choices": ("satisficing", "greedy", "nearest"),
            "doc": "Task allocation: the paper's satisficing decision, or a baseline (issue 15).",
        },
    )
    coordination: str = field(
        default="eta",
        metadata={
            "choices": ("eta", "none"),
            "doc": "Arrival coordination (eqs. 1-6), or none: strikers fly at transit speed (baseline).",
        },
    )
    munitions: int = field(
        default=1,
        metadata={"min": 1, "max": 16, "doc": "Weapons each striker carries; > 1 enables re-attack."},
    )
    bda_delay_s: float = field(
        default=20.0,
        metadata={
            "unit": "s",
            "min": 0.0,
            "max": 3600.0,
            "doc": "Battle-damage assessment delay after a release.",
        },
    )

    commit_window_s: float = field(
        default=60.0,
        metadata={
            "unit": "s",
            "min": 0.0,
            "max": 3600.0,
            "doc": "A striker this close to its coordinated arrival keeps its target when strikers "
            "are re-allocated (0: never held).",
        },
    )
    stack_join_m: float = field(
        default=0.0,
        metadata={
            "unit": "m",
            "min": 0.0,
            "max": 100000.0,
            "doc": "A striker keeps its own layer until this far (along its route) before its "
            "target, then climbs or descends to its stack level over the target (0: the "
            "planner's height profile, the level changing over the whole route).",
        },
    )

    def __post_init__(self) -> None:
        if self.v_min_mps >= self.v_max_mps:
            raise ValueError(f"v_min_mps: must be below v_max_mps ({self.v_max_mps}), got {self.v_min_mps}")
        names = [g.group for g in self.groups]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"groups: group {dup[0]!r} has two entries")


@dataclass(frozen=True)
class RadarSection:
    """A radar (``[[threats.radars]]`` or a pop-up event's ``radar``)."""

    id: str = field(metadata={"doc": "Unique threat id."})
    position_enu_m: Vec3 = field(metadata={"unit": "m", **_POS, "doc": "Antenna position."})
    detect_range_m: float = field(
        metadata={"unit": "m", **_POSITIVE, "max": MAX_RANGE_M, "doc": "Detection range against rcs_ref_m2."}
    )
    rcs_ref_m2: float = field(
        default=1.0, metadata={"unit": "m^2", **_POSITIVE, "max": 1e3, "doc": "Reference RCS."}
    )
    horizon: bool = field(default=False, metadata={"doc": "Cap the range at the 4/3-earth radar horizon."})
    weight: float = field(default=1.0, metadata={"min": 0.0, "max": 1e4, "doc": "Peak cost density."})

    def radar(self) -> Radar:
        """The :class:`decision.threats.Radar`."""
        return _decision(
            lambda: Radar(
                tuple(self.position_enu_m),
                self.detect_range_m,
                self.rcs_ref_m2,
                self.weight,
                self.horizon,
                self.id,
            )
        )

    def __post_init__(self) -> None:
        self.radar()


@dataclass(frozen=True)
class WeaponSection:
    """A weapon site (``[[threats.weapons]]`` or a pop-up event's ``weapon``)."""

    id: str = field(metadata={"doc": "Unique threat id."})
    position_enu_m: Vec3 = field(metadata={"unit": "m", **_POS, "doc": "Site position."})
    r_max_m: float = field(metadata={"unit": "m", **_POSITIVE, "max": MAX_RANGE_M, "doc": "Maximum range."})
    alt_max_m: float = field(metadata={"unit": "m", **_POSITIVE, "max": 1e5, "doc": "Highest target height."})
    pk_per_shot: float = field(metadata={"min": 0.0, "max": 1.0, "doc": "Kill probability of one shot."})
    r_min_m: float = field(
        default=0.0, metadata={"unit": "m", "min": 0.0, "max": MAX_RANGE_M, "doc": "Minimum range."}
    )
    reload_s: float | None = field(
        default=None,
        metadata={
            "unit": "s",
            **_POSITIVE,
            "max": 1e4,
            "doc": "Reload time.",
            "default_doc": "engagement.default_reload_s",
        },
    )
    weight: float = field(default=1.0, metadata={"min": 0.0, "max": 1e4, "doc": "Peak cost density."})

    def __post_init__(self) -> None:
        if not self.r_min_m < self.r_max_m:
            raise ValueError(f"r_min_m: must be in [0, r_max_m = {self.r_max_m}), got {self.r_min_m}")
        self.site()

    def site(self) -> WeaponSite:
        """The :class:`decision.threats.WeaponSite`."""
        return _decision(
            lambda: WeaponSite(
                tuple(self.position_enu_m),
                self.r_min_m,
                self.r_max_m,
                self.alt_max_m,
                self.pk_per_shot,
                self.weight,
                self.id,
            )
        )


@dataclass(frozen=True)
class NoFlySection:
    """A no-fly zone (``[[threats.no_fly]]`` or a pop-up event's ``no_fly``)."""

    polygon_enu_m: Polygon = field(metadata={**_POLY, "doc": "Vertices [e, n]."})
    z_min_m: float = field(default=-1e9, metadata={**_Z, "doc": "Floor."})
    z_max_m: float = field(default=1e9, metadata={**_Z, "doc": "Ceiling."})
    id: str | None = field(default=None, metadata={"doc": "Zone id.", "default_doc": "nfz<index>"})

    def __post_init__(self) -> None:
        if self.z_min_m >= self.z_max_m:
            raise ValueError(f"z_min_m: must be below z_max_m ({self.z_max_m}), got {self.z_min_m}")
        self.zone(0)

    def zone(self, index: int) -> NoFlyZone:
        """The :class:`decision.threats.NoFlyZone` (``id`` defaults to ``nfz<index>``)."""
        poly = [[float(x), float(y)] for x, y in self.polygon_enu_m]
        return _decision(lambda: NoFlyZone(poly, self.z_min_m, self.z_max_m, self.id or f"nfz{index}"))


@dataclass(frozen=True)
class WeatherSection:
    """``[[threats.weather]]``: a bad-weather volume, a polygon or a circle."""

    z_min_m: float = field(metadata={**_Z, "doc": "Floor."})
    z_max_m: float = field(metadata={**_Z, "doc": "Ceiling; > z_min_m."})
    polygon_enu_m: Polygon | None = field(
        default=None, metadata={**_POLY, "doc": "Vertices [e, n] (or a circle)."}
    )
    center_enu_m: tuple[float, ...] | None = field(
        default=None,
        metadata={"unit": "m", "min_items": 2, "max_items": 3, **_POS, "doc": "Circle centre [e, n(, u)]."},
    )
    radius_m: float | None = field(
        default=None, metadata={"unit": "m", **_POSITIVE, "max": MAX_RANGE_M, "doc": "Circle radius."}
    )
    weight: float = field(default=0.5, metadata={"min": 0.0, "max": 1e4, "doc": "Cost density inside."})
    id: str | None = field(default=None, metadata={"doc": "Zone id.", "default_doc": "wx<index>"})

    def __post_init__(self) -> None:
        if (self.polygon_enu_m is None) == (self.center_enu_m is None):
            raise ValueError("give exactly one of polygon_enu_m or center_enu_m + radius_m")
        if self.center_enu_m is not None and self.radius_m is None:
            raise ValueError("radius_m: missing required key (a circle needs center_enu_m and radius_m)")
        if self.polygon_enu_m is not None and self.radius_m is not None:
            raise ValueError("radius_m: only with center_enu_m")
        if self.z_min_m >= self.z_max_m:
            raise ValueError(f"z_min_m: must be below z_max_m ({self.z_max_m}), got {self.z_min_m}")
        self.zone(0)

    def zone(self, index: int) -> WeatherZone:
        """The :class:`decision.threats.WeatherZone` (``id`` defaults to ``wx<index>``)."""
        poly = None if self.polygon_enu_m is None else [[float(x), float(y)] for x, y in self.polygon_enu_m]
        center = None if self.center_enu_m is None else [float(v) for v in self.center_enu_m[:2]]
        return _decision(
            lambda: WeatherZone(
                self.z_min_m,
                self.z_max_m,
                poly,
                center,
                self.radius_m if center is not None else None,
                self.weight,
                self.id or f"wx{index}",
            )
        )


@register("threats")
@dataclass(frozen=True)
class ThreatsSection:
    """``[threats]``: the red threat field."""

    radars: tuple[RadarSection, ...] = field(default=(), metadata={"max_items": 1000, "doc": "Radars."})
    weapons: tuple[WeaponSection, ...] = field(
        default=(), metadata={"max_items": 1000, "doc": "Weapon sites."}
    )
    no_fly: tuple[NoFlySection, ...] = field(default=(), metadata={"max_items": 1000, "doc": "No-fly zones."})
    weather: tuple[WeatherSection, ...] = field(
        default=(), metadata={"max_items": 1000, "doc": "Weather zones."}
    )

    def __post_init__(self) -> None:
        ids = [r.id for r in self.radars] + [s.id for s in self.weapons]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"duplicate threat id {dup[0]!r}")
        self.threat_field()

    def threat_field(self) -> ThreatField:
        """The :class:`decision.threats.ThreatField`."""
        return _decision(
            lambda: ThreatField(
                tuple(r.radar() for r in self.radars),
                tuple(w.site() for w in self.weapons),
                tuple(z.zone(i) for i, z in enumerate(self.no_fly)),
                tuple(z.zone(i) for i, z in enumerate(self.weather)),
            )
        )


@register("targets", array=True)
@dataclass(frozen=True)
class TargetSection:
    """``[[targets]]``: a red ground target."""

    id: str = field(metadata={"doc": "Unique target id."})
    position_enu_m: Vec3 = field(metadata={"unit": "m", **_POS, "doc": "Position."})
    value: float = field(
        default=1.0, metadata={**_POSITIVE, "max": 1e6, "doc": "Value (allocation benefit)."}
    )
    demand: int = field(default=1, metadata={"min": 1, "max": 64, "doc": "Strikers it needs."})


@register("engagement")
@dataclass(frozen=True)
class EngagementSection:
    """``[engagement]``: the engagement model (uavsim.mission.engagement)."""

    jamming: bool = field(default=True, metadata={"doc": "Class-A jammers radiate on station."})
    rate_hz: float = field(
        default=5.0, metadata={"unit": "Hz", **_POSITIVE, "max": 20.0, "doc": "Update rate."}
    )
    dwell_s: float = field(
        default=2.0, metadata={"unit": "s", "min": 0.0, "max": 3600.0, "doc": "Track dwell."}
    )
    p_kill_weapon: float = field(
        default=0.7, metadata={"min": 0.0, "max": 1.0, "doc": "Striker kill probability."}
    )
    jammer_erp_w: float = field(
        default=300.0, metadata={"unit": "W", **_POSITIVE, "max": 1e7, "doc": "Jammer ERP."}
    )
    jammer_bandwidth_hz: float = field(
        default=50e6, metadata={"unit": "Hz", **_POSITIVE, "max": 1e11, "doc": "Jammer noise bandwidth."}
    )
    default_reload_s: float = field(
        default=10.0,
        metadata={"unit": "s", **_POSITIVE, "max": 1e4, "doc": "Reload of sites without reload_s."},
    )


@register("events", array=True)
@dataclass(frozen=True)
class EventSection:
    """``[[events]]``: a scheduled world change: a pop-up threat or a scripted loss."""

    kind: str = field(metadata={"choices": ("popup_threat", "kill"), "doc": "What happens."})
    t_s: float = field(
        metadata={"unit": "s", "min": 0.0, "max": 1e9, "doc": "When (past the end of the run: never)."}
    )
    radar: RadarSection | None = field(default=None, metadata={"doc": "popup_threat: a radar."})
    weapon: WeaponSection | None = field(default=None, metadata={"doc": "popup_threat: a weapon site."})
    no_fly: NoFlySection | None = field(default=None, metadata={"doc": "popup_threat: a no-fly zone."})
    uav: int | None = field(
        default=None, metadata={"min": 1, "max": MAX_AIRCRAFT_ID, "doc": "kill: the aircraft id."}
    )

    def __post_init__(self) -> None:
        given = [k for k in ("radar", "weapon", "no_fly") if getattr(self, k) is not None]
        if self.kind == "popup_threat":
            if len(given) != 1:
                raise ValueError(
                    "a popup_threat needs exactly one of radar = {...}, weapon = {...} or no_fly = {...}"
                )
            if self.uav is not None:
                raise ValueError("uav: only for kind = 'kill'")
            if self.weapon is not None and self.weapon.reload_s is not None:
                raise ValueError("weapon: reload_s: a pop-up weapon site uses engagement.default_reload_s")
        else:
            if given:
                raise ValueError(f"{given[0]}: only for kind = 'popup_threat'")
            if self.uav is None:
                raise ValueError("uav: missing required key (kind = 'kill' needs the aircraft id)")


def check_mission(sections: dict[str, Any], groups: set[str], ids: set[int]) -> tuple[str, str] | None:
    """Cross-section rules of the mission sections: ``(key, reason)`` of the first broken one, or None.

    Parameters
    ----------
    sections : dict
        Parsed sections by name.
    groups : set of str
        Group names of the scenario's aircraft.
    ids : set of int
        The aircraft ids.
    """
    m = sections.get("mission")
    if m is None:
        return None
    for i, g in enumerate(m.groups):
        if g.group not in groups:
            return (
                f"mission.groups[{i}].group",
                f"no aircraft in group {g.group!r} (groups: {', '.join(sorted(groups)) or 'none'})",
            )
    missing = sorted(groups - {g.group for g in m.groups})
    if missing:
        return "mission.groups", f"group {missing[0]!r} has aircraft but no mission entry"
    targets = sections.get("targets") or ()
    if not targets:
        return "targets", "a mission needs at least one target"
    tids = [t.id for t in targets]
    if len(set(tids)) != len(tids):
        return "targets", f"duplicate target id in {tids}"
    for i, ev in enumerate(sections.get("events") or ()):
        if ev.kind == "kill" and ev.uav not in ids:
            return f"events[{i}].uav", f"no aircraft with id {ev.uav}"
    return None
