"""The parts a :class:`~uavsim.mission.controller.MissionController` is assembled from.

Each part is declared here as a :class:`typing.Protocol` and injected into the controller,
so a test (or another allocator, planner, coordination rule ...) can stand in for it:

* :class:`RoutePlanner` - route planning and re-planning for the mission (sparse A*, decision.planning);
* :class:`Allocator` - satisficing allocation of strikers to targets and jammers to radars
  (decision.allocation), the split re-match, re-allocation on events;
* :class:`ArrivalCoordinator` - coordinated time of arrival (decision.eta, eqs. 1-6) and the
  in-flight speed schedule that holds it;
* :class:`EngagementModel` - the engagement model (radars, weapons, strikes; uavsim.mission.engagement);
* :class:`FormationGroup` / :class:`FormationFactory` - one formation group's controller
  (uavsim.formation), as the mission uses it;
* :class:`OperatorHandler` - what the mission does on one operator (GCS) command.

Frames and units: ENU metres about the scenario origin, sim seconds, m/s, radians.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from decision.planning import PlannerConfig, PlatformLimits, Route
from decision.threats import Radar, ThreatField, WeaponSite
from uavsim.core.state import Commands, UAVState
from uavsim.flight.fleet import Member
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.engagement import EngagedUAV, EngagementEvent
from uavsim.mission.state import GroupState, TargetState, Task

#: (uid, position ENU [m], heading [rad]) of a UAV offered to an allocation.
Candidate = tuple[int, np.ndarray, float]


class RoutePlanner(Protocol):
    """Plans and re-plans the mission's routes in the current threat picture."""

    @property
    def replans(self) -> int:
        """Re-plans made so far."""
        ...

    def limits(self, m: Member, course_rad: float | None = None) -> PlatformLimits:
        """Platform limits of one UAV.

        Parameters
        ----------
        m : Member
            The UAV (its fuel sets the range limit).
        course_rad : float, optional
            Course of the route to be planned [rad, ENU from east, CCW] for the range in
            the forecast wind; None = any course.

        Returns
        -------
        PlatformLimits
            Turn [rad], climb/dive [rad], altitude band [m] and range [m] limits.
        """
        ...

    def range_m(self, m: Member, course_rad: float | None = None) -> float:
        """Ground range on the fuel left, keeping the reserve (still-air range in still air).

        Parameters
        ----------
        m : Member
            The UAV.
        course_rad : float, optional
            Course flown [rad, ENU from east, CCW] in the forecast wind; None = any course.

        Returns
        -------
        float
            Range [m] (inf when the airframe declares no cruise fuel flow).
        """
        ...

    def config(self) -> PlannerConfig:
        """Planner settings.

        Returns
        -------
        PlannerConfig
            Leg length [m], threat weight, RCS [m^2].
        """
        ...

    def plan(
        self, m: Member, start: np.ndarray, heading: float, goal: np.ndarray, *, why: str, quiet: bool = False
    ) -> Route | None:
        """Plan a route for one UAV.

        Parameters
        ----------
        m : Member
            The UAV.
        start, goal : ndarray, shape (3,)
            ENU [m]; heights are clamped into the planner's altitude band.
        heading : float
            Heading at ``start`` [rad, paper convention].
        why : str
            Reason, for the log.
        quiet : bool
            Do not log a successful plan.

        Returns
        -------
        Route or None
            The route; None (reason logged) when none is found.
        """
        ...

    def replan(self, m: Member, previous: Route | None, tracker: RouteTracker, why: str) -> Route | None:
        """Re-plan the rest of a UAV's route from where it is.

        Parameters
        ----------
        m : Member
            The UAV (its current state is the start).
        previous : Route or None
            The route being flown (re-used where it can be).
        tracker : RouteTracker
            Its tracker; the goal is the last waypoint.
        why : str
            Reason, for the log.

        Returns
        -------
        Route or None
            The new route; None (reason logged) when it cannot re-plan.
        """
        ...

    def touches(self, old: ThreatField, tracker: RouteTracker, st: UAVState) -> bool:
        """Whether the current threat picture adds exposure to the rest of a route.

        Parameters
        ----------
        old : ThreatField
            The picture before the change.
        tracker : RouteTracker
            The route being flown.
        st : UAVState
            The UAV's state (ENU m).

        Returns
        -------
        bool
            True when the rest of the route gains exposure or enters a no-fly zone.
        """
        ...


class Allocator(Protocol):
    """Assigns strikers to targets and jammers to radars."""

    @property
    def info(self) -> dict[str, Any]:
        """The last striker allocation (``summary.allocation``)."""
        ...

    @property
    def jammer_info(self) -> dict[str, Any]:
        """The last jammer allocation."""
        ...

    def allocate_jammers(self, cands: list[Candidate], *, reason: str) -> dict[int, str]:
        """Assign jammers to radars and give each its station (on its task).

        Parameters
        ----------
        cands : list of (uid, position ENU [m], heading [rad])
            The class-A UAVs offered.
        reason : str
            For the log.

        Returns
        -------
        dict
            uid -> radar id.
        """
        ...

    def allocate_strikers(
        self, cands: list[Candidate], *, reason: str, targets: list[TargetState] | None = None
    ) -> dict[int, str]:
        """Assign strikers to standing targets; tasks and targets are updated.

        Parameters
        ----------
        cands : list of (uid, position ENU [m], heading [rad])
            The class-B UAVs offered.
        reason : str
            For the log.
        targets : list of TargetState, optional
            Only these targets (default: every standing target; an empty list: none, so
            nothing is assigned).

        Returns
        -------
        dict
            uid -> target id.
        """
        ...

    def rematch(self, g: GroupState, states: Mapping[int, UAVState]) -> None:
        """At the split: re-match a group's jammers to stations and strikers to targets.

        Parameters
        ----------
        g : GroupState
            The group splitting.
        states : mapping
            uid -> current state (ENU m).
        """
        ...


