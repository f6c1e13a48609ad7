"""Typed specs of the formation sections: ``[[formations]]`` (one per group) or ``[formation]``.

:func:`uavsim.formation.spec.parse_formations` turns them into the controller's
:class:`~uavsim.formation.controller.GroupSpec`. Defaults equal those of the formation
package's own dataclasses (``ShapeSpec``, ``FormationParams``, ``AssemblySpec``); a test
checks that they agree. Rules that need the aircraft (membership, leader, run length) are
checked by :func:`check_formations` at load.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uavsim.core.sections import register
from uavsim.core.specs.base import _POS, MAX_AIRCRAFT_ID, MAX_DURATION_S, Vec3

_POSITIVE = {"min": 0.0, "min_exclusive": True}
_SHAPES = ("wedge", "v", "echelon", "line_abreast", "column", "box")
_BANK = {"unit": "deg", **_POSITIVE, "max": 80.0, "max_exclusive": True}


@dataclass(frozen=True)
class GuidanceSection:
    """``[formations.guidance]``: induced-route guidance tuning (eqs. 7-10)."""

    near_enter_m: float = field(
        default=60.0,
        metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "Relay far -> near below this slot error."},
    )
    far_enter_m: float = field(
        default=150.0,
        metadata={
            "unit": "m",
            **_POSITIVE,
            "max": 1e5,
            "doc": "Relay near -> far above this; > near_enter_m.",
        },
    )
    delta_l_m: float = field(
        default=150.0, metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "Delta l of eqs. 7-8."}
    )
    dk_rate_per_s: float = field(
        default=0.1,
        metadata={"unit": "1/s", **_POSITIVE, "max": 100.0, "doc": "d_k ramp rate while forming."},
    )
    k1_per_s: float = field(
        default=0.08,
        metadata={
            "unit": "1/s",
            "min": 0.0,
            "max": 100.0,
            "doc": "Speed gain of eq. 10 (default 0.15 when [environment] has wind, turbulence or gusts).",
        },
    )
    k2: float = field(default=0.8, metadata={"min": 0.0, "max": 100.0, "doc": "Speed gain of eq. 10."})
    k_h: float = field(
        default=1.0, metadata={"min": 0.0, "max": 1.0, "doc": "Altitude blending gain of eq. 8."}
    )
    v_min_mps: float = field(
        default=28.0, metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "Desired-speed floor."}
    )
    v_max_mps: float = field(
        default=50.0,
        metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "Desired-speed ceiling; > v_min_mps."},
    )
    turn_feedforward: bool = field(
        default=True, metadata={"doc": "Use the slot point's own velocity in turns."}
    )
    speed_preview_s: float = field(
        default=4.0,
        metadata={"unit": "s", "min": 0.0, "max": 600.0, "doc": "Turn-rate preview for the slot speed."},
    )
    lateral_preview_s: float = field(
        default=0.5,
        metadata={"unit": "s", "min": 0.0, "max": 600.0, "doc": "Turn-rate preview for the lead angle."},
    )
    transit_height_step_m: float = field(
        default=40.0,
        metadata={
            "unit": "m",
            "min": 0.0,
            "max": 1e3,
            "doc": "Height step between wingmen on the far route.",
        },
    )
    far_lead_s: float = field(
        default=8.0, metadata={"unit": "s", "min": 0.0, "max": 600.0, "doc": "Lead of the far route's end."}
    )
    ground_speed_tau_s: float = field(
        default=0.0,
        metadata={
            "unit": "s",
            "min": 0.0,
            "max": 60.0,
            "doc": "Eq. 10's speed as a ground speed, turned into an airspeed by the wind triangle "
            "with the wingman's own wind estimate (ground minus air velocity, low-passed over this "
            "time). 0: commanded as an airspeed (the paper). Suggested in wind or turbulence: 2 "
            "(opt-in).",
        },
    )
    decision_filter_s: float = field(
        default=0.0,
        metadata={
            "unit": "s",
            "min": 0.0,
            "max": 120.0,
            "doc": "Low-pass of the slot errors that decide capture, assembled and re-formed "
            "(0: raw). Suggested in wind or turbulence: 8 (opt-in).",
        },
    )

    def __post_init__(self) -> None:
        if self.far_enter_m <= self.near_enter_m:
            raise ValueError(
                f"far_enter_m: must exceed near_enter_m ({self.near_enter_m}; the relay's hysteresis), got {self.far_enter_m}"
            )
        if self.v_max_mps <= self.v_min_mps:
            raise ValueError(f"v_max_mps: must exceed v_min_mps ({self.v_min_mps}), got {self.v_max_mps}")


@dataclass(frozen=True)
class AssemblySection:
    """``[formations.assembly]``: rendezvous orbit before the route."""

    point_enu_m: Vec3 = field(metadata={"unit": "m", **_POS, "doc": "Orbit centre; u = leader's height."})
    radius_m: float = field(
        default=1500.0, metadata={"unit": "m", **_POSITIVE, "max": 1e5, "doc": "Orbit radius."}
    )
    direction: str = field(default="ccw", metadata={"choices": ("ccw", "cw"), "doc": "Orbit direction."})
    speed_mps: float = field(
        default=40.0, metadata={"unit": "m/s", **_POSITIVE, "max": 100.0, "doc": "Leader's orbit speed."}
    )
    formed_tol_m: float = field(
        default=15.0,
        metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "Formed when every slot error is below."},
    )
    hold_s: float = field(
        default=5.0,
        metadata={"unit": "s", "min": 0.0, "max": MAX_DURATION_S, "doc": "Formed this long = assembled."},
    )
    exit_heading_tol_deg: float = field(
        default=10.0,
        metadata={
            "unit": "deg",
            **_POSITIVE,
            "max": 180.0,
            "doc": "Leave when the course is this close to the route.",
        },
    )
    timeout_s: float = field(
        default=1200.0,
        metadata={"unit": "s", **_POSITIVE, "max": MAX_DURATION_S, "doc": "Leave after this long anyway."},
    )


@dataclass(frozen=True)
class ChangeSection:
    """``[[formations.changes]]``: a scheduled shape change; unset keys keep their values."""

    t_s: float = field(
        metadata={"unit": "s", "min": 0.0, "max": MAX_DURATION_S, "doc": "When; within the run."}
    )
    shape: str | None = field(default=None, metadata={"choices": _SHAPES, "doc": "New shape."})
    lateral_spacing_m: float | None = field(
        default=None, metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "New lateral spacing."}
    )
    longitudinal_spacing_m: float | None = field(
        default=None, metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "New longitudinal spacing."}
    )
    height_step_m: float | None = field(
        default=None, metadata={"unit": "m", "min": -1e3, "max": 1e3, "doc": "New height step."}
    )
    side: str | None = field(
        default=None, metadata={"choices": ("right", "left"), "doc": "New echelon side."}
    )
    columns: int | None = field(default=None, metadata={"min": 0, "max": 250, "doc": "New box width."})
    strike_position: str | None = field(
        default=None, metadata={"choices": ("rear", "any"), "doc": "New strike slots."}
    )

    def shape_keys(self) -> dict[str, Any]:
        """The shape keys this change sets."""
        return {k: getattr(self, k) for k in SHAPE_KEYS if getattr(self, k) is not None}


@dataclass(frozen=True)
class LossSection:
    """``[[formations.losses]]``: a scripted loss."""

    t_s: float = field(
        metadata={"unit": "s", "min": 0.0, "max": MAX_DURATION_S, "doc": "When; within the run."}
    )
    uav: int = field(metadata={"min": 1, "max": MAX_AIRCRAFT_ID, "doc": "Member id."})


SHAPE_KEYS = (
    "shape",
    "lateral_spacing_m",
    "longitudinal_spacing_m",
    "height_step_m",
    "side",
    "columns",
    "strike_position",
)


@dataclass(frozen=True)
class FormationSection:
    """``[[formations]]``: one formation group (``[formation]`` for a single group)."""

    group: str = field(metadata={"doc": "Members: the aircraft whose group is this name."})
    leader: int | None = field(
        default=None,
        metadata={
            "min": 1,
            "max": MAX_AIRCRAFT_ID,
            "doc": "Leader id.",
            "default_doc": "lowest-id non-strike member",
        },
    )
    shape: str = field(default="wedge", metadata={"choices": _SHAPES, "doc": "Formation shape."})
    lateral_spacing_m: float = field(
        default=60.0,
        metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "Slot spacing across the heading."},
    )
    longitudinal_spacing_m: float = field(
        default=60.0,
        metadata={"unit": "m", **_POSITIVE, "max": 1e4, "doc": "Rank spacing along the heading."},
    )
    height_step_m: float = field(
        default=0.0,
        metadata={"unit": "m", "min": -1e3, "max": 1e3, "doc": "Height per rank behind the leader."},
    )
    side: str = field(default="right", metadata={"choices": ("right", "left"), "doc": "Echelon side."})
    columns: int = field(default=0, metadata={"min": 0, "max": 250, "doc": "Box width (0: ceil(sqrt(N)))."})
    strike_position: str = field(
        default="rear",
        metadata={"choices": ("rear", "any"), "doc": "Strike UAVs take the rear slots, or any."},
    )
    separation_m: float | None = field(
        default=None,
        metadata={
            "unit": "m",
            **_POSITIVE,
            "max": 1e4,
            "doc": "Separation-monitor threshold.",
            "default_doc": "half the nominal spacing",
        },
    )
    reconfig_tol_m: float | None = field(
        default=None,
        metadata={
            "unit": "m",
            **_POSITIVE,
            "max": 1e4,
            "doc": "Reconfiguration done below this slot error.",
            "default_doc": "10.0",
        },
    )
    leader_turn_bank_deg: float | None = field(
        default=None, metadata={**_BANK, "doc": "Leader's fillet-turn bank.", "default_doc": "airframe's"}
    )
    wingman_max_bank_deg: float | None = field(
        default=None, metadata={**_BANK, "doc": "Wingmen's bank limit.", "default_doc": "airframe's"}
    )
    wingman_accel_ref_mps2: float | None = field(
        default=None,
        metadata={
            "unit": "m/s^2",
            **_POSITIVE,
            "max": 100.0,
            "doc": "Wingmen's speed-reference rate limit.",
            "default_doc": "2.0",
        },
    )
    avoid_m: float | None = field(
        default=None,
        metadata={
            "unit": "m",
            "min": 0.0,
            "max": 1e4,
            "doc": "Vertical deconfliction distance (0: off).",
            "default_doc": "1.6 x separation",
        },
    )
    layered_join: bool | None = field(
        default=None, metadata={"doc": "First join in altitude layers.", "default_doc": "true"}
    )
    wingman_join_climb_mps: float | None = field(
        default=None,
        metadata={
            "unit": "m/s",
            **_POSITIVE,
            "max": 100.0,
            "doc": "Wingmen's climb limit while joining.",
            "default_doc": "5.0",
        },
    )
    guidance: GuidanceSection = field(default_factory=GuidanceSection, metadata={"doc": "Guidance tuning."})
    assembly: AssemblySection | None = field(default=None, metadata={"doc": "Rendezvous before the route."})
    changes: tuple[ChangeSection, ...] = field(
        default=(), metadata={"max_items": 1000, "doc": "Scheduled shape changes."}
    )
    losses: tuple[LossSection, ...] = field(
        default=(), metadata={"max_items": 1000, "doc": "Scripted losses."}
    )


register("formations", array=True)(FormationSection)
register("formation")(FormationSection)


def formation_tables(sections: dict[str, Any]) -> tuple[str, tuple[FormationSection, ...]]:
    """``(base key, groups)``: ``[formation]`` as one group or the ``[[formations]]`` array."""
    if sections.get("formation") is not None:
        return "formation", (sections["formation"],)
    return "formations", tuple(sections.get("formations") or ())


def check_formations(
    sections: dict[str, Any], kinds: dict[str, dict[int, str]], duration_s: float
) -> tuple[str, str] | None:
    """Cross-section rules of the formation sections: ``(key, reason)`` of the first broken one, or None.

    Parameters
    ----------
    sections : dict
        Parsed sections by name.
    kinds : dict
        Group name -> {aircraft id: type}.
    duration_s : float
        Run length [s].
    """
    if sections.get("formation") is not None and sections.get("formations") is not None:
        return "formation", "use either [formation] or [[formations]], not both"
    base, tables = formation_tables(sections)
    used: set[str] = set()
    for i, t in enumerate(tables):
        where = base if base == "formation" else f"{base}[{i}]"
        members = kinds.get(t.group, {})
        if t.group in used:
            return f"{where}.group", f"group {t.group!r} has two formation tables"
        used.add(t.group)
        if len(members) < 2:
            return f"{where}.group", f"group {t.group!r} has {len(members)} aircraft; a formation needs >= 2"
        if t.leader is not None and t.leader not in members:
            return (
                f"{where}.leader",
                f"must be the id of a member of {t.group!r} ({sorted(members)}), got {t.leader!r}",
            )
        for j, c in enumerate(t.changes):
            if c.t_s > duration_s:
                return f"{where}.changes[{j}].t_s", f"must be within the run (0..{duration_s}), got {c.t_s}"
        for j, lo in enumerate(t.losses):
            if lo.uav not in members:
                return (
                    f"{where}.losses[{j}].uav",
                    f"must be the id of a member of {t.group!r} ({sorted(members)}), got {lo.uav!r}",
                )
            if lo.t_s > duration_s:
                return f"{where}.losses[{j}].t_s", f"must be within the run (0..{duration_s}), got {lo.t_s}"
    return None
