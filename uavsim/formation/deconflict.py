"""Deconfliction inside a formation group: right-of-way between members that come close.

A pair predicted (straight-line closest approach within :data:`CONFLICT_HORIZON_S`) to
come inside the avoidance radius resolves it: the less formed member yields, vertically
(:meth:`RightOfWay.apply`) or, during the layered join whose layers own the heights, by
speed (:meth:`RightOfWay.hold_back`; a crossing or head-on pair also moves apart in height).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationParams, GuidanceRoute, closest_approach
from uavsim.formation.group import FormationState
from uavsim.formation.parts import WingmanGuide

#: Look-ahead of the pairwise conflict check (time to open a height gap at the climb limit) [s].
CONFLICT_HORIZON_S = 30.0
#: Speed below the other aircraft's at which a yielding wingman drops back [m/s].
DROP_BACK_MPS = 6.0
#: A pair the speed backstop holds is released when its predicted miss distance exceeds
#: this multiple of the avoidance radius (or it stops closing): the hysteresis band.
RELEASE_FACTOR = 1.5

#: Pairs closer than 45 deg in heading are "in trail": the one behind can drop back.
_COS_TRAIL = math.cos(math.radians(45.0))

#: Moving air: two near-mode (formed) members yield vertically only inside the separation
#: threshold plus this fraction of the gap from it to the avoidance radius.
FORMED_AVOID_FRACTION = 0.3

_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(n, 1)``, cached (the group size rarely changes)."""
    p = _PAIRS.get(n)
    if p is None:
        p = _PAIRS[n] = np.triu_indices(n, k=1)
    return p


