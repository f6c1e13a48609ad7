"""MAVLink 2 link to a ground station: one system id per UAV, telemetry out, GCS requests in.

One UDP socket carries every UAV (sysid 1..N, component 1); each UAV has its own pymavlink
encoder so sequence numbers and signing state are per system. Packets produced in one
tick are packed into datagrams of at most :data:`MAX_DATAGRAM` bytes (pymavlink, MAVProxy and
QGroundControl all parse several packets per datagram), which keeps the syscall count low.
Sending never blocks and never raises: errors (ECONNREFUSED when nobody listens, ...) are
counted in :attr:`MavlinkLink.stats`.

The GCS sees an ArduPlane (MAV_AUTOPILOT_ARDUPILOTMEGA, fixed wing): HEARTBEAT carries the
ArduPlane mode number (AUTO while the mission flies, RTL, LOITER, GUIDED) with matching
base-mode flags. Answered requests: parameters (read, and written with PARAM_SET where a
setter is registered, taking effect in flight), the mission both ways
(:mod:`uavsim.io.mavlink_mission`), SET_MODE / MAV_CMD_DO_SET_MODE (AUTO, RTL, LOITER,
GUIDED), RETURN_TO_LAUNCH, DO_REPOSITION and guided MISSION_ITEM (current = 2),
DO_CHANGE_SPEED, GET_HOME_POSITION, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES,
SET_MESSAGE_INTERVAL; FILE_TRANSFER_PROTOCOL is answered with a NAK at once (no FTP server),
so a GCS falls back to the plain parameter protocol without waiting for a time-out. Operator
decisions become :class:`GcsCommand` objects for the mission layer. Messages are filtered on
``target_system``: anything not addressed to one of our sysids is ignored. Several endpoints
(``udpout``, ``udpin``, ``tcp``, ``tcpin``) may be open at once; every packet goes to all.
"""

from __future__ import annotations

import errno
import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.frames import Origin, yaw_enu_to_compass_cdeg
from uavsim.core.state import UAVState
from uavsim.io.mavlink_endpoints import Endpoint, open_endpoint
from uavsim.io.mavlink_mission import MissionProtocol
from uavsim.io.mavlink_wire import (  # noqa: F401 - re-exported: part of this module's API
    DEG_PER_RAD,
    EVENT_SEVERITY,
    FAST,
    PLANE_MODE_NAMES,
    PLANE_MODES,
    SETTABLE_MODES,
    STREAM_MESSAGES,
    ExtendedMessage,
    FastPacker,
    GuardedMAVLink,
    MavlinkConfigError,
    base_mode_flags,
    cdeg_from_yaw,
    clamp_i16,
    deg_e7,
    load_signing_key,
    parse_gcs_url,
    parse_gcs_urls,
    psi_from_yaw,
    signing_timestamp_now,
    statustext_chunks,
)

#: Where ``--gcs`` sends by default (QGroundControl / MAVProxy listen here).
DEFAULT_GCS_URL = "udpout:127.0.0.1:14550"
#: Datagram payload limit; below the common 1500-byte Ethernet MTU minus IP/UDP headers.
MAX_DATAGRAM = 1400
#: Upper bound on socket reads per poll (one tick), per endpoint.
MAX_READS_PER_POLL = 256
#: The socket is read at most this often (wall clock): reads cost a syscall each, and GCS
#: requests only need a human-scale response time. Sim results never depend on it.
MIN_POLL_INTERVAL_S = 0.005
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

_SENSORS = (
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
#: custom_mode values in HEARTBEAT (ArduPlane numbers).
CUSTOM_MODE_MISSION = PLANE_MODES["AUTO"]
CUSTOM_MODE_RTL = PLANE_MODES["RTL"]
_SYSTEM_STATUS = {
    "ok": mavlink2.MAV_STATE_ACTIVE,
    "returned": mavlink2.MAV_STATE_STANDBY,
    "crashed": mavlink2.MAV_STATE_EMERGENCY,
    "lost": mavlink2.MAV_STATE_FLIGHT_TERMINATION,
}
#: MAV_PROTOCOL_CAPABILITY bits of AUTOPILOT_VERSION: what this link really does.
_CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
)
#: Framing of the cached HOME_POSITION payload (no pymavlink call per stream message).
_HOME_FAST = FastPacker(mavlink2.MAVLink_home_position_message)
#: FTP opcodes / error codes (MAVLink FTP protocol).
_FTP_NAK, _FTP_ERR_UNKNOWN_COMMAND = 129, 7
#: Our version in AUTOPILOT_VERSION.flight_sw_version (major.minor.patch, type 255 = release).
_SW_VERSION = (0 << 24) | (13 << 16) | (0 << 8) | 255


