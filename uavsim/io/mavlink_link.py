"""MAVLink 2 link to a ground station: one system id per UAV, telemetry out, GCS requests in.

One UDP socket carries every UAV (sysid 1..N, component 1); each UAV has its own pymavlink
encoder so sequence numbers and signing state are per system. :class:`MavlinkLink` is a thin
facade over its parts, each with one job:
:mod:`~uavsim.io.mavlink_transport` (datagram packing, endpoints, tlog, :class:`LinkStats`:
sending never blocks and never raises, errors are counted),
:mod:`~uavsim.io.mavlink_streams` (which telemetry is due, and its bytes: the GCS sees an
ArduPlane, HEARTBEAT with the ArduPlane mode number and matching base-mode flags),
:mod:`~uavsim.io.mavlink_requests` (parameters, missions, modes and commands from the GCS,
turned into :class:`GcsCommand` objects for the mission layer),
:mod:`~uavsim.io.mavlink_params` (the parameter tables) and
:mod:`~uavsim.io.mavlink_mission` (the mission protocol). Messages are filtered on
``target_system``: anything not addressed to one of our sysids is ignored. Several endpoints
(``udpout``, ``udpin``, ``tcp``, ``tcpin``) may be open at once; every packet goes to all.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.frames import Origin
from uavsim.core.state import UAVState
from uavsim.io.mavlink_endpoints import Endpoint, open_endpoint
from uavsim.io.mavlink_mission import MissionProtocol
from uavsim.io.mavlink_params import ParamTable, check_rate
from uavsim.io.mavlink_requests import GcsCommand, GcsRequests
from uavsim.io.mavlink_streams import DEFAULT_RATES_HZ, SLOW_MESSAGES, LinkView, TelemetryStreams
from uavsim.io.mavlink_transport import MAX_DATAGRAM, EncoderSink, LinkStats, Transport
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
#: Upper bound on socket reads per poll (one tick), per endpoint.
MAX_READS_PER_POLL = 256
#: The socket is read at most this often (wall clock): reads cost a syscall each, and GCS
#: requests only need a human-scale response time. Sim results never depend on it.
MIN_POLL_INTERVAL_S = 0.005
#: custom_mode values in HEARTBEAT (ArduPlane numbers).
CUSTOM_MODE_MISSION = PLANE_MODES["AUTO"]
CUSTOM_MODE_RTL = PLANE_MODES["RTL"]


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


class MavlinkLink:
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

    Attributes
    ----------
    stats : LinkStats
        Counters.
    rates_hz : dict[str, float]
        Sim-time rates [Hz] per message key (a GCS may change them).
    endpoints : list of Endpoint
        The open endpoints.
    missions : MissionProtocol
        The mission protocol (routes, uploads, progress).
    transport, streams, requests, params : the parts
        :class:`~uavsim.io.mavlink_transport.Transport`,
        :class:`~uavsim.io.mavlink_streams.TelemetryStreams`,
        :class:`~uavsim.io.mavlink_requests.GcsRequests`,
        :class:`~uavsim.io.mavlink_params.ParamTable`.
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
            check_rate(k, v, DEFAULT_RATES_HZ)
            self.rates_hz[k] = float(v)
        self.origin = origin
        self.stats = LinkStats()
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
        self.epoch_utc_s = time.time() if epoch_utc_s is None else float(epoch_utc_s)
        self.transport = Transport(self.endpoints, self.stats, tlog_path, int(self.epoch_utc_s * 1e6))
        self._fast = {} if signing_key is not None else FAST  # signing needs pymavlink's signer
        self._enc: dict[int, mavlink2.MAVLink] = {}
        out = EncoderSink(self.transport.queue)
        for sid in sysids:
            m = mavlink2.MAVLink(out, srcSystem=int(sid), srcComponent=1)
            if signing_key is not None:
                m.signing.secret_key = signing_key
                m.signing.sign_outgoing = True
                m.signing.link_id = 0
                m.signing.timestamp = signing_timestamp_now()
            self._enc[int(sid)] = m
        self.view = LinkView(self._enc, origin, self.epoch_utc_s)
        self._home_alt = self.view.home_alt
        self._mode = self.view.mode
        self.missions = MissionProtocol(
            origin, list(self._enc), self._send_msg, self._uploaded, self.status_text
        )
        self.streams = TelemetryStreams(
            self.view, self.transport, self.missions, self.rates_hz, signing_key is not None
        )
        self.params = ParamTable(
            list(self._enc), self.rates_hz, self.missions, self.status_text, DEFAULT_RATES_HZ
        )
        for sid in self._enc:
            for name, val in (params or {}).get(sid, {}).items():
                self.add_param(sid, name, val)
        self.requests = GcsRequests(
            self.view, self.stats, self.params, self.missions, self.streams, self.status_text
        )
        self._text_id = 0
        self._last_poll = -math.inf
        self._closed = False

    # ------------------------------------------------------------------ configuration
    def add_param(
        self, sysid: int, name: str, value: float, setter: Callable[[float], float] | None = None
    ) -> None:
        """Parameter ``name`` of ``sysid``; with ``setter`` it is writable (PARAM_SET calls
        ``setter(value)``, which applies it in flight and returns the value in effect, or raises
        ValueError to refuse)."""
        self.params.add(sysid, name, value, setter)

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
    def _send_msg(self, sid: int, msg: Any) -> None:
        m = self._enc.get(sid)
        if m is None or self._closed:
            return
        fp = self._fast.get("mission_current") if msg.id == mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT else None
        if fp is not None and isinstance(msg, ExtendedMessage):  # streamed at 1 Hz per UAV: skip pymavlink
            self.transport.queue(fp.frame_payload(m, msg._payload))
        else:
            m.send(msg)

    def _uploaded(self, sid: int, wps_enu_m: np.ndarray) -> None:
        self.requests.uploaded(sid, wps_enu_m)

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

    def tick(self, t_s: float, states: dict[int, UAVState]) -> None:
        """Send the messages due at sim time ``t_s`` [s] for every UAV, then answer the GCS."""
        if self._closed:
            return
        self.transport.t_us = int(t_s * 1e6)
        self.streams.emit(t_s, states)
        self.poll_incoming()
        self.transport.send_buffer()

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
        handle = self.requests.handle
        for msg in self.transport.receive():
            try:
                handle(msg)
            except Exception:  # a malformed field (e.g. NaN seq) must not stop the run
                self.stats.bad_packets += 1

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
        self.requests.resolve(cmd, accepted)
        self.transport.send_buffer()

    def take_commands(self) -> list[GcsCommand]:
        """Commands received since the last call (after reading the sockets)."""
        self.poll_incoming()
        self.transport.send_buffer()
        return self.requests.take()

    def flush(self) -> None:
        """Send any buffered packets and push the tlog to the OS."""
        if self._closed:
            return
        self.transport.flush()

    def close(self) -> None:
        """Send what is buffered and close; safe to call twice, never raises for a dead GCS."""
        if self._closed:
            return
        try:
            self.transport.send_buffer()
        finally:
            self._closed = True
            self.transport.close()


def _split_urls(urls: str | list[str] | tuple[str, ...]) -> list[str]:
    items = [urls] if isinstance(urls, str) else list(urls)
    return [u.strip() for item in items for u in str(item).split(",") if u.strip()]


__all__ = [
    "CUSTOM_MODE_MISSION",
    "CUSTOM_MODE_RTL",
    "DEFAULT_GCS_URL",
    "DEFAULT_RATES_HZ",
    "MAX_DATAGRAM",
    "SLOW_MESSAGES",
    "GcsCommand",
    "LinkStats",
    "MavlinkConfigError",
    "MavlinkLink",
    "load_signing_key",
    "make_parser",
    "parse_gcs_url",
    "parse_gcs_urls",
]
