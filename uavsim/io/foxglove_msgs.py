"""Builders for the Foxglove messages uavsim publishes (protobuf, ``foxglove.messages`` of foxglove-sdk).

Frames: ``world`` is the scenario's local ENU frame (x east, y north, z up, metres);
``uav<id>`` is the body frame in Foxglove's convention (x forward, y left, z up).

The 3-D scene is always sent *whole* (:func:`world_scene`): every ``/scene`` message holds
every threat, target, route and UAV marker, with stable entity ids, so a viewer that seeks
anywhere in a recording (it replays only the latest message of a topic) shows the whole
world. Map overlays are one GeoJSON ``FeatureCollection`` (:func:`world_geojson`).
"""

from __future__ import annotations

import json
import math
import warnings
from typing import Any

import numpy as np

from uavsim.core.aircraft import uav_class  # re-exported (plots)
from uavsim.core.frames import Origin
from uavsim.core.state import UAVState

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import foxglove.messages as fgm

WORLD_FRAME = "world"

Color = dict[str, float]


def rgba(r: float, g: float, b: float, a: float = 1.0) -> Color:
    """Colour, components in [0, 1]."""
    return {"r": r, "g": g, "b": b, "a": a}


RED_ZONE = rgba(0.9, 0.1, 0.1, 0.18)
RADAR_ZONE = rgba(1.0, 0.55, 0.0, 0.12)
NFZ_COLOR = rgba(0.8, 0.0, 0.8, 0.9)
WEATHER_COLOR = rgba(0.45, 0.45, 0.55, 0.9)
TARGET_COLOR = rgba(0.85, 0.0, 0.0, 1.0)
DESTROYED_COLOR = rgba(0.25, 0.25, 0.25, 1.0)
LOST_COLOR = rgba(0.5, 0.5, 0.5, 0.8)
TEXT_COLOR = rgba(1.0, 1.0, 1.0, 1.0)
#: Per-class UAV colours: class A (electronic warfare), class B (strike).
CLASS_COLORS = {"A": rgba(0.15, 0.45, 1.0, 1.0), "B": rgba(0.1, 0.75, 0.3, 1.0)}
DEFAULT_UAV_COLOR = rgba(0.2, 0.8, 0.9, 1.0)
#: Height drawn for a band that is unbounded (the planner's +-1e5 m stand-in for infinity) [m].
UNBOUNDED_M = 9.0e4


def uav_color(type_name: str) -> Color:
    return CLASS_COLORS.get(uav_class(type_name), DEFAULT_UAV_COLOR)


def quat_body_to_enu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """Rotation of the FLU body frame in ENU as a quaternion ``(x, y, z, w)``.

    ``yaw_rad`` is the paper heading (0 = east, CCW), which is exactly the ENU yaw about +z.
    Pitch nose-up is a *negative* rotation about the body's +y (left) axis, roll
    right-wing-down a positive rotation about +x (forward): q = Rz(yaw) Ry(-pitch) Rx(roll).
    """
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    cp, sp = math.cos(-0.5 * pitch_rad), math.sin(-0.5 * pitch_rad)
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    return x, y, z, w


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def _ts(t_s: float) -> Any:
    ns = int(round(max(t_s, 0.0) * 1e9))
    return fgm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _col(c: Color) -> Any:
    return fgm.Color(r=c["r"], g=c["g"], b=c["b"], a=c["a"])


def color_msg(c: Color) -> Any:
    """``foxglove.Color`` of a colour dict (cache it: built once per UAV)."""
    return _col(c)


_COV0 = [0.0] * 9
_UNKNOWN_COV = fgm.LocationFixPositionCovarianceType.Unknown


def location_fix(uav_id: int, s: UAVState, color: Any) -> bytes:
    """``foxglove.LocationFix`` (protobuf) for one UAV: WGS-84 lat/lon [deg], altitude MSL [m],
    heading [deg clockwise from north]; ``color`` from :func:`color_msg`."""
    heading = (90.0 - math.degrees(_finite(s.yaw_rad))) % 360.0  # paper yaw: 0 = east, CCW
    return fgm.LocationFix(
        timestamp=_ts(s.t_s),
        frame_id=f"uav{uav_id}",
        latitude=_finite(s.lat_deg),
        longitude=_finite(s.lon_deg),
        altitude=_finite(s.alt_msl_m),
        position_covariance=_COV0,
        position_covariance_type=_UNKNOWN_COV,
        heading=heading,
        color=color,
    ).encode()


