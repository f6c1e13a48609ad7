"""Datagrams and the tlog of the MAVLink link: packs frames, fans them out, reads what comes back.

Frames produced in one tick are packed into datagrams of at most :data:`MAX_DATAGRAM` bytes
(pymavlink, MAVProxy and QGroundControl all parse several packets per datagram), which keeps
the syscall count low. Every datagram goes to every endpoint
(:mod:`uavsim.io.mavlink_endpoints`). Sending never blocks and never raises: errors
(ECONNREFUSED when nobody listens, ...) are counted in :class:`LinkStats`. Knows nothing of
what the frames say.
"""

from __future__ import annotations

import errno
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavsim.io.mavlink_endpoints import Endpoint

#: Datagram payload limit; below the common 1500-byte Ethernet MTU minus IP/UDP headers.
MAX_DATAGRAM = 1400


@dataclass
class LinkStats:
    """Counters of a :class:`~uavsim.io.mavlink_link.MavlinkLink` (all cumulative)."""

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


class EncoderSink:
    """File-like sink for a pymavlink encoder: every ``write`` is one frame for ``queue``."""

    __slots__ = ("write",)

    def __init__(self, queue: Callable[[bytes], None]) -> None:
        # The queue itself, bound once: pymavlink calls write() per packet.
        self.write = queue


class Transport:
    """The link's datagram buffer, its endpoints and its tlog.

    Parameters
    ----------
    endpoints : list of Endpoint
        Open endpoints (closed by :meth:`close`).
    stats : LinkStats
        Counters to update (shared with the rest of the link).
    tlog_path : Path, optional
        Write every frame queued to this ``.tlog`` (8-byte big-endian microsecond stamp +
        frame; stamp = ``tlog_base_us`` + :attr:`t_us`).
    tlog_base_us : int
        UTC time of sim time 0 [us since 1970].

    Attributes
    ----------
    t_us : int
        Sim time of the frames being queued [us] (set by the link every tick).
    """

    def __init__(
        self,
        endpoints: list[Endpoint],
        stats: LinkStats,
        tlog_path: Path | None = None,
        tlog_base_us: int = 0,
    ) -> None:
        self.endpoints = endpoints
        self.stats = stats
        self._buf = bytearray()
        self._tlog = open(tlog_path, "wb", buffering=256 * 1024) if tlog_path is not None else None
        self._tlog_base_us = int(tlog_base_us)
        self.t_us = 0

    def queue(self, pkt: bytes) -> None:
        """Buffer one frame (a full datagram goes out first)."""
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", self._tlog_base_us + self.t_us))
            self._tlog.write(pkt)
        self.stats.packets_sent += 1
        if len(self._buf) + len(pkt) > MAX_DATAGRAM:
            self.send_buffer()
        self._buf += pkt

    def queue_many(self, pkts: list[bytes]) -> None:
        """:meth:`queue` for several frames in order (the same tlog and datagram bytes),
        with one tlog write: every frame of a tick carries the same time stamp."""
        if self._tlog is not None:
            stamp = struct.pack(">Q", self._tlog_base_us + self.t_us)
            self._tlog.write(stamp + stamp.join(pkts))
        self.stats.packets_sent += len(pkts)
        buf = self._buf  # send_buffer empties this same bytearray in place
        for pkt in pkts:
            if len(buf) + len(pkt) > MAX_DATAGRAM:
                self.send_buffer()
            buf += pkt

    def send_buffer(self) -> None:
        """Send what is buffered as one datagram to every endpoint (errors counted, never raised)."""
        if not self._buf:
            return
        data = bytes(self._buf)
        self._buf.clear()
        stats = self.stats
        for ep in self.endpoints:
            try:
                ep.send(data)
                stats.datagrams_sent += 1
                stats.bytes_sent += len(data)
            except OSError as exc:  # ECONNREFUSED / EAGAIN / unreachable: a GCS link must never stop the sim
                stats.send_errors += 1
                stats.errnos[exc.errno or 0] = stats.errnos.get(exc.errno or 0, 0) + 1
                stats.last_send_error = errno.errorcode.get(exc.errno or 0, str(exc))

    def receive(self) -> Iterator[Any]:
        """The messages waiting on every endpoint, parsed (undecodable input is counted, skipped)."""
        stats = self.stats
        for ep in self.endpoints:
            try:
                chunks = ep.recv()
            except OSError:
                stats.refused_reports += 1
                continue
            stats.refused_reports = sum(getattr(e, "refused", 0) for e in self.endpoints) or (
                stats.refused_reports
            )
            for parser, data in chunks:
                try:
                    msgs = parser.parse_buffer(data) or []
                except Exception:  # pymavlink raises MAVError and, on odd bytes, others
                    stats.bad_packets += 1
                    continue
                yield from msgs

    def flush(self) -> None:
        """Send what is buffered and push the tlog to the OS."""
        self.send_buffer()
        if self._tlog is not None:
            self._tlog.flush()

    def close(self) -> None:
        """Send what is buffered, then close the endpoints and the tlog (even if sending fails)."""
        try:
            self.send_buffer()
        finally:
            try:
                for ep in self.endpoints:
                    ep.close()
            finally:
                if self._tlog is not None:
                    self._tlog.close()


__all__ = ["MAX_DATAGRAM", "EncoderSink", "LinkStats", "Transport"]
