"""Outgoing telemetry of the MAVLink link: which messages are due, and their bytes.

The GCS sees an ArduPlane (MAV_AUTOPILOT_ARDUPILOTMEGA, fixed wing): HEARTBEAT carries the
ArduPlane mode number with matching base-mode flags; SYS_STATUS, GPS_RAW_INT,
GLOBAL_POSITION_INT, ATTITUDE and VFR_HUD stream at their sim-time rates, MISSION_CURRENT,
EXTENDED_SYS_STATE and HOME_POSITION at theirs. Unsigned links pack the stream messages
straight to wire order (:data:`~uavsim.io.mavlink_wire.FAST`), byte-identical to pymavlink's
careful path, which clamps odd values and signs (tests compare the two). Frames go to a
:class:`FrameSink` (the link's :class:`~uavsim.io.mavlink_transport.Transport`).
"""

from __future__ import annotations

import math
import struct
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.frames import Origin, yaw_enu_to_compass_cdeg
from uavsim.core.state import UAVState
from uavsim.io.mavlink_mission import MissionProtocol
from uavsim.io.mavlink_wire import (
    FAST,
    PLANE_MODES,
    STREAM_MESSAGES,
    FastPacker,
    base_mode_flags,
    cdeg_from_yaw,
    clamp_i16,
    deg_e7,
    psi_from_yaw,
)

#: Sim-time rates [Hz]: HEARTBEAT 1 Hz, every telemetry message 5 Hz (issue #6 defaults);
#: mission progress and landed state 1 Hz, HOME_POSITION every 5 s (it rarely changes).
DEFAULT_RATES_HZ = {
    "heartbeat": 1.0,
    **{m: 5.0 for m in STREAM_MESSAGES},
    "mission_current": 1.0,
    "extended_sys_state": 1.0,
    "home_position": 0.2,
}
#: Heartbeat-class messages (their own rates, not set by ``--mavlink-rate``).
SLOW_MESSAGES = ("mission_current", "extended_sys_state", "home_position")

SENSORS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
)
_SENSORS = SENSORS
_SYSTEM_STATUS = {
    "ok": mavlink2.MAV_STATE_ACTIVE,
    "returned": mavlink2.MAV_STATE_STANDBY,
    "crashed": mavlink2.MAV_STATE_EMERGENCY,
    "lost": mavlink2.MAV_STATE_FLIGHT_TERMINATION,
}
#: Framing of the cached HOME_POSITION payload (no pymavlink call per stream message).
_HOME_FAST = FastPacker(mavlink2.MAVLink_home_position_message)


class FrameSink(Protocol):
    """Where the streams put their frames (:class:`~uavsim.io.mavlink_transport.Transport`)."""

    t_us: int

    def queue(self, pkt: bytes) -> None:
        """Buffer one frame."""
        ...

    def queue_many(self, pkts: list[bytes]) -> None:
        """Buffer several frames, in order."""
        ...


class LinkView:
    """What the link knows of each UAV, shared by the streams and the request handler.

    Parameters
    ----------
    encoders : dict[int, MAVLink]
        One pymavlink encoder per sysid (sequence numbers and signing state per system).
    origin : Origin
        Scenario origin (geodetic <-> ENU).
    epoch_utc_s : float
        UTC time of sim time 0 [s since 1970].

    Attributes
    ----------
    mode : dict[int, str]
        ArduPlane mode name each UAV reports (``"AUTO"`` at start).
    status : dict[int, str]
        Last ``UAVState.status`` seen per UAV.
    home_alt : dict[int, float]
        Home altitude MSL per UAV [m] (GLOBAL_POSITION_INT.relative_alt).
    """

    def __init__(self, encoders: dict[int, Any], origin: Origin, epoch_utc_s: float) -> None:
        self.enc = encoders
        self.origin = origin
        self.epoch_utc_s = float(epoch_utc_s)
        self.mode: dict[int, str] = {sid: "AUTO" for sid in encoders}
        self.status: dict[int, str] = {sid: "ok" for sid in encoders}
        self.home_alt: dict[int, float] = {sid: origin.h_m for sid in encoders}

    def flying(self, sid: int) -> bool:
        """Whether UAV ``sid`` still flies (its last status is ``ok``)."""
        return self.status.get(sid, "ok") == "ok"


