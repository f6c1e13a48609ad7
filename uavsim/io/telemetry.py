"""Telemetry façade used by the fleet loop: MCAP log, MAVLink GCS link, sim-time pacing.

The fleet loop calls :meth:`Telemetry.on_start` once with the world dict, then
:meth:`Telemetry.on_tick` every guidance tick; each output stream is decimated internally
to its own rate in *sim* time, so the façade is cheap to call at 20 Hz.

World dict (ENU metres about the scenario origin)::

    {"name": str, "origin": {"lat_deg", "lon_deg", "h_m"},
     "threats": [{"kind": "radar", "id", "pos_enu_m", "range_m"},
                 {"kind": "weapon", "id", "pos_enu_m", "r_min_m", "r_max_m", "alt_max_m"},
                 {"kind": "nfz" | "weather", "id", "polygon_enu_m", "z_min_m", "z_max_m"}],
     "targets": [{"id", "pos_enu_m", "value"}],
     "routes": {"1": [[e, n, u], ...], ...},   # planned route per sysid
     "bases": {"1": [e, n, u], ...}}           # home per sysid (optional)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavsim.core.frames import Origin
from uavsim.core.specs.base import MAVLINK_MAX_SYSID
from uavsim.core.state import UAVState
from uavsim.io import foxglove_msgs as fm
from uavsim.io.console import ScenePublisher
from uavsim.io.mavlink_link import (
    DEFAULT_GCS_URL,
    GcsCommand,
    MavlinkConfigError,
    MavlinkLink,
    load_signing_key,
)
from uavsim.io.mavlink_link import DEFAULT_RATES_HZ as MAVLINK_RATES_HZ
from uavsim.io.mavlink_wire import EVENT_SEVERITY
from uavsim.io.mcap_log import McapLog, encode_json, encode_state, schema_record

__all__ = [
    "Telemetry",
    "GcsCommand",
    "RealtimePacer",
    "add_cli_arguments",
    "DEFAULT_RATES_HZ",
    "MCAP_RATES_HZ",
    "DEFAULT_GCS_URL",
]

#: MCAP stream rates in sim time [Hz]: full state (the analysis record, >= 10 Hz), map fix,
#: 3-D transform. fix/tf are for viewing only; they are kept low because JSON encoding is
#: most of the telemetry cost per tick (``rates_hz={"tf": 10.0}`` for smoother 3-D replay,
#: ``{"tf": 0, "fix": 0}`` for lean batch logs).
MCAP_RATES_HZ = {"state": 10.0, "fix": 2.0, "tf": 5.0}
#: Every configurable rate: MCAP streams plus MAVLink messages (``mavlink`` sets all five
#: telemetry messages at once; a message's own key overrides it).
DEFAULT_RATES_HZ = {**MCAP_RATES_HZ, **MAVLINK_RATES_HZ}
MIN_STATE_RATE_HZ = 10.0

_LOG_LEVEL = {"lost": 3, "crashed": 3, "engaged": 3, "error": 4, "abort": 3}
_STATUSTEXT_SEVERITY = {2: 6, 3: 4, 4: 3}  # foxglove level -> MAV_SEVERITY (INFO, WARNING, ERROR)
#: Default UTC of sim time 0 when the scenario gives none: 2026-01-01T00:00:00Z [s since 1970].
DEFAULT_EPOCH_UTC_S = 1767225600.0


def _split_rates(rates_hz: dict[str, float] | None) -> tuple[dict[str, float], dict[str, float]]:
    mcap = dict(MCAP_RATES_HZ)
    mav: dict[str, float] = {}
    for k, v in (rates_hz or {}).items():
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"rate {k}={v!r}: must be a finite number >= 0 Hz")
        if k == "mavlink":
            for m in ("sys_status", "gps_raw_int", "global_position_int", "attitude", "vfr_hud"):
                mav.setdefault(m, float(v))
        elif k in MCAP_RATES_HZ:
            mcap[k] = float(v)
        elif k in MAVLINK_RATES_HZ:
            mav[k] = float(v)
        else:
            raise ValueError(
                f"unknown rate key {k!r}; expected 'mavlink' or one of {sorted(DEFAULT_RATES_HZ)}"
            )
    if mcap["state"] < MIN_STATE_RATE_HZ:
        raise ValueError(
            f"state rate {mcap['state']} Hz below the {MIN_STATE_RATE_HZ} Hz the log contract needs"
        )
    return mcap, mav


class _NullLog:
    """Stands in for :class:`McapLog` when no run directory is given (MAVLink only)."""

    n_messages = 0
    n_flushes = 0

    def channel(self, topic: str, schema_name: str) -> int:
        return 0

    def write(self, channel_id: int, t_s: float, data: bytes) -> None:
        pass

    def write_json(self, topic: str, schema_name: str, t_s: float, obj: Any) -> None:
        pass

    def maybe_flush(self, t_s: float) -> bool:
        return False

    def close(self) -> None:
        pass


class _Tee:
    """The MCAP log and the live Foxglove server as one sink: same topics, schemas and bytes.

    Channel ids are the MCAP log's; each is mirrored by an SDK channel on the live server.
    """

    def __init__(self, log: McapLog | _NullLog, live: Any) -> None:
        self._log, self._live = log, live
        self._mirror: dict[int, Any] = {}
        self._topic_ids: dict[str, int] = {}

    @property
    def n_messages(self) -> int:
        return self._log.n_messages

    @property
    def n_flushes(self) -> int:
        return self._log.n_flushes

    def channel(self, topic: str, schema_name: str) -> int:
        cid = self._log.channel(topic, schema_name)
        if isinstance(self._log, _NullLog):  # no file: key the mirror by topic order instead
            cid = self._mirror_id(topic)
        if cid not in self._mirror:
            self._mirror[cid] = self._live.channel(topic, schema_record(schema_name))
        return cid

    def _mirror_id(self, topic: str) -> int:
        return self._topic_ids.setdefault(topic, len(self._topic_ids) + 1)

    def write(self, channel_id: int, t_s: float, data: bytes) -> None:
        self._log.write(channel_id, t_s, data)
        ch = self._mirror.get(channel_id)
        if ch is not None:
            self._live.write(ch, int(t_s * 1e9 + 0.5), data)

    def write_json(self, topic: str, schema_name: str, t_s: float, obj: Any) -> None:
        self.write(self.channel(topic, schema_name), t_s, encode_json(topic, obj))

    def maybe_flush(self, t_s: float) -> bool:
        return self._log.maybe_flush(t_s)

    def close(self) -> None:
        self._log.close()


class Telemetry:
    """MCAP + MAVLink (+ live Foxglove) output of one run.

    Parameters
    ----------
    out_dir : Path or None
        Run directory: ``run.mcap`` and, with a GCS link, ``run.tlog`` go here.
        ``None``: no files, live MAVLink only.
    origin : Origin
        Scenario origin of the ENU frame.
    uavs : list[tuple[int, str]]
        ``(id, type name)`` per UAV. Ids 1..250 (:data:`~uavsim.core.specs.base.MAVLINK_MAX_SYSID`)
        are also MAVLink system ids; the UAVs above them are logged and streamed live but not
        sent to the GCS (:attr:`unlinked`).
    gcs_url : str or list of str, optional
        One or more ``udpout:`` / ``udpin:`` / ``tcp:`` / ``tcpin:`` ``HOST:PORT`` endpoints;
        ``None`` = no MAVLink at all.
    rates_hz : dict, optional
        Overrides of :data:`DEFAULT_RATES_HZ` (sim-time Hz); ``"mavlink"`` sets every
        telemetry message rate. The state rate must stay >= 10 Hz.
    signing_key_file : Path, optional
        MAVLink 2 signing key (see :func:`uavsim.io.mavlink_link.load_signing_key`).
    listen : str
        Local address for the MAVLink socket (default loopback only).
    params : dict, optional
        ``{sysid: {NAME: value}}`` read-only MAVLink parameters (e.g. ``CRUISE_SPEED``).
    flush_period_s : float
        Sim time between MCAP chunk closes (bounds the data lost to a SIGKILL).
    epoch_utc_s : float, optional
        UTC of sim time 0 [s since 1970] (GPS time and tlog stamps); default: the wall clock.
    live : LiveServer, optional
        A :class:`uavsim.io.live.LiveServer`: every message is also streamed to its viewers.

    Attributes
    ----------
    snapshot : callable or None
        ``snapshot(t_s) -> dict`` as :func:`uavsim.io.console.console_snapshot` returns;
        when set (by the runner), ``/planning`` and ``/indicators`` are written at 1 Hz.
    """

    def __init__(
        self,
        out_dir: Path | None,
        origin: Origin,
        uavs: list[tuple[int, str]],
        gcs_url: str | list[str] | None = None,
        rates_hz: dict | None = None,
        signing_key_file: Path | None = None,
        listen: str = "127.0.0.1",
        params: dict[int, dict[str, float]] | None = None,
        flush_period_s: float = 1.0,
        epoch_utc_s: float | None = None,
        live: Any = None,
    ) -> None:
        if not uavs:
            raise ValueError("Telemetry needs at least one UAV")
        self._mcap_rates, mav_rates = _split_rates(rates_hz)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        else:
            self._mcap_rates = {}  # live MAVLink only: nothing to encode for a log
        self.origin = origin
        self.uavs = [(int(i), str(n)) for i, n in uavs]
        self._types = dict(self.uavs)
        if len(self._types) != len(self.uavs):
            raise ValueError("duplicate sysid in uavs")
        self.mcap_path = self.out_dir / "run.mcap" if self.out_dir is not None else None
        self.tlog_path = self.out_dir / "run.tlog" if gcs_url and self.out_dir is not None else None
        key = None
        if signing_key_file is not None:
            if gcs_url is None:
                raise ValueError("a signing key needs a GCS link (gcs_url)")
            key = load_signing_key(Path(signing_key_file))
        self.link: MavlinkLink | None = None
        #: UAVs a GCS cannot see: ids above the one-byte MAVLink system id range.
        self.unlinked = sorted(i for i in self._types if i > MAVLINK_MAX_SYSID) if gcs_url else []
        self._linked = {i for i in self._types if i <= MAVLINK_MAX_SYSID}
        if gcs_url:
            self.link = MavlinkLink(
                gcs_url,
                sorted(self._linked),
                origin,
                listen=listen,
                rates_hz=mav_rates,
                signing_key=key,
                tlog_path=self.tlog_path,
                params=params,
                epoch_utc_s=epoch_utc_s,
            )
        elif mav_rates:
            raise MavlinkConfigError("MAVLink rates given without a GCS link")
        self.live = live
        if live is not None and self.out_dir is None:
            self._mcap_rates = dict(MCAP_RATES_HZ)  # live viewers get the streams a file would
        try:
            epoch_ns = int(round(epoch_utc_s * 1e9)) if epoch_utc_s is not None else 0
            log: McapLog | _NullLog = (
                McapLog(self.mcap_path, flush_period_s=flush_period_s, epoch_ns=epoch_ns)
                if self.mcap_path is not None
                else _NullLog()
            )
            self.log: McapLog | _NullLog | _Tee = _Tee(log, live) if live is not None else log
        except BaseException:
            if self.link is not None:
                self.link.close()
            raise
        self._ch_state = {i: self.log.channel(f"/uav/{i}/state", "uavsim.UAVState") for i, _ in self.uavs}
        self._ch_fix = {i: self.log.channel(f"/uav/{i}/fix", "foxglove.LocationFix") for i, _ in self.uavs}
        self._ch_tf = {i: self.log.channel(f"/uav/{i}/tf", "foxglove.FrameTransform") for i, _ in self.uavs}
        self._colors = {i: fm.color_msg(fm.uav_color(n)) for i, n in self.uavs}
        self._scene = ScenePublisher(self.log, origin, self.uavs)
        self.snapshot: Any = None
        self._next_snapshot_t = 0.0
        self._last_idx = {k: -1 for k in self._mcap_rates}
        self._t_last = 0.0
        self._started = False
        self._closed = False
        self.log.write_json(
            "/uavsim/meta",
            "uavsim.Meta",
            0.0,
            {
                "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "h_m": origin.h_m},
                "uavs": [{"id": i, "type": n} for i, n in self.uavs],
                "rates_hz": {**self._mcap_rates, **(self.link.rates_hz if self.link else {})},
                "wall_start_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                **(
                    {"start_time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(epoch_utc_s))}
                    if epoch_utc_s is not None
                    else {}
                ),
            },
        )

    # ------------------------------------------------------------------ helpers

    def _geo(self, p: np.ndarray) -> tuple[float, float, float]:
        lat, lon, h = self.origin.enu_to_geodetic(float(p[0]), float(p[1]), float(p[2]))
        return float(lat), float(lon), float(h)

    def _mission_geo(self, wps: np.ndarray) -> list[tuple[float, float, float]]:
        return [self._geo(p) for p in wps]

    @staticmethod
    def _as_route(waypoints_enu_m: Any) -> np.ndarray:
        wps = np.asarray(waypoints_enu_m, dtype=float)
        if wps.ndim != 2 or wps.shape[1] != 3 or not np.all(np.isfinite(wps)):
            raise ValueError(f"route must be finite (n, 3) ENU metres, got shape {wps.shape}")
        return wps

    # ------------------------------------------------------------------ façade

    def on_start(self, world: dict) -> None:
        """Log the world (scene for Foxglove, ``/world`` for tools) and load GCS missions."""
        if self._closed:
            raise RuntimeError("Telemetry is closed")
        routes = {int(k): self._as_route(v) for k, v in world.get("routes", {}).items()}
        for uid in routes:
            if uid not in self._types:
                raise ValueError(f"world route for sysid {uid}, which is not among the UAVs")
        t = self._t_last
        try:
            self._scene.set_world(world)
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"world dict: a threat or target lacks a valid field ({exc!r})") from None
        self.log.write_json("/world", "uavsim.World", t, world)
        self._scene.tick(t, force=True)
        for uid, wps in routes.items():
            self.log.write_json(
                f"/uav/{uid}/route",
                "uavsim.Route",
                t,
                {"t_s": t, "uav_id": uid, "waypoints_enu_m": wps.tolist()},
            )
        if self.link is not None:
            for key, base in world.get("bases", {}).items():
                if int(key) in self._linked:
                    b = np.asarray(base, dtype=float)
                    self.link.set_home(int(key), self._geo(b)[2], b)
            for uid, wps in routes.items():
                if uid in self._linked:
                    self.link.set_mission_enu(uid, wps)
        self._started = True

    def on_tick(self, t_s: float, states: dict[int, UAVState]) -> None:
        """Record / send the states at sim time ``t_s`` [s]; streams due at this time only."""
        if self._closed:
            raise RuntimeError("Telemetry is closed")
        if t_s < self._t_last:
            raise ValueError(f"sim time went backwards: {t_s} < {self._t_last}")
        if not states.keys() <= self._types.keys():
            raise ValueError(f"states for unknown sysids {sorted(set(states) - set(self._types))}")
        self._t_last = t_s
        log = self.log
        for key, rate in self._mcap_rates.items():
            if rate <= 0.0:
                continue
            idx = math.floor(t_s * rate + 1e-9)
            if idx == self._last_idx[key]:
                continue
            self._last_idx[key] = idx
            if key == "state":
                ch = self._ch_state
                for uid, s in states.items():
                    if uid in ch:
                        log.write(ch[uid], s.t_s, encode_state(uid, s))
            elif key == "fix":
                ch, col = self._ch_fix, self._colors
                for uid, s in states.items():
                    if uid in ch:
                        log.write(ch[uid], s.t_s, fm.location_fix(uid, s, col[uid]))
            else:
                ch = self._ch_tf
                for uid, s in states.items():
                    if uid in ch:
                        log.write(ch[uid], s.t_s, fm.frame_transform(uid, s))
        self._scene.set_status({u: s.status for u, s in states.items()})
        if self.snapshot is not None and t_s >= self._next_snapshot_t - 1e-9:
            snap = self.snapshot(t_s)
            self._scene.set_destroyed(snap["destroyed"])
            log.write(log.channel("/planning", "uavsim.Planning"), t_s, _dumps(snap["planning"]))
            log.write(log.channel("/indicators", "uavsim.Indicators"), t_s, _dumps(snap["indicators"]))
            self._next_snapshot_t = math.floor(t_s + 1e-9) + 1.0
        self._scene.tick(t_s)
        if self.live is not None:
            self.live.broadcast_time(t_s)
        if self.link is not None:
            if self.unlinked:  # a fleet beyond the system ids: the GCS gets the first 250
                states = {u: s for u, s in states.items() if u in self._linked}
            self.link.tick(t_s, states)
        if log.maybe_flush(t_s) and self.link is not None:
            self.link.flush()

    def on_estimates(self, t_s: float, estimates: dict[int, UAVState]) -> None:
        """Record each UAV's navigation estimate on ``/uav/N/estimate`` (issue 12), beside its
        truth on ``/uav/N/state``, at the state rate (same schema, same time base)."""
        if self._closed:
            raise RuntimeError("Telemetry is closed")
        rate = self._mcap_rates.get("state", 0.0)
        idx = math.floor(t_s * rate + 1e-9)
        if rate <= 0.0 or idx == getattr(self, "_last_est_idx", None):
            return
        self._last_est_idx = idx
        ch = getattr(self, "_ch_est", None)
        if ch is None:
            ch = self._ch_est = {
                i: self.log.channel(f"/uav/{i}/estimate", "uavsim.NavEstimate") for i, _ in self.uavs
            }
        for uid, s in estimates.items():
            if uid in ch and s.status == "ok":
                self.log.write(ch[uid], s.t_s, encode_state(uid, s))

    def on_event(
        self, t_s: float, kind: str, text: str, uav_id: int | None = None, data: dict | None = None
    ) -> None:
        """Log a decision / engagement event (``/events`` + Foxglove ``/log``; STATUSTEXT to the GCS)."""
        if self._closed:
            raise RuntimeError("Telemetry is closed")
        uav_id = None if uav_id is None else int(uav_id)
        ev = {"t_s": float(t_s), "kind": str(kind), "text": str(text), "uav_id": uav_id, "data": data}
        try:
            payload = json.dumps(ev, separators=(",", ":"), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"event {kind!r}: data must be JSON-serialisable with finite numbers ({exc})"
            ) from None
        ts = max(float(t_s), 0.0)
        self.log.write(self.log.channel("/events", "uavsim.Event"), ts, payload.encode())
        level = _LOG_LEVEL.get(kind, 2)
        name = f"uav{uav_id}" if uav_id is not None else "mission"
        self.log.write(
            self.log.channel("/log", "foxglove.Log"), ts, fm.log_message(ts, level, f"[{kind}] {text}", name)
        )
        if self.link is not None and (uav_id is None or uav_id in self._linked):
            # per-UAV texts from that UAV; mission-wide ones (allocation, t_a, ...) from the first
            sev = EVENT_SEVERITY.get(kind, _STATUSTEXT_SEVERITY.get(level, 6))
            self.link.status_text(uav_id, f"{kind}: {text}", sev)

    def set_route(self, uav_id: int, waypoints_enu_m) -> None:
        """A UAV's planned route changed (re-plan): update the scene, the log and the GCS mission."""
        if self._closed:
            raise RuntimeError("Telemetry is closed")
        if uav_id not in self._types:
            raise KeyError(f"sysid {uav_id} is not among the UAVs")
        wps = self._as_route(waypoints_enu_m)
        t = self._t_last
        self.log.write_json(
            f"/uav/{uav_id}/route",
            "uavsim.Route",
            t,
            {"t_s": t, "uav_id": uav_id, "waypoints_enu_m": wps.tolist()},
        )
        self._scene.set_route(uav_id, wps)  # the whole scene goes out on the next tick
        if self.link is not None and uav_id in self._linked:
            self.link.set_mission_enu(uav_id, wps)

    def set_gcs_mission(self, uav_id: int, waypoints_enu_m) -> None:
        """The whole remaining plan of a UAV (every leg, home last) as its GCS mission only."""
        if self._closed or self.link is None or uav_id not in self._linked:
            return
        self.link.set_mission_enu(uav_id, self._as_route(waypoints_enu_m))

    def set_mode(self, uav_id: int, mode: str) -> None:
        """ArduPlane mode name the GCS sees for ``uav_id`` (mission-layer decisions)."""
        if self.link is not None and uav_id in self._linked:
            self.link.set_mode(uav_id, mode)

    def poll_commands(self) -> list[GcsCommand]:
        """GCS commands received since the last call (non-blocking); each is also logged as an event."""
        if self._closed or self.link is None:
            return []
        cmds = self.link.take_commands()
        for c in cmds:
            self.on_event(
                self._t_last, "gcs_command", f"GCS requested {c.kind}", c.sysid, {"command": c.kind}
            )
        return cmds

    def resolve(self, cmd: GcsCommand, accepted: bool) -> None:
        """The mission's answer to a polled GCS command: sends the COMMAND_ACK that waited for it
        (:meth:`MavlinkLink.resolve`); nothing for commands acknowledged on arrival."""
        if not self._closed and self.link is not None:
            self.link.resolve(cmd, accepted)

    @property
    def stats(self) -> dict[str, Any]:
        """Counters: MCAP messages, flushes, MAVLink packets / errors."""
        d: dict[str, Any] = {"mcap_messages": self.log.n_messages, "mcap_flushes": self.log.n_flushes}
        if self.link is not None:
            d.update({f"mavlink_{k}": v for k, v in vars(self.link.stats).items()})
            d["mavlink_unlinked_uavs"] = len(self.unlinked)
        return d

    def close(self) -> None:
        """Flush and close everything; safe to call twice, never raises for a dead GCS link."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.link is not None:
                try:
                    self.link.close()
                except OSError:
                    pass  # a broken GCS socket must not lose the log
        finally:
            self.log.close()

    def __enter__(self) -> Telemetry:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


class RealtimePacer:
    """Paces a sim at ``factor`` x wall clock (``--realtime X``); ``factor=None`` = as fast as possible.

    Call :meth:`wait` with the sim time [s] about to be shown; it sleeps until the wall clock
    catches up. Never sleeps when the sim runs slower than real time.
    """

    def __init__(self, factor: float | None, clock=time.monotonic, sleep=time.sleep) -> None:
        if factor is not None and not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"realtime factor must be > 0, got {factor}")
        self.factor = factor
        self._clock, self._sleep = clock, sleep
        self._t0_wall: float | None = None
        self._t0_sim = 0.0

    def wait(self, t_s: float) -> float:
        """Block until wall time matches sim time ``t_s``; returns the seconds slept."""
        if self.factor is None:
            return 0.0
        now = self._clock()
        if self._t0_wall is None:
            self._t0_wall, self._t0_sim = now, t_s
            return 0.0
        delay = self._t0_wall + (t_s - self._t0_sim) / self.factor - now
        if delay > 0:
            self._sleep(delay)
            return delay
        return 0.0


def add_cli_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the telemetry options of ``uavsim run`` to ``parser``.

    ``--gcs [URL]`` (bare flag = :data:`DEFAULT_GCS_URL`), ``--gcs-listen ADDR``,
    ``--gcs-key FILE`` (MAVLink 2 signing), ``--mavlink-rate HZ``, ``--realtime X``, ``--no-plots``.
    """
    g = parser.add_argument_group("telemetry")
    g.add_argument(
        "--gcs",
        nargs="?",
        const=DEFAULT_GCS_URL,
        default=None,
        metavar="URL",
        help="send MAVLink 2 to a ground station: udpout:, udpin:, tcp: or tcpin: HOST:PORT "
        f"(default {DEFAULT_GCS_URL})",
    )
    g.add_argument("--gcs-listen", default="127.0.0.1", metavar="ADDR", help="local address for GCS replies")
    g.add_argument("--gcs-key", type=Path, default=None, metavar="FILE", help="MAVLink 2 signing key file")
    g.add_argument(
        "--mavlink-rate", type=float, default=None, metavar="HZ", help="telemetry message rate (default 5 Hz)"
    )
    g.add_argument(
        "--realtime", type=float, default=None, metavar="X", help="pace the sim at X times wall clock"
    )
    g.add_argument("--no-plots", action="store_true", help="do not write situation plots at the end")
