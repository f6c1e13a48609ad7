"""MAVLink 2 wire helpers: GCS URL and signing-key parsing, fast unsigned framing, unit conversions.

The telemetry stream (five message types per UAV at 5 Hz, 32 UAVs) is framed here without
building pymavlink message objects; :class:`FastPacker` output is byte-identical to
pymavlink's own ``pack`` (the tests compare them).
"""

from __future__ import annotations

import hashlib
import math
import struct
import time
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.errors import ConfigError
from uavsim.core.frames import DEG_PER_RAD, yaw_enu_to_compass_cdeg, yaw_enu_to_ned_yaw  # noqa: F401 - DEG_PER_RAD re-exported

#: Telemetry messages sent at the configurable stream rate (besides HEARTBEAT at its own rate).
STREAM_MESSAGES = ("sys_status", "gps_raw_int", "global_position_int", "attitude", "vfr_hud")
#: MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00 UTC.
_SIGNING_EPOCH_S = 1420070400


class MavlinkConfigError(ConfigError, ValueError):
    """Bad GCS URL, rate, or signing key."""


#: URL schemes of ``--gcs``: UDP send / listen, TCP connect / listen.
URL_SCHEMES = ("udpout", "udpin", "tcp", "tcpin")


def parse_gcs_url(url: str) -> tuple[str, str, int]:
    """``SCHEME:HOST:PORT`` -> ``(scheme, host, port)``; schemes in :data:`URL_SCHEMES`.

    ``udpout`` sends to HOST:PORT (the GCS listens there, e.g. QGroundControl on 14550);
    ``udpin`` binds HOST:PORT and answers whoever sends to it (e.g. MAVProxy ``--master udpout:``);
    ``tcp`` connects to a GCS listening on HOST:PORT; ``tcpin`` listens on HOST:PORT for GCS
    connections (e.g. MAVProxy ``--master tcp:HOST:PORT``).
    """
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in URL_SCHEMES:
        raise MavlinkConfigError(
            f"GCS URL {url!r}: expected udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT"
        )
    mode, host, port_s = parts
    try:
        port = int(port_s)
    except ValueError:
        raise MavlinkConfigError(f"GCS URL {url!r}: port {port_s!r} is not an integer") from None
    if not 0 <= port <= 65535 or (mode in ("udpout", "tcp") and port == 0):
        raise MavlinkConfigError(f"GCS URL {url!r}: port out of range")
    return mode, host or "127.0.0.1", port


def parse_gcs_urls(urls: str | list[str] | tuple[str, ...]) -> list[tuple[str, str, int]]:
    """One URL, a comma-separated list or a list of URLs -> parsed endpoints (at least one)."""
    items = [urls] if isinstance(urls, str) else list(urls)
    flat = [u.strip() for item in items for u in str(item).split(",") if u.strip()]
    if not flat:
        raise MavlinkConfigError("no GCS URL given")
    return [parse_gcs_url(u) for u in flat]


