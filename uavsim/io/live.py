"""Live Foxglove WebSocket server of a run (``uavsim run --live [PORT]``), and its control services.

:class:`LiveServer` wraps a ``foxglove-sdk`` WebSocket server on its own SDK ``Context``.
:class:`uavsim.io.telemetry.Telemetry` hands it every message it writes to the MCAP file, the
same bytes under the same schema and topic, so a viewer sees live what the file records.

The SDK queues outgoing messages per client (``message_backlog_size``) and drops the oldest
data message of a slow client; logging never blocks, so a slow, stalled or vanished viewer
never holds up the simulation.

Services (JSON request, JSON response ``{"ok": true, ...}``) put a :class:`SimCommand` on a
thread-safe queue; the run loop drains it once per guidance tick (:meth:`LiveServer.take_commands`)
and logs each command as an event with its source (``"foxglove client <id>"``):

==================== ======================================= ===================================
service              request                                 effect
==================== ======================================= ===================================
``/sim/pause``       ``{}``                                  sim time stops (viewers stay live)
``/sim/resume``      ``{}``                                  sim time runs again
``/sim/speed``       ``{"factor": X}``                       pace at X x wall clock (0 < X <= 1000)
``/sim/rtl``         ``{"uav": ID}``                         that UAV returns to launch
``/sim/popup_threat`` ``{"pos_enu_m": [e, n, u], "r_max_m":   a weapon site pops up; the mission
                     R, "r_min_m"?, "alt_max_m"?, "id"?,      re-plans as for a scheduled pop-up
                     "pk_per_shot"?}``
==================== ======================================= ===================================
"""

from __future__ import annotations

import json
import math
import queue
from dataclasses import dataclass, field
from typing import Any

import foxglove
from foxglove.websocket import Capability

from uavsim.core.specs.base import MAX_AIRCRAFT_ID
from uavsim.io.foxglove_schemas import SchemaRecord

DEFAULT_PORT = 8765
#: Per-client backlog of outgoing messages before the SDK drops the oldest (never blocks us).
BACKLOG = 4096
MAX_SPEED = 1000.0


class LiveError(Exception):
    """A bad service request (the client receives the message as a service-call failure)."""


@dataclass(frozen=True)
class SimCommand:
    """A simulation-control request from a viewer.

    Attributes
    ----------
    kind : str
        ``pause``, ``resume``, ``speed``, ``rtl`` or ``popup_threat``.
    args : dict
        Validated arguments (``factor``; ``uav``; ``pos_enu_m``, ``r_min_m``, ``r_max_m``,
        ``alt_max_m``, ``pk_per_shot``, ``id``).
    source : str
        Who asked, e.g. ``"foxglove client 3"``.
    """

    kind: str
    args: dict[str, Any] = field(default_factory=dict)
    source: str = ""


def _num(d: dict[str, Any], key: str, lo: float, hi: float, default: float | None = None) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise LiveError(f"{key!r} must be a number, got {v!r}")
    v = float(v)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise LiveError(f"{key!r} must be in [{lo:g}, {hi:g}], got {v:g}")
    return v


def parse_request(kind: str, payload: bytes) -> dict[str, Any]:
    """Validate the JSON body of service ``/sim/<kind>``; raises :class:`LiveError`."""
    try:
        d = json.loads(payload.decode("utf-8")) if payload.strip() else {}
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LiveError(f"request is not JSON: {exc}") from None
    if not isinstance(d, dict):
        raise LiveError("request must be a JSON object")
    if kind in ("pause", "resume"):
        return {}
    if kind == "speed":
        f = _num(d, "factor", 0.0, MAX_SPEED)
        if f <= 0.0:
            raise LiveError("'factor' must be > 0")
        return {"factor": f}
    if kind == "rtl":
        u = d.get("uav")
        if isinstance(u, bool) or not isinstance(u, int) or not 1 <= u <= MAX_AIRCRAFT_ID:
            raise LiveError(f"'uav' must be an aircraft id 1..{MAX_AIRCRAFT_ID}, got {u!r}")
        return {"uav": u}
    if kind == "popup_threat":
        p = d.get("pos_enu_m")
        if not (isinstance(p, list) and len(p) in (2, 3)):
            raise LiveError("'pos_enu_m' must be [east, north] or [east, north, up] metres")
        pos = [_num({"v": v}, "v", -1e6, 1e6) for v in p] + ([0.0] if len(p) == 2 else [])
        r_max = _num(d, "r_max_m", 1.0, 2e5)
        r_min = _num(d, "r_min_m", 0.0, r_max, 0.0)
        if r_min >= r_max:
            raise LiveError("'r_min_m' must be below 'r_max_m'")
        tid = d.get("id", "")
        if not isinstance(tid, str) or len(tid) > 64:
            raise LiveError("'id' must be a short string")
        return {
            "pos_enu_m": pos,
            "r_min_m": r_min,
            "r_max_m": r_max,
            "alt_max_m": _num(d, "alt_max_m", 1.0, 3e4, 10000.0),
            "pk_per_shot": _num(d, "pk_per_shot", 0.0, 1.0, 0.5),
            "id": tid,
        }
    raise LiveError(f"unknown service {kind!r}")


