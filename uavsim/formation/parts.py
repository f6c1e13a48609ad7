"""Interfaces of the parts a :class:`uavsim.formation.controller.FormationController` is built from.

The controller owns the tick order and the shared :class:`uavsim.formation.group.FormationState`;
each part behind one of these protocols owns one concern and can be replaced (injected
through the controller's ``parts`` argument) or tested on its own:

* :class:`WingmanGuide` -- the induced routes of eqs. 7-10 with the far / near relay;
* :class:`Joiner` -- the first join in altitude layers;
* :class:`Deconflictor` -- look-ahead right-of-way between close members;
* :class:`Reconfigurer` -- re-slotting (layout, scheduled shape changes, slot heights,
  completion of a reconfiguration);
* :class:`Succession` -- losses, releases and the leader election;
* :class:`AssemblyPhase` -- the leader's assembly orbit, roll-out onto the route and the
  assembled test;
* :class:`SeparationWatch` -- the separation monitor
  (:class:`uavsim.formation.separation.SeparationMonitor`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from uavsim.core.state import Commands, UAVState
from uavsim.formation.geometry import GuidanceRoute, Slot, WingmanGuidance
from uavsim.formation.group import FormationState


class LineTracker(Protocol):
    """What the controller needs from an autopilot (:class:`uavsim.flight.guidance.Autopilot`)."""

    def track_line(
        self,
        state: UAVState,
        a_enu_m: np.ndarray,
        b_enu_m: np.ndarray,
        h_cmd_m: float,
        v_cmd_mps: float,
        dt_s: float,
    ) -> Commands:
        """Inner-loop commands that fly the line ``a -> b``.

        Parameters
        ----------
        state : UAVState
            The aircraft's state.
        a_enu_m, b_enu_m : ndarray (3,)
            Start and end of the line, ENU [m].
        h_cmd_m : float
            Height command [m].
        v_cmd_mps : float
            Speed command [m/s].
        dt_s : float
            Guidance period [s].

        Returns
        -------
        Commands
        """
        ...

    def track_orbit(
        self,
        state: UAVState,
        center_enu_m: np.ndarray,
        radius_m: float,
        ccw: bool,
        h_cmd_m: float,
        v_cmd_mps: float,
        dt_s: float,
    ) -> Commands:
        """Inner-loop commands that fly a circle.

        Parameters
        ----------
        state : UAVState
            The aircraft's state.
        center_enu_m : ndarray (3,)
            Centre, ENU [m].
        radius_m : float
            Radius [m].
        ccw : bool
            Counter-clockwise when True.
        h_cmd_m : float
            Height command [m].
        v_cmd_mps : float
            Speed command [m/s].
        dt_s : float
            Guidance period [s].

        Returns
        -------
        Commands
        """
        ...


class RouteFollower(Protocol):
    """What the controller needs from the leader's route tracker."""

    def update(self, state: UAVState, dt_s: float) -> Commands:
        """Commands that fly the route.

        Parameters
        ----------
        state : UAVState
            The leader's state.
        dt_s : float
            Guidance period [s].

        Returns
        -------
        Commands
        """
        ...


class LinkView(Protocol):
    """What a wingman knows of the others over the datalink (:class:`uavsim.flight.datalink.Datalink`)."""

    def exchange(self, t_s: float, states: Mapping[int, UAVState]) -> None:
        """Run the radios for one tick (idempotent within a tick).

        Parameters
        ----------
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            True states (senders' positions for the range check).
        """
        ...

    def fresh(self, receiver: int, sender: int, t_s: float) -> bool:
        """Whether ``receiver`` holds a state of ``sender`` younger than the staleness age.

        Parameters
        ----------
        receiver, sender : int
            UAV ids.
        t_s : float
            Sim time [s].

        Returns
        -------
        bool
        """
        ...

    def estimate(self, receiver: int, sender: int, t_s: float, stale_ok: bool = False) -> UAVState | None:
        """``sender``'s last state at ``receiver``, dead-reckoned to ``t_s``.

        Parameters
        ----------
        receiver, sender : int
            UAV ids.
        t_s : float
            Sim time [s].
        stale_ok : bool
            Return a stale state too (else None once stale).

        Returns
        -------
        UAVState or None
            None when nothing was received (or stale and not ``stale_ok``).
        """
        ...

    def note_relay_switch(self, uid: int) -> None:
        """Count a reference switch caused by the link.

        Parameters
        ----------
        uid : int
            The wingman that switched.
        """
        ...


