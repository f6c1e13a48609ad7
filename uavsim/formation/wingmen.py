"""Wingman guidance of a formation group: the induced routes of eqs. 7-10 for every wingman.

Each wingman has a :class:`uavsim.formation.geometry.WingmanGuidance` (the far / near relay
and the d_k ramp of eq. 8). Every tick the slots are placed in the world from the
leader's state (eq. 9), the slot velocity gives the reference heading and speed (eq. 10;
with the turn feed-forward, from the leader's turn rate now and previewed on its route),
and each wingman's guidance turns its slot error into a route for ``Autopilot.track_line``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsim.core.state import UAVState
from uavsim.formation.geometry import (
    FormationParams,
    GuidanceRoute,
    Slot,
    WingmanGuidance,
    airspeed_for_ground_speed,
    ground_speed_for_airspeed,
    slot_positions,
    slot_velocity,
    wind_estimate,
)
from uavsim.formation.group import FormationState
from uavsim.formation.layers import reslot_layers
from uavsim.formation.parts import LinkView
from uavsim.formation.preview import leader_turn_rate, turn_rate_preview

#: Moving air: a re-slotting wingman given a height layer (:mod:`uavsim.formation.layers`)
#: keeps its place, at the reference's heading and ground speed, until it is within this of
#: the layer [m]; only then does it move towards its new slot.
LAYER_FIRST_TOL_M = 8.0
#: ... and leaves the layer for its slot's height once this close to the slot horizontally [m].
LAYER_ARRIVE_M = 40.0
#: Moving air: a wingman flies a change of its slot height D_h (eq. 9) at most this fast [m/s].
#: Opening onto the post-split layers (paper scenario 1, Monte Carlo case 4, 7 m/s headwind),
#: two wingmen of one column descending 200 and 240 m at the 2 m/s of the climb reference hit
#: idle in the gusts, could not shed the descent's energy, overran their slots by 80 m and
#: met at 13.3 m. 1.25 m/s opens 280 m over the 7 km of the opening at 31 m/s.
SLOT_HEIGHT_RATE_MPS = 1.25


class SlotHeightRamp:
    """The slot height D_h (eq. 9) each wingman flies to, moving to its slot's at a bounded rate.

    Parameters
    ----------
    rate_mps : float
        Fastest change of the flown D_h [m/s]; a wingman's first slot height is taken as it is.
    """

    def __init__(self, rate_mps: float) -> None:
        self.rate_mps = rate_mps
        self._flown: dict[int, float] = {}

    def flown(self, m: int, d_h_m: float, se: np.ndarray, dt_s: float) -> np.ndarray:
        """Slot point ``se`` [m, ENU] of wingman ``m`` (slot height ``d_h_m`` [m]) at the height
        it flies to this tick (``dt_s`` [s] after the last)."""
        prev = self._flown.get(m)
        if prev is None or prev == d_h_m:
            self._flown[m] = d_h_m
            return se
        step = self.rate_mps * dt_s
        now = d_h_m if abs(d_h_m - prev) <= step else prev + math.copysign(step, d_h_m - prev)
        self._flown[m] = now
        return np.array([se[0], se[1], se[2] + (now - d_h_m)])


class InducedRoutes:
    """The :class:`~uavsim.formation.parts.WingmanGuide` of eqs. 7-10.

    Parameters
    ----------
    params : FormationParams
        Induced-route tuning.
    members : list of int
        Every member id (each gets a guidance state).
    autopilots : mapping id -> autopilot
        Read once for each one's course-loop gain ``gains.k_course_per_s`` (the turn
        lead angle; 0 when an autopilot does not expose it).
    link : LinkView, optional
        The datalink. Without it every wingman sees the leader's true state (a perfect
        link). With it a wingman follows the leader's last received state, dead-reckoned;
        when that goes stale it switches its reference to the nearest neighbour it still
        hears (preferring slots nearer the leader, eq. 9 with the slot offset relative to
        that neighbour) and re-joins on the leader when it hears it again.

    Notes
    -----
    Moving air (``params.ground_speed_tau_s`` > 0): each wingman estimates the wind from its
    own navigation state (ground velocity minus air velocity, :func:`wind_estimate`,
    low-passed over ``ground_speed_tau_s``); eq. 10's speed is a ground speed saturated to the
    airspeed band mapped through that wind along its course, and :meth:`airspeed_command`
    turns it into the airspeed the autopilot holds. The turn feed-forward then uses the
    rotation rate of the leader's ground track (its course rate), which is what eq. 9's slot
    frame turns at; in still air it equals the heading rate from the bank.
    """

    def __init__(
        self,
        params: FormationParams,
        members: list[int],
        autopilots: Mapping[int, Any],
        link: LinkView | None = None,
    ):
        self.params = params
        self.link = link
        #: Each wingman's current reference (the leader unless its link is stale).
        self.reference: dict[int, int] = {}
        self.guidance = {m: WingmanGuidance(params) for m in members}
        self.transit_dh: dict[int, float] = {}
        # Course-loop gain of each autopilot (k_chi of omega_c = k_chi (chi_c - chi)), for
        # the turn lead angle; 0 if the autopilot does not expose it.
        self._k_course = {
            m: float(getattr(getattr(ap, "gains", None), "k_course_per_s", 0.0) or 0.0)
            for m, ap in autopilots.items()
        }
        #: Per wingman: low-passed wind estimate (east, north) [m/s] (moving air only).
        self.wind: dict[int, tuple[float, float]] = {}
        self._moving_air = params.ground_speed_tau_s > 0.0
        #: Moving air: wingmen flying a re-slot on a height layer, those that have reached it,
        #: and for each moving wingman the members whose moves its own crosses.
        self._reslot: set[int] = set()
        self._crosses: dict[int, set[int]] = {}
        self._in_layer: set[int] = set()
        #: This tick's reference heading [rad] and ground speed [m/s] of each wingman's slot.
        self._ref_now: dict[int, tuple[float, float]] = {}
        self._heights = SlotHeightRamp(SLOT_HEIGHT_RATE_MPS)  # moving air only

    def turn_rate(self, state: UAVState) -> float:
        """Rotation rate of a reference's slot frame (eq. 9 turns with its course) [rad/s], CCW +.

        Still air: the coordinated-turn heading rate from the bank. Moving air: the course
        rate ``psi_dot V_a cos(psi - chi) / V_g`` (the ground velocity ``V_a e_psi + w`` turns
        faster upwind, slower downwind, for a constant wind).

        Parameters
        ----------
        state : UAVState
            The reference's state (bank, airspeed, heading, course, ground speed).

        Returns
        -------
        float
            Turn rate of its course, paper convention (CCW +) [rad/s].
        """
        omega = leader_turn_rate(state)
        if not self._moving_air:
            return omega
        return (
            omega
            * state.airspeed_mps
            * math.cos(state.yaw_rad - state.course_rad)
            / max(state.groundspeed_mps, 1.0)
        )

    def _update_wind(self, m: int, st: UAVState, dt_s: float) -> tuple[float, float]:
        """Wingman ``m``'s wind estimate, low-passed over ``ground_speed_tau_s`` [m/s]."""
        w = wind_estimate(st.vel_enu_mps, st.airspeed_mps, st.yaw_rad)
        prev = self.wind.get(m)
        if prev is not None:
            a = dt_s / (self.params.ground_speed_tau_s + dt_s)
            w = (prev[0] + a * (w[0] - prev[0]), prev[1] + a * (w[1] - prev[1]))
        self.wind[m] = w
        return w

    def airspeed_command(self, uid: int, state: UAVState, ground_speed_mps: float) -> float:
        """Airspeed that flies wingman ``uid`` at ``ground_speed_mps`` along its course [m/s].

        Parameters
        ----------
        uid : int
            Wingman id.
        state : UAVState
            Its navigation state (course).
        ground_speed_mps : float
            Route speed (eq. 10, after deconfliction), a ground speed [m/s].

        Returns
        -------
        float
            The wind-triangle airspeed (:func:`airspeed_for_ground_speed`) with the wingman's
            wind estimate, within ``[v_min_mps, v_max_mps]``; without an estimate yet (still
            air) the speed itself, saturated.
        """
        p = self.params
        w = self.wind.get(uid)
        v = (
            ground_speed_mps
            if w is None
            else airspeed_for_ground_speed(ground_speed_mps, state.course_rad, w)
        )
        return min(p.v_max_mps, max(p.v_min_mps, v))

    def mode(self, uid: int) -> str:
        """Relay mode of wingman ``uid`` (``"far"`` / ``"near"``)."""
        return self.guidance[uid].mode

    def reset(self, uid: int) -> None:
        """Forget ``uid``'s relay state and ramp (it became the leader)."""
        self.guidance[uid].reset()

    def new_slot(self, uid: int) -> None:
        """New slot: form on it again with a fresh d_k ramp (the relay keeps its mode: a
        slot close by is joined on the parallel route, a far one on the oriented)."""
        self.guidance[uid].d_k = 0.0
        self._in_layer.discard(uid)

    def set_transit_heights(
        self,
        leader: int,
        slots: Mapping[int, Slot],
        starts: Mapping[int, np.ndarray] | None = None,
        clear_m: float = 0.0,
    ) -> None:
        """Far-mode transit heights [m]: distinct per wingman (alternating above / below the
        slot, ordered by slot distance from the leader) so converging oriented routes cross
        at different heights.

        With ``starts`` (moving air, a group that has assembled: each wingman's position in
        the formation frame, ``[D_w, D_f]`` [m]) the heights are the re-slot layers of
        :func:`~uavsim.formation.layers.reslot_layers` instead: only moves whose paths come
        within ``clear_m`` [m] of each other fly apart in height, and every wingman given a
        layer flies its move on it (near mode too), reaching it before it moves sideways.
        """
        step = self.params.transit_height_step_m
        if starts is not None:
            goals = {m: slots[m].as_array()[:2] for m in slots if m != leader}
            layers, crosses = reslot_layers(
                {m: starts[m] for m in goals}, goals, clear_m, step, 0.5 * clear_m
            )
            self.transit_dh = {leader: 0.0, **layers}
            self._reslot = {m for m, h in layers.items() if h != 0.0}
            self._crosses = crosses
            self._in_layer -= self._reslot
            return
        self._reslot, self._crosses = set(), {}
        order = sorted(
            (m for m in slots if m != leader), key=lambda m: (float(np.linalg.norm(slots[m].as_array())), m)
        )
        self.transit_dh = {leader: 0.0}
        for k, m in enumerate(order):
            self.transit_dh[m] = step * ((k // 2) + 1) * (1.0 if k % 2 == 0 else -1.0)

    def routes(
        self, fs: FormationState, t_s: float, states: Mapping[int, UAVState], wing: list[int], dt_s: float
    ) -> tuple[dict[int, GuidanceRoute], np.ndarray, list[float]]:
        """Routes of the wingmen ``wing`` for this tick.

        Parameters
        ----------
        fs : FormationState
            Leader, slots, phase and the leader's tracker (for the turn preview).
        t_s : float
            Sim time [s] (the age of the link's messages).
        states : mapping id -> UAVState
            States of the leader and of ``wing``.
        wing : list of int
            Live wingmen, in the order of the returned rows.
        dt_s : float
            Guidance period [s].

        Returns
        -------
        routes : dict id -> GuidanceRoute
        slot_world : ndarray (len(wing), 3)
            Each wingman's slot in the world (eq. 9) from the leader's true state, ENU [m].
        errors : list of float
            True 3-D distance of each wingman from its slot [m] (the figures; with a
            datalink the guidance works from what each wingman received).
        """
        if self.link is not None:
            return self._routes_linked(fs, t_s, states, wing, dt_s, self.link)
        lead = states[fs.leader]
        phi_l = lead.course_rad
        v_l = lead.groundspeed_mps
        omega = self.turn_rate(lead)
        pv = self.params
        omega_v = omega_l = omega
        if pv.turn_feedforward and fs.phase == "route":
            prev = turn_rate_preview(fs.tracker, lead, pv.speed_preview_s)
            omega_v = omega if prev is None else prev
            prev = turn_rate_preview(fs.tracker, lead, pv.lateral_preview_s)
            omega_l = omega if prev is None else prev
        # Eq. 9 for the whole group at once, and the 3-D slot errors.
        slot_world = slot_positions(lead.pos_enu_m, phi_l, np.array([fs.slots[m].as_array() for m in wing]))
        wpos = np.array([states[m].pos_enu_m for m in wing]).reshape(-1, 3)
        diff = wpos - slot_world
        errs = np.sqrt(np.einsum("ij,ij->i", diff, diff)).tolist()
        routes: dict[int, GuidanceRoute] = {}
        for i, m in enumerate(wing):
            st = states[m]
            slot = fs.slots[m]
            se = slot_world[i]
            routes[m] = self._track(fs, m, st, se, slot, v_l, phi_l, (omega, omega_v, omega_l), dt_s)
        if self._moving_air and fs.log.assembly_time_s is not None:
            self._layer_first(wing, states, routes)
        return routes, slot_world, errs

    def _track(
        self,
        fs: FormationState,
        m: int,
        st: UAVState,
        se: np.ndarray,
        slot: Slot,
        v_ref: float,
        phi_ref: float,
        omegas: tuple[float, float, float],
        dt_s: float,
    ) -> GuidanceRoute:
        """Wingman ``m``'s induced route (eqs. 7-10) to slot position ``se`` of a reference
        flying ``v_ref`` [m/s] on heading ``phi_ref`` [rad]; ``omegas`` are the reference's turn
        rates for heading, speed and the course lead (with preview) [rad/s]."""
        omega, omega_v, omega_l = omegas
        if self._moving_air:
            se = self._heights.flown(m, fs.slots[m].d_h_m, se, dt_s)
        if self.params.turn_feedforward:
            ref_h, ref_v = slot_velocity(v_ref, phi_ref, omega, slot)
            if omega_v != omega:  # a speed preview: the slot's speed at the previewed rate
                _, ref_v = slot_velocity(v_ref, phi_ref, omega_v, slot)
        else:
            ref_h, ref_v = phi_ref, v_ref
        lead_angle = 0.0
        if self.params.turn_feedforward and self._k_course[m] > 0.0:
            lead_angle = max(-0.5, min(0.5, omega_l / self._k_course[m]))
        band = None
        if self._moving_air:
            w = self._update_wind(m, st, dt_s)
            p = self.params
            band = (
                ground_speed_for_airspeed(p.v_min_mps, st.course_rad, w),
                ground_speed_for_airspeed(p.v_max_mps, st.course_rad, w),
            )
        route = self.guidance[m].update(
            st.pos_enu_m,
            st.groundspeed_mps,
            st.course_rad,
            se,
            ref_h,
            ref_v,
            dt_s,
            transit_dh_m=self.transit_dh[m],
            lead_angle_rad=lead_angle,
            speed_band_mps=band,
        )
        fs.log.switches[m] = self.guidance[m].relay.switches
        self._ref_now[m] = (phi_ref, v_ref)
        return route

    def _layer_first(
        self, wing: list[int], states: Mapping[int, UAVState], routes: dict[int, GuidanceRoute]
    ) -> None:
        """Moving air: a re-slotting wingman on a height layer changes height before it moves.

        Turning for the new slot at once, in a box-to-wedge change, two neighbours crossed
        26 m apart in height 8 s later, climbing and descending at 2-3 m/s (formation_demo,
        wind from 60 deg). A wingman given a layer (:meth:`set_transit_heights`) flies its
        move on it, in far and near mode alike, until within :data:`LAYER_ARRIVE_M` of its
        slot. Every moving wingman keeps its place in the group (the reference's heading and
        ground speed) until it and every move its own crosses are within
        :data:`LAYER_FIRST_TOL_M` of their layers: a move on the slots' level that passed
        the place of a wingman still climbing out of it closed to 18.5 m (wind from 0 deg).
        """
        if not self._reslot:
            return  # no move on a layer left: nobody climbs, nobody waits
        for m in wing:  # first who is on its layer (this tick's heights)
            dh = self.transit_dh.get(m, 0.0)
            if m not in self._reslot or dh == 0.0:
                continue
            r = routes[m]
            if r.error_m <= LAYER_ARRIVE_M:
                self._reslot.discard(m)  # at the slot: down (or up) to its height
                continue
            # far mode already flies the slot's height plus the layer; near mode the slot's
            h = r.h_cmd_m + (dh if r.mode == "near" else 0.0)
            r.set_height(h)
            if abs(float(states[m].pos_enu_m[2]) - h) <= LAYER_FIRST_TOL_M:
                self._in_layer.add(m)
        for m in wing:  # then who waits: a move before it, or one it crosses, is on its layer
            if m not in self._crosses or routes[m].error_m <= LAYER_ARRIVE_M:
                continue
            pending = [n for n in ({m} | self._crosses[m]) if n in self._reslot and n not in self._in_layer]
            if not pending:
                continue
            r, p = routes[m], states[m].pos_enu_m
            h = r.h_cmd_m
            phi, v = self._ref_now[m]
            r.a_enu_m = np.array([float(p[0]), float(p[1]), h])
            r.b_enu_m = np.array(
                [float(p[0]) + 100.0 * math.cos(phi), float(p[1]) + 100.0 * math.sin(phi), h]
            )
            r.v_cmd_mps = v

    # ------------------------------------------------------------------ over a datalink

    def _choose_reference(self, fs: FormationState, m: int, t_s: float, link: LinkView) -> int:
        """The member ``m`` forms on: the leader while its state is fresh at ``m``; else
        the current neighbour while fresh; else the fresh neighbour nearest ``m``'s slot,
        among the slots nearer the leader's first (the relay towards the leader)."""
        lead = fs.leader
        cur = self.reference.get(m, lead)
        if link.fresh(m, lead, t_s):
            ref = lead
        elif cur != lead and cur in fs.slots and cur != m and link.fresh(m, cur, t_s):
            ref = cur
        else:
            sm = fs.slots[m].as_array()
            rm = float(np.linalg.norm(sm))
            cands = [n for n in fs.alive if n not in (m, lead) and n in fs.slots and link.fresh(m, n, t_s)]
            if cands:

                def key(n: int) -> tuple[bool, float, int]:
                    sn = fs.slots[n].as_array()
                    return (float(np.linalg.norm(sn)) >= rm, float(np.linalg.norm(sn - sm)), n)

                ref = min(cands, key=key)
            else:
                ref = lead  # nobody heard: keep forming on the leader's last state
        if ref != cur and cur in fs.alive:
            # A switch the link caused (not the succession of a lost leader).
            link.note_relay_switch(m)
        self.reference[m] = ref
        return ref

    def _routes_linked(
        self,
        fs: FormationState,
        t_s: float,
        states: Mapping[int, UAVState],
        wing: list[int],
        dt_s: float,
        link: LinkView,
    ) -> tuple[dict[int, GuidanceRoute], np.ndarray, list[float]]:
        lead = states[fs.leader]
        pv = self.params
        slot_world = slot_positions(
            lead.pos_enu_m, lead.course_rad, np.array([fs.slots[m].as_array() for m in wing])
        )
        wpos = np.array([states[m].pos_enu_m for m in wing]).reshape(-1, 3)
        diff = wpos - slot_world
        errs = np.sqrt(np.einsum("ij,ij->i", diff, diff)).tolist()
        routes: dict[int, GuidanceRoute] = {}
        for m in wing:
            st = states[m]
            ref = self._choose_reference(fs, m, t_s, link)
            est = link.estimate(m, ref, t_s, stale_ok=True)
            if est is None:
                # Never heard the reference: hold the own course and speed.
                est, rel = st, Slot(0.0, 0.0, 0.0)
            else:
                sm, sr = fs.slots[m], fs.slots.get(ref, Slot(0.0, 0.0, 0.0))
                rel = Slot(sm.d_w_m - sr.d_w_m, sm.d_f_m - sr.d_f_m, sm.d_h_m - sr.d_h_m)
            phi, v = est.course_rad, est.groundspeed_mps
            omega = self.turn_rate(est)
            omega_v = omega_l = omega
            if pv.turn_feedforward and fs.phase == "route" and ref == fs.leader:
                prev = turn_rate_preview(fs.tracker, est, pv.speed_preview_s)
                omega_v = omega if prev is None else prev
                prev = turn_rate_preview(fs.tracker, est, pv.lateral_preview_s)
                omega_l = omega if prev is None else prev
            # Eq. 9 relative to the reference (a rigid formation: slot m = slot ref + offset).
            se = slot_positions(est.pos_enu_m, phi, rel.as_array())[0]
            routes[m] = self._track(fs, m, st, se, rel, v, phi, (omega, omega_v, omega_l), dt_s)
        if self._moving_air and fs.log.assembly_time_s is not None:
            self._layer_first(wing, states, routes)
        return routes, slot_world, errs