@dataclass(frozen=True)
class GcsCommand:
    """An operator decision from the ground station for one UAV.

    Attributes
    ----------
    sysid : int
        Target UAV system id.
    kind : str
        ``"rtl"`` (fly home), ``"loiter"`` (hold where it is), ``"auto"`` (resume the
        mission), ``"guided"`` (hold until a go-to), ``"goto"`` (guided go-to: ``params`` =
        ENU ``(e, n, u)`` [m] about the scenario origin), ``"speed"`` (``params[0]`` airspeed
        [m/s]), ``"mission"`` (uploaded route: ``points`` ENU [m]).
    params : tuple[float, ...]
        The command's parameters (as received for rtl; converted as above otherwise).
    points : tuple
        Waypoints ``((e, n, u), ...)`` [m] of an uploaded mission.
    ack_token : int
        Non-zero when the GCS's COMMAND_ACK waits for the mission's answer: pass the command
        back to :meth:`MavlinkLink.resolve` with the outcome (not part of equality).
    """

    sysid: int
    kind: str
    params: tuple[float, ...] = ()
    points: tuple[tuple[float, float, float], ...] = ()
    ack_token: int = field(default=0, compare=False)


@dataclass
class LinkStats:
    """Counters of a :class:`MavlinkLink` (all cumulative)."""

    packets_sent: int = 0
    datagrams_sent: int = 0
    bytes_sent: int = 0
    send_errors: int = 0
    refused_reports: int = 0
    packets_received: int = 0
    rejected_unsigned: int = 0
    bad_packets: int = 0
    ignored_other_target: int = 0
    commands_accepted: int = 0
    commands_unsupported: int = 0
    commands_refused: int = 0
    last_send_error: str = ""
    errnos: dict[int, int] = field(default_factory=dict)


@dataclass
class _Param:
    value: float
    setter: Callable[[float], float] | None = None  # returns the value in effect


class _Out:
    """File-like sink for a pymavlink encoder: packs packets into the link's datagram buffer."""

    __slots__ = ("link",)

    def __init__(self, link: MavlinkLink) -> None:
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link._queue(buf)


def make_parser(key: bytes | None) -> GuardedMAVLink:
    """Incoming-side parser of one byte stream (signature checked before stream state)."""
    mav = GuardedMAVLink(None, srcSystem=255, srcComponent=0)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.timestamp = signing_timestamp_now()
        # No unsigned message is acceptable once a key is set (issue #6).
        mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: False
    return mav


