"""The mission sections of a scenario: ``[mission]``, ``[threats]``, ``[[targets]]``,
``[engagement]`` and ``[[events]]`` -> :class:`MissionSpec`.

Schema (ENU metres about the scenario origin, seconds, m/s, degrees where named)::

    [mission]
    rcs_m2 = 0.5                 # blue UAV radar cross-section seen by red radars
    v_min_mps = 34.0             # ETA speed band (eq. 5), both types
    v_max_mps = 50.0
    transit_speed_mps = 38.0     # formation leader on the transit route
    release_range_m = 250.0      # striker releases this close to its target (horizontal)
    home_radius_m = 600.0        # a UAV this close to its base has returned
    strike_deadline_s = 3000.0   # T_s: latest coordinated arrival (eq. 5)
    eta_rule = "min_cost"        # or "earliest" (eq. 6)
    boldness = 0.6               # satisficing boldness b (< 1 admits the lone-target case)
    jammer_boldness = 0.45       # b for the jammer -> radar allocation (EW aircraft stand off,
                                 # so they may accept costlier routes to reach every radar)
    jammers_per_radar = 2        # target demand of each radar for class-A jammers
    jammer_standoff_m = 14000.0  # jamming station distance from its radar
    jammer_orbit_radius_m = 900.0
    fuel_reserve_factor = 1.3    # go home when fuel < factor x fuel needed to get home
    c_fuel = 1.0                 # eq. 1-2 weights C_f [cu/m], C [cu/s], C_h [cu/s]
    c_low = 1.0
    c_high = 20.0
    allocator = "satisficing"    # baselines: "greedy" (same sets, greedy assignment), "nearest"
    coordination = "eta"         # "none": no arrival coordination, strikers fly at transit speed
    munitions = 1                # weapons each striker (class B) carries; > 1 enables re-attack
    bda_delay_s = 20.0           # battle-damage assessment: wait this long after a release
                                 # before a missed target is re-allocated (re-attack)
    commit_window_s = 60.0       # a striker this close to its coordinated arrival keeps its
                                 # target when strikers are re-allocated
    stack_join_m = 0.0           # strikers keep their layer until this far before the target
                                 # (0: the planner's height profile)

    [mission.planner]            # decision.planning limits and search settings
    leg_m = 2000.0
    min_leg_m = 1000.0
    max_turn_deg = 60.0
    max_climb_deg = 5.0
    z_min_m = 300.0
    z_max_m = 4000.0
    w_threat = 5.0
    weapon_buffer_m = 0.0        # plan as if weapon sites reached this much farther (0: r_max)

    [[mission.groups]]           # one per formation group
    group = "blue1"
    ingress_point_enu_m = [..]   # IP: the group splits here
    base_enu_m = [..]            # optional; default: the group's launch centroid
    munitions = 2                # optional; the group's strikers carry this many (default:
                                 # mission.munitions)

    [[threats.radars]]   id, position_enu_m, detect_range_m (for rcs_ref_m2, default 1), horizon
    [[threats.weapons]]  id, position_enu_m, r_min_m, r_max_m, alt_max_m, pk_per_shot, reload_s
    [[threats.no_fly]]   id, polygon_enu_m = [[e, n], ...], z_min_m, z_max_m
    [[threats.weather]]  id, polygon_enu_m or center_enu_m + radius_m, z_min_m, z_max_m, weight

    [[targets]]          id, position_enu_m, value, demand

    [engagement]
    jamming = true       # class-A jammers radiate on station
    rate_hz = 5.0
    dwell_s = 2.0
    p_kill_weapon = 0.7
    jammer_erp_w = 300.0
    jammer_bandwidth_hz = 50e6

    [[events]]           # scheduled world changes
    t_s = 600.0
    kind = "popup_threat"        # with a radar = {...} or weapon = {...} table (as above)
    #   or no_fly = {...}        # a no-fly zone closed in flight (hard)
    # kind = "kill", uav = 5     # scripted loss of UAV 5 (tests, what-if studies)

The keys, their units, defaults and bounds are declared once, in
:mod:`uavsim.core.specs.mission`, and listed in ``docs/scenario-reference.md``; the loader
parses and validates them (one-line :class:`~uavsim.core.errors.ScenarioError` naming file,
key and reason). This module turns the parsed sections into the controller's
:class:`MissionSpec` (SI units, :mod:`decision` objects); it never reads the raw file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from decision.threats import NoFlyZone, Radar, ThreatField, WeaponSite
from uavsim.core.scenario import Scenario
from uavsim.core.specs.mission import MissionSection, ThreatsSection


@dataclass(frozen=True)
class PlannerSpec:
    """Planner limits and settings (see :mod:`decision.planning`), SI."""

    leg_m: float = 2000.0
    min_leg_m: float = 1000.0
    max_turn_rad: float = math.radians(60.0)
    max_climb_rad: float = math.radians(5.0)
    z_min_m: float = 300.0
    z_max_m: float = 4000.0
    w_threat: float = 5.0
    weapon_buffer_m: float = 0.0  # routes planned with r_max + this [m] (0: the true envelopes)


@dataclass(frozen=True)
class GroupMission:
    """A formation group's mission: where it splits (IP) and where it goes home."""

    group: str
    ingress_point_enu_m: np.ndarray
    base_enu_m: np.ndarray | None = None
    munitions: int | None = None  # per striker of the group (None: MissionSpec.munitions)