def frame_transform(uav_id: int, s: UAVState) -> bytes:
    """``foxglove.FrameTransform`` (protobuf) ``world`` -> ``uav<id>`` (ENU position, FLU attitude)."""
    p = s.pos_enu_m.tolist()
    q = quat_body_to_enu(_finite(s.roll_rad), _finite(s.pitch_rad), _finite(s.yaw_rad))
    return fgm.FrameTransform(
        timestamp=_ts(s.t_s),
        parent_frame_id=WORLD_FRAME,
        child_frame_id=f"uav{uav_id}",
        translation=fgm.Vector3(x=_finite(p[0]), y=_finite(p[1]), z=_finite(p[2])),
        rotation=fgm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
    ).encode()


def log_message(t_s: float, level: int, message: str, name: str) -> bytes:
    """``foxglove.Log`` (protobuf); ``level`` 1 debug, 2 info, 3 warning, 4 error, 5 fatal."""
    lv = {1: fgm.LogLevel.Debug, 2: fgm.LogLevel.Info, 3: fgm.LogLevel.Warning, 4: fgm.LogLevel.Error}
    return fgm.Log(
        timestamp=_ts(t_s), level=lv.get(level, fgm.LogLevel.Fatal), message=message, name=name
    ).encode()


# --------------------------------------------------------------------------- scene


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return fgm.Pose(
        position=fgm.Vector3(x=float(x), y=float(y), z=float(z)),
        orientation=fgm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def _v3(x: float, y: float, z: float) -> Any:
    return fgm.Vector3(x=float(x), y=float(y), z=float(z))


def _entity(
    t_s: float,
    eid: str,
    frame_id: str = WORLD_FRAME,
    frame_locked: bool = False,
    meta: dict[str, str] | None = None,
    **prims: Any,
) -> Any:
    return fgm.SceneEntity(
        timestamp=_ts(t_s),
        frame_id=frame_id,
        id=eid,
        lifetime=fgm.Duration(0, 0),  # forever: a later message with the same id replaces it
        frame_locked=frame_locked,
        metadata=[fgm.KeyValuePair(key=k, value=v) for k, v in (meta or {}).items()],
        **prims,
    )


def _text(x: float, y: float, z: float, text: str, color: Color = TEXT_COLOR) -> Any:
    return fgm.TextPrimitive(
        pose=_pose(x, y, z),
        billboard=True,
        font_size=14.0,
        scale_invariant=True,
        color=_col(color),
        text=text,
    )


_LINE_TYPES = {
    0: fgm.LinePrimitiveLineType.LineStrip,
    1: fgm.LinePrimitiveLineType.LineLoop,
    2: fgm.LinePrimitiveLineType.LineList,
}


def _line(
    points: list[tuple[float, float, float]], color: Color, ltype: int = 0, thickness: float = 2.0
) -> Any:
    return fgm.LinePrimitive(
        type=_LINE_TYPES[ltype],
        pose=_pose(),
        thickness=thickness,
        scale_invariant=True,
        points=[fgm.Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in points],
        color=_col(color),
    )


def _prism_lines(polygon: list[list[float]], z0: float, z1: float, color: Color) -> list[Any]:
    """Wire-frame of a vertical prism over ``polygon`` between heights ``z0`` and ``z1``."""
    bottom = [(p[0], p[1], z0) for p in polygon]
    top = [(p[0], p[1], z1) for p in polygon]
    verticals: list[tuple[float, float, float]] = []
    for b, t in zip(bottom, top):
        verticals += [b, t]
    return [_line(bottom, color, 1), _line(top, color, 1), _line(verticals, color, 2, 1.0)]


def display_band(z_min_m: float, z_max_m: float, ceiling_m: float) -> tuple[float, float]:
    """Heights [m] at which a zone's altitude band is drawn.

    A finite band is drawn as it is; an unbounded end (the planner writes +-1e5 m for
    +-inf) is drawn at the ground (0 m) below and at ``ceiling_m`` (the flight's ceiling,
    see :func:`display_ceiling`) above, so the 3-D view spans the flight, not 200 km.
    """
    z0 = 0.0 if z_min_m <= -UNBOUNDED_M else z_min_m
    z1 = ceiling_m if z_max_m >= UNBOUNDED_M else z_max_m
    return z0, max(z1, z0 + 1.0)


def display_ceiling(world: dict[str, Any]) -> float:
    """A drawing ceiling [m]: 1.5 x the highest route point, base or weapon ceiling, at least 500 m."""
    highs = [500.0]
    for wps in world.get("routes", {}).values():
        a = np.asarray(wps, dtype=float).reshape(-1, 3)
        if a.size:
            highs.append(float(np.nanmax(a[:, 2])))
    for b in world.get("bases", {}).values():
        highs.append(float(b[2]))
    for th in world.get("threats", []):
        if th.get("kind") == "weapon":
            highs.append(float(th["alt_max_m"]))
    return 1.5 * max(h for h in highs if math.isfinite(h))


def _threat_entity(th: dict[str, Any], t_s: float, ceiling_m: float) -> Any:
    kind = th["kind"]
    tid = str(th["id"])
    meta = {"kind": kind, "id": tid}
    if kind == "radar":
        e, n, u = (float(v) for v in th["pos_enu_m"])
        r = float(th["range_m"])
        dome = fgm.SpherePrimitive(pose=_pose(e, n, u), size=_v3(2 * r, 2 * r, 2 * r), color=_col(RADAR_ZONE))
        mast = fgm.CubePrimitive(pose=_pose(e, n, u + 15.0), size=_v3(30, 30, 30), color=_col(TARGET_COLOR))
        label = _text(e, n, u + 60.0, f"radar {tid}")
        return _entity(t_s, f"threat/{tid}", meta=meta, spheres=[dome], cubes=[mast], texts=[label])
    if kind == "weapon":
        e, n, u = (float(v) for v in th["pos_enu_m"])
        r_max, r_min, h = float(th["r_max_m"]), float(th["r_min_m"]), float(th["alt_max_m"])
        z0, z1 = display_band(u, h, ceiling_m)  # engages from its site up to alt_max_m
        outer = fgm.CylinderPrimitive(
            pose=_pose(e, n, 0.5 * (z0 + z1)),
            size=_v3(2 * r_max, 2 * r_max, z1 - z0),
            bottom_scale=1.0,
            top_scale=1.0,
            color=_col(RED_ZONE),
        )
        ring = [
            (e + r_min * math.cos(a), n + r_min * math.sin(a), z0)
            for a in np.linspace(0, 2 * math.pi, 48, endpoint=False)
        ]
        return _entity(
            t_s,
            f"threat/{tid}",
            meta=meta,
            cylinders=[outer],
            lines=[_line(ring, TARGET_COLOR, 1)],
            texts=[_text(e, n, z1, f"weapon {tid} (0-{h:.0f} m)")],
        )
    if kind in ("nfz", "weather"):
        poly = [[float(p[0]), float(p[1])] for p in th["polygon_enu_m"]]
        color = NFZ_COLOR if kind == "nfz" else WEATHER_COLOR
        z0, z1 = display_band(float(th["z_min_m"]), float(th["z_max_m"]), ceiling_m)
        cx = sum(p[0] for p in poly) / len(poly)
        cy = sum(p[1] for p in poly) / len(poly)
        top = "unbounded" if float(th["z_max_m"]) >= UNBOUNDED_M else f"{z1:.0f} m"
        return _entity(
            t_s,
            f"threat/{tid}",
            meta=meta,
            lines=_prism_lines(poly, z0, z1, color),
            texts=[_text(cx, cy, z1, f"{kind} {tid} ({z0:.0f} m - {top})")],
        )
    raise ValueError(f"threat {tid!r}: unknown kind {kind!r} (expected radar, weapon, nfz or weather)")


def target_entity(tg: dict[str, Any], t_s: float, destroyed: bool = False) -> Any:
    """A target cube (entity ``target/<id>``): red while intact, dark, flattened and labelled when destroyed."""
    e, n, u = (float(v) for v in tg["pos_enu_m"])
    color = DESTROYED_COLOR if destroyed else TARGET_COLOR
    size = _v3(40.0, 40.0, 6.0) if destroyed else _v3(40.0, 40.0, 20.0)
    cube = fgm.CubePrimitive(pose=_pose(e, n, u + 10.0), size=size, color=_col(color))
    state = "DESTROYED" if destroyed else f"value {float(tg.get('value', 0.0)):g}"
    return _entity(
        t_s,
        f"target/{tg['id']}",
        meta={"kind": "target", "id": str(tg["id"]), "status": "destroyed" if destroyed else "intact"},
        cubes=[cube],
        texts=[_text(e, n, u + 50.0, f"target {tg['id']} ({state})")],
    )


def route_entity(uav_id: int, waypoints_enu_m: np.ndarray, color: Color, t_s: float) -> Any:
    """Planned route of one UAV as a line strip with waypoint dots (entity ``route/<id>``)."""
    pts = [
        (float(e), float(n), float(u)) for e, n, u in np.asarray(waypoints_enu_m, dtype=float).reshape(-1, 3)
    ]
    faded = dict(color, a=0.6)
    dots = [fgm.SpherePrimitive(pose=_pose(*p), size=_v3(25, 25, 25), color=_col(faded)) for p in pts]
    return _entity(
        t_s,
        f"route/{uav_id}",
        meta={"kind": "route", "uav": str(uav_id)},
        lines=[_line(pts, faded, 0, 1.5)],
        spheres=dots,
    )


def uav_body_entity(uav_id: int, type_name: str, t_s: float, status: str = "ok") -> Any:
    """An arrow and label that follow frame ``uav<id>`` (frame-locked); grey with its status once down."""
    alive = status == "ok"
    color = uav_color(type_name) if alive else LOST_COLOR
    arrow = fgm.ArrowPrimitive(
        pose=_pose(),
        shaft_length=40.0,
        shaft_diameter=8.0,
        head_length=20.0,
        head_diameter=20.0,
        color=_col(color),
    )
    label = f"{uav_id} {type_name}" + ("" if alive else f" [{status.upper()}]")
    return _entity(
        t_s,
        f"uav/{uav_id}",
        frame_id=f"uav{uav_id}",
        frame_locked=True,
        meta={"kind": "uav", "id": str(uav_id), "status": status},
        arrows=[arrow],
        texts=[_text(0.0, 0.0, 30.0, label, TEXT_COLOR if alive else LOST_COLOR)],
    )


def world_scene(
    world: dict[str, Any],
    uavs: list[tuple[int, str]],
    t_s: float,
    *,
    status: dict[int, str] | None = None,
    destroyed: set[str] | frozenset[str] = frozenset(),
) -> bytes:
    """The whole scene as one ``foxglove.SceneUpdate`` (protobuf).

    Parameters
    ----------
    world : dict
        The world dict (see :mod:`uavsim.io.telemetry`), routes as currently planned.
    uavs : list of (sysid, type name)
    t_s : float
        Sim time [s] stamped on the entities.
    status : dict, optional
        UAV status by sysid (``"ok"``, ``"lost"``, ``"crashed"``, ...); default all ``"ok"``.
    destroyed : set of str
        Ids of the targets destroyed so far.
    """
    types = dict(uavs)
    status = status or {}
    ceiling = display_ceiling(world)
    ents = [_threat_entity(th, t_s, ceiling) for th in world.get("threats", [])]
    ents += [target_entity(tg, t_s, str(tg["id"]) in destroyed) for tg in world.get("targets", [])]
    for key, wps in world.get("routes", {}).items():
        uid = int(key)
        ents.append(route_entity(uid, np.asarray(wps, dtype=float), uav_color(types.get(uid, "")), t_s))
    ents += [uav_body_entity(uid, tn, t_s, status.get(uid, "ok")) for uid, tn in uavs]
    return fgm.SceneUpdate(entities=ents).encode()


# --------------------------------------------------------------------------- map overlays


def _hex(c: Color) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(round(255 * c[k]) for k in ("r", "g", "b")))