class WingmanGuide(Protocol):
    """Induced routes of the wingmen (eqs. 7-10) and their far / near relay."""

    guidance: dict[int, WingmanGuidance]
    transit_dh: dict[int, float]

    def mode(self, uid: int) -> str:
        """Relay mode of a wingman.

        Parameters
        ----------
        uid : int
            Wingman id.

        Returns
        -------
        str
            ``"far"`` or ``"near"``.
        """
        ...

    def reset(self, uid: int) -> None:
        """Forget a member's relay state and d_k ramp (it became the leader).

        Parameters
        ----------
        uid : int
            Member id.
        """
        ...

    def new_slot(self, uid: int) -> None:
        """A wingman got a new slot: form on it again with a fresh d_k ramp.

        Parameters
        ----------
        uid : int
            Wingman id.
        """
        ...

    def set_transit_heights(
        self,
        leader: int,
        slots: Mapping[int, Slot],
        starts: Mapping[int, np.ndarray] | None = None,
        clear_m: float = 0.0,
    ) -> None:
        """Far-mode transit height offsets, distinct per wingman, or re-slot layers.

        Parameters
        ----------
        leader : int
            Leader id (offset 0).
        slots : mapping id -> Slot
            Every member's slot (eq. 9 offsets) [m].
        starts : mapping id -> ndarray (2,), optional
            Where each member is, formation frame ``[D_w, D_f]`` [m]: height layers only
            for the moves that come within ``clear_m`` of each other (moving air).
        clear_m : float
            Clearance between moves [m].
        """
        ...

    def routes(
        self, fs: FormationState, t_s: float, states: Mapping[int, UAVState], wing: list[int], dt_s: float
    ) -> tuple[dict[int, GuidanceRoute], np.ndarray, list[float]]:
        """The wingmen's guidance routes for this tick.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            True states of the group.
        wing : list of int
            Live wingmen, in the order of the returned rows.
        dt_s : float
            Guidance period [s].

        Returns
        -------
        routes : dict id -> GuidanceRoute
        slot_world : ndarray (len(wing), 3)
            True slot positions (eq. 9), ENU [m].
        errors : list of float
            True 3-D slot errors [m].
        """
        ...

    def airspeed_command(self, uid: int, state: UAVState, ground_speed_mps: float) -> float:
        """The airspeed that flies a wingman's route speed (eq. 10) over the ground.

        Parameters
        ----------
        uid : int
            Wingman id.
        state : UAVState
            Its state (navigation estimate).
        ground_speed_mps : float
            Route speed, a ground speed [m/s].

        Returns
        -------
        float
            True airspeed command within the speed band [m/s].
        """
        ...


class Joiner(Protocol):
    """The first join in altitude layers (heights of the wingmen's routes)."""

    layer_m: float
    capture_m: float
    side: dict[int, float]

    def active(self, fs: FormationState) -> bool:
        """Whether the group joins for the first time with the layered scheme.

        Parameters
        ----------
        fs : FormationState
            The group's state.

        Returns
        -------
        bool
        """
        ...

    def on_relayout(self, fs: FormationState, states: Mapping[int, UAVState]) -> None:
        """The slots changed: fix the sides of newly slotted members and the capture radius.

        Parameters
        ----------
        fs : FormationState
            The group's state (with the new slots).
        states : mapping id -> UAVState
            Current states.
        """
        ...

    def end(self) -> None:
        """The join is over: give the wingmen their route climb limits back."""
        ...

    def promote(self, uid: int) -> None:
        """A wingman became the leader: its own climb limit back first.

        Parameters
        ----------
        uid : int
            The new leader.
        """
        ...

    def apply(
        self,
        fs: FormationState,
        wing: list[int],
        states: Mapping[int, UAVState],
        routes: dict[int, GuidanceRoute],
        slot_world: np.ndarray,
        dt_s: float | None = None,
    ) -> None:
        """Set the layered heights on the routes (in place).

        Parameters
        ----------
        fs : FormationState
            The group's state.
        wing : list of int
            Live wingmen (rows of ``slot_world``).
        states : mapping id -> UAVState
            Current states.
        routes : dict id -> GuidanceRoute
            This tick's routes, modified in place.
        slot_world : ndarray (len(wing), 3)
            Slot positions, ENU [m].
        dt_s : float, optional
            Guidance period [s]; passed only with ``decision_filter_s`` > 0 (the capture test
            low-passes the slot errors).
        """
        ...


