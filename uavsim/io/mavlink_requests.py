"""Requests from the ground station: parameters, missions, modes and commands, answered.

Answered: parameters (:mod:`uavsim.io.mavlink_params`), the mission both ways
(:mod:`uavsim.io.mavlink_mission`), SET_MODE / MAV_CMD_DO_SET_MODE (AUTO, RTL, LOITER, GUIDED),
RETURN_TO_LAUNCH, DO_REPOSITION and guided MISSION_ITEM (current = 2), DO_CHANGE_SPEED,
GET_HOME_POSITION, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES, SET_MESSAGE_INTERVAL;
FILE_TRANSFER_PROTOCOL is answered with a NAK at once (no FTP server), so a GCS falls back to
the plain parameter protocol without waiting for a time-out. Operator decisions become
:class:`GcsCommand` objects for the mission layer. Messages are filtered on ``target_system``:
anything not addressed to one of our sysids is ignored.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.io.mavlink_mission import MissionProtocol
from uavsim.io.mavlink_params import ParamTable, Texts
from uavsim.io.mavlink_streams import DEFAULT_RATES_HZ, LinkView, TelemetryStreams
from uavsim.io.mavlink_transport import LinkStats
from uavsim.io.mavlink_wire import PLANE_MODE_NAMES, SETTABLE_MODES

#: MAV_PROTOCOL_CAPABILITY bits of AUTOPILOT_VERSION: what this link really does.
_CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
)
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


class GcsRequests:
    """Answers what a GCS sends to the UAVs of a link, and collects the operator's commands.

    Parameters
    ----------
    view : LinkView
        The UAVs of the link (encoders, modes, status, home altitudes).
    stats : LinkStats
        Counters to update.
    params : ParamTable
        The parameter tables.
    missions : MissionProtocol
        The mission protocol.
    streams : TelemetryStreams
        For HOME_POSITION on request, and the message rates (SET_MESSAGE_INTERVAL).
    texts : Texts
        STATUSTEXT out.
    """

    def __init__(
        self,
        view: LinkView,
        stats: LinkStats,
        params: ParamTable,
        missions: MissionProtocol,
        streams: TelemetryStreams,
        texts: Texts,
    ) -> None:
        self.view = view
        self.stats = stats
        self.params = params
        self.missions = missions
        self.streams = streams
        self.rates_hz = streams.rates_hz
        self.origin = view.origin
        self.status_text = texts
        self._enc = view.enc
        self._mode = view.mode
        self._home_alt = view.home_alt
        self._flying = view.flying
        self._commands: list[GcsCommand] = []
        # COMMAND_ACKs that wait for the mission's decision: token -> (connection, command, gcs ids)
        self._pending_acks: dict[int, tuple[Any, int, int, int]] = {}
        self._next_ack_token = 1

    def take(self) -> list[GcsCommand]:
        """The commands accepted since the last call."""
        out, self._commands = self._commands, []
        return out

    def handle(self, msg: mavlink2.MAVLink_message) -> None:
        """Answer one parsed message (may raise on a malformed field: the link counts it)."""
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
            self.params.send_all(m, target)
        elif mtype == "PARAM_REQUEST_READ":
            self.params.read(m, target, msg.param_id, msg.param_index)
        elif mtype == "PARAM_SET":
            self.params.write(m, target, msg.param_id, msg.param_value)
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
            self.streams.home_position(m, sid)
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
            self.streams.home_position(m, sid)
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

    def _autopilot_version(self, m: mavlink2.MAVLink, sid: int) -> None:
        m.send(
            m.autopilot_version_encode(
                _CAPABILITIES, _SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, sid, [0] * 18
            )
        )

    def uploaded(self, sid: int, wps_enu_m: np.ndarray) -> None:
        """A mission upload of ``sid`` completed: the route ENU [m] becomes a ``"mission"`` command."""
        pts = tuple(tuple(float(v) for v in p) for p in wps_enu_m)
        self._push(GcsCommand(sid, "mission", (), pts), "AUTO")  # type: ignore[arg-type]

    def resolve(self, cmd: GcsCommand, accepted: bool) -> None:
        """Send the COMMAND_ACK that waited for the mission's answer to ``cmd``.

        Parameters
        ----------
        cmd : GcsCommand
            A command from :meth:`take`; one without an ``ack_token`` was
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


__all__ = ["GcsCommand", "GcsRequests"]