def _style(c: Color, fill: bool) -> dict[str, Any]:
    s: dict[str, Any] = {"color": _hex(c), "weight": 2, "opacity": 0.9}
    if fill:
        s.update(fillColor=_hex(c), fillOpacity=0.15)
    return s


#: ENU -> rounded [lon, lat] of the map picture, by (origin, east, north) (see world_geojson).
_LL_CACHE: dict[tuple, tuple[float, float]] = {}
_LL_CACHE_MAX = 200_000


def world_geojson(
    world: dict[str, Any],
    origin: Origin,
    *,
    status: dict[int, str] | None = None,
    destroyed: set[str] | frozenset[str] = frozenset(),
) -> bytes:
    """``foxglove.GeoJSON`` (protobuf) for the Map panel: threat rings, no-fly zones, targets, routes.

    Geometry in WGS-84 ``[lon, lat]`` (GeoJSON order); every feature carries ``name``,
    ``kind`` and a ``style`` (colour, weight, fill) the Map panel draws.
    """

    o_key = (origin.lat_deg, origin.lon_deg, origin.h_m)

    def ll(e: float, n: float) -> list[float]:
        # The picture is rebuilt on every change (route, status) with mostly the same
        # points: each point's conversion is computed once (same values, same bytes).
        key = (o_key, float(e), float(n))
        hit = _LL_CACHE.get(key)
        if hit is None:
            if len(_LL_CACHE) > _LL_CACHE_MAX:
                _LL_CACHE.clear()
            lat, lon, _ = origin.enu_to_geodetic(float(e), float(n), 0.0)
            hit = _LL_CACHE[key] = (round(float(lon), 7), round(float(lat), 7))
        return list(hit)

    def ring(e: float, n: float, r: float) -> list[list[float]]:
        pts = [ll(e + r * math.cos(a), n + r * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 49)]
        pts[-1] = pts[0]
        return pts

    feats: list[dict[str, Any]] = []

    def add(geom: dict[str, Any], name: str, kind: str, color: Color, fill: bool, **props: Any) -> None:
        feats.append(
            {
                "type": "Feature",
                "geometry": geom,
                "properties": {"name": name, "kind": kind, "style": _style(color, fill), **props},
            }
        )

    for th in world.get("threats", []):
        kind, tid = th["kind"], str(th["id"])
        if kind == "radar":
            e, n, _ = th["pos_enu_m"]
            add(
                {"type": "Polygon", "coordinates": [ring(e, n, th["range_m"])]},
                f"radar {tid}",
                kind,
                RADAR_ZONE | {"a": 1.0},
                True,
            )
        elif kind == "weapon":
            e, n, _ = th["pos_enu_m"]
            add(
                {"type": "Polygon", "coordinates": [ring(e, n, th["r_max_m"])]},
                f"weapon {tid}",
                kind,
                TARGET_COLOR,
                True,
            )
            if th["r_min_m"] > 0:
                add(
                    {"type": "LineString", "coordinates": ring(e, n, th["r_min_m"])},
                    f"weapon {tid} r_min",
                    kind,
                    TARGET_COLOR,
                    False,
                )
        else:
            poly = [ll(p[0], p[1]) for p in th["polygon_enu_m"]]
            poly.append(poly[0])
            color = NFZ_COLOR if kind == "nfz" else WEATHER_COLOR
            add({"type": "Polygon", "coordinates": [poly]}, f"{kind} {tid}", kind, color, True)
    for tg in world.get("targets", []):
        dead = str(tg["id"]) in destroyed
        e, n, _ = tg["pos_enu_m"]
        add(
            {"type": "Point", "coordinates": ll(e, n)},
            f"target {tg['id']}" + (" (destroyed)" if dead else ""),
            "target",
            DESTROYED_COLOR if dead else TARGET_COLOR,
            True,
            status="destroyed" if dead else "intact",
        )
    status = status or {}
    for key, wps in world.get("routes", {}).items():
        pts = [ll(p[0], p[1]) for p in np.asarray(wps, dtype=float).reshape(-1, 3)]
        if len(pts) >= 2:
            st = status.get(int(key), "ok")
            add(
                {"type": "LineString", "coordinates": pts},
                f"route {key}",
                "route",
                rgba(0.2, 0.6, 1.0) if st == "ok" else LOST_COLOR,
                False,
                status=st,
            )
    text = json.dumps({"type": "FeatureCollection", "features": feats}, separators=(",", ":"))
    return fgm.GeoJson(geojson=text).encode()