class RightOfWay:
    """The :class:`~uavsim.formation.parts.Deconflictor` of a group.

    Parameters
    ----------
    params : FormationParams
        For the wingmen's minimum speed.
    avoid_m : float
        Avoidance radius [m] (0 disables).
    separation_m : float
        Separation threshold [m] (the speed backstop acts on pairs less than 1.5 of it
        apart in height).
    """

    def __init__(self, params: FormationParams, avoid_m: float, separation_m: float):
        self._params = params
        self.avoid_m = avoid_m
        self._thr = separation_m
        # Pairs the speed backstop holds (ids, smaller first); see hold_back.
        self._held: set[tuple[int, int]] = set()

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
        """Vertical right-of-way between members that will come closer than the avoidance radius.

        A pair with a member on the far route is in conflict when its closest point of
        approach within :data:`CONFLICT_HORIZON_S` (straight-line extrapolation) is inside
        the radius; any other pair when it is inside the radius now.

        Of each close pair, the less formed one yields (far mode before near mode, then
        the larger slot error; the leader never yields): its guidance route's height
        becomes the other's height command plus or minus the avoidance radius, on the
        side it already is, and until half that height gap is reached it may not overtake the other. Formed aircraft sit at the nominal
        spacing, outside the radius, so this only acts while joining or reconfiguring.

        With ``vertical=False`` (the layered join) heights are left alone; see
        :meth:`hold_back`.
        """
        r_av = self.avoid_m
        n = len(ids)
        if n < 2 or r_av <= 0.0:
            return
        iu, ju = _pairs(n)
        vel = np.array([states[m].vel_enu_mps for m in ids])
        dp = pos[ju] - pos[iu]
        dv = vel[ju] - vel[iu]
        dc = closest_approach(dp, dv, CONFLICT_HORIZON_S)
        # sqrt(add.reduce(x * x)): what numpy.linalg.norm(x, axis=1) computes, minus its overhead.
        d: np.ndarray = np.sqrt(np.add.reduce(dc * dc, axis=1))
        # Straight-line prediction only for pairs with a member on the far route (joining,
        # crossing); formed aircraft turn together and are checked on their distance now.
        far = np.array([m != fs.leader and guide.mode(m) == "far" for m in ids])
        d_now: np.ndarray = np.sqrt(np.add.reduce(dp * dp, axis=1))
        d = np.where(far[iu] | far[ju], d, d_now)
        if self._params.decision_filter_s > 0.0:
            # Moving air: gusts sway formed aircraft about their slots by metres to tens of
            # metres, and a pair at the nominal spacing swings inside the avoidance radius
            # for seconds; the vertical yield it would set off (a climb of the radius, the
            # route frozen along the heading) throws the yielder off its slot into the next
            # one. Two near-mode aircraft yield only once closer than FORMED_AVOID_FRACTION
            # of the way from the threshold to the radius.
            # A member further than the radius from its slot is not swaying about it but
            # moving to it (a shape change, a re-slot after a loss): its pairs keep the full
            # radius, or a wingman crossing to its new slot passes the leader at 26 m.
            r_formed = self._thr + FORMED_AVOID_FRACTION * (r_av - self._thr)
            err = np.array([errs.get(m, 0.0) for m in ids])
            swaying = (err[iu] < r_av) & (err[ju] < r_av)
            close = np.flatnonzero(d < np.where((far[iu] | far[ju]) | ~swaying, r_av, r_formed))
        else:
            close = np.flatnonzero(d < r_av)
        if not vertical:
            close = self._latch(ids, iu, ju, d, dp, dv, close)
        elif self._held:
            self._held = set()  # the layered join is over: its speed holds with it
        if close.size == 0:
            return

        if not vertical:
            self.hold_back(fs, ids, states, routes, close, iu, ju)
            return

        def rank(m: int) -> tuple:
            if m == fs.leader:
                return (0, 0.0, m)
            return (1 if guide.mode(m) == "near" else 2, errs.get(m, 0.0), m)

        best: dict[int, tuple[float, int]] = {}
        for q in close[np.argsort(d[close])]:
            a, b = ids[iu[q]], ids[ju[q]]
            y, o = (a, b) if rank(a) > rank(b) else (b, a)
            if y not in best:
                best[y] = (float(d[q]), o)
        # Most-formed yielders first, so a yielder sees where the aircraft it gives way to
        # is itself going (its possibly modified height command), not only where it is.
        for y in sorted(best, key=rank):
            o = best[y][1]
            r = routes[y]
            zy, zo = float(states[y].pos_enu_m[2]), float(states[o].pos_enu_m[2])
            h_o = routes[o].h_cmd_m if o in routes else zo
            side = 1.0 if zy >= zo else -1.0
            if self._params.decision_filter_s > 0.0:
                # Clear of where the other is and of where it is going, and never moved towards
                # it: of a pair on far-apart transit heights (one climbing 240 m, one
                # descending 280 m) the yielder was sent back across the other's height.
                if side > 0.0:
                    r.h_cmd_m = max(r.h_cmd_m, max(h_o, zo) + r_av)
                else:
                    r.h_cmd_m = min(r.h_cmd_m, min(h_o, zo) - r_av)
            else:
                r.h_cmd_m = h_o + side * r_av
            r.set_height(r.h_cmd_m)
            # Moving air: a near-mode yielder keeps its induced route sideways (it leads back to
            # its slot, clear of the others'; frozen along the heading in a turn it drifts
            # across the next slot) and only changes height and speed.
            # One moving to a new slot (further than the radius from it) stops closing
            # sideways like in still air: its route to the slot may cross the other's.
            keep = (
                self._params.decision_filter_s > 0.0 and guide.mode(y) == "near" and errs.get(y, 0.0) < r_av
            )
            if abs(zy - zo) < 0.5 * r_av and keep:
                rel = states[o].pos_enu_m[:2] - states[y].pos_enu_m[:2]
                v_o = states[o].vel_enu_mps[:2]
                if float(rel @ v_o) > -0.5 * r_av * float(np.hypot(*v_o)):
                    r.v_cmd_mps = min(
                        r.v_cmd_mps, max(self._params.v_min_mps, float(np.hypot(*v_o)) - DROP_BACK_MPS)
                    )
            elif abs(zy - zo) < 0.5 * r_av:
                # No height gap yet: stop closing sideways (a route through itself along the
                # formation's heading) and drop back behind the other unless well ahead.
                px, py = float(states[y].pos_enu_m[0]), float(states[y].pos_enu_m[1])
                c, sn = math.cos(heading_rad), math.sin(heading_rad)
                r.a_enu_m = np.array([px, py, r.h_cmd_m])
                r.b_enu_m = np.array([px + 100.0 * c, py + 100.0 * sn, r.h_cmd_m])
                rel = states[o].pos_enu_m[:2] - states[y].pos_enu_m[:2]
                v_o = states[o].vel_enu_mps[:2]
                if float(rel @ v_o) > -0.5 * r_av * float(np.hypot(*v_o)):
                    r.v_cmd_mps = min(
                        r.v_cmd_mps, max(self._params.v_min_mps, float(np.hypot(*v_o)) - DROP_BACK_MPS)
                    )
            fs.log.avoidances += 1

    def _latch(
        self,
        ids: list[int],
        iu: np.ndarray,
        ju: np.ndarray,
        d: np.ndarray,
        dp: np.ndarray,
        dv: np.ndarray,
        close: np.ndarray,
    ) -> np.ndarray:
        """The speed backstop's pairs: this tick's predicted conflicts plus the held ones in the band.

        The straight-line prediction of a pair with a member turning onto its slot flickers
        in and out of the radius as the turn bends the path; a yielder let go for a few
        seconds speeds up again and, able to shed only a metre or two per second each
        second, cannot stop closing in time when the prediction comes back. So a held pair
        (predicted miss ``d`` inside the radius) is released only when ``d`` exceeds
        :data:`RELEASE_FACTOR` times the radius or the pair stops closing (``dp . dv >= 0``).
        """
        if self._held:
            at = {m: k for k, m in enumerate(ids)}
            extra = []
            for a, b in sorted(self._held):
                i, j = at.get(a), at.get(b)
                if i is None or j is None:
                    continue
                i, j = min(i, j), max(i, j)
                # iu < ju index the upper triangle row by row: pair (i, j), i < j.
                q = i * len(ids) - i * (i + 1) // 2 + (j - i - 1)
                if float(dp[q] @ dv[q]) < 0.0 and d[q] < RELEASE_FACTOR * self.avoid_m:
                    extra.append(q)
            if extra:
                close = np.union1d(close, np.array(extra, dtype=close.dtype))
        held = set()
        for q in close:
            a, b = ids[iu[q]], ids[ju[q]]
            held.add((a, b) if a < b else (b, a))
        self._held = held
        return close

    def hold_back(
        self,
        fs: FormationState,
        ids: list[int],
        states: Mapping[int, UAVState],
        routes: dict[int, GuidanceRoute],
        close: np.ndarray,
        iu: np.ndarray,
        ju: np.ndarray,
    ) -> None:
        """Speed backstop of the layered join for pairs whose layer gap is still opening.

        Of every predicted conflict between two aircraft less than 1.5 separation
        thresholds apart in height, the wingman behind the other (along the other's
        velocity) flies at most :data:`DROP_BACK_MPS` slower than it, so it does not
        overtake it before the height gap is open; a pair held once stays held inside a
        release band (see :meth:`_latch`). A crossing or head-on pair (headings more than
        45 deg apart), which slowing cannot separate in time, also moves apart in height:
        the lower to one avoidance radius below the upper's height, the upper to one above
        the lower's. The leader never slows or moves.
        """
        for q in close:
            a, b = ids[iu[q]], ids[ju[q]]
            pa, pb = states[a].pos_enu_m, states[b].pos_enu_m
            if abs(float(pa[2] - pb[2])) >= 1.5 * self._thr:
                continue
            rel = pb[:2] - pa[:2]
            vb = states[b].vel_enu_mps[:2]
            va = states[a].vel_enu_mps[:2]
            if float(va @ vb) < _COS_TRAIL * float(np.hypot(*va)) * float(np.hypot(*vb)):
                # Crossing or head-on: slowing one cannot open the miss in time (two aircraft
                # of one layered stack climbing together keep their small height gap), so
                # the two move apart in height, each from the other's current height.
                lo, hi = (a, b) if pa[2] <= pb[2] else (b, a)
                if lo != fs.leader and lo in routes:
                    routes[lo].set_height(
                        min(routes[lo].h_cmd_m, float(states[hi].pos_enu_m[2]) - self.avoid_m)
                    )
                if hi != fs.leader and hi in routes:
                    routes[hi].set_height(
                        max(routes[hi].h_cmd_m, float(states[lo].pos_enu_m[2]) + self.avoid_m)
                    )
            # behind: the one the other is ahead of, judged along the other's velocity.
            y, o = (a, b) if float(rel @ vb) > 0.0 else (b, a)
            if y == fs.leader:
                y, o = o, y
            if y == fs.leader or y not in routes:
                continue
            v_o = float(np.hypot(*states[o].vel_enu_mps[:2]))
            r = routes[y]
            r.v_cmd_mps = min(r.v_cmd_mps, max(self._params.v_min_mps, v_o - DROP_BACK_MPS))
            fs.log.avoidances += 1
