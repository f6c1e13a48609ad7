"""MCAP run log: writer with sim-time chunking, readers, and salvage of truncated files.

Layout of a uavsim ``run.mcap``. ``foxglove.*`` channels are protobuf with the official
schemas of foxglove-sdk (:mod:`uavsim.io.foxglove_schemas`); ``uavsim.*`` channels are JSON
with the JSON schemas below.

==========================  ========================  ==============================
topic                       schema                    content
==========================  ========================  ==============================
``/uavsim/meta``            ``uavsim.Meta``           origin, UAV list, rates
``/world``                  ``uavsim.World``          the world dict (again on change)
``/scene``                  ``foxglove.SceneUpdate``  the whole scene, every 1 s + on change
``/map``                    ``foxglove.GeoJSON``      map overlays, every 1 s + on change
``/uav/<id>/state``         ``uavsim.UAVState``       every :class:`UAVState` field
``/uav/<id>/fix``           ``foxglove.LocationFix``  geodetic position (map panel)
``/uav/<id>/tf``            ``foxglove.FrameTransform`` ``world`` -> ``uav<id>`` (3-D)
``/uav/<id>/route``         ``uavsim.Route``          planned route when it changes
``/planning``               ``uavsim.Planning``       allocation, t_a per target, phases (1 Hz)
``/indicators``             ``uavsim.Indicators``     alive, fuel, jamming, separation (1 Hz)
``/events``                 ``uavsim.Event``          decision / engagement / control events
``/log``                    ``foxglove.Log``          the same events for the Log panel
==========================  ========================  ==============================

Log time is sim time in nanoseconds (epoch = sim start). Chunks are closed and flushed to
the OS every ``flush_period_s`` of sim time, so a writer killed with SIGKILL loses at most
that much data. Readers and :func:`~uavsim.io.mcap_read.recover` live in :mod:`uavsim.io.mcap_read`.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
    SummaryOffset,
)

from uavsim.core.errors import LinkError
from uavsim.core.specs.base import MAX_AIRCRAFT_ID
from uavsim.core.state import UAVState
from uavsim.io.foxglove_schemas import FOXGLOVE_TYPES, SchemaRecord, foxglove_schema

MCAP_MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02


class McapFormatError(LinkError, ValueError):
    """The file is not an MCAP file, or is truncated / corrupt where a complete file is needed."""


# --------------------------------------------------------------------------- state schema

STATE_VEC_FIELDS: list[tuple[str, int]] = []
STATE_FLOAT_FIELDS: list[str] = []
STATE_STR_FIELDS: list[str] = []
for _f in dataclasses.fields(UAVState):
    _default = _f.default_factory() if _f.default_factory is not dataclasses.MISSING else _f.default
    if isinstance(_default, np.ndarray):
        STATE_VEC_FIELDS.append((_f.name, int(_default.size)))
    elif isinstance(_default, str):
        STATE_STR_FIELDS.append(_f.name)
    elif isinstance(_default, (int, float)) and not isinstance(_default, bool):
        STATE_FLOAT_FIELDS.append(_f.name)
    else:  # a new field type must get an explicit encoding rather than being dropped
        raise TypeError(f"UAVState field {_f.name!r} has no MCAP encoding")

_NUM_OR_NULL = {"type": ["number", "null"]}
STATE_SCHEMA: dict[str, Any] = {
    "title": "uavsim.UAVState",
    "description": "Full UAV state (uavsim.core.state.UAVState): SI units, local ENU about the "
    "scenario origin, paper heading (0 = east, CCW). Written with 1e-4 m / 1e-9 deg / 1e-6 s "
    "resolution and 8 significant digits elsewhere; null = not finite.",
    "type": "object",
    "properties": {
        "uav_id": {"type": "integer", "minimum": 1, "maximum": MAX_AIRCRAFT_ID},
        **{
            n: {"type": "array", "items": _NUM_OR_NULL, "minItems": k, "maxItems": k}
            for n, k in STATE_VEC_FIELDS
        },
        **{n: _NUM_OR_NULL for n in STATE_FLOAT_FIELDS},
        **{n: {"type": "string"} for n in STATE_STR_FIELDS},
    },
    "required": ["uav_id"] + [n for n, _ in STATE_VEC_FIELDS] + STATE_FLOAT_FIELDS + STATE_STR_FIELDS,
}

EVENT_SCHEMA: dict[str, Any] = {
    "title": "uavsim.Event",
    "type": "object",
    "properties": {
        "t_s": {"type": "number"},
        "kind": {"type": "string"},
        "text": {"type": "string"},
        "uav_id": {"type": ["integer", "null"]},
        "data": {"type": ["object", "null"]},
    },
    "required": ["t_s", "kind", "text", "uav_id", "data"],
}
ROUTE_SCHEMA: dict[str, Any] = {
    "title": "uavsim.Route",
    "type": "object",
    "properties": {
        "t_s": {"type": "number"},
        "uav_id": {"type": "integer"},
        "waypoints_enu_m": {
            "type": "array",
            "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
        },
    },
    "required": ["t_s", "uav_id", "waypoints_enu_m"],
}
WORLD_SCHEMA: dict[str, Any] = {
    "title": "uavsim.World",
    "type": "object",
    "properties": {
        "name": {"type": "string"},
        "origin": {"type": "object"},
        "threats": {"type": "array", "items": {"type": "object"}},
        "targets": {"type": "array", "items": {"type": "object"}},
        "routes": {"type": "object"},
        "bases": {"type": "object"},
    },
}
META_SCHEMA: dict[str, Any] = {
    "title": "uavsim.Meta",
    "type": "object",
    "properties": {
        "origin": {"type": "object"},
        "uavs": {"type": "array", "items": {"type": "object"}},
        "rates_hz": {"type": "object"},
    },
    "required": ["origin", "uavs"],
}

PLANNING_SCHEMA: dict[str, Any] = {
    "title": "uavsim.Planning",
    "description": "Planning state for a Table panel: one row per target (allocated UAVs, planned "
    "coordinated arrival time t_a, eq. 1-6) and per UAV (class, task, phase, status).",
    "type": "object",
    "properties": {
        "t_s": {"type": "number"},
        "targets": {"type": "array", "items": {"type": "object"}},
        "uavs": {"type": "array", "items": {"type": "object"}},
    },
    "required": ["t_s", "targets", "uavs"],
}
INDICATORS_SCHEMA: dict[str, Any] = {
    "title": "uavsim.Indicators",
    "description": "Scalars for Indicator / Plot panels: UAVs alive, fuel [kg] per UAV, jamming "
    "on/off per radar, closest pair separation [m], targets destroyed, sim paused / speed.",
    "type": "object",
    "properties": {
        "t_s": {"type": "number"},
        "alive": {"type": "integer"},
        "n_uavs": {"type": "integer"},
        "targets_destroyed": {"type": "integer"},
        "fuel_kg": {"type": "array", "items": {"type": "object"}},
        "jamming": {"type": "array", "items": {"type": "object"}},
        "min_separation_m": {"type": ["number", "null"]},
        "paused": {"type": "boolean"},
        "speed": {"type": ["number", "null"]},
    },
    "required": ["t_s", "alive", "n_uavs"],
}

#: Every JSON schema uavsim writes, by name (``foxglove.*`` types are the SDK's protobuf ones).
ALL_SCHEMAS: dict[str, dict[str, Any]] = {
    "uavsim.Planning": PLANNING_SCHEMA,
    "uavsim.Indicators": INDICATORS_SCHEMA,
    "uavsim.UAVState": STATE_SCHEMA,
    # A UAV's navigation estimate (issue 12, /uav/N/estimate): the state's fields, its own name
    # so that readers of the truth (read_states) never mix the two.
    "uavsim.NavEstimate": {**STATE_SCHEMA, "title": "uavsim.NavEstimate"},
    "uavsim.Event": EVENT_SCHEMA,
    "uavsim.Route": ROUTE_SCHEMA,
    "uavsim.World": WORLD_SCHEMA,
    "uavsim.Meta": META_SCHEMA,
}

# Precision written per field: enough for any analysis (0.1 mm, 1e-9 deg ~ 0.1 mm, 1 us,
# 8 significant digits elsewhere) without logging the integrator's noise digits, which
# would cost file size (zstd cannot compress noise) and formatting time.
STATE_FORMATS: dict[str, str] = {
    "t_s": "%.6f",
    "pos_enu_m": "%.4f",
    "vel_enu_mps": "%.4f",
    "lat_deg": "%.9f",
    "lon_deg": "%.9f",
    "alt_msl_m": "%.4f",
    "alt_agl_m": "%.4f",
}
_DEFAULT_FORMAT = "%.8g"

# One %-template for the whole state: far cheaper per message than json.dumps of a dict.
_TEMPLATE_PARTS = ['"uav_id":%d']
for _n, _k in STATE_VEC_FIELDS:
    _TEMPLATE_PARTS.append(f'"{_n}":[' + ",".join([STATE_FORMATS.get(_n, _DEFAULT_FORMAT)] * _k) + "]")
for _n in STATE_FLOAT_FIELDS:
    _TEMPLATE_PARTS.append(f'"{_n}":' + STATE_FORMATS.get(_n, _DEFAULT_FORMAT))
for _n in STATE_STR_FIELDS:
    _TEMPLATE_PARTS.append(f'"{_n}":%s')
_STATE_TEMPLATE = "{" + ",".join(_TEMPLATE_PARTS) + "}"
_QUOTED: dict[str, str] = {}  # JSON-quoted status strings, cached (a handful of values)


def _quote(x: str) -> str:
    q = _QUOTED.get(x)
    if q is None:
        q = _QUOTED[x] = json.dumps(str(x))
    return q


def _build_fast_encoder():
    """Compile ``(uav_id, state) -> str`` for the current UAVState fields.

    Generated once at import (as :mod:`dataclasses` does) so the per-message work is a
    single %-format: this runs 320 times per sim second in a 32-UAV run.
    """
    lines = ["def _fast(uav_id, s):"]
    args = ["uav_id"]
    for n, k in STATE_VEC_FIELDS:
        lines.append(f"    v_{n} = s.{n}.tolist()")
        args += [f"v_{n}[{i}]" for i in range(k)]
    args += [f"s.{n}" for n in STATE_FLOAT_FIELDS]
    args += [f"_quote(s.{n})" for n in STATE_STR_FIELDS]
    lines.append(f"    return _STATE_TEMPLATE % ({', '.join(args)},)")
    scope = {"_STATE_TEMPLATE": _STATE_TEMPLATE, "_quote": _quote}
    exec("\n".join(lines), scope)  # noqa: S102 - source built above from field names only
    return scope["_fast"]


_encode_fast = _build_fast_encoder()


def encode_state(uav_id: int, s: UAVState) -> bytes:
    """Encode a :class:`UAVState` as a ``uavsim.UAVState`` JSON message.

    Non-finite numbers (a diverged airframe) become ``null``, since JSON has no NaN.
    """
    try:
        text = _encode_fast(uav_id, s)
    except (AttributeError, IndexError, TypeError):  # vectors given as lists / odd types
        return _encode_state_slow(uav_id, s)
    if "nan" in text or "inf" in text:  # only then pay for the careful path
        return _encode_state_slow(uav_id, s)
    return text.encode()


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _encode_state_slow(uav_id: int, s: UAVState) -> bytes:
    d: dict[str, Any] = {"uav_id": uav_id}
    for n, _ in STATE_VEC_FIELDS:
        d[n] = [_finite_or_none(v) for v in np.asarray(getattr(s, n), dtype=float).tolist()]
    for n in STATE_FLOAT_FIELDS:
        d[n] = _finite_or_none(float(getattr(s, n)))
    for n in STATE_STR_FIELDS:
        d[n] = str(getattr(s, n))
    return json.dumps(d, separators=(",", ":")).encode()


def schema_record(schema_name: str) -> SchemaRecord:
    """Schema of a channel: the SDK's protobuf one for ``foxglove.*``, else uavsim's JSON schema."""
    if schema_name in FOXGLOVE_TYPES:
        return foxglove_schema(schema_name)
    return SchemaRecord(schema_name, "jsonschema", schema_bytes(ALL_SCHEMAS[schema_name]), "json")


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """A JSON schema as the compact UTF-8 bytes embedded in the MCAP file."""
    return json.dumps(schema, separators=(",", ":")).encode()


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.ndarray, np.generic)):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON-serialisable")


def stamp(t_s: float) -> dict[str, int]:
    """Sim time [s] -> Foxglove ``time`` object ``{"sec", "nsec"}`` (sim start = epoch)."""
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


# --------------------------------------------------------------------------- writer


_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel_id, sequence, log_time, publish_time
_MSG_FIXED = 2 + 4 + 8 + 8
OP_MESSAGE_INDEX = 0x07
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel_id, records byte length


def message_index_record(channel_id: int, records: list[tuple[int, int]]) -> bytes:
    """A Message Index record (``(log_time [ns], offset in the chunk [bytes])`` pairs) in
    one pack: the bytes of ``mcap.records.MessageIndex.write`` (tests check it), which
    writes it a field at a time and costs a close of every chunk 32 UAVs x 3 channels of that."""
    n = 16 * len(records)
    flat = [v for rec in records for v in rec]
    return _INDEX_HEAD.pack(OP_MESSAGE_INDEX, 6 + n, channel_id, n) + struct.pack(f"<{len(flat)}Q", *flat)


class _RunWriter:
    """Minimal indexed MCAP writer: zstd chunks closed on demand, full summary at the end.

    The per-message path is one struct pack and two appends (the mcap library's generic
    writer costs several times more per message, which matters at 32 UAVs x 20 Hz). Schemas
    and channels go straight to the data section; summary, indexes and statistics follow
    the MCAP specification and are serialised with the mcap library's record classes.
    """

    def __init__(self, f: io.BufferedWriter, library: str) -> None:
        self._f = f
        self._zstd = zstandard.ZstdCompressor(level=1)  # fastest; on this JSON it also compresses best
        self._chunk = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._t0 = self._t1 = -1
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._n_messages = 0
        self._t_first = self._t_last = 0
        f.write(MCAP_MAGIC)
        self._put(Header(profile="", library=library))

    def _put(self, rec: Any) -> None:
        b = RecordBuilder()
        rec.write(b)
        self._f.write(b.end())

    def register_schema(self, name: str, data: bytes, encoding: str = "jsonschema") -> int:
        sch = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(sch)
        self._put(sch)
        return sch.id

    def register_channel(self, topic: str, schema_id: int, message_encoding: str = "json") -> int:
        ch = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels.append(ch)
        self._counts[ch.id] = 0
        self._put(ch)
        return ch.id

    def add(self, cid: int, ns: int, data: bytes) -> None:
        buf = self._chunk
        idx = self._index.get(cid)
        if idx is None:
            idx = self._index[cid] = []
        idx.append((ns, len(buf)))
        buf += _MSG_HEAD.pack(OP_MESSAGE, _MSG_FIXED + len(data), cid, 0, ns, ns)
        buf += data
        if self._t0 < 0 or ns < self._t0:
            self._t0 = ns
        if ns > self._t1:
            self._t1 = ns

    def close_chunk(self) -> None:
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        comp = self._zstd.compress(raw)
        chunk = Chunk(
            compression="zstd",
            data=comp,
            message_start_time=self._t0,
            message_end_time=self._t1,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        start = self._f.tell()
        b = RecordBuilder()
        chunk.write(b)
        chunk_bytes = b.end()
        self._f.write(chunk_bytes)
        offsets: dict[int, int] = {}
        pos = start + len(chunk_bytes)
        parts: list[bytes] = []
        n = 0
        for cid, recs in self._index.items():
            offsets[cid] = pos
            rec = message_index_record(cid, recs)
            parts.append(rec)
            pos += len(rec)
            self._counts[cid] += len(recs)
            n += len(recs)
        idx_bytes = b"".join(parts)
        self._f.write(idx_bytes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._t0,
                message_end_time=self._t1,
                chunk_start_offset=start,
                chunk_length=len(chunk_bytes),
                message_index_offsets=offsets,
                message_index_length=len(idx_bytes),
                compression="zstd",
                compressed_size=len(comp),
                uncompressed_size=len(raw),
            )
        )
        if self._n_messages == 0:
            self._t_first = self._t0
        self._t_first = min(self._t_first, self._t0)
        self._t_last = max(self._t_last, self._t1)
        self._n_messages += n
        self._chunk = bytearray()
        self._index = {}
        self._t0 = self._t1 = -1

    def finish(self) -> None:
        self.close_chunk()
        self._put(DataEnd(data_section_crc=0))
        summary_start = self._f.tell()
        b = RecordBuilder()
        offsets: list[SummaryOffset] = []
        groups: list[tuple[int, list[Any]]] = [
            (OP_SCHEMA, self._schemas),
            (OP_CHANNEL, self._channels),
            (
                0x0B,  # Statistics
                [
                    Statistics(
                        attachment_count=0,
                        channel_count=len(self._channels),
                        channel_message_counts=dict(self._counts),
                        chunk_count=len(self._chunk_indexes),
                        message_count=self._n_messages,
                        message_end_time=self._t_last,
                        message_start_time=self._t_first,
                        metadata_count=0,
                        schema_count=len(self._schemas),
                    )
                ],
            ),
            (0x08, self._chunk_indexes),  # Chunk Index
        ]
        for opcode, recs in groups:
            if not recs:
                continue
            g0 = b.count
            for r in recs:
                r.write(b)
            offsets.append(
                SummaryOffset(group_opcode=opcode, group_start=summary_start + g0, group_length=b.count - g0)
            )
        offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 8 + 8 + 4, summary_start, offset_start), crc)
        self._f.write(summary)
        self._put(Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc))
        self._f.write(MCAP_MAGIC)


def encode_json(topic: str, obj: Any) -> bytes:
    """``obj`` as compact JSON bytes (numpy arrays and scalars allowed) for a message on ``topic``.

    Raises
    ------
    ValueError
        When ``obj`` holds NaN or infinite numbers, which JSON cannot carry.
    """
    try:
        text = json.dumps(obj, separators=(",", ":"), default=_json_default, allow_nan=False)
    except ValueError:
        raise ValueError(f"{topic}: message has NaN or infinite numbers, which JSON cannot carry") from None
    return text.encode()


class McapLog:
    """MCAP writer for one run, chunked by sim time.

    Parameters
    ----------
    path : Path
        Output file (created / overwritten).
    flush_period_s : float
        Sim time [s] between chunk closes. A SIGKILL loses at most this much sim data.
    epoch_ns : int
        Log time of sim time 0 [ns since 1970 UTC] (the scenario's ``start_time_utc``);
        0 keeps log time = sim time.
    """

    def __init__(self, path: Path, flush_period_s: float = 1.0, epoch_ns: int = 0) -> None:
        if not flush_period_s > 0.0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s}")
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = _RunWriter(self._file, library="uavsim")
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._flush_period_s = float(flush_period_s)
        self._epoch_ns = int(epoch_ns)
        self._next_flush_s = self._flush_period_s
        self._closed = False
        self.n_messages = 0
        self.n_flushes = 0

    def channel(self, topic: str, schema_name: str) -> int:
        """Channel id for ``topic`` (registered on first use with schema ``schema_name``)."""
        cid = self._channels.get(topic)
        if cid is None:
            rec = schema_record(schema_name)
            sid = self._schema_ids.get(schema_name)
            if sid is None:
                sid = self._writer.register_schema(rec.name, rec.data, rec.encoding)
                self._schema_ids[schema_name] = sid
            cid = self._writer.register_channel(topic, sid, rec.message_encoding)
            self._channels[topic] = cid
        return cid

    def write(self, channel_id: int, t_s: float, data: bytes) -> None:
        """Add one message (``data`` already JSON-encoded) at sim time ``t_s`` [s] (>= 0)."""
        self._writer.add(channel_id, self._epoch_ns + int(t_s * 1e9 + 0.5), data)
        self.n_messages += 1

    def write_json(self, topic: str, schema_name: str, t_s: float, obj: Any) -> None:
        """Encode ``obj`` as compact JSON (numpy arrays / scalars allowed) and add it on ``topic``."""
        self.write(self.channel(topic, schema_name), t_s, encode_json(topic, obj))

    def maybe_flush(self, t_s: float) -> bool:
        """Close the current chunk and flush to the OS once ``flush_period_s`` of sim time passed."""
        if t_s < self._next_flush_s:
            return False
        self.flush()
        self._next_flush_s = (math.floor(t_s / self._flush_period_s) + 1) * self._flush_period_s
        return True

    def flush(self) -> None:
        """Close the current chunk now and hand the bytes to the OS."""
        if not self._closed:
            self._writer.close_chunk()
            self._file.flush()
            self.n_flushes += 1

    def close(self) -> None:
        """Write summary and footer; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()


_READERS = {
    "iter_messages",
    "read_states",
    "read_events",
    "read_world",
    "read_routes",
    "recover",
    "RecoverReport",
}


def __getattr__(name: str) -> Any:
    """Readers live in :mod:`uavsim.io.mcap_read`; they are reachable from here too (lazy, no import cycle)."""
    if name in _READERS:
        from uavsim.io import mcap_read

        return getattr(mcap_read, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