@dataclass(frozen=True)
class TargetSpec:
    """A red ground target: value and how many strikers it needs (demand)."""

    id: str
    pos_enu_m: np.ndarray
    value: float = 1.0
    demand: int = 1


@dataclass(frozen=True)
class EngagementSpec:
    """Engagement-model settings (see :mod:`uavsim.mission.engagement`)."""

    jamming: bool = True
    rate_hz: float = 5.0
    dwell_s: float = 2.0
    p_kill_weapon: float = 0.7
    jammer_erp_w: float = 300.0
    jammer_bandwidth_hz: float = 50e6
    default_reload_s: float = 10.0
    reload_s: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class ScheduledEvent:
    """A world change at sim time ``t_s``: a pop-up threat or a scripted loss."""

    t_s: float
    kind: str
    radar: Radar | None = None
    weapon: WeaponSite | None = None
    no_fly: NoFlyZone | None = None
    uav: int | None = None


@dataclass(frozen=True)
class MissionSpec:
    """Everything the mission controller needs beyond the core scenario."""

    rcs_m2: float
    v_min_mps: float
    v_max_mps: float
    transit_speed_mps: float
    release_range_m: float
    home_radius_m: float
    strike_deadline_s: float
    eta_rule: str
    boldness: float
    jammer_boldness: float
    jammers_per_radar: int
    jammer_standoff_m: float
    jammer_orbit_radius_m: float
    fuel_reserve_factor: float
    c_fuel: float
    c_low: float
    c_high: float
    planner: PlannerSpec
    groups: tuple[GroupMission, ...]
    threats: ThreatField
    targets: tuple[TargetSpec, ...]
    engagement: EngagementSpec
    events: tuple[ScheduledEvent, ...]
    allocator: str = "satisficing"  # satisficing | greedy | nearest (baselines)
    coordination: str = "eta"  # eta | none (baseline)
    munitions: int = 1  # weapons per striker; more than one anywhere enables re-attack
    bda_delay_s: float = 20.0  # battle-damage assessment delay after a release [s]
    commit_window_s: float = 60.0  # a striker this close to its t_a keeps its target [s]
    stack_join_m: float = 0.0  # strikers keep their layer until this far before the target [m]

    @property
    def reattack(self) -> bool:
        """Re-attack missed targets: some striker carries more than one munition."""
        return self.munitions > 1 or any((g.munitions or 0) > 1 for g in self.groups)


def has_mission(sc: Scenario) -> bool:
    """True when the scenario declares a ``[mission]`` section."""
    return sc.section("mission") is not None