_REQUEST_SCHEMAS: dict[str, dict[str, Any]] = {
    "pause": {"type": "object", "properties": {}},
    "resume": {"type": "object", "properties": {}},
    "speed": {"type": "object", "properties": {"factor": {"type": "number"}}, "required": ["factor"]},
    "rtl": {"type": "object", "properties": {"uav": {"type": "integer"}}, "required": ["uav"]},
    "popup_threat": {
        "type": "object",
        "properties": {
            "pos_enu_m": {"type": "array", "items": {"type": "number"}},
            "r_max_m": {"type": "number"},
            "r_min_m": {"type": "number"},
            "alt_max_m": {"type": "number"},
            "pk_per_shot": {"type": "number"},
            "id": {"type": "string"},
        },
        "required": ["pos_enu_m", "r_max_m"],
    },
}
SERVICES = tuple(f"/sim/{k}" for k in _REQUEST_SCHEMAS)
_RESPONSE_SCHEMA = {
    "type": "object",
    "properties": {"ok": {"type": "boolean"}, "command": {"type": "string"}},
}


def _json_schema(name: str, schema: dict[str, Any]) -> foxglove.MessageSchema:
    return foxglove.MessageSchema(
        encoding="json",
        schema=foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode()),
    )


class LiveServer:
    """Foxglove WebSocket server of one run.

    Parameters
    ----------
    port : int
        TCP port (0 = any free port; see :attr:`port`).
    host : str
        Address to bind (default loopback only).
    name : str
        Server name shown by viewers.
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", name: str = "uavsim") -> None:
        self._ctx = foxglove.Context()
        self._cmds: queue.SimpleQueue[SimCommand] = queue.SimpleQueue()
        services = [
            foxglove.Service(
                f"/sim/{kind}",
                schema=foxglove.ServiceSchema(
                    f"uavsim.sim.{kind}",
                    request=_json_schema(f"uavsim.sim.{kind}.Request", req),
                    response=_json_schema("uavsim.sim.Response", _RESPONSE_SCHEMA),
                ),
                handler=self._handler(kind),
            )
            for kind, req in _REQUEST_SCHEMAS.items()
        ]
        self._server = foxglove.start_server(
            name=name,
            host=host,
            port=port,
            capabilities=[Capability.Services, Capability.Time],
            supported_encodings=["json"],
            services=services,
            context=self._ctx,
            message_backlog_size=BACKLOG,
        )
        self.port = int(self._server.port)
        self._closed = False

    def _handler(self, kind: str):
        def handle(req: foxglove.ServiceRequest) -> bytes:
            args = parse_request(kind, bytes(req.payload))  # LiveError -> call failure at the client
            self._cmds.put(SimCommand(kind, args, f"foxglove client {req.client_id}"))
            return json.dumps({"ok": True, "command": kind}).encode()

        return handle

    def channel(self, topic: str, schema: SchemaRecord) -> Any:
        """An SDK channel on this server's context, advertised to every viewer."""
        return self._ctx._create_channel(
            topic,
            message_encoding=schema.message_encoding,
            schema=foxglove.Schema(name=schema.name, encoding=schema.encoding, data=schema.data),
            metadata=None,
        )

    @staticmethod
    def write(channel: Any, log_time_ns: int, data: bytes) -> None:
        """Send one message (non-blocking; a slow viewer loses its oldest messages instead)."""
        channel.log(data, log_time_ns, None)

    def broadcast_time(self, t_s: float) -> None:
        """Tell viewers the current sim time [s] (sim start = epoch, as in the MCAP file)."""
        if not self._closed:
            self._server.broadcast_time(int(round(t_s * 1e9)))

    def take_commands(self) -> list[SimCommand]:
        """Every command received since the last call (non-blocking)."""
        out: list[SimCommand] = []
        while True:
            try:
                out.append(self._cmds.get_nowait())
            except queue.Empty:
                return out

    def wait_command(self, timeout_s: float) -> SimCommand | None:
        """Block up to ``timeout_s`` [s] for a command (used while paused)."""
        try:
            return self._cmds.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self) -> None:
        """Stop the server (viewers are disconnected); safe to call twice."""
        if not self._closed:
            self._closed = True
            self._server.stop()
