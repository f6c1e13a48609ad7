"""The scenario's ``[[formations]]`` tables -> :class:`~uavsim.formation.controller.GroupSpec`.

Schema (one table per group; ``[formation]`` is accepted for a single group)::

    [[formations]]
    group = "blue1"                 # members: the aircraft whose ``group`` is this name
    leader = 1                      # optional (default: lowest-id non-strike member)
    shape = "box"                   # wedge | v | echelon | line_abreast | column | box
    lateral_spacing_m = 60.0
    longitudinal_spacing_m = 60.0
    height_step_m = 0.0             # per rank behind the leader
    side = "right"                  # echelon side
    columns = 0                     # box width (0: ceil(sqrt(N)))
    strike_position = "rear"        # rear | any
    separation_m = 30.0             # optional; default half the nominal spacing
    reconfig_tol_m = 10.0

    [formations.guidance]           # FormationParams, all optional
    near_enter_m = 60.0             # relay far -> near below this slot error
    far_enter_m = 150.0             # relay near -> far above this
    delta_l_m = 150.0
    dk_rate_per_s = 0.1
    k1_per_s = 0.05
    k2 = 0.5
    k_h = 1.0
    v_min_mps = 32.0
    v_max_mps = 55.0
    turn_feedforward = true

    [formations.assembly]           # optional: rendezvous before the route
    point_enu_m = [0.0, 0.0, 1000.0]
    radius_m = 1500.0
    direction = "ccw"               # ccw | cw
    speed_mps = 40.0
    formed_tol_m = 15.0
    hold_s = 5.0
    exit_heading_tol_deg = 10.0
    timeout_s = 1200.0

    [[formations.changes]]          # scheduled shape changes
    t_s = 900.0
    shape = "wedge"                 # + any shape key above; unset keys keep their values

    [[formations.losses]]           # scripted losses (demo stand-in for the engagement model)
    t_s = 1200.0
    uav = 7

    Group-level tuning, all optional: ``leader_turn_bank_deg``, ``wingman_max_bank_deg``,
    ``wingman_accel_ref_mps2``, ``avoid_m``, ``layered_join`` (bool, default true: first
    join in altitude layers), ``wingman_join_climb_mps`` (wingmen's climb limit while joining).

The keys, their units, defaults and bounds are declared once, in
:mod:`uavsim.core.specs.formation`, and listed in ``docs/scenario-reference.md``; the loader
parses and validates them. This module turns the parsed sections into the controller's
:class:`~uavsim.formation.controller.GroupSpec`; it never reads the raw file.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any

import numpy as np

from uavsim.core.aircraft import STRIKE_CLASS, uav_class
from uavsim.core.scenario import Scenario, ScenarioError
from uavsim.core.specs.formation import SHAPE_KEYS, formation_tables
from uavsim.formation.controller import AssemblySpec, GroupSpec, ShapeChange
from uavsim.formation.geometry import FormationError, FormationParams
from uavsim.formation.shapes import ShapeSpec

#: Suggested ``ground_speed_tau_s`` in moving air [s] (opt-in, see :func:`moving_air_overrides`;
#: the default stays 0 also in wind and turbulence, because in paper scenario 1 in 10 m/s wind
#: and light turbulence these settings gave 18 formation separation events where the still-air
#: guidance gave none): short against the gusts (Dryden L_u / V ~ 10 s at 1 km), long
#: against the 0.1 s noise.
MOVING_AIR_GROUND_SPEED_TAU_S = 2.0
#: Suggested ``decision_filter_s`` in moving air [s]: a little longer than a gust.
MOVING_AIR_DECISION_FILTER_S = 8.0
#: Suggested ``k1_per_s`` of eq. 10 in moving air [1/s]: the along-track error settles with
#: time constant (1 + k2) / k1, 22 s at the still-air 0.08, longer than the gusts the
#: leader and each wingman meet on their own (Dryden L_u / V ~ 13 s at 1 km); 0.15 halves it.
MOVING_AIR_K1_PER_S = 0.15


def moving_air_overrides(n_groups: int = 1) -> dict[str, float]:
    """The ``--set`` overrides that switch the moving-air formation guidance on for the first
    ``n_groups`` formation tables (opt-in: off by default, also in wind and turbulence).

    Parameters
    ----------
    n_groups : int
        How many ``[[formations]]`` tables to set.

    Returns
    -------
    dict
        Dotted key -> value: ``ground_speed_tau_s``, ``decision_filter_s`` and ``k1_per_s`` of
        each group's ``guidance`` at the suggested values above.
    """
    out: dict[str, float] = {}
    for i in range(n_groups):
        out[f"formations.{i}.guidance.ground_speed_tau_s"] = MOVING_AIR_GROUND_SPEED_TAU_S
        out[f"formations.{i}.guidance.decision_filter_s"] = MOVING_AIR_DECISION_FILTER_S
        out[f"formations.{i}.guidance.k1_per_s"] = MOVING_AIR_K1_PER_S
    return out


def _fail(file: str, key: str, reason: str) -> ScenarioError:
    return ScenarioError(f"{file}: {key}: {reason}")


def parse_formations(sc: Scenario) -> list[GroupSpec]:
    """The formation groups of a scenario (empty if it has none).

    Parameters
    ----------
    sc : Scenario
        A loaded scenario; its parsed ``[[formations]]`` / ``[formation]`` sections are
        converted, members come from the aircraft's ``group``.

    Raises
    ------
    ScenarioError
        A value the formation model rejects (file, key and reason in the message).
    """
    file = sc.path.name
    base, tables = formation_tables(dict(sc.sections))
    groups: list[GroupSpec] = []
    for i, t in enumerate(tables):
        where = base if base == "formation" else f"{base}[{i}]"
        name = t.group
        kinds = {a.id: a.type for a in sc.aircraft if a.group == name}
        if t.leader is not None:
            leader = t.leader
        else:
            ew = sorted(k for k, v in kinds.items() if uav_class(v) != STRIKE_CLASS)
            leader = ew[0] if ew else min(kinds)
        try:
            shape = ShapeSpec(**{k: getattr(t, k) for k in SHAPE_KEYS})
            kw = {f.name: getattr(t.guidance, f.name) for f in fields(FormationParams)}
            params = FormationParams(**kw)
        except FormationError as exc:
            raise _fail(file, where, str(exc)) from None
        assembly = None
        if t.assembly is not None:
            a = t.assembly
            try:
                assembly = AssemblySpec(
                    point_enu_m=np.asarray(a.point_enu_m, dtype=float),
                    radius_m=a.radius_m,
                    direction=1 if a.direction == "ccw" else -1,
                    speed_mps=a.speed_mps,
                    formed_tol_m=a.formed_tol_m,
                    hold_s=a.hold_s,
                    exit_heading_tol_rad=math.radians(a.exit_heading_tol_deg),
                    timeout_s=a.timeout_s,
                )
            except FormationError as exc:
                raise _fail(file, f"{where}.assembly", str(exc)) from None
        changes = []
        prev = shape
        for j, c in enumerate(t.changes):
            try:
                prev = replace(prev, **c.shape_keys())
            except FormationError as exc:
                raise _fail(file, f"{where}.changes[{j}]", str(exc)) from None
            changes.append(ShapeChange(c.t_s, prev))
        extra: dict[str, Any] = {}
        if t.layered_join is not None:
            extra["layered_join"] = t.layered_join
        for k in (
            "separation_m",
            "reconfig_tol_m",
            "wingman_accel_ref_mps2",
            "avoid_m",
            "wingman_join_climb_mps",
        ):
            if getattr(t, k) is not None:
                extra[k] = getattr(t, k)
        for k in ("leader_turn_bank_deg", "wingman_max_bank_deg"):
            if getattr(t, k) is not None:
                extra[k.replace("_deg", "_rad")] = math.radians(getattr(t, k))
        losses = tuple((lo.t_s, lo.uav) for lo in t.losses)
        try:
            groups.append(
                GroupSpec(
                    name, leader, kinds, shape, params, assembly, tuple(changes), losses=losses, **extra
                )
            )
        except FormationError as exc:
            raise _fail(file, where, str(exc)) from None
    return groups
