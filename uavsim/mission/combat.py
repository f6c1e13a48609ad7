"""The mission's side of the engagement model (:mod:`uavsim.mission.engagement`).

:class:`MissionEngagement` builds the engagement model from the mission spec, tells it each
step what every live UAV is doing (jamming on station, striking its target, munitions
left), and gives the planner the jamming picture the routes are planned in. The model
itself is reached only through :class:`~uavsim.mission.interfaces.EngagementModel`.

Frames and units: ENU metres, sim seconds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from decision.threats import Radar, WeaponSite
from uavsim.core.state import UAVState
from uavsim.mission.engagement import (
    EngagedUAV,
    Engagement,
    EngagementEvent,
    EngagementParams,
    JammerPhysics,
    StrikeTarget,
)
from uavsim.mission.interfaces import EngagementModel
from uavsim.mission.state import MissionContext


def build_engagement(ctx: MissionContext, rng: np.random.Generator) -> EngagementModel:
    """The engagement model of the mission's spec (draws from the run's generator ``rng``)."""
    spec, eng = ctx.spec, ctx.spec.engagement
    return Engagement(
        ctx.field.radars,
        ctx.field.weapons,
        [StrikeTarget(t.id, t.pos_enu_m) for t in spec.targets],
        rng,
        EngagementParams(
            reload_s=ctx.inputs.weapon_reload_s,
            default_reload_s=eng.default_reload_s,
            dwell_s=eng.dwell_s,
            release_range_m=spec.release_range_m,
            p_kill_weapon=eng.p_kill_weapon,
        ),
    )


class MissionEngagement:
    """Feeds the engagement model with the mission's UAVs.

    Parameters
    ----------
    ctx : MissionContext
    model : EngagementModel
        The engagement model (:func:`build_engagement`, or a stand-in in tests).
    """

    def __init__(self, ctx: MissionContext, model: EngagementModel):
        self.ctx, self.model = ctx, model
        eng = ctx.spec.engagement
        self.jammer = JammerPhysics(eng.jammer_erp_w, eng.jammer_bandwidth_hz)

    def planned_jam_factors(self) -> dict[str, float] | None:
        """Radar range factors with every assigned jammer radiating from its station: the
        picture the strikers' routes are planned in (the planner's jam hook). None when the
        mission does not jam or no jammer is assigned yet."""
        ctx = self.ctx
        if not ctx.spec.engagement.jamming:
            return None
        on = {
            u: EngagedUAV(
                UAVState(pos_enu_m=np.asarray(t.station, float)),
                "A",
                ctx.spec.rcs_m2,
                jammer=self.jammer,
                jamming_on=True,
            )
            for u, t in ctx.tasks.items()
            if t.role == "jammer" and t.station is not None and ctx.alive(u)
        }
        if not on:
            return None
        return self.model.jamming_factors(on)

    def step(self, t_s: float, states: Mapping[int, UAVState]) -> list[EngagementEvent]:
        """One engagement step with every live UAV as it is now; the events."""
        ctx = self.ctx
        jam_on = ctx.spec.engagement.jamming
        uavs = {}
        for u, task in ctx.tasks.items():
            st = states[u]
            if st.status != "ok":
                continue
            uavs[u] = EngagedUAV(
                st,
                task.cls,
                ctx.spec.rcs_m2,
                jammer=self.jammer if task.cls == "A" else None,
                jamming_on=jam_on
                and task.cls == "A"
                and (task.phase == "station" or (task.phase == "ingress" and task.relocating)),
                target_id=task.target if (task.role == "striker" and task.phase == "ingress") else None,
                munitions=0 if task.released or (task.cls == "B" and task.munitions <= 0) else 1,
            )
        return self.model.step(t_s, uavs)

    def rearm(self, uid: int) -> None:
        """``uid`` may release again (re-attack)."""
        self.model.rearm(uid)

    def add_threats(self, radars: Sequence[Radar], weapons: Sequence[WeaponSite]) -> None:
        """Pop-up radars and weapon sites join the engagement."""
        self.model.add_threats(radars, weapons)
