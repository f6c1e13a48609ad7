"""Assembly of a formation group: the leader's orbit, its roll-out onto the route, "assembled".

While ``assembling`` the leader orbits the assembly point at the assembly speed
(``Autopilot.track_orbit``) and the wingmen chase their slots. The group is *assembled*
once every wingman has been within ``formed_tol_m`` of its slot for ``hold_s`` (without an
assembly: the reconfiguration tolerance, no hold); the leader then rolls out of the orbit
onto the route as soon as its heading points at the route's next waypoint.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uavsim.core.frames import wrap_pi
from uavsim.core.state import Commands, UAVState
from uavsim.formation.group import AssemblySpec, FormationState
from uavsim.formation.preview import min_feasible_orbit_radius, orbit_slot_speed_range
from uavsim.formation.shapes import shape_offsets

#: Moving-air guidance (``ground_speed_tau_s > 0``) rolls out of the orbit with the course at
#: most this far off the route [rad]. At the 10 deg default, formation_demo in 10 m/s wind
#: from 270 deg (50 m/s over the ground) rolled out 10 deg off, the leader took the error out
#: in 3 s, and the rear row, 180 m back, was thrown 45 m sideways into its neighbours (11 m).
MOVING_AIR_EXIT_TOL_RAD = math.radians(2.0)


class OrbitAssembly:
    """The :class:`~uavsim.formation.parts.AssemblyPhase` of a group.

    Parameters
    ----------
    autopilots : mapping id -> autopilot
        For the leader's ``track_orbit``.
    hand_over : callable or None
        ``hand_over(old_tracker, leader_id, start_enu_m) -> tracker``: at the roll-out the
        route's current leg starts at the leader (optional: without it the tracker flies on).
    next_waypoint : callable or None
        ``next_waypoint(tracker) -> ndarray (3,)``: times the roll-out (without it the
        leader leaves as soon as the group is assembled).
    """

    def __init__(
        self,
        autopilots: Mapping[int, Any],
        hand_over: Callable[[Any, int, np.ndarray], Any] | None,
        next_waypoint: Callable[[Any], np.ndarray] | None,
    ):
        self._autopilots = autopilots
        self._hand_over = hand_over
        self._next_waypoint = next_waypoint
        self._formed_since: float | None = None

    @staticmethod
    def orbit_note(fs: FormationState) -> str | None:
        """A note for an assembly orbit the shape cannot fly formed (None if it can).

        On a circle the outer slots move faster and the inner slower than the leader; if
        they leave the wingmen's speed envelope the group never counts as assembled and
        only leaves the orbit at ``timeout_s``. A note, not an error: the run still flies.
        """
        asm = fs.group.assembly
        if asm is None:
            return None
        off = shape_offsets(fs.shape, len(fs.group.members))
        p = fs.params
        lo, hi = orbit_slot_speed_range(off, asm.speed_mps, asm.radius_m, asm.direction)
        if lo >= p.v_min_mps and hi <= p.v_max_mps:
            return None
        need = min_feasible_orbit_radius(off, asm.speed_mps, asm.direction, p.v_min_mps, p.v_max_mps)
        return (
            f"assembly orbit infeasible for a {len(off)}-ship {fs.shape.shape}: on the "
            f"{asm.radius_m:.0f} m orbit at {asm.speed_mps:.0f} m/s the slots need {lo:.1f}-{hi:.1f} m/s, "
            f"outside the wingmen's {p.v_min_mps:.0f}-{p.v_max_mps:.0f} m/s; the group will not assemble "
            "and leaves at timeout_s"
            + (f" (radius_m >= {math.ceil(need / 100.0) * 100:.0f} m would do)" if need is not None else "")
        )

    def leader_command(self, fs: FormationState, t_s: float, lead: UAVState, dt_s: float) -> Commands:
        """The leader's command: the assembly orbit until assembled (or timed out) and
        heading for the route, then the route tracker."""
        asm = fs.group.assembly
        if fs.phase == "assembling" and asm is not None:
            ready = fs.log.assembly_time_s is not None or t_s >= asm.timeout_s
            if ready and self._heading_ok(fs, lead, asm):
                fs.phase = "route"
                fs.log.route_start_s = t_s
                if self._hand_over is not None:
                    # Roll out straight at the next waypoint: the route's current leg starts
                    # here, so the formation is not dragged through an intercept turn.
                    fs.tracker = self._hand_over(fs.tracker, fs.leader, lead.pos_enu_m.copy())
            else:
                return self._autopilots[fs.leader].track_orbit(
                    lead,
                    asm.point_enu_m,
                    asm.radius_m,
                    asm.direction > 0,
                    float(asm.point_enu_m[2]),
                    asm.speed_mps,
                    dt_s,
                )
        return fs.tracker.update(lead, dt_s)

    def _heading_ok(self, fs: FormationState, lead: UAVState, asm: AssemblySpec) -> bool:
        if self._next_waypoint is None:
            return True
        wp = np.asarray(self._next_waypoint(fs.tracker), dtype=float)
        brg = math.atan2(wp[1] - lead.pos_enu_m[1], wp[0] - lead.pos_enu_m[0])
        tol = asm.exit_heading_tol_rad
        if fs.params.ground_speed_tau_s > 0.0:
            tol = min(tol, MOVING_AIR_EXIT_TOL_RAD)
        return abs(wrap_pi(brg - lead.course_rad)) <= tol

    def record(self, fs: FormationState, t_s: float, worst_m: float) -> None:
        """Set ``fs.log.assembly_time_s`` once the worst slot error [m] has stayed below the
        formed tolerance for the hold time."""
        log = fs.log
        if log.assembly_time_s is not None:
            return
        asm = fs.group.assembly
        tol = asm.formed_tol_m if asm is not None else fs.group.reconfig_tol_m
        hold = asm.hold_s if asm is not None else 0.0
        if worst_m < tol:
            if self._formed_since is None:
                self._formed_since = t_s
            if t_s - self._formed_since >= hold:
                log.assembly_time_s = self._formed_since
        else:
            self._formed_since = None
