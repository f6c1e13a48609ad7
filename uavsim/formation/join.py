"""The first join of a formation group in altitude layers.

Until the group has assembled for the first time, every wingman that has not yet
*captured* its slot keeps a layer of height from its near neighbours on its side of the
leader (:meth:`LayeredJoin.apply`): separation while converging comes from the height
order, and the look-ahead deconfliction (:mod:`uavsim.formation.deconflict`) only backs
it up with speed. While joining, the wingmen may climb faster than on the route.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsim.core.state import UAVState
from uavsim.formation.geometry import GuidanceRoute, closest_approach
from uavsim.formation.group import FormationState

#: Layered join: height constraints bind aircraft at most this far apart horizontally
#: (about twice the top speed for the time a layer gap takes to open at the join climb) [m].
LAYER_RADIUS_M = 1500.0
#: Moving air: two captured aircraft pass each other in height freely only when at least
#: this many separation thresholds apart horizontally.
CAPTURED_CLEAR = 1.3
#: Moving air: ... and when they stay so apart over this look-ahead [s] (straight-line
#: closest approach). A captured aircraft may sway 2 capture radii off its slot, so two
#: of them can close sideways while one descends a layer onto its slot height (20-25 s).
CAPTURED_LOOKAHEAD_S = 15.0


class LayeredJoin:
    """The :class:`~uavsim.formation.parts.Joiner` of the layered first join.

    Parameters
    ----------
    separation_m : float
        Separation-monitor threshold [m]: layers are twice it apart.
    enabled : bool
        ``GroupSpec.layered_join`` and a non-zero avoidance radius.
    filter_s : float
        ``FormationParams.decision_filter_s``: the capture test reads the horizontal slot
        error low-passed over this time [s] (0: the raw error).
    """

    def __init__(self, separation_m: float, enabled: bool, filter_s: float = 0.0):
        # Layers twice the threshold apart leave each aircraft half the threshold of
        # height error; a slot is "captured" within half of what the slot spacing leaves
        # over the threshold, so two captured aircraft are always at least the threshold
        # apart horizontally whatever their heights.
        self.layer_m = 2.0 * separation_m
        self._thr = separation_m
        self.enabled = enabled
        self.side: dict[int, float] = {}
        self._captured: dict[int, bool] = {}
        self.filter_s = filter_s
        self._err_f: dict[int, float] = {}
        self.capture_m = 0.0
        self._route_gains: dict[int, Any] = {}
        self._autopilots: Mapping[int, Any] = {}

    def active(self, fs: FormationState) -> bool:
        """True while the group joins for the first time with the layered scheme."""
        return self.enabled and fs.log.assembly_time_s is None

    def raise_climb_limits(
        self, fs: FormationState, autopilots: Mapping[int, Any], climb_mps: float | None
    ) -> None:
        """Faster height changes while joining in layers (``climb_mps`` [m/s]); the route
        gains come back at :meth:`end`. Each wingman's autopilot gets its own copy.

        Not with the moving-air guidance (``ground_speed_tau_s > 0``): a captured wingman
        descending onto its slot at 5 m/s flies steeper than its idle glide, gains 3-4 m/s
        of airspeed the throttle cannot take off, and overruns the slot (formation_demo,
        10 m/s from 270 deg: 34 m past it, 26 m from the leader).
        """
        self._autopilots = autopilots
        if not self.active(fs) or climb_mps is None or fs.params.ground_speed_tau_s > 0.0:
            return
        for m in fs.alive:
            gains = getattr(autopilots[m], "gains", None)
            if m == fs.leader or gains is None or not hasattr(gains, "climb_rate_max_mps"):
                continue
            self._route_gains[m] = gains
            new = dataclasses.replace(gains, climb_rate_max_mps=max(gains.climb_rate_max_mps, climb_mps))
            new.validate()
            autopilots[m].gains = new

    def end(self) -> None:
        """The join is over: every wingman's route climb limit back."""
        if self._route_gains:
            for m, gains in self._route_gains.items():
                self._autopilots[m].gains = gains
            self._route_gains = {}

    def promote(self, uid: int) -> None:
        """A joining wingman takes the lead: back to its own climb limit first."""
        if uid in self._route_gains:
            self._autopilots[uid].gains = self._route_gains.pop(uid)

    def on_relayout(self, fs: FormationState, states: Mapping[int, UAVState]) -> None:
        """New slots: fix the side of each newly slotted member and the capture radius.

        Each member's side of the leader (above / below) is fixed when it is first
        slotted, balanced by height rank (the upper half above the leader), so neither
        stack is taller than half the group's layers.
        """
        new = fs.slots
        fresh = sorted(
            (m for m in new if m != fs.leader and m not in self.side),
            key=lambda m: (float(states[m].pos_enu_m[2]), m),
        )
        for k, m in enumerate(fresh):
            self.side[m] = 1.0 if k >= len(fresh) // 2 else -1.0
        # A member on a new slot keeps its capture flag: the flag follows the slot error
        # (with hysteresis) from the next tick on.
        off = np.array([s.as_array() for s in new.values()])
        if len(off) > 1:
            dxy = off[:, None, :2] - off[None, :, :2]
            dd = np.sqrt(np.einsum("ijk,ijk->ij", dxy, dxy))
            d_min = float(dd[np.triu_indices(len(off), 1)].min())
            self.capture_m = max(0.0, 0.5 * (d_min - self._thr))

    def apply(
        self,
        fs: FormationState,
        wing: list[int],
        states: Mapping[int, UAVState],
        routes: dict[int, GuidanceRoute],
        slot_world: np.ndarray,
        dt_s: float | None = None,
    ) -> None:
        """Height commands of the first join: every aircraft not yet on its slot in its own layer.

        Aim: an aircraft that has not *captured* its slot (horizontal slot error below
        ``capture_m``, with hysteresis) keeps a layer (``layer_m``, twice the separation
        threshold) of height from every other aircraft of its side of the leader that is
        horizontally near (:data:`LAYER_RADIUS_M`), and from the formation's height band.
        Two captured aircraft are at least the threshold apart horizontally (see
        ``capture_m``), so they may pass each other in height freely.

        Sides: the upper half of the wingmen by height at their first slotting join above
        the leader, the lower half below (so neither stack is taller than half the layers).
        On each side, aircraft are taken outward from the band in order of current height:

        * target: the compact stack -- an uncaptured aircraft one layer beyond the
          commands of all inward of it; a captured one at its slot height, or, with an
          uncaptured one inward of it, one layer beyond that one;
        * floor (wins): a layer beyond the current height of every near inward aircraft
          it must keep clear of (uncaptured: also a layer off the band);
        * ceiling: outward motion stops a layer short of every near outward one, so two
          aircraft closer than a layer open the gap by the outer one moving away while
          the inner one waits, rather than both climbing together.

        As slots are captured the stack compacts onto the formation's height; after the
        last capture about two layers remain to descend. While a gap is still opening,
        :meth:`uavsim.formation.deconflict.RightOfWay.hold_back` keeps the aircraft behind from overtaking. The horizontal
        guidance (eqs. 7-10) is untouched: only the route's height changes.
        """
        cap_out = self.capture_m
        cap_in = 0.8 * cap_out
        # In moving air (filter_s > 0) a captured aircraft is released only well off its
        # slot: each release lifts every captured aircraft near it on its side a layer over
        # it, and the climbs and descents of that cascade throw more of them off their
        # slots. Captured aircraft fly as in formation; the deconfliction backs them up.
        cap_rel = cap_out if self.filter_s <= 0.0 else 2.0 * cap_out
        lead_h = float(states[fs.leader].pos_enu_m[2])
        layer = self.layer_m
        y = {m: float(states[m].pos_enu_m[2]) for m in wing}
        slot_h = {m: float(slot_world[i][2]) for i, m in enumerate(wing)}
        for i, m in enumerate(wing):
            e = math.hypot(
                float(states[m].pos_enu_m[0] - slot_world[i][0]),
                float(states[m].pos_enu_m[1] - slot_world[i][1]),
            )
            if self.filter_s > 0.0 and dt_s is not None:
                # Gusts swing a wingman about its slot by more than the capture radius for
                # seconds; a captured aircraft sent back to its layer for each swing climbs
                # out of the formation and never lets it assemble.
                prev = self._err_f.get(m)
                if prev is not None:
                    e = prev + dt_s / (self.filter_s + dt_s) * (e - prev)
                self._err_f[m] = e
            c = self._captured.get(m, False)
            self._captured[m] = (e < cap_in) if not c else (e <= cap_rel)
        dh = [s.d_h_m for s in fs.slots.values()]
        for side in (1.0, -1.0):
            mem = sorted((m for m in wing if self.side.get(m, 1.0) == side), key=lambda m: (side * y[m], m))
            if not mem:
                continue
            # Outward distance from the band edge (the band holds the leader and the slots).
            base = lead_h + (max(dh) if side > 0 else min(dh))
            u = {m: side * (y[m] - base) for m in mem}
            s_u = {m: side * (slot_h[m] - base) for m in mem}
            # Separation constraints only bind aircraft that are horizontally near
            # (within LAYER_RADIUS_M: closing at twice the top speed for the time a layer
            # gap takes to open); the order is re-taken from the current heights every
            # tick, so two aircraft far apart may swap heights.
            xy = np.array([states[m].pos_enu_m[:2] for m in mem])
            dxy = xy[:, None, :] - xy[None, :, :]
            # Python lists: the pair loop below indexes them n^2 times (numpy scalars cost more).
            d2 = np.einsum("ijk,ijk->ij", dxy, dxy)
            near = (d2 < LAYER_RADIUS_M**2).tolist()
            cap_ = [self._captured[m] for m in mem]
            if self.filter_s > 0.0:
                # Moving air: capture is sticky out to twice the capture radius, so two
                # captured aircraft are no longer sure to be the threshold apart sideways; of a
                # pair closer than CAPTURED_CLEAR times the threshold horizontally neither
                # closes on the other in height (the one descending onto its slot waits until
                # the gust sway is over), and neither is pushed away.
                # The test is on the closest approach within CAPTURED_LOOKAHEAD_S, not on the
                # distance now (an aircraft 41 m away and closing at 2 m/s is not clear).
                clear = self._clear(mem, mem, states)
            else:
                clear = None
            # t: the compact stack (a layer beyond the inward aircraft's commands; captured
            # aircraft with no uncaptured one inward of them go to their slot height).
            t: dict[int, float] = {}
            f_all, f_unc = 0.0, -math.inf
            for m in mem:
                if not self._captured[m]:
                    t[m] = f_all + layer
                    f_unc = max(f_unc, t[m])
                else:
                    t[m] = s_u[m] if f_unc == -math.inf else max(s_u[m], f_unc + layer)
                f_all = max(f_all, t[m])
            n_m = len(mem)
            for a in range(n_m):
                m = mem[a]
                # Floor: a layer beyond every near inward aircraft (and, uncaptured, a
                # layer off the formation's band). Ceiling: moving outward stops a layer
                # short of every near outward aircraft; it never pushes inward (that would
                # undo a floor), and the floor wins.
                lo = s_u[m] if cap_[a] else layer
                hi = math.inf
                near_a, cap_a = near[a], cap_[a]
                for b in range(n_m):
                    if b == a or not near_a[b] or (cap_a and cap_[b] and (clear is None or clear[a][b])):
                        continue
                    k = mem[b]
                    if cap_a and cap_[b]:
                        # Captured, not clear (moving air): no closing in height, no push apart.
                        if b < a:
                            lo = max(lo, min(u[k] + layer, u[m]))
                        else:
                            hi = min(hi, max(u[k] - layer, u[m]))
                    elif b < a:
                        lo = max(lo, u[k] + layer)
                    else:
                        hi = min(hi, u[k] - layer)
                t[m] = max(lo, min(t[m], max(u[m], hi)))
            for m in mem:
                h = base + side * t[m]
                if abs(h - slot_h[m]) > 1.0:
                    fs.log.avoidances += 1
                routes[m].set_height(h)
        if self.filter_s > 0.0:
            self._hold_across_sides(wing, states, routes, y)

    def _clear(self, rows: list[int], cols: list[int], states: Mapping[int, UAVState]) -> list[list[bool]]:
        """Moving air: of each pair (row, column), True when their straight-line closest
        horizontal approach within :data:`CAPTURED_LOOKAHEAD_S` is at least
        :data:`CAPTURED_CLEAR` separation thresholds."""
        p_r = np.array([states[m].pos_enu_m[:2] for m in rows])
        p_c = np.array([states[m].pos_enu_m[:2] for m in cols])
        v_r = np.array([states[m].vel_enu_mps[:2] for m in rows])
        v_c = np.array([states[m].vel_enu_mps[:2] for m in cols])
        dp = (p_r[:, None, :] - p_c[None, :, :]).reshape(-1, 2)
        dv = (v_r[:, None, :] - v_c[None, :, :]).reshape(-1, 2)
        dc = closest_approach(dp, dv, CAPTURED_LOOKAHEAD_S)
        d2 = np.einsum("ij,ij->i", dc, dc).reshape(len(rows), len(cols))
        return (d2 >= (CAPTURED_CLEAR * self._thr) ** 2).tolist()

    def _hold_across_sides(
        self,
        wing: list[int],
        states: Mapping[int, UAVState],
        routes: dict[int, GuidanceRoute],
        y: dict[int, float],
    ) -> None:
        """Moving air: two captured aircraft of opposite sides do not close in height unless clear.

        The layers order each side's stack; the two stacks meet at the formation's height
        band, where captured aircraft descend (or climb) onto their slots. Paper scenario 1,
        10 m/s from 60 deg: a captured wingman of the upper side, 41 m sideways from a
        captured one of the lower side and closing at 2 m/s, descended the 56 m onto its slot
        height and the two met at 29.7 m. Of a captured pair not :meth:`_clear`, the upper
        one is held no lower than a layer over the lower one's height (or where it is), the
        lower one no higher than a layer under the upper one's (or where it is).
        """
        up = [m for m in wing if self.side.get(m, 1.0) > 0 and self._captured.get(m, False)]
        dn = [m for m in wing if self.side.get(m, 1.0) < 0 and self._captured.get(m, False)]
        if not up or not dn:
            return
        clear = self._clear(up, dn, states)
        layer = self.layer_m
        for i, m in enumerate(up):
            for j, k in enumerate(dn):
                if clear[i][j]:
                    continue
                lo = min(y[m], y[k] + layer)
                if routes[m].h_cmd_m < lo:
                    routes[m].set_height(lo)
                hi = max(y[k], y[m] - layer)
                if routes[k].h_cmd_m > hi:
                    routes[k].set_height(hi)
