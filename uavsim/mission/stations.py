"""Jamming stations clear of the weapon envelopes: small pure functions of the geometry.

A jammer orbits its station at ``jammer_orbit_radius_m``; the station is clear when every
weapon site's horizontal range ``r_max`` plus that orbit plus a 500 m margin lies short of
it. A station that is not is moved out along its radar's bearing in 500 m steps (at most
50), so it keeps its bearing, and the jamming geometry, as far as the weapons allow.

:func:`clear_stations` applies it to a mission after a pop-up weapon site.

Frames and units: ENU metres (east, north), radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # hints only: the geometry above needs none of the mission
    from uavsim.mission.state import MissionContext
    from uavsim.mission.tasking import RemoteFlight

#: Clearance beyond a weapon's ``r_max`` and the orbit radius [m], and the outward step [m].
STATION_MARGIN_M = 500.0
STATION_STEP_M = 500.0
STATION_MAX_STEPS = 50


def station_is_clear(c_xy: np.ndarray, weapons: Sequence[Any], orbit_radius_m: float) -> bool:
    """True when the orbit about ``c_xy`` [m] stays out of every weapon's envelope.

    Parameters
    ----------
    c_xy : ndarray (2,)
        Station centre, east/north [m].
    weapons : sequence of WeaponSite
        Each with ``pos_enu_m`` [m] and ``r_max_m`` [m].
    orbit_radius_m : float
        The jammer's orbit radius about the centre [m].
    """
    return all(
        np.hypot(*(c_xy - np.asarray(w.pos_enu_m, float)[:2])) > w.r_max_m + orbit_radius_m + STATION_MARGIN_M
        for w in weapons
    )


def push_out_m(
    radar_xy: np.ndarray, bearing_rad: float, distance_m: float, weapons: Sequence[Any], orbit_radius_m: float
) -> np.ndarray:
    """The first clear station at ``distance_m`` or beyond on the ray from the radar [m].

    Steps out by :data:`STATION_STEP_M` up to :data:`STATION_MAX_STEPS` times; the last
    point tried when none is clear.

    Parameters
    ----------
    radar_xy : ndarray (2,)
        The jammed radar, east/north [m].
    bearing_rad : float
        Direction of the ray from the radar, ENU (east = 0, counter-clockwise) [rad].
    distance_m : float
        Where to start on the ray [m].
    """
    d = distance_m
    for _ in range(STATION_MAX_STEPS):
        c = radar_xy + d * np.array([math.cos(bearing_rad), math.sin(bearing_rad)])
        if station_is_clear(c, weapons, orbit_radius_m):
            break
        d += STATION_STEP_M
    return c


def cleared_station_m(
    radar_xy: np.ndarray, station_xy: np.ndarray, weapons: Sequence[Any], orbit_radius_m: float
) -> np.ndarray | None:
    """``station_xy`` moved out along its radar's bearing until clear [m]; None when it is
    clear already (e.g. after a pop-up weapon site that does not reach it).
    """
    station_xy = np.asarray(station_xy, float)[:2]
    if station_is_clear(station_xy, weapons, orbit_radius_m):
        return None
    radar_xy = np.asarray(radar_xy, float)[:2]
    dx, dy = station_xy - radar_xy
    return push_out_m(radar_xy, math.atan2(dy, dx), math.hypot(dx, dy), weapons, orbit_radius_m)


def clear_stations(ctx: MissionContext, remote: RemoteFlight, what: str) -> None:
    """After a pop-up weapon site ``what``: move every jamming station its envelope now
    reaches out along its radar's bearing (:func:`cleared_station_m`),
    and send the jammers already on their way or on station to the new one (one that was on
    station jams on the way: ``Task.relocating``). A station chosen before the site was
    known could leave its jammer orbiting inside the envelope, shot at as soon as the
    jamming that hides it stops."""
    orbit = ctx.spec.jammer_orbit_radius_m
    for u, task in sorted(ctx.tasks.items()):
        if task.role != "jammer" or task.station is None or not task.radar or not ctx.alive(u):
            continue
        if task.phase not in ("formation", "ingress", "station"):
            continue
        radar = ctx.field.radars[ctx.field.radar_ids.index(task.radar)]
        new = cleared_station_m(np.asarray(radar.pos_enu_m, float), task.station, ctx.field.weapons, orbit)
        if new is None:
            continue
        moved = float(np.hypot(*(new - task.station[:2])))
        task.station = np.array([new[0], new[1], task.station[2]])
        ctx.log(
            "station_moved",
            f"UAV {u}: jamming station of {task.radar} moved {moved:.0f} m out, clear of {what}",
            u,
            {"radar": task.radar, "moved_m": round(moved, 1)},
        )
        if task.phase != "formation":  # in formation: the split sends it to the new one
            jamming = task.phase == "station" or task.relocating
            m = ctx.member(u)
            remote.send(task, m, m.state, task.station, f"to jamming station of {task.radar}", "ingress")
            # one on station keeps jamming on its way: the jamming is what hides it, inside
            # the envelope, from the weapon site's radar picture
            task.relocating = jamming