class ArrivalCoordinator(Protocol):
    """Coordinated time of arrival over a target (eqs. 1-6) and its speed schedule."""

    def coordinate(self, tid: str) -> None:
        """Fix the arrival time over a target among its live strikers and set their speeds.

        Parameters
        ----------
        tid : str
            Target id.
        """
        ...

    def hold_speed(self, task: Task, tracker: RouteTracker, pos_enu_m: np.ndarray, t_s: float) -> None:
        """Set the speed that brings a striker to the release circle at its ``t_a``.

        Parameters
        ----------
        task : Task
            The striker's task (``t_a`` absolute sim time [s]).
        tracker : RouteTracker
            Its tracker (``speed_override_mps`` is set [m/s]).
        pos_enu_m : ndarray, shape (3,)
            Its position, ENU [m].
        t_s : float
            Sim time now [s].
        """
        ...


class EngagementModel(Protocol):
    """The engagement model as the mission uses it (:class:`uavsim.mission.engagement.Engagement`)."""

    def step(self, t_s: float, uavs: Mapping[int, EngagedUAV]) -> list[EngagementEvent]:
        """Advance radars, weapons and strikes.

        Parameters
        ----------
        t_s : float
            Sim time [s].
        uavs : mapping
            uid -> what the model needs of each live UAV.

        Returns
        -------
        list of EngagementEvent
            What happened in this step.
        """
        ...

    def add_threats(self, radars: Sequence[Radar] = (), weapons: Sequence[WeaponSite] = ()) -> None:
        """Add pop-up threats.

        Parameters
        ----------
        radars : sequence of Radar
        weapons : sequence of WeaponSite
        """
        ...

    def jamming_factors(self, uavs: Mapping[int, EngagedUAV], *, mainlobe: bool = False) -> dict[str, float]:
        """Detection-range factor of each radar under the given jammers.

        Parameters
        ----------
        uavs : mapping
            uid -> jammer UAV (position ENU m, jammer on).
        mainlobe : bool
            Jam in the main lobe (else the side lobes).

        Returns
        -------
        dict
            radar id -> range factor in (0, 1].
        """
        ...

    def rearm(self, uav_id: int) -> None:
        """Let a UAV release again on its next pass (re-attack).

        Parameters
        ----------
        uav_id : int
        """
        ...


class FormationGroup(Protocol):
    """One formation group's controller, as the mission drives it (eqs. 7-10 inside)."""

    @property
    def leader(self) -> int:
        """Id of the group's leader."""
        ...

    @property
    def phase(self) -> str:
        """The group's own phase; ``"route"`` once it flies the transit route."""
        ...

    @property
    def slots(self) -> Mapping[int, Any]:
        """Each wingman's slot."""
        ...

    @property
    def tracker(self) -> Any:
        """The leader's route follower (``waypoints``, ``done``, ``set_route``)."""
        ...

    @property
    def slot_height_rate_mps(self) -> float | None:
        """Fastest change of a wingman's slot height [m/s]; None: new heights at once."""
        ...

    def commands(self, t_s: float, states: Mapping[int, UAVState], dt_s: float) -> dict[int, Commands]:
        """Commands for the group's members this tick.

        Parameters
        ----------
        t_s : float
            Sim time [s].
        states : mapping
            uid -> state (ENU m).
        dt_s : float
            Guidance period [s].

        Returns
        -------
        dict
            uid -> inner-loop commands.
        """
        ...

    def set_slot_heights(self, t_s: float, d_h_m: Mapping[int, float], detail: str) -> None:
        """Set slot heights relative to the leader (D_h of eq. 9).

        Parameters
        ----------
        t_s : float
            Sim time [s].
        d_h_m : mapping
            wingman uid -> height above the leader [m].
        detail : str
            Reason, for the formation log.
        """
        ...

    def release(self, uid: int) -> None:
        """Let a member leave the group; it is no longer commanded.

        Parameters
        ----------
        uid : int
        """
        ...

    def summary(self) -> dict[str, Any]:
        """The group's summary block.

        Returns
        -------
        dict
            ``summary.formation[<group>]``.
        """
        ...


class FormationFactory(Protocol):
    """Builds the formation group controller for one group."""

    def __call__(
        self,
        formation: Any,
        autopilots: Mapping[int, Any],
        tracker: RouteTracker,
        kill: Callable[[int, str], None],
        link: Any = None,
    ) -> FormationGroup: ...


class OperatorHandler(Protocol):
    """The mission's response to one operator command on UAV ``uid``; True when handled."""

    def __call__(self, uid: int, why: str, **params: Any) -> bool: ...
