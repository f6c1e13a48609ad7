"""Reconfiguration and succession of a formation group.

:class:`Reslotting` re-slots the survivors with least total motion
(:func:`uavsim.formation.shapes.layout`) after a loss or a scheduled shape change, moves
slot heights on request, and times every reconfiguration until the slot errors are back
within tolerance. :class:`LeaderSuccession` notices lost and released members and, when
the leader is gone, elects the survivor nearest its slot, who takes over the route where
it was (the ``hand_over`` callback).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationError, slot_error_components
from uavsim.formation.group import FormationState, Reconfig
from uavsim.formation.parts import Joiner, WingmanGuide
from uavsim.formation.preview import turn_rate_preview
from uavsim.formation.shapes import choose_leader, layout

#: A scheduled shape change in moving air waits for a leader's turn that begins within this
#: time [s] (about the moves' descent or climb to their layers), sampled every
#: ``TURN_CLEAR_STEP_S`` [s].
TURN_CLEAR_S = 30.0
TURN_CLEAR_STEP_S = 2.5


def _formed_in_moving_air(fs: FormationState) -> bool:
    """The group has assembled and flies the moving-air guidance (the layered re-slots and
    the wait for the leader's turn are theirs; still air never uses them)."""
    return fs.params.ground_speed_tau_s > 0.0 and fs.log.assembly_time_s is not None


class Reslotting:
    """The :class:`~uavsim.formation.parts.Reconfigurer` of a group.

    Parameters
    ----------
    guide : WingmanGuide
        Told of new slots (fresh d_k ramp) and given the far-mode transit heights.
    joiner : Joiner
        Told of new slots (layer sides, capture radius).
    """

    def __init__(self, guide: WingmanGuide, joiner: Joiner, changes: list[Any], clear_m: float = 0.0):
        self._guide = guide
        self._joiner = joiner
        #: Moving air: moves closer than this are flown on different height layers [m].
        self.clear_m = clear_m
        self._pending = list(changes)
        self.active: Reconfig | None = None

    def relayout(self, fs: FormationState, states: Mapping[int, UAVState]) -> None:
        """Slot the live members afresh (least total motion from where they are)."""
        lead = states[fs.leader]
        pos = {m: states[m].pos_enu_m for m in fs.alive}
        new = layout(fs.shape, fs.leader, fs.alive, fs.group.kinds, pos, lead.course_rad)
        for m, s in new.items():
            if m != fs.leader and fs.slots.get(m) != s:
                self._guide.new_slot(m)
        fs.slots.clear()
        fs.slots.update(new)
        self._joiner.on_relayout(fs, states)
        if _formed_in_moving_air(fs):
            # Height layers only for the moves that cross
            starts = {}
            for m in fs.alive:
                # where m is from the leader: ahead and to the left -> D_w (right), D_f (back)
                ahead, left, _ = slot_error_components(lead.pos_enu_m, states[m].pos_enu_m, lead.course_rad)
                starts[m] = np.array([-left, -ahead])
            self._guide.set_transit_heights(fs.leader, new, starts=starts, clear_m=self.clear_m)
        else:
            self._guide.set_transit_heights(fs.leader, new)

    def start(self, fs: FormationState, t_s: float, kind: str, detail: str) -> None:
        """Open a reconfiguration of ``kind`` at ``t_s`` [s] (it supersedes an open one)."""
        self.active = Reconfig(kind, t_s, detail=detail)
        fs.log.reconfigs.append(self.active)

    def scheduled_changes(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> None:
        """Apply every scheduled shape change that is due at ``t_s`` [s].

        In moving air, a formed group's change that falls due while the leader flies a
        fillet turn, or within ``TURN_CLEAR_S`` before one, starts when the turn ends: the
        re-slot layers test the members' moves as straight segments in the formation frame,
        which a turning leader rotates under them (formation_demo, wind from 340 deg: the
        change at 850 s met the turn there, and two members given one layer closed to 28.8 m).
        """
        if self._pending and t_s >= self._pending[0].t_s and self._defer(fs, states):
            return
        while self._pending and t_s >= self._pending[0].t_s:
            ch = self._pending.pop(0)
            fs.shape = ch.shape
            self.start(fs, t_s, "shape_change", f"-> {ch.shape.shape}")
            self.relayout(fs, states)

    @staticmethod
    def _defer(fs: FormationState, states: Mapping[int, UAVState]) -> bool:
        """True while a due shape change waits for the leader's turn: one flown now or one
        that begins within :data:`TURN_CLEAR_S` (the moves' first part, reaching their
        layers, would fall in it)."""
        if not _formed_in_moving_air(fs):
            return False
        lead = states.get(fs.leader)
        if lead is None:
            return False
        if getattr(fs.tracker, "in_turn", False):
            return True
        for k in range(int(TURN_CLEAR_S / TURN_CLEAR_STEP_S) + 1):
            omega = turn_rate_preview(fs.tracker, lead, k * TURN_CLEAR_STEP_S)
            if omega is None:
                return False  # not a route tracker: no turns known
            if omega != 0.0:
                return True
        return False

    def set_slot_heights(
        self, fs: FormationState, t_s: float, d_h_m: Mapping[int, float], detail: str
    ) -> None:
        """Move members' slots to new heights D_h [m] (eq. 9) as a reconfiguration."""
        changed = False
        for m, dh in d_h_m.items():
            slot = fs.slots.get(m)
            if m != fs.leader and slot is not None and slot.d_h_m != dh:
                fs.slots[m] = dataclasses.replace(slot, d_h_m=float(dh))
                changed = True
        if changed and (self.active is None or self.active.kind != "slot_heights"):
            self.start(fs, t_s, "slot_heights", detail)

    def check_done(self, fs: FormationState, t_s: float, worst_m: float) -> bool:
        """Close the active reconfiguration once the worst slot error is within
        ``reconfig_tol_m``; True if none is active afterwards."""
        if self.active is not None and worst_m < fs.group.reconfig_tol_m:
            self.active.t_done_s = t_s
            self.active = None
        return self.active is None


class LeaderSuccession:
    """The :class:`~uavsim.formation.parts.Succession` of a group.

    Parameters
    ----------
    reslot : Reslotting
        Re-slots the survivors and opens the reconfiguration.
    guide : WingmanGuide
        The new leader's wingman state is reset.
    joiner : Joiner
        A joining wingman that takes the lead gets its own climb limit back.
    hand_over : callable or None
        ``hand_over(old_tracker, leader_id, start_enu_m) -> tracker`` (required to survive
        the loss of a leader).
    apply_gains : callable
        Re-applies the group's leader / wingman gain settings after a new leader.
    kill : callable or None
        ``kill(id, reason)`` for scripted losses.
    """

    def __init__(
        self,
        reslot: Reslotting,
        guide: WingmanGuide,
        joiner: Joiner,
        hand_over: Callable[[Any, int, Any], Any] | None,
        apply_gains: Callable[[], None],
        kill: Callable[[int, str], None] | None,
        losses: list[tuple[float, int]],
    ):
        self._reslot = reslot
        self._guide = guide
        self._joiner = joiner
        self._hand_over = hand_over
        self._apply_gains = apply_gains
        self._kill = kill
        self._losses = list(losses)
        self.released: set[int] = set()

    def release(self, fs: FormationState, uid: int) -> None:
        """Member ``uid`` leaves the group from the next tick."""
        if uid in fs.alive:
            self.released.add(uid)

    def scripted_losses(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> None:
        """End every aircraft whose scripted loss is due (through ``kill``)."""
        while self._losses and t_s >= self._losses[0][0]:
            _, uid = self._losses.pop(0)
            if self._kill is not None and uid in states and states[uid].status == "ok":
                self._kill(uid, f"scripted loss (formation group {fs.group.name!r})")

    def handle_losses(self, fs: FormationState, t_s: float, states: Mapping[int, UAVState]) -> bool:
        """Drop lost and released members; a lost leader is succeeded. True if any left."""
        alive = [m for m in fs.alive if m in states and states[m].status == "ok" and m not in self.released]
        lost = [m for m in fs.alive if m not in alive]
        if not lost:
            return False
        fs.alive = alive
        if not alive:
            return True
        if fs.leader in lost:
            old = fs.leader
            fs.leader = choose_leader(
                alive, fs.group.kinds, {m: fs.slots[m].as_array() for m in alive}, fs.group.kinds[old]
            )
            fs.log.leaders.append((t_s, fs.leader))
            if self._hand_over is None:
                raise FormationError(
                    f"group {fs.group.name!r}: leader {old} lost and no hand_over "
                    "was given to pass the route to a new leader"
                )
            fs.tracker = self._hand_over(fs.tracker, fs.leader, states[fs.leader].pos_enu_m.copy())
            self._guide.reset(fs.leader)
            self._joiner.promote(fs.leader)
            self._apply_gains()
            self._reslot.start(fs, t_s, "leader_lost", f"leader {old} lost, {fs.leader} leads")
        else:
            self._reslot.start(fs, t_s, "member_lost", f"member(s) {lost} lost")
        self._reslot.relayout(fs, states)
        return True