def parse_mission(sc: Scenario) -> MissionSpec:
    """The controller's mission spec from the scenario's parsed mission sections.

    The loader has validated every key and cross-section rule; this only converts
    (degrees to radians, defaults that depend on the run, :mod:`decision` threat objects).
    """
    m: MissionSection = sc.section("mission")
    if m is None:
        raise KeyError(f"{sc.path.name}: no [mission] section")
    threats_spec: ThreatsSection = sc.section("threats") or ThreatsSection()
    threats = threats_spec.threat_field()
    p = m.planner
    planner = PlannerSpec(
        leg_m=p.leg_m,
        min_leg_m=p.min_leg_m,
        max_turn_rad=math.radians(p.max_turn_deg),
        max_climb_rad=math.radians(p.max_climb_deg),
        z_min_m=p.z_min_m,
        z_max_m=p.z_max_m,
        w_threat=p.w_threat,
        weapon_buffer_m=p.weapon_buffer_m,
    )
    groups = tuple(
        GroupMission(
            g.group,
            np.asarray(g.ingress_point_enu_m, dtype=float),
            None if g.base_enu_m is None else np.asarray(g.base_enu_m, dtype=float),
            g.munitions,
        )
        for g in m.groups
    )
    targets = tuple(
        TargetSpec(t.id, np.asarray(t.position_enu_m, dtype=float), t.value, t.demand)
        for t in sc.section("targets") or ()
    )
    e = sc.section("engagement")
    engagement = EngagementSpec(reload_s=tuple(weapon_reloads(sc).items()))
    if e is not None:
        engagement = EngagementSpec(
            jamming=e.jamming,
            rate_hz=e.rate_hz,
            dwell_s=e.dwell_s,
            p_kill_weapon=e.p_kill_weapon,
            jammer_erp_w=e.jammer_erp_w,
            jammer_bandwidth_hz=e.jammer_bandwidth_hz,
            default_reload_s=e.default_reload_s,
            reload_s=engagement.reload_s,
        )
    events = []
    for i, ev in enumerate(sc.section("events") or ()):
        if ev.kind == "kill":
            events.append(ScheduledEvent(ev.t_s, ev.kind, uav=ev.uav))
        elif ev.radar is not None:
            events.append(ScheduledEvent(ev.t_s, ev.kind, radar=ev.radar.radar()))
        elif ev.weapon is not None:
            events.append(ScheduledEvent(ev.t_s, ev.kind, weapon=ev.weapon.site()))
        else:
            events.append(ScheduledEvent(ev.t_s, ev.kind, no_fly=ev.no_fly.zone(i)))
    return MissionSpec(
        rcs_m2=m.rcs_m2,
        v_min_mps=m.v_min_mps,
        v_max_mps=m.v_max_mps,
        transit_speed_mps=m.transit_speed_mps,
        release_range_m=m.release_range_m,
        home_radius_m=m.home_radius_m,
        strike_deadline_s=m.strike_deadline_s if m.strike_deadline_s is not None else sc.duration_s,
        eta_rule=m.eta_rule,
        boldness=m.boldness,
        jammer_boldness=m.jammer_boldness,
        jammers_per_radar=m.jammers_per_radar,
        jammer_standoff_m=m.jammer_standoff_m,
        jammer_orbit_radius_m=m.jammer_orbit_radius_m,
        fuel_reserve_factor=m.fuel_reserve_factor,
        c_fuel=m.c_fuel,
        c_low=m.c_low,
        c_high=m.c_high,
        planner=planner,
        groups=groups,
        threats=threats,
        targets=targets,
        engagement=engagement,
        events=tuple(sorted(events, key=lambda e: e.t_s)),
        allocator=m.allocator,
        coordination=m.coordination,
        munitions=m.munitions,
        bda_delay_s=m.bda_delay_s,
        commit_window_s=m.commit_window_s,
        stack_join_m=m.stack_join_m,
    )


def weapon_reloads(sc: Scenario) -> dict[str, float]:
    """``reload_s`` of every weapon site in ``[[threats.weapons]]`` that sets one."""
    t = sc.section("threats")
    return {w.id: w.reload_s for w in (t.weapons if t is not None else ()) if w.reload_s is not None}