class TelemetryStreams:
    """The telemetry a link sends every tick for every UAV.

    Parameters
    ----------
    view : LinkView
        The UAVs of the link.
    sink : FrameSink
        Where the frames go.
    missions : MissionProtocol
        The mission protocol (progress, MISSION_CURRENT, home).
    rates_hz : dict[str, float]
        Sim-time rates [Hz] per message key (kept by reference: a GCS's SET_MESSAGE_INTERVAL
        or a rate parameter changes it in place).
    signed : bool
        Signed link: every frame through pymavlink's signer (no fast framing).
    """

    def __init__(
        self,
        view: LinkView,
        sink: FrameSink,
        missions: MissionProtocol,
        rates_hz: dict[str, float],
        signed: bool,
    ) -> None:
        self.view = view
        self._sink = sink
        self._queue = sink.queue
        self.missions = missions
        self.rates_hz = rates_hz
        self._fast: dict = {} if signed else FAST  # signing needs pymavlink's signer
        self._last_idx = {k: -1 for k in rates_hz}
        self._fuel0: dict[int, float] = {}
        self._home_alt = view.home_alt
        self._mode = view.mode
        self._status = view.status
        self._home_cache: dict[int, tuple[tuple[float, float, float], Any, bytes]] = {}

    def stream_fast(
        self, m: mavlink2.MAVLink, sid: int, s: UAVState, due: dict[str, bool], tb_ms: int, t_us: int
    ) -> list[bytes]:
        """The due telemetry messages of one UAV, packed straight to wire order.

        Raises ValueError / OverflowError / struct.error on a non-finite or out-of-range
        value; the caller then uses :meth:`_stream_slow`, which clamps. Byte-identical to
        the slow path otherwise (tests check it).
        """
        f = FAST
        out = []
        alt_mm = int(round(s.alt_msl_m * 1000.0))
        hdg = yaw_enu_to_compass_cdeg(s.yaw_rad)
        if due["sys_status"]:
            f0 = self._fuel0.setdefault(sid, s.fuel_kg if s.fuel_kg > 0 else 0.0)
            rem = max(-1, min(100, int(round(100.0 * s.fuel_kg / f0)))) if f0 > 0 else -1
            health = _SENSORS if s.status == "ok" else 0
            fp = f["sys_status"]
            out.append(
                fp.frame_payload(
                    m, fp.st.pack(_SENSORS, _SENSORS, health, 0, 0xFFFF, -1, 0, 0, 0, 0, 0, 0, rem, 0, 0, 0)
                )
            )
        if due["gps_raw_int"] or due["global_position_int"]:
            lat7 = int(round(s.lat_deg * 1e7))
            lon7 = int(round(s.lon_deg * 1e7))
            if due["gps_raw_int"]:
                vel = max(0, min(65534, int(round(s.groundspeed_mps * 100.0))))
                cog = yaw_enu_to_compass_cdeg(s.course_rad)
                fp = f["gps_raw_int"]
                out.append(
                    fp.frame_payload(
                        m,
                        fp.st.pack(
                            t_us,
                            lat7,
                            lon7,
                            alt_mm,
                            100,
                            150,
                            vel,
                            cog,
                            mavlink2.GPS_FIX_TYPE_3D_FIX,
                            12,
                            0,
                            0,
                            0,
                            0,
                            0,
                            0,
                        ),
                    )
                )
            if due["global_position_int"]:
                ve, vn, vu = (
                    s.vel_enu_mps.tolist() if isinstance(s.vel_enu_mps, np.ndarray) else s.vel_enu_mps
                )
                rel = int(round((s.alt_msl_m - self._home_alt[sid]) * 1000.0))
                fp = f["global_position_int"]
                payload = fp.st.pack(
                    tb_ms,
                    lat7,
                    lon7,
                    alt_mm,
                    rel,
                    clamp_i16(vn * 100.0),
                    clamp_i16(ve * 100.0),
                    clamp_i16(-vu * 100.0),
                    hdg,
                )
                out.append(fp.frame_payload(m, payload))
        if due["attitude"]:
            fp = f["attitude"]
            payload = fp.st.pack(
                tb_ms, s.roll_rad, s.pitch_rad, psi_from_yaw(s.yaw_rad), s.p_rps, s.q_rps, s.r_rps
            )
            out.append(fp.frame_payload(m, payload))
        if due["vfr_hud"]:
            climb = float(s.vel_enu_mps[2])
            thr = max(0, min(100, int(round(s.throttle * 100.0))))
            fp = f["vfr_hud"]
            out.append(
                fp.frame_payload(
                    m, fp.st.pack(s.airspeed_mps, s.groundspeed_mps, s.alt_msl_m, climb, hdg // 100, thr)
                )
            )
        return out

    def stream_slow(
        self, m: mavlink2.MAVLink, sid: int, s: UAVState, due: dict[str, bool], tb_ms: int, t_us: int
    ) -> None:
        """The due telemetry messages through pymavlink, clamping every value (signing, odd values)."""
        tx = self._tx
        if due["sys_status"]:
            self._sys_status(m, sid, s)
        if due["gps_raw_int"]:
            self._gps_raw(m, t_us, s)
        if due["global_position_int"]:
            self._global_position(m, sid, tb_ms, s)
        if due["attitude"]:
            tx(
                m,
                "attitude",
                tb_ms,
                s.roll_rad,
                s.pitch_rad,
                psi_from_yaw(s.yaw_rad),
                s.p_rps,
                s.q_rps,
                s.r_rps,
            )
        if due["vfr_hud"]:
            tx(
                m,
                "vfr_hud",
                s.airspeed_mps,
                s.groundspeed_mps,
                cdeg_from_yaw(s.yaw_rad) // 100,
                max(0, min(100, int(round(s.throttle * 100.0)))) if math.isfinite(s.throttle) else 0,
                s.alt_msl_m,
                float(s.vel_enu_mps[2]),
            )

    def _tx(self, m: mavlink2.MAVLink, name: str, *args: float) -> None:
        """Send one message: pymavlink when signing, else the byte-identical fast framing."""
        fp = self._fast.get(name)
        if fp is not None:
            self._queue(fp.frame(m, *args))
        else:
            m.send(getattr(m, name + "_encode")(*args))

    def _sys_status(self, m: mavlink2.MAVLink, sid: int, s: UAVState) -> None:
        f0 = self._fuel0.setdefault(sid, s.fuel_kg if s.fuel_kg > 0 else 0.0)
        remaining = int(round(100.0 * s.fuel_kg / f0)) if f0 > 0 and math.isfinite(s.fuel_kg) else -1
        health = _SENSORS if s.status == "ok" else 0
        # Fuel stands in for battery_remaining; voltage/current unknown (piston engine).
        self._tx(
            m,
            "sys_status",
            _SENSORS,
            _SENSORS,
            health,
            0,
            0xFFFF,
            -1,
            max(-1, min(100, remaining)),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def _gps_raw(self, m: mavlink2.MAVLink, t_us: int, s: UAVState) -> None:
        course = s.course_rad
        self._tx(
            m,
            "gps_raw_int",
            t_us,
            mavlink2.GPS_FIX_TYPE_3D_FIX,
            deg_e7(s.lat_deg),
            deg_e7(s.lon_deg),
            int(round(s.alt_msl_m * 1000.0)) if math.isfinite(s.alt_msl_m) else 0,
            100,  # eph: HDOP 1.0
            150,  # epv: VDOP 1.5
            max(0, min(65534, int(round(s.groundspeed_mps * 100.0))))
            if math.isfinite(s.groundspeed_mps)
            else 0xFFFF,
            cdeg_from_yaw(course),
            12,
        )

    def _global_position(self, m: mavlink2.MAVLink, sid: int, tb_ms: int, s: UAVState) -> None:
        v = s.vel_enu_mps
        alt_mm = int(round(s.alt_msl_m * 1000.0)) if math.isfinite(s.alt_msl_m) else 0
        rel_mm = int(round((s.alt_msl_m - self._home_alt[sid]) * 1000.0)) if math.isfinite(s.alt_msl_m) else 0
        self._tx(
            m,
            "global_position_int",
            tb_ms,
            deg_e7(s.lat_deg),
            deg_e7(s.lon_deg),
            alt_mm,
            rel_mm,
            clamp_i16(v[1] * 100.0),  # NED: vx north
            clamp_i16(v[0] * 100.0),  # vy east
            clamp_i16(-v[2] * 100.0),  # vz down
            cdeg_from_yaw(s.yaw_rad),
        )

    def due(self, t_s: float) -> dict[str, bool]:
        """Which message keys are due at sim time ``t_s`` [s] (each at most once per rate period)."""
        due = {}
        for k, r in self.rates_hz.items():
            if r <= 0.0:
                due[k] = False
                continue
            idx = math.floor(t_s * r + 1e-9)
            due[k] = idx != self._last_idx[k]
            if due[k]:
                self._last_idx[k] = idx
        return due

    def emit(self, t_s: float, states: dict[int, UAVState]) -> None:
        """Queue the messages due at sim time ``t_s`` [s] for every UAV of ``states`` on this link.

        Parameters
        ----------
        t_s : float
            Sim time [s]; the sink's ``t_us`` must already say the same.
        states : dict[int, UAVState]
            State per sysid (others are skipped); their status is noted in the view.
        """
        due = self.due(t_s)
        if any(due.values()):
            tb_ms = int(t_s * 1000.0) & 0xFFFFFFFF
            t_us = int(self.view.epoch_utc_s * 1e6) + self._sink.t_us  # GPS time: UTC microseconds
            stream_due = any(due[k] for k in STREAM_MESSAGES)
            slow_due = any(due[k] for k in SLOW_MESSAGES)
            for sid, s in states.items():
                m = self.view.enc.get(sid)
                if m is None:
                    continue
                self._status[sid] = s.status
                if due["heartbeat"]:
                    self._heartbeat(m, sid, s)
                if slow_due:
                    self._slow(m, sid, s, due)
                if not stream_due:
                    continue
                if due["global_position_int"] and s.status == "ok":
                    self.missions.progress(sid, s.pos_enu_m)
                if self._fast:
                    seq0 = m.seq
                    try:
                        pkts = self.stream_fast(m, sid, s, due, tb_ms, t_us)
                    except (ValueError, OverflowError, TypeError, struct.error):
                        m.seq = seq0  # non-finite or out-of-range value: the careful path below
                    else:
                        if pkts:
                            self._sink.queue_many(pkts)
                        continue
                self.stream_slow(m, sid, s, due, tb_ms, t_us)

    def _slow(self, m: mavlink2.MAVLink, sid: int, s: UAVState, due: dict[str, bool]) -> None:
        if due["mission_current"]:
            self.missions.send_current(sid)
        if due["extended_sys_state"]:
            self._extended_sys_state(m, s)
        if due["home_position"]:
            self.home_position(m, sid)

    def _heartbeat(self, m: mavlink2.MAVLink, sid: int, s: UAVState) -> None:
        flying = s.status == "ok"
        mode = self._mode[sid]
        self._tx(
            m,
            "heartbeat",
            mavlink2.MAV_TYPE_FIXED_WING,
            mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode_flags(mode, flying),
            PLANE_MODES[mode],
            _SYSTEM_STATUS.get(s.status, mavlink2.MAV_STATE_UNINIT),
            3,  # mavlink_version field: always 3
        )

    def _extended_sys_state(self, m: mavlink2.MAVLink, s: UAVState) -> None:
        landed = mavlink2.MAV_LANDED_STATE_IN_AIR if s.status == "ok" else mavlink2.MAV_LANDED_STATE_ON_GROUND
        self._tx(m, "extended_sys_state", mavlink2.MAV_VTOL_STATE_UNDEFINED, landed)

    def home_position(self, m: mavlink2.MAVLink, sid: int) -> None:
        """Send HOME_POSITION of ``sid`` with encoder ``m`` (streamed, and on request)."""
        home = self.missions.missions[sid].home
        hit = self._home_cache.get(sid)
        if hit is None or hit[0] != home:  # streamed: encode once per home, frame the payload after
            lat, lon, h = home
            e, n, u = self.view.origin.geodetic_to_enu(lat, lon, h)
            msg = m.home_position_encode(
                deg_e7(lat),
                deg_e7(lon),
                int(round(h * 1000.0)),
                e,
                n,
                -u,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                int(self.view.epoch_utc_s * 1e6) + self._sink.t_us,
            )
            buf = msg.pack(mavlink2.MAVLink(None, srcSystem=sid, srcComponent=1))
            hit = (home, msg, bytes(buf[10 : 10 + buf[1]]))
            self._home_cache[sid] = hit
        if self._fast:
            self._queue(_HOME_FAST.frame_payload(m, hit[2]))
        else:
            m.send(hit[1])


__all__ = ["DEFAULT_RATES_HZ", "SLOW_MESSAGES", "FrameSink", "LinkView", "TelemetryStreams"]