class _Streams:
    """Telemetry encoding of :class:`MavlinkLink` (fast unsigned framing and careful path)."""

    _fast: dict
    _fuel0: dict[int, float]
    _home_alt: dict[int, float]

    _queue: Callable[[bytes], None]  # provided by MavlinkLink: send one packed frame

    def _stream_fast(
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

    def _stream_slow(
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


class MavlinkLink(_Streams):
    """MAVLink 2 endpoint(s) speaking for a fleet of UAVs.

    Parameters
    ----------
    url : str or list of str
        One or more of ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT``,
        ``tcpin:HOST:PORT`` (see :func:`parse_gcs_url`); a string may list several, comma-separated.
    sysids : list[int]
        System ids 1..255, one per UAV.
    origin : Origin
        Scenario origin (for mission item geodetic coordinates).
    listen : str
        Local address ``udpout`` sockets bind to (receive GCS replies there).
    rates_hz : dict, optional
        Per-message rates in sim time [Hz], keys from :data:`DEFAULT_RATES_HZ`.
    signing_key : bytes, optional
        32-byte MAVLink 2 secret key: outgoing packets signed, unsigned incoming rejected.
    tlog_path : Path, optional
        Write every packet sent to this ``.tlog`` (8-byte big-endian microsecond stamp +
        packet; stamp = ``epoch_utc_s`` + sim time).
    params : dict, optional
        ``{sysid: {NAME: value}}`` extra read-only parameters (e.g. ``CRUISE_SPEED`` [m/s]);
        writable ones are added with :meth:`add_param`.
    epoch_utc_s : float, optional
        UTC time of sim time 0 [s since 1970] (GPS time, tlog stamps); default: now.
    """

    def __init__(
        self,
        url: str | list[str],
        sysids: list[int],
        origin: Origin,
        listen: str = "127.0.0.1",
        rates_hz: dict[str, float] | None = None,
        signing_key: bytes | None = None,
        tlog_path: Path | None = None,
        params: dict[int, dict[str, float]] | None = None,
        epoch_utc_s: float | None = None,
    ) -> None:
        parsed = parse_gcs_urls(url)
        self.mode = parsed[0][0]
        for sid in sysids:
            if not 1 <= int(sid) <= 255:
                raise MavlinkConfigError(f"sysid {sid} out of range 1..255")
        if len(set(sysids)) != len(sysids):
            raise MavlinkConfigError("duplicate sysids")
        if signing_key is not None and len(signing_key) != 32:
            raise MavlinkConfigError("MAVLink 2 signing key must be 32 bytes")
        self.rates_hz = dict(DEFAULT_RATES_HZ)
        for k, v in (rates_hz or {}).items():
            self._check_rate(k, v)
            self.rates_hz[k] = float(v)
        self.origin = origin
        self.stats = LinkStats()
        self._key = signing_key
        self.endpoints: list[Endpoint] = []
        try:
            for (mode, host, port), u in zip(parsed, _split_urls(url)):
                self.endpoints.append(
                    open_endpoint(u, mode, host, port, listen, lambda: make_parser(signing_key))
                )
        except BaseException:
            for ep in self.endpoints:
                ep.close()
            raise
        self._buf = bytearray()
        self._tlog = open(tlog_path, "wb", buffering=256 * 1024) if tlog_path is not None else None
        self.epoch_utc_s = time.time() if epoch_utc_s is None else float(epoch_utc_s)
        self._tlog_base_us = int(self.epoch_utc_s * 1e6)
        self._t_us = 0
        self._signed = signing_key is not None
        self._fast = {} if self._signed else FAST  # signing needs pymavlink's signer
        self._enc: dict[int, mavlink2.MAVLink] = {}
        out = _Out(self)
        for sid in sysids:
            m = mavlink2.MAVLink(out, srcSystem=int(sid), srcComponent=1)
            if signing_key is not None:
                m.signing.secret_key = signing_key
                m.signing.sign_outgoing = True
                m.signing.link_id = 0
                m.signing.timestamp = signing_timestamp_now()
            self._enc[int(sid)] = m
        self._last_idx = {k: -1 for k in self.rates_hz}
        self.missions = MissionProtocol(origin, list(self._enc), self._send_msg, self._uploaded, self._text3)
        self._params: dict[int, dict[str, _Param]] = {}
        for sid in self._enc:
            p = {"SYSID_THISMAV": _Param(float(sid))}
            for name, key in (("TELEM_HB_HZ", "heartbeat"), ("TELEM_POS_HZ", "global_position_int")):
                p[name] = _Param(self.rates_hz[key], self._rate_setter(key))
            p["WP_RADIUS"] = _Param(self.missions.accept_radius_m, self._set_wp_radius)
            self._params[sid] = p
            for name, val in (params or {}).get(sid, {}).items():
                self.add_param(sid, name, val)
        self._mode: dict[int, str] = {sid: "AUTO" for sid in self._enc}
        self._status: dict[int, str] = {sid: "ok" for sid in self._enc}
        self._fuel0: dict[int, float] = {}
        self._home_alt: dict[int, float] = {sid: origin.h_m for sid in self._enc}
        self._commands: list[GcsCommand] = []
        # COMMAND_ACKs that wait for the mission's decision: token -> (connection, command, gcs ids)
        self._pending_acks: dict[int, tuple[Any, int, int, int]] = {}
        self._next_ack_token = 1
        self._home_cache: dict[int, tuple[tuple[float, float, float], Any, bytes]] = {}
        self._text_id = 0
        self._last_poll = -math.inf
        self._closed = False

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def _check_rate(k: str, v: Any) -> None:
        if k not in DEFAULT_RATES_HZ:
            raise MavlinkConfigError(
                f"unknown MAVLink rate key {k!r}; expected one of {sorted(DEFAULT_RATES_HZ)}"
            )
        if not (isinstance(v, (int, float)) and v >= 0.0 and math.isfinite(v)) or v > 1000.0:
            raise MavlinkConfigError(f"rate {k}={v!r}: must be a finite number in 0..1000 Hz (0 disables)")

    def _rate_setter(self, key: str) -> Callable[[float], float]:
        def setter(v: float) -> float:
            self._check_rate(key, v)
            keys = STREAM_MESSAGES if key == "global_position_int" else (key,)
            for k in keys:
                self.rates_hz[k] = float(v)
            for sid in self._params:  # one rate for the whole link: every UAV shows it
                name = "TELEM_HB_HZ" if key == "heartbeat" else "TELEM_POS_HZ"
                self._params[sid][name].value = float(v)
            return float(v)

        return setter

    def _set_wp_radius(self, v: float) -> float:
        if not (math.isfinite(v) and 10.0 <= v <= 5000.0):
            raise ValueError("WP_RADIUS must be 10..5000 m")
        self.missions.accept_radius_m = float(v)
        for sid in self._params:
            self._params[sid]["WP_RADIUS"].value = float(v)
        return float(v)

    def add_param(
        self, sysid: int, name: str, value: float, setter: Callable[[float], float] | None = None
    ) -> None:
        """Parameter ``name`` of ``sysid``; with ``setter`` it is writable (PARAM_SET calls
        ``setter(value)``, which applies it in flight and returns the value in effect, or raises
        ValueError to refuse)."""
        if len(name) > 16:
            raise MavlinkConfigError(f"parameter name {name!r} longer than 16 characters")
        self._params[int(sysid)][name] = _Param(float(value), setter)

    @property
    def local_address(self) -> tuple[str, int]:
        """``(host, port)`` the first endpoint is bound to (where GCS replies arrive)."""
        return self.endpoints[0].local_address

    @property
    def validator(self):
        """``validator(sysid, points_enu_m) -> reason or None`` for uploaded missions."""
        return self.missions.validator

    @validator.setter
    def validator(self, fn) -> None:
        self.missions.validator = fn

    # ------------------------------------------------------------------ sending
    def _queue(self, pkt: bytes) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", self._tlog_base_us + self._t_us))
            self._tlog.write(pkt)
        self.stats.packets_sent += 1
        if len(self._buf) + len(pkt) > MAX_DATAGRAM:
            self._send_buffer()
        self._buf += pkt

    def _queue_many(self, pkts: list[bytes]) -> None:
        """:meth:`_queue` for several frames in order (the same tlog and datagram bytes),
        with one tlog write: every frame of a tick carries the same time stamp."""
        if self._tlog is not None:
            stamp = struct.pack(">Q", self._tlog_base_us + self._t_us)
            self._tlog.write(stamp + stamp.join(pkts))
        self.stats.packets_sent += len(pkts)
        buf = self._buf  # _send_buffer empties this same bytearray in place
        for pkt in pkts:
            if len(buf) + len(pkt) > MAX_DATAGRAM:
                self._send_buffer()
            buf += pkt

    def _send_buffer(self) -> None:
        if not self._buf:
            return
        data = bytes(self._buf)
        self._buf.clear()
        for ep in self.endpoints:
            try:
                ep.send(data)
                self.stats.datagrams_sent += 1
                self.stats.bytes_sent += len(data)
            except OSError as exc:  # ECONNREFUSED / EAGAIN / unreachable: a GCS link must never stop the sim
                self.stats.send_errors += 1
                self.stats.errnos[exc.errno or 0] = self.stats.errnos.get(exc.errno or 0, 0) + 1
                self.stats.last_send_error = errno.errorcode.get(exc.errno or 0, str(exc))

    def _send_msg(self, sid: int, msg: Any) -> None:
        m = self._enc.get(sid)
        if m is None or self._closed:
            return
        fp = self._fast.get("mission_current") if msg.id == mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT else None
        if fp is not None and isinstance(msg, ExtendedMessage):  # streamed at 1 Hz per UAV: skip pymavlink
            self._queue(fp.frame_payload(m, msg._payload))
        else:
            m.send(msg)

    def set_home(self, sysid: int, alt_msl_m: float, home_enu_m: np.ndarray | None = None) -> None:
        """Home of ``sysid``: altitude MSL [m] (GLOBAL_POSITION_INT.relative_alt) and position."""
        self._home_alt[sysid] = float(alt_msl_m)
        if home_enu_m is not None:
            self.missions.set_home(sysid, np.asarray(home_enu_m, float))

    def set_mission(self, sysid: int, items_geo: list[tuple[float, float, float]]) -> None:
        """Planned route of ``sysid`` as ``[(lat [deg], lon [deg], alt MSL [m]), ...]``."""
        if sysid not in self._enc:
            raise KeyError(f"sysid {sysid} is not on this link")
        enu = np.array([self.origin.geodetic_to_enu(*map(float, p)) for p in items_geo], float).reshape(-1, 3)
        self.missions.set_route(sysid, enu)

    def set_mission_enu(self, sysid: int, wps_enu_m: np.ndarray) -> None:
        """Planned route of ``sysid`` in ENU [m] (a re-plan: announced to the GCS)."""
        if sysid not in self._enc:
            raise KeyError(f"sysid {sysid} is not on this link")
        self.missions.set_route(sysid, np.asarray(wps_enu_m, float))

    def mission(self, sysid: int) -> list[tuple[float, float, float]]:
        return self.missions.route_geo(sysid)

    def set_mode(self, sysid: int, mode: str) -> None:
        """ArduPlane mode name ``sysid`` reports (the mission layer's decision stands)."""
        if mode not in PLANE_MODES:
            raise ValueError(f"unknown mode {mode!r}")
        if sysid in self._mode:
            self._mode[sysid] = mode

    def mode_of(self, sysid: int) -> str:
        return self._mode[sysid]

    def _due(self, t_s: float) -> dict[str, bool]:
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

    def tick(self, t_s: float, states: dict[int, UAVState]) -> None:
        """Send the messages due at sim time ``t_s`` [s] for every UAV, then answer the GCS."""
        if self._closed:
            return
        self._t_us = int(t_s * 1e6)
        due = self._due(t_s)
        if any(due.values()):
            tb_ms = int(t_s * 1000.0) & 0xFFFFFFFF
            t_us = int(self.epoch_utc_s * 1e6) + self._t_us  # GPS time: UTC microseconds
            stream_due = any(due[k] for k in STREAM_MESSAGES)
            slow_due = any(due[k] for k in SLOW_MESSAGES)
            for sid, s in states.items():
                m = self._enc.get(sid)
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
                        pkts = self._stream_fast(m, sid, s, due, tb_ms, t_us)
                    except (ValueError, OverflowError, TypeError, struct.error):
                        m.seq = seq0  # non-finite or out-of-range value: the careful path below
                    else:
                        if pkts:
                            self._queue_many(pkts)
                        continue
                self._stream_slow(m, sid, s, due, tb_ms, t_us)
        self.poll_incoming()
        self._send_buffer()

    def _slow(self, m: mavlink2.MAVLink, sid: int, s: UAVState, due: dict[str, bool]) -> None:
        if due["mission_current"]:
            self.missions.send_current(sid)
        if due["extended_sys_state"]:
            self._extended_sys_state(m, s)
        if due["home_position"]:
            self._home_position(m, sid)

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

    def _home_position(self, m: mavlink2.MAVLink, sid: int) -> None:
        home = self.missions.missions[sid].home
        hit = self._home_cache.get(sid)
        if hit is None or hit[0] != home:  # streamed: encode once per home, frame the payload after
            lat, lon, h = home
            e, n, u = self.origin.geodetic_to_enu(lat, lon, h)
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
                int(self.epoch_utc_s * 1e6) + self._t_us,
            )
            buf = msg.pack(mavlink2.MAVLink(None, srcSystem=sid, srcComponent=1))
            hit = (home, msg, bytes(buf[10 : 10 + buf[1]]))
            self._home_cache[sid] = hit
        if self._fast:
            self._queue(_HOME_FAST.frame_payload(m, hit[2]))
        else:
            m.send(hit[1])

    def _autopilot_version(self, m: mavlink2.MAVLink, sid: int) -> None:
        m.send(
            m.autopilot_version_encode(
                _CAPABILITIES, _SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, sid, [0] * 18
            )
        )

    def status_text(self, sysid: int | None, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT from ``sysid`` (``None``: a mission-wide text, sent by the first UAV).

        Texts longer than 50 bytes go as MAVLink 2 chunks sharing one ``id`` (``chunk_seq``
        0, 1, ...), which MAVProxy and QGroundControl re-assemble.
        """
        if self._closed or not self._enc:
            return
        m = self._enc.get(sysid if sysid is not None else next(iter(self._enc)))
        if m is None:
            return
        chunks = statustext_chunks(text)
        if len(chunks) == 1:
            m.send(m.statustext_encode(severity, chunks[0], 0, 0))
            return
        self._text_id = self._text_id % 0xFFFF + 1
        for k, c in enumerate(chunks):
            m.send(m.statustext_encode(severity, c, self._text_id, k))

    def _text3(self, sid: int, text: str, severity: int) -> None:
        self.status_text(sid, text, severity)

    # ------------------------------------------------------------------ receiving
    def poll_incoming(self) -> None:
        """Read what waits on every endpoint and answer it (non-blocking).

        Reads at most every :data:`MIN_POLL_INTERVAL_S` of wall time and at most
        :data:`MAX_READS_PER_POLL` reads per endpoint per call, so neither a fast sim nor a
        flood (or a socket stuck in an error state) can make polling expensive; the rest waits.
        Nothing a peer sends can raise out of here.
        """
        if self._closed:
            return
        now = time.monotonic()
        if now - self._last_poll < MIN_POLL_INTERVAL_S:
            return  # a fast sim ticks every few hundred us; the GCS needs no such rate
        self._last_poll = now
        for ep in self.endpoints:
            try:
                chunks = ep.recv()
            except OSError:
                self.stats.refused_reports += 1
                continue
            self.stats.refused_reports = sum(getattr(e, "refused", 0) for e in self.endpoints) or (
                self.stats.refused_reports
            )
            for parser, data in chunks:
                try:
                    msgs = parser.parse_buffer(data) or []
                except Exception:  # pymavlink raises MAVError and, on odd bytes, others
                    self.stats.bad_packets += 1
                    continue
                for msg in msgs:
                    try:
                        self._handle(msg)
                    except Exception:  # a malformed field (e.g. NaN seq) must not stop the run
                        self.stats.bad_packets += 1

    def _handle(self, msg: mavlink2.MAVLink_message) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            if "signature" in getattr(msg, "reason", ""):
                self.stats.rejected_unsigned += 1
            else:
                self.stats.bad_packets += 1
            return
        self.stats.packets_received += 1
        target = getattr(msg, "target_system", None)
        if target is None:
            return  # HEARTBEAT etc. from the GCS: nothing to answer
        m = self._enc.get(target)
        if m is None:
            self.stats.ignored_other_target += 1
            return
        comp = getattr(msg, "target_component", 0)
        if comp not in (0, 1):
            self.stats.ignored_other_target += 1
            return
        gs, gc = msg.get_srcSystem(), msg.get_srcComponent()
        mp = self.missions
        if mtype == "PARAM_REQUEST_LIST":
            for i, (name, p) in enumerate(self._params[target].items()):
                self._param_value(m, target, name, p.value, i)
        elif mtype == "PARAM_REQUEST_READ":
            self._param_read(m, target, msg.param_id, msg.param_index)
        elif mtype == "PARAM_SET":
            self._param_set(m, target, msg.param_id, msg.param_value)
        elif mtype == "MISSION_REQUEST_LIST":
            mp.request_list(target, gs, gc, msg.mission_type)
        elif mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            mp.request_item(target, gs, gc, msg.seq, msg.mission_type, mtype == "MISSION_REQUEST_INT")
        elif mtype == "MISSION_COUNT":
            mp.count_in(target, gs, gc, msg.count, msg.mission_type)
        elif mtype in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if msg.current == 2:  # ArduPilot's guided go-to
                as_int = mtype == "MISSION_ITEM_INT"
                lat, lon = (msg.x / 1e7, msg.y / 1e7) if as_int else (msg.x, msg.y)
                ok = self._goto(target, lat, lon, msg.z, msg.frame)
                result = mavlink2.MAV_MISSION_ACCEPTED if ok else mavlink2.MAV_MISSION_ERROR
                m.send(m.mission_ack_encode(gs, gc, result, msg.mission_type))
            else:
                mp.item_in(target, msg, mtype == "MISSION_ITEM_INT")
        elif mtype == "MISSION_CLEAR_ALL":
            m.send(m.mission_ack_encode(gs, gc, mavlink2.MAV_MISSION_DENIED, msg.mission_type))
            self.status_text(target, "Mission clear refused: the route is the mission's plan", 4)
        elif mtype in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m, target, gs, gc, msg)
        elif mtype == "SET_MODE":
            result = self._set_mode(target, msg.base_mode, msg.custom_mode)
            m.send(m.command_ack_encode(mavlink2.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, gs, gc))
        elif mtype == "FILE_TRANSFER_PROTOCOL":
            self._ftp_nak(m, gs, gc, bytes(msg.payload))

    def _param_value(self, m: mavlink2.MAVLink, sid: int, name: str, val: float, idx: int) -> None:
        n = len(self._params[sid])
        m.send(m.param_value_encode(name.encode(), float(val), mavlink2.MAV_PARAM_TYPE_REAL32, n, idx))

    @staticmethod
    def _pid(pid: str | bytes) -> str:
        if isinstance(pid, bytes):
            pid = pid.decode("utf-8", "replace")
        return pid.rstrip("\x00")

    def _param_read(self, m: mavlink2.MAVLink, sid: int, pid: str | bytes, index: int) -> None:
        names = list(self._params[sid])
        pid = self._pid(pid)
        if index >= 0:
            if index < len(names):
                self._param_value(m, sid, names[index], self._params[sid][names[index]].value, index)
        elif pid in self._params[sid]:
            self._param_value(m, sid, pid, self._params[sid][pid].value, names.index(pid))

    def _param_set(self, m: mavlink2.MAVLink, sid: int, pid: str | bytes, value: float) -> None:
        """Write a parameter (its setter applies it in flight); always answer the value in effect."""
        name = self._pid(pid)
        p = self._params[sid].get(name)
        if p is None:
            return  # unknown name: no answer, as ArduPilot (the GCS times out and reports it)
        if p.setter is None:
            self.status_text(sid, f"{name} is read-only", mavlink2.MAV_SEVERITY_WARNING)
        else:
            try:
                p.value = float(p.setter(float(value)))
            except (ValueError, TypeError, MavlinkConfigError) as exc:
                self.status_text(sid, f"{name}={value:g} refused: {exc}", mavlink2.MAV_SEVERITY_WARNING)
        self._param_read(m, sid, name, -1)

    def _ftp_nak(self, m: mavlink2.MAVLink, gs: int, gc: int, req: bytes) -> None:
        """No FTP server here: NAK every request at once (MAVLink FTP header + error code)."""
        seq = int.from_bytes(req[0:2], "little") if len(req) >= 2 else 0
        session = req[2] if len(req) > 2 else 0
        opcode = req[3] if len(req) > 3 else 0
        if opcode in (_FTP_NAK, 128):  # never answer an answer
            return
        hdr = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, _FTP_NAK, 1, opcode, 0, 0, 0)
        payload = list(hdr + bytes([_FTP_ERR_UNKNOWN_COMMAND]))
        payload += [0] * (251 - len(payload))
        m.send(m.file_transfer_protocol_encode(0, gs, gc, payload))

    # ------------------------------------------------------------------ operator commands
    def _flying(self, sid: int) -> bool:
        return self._status.get(sid, "ok") == "ok"

    def _push(self, cmd: GcsCommand, mode: str | None) -> int:
        if not self._flying(cmd.sysid):
            return mavlink2.MAV_RESULT_FAILED  # nothing left to fly
        self._commands.append(cmd)
        if mode is not None:
            self._mode[cmd.sysid] = mode
        self.stats.commands_accepted += 1
        return mavlink2.MAV_RESULT_ACCEPTED

    def _set_mode(self, sid: int, base_mode: float, custom_mode: float) -> int:
        if not (int(base_mode) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return mavlink2.MAV_RESULT_UNSUPPORTED  # only ArduPlane custom modes mean anything here
        name = PLANE_MODE_NAMES.get(int(custom_mode)) if math.isfinite(custom_mode) else None
        if name not in SETTABLE_MODES:
            self.status_text(sid, f"Mode {name or int(custom_mode)} not available", 4)
            return mavlink2.MAV_RESULT_DENIED
        if name == self._mode[sid] and name != "AUTO":
            return mavlink2.MAV_RESULT_ACCEPTED if self._flying(sid) else mavlink2.MAV_RESULT_FAILED
        return self._push(GcsCommand(sid, SETTABLE_MODES[name]), name)

    def _goto(self, sid: int, lat: float, lon: float, alt: float, frame: int) -> bool:
        if not all(math.isfinite(v) for v in (lat, lon, alt)) or not (
            -90 <= lat <= 90 and -180 <= lon <= 180
        ):
            return False
        if frame in (
            mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ):
            alt += self._home_alt[sid]
        e, n, u = self.origin.geodetic_to_enu(lat, lon, alt)
        return self._push(GcsCommand(sid, "goto", (float(e), float(n), float(u))), "GUIDED") == 0

    def _command(
        self, m: mavlink2.MAVLink, sid: int, gs: int, gc: int, msg: mavlink2.MAVLink_message
    ) -> None:
        cmd = msg.command
        c = mavlink2
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        if cmd == c.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self._mode[sid] == "RTL" and self._flying(sid):
                result = c.MAV_RESULT_ACCEPTED
            else:
                result = self._push(GcsCommand(sid, "rtl", tuple(float(x) for x in p)), "RTL")
        elif cmd == c.MAV_CMD_DO_SET_MODE:
            result = self._set_mode(sid, msg.param1, msg.param2)
        elif cmd == c.MAV_CMD_DO_REPOSITION:
            if msg.get_type() == "COMMAND_INT":
                lat, lon, frame = msg.x / 1e7, msg.y / 1e7, msg.frame
            else:
                lat, lon, frame = msg.param5, msg.param6, c.MAV_FRAME_GLOBAL
            ok = self._goto(sid, lat, lon, msg.z if msg.get_type() == "COMMAND_INT" else msg.param7, frame)
            result = c.MAV_RESULT_ACCEPTED if ok else c.MAV_RESULT_DENIED
        elif cmd == c.MAV_CMD_DO_CHANGE_SPEED:
            v = float(msg.param2)
            if v == -1.0:
                result = c.MAV_RESULT_ACCEPTED  # -1: no change
            elif not (math.isfinite(v) and 5.0 <= v <= 200.0):
                result = c.MAV_RESULT_DENIED
            else:
                # only the mission knows whether it may change this UAV's speed (formation,
                # coordinated arrival): the ACK waits for its answer (resolve)
                token = self._next_ack_token
                result = self._push(GcsCommand(sid, "speed", (v,), ack_token=token), None)
                if result == c.MAV_RESULT_ACCEPTED:
                    self._next_ack_token += 1
                    self._pending_acks[token] = (m, cmd, gs, gc)
                    return
        elif cmd == c.MAV_CMD_GET_HOME_POSITION:
            self._home_position(m, sid)
            result = c.MAV_RESULT_ACCEPTED
        elif cmd == c.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._autopilot_version(m, sid)
            result = c.MAV_RESULT_ACCEPTED
        elif cmd == c.MAV_CMD_REQUEST_MESSAGE:
            result = self._request_message(m, sid, msg.param1)
        elif cmd == c.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._message_interval(msg.param1, msg.param2)
        else:
            result = c.MAV_RESULT_UNSUPPORTED
            self.stats.commands_unsupported += 1
        m.send(m.command_ack_encode(cmd, result, 0, 0, gs, gc))

    def _request_message(self, m: mavlink2.MAVLink, sid: int, msg_id: float) -> int:
        c = mavlink2
        mid = int(msg_id) if math.isfinite(msg_id) else -1
        if mid == c.MAVLINK_MSG_ID_HOME_POSITION:
            self._home_position(m, sid)
        elif mid == c.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._autopilot_version(m, sid)
        elif mid == c.MAVLINK_MSG_ID_MISSION_CURRENT:
            self.missions.send_current(sid)
        elif mid == c.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            m.send(
                m.extended_sys_state_encode(
                    c.MAV_VTOL_STATE_UNDEFINED,
                    c.MAV_LANDED_STATE_IN_AIR if self._flying(sid) else c.MAV_LANDED_STATE_ON_GROUND,
                )
            )
        else:
            return c.MAV_RESULT_UNSUPPORTED
        return c.MAV_RESULT_ACCEPTED

    def _message_interval(self, msg_id: float, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL for one of our streams (link-wide: one rate for every UAV)."""
        names = {getattr(mavlink2, f"MAVLINK_MSG_ID_{k.upper()}"): k for k in self.rates_hz}
        key = names.get(int(msg_id)) if math.isfinite(msg_id) else None
        if key is None or not math.isfinite(interval_us):
            return mavlink2.MAV_RESULT_UNSUPPORTED
        hz = (
            0.0
            if interval_us == -1
            else (DEFAULT_RATES_HZ[key] if interval_us == 0 else 1e6 / max(interval_us, 1.0))
        )
        if not 0.0 <= hz <= 50.0:
            return mavlink2.MAV_RESULT_DENIED
        self.rates_hz[key] = hz
        return mavlink2.MAV_RESULT_ACCEPTED

    def _uploaded(self, sid: int, wps_enu_m: np.ndarray) -> None:
        pts = tuple(tuple(float(v) for v in p) for p in wps_enu_m)
        self._push(GcsCommand(sid, "mission", (), pts), "AUTO")  # type: ignore[arg-type]

    def resolve(self, cmd: GcsCommand, accepted: bool) -> None:
        """Send the COMMAND_ACK that waited for the mission's answer to ``cmd``.

        Parameters
        ----------
        cmd : GcsCommand
            A command from :meth:`take_commands`; one without an ``ack_token`` was
            acknowledged on arrival and is ignored here.
        accepted : bool
            True: ACCEPTED; False: DENIED (the reason goes out as a STATUSTEXT from the mission).
        """
        pending = self._pending_acks.pop(cmd.ack_token, None)
        if pending is None:
            return
        m, command, gs, gc = pending
        result = mavlink2.MAV_RESULT_ACCEPTED if accepted else mavlink2.MAV_RESULT_DENIED
        if not accepted:
            self.stats.commands_accepted -= 1  # counted on arrival; the mission refused it
            self.stats.commands_refused += 1
        m.send(m.command_ack_encode(command, result, 0, 0, gs, gc))
        self._send_buffer()

    def take_commands(self) -> list[GcsCommand]:
        """Commands received since the last call (after reading the sockets)."""
        self.poll_incoming()
        self._send_buffer()
        out, self._commands = self._commands, []
        return out

    def flush(self) -> None:
        """Send any buffered packets and push the tlog to the OS."""
        if self._closed:
            return
        self._send_buffer()
        if self._tlog is not None:
            self._tlog.flush()

    def close(self) -> None:
        """Send what is buffered and close; safe to call twice, never raises for a dead GCS."""
        if self._closed:
            return
        try:
            self._send_buffer()
        finally:
            self._closed = True
            try:
                for ep in self.endpoints:
                    ep.close()
            finally:
                if self._tlog is not None:
                    self._tlog.close()


def _split_urls(urls: str | list[str] | tuple[str, ...]) -> list[str]:
    items = [urls] if isinstance(urls, str) else list(urls)
    return [u.strip() for item in items for u in str(item).split(",") if u.strip()]