class Deconflictor(Protocol):
    """Right-of-way between members that will come too close."""

    avoid_m: float

    def apply(
        self,
        fs: FormationState,
        guide: WingmanGuide,
        ids: list[int],
        pos: np.ndarray,
        states: Mapping[int, UAVState],
        routes: dict[int, GuidanceRoute],
        errs: dict[int, float],
        heading_rad: float,
        vertical: bool = True,
    ) -> None:
        """Modify the routes in place so close pairs give way.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        guide : WingmanGuide
            For each wingman's relay mode.
        ids : list of int
            Live members (rows of ``pos``).
        pos : ndarray (len(ids), 3)
            Positions, ENU [m].
        states : mapping id -> UAVState
            Current states.
        routes : dict id -> GuidanceRoute
            This tick's routes, modified in place.
        errs : dict id -> float
            Slot errors [m] (the less formed yields).
        heading_rad : float
            Formation heading, paper convention [rad].
        vertical : bool
            Give way in height (else by speed only).
        """
        ...


class Reconfigurer(Protocol):
    """Re-slotting and the bookkeeping of reconfigurations."""

    def relayout(self, fs: FormationState, states: Mapping[int, UAVState]) -> None:
        """Slot the live members afresh.

        Parameters
        ----------
        fs : FormationState
            The group's state (its slots are replaced).
        states : mapping id -> UAVState
            Current states.
        """
        ...

    def start(self, fs: FormationState, t_s: float, kind: str, detail: str) -> None:
        """Open a reconfiguration.

        Parameters
        ----------
        fs : FormationState
            The group's state (its log gets the entry).
        t_s : float
            Sim time [s].
        kind : str
            ``shape_change``, ``member_lost``, ``leader_lost`` or ``slot_heights``.
        detail : str
            Free text for the summary.
        """
        ...

    def scheduled_changes(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> None:
        """Apply the scheduled shape changes that are due.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            Current states.
        """
        ...

    def set_slot_heights(
        self, fs: FormationState, t_s: float, d_h_m: Mapping[int, float], detail: str
    ) -> None:
        """Move members' slots to new heights D_h (eq. 9) as a reconfiguration.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        d_h_m : mapping id -> float
            New slot heights above the leader [m].
        detail : str
            Free text for the summary.
        """
        ...

    def check_done(self, fs: FormationState, t_s: float, worst_m: float) -> bool:
        """Close the active reconfiguration if every slot error is within tolerance.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        worst_m : float
            Largest slot error this tick [m].

        Returns
        -------
        bool
            True when no reconfiguration is active afterwards.
        """
        ...


class Succession(Protocol):
    """Losses, releases and the choice of a new leader."""

    def release(self, fs: FormationState, uid: int) -> None:
        """A member leaves the group from the next tick.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        uid : int
            Member id.
        """
        ...

    def scripted_losses(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> None:
        """End the aircraft whose scripted loss is due.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            Current states.
        """
        ...

    def handle_losses(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> bool:
        """Drop lost / released members, elect a new leader if needed.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            Current states (a member absent or not ``ok`` is lost).

        Returns
        -------
        bool
            True if any member left.
        """
        ...


class AssemblyPhase(Protocol):
    """The leader's command in each phase and the assembled test."""

    def leader_command(self, fs: FormationState, t_s: float, lead: UAVState, dt_s: float) -> Commands:
        """The leader's command (assembly orbit, then the route).

        Parameters
        ----------
        fs : FormationState
            The group's state (phase and tracker may change).
        t_s : float
            Sim time [s].
        lead : UAVState
            The leader's state.
        dt_s : float
            Guidance period [s].

        Returns
        -------
        Commands
        """
        ...

    def record(self, fs: FormationState, t_s: float, worst_m: float) -> None:
        """Update ``fs.log.assembly_time_s`` from this tick's worst slot error.

        Parameters
        ----------
        fs : FormationState
            The group's state.
        t_s : float
            Sim time [s].
        worst_m : float
            Largest slot error this tick [m].
        """
        ...


class SeparationWatch(Protocol):
    """A separation monitor (:class:`uavsim.formation.separation.SeparationMonitor`)."""

    def update(self, t_s: float, ids: list[int], pos_enu_m: np.ndarray) -> Any:
        """Check one tick.

        Parameters
        ----------
        t_s : float
            Sim time [s].
        ids : list of int
            Live members (rows of ``pos_enu_m``).
        pos_enu_m : ndarray (len(ids), 3)
            Positions, ENU [m].

        Returns
        -------
        Any
            The monitor's new events (ignored by the controller).
        """
        ...
