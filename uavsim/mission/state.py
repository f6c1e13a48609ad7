"""The mission's shared bookkeeping: tasks, groups, targets, and the inputs read once.

Every mission part (:mod:`uavsim.mission.interfaces`) works on one :class:`MissionContext`:
what each UAV is doing (:class:`Task`), each formation group (:class:`GroupState`) and each
target (:class:`TargetState`), the current threat picture and the log. The scenario is read
in one place only, :func:`mission_inputs`; no part looks at the scenario again.

Frames and units: ENU metres about the scenario origin, sim seconds, m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from decision.planning import Route
from decision.threats import ThreatField
from uavsim.core.aircraft import uav_class
from uavsim.core.scenario import Scenario, ScenarioError
from uavsim.flight.fleet import Fleet, Member
from uavsim.flight.guidance import RouteTracker
from uavsim.formation.spec import parse_formations
from uavsim.mission.spec import MissionSpec

if TYPE_CHECKING:
    from uavsim.mission.interfaces import FormationGroup

#: After the split each UAV of a group flies its own altitude layer, this far apart [m]
#: (alternately above and below the transit altitude, the leader on it): strikers
#: converging on one target, or paths crossing as the group fans out, never share a level.
LAYER_M = 40.0

#: Vertical spacing of the strikers arriving together over one target [m].
TARGET_STACK_M = 45.0

LogFn = Callable[[float, str, str, "int | None", "dict | None"], None]
RouteFn = Callable[[int, np.ndarray], None]


@dataclass
class Task:
    """What one UAV is doing in the mission."""

    uid: int
    cls: str
    group: str
    base: np.ndarray
    phase: str = "formation"  # formation | hold | ingress | station | egress | done
    role: str = "reserve"  # jammer | striker | reserve
    target: str | None = None  # striker's target id
    radar: str | None = None  # jammer's radar id
    station: np.ndarray | None = None
    route: Route | None = None
    tracker: RouteTracker | None = None
    t_a: float | None = None  # coordinated arrival time (absolute sim time) [s]
    released: bool = False
    loiter_until: float | None = None  # holding orbit before the run-in (ETA loiter option) [s]
    hold_point: np.ndarray | None = None
    flown_since_plan_m: float = 0.0
    leaving: bool = False  # an operator or the fuel check sent it home: not a strike candidate
    munitions: int = 1  # weapons left (a striker releases one per pass)
    wave: int = 0  # which attack wave on its target it flies (0: the first strike)
    coordination: int = 0  # which arrival coordination of its target it flies (TargetState.coordinations)
    relocating: bool = False  # a jammer flying from its station to a moved one: it jams on the way
    # (target, wave, coordination, t_s) of the strike it was freed from when that target fell:
    # its crossing of that release circle soon after is still its arrival (report only)
    freed_from: tuple[str, int, int, float] | None = None


@dataclass
class GroupState:
    """One formation group while it flies together."""

    name: str
    members: list[int]
    ip: np.ndarray
    base: np.ndarray
    controller: FormationGroup
    phase: str = "formation"  # formation | split
    opened: bool = False  # slots moved onto the post-split altitude layers
    split_t: float | None = None
    transit_route: Route | None = None


@dataclass
class TargetState:
    """A red target's bookkeeping for the summary."""

    id: str
    pos: np.ndarray
    value: float
    demand: int
    assigned: list[int] = field(default_factory=list)
    ever_assigned: list[int] = field(default_factory=list)  # every striker sent to it, in order
    arrivals: dict[int, float] = field(default_factory=dict)  # flown first crossing of the release circle [s]
    destroyed_t: float | None = None
    t_a: float | None = None
    eta_rule: str | None = None
    wave: int = 0  # re-attack waves sent so far
    wave_arrivals: dict[int, dict[int, float]] = field(default_factory=dict)  # wave -> uid -> t [s]
    wave_t_a: dict[int, float] = field(default_factory=dict)  # wave -> coordinated t_a [s]
    bda_at: float | None = None  # battle-damage assessment due at this time [s]
    coordinations: int = 0  # arrival coordinations (eqs. 1-6) run on this target so far
    # uid -> coordination flown, for ``arrivals`` (wave 0): a re-attack must not overwrite it
    arrival_coordination: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class GroupInputs:
    """What the mission needs to know of one formation group, read from the scenario once."""

    name: str
    members: tuple[int, ...]
    formation: Any  # the group's formation spec (uavsim.formation.spec), handed to the formation part
    leader: int
    start_enu_m: np.ndarray  # where the transit route starts (assembly point, else the leader) [m]
    ip_enu_m: np.ndarray
    base_enu_m: np.ndarray
    munitions: int = 1  # per striker of the group


@dataclass(frozen=True)
class MissionInputs:
    """Everything the mission reads from the scenario, read in one place (:func:`mission_inputs`)."""

    groups: tuple[GroupInputs, ...]
    uav_class: dict[int, str]
    separation_threshold_m: float
    weapon_reload_s: dict[str, float]
    guidance_hz: float