def load_signing_key(path: Path) -> bytes:
    """Read a MAVLink 2 signing key file.

    Accepted contents: exactly 32 raw bytes; 64 hex digits; otherwise a passphrase whose
    SHA-256 is the key (MAVProxy's ``signing setup PASSPHRASE`` convention).
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MavlinkConfigError(f"signing key file {path}: {exc.strerror or exc}") from None
    if len(raw) == 32:
        return raw
    if len(raw) > 4096:
        raise MavlinkConfigError(f"signing key file {path}: {len(raw)} bytes; expected a key or a passphrase")
    try:
        text = raw.decode("utf-8", errors="strict").strip()
    except UnicodeDecodeError:
        raise MavlinkConfigError(
            f"signing key file {path}: not 32 raw bytes, 64 hex digits or a UTF-8 passphrase"
        ) from None
    if not text:
        raise MavlinkConfigError(f"signing key file {path} is empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


def signing_timestamp_now() -> int:
    return int((time.time() - _SIGNING_EPOCH_S) * 100_000)


_HDR = struct.Struct("<BBBBBBBHB")


class FastPacker:
    """Unsigned MAVLink 2 framing of one message type without building a message object.

    Arguments come in the order of the pymavlink ``*_encode`` call (declaration order,
    extension fields last and optional); they are re-ordered to wire order here. Output is
    byte-identical to pymavlink's own ``pack`` (tests check it).
    """

    __slots__ = ("msgid_lo", "msgid_hi", "crc_extra", "st", "order", "n")

    def __init__(self, cls: Any) -> None:
        self.msgid_lo, self.msgid_hi = cls.id & 0xFFFF, cls.id >> 16
        self.crc_extra = bytes([cls.crc_extra])
        self.st = cls.unpacker
        self.order = [cls.fieldnames.index(n) for n in cls.ordered_fieldnames]
        self.n = len(cls.fieldnames)

    def frame(self, m: mavlink2.MAVLink, *args: float) -> bytes:
        if len(args) < self.n:
            args = args + (0,) * (self.n - len(args))
        return self.frame_payload(m, self.st.pack(*[args[i] for i in self.order]))

    def frame_payload(self, m: mavlink2.MAVLink, payload: bytes) -> bytes:
        """Frame an already packed wire-order payload (``self.st``) from encoder ``m``."""
        # MAVLink 2 trailing-zero truncation (at least one byte stays).
        payload = payload.rstrip(b"\x00") or payload[:1]
        plen = len(payload)
        hdr = _HDR.pack(0xFD, plen, 0, 0, m.seq, m.srcSystem, m.srcComponent, self.msgid_lo, self.msgid_hi)
        crc = _mcrf4xx(hdr[1:] + payload + self.crc_extra, 0xFFFF)
        m.seq = (m.seq + 1) & 0xFF
        return hdr + payload + struct.pack("<H", crc)


_mcrf4xx: Any = getattr(mavlink2, "mcrf4xx", None)
#: Fast packers by message name; empty when fastcrc is missing (pymavlink path then).
FAST = (
    {
        name: FastPacker(getattr(mavlink2, f"MAVLink_{name}_message"))
        for name in ("heartbeat", *STREAM_MESSAGES, "extended_sys_state", "mission_current")
    }
    if _mcrf4xx is not None
    else {}
)


def deg_e7(x: float) -> int:
    return int(round(x * 1e7)) if math.isfinite(x) else 0


def clamp_i16(x: float) -> int:
    return max(-32768, min(32767, int(round(x)))) if math.isfinite(x) else 0


def cdeg_from_yaw(yaw_rad: float) -> int:
    """Paper heading (0 = east, CCW) [rad] -> compass centidegrees 0..35999 (0 = north, CW)."""
    if not math.isfinite(yaw_rad):
        return 0
    return yaw_enu_to_compass_cdeg(yaw_rad)


def psi_from_yaw(yaw_rad: float) -> float:
    """Paper heading -> NED yaw in [-pi, pi) [rad] (0 = north, CW)."""
    return yaw_enu_to_ned_yaw(yaw_rad)


# ---------------------------------------------------------------------- autopilot semantics

#: ArduPlane ``custom_mode`` numbers (ArduPilot ``Plane::Mode::Number``, the table MAVProxy and
#: QGroundControl use for MAV_AUTOPILOT_ARDUPILOTMEGA + MAV_TYPE_FIXED_WING).
PLANE_MODES = {
    "MANUAL": 0,
    "CIRCLE": 1,
    "STABILIZE": 2,
    "FBWA": 5,
    "FBWB": 6,
    "CRUISE": 7,
    "AUTO": 10,
    "RTL": 11,
    "LOITER": 12,
    "TAKEOFF": 13,
    "GUIDED": 15,
}
PLANE_MODE_NAMES = {v: k for k, v in PLANE_MODES.items()}
#: Modes a GCS may ask for (SET_MODE / MAV_CMD_DO_SET_MODE) and the operator command they become.
SETTABLE_MODES = {"AUTO": "auto", "RTL": "rtl", "LOITER": "loiter", "GUIDED": "guided"}


def base_mode_flags(mode: str, armed: bool) -> int:
    """HEARTBEAT ``base_mode`` for ArduPlane mode ``mode`` (custom mode always enabled)."""
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        if mode in ("AUTO", "RTL", "LOITER", "CIRCLE", "TAKEOFF"):
            base |= mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
        if mode == "GUIDED":
            base |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
    return base


#: Event kind -> MAV_SEVERITY of its STATUSTEXT (unknown kinds: INFO).
EVENT_SEVERITY = {
    "uav_lost": mavlink2.MAV_SEVERITY_CRITICAL,
    "lost": mavlink2.MAV_SEVERITY_CRITICAL,
    "crashed": mavlink2.MAV_SEVERITY_CRITICAL,
    "error": mavlink2.MAV_SEVERITY_ERROR,
    "engaged": mavlink2.MAV_SEVERITY_WARNING,
    "separation": mavlink2.MAV_SEVERITY_WARNING,
    "low_fuel": mavlink2.MAV_SEVERITY_WARNING,
    "abort": mavlink2.MAV_SEVERITY_WARNING,
    "dropout": mavlink2.MAV_SEVERITY_WARNING,
    "popup_threat": mavlink2.MAV_SEVERITY_WARNING,
    "mission_refused": mavlink2.MAV_SEVERITY_ERROR,
    "target_destroyed": mavlink2.MAV_SEVERITY_NOTICE,
    "reallocation": mavlink2.MAV_SEVERITY_NOTICE,
    "allocation": mavlink2.MAV_SEVERITY_NOTICE,
    "eta": mavlink2.MAV_SEVERITY_NOTICE,
    "split": mavlink2.MAV_SEVERITY_NOTICE,
    "gcs_command": mavlink2.MAV_SEVERITY_NOTICE,
    "operator": mavlink2.MAV_SEVERITY_NOTICE,
    "operator_refused": mavlink2.MAV_SEVERITY_WARNING,
}

STATUSTEXT_LEN = 50
#: Longest text sent (MAVLink 2 chunking: ``id`` groups chunks, ``chunk_seq`` orders them).
STATUSTEXT_MAX_CHUNKS = 8


def statustext_chunks(text: str) -> list[bytes]:
    """UTF-8 ``text`` cut into 50-byte STATUSTEXT chunks (never splitting a character).

    A text that fits in one chunk is one chunk; a longer one is cut, and when its length is a
    multiple of 50 an empty chunk ends it (the receiver's end-of-text mark).
    """
    raw = text.encode("utf-8", "replace")
    chunks: list[bytes] = []
    while raw and len(chunks) < STATUSTEXT_MAX_CHUNKS:
        cut = min(STATUSTEXT_LEN, len(raw))
        while cut < len(raw) and cut > 0 and (raw[cut] & 0xC0) == 0x80:
            cut -= 1  # do not split a multi-byte character
        chunks.append(raw[:cut])
        raw = raw[cut:]
    if not chunks:
        chunks = [b""]
    elif len(chunks) > 1 and len(chunks[-1]) == STATUSTEXT_LEN and len(chunks) < STATUSTEXT_MAX_CHUNKS:
        chunks.append(b"")
    return chunks


class GuardedMAVLink(mavlink2.MAVLink):
    """pymavlink parser whose signature check verifies the HMAC *before* touching stream state.

    pymavlink's ``check_signature`` records a stream's timestamp before it compares the
    signature, so one forged packet with a far-future timestamp (wrong key) makes every later
    correctly signed packet on that stream "old" and rejected (issue 16). Here a packet whose
    signature does not verify is rejected first and changes nothing.
    """

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = self.signing.secret_key
        if key is None or len(msgbuf) < 13:
            return False
        sig = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
        if sig != bytes(msgbuf[-6:]):
            return False
        return bool(super().check_signature(msgbuf, srcSystem, srcComponent))


class ExtendedMessage(mavlink2.MAVLink_message):
    """A message packed with extension fields newer than pymavlink's ``common.xml``.

    MAVLink 2 extension fields do not change a message's CRC_EXTRA, so appending them to the
    wire payload is compatible with every receiver (older ones drop the extra bytes).
    """

    def __init__(self, base: Any, fmt: str, values: tuple, name: str) -> None:
        super().__init__(base.id, name)
        self._payload = struct.pack(fmt, *values)
        self._base_crc = base.crc_extra
        self._fieldnames: list[str] = []

    def pack(self, mav: mavlink2.MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self._base_crc, self._payload, force_mavlink1=force_mavlink1)


def mission_current_msg(seq: int, total: int, state: int, mode: int, mission_id: int) -> ExtendedMessage:
    """MISSION_CURRENT with the ``mission_id`` extension (MAVLink common since 2023)."""
    return ExtendedMessage(
        mavlink2.MAVLink_mission_current_message,
        "<HHBBIII",
        (seq & 0xFFFF, total & 0xFFFF, state, mode, mission_id & 0xFFFFFFFF, 0, 0),
        "MISSION_CURRENT",
    )


def mission_count_msg(gs: int, gc: int, count: int, mtype: int, opaque_id: int) -> ExtendedMessage:
    """MISSION_COUNT with the ``opaque_id`` extension (the mission's id)."""
    return ExtendedMessage(
        mavlink2.MAVLink_mission_count_message,
        "<HBBBI",
        (count & 0xFFFF, gs, gc, mtype, opaque_id & 0xFFFFFFFF),
        "MISSION_COUNT",
    )


def mission_ack_msg(gs: int, gc: int, result: int, mtype: int, opaque_id: int) -> ExtendedMessage:
    """MISSION_ACK with the ``opaque_id`` extension (the accepted mission's id)."""
    return ExtendedMessage(
        mavlink2.MAVLink_mission_ack_message,
        "<BBBBI",
        (gs, gc, result, mtype, opaque_id & 0xFFFFFFFF),
        "MISSION_ACK",
    )