def mission_inputs(sc: Scenario, spec: MissionSpec, fleet: Fleet) -> MissionInputs:
    """Read the scenario for the mission: groups, UAV classes, separation threshold, reloads.

    Raises
    ------
    ScenarioError
        A mission group with no ``[[formations]]`` table.
    """
    gspecs = {g.name: g for g in parse_formations(sc)}
    vals = [
        g.separation_m if g.separation_m is not None else 0.5 * g.shape.nominal_spacing_m
        for g in gspecs.values()
    ]
    groups = []
    for gm in spec.groups:
        members = tuple(sorted(a.id for a in sc.aircraft if a.group == gm.group))
        centroid = np.mean([fleet.members[u].spec.position_enu_m for u in members], axis=0)
        base = gm.base_enu_m if gm.base_enu_m is not None else centroid
        gspec = gspecs.get(gm.group)
        if gspec is None:
            raise ScenarioError(
                f"{sc.path.name}: formations: group {gm.group!r} has a mission "
                "entry but no [[formations]] table"
            )
        lead = fleet.members[gspec.leader]
        start = gspec.assembly.point_enu_m if gspec.assembly is not None else lead.spec.position_enu_m
        groups.append(
            GroupInputs(
                gm.group,
                members,
                gspec,
                gspec.leader,
                start,
                np.asarray(gm.ingress_point_enu_m, float),
                np.asarray(base, float),
                gm.munitions if gm.munitions is not None else spec.munitions,
            )
        )
    return MissionInputs(
        groups=tuple(groups),
        uav_class={a.id: uav_class(a.type) or "A" for a in sc.aircraft},  # from the airframe metadata
        separation_threshold_m=min(vals) if vals else 20.0,
        weapon_reload_s=dict(spec.engagement.reload_s),
        guidance_hz=sc.guidance_hz,
    )


class MissionContext:
    """The mission's shared state, handed to every part.

    Parameters
    ----------
    spec : MissionSpec
    inputs : MissionInputs
    fleet : Fleet
    log : callable
        ``log(t_s, kind, text, uav_id, data)``.
    on_route : callable
        ``on_route(uav_id, waypoints)`` when a UAV's planned route changes.
    """

    def __init__(self, spec: MissionSpec, inputs: MissionInputs, fleet: Fleet, log: LogFn, on_route: RouteFn):
        self.spec, self.inputs, self.fleet = spec, inputs, fleet
        self.log_fn = log
        self.on_route = on_route
        self.field: ThreatField = spec.threats
        self.t_s = 0.0
        self.tasks: dict[int, Task] = {}
        self.groups: dict[str, GroupState] = {}
        self.layer_alt: dict[int, float] = {}
        self.targets = {
            t.id: TargetState(t.id, np.asarray(t.pos_enu_m, float), t.value, t.demand) for t in spec.targets
        }
        self.losses: list[dict[str, Any]] = []
        self.striker_rank: dict[int, int] = {}
        self._planning: tuple[ThreatField, ThreatField] | None = None

    def planning_field(self) -> ThreatField:
        """The threat field routes and pair costs are planned on: :attr:`field` itself, or with
        ``spec.planner.weapon_buffer_m`` > 0 a copy whose weapon sites reach that much farther
        (r_max + buffer [m]), so a cheapest route keeps off the true envelope's edge. The
        engagement always uses :attr:`field`."""
        buffer = self.spec.planner.weapon_buffer_m
        if buffer <= 0.0 or not self.field.weapons:
            return self.field
        if self._planning is None or self._planning[0] is not self.field:
            weapons = tuple(replace(w, r_max_m=w.r_max_m + buffer) for w in self.field.weapons)
            self._planning = (self.field, replace(self.field, weapons=weapons))
        return self._planning[1]

    def log(self, kind: str, text: str, uav_id: int | None = None, data: dict | None = None) -> None:
        """Log an event at the current sim time."""
        self.log_fn(self.t_s, kind, text, uav_id, data)

    def member(self, uid: int) -> Member:
        return self.fleet.members[uid]

    def alive(self, uid: int) -> bool:
        return self.fleet.members[uid].alive

    def strike_alt(self) -> float:
        """Mean IP altitude: the level strikes and jamming stations are planned at [m]."""
        return float(np.mean([g.ip[2] for g in self.groups.values()]))

    def ip_positions(self, cls: str) -> list[tuple[int, np.ndarray, float]]:
        """(uid, planned position at the IP, heading there) of every class-``cls`` UAV."""
        out = []
        for g in self.groups.values():
            r = g.transit_route
            hd = math.atan2(*(r.waypoints[-1, 1::-1] - r.waypoints[-2, 1::-1])) if r is not None else 0.0
            for u in g.members:
                if self.tasks[u].cls == cls:
                    out.append((u, g.ip, hd))
        return out

    def in_envelope(self, pos: np.ndarray, margin_m: float = 0.0) -> bool:
        """Inside (or within ``margin_m`` of) any weapon site's horizontal envelope."""
        return any(
            float(np.hypot(*(pos[:2] - np.asarray(w.pos_enu_m, float)[:2]))) < w.r_max_m + margin_m
            for w in self.field.weapons
        )
