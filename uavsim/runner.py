"""One scenario run, end to end: load, fly, log, summarise.

:func:`run_scenario` is what ``uavsim run`` and every batch case call. It writes
``OUT/summary.json`` and ``OUT/run.mcap`` (when ``out_dir`` is given) and returns the
summary dict. Sim time is the clock; wall time is used only for pacing (``realtime``)
and for the ``wall_time_s`` / ``realtime_factor`` fields.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uavsim.core.scenario import Scenario, load_scenario
from uavsim.core.specs.base import MAVLINK_MAX_SYSID
from uavsim.core.state import Commands
from uavsim.flight.fleet import Controller, ControllerBase, Fleet, RouteController, uav_summary

#: Summary fields that depend on the machine, not on the scenario and seed.
WALL_TIME_FIELDS = ("wall_time_s", "setup_wall_s", "realtime_factor")


class _Progress:
    """Progress on stderr: a rich bar on a terminal, a plain line every 10 % otherwise."""

    def __init__(self, total_s: float, label: str, enabled: bool):
        self.total = total_s
        self.enabled = enabled
        self.next_pct = 10
        self._bar = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("{task.fields[sim]}"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self._task = self._bar.add_task(label, total=total_s, sim="")
            self._bar.start()
        elif enabled:
            print(f"uavsim: running {label} ({total_s:.0f} s of sim)", file=sys.stderr, flush=True)

    def update(self, t_s: float, alive: int, n: int) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=t_s, sim=f"t={t_s:7.1f} s  {alive}/{n} flying")
            return
        pct = 100.0 * t_s / self.total
        if pct >= self.next_pct:
            print(
                f"uavsim: {min(pct, 100):5.1f} %  t={t_s:.0f} s  {alive}/{n} flying",
                file=sys.stderr,
                flush=True,
            )
            self.next_pct += 10

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _make_telemetry(sc: Scenario, out_dir: Path | None, gcs_url: str | None, **kw: Any):
    """The MCAP/MAVLink/live sink for this run, or None when no output is asked for."""
    if out_dir is None and gcs_url is None and kw.get("live") is None and sc.section("telemetry") is None:
        return None
    from uavsim.core.errors import UserError
    from uavsim.core.specs.telemetry import scenario_epoch_utc_s
    from uavsim.io.mavlink_wire import MavlinkConfigError
    from uavsim.io.telemetry import Telemetry

    uavs = [(a.id, a.type) for a in sc.aircraft]
    tel = sc.section("telemetry")  # scenario defaults; the command line wins
    if tel is not None:
        gcs_url = gcs_url if gcs_url is not None else tel.gcs_url
        if tel.signing_key_file is not None and "signing_key_file" not in kw:
            if gcs_url is None:
                raise UserError(
                    f"{sc.path.name}: telemetry.signing_key_file: a signing key needs a GCS link (--gcs)"
                )
            kw["signing_key_file"] = sc.path.parent / tel.signing_key_file
        if tel.mavlink_rate_hz is not None and "rates_hz" not in kw:
            kw["rates_hz"] = {"mavlink": tel.mavlink_rate_hz}
    if out_dir is None and gcs_url is None and kw.get("live") is None:
        return None
    kw.setdefault("epoch_utc_s", scenario_epoch_utc_s(sc))  # GPS, MCAP and ACMI clocks in UTC
    try:
        return Telemetry(out_dir, sc.origin, uavs, gcs_url=gcs_url, **kw)
    except (MavlinkConfigError, ValueError, OSError) as exc:  # bad --gcs URL, key file or rate: user input
        raise UserError(str(exc)) from None


def world_description(sc: Scenario, fleet: Fleet) -> dict[str, Any]:
    """The plain-data world (threats, targets, routes, bases) for telemetry and plots."""
    routes = {
        str(uid): m.tracker.waypoints.tolist() for uid, m in fleet.members.items() if m.tracker is not None
    }
    bases = {str(a.id): a.position_enu_m.tolist() for a in sc.aircraft}
    return {
        "name": sc.name,
        "origin": {"lat_deg": sc.origin.lat_deg, "lon_deg": sc.origin.lon_deg, "h_m": sc.origin.h_m},
        "threats": [],
        "targets": [],
        "routes": routes,
        "bases": bases,
    }


def run_scenario(
    scenario: str | Path | Scenario,
    *,
    seed: int | None = None,
    out_dir: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    progress: bool = False,
    gcs_url: str | None = None,
    realtime: float | None = None,
    telemetry_options: dict[str, Any] | None = None,
    on_tick: Callable[[float, Fleet], None] | None = None,
    live: int | None = None,
) -> dict[str, Any]:
    """Fly a scenario to its end and return its summary.

    Parameters
    ----------
    scenario : path or Scenario
        Scenario file (or an already loaded scenario).
    seed : int, optional
        Seed of the run's one ``numpy.random.Generator``; default: the scenario's ``seed``.
    out_dir : path, optional
        Where ``summary.json`` and ``run.mcap`` go; nothing is written when None.
    overrides : dict, optional
        Dotted-key overrides of the scenario file (see :func:`uavsim.core.scenario.apply_overrides`).
    progress : bool
        Show progress on stderr.
    gcs_url : str, optional
        MAVLink output, e.g. ``udpout:127.0.0.1:14550``.
    realtime : float, optional
        Pace the run at this multiple of wall-clock time (None: as fast as possible).
    on_tick : callable, optional
        Called as ``on_tick(t_s, fleet)`` after every guidance tick (tests, benchmarks).
    live : int, optional
        Serve the run to Foxglove viewers on this TCP port (0 = any free port) with the
        simulation-control services of :mod:`uavsim.io.live`; implies ``realtime=1`` unless given.

    Returns
    -------
    dict
        The summary (also written to ``out_dir/summary.json``).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides)
    seed = sc.seed if seed is None else int(seed)
    if realtime is not None and not (realtime > 0 and math.isfinite(realtime)):
        from uavsim.core.errors import UserError

        raise UserError(f"--realtime must be a positive number, got {realtime}")
    if live is not None and realtime is None:
        realtime = 1.0  # a live view is watched: real time unless told otherwise
    rng = np.random.default_rng(seed)  # the run's one Generator; every random draw comes from it
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    wall0 = time.perf_counter()
    server = _start_live(live, sc.name) if live is not None else None
    if server is not None:
        print(f"uavsim: Foxglove live on ws://127.0.0.1:{server.port}", file=sys.stderr, flush=True)
    telemetry = None
    try:
        telemetry = _make_telemetry(sc, out, gcs_url, live=server, **(telemetry_options or {}))
        if telemetry is not None and telemetry.unlinked:
            u = telemetry.unlinked
            print(
                f"uavsim: warning: MAVLink system ids stop at {MAVLINK_MAX_SYSID}: the GCS does not see "
                f"{len(u)} aircraft (ids {u[0]}-{u[-1]}); they are in the MCAP log and the live view",
                file=sys.stderr,
                flush=True,
            )
        fleet = Fleet(sc, seed=seed)
    except BaseException:
        if telemetry is not None:
            telemetry.close()
        if server is not None:
            server.close()
        raise
    events: dict[str, int] = {}

    def log(t_s: float, kind: str, text: str, uav_id: int | None = None, data: dict | None = None) -> None:
        events[kind] = events.get(kind, 0) + 1
        if telemetry is not None:
            telemetry.on_event(t_s, kind, text, uav_id=uav_id, data=data)

    desks: list[Any] = []  # the operator desk of a mission (GCS decisions), once built

    def on_route(uav_id: int, waypoints: np.ndarray) -> None:
        if telemetry is not None:
            telemetry.set_route(uav_id, waypoints)
            for d in desks:  # the GCS mission is the whole remaining plan, not only this leg
                telemetry.set_gcs_mission(uav_id, d.mission_plan(uav_id, waypoints))

    from uavsim.flight.navigation import setup_navigation

    navigation = setup_navigation(sc, fleet, seed)  # [sensors]; None when the section is absent
    navigated = fleet.navigation is not None or bool(fleet.navigators)
    controllers, extra_summary = build_controllers(sc, fleet, rng, log, on_route)
    desks += [c for c in controllers if hasattr(c, "mission_plan")]
    if telemetry is not None and telemetry.link is not None:
        _connect_gcs(telemetry, desks)

    def publish_world() -> None:
        """(Re-)log the world: at the start and whenever a threat pops up."""
        if telemetry is None:
            return
        world = world_description(sc, fleet)
        for ctl in controllers:
            ctl.world_update(world)
        telemetry.on_start(world)
        for d in desks:
            for key, wps in world.get("routes", {}).items():
                telemetry.set_gcs_mission(int(key), d.mission_plan(int(key), np.asarray(wps, float)))

    for ctl in controllers:
        ctl.on_world_change = publish_world
    bar = _Progress(sc.duration_s, sc.name, progress)
    status = "completed"
    t_run0 = time.perf_counter()
    pacer = _Pacer(realtime)
    if telemetry is not None:
        from uavsim.io.console import console_snapshot

        telemetry.snapshot = lambda t_s: console_snapshot(controllers, fleet, t_s, pacer.describe())
    control = None if server is None else _SimControl(server, pacer, fleet, controllers, log, on_route)
    try:
        if telemetry is not None:
            publish_world()
        n_ticks = int(math.ceil(sc.duration_s / fleet.guidance_dt_s - 1e-9))
        dt_g = fleet.guidance_dt_s
        for k in range(n_ticks):
            t = k * dt_g
            states = fleet.states()
            believed = fleet.estimates(t) if navigated else states  # what each UAV believes
            if telemetry is not None:
                telemetry.on_tick(t, states)
                if believed is not states:
                    telemetry.on_estimates(t, believed)
                for cmd in telemetry.poll_commands():
                    # telemetry has written the gcs_command event (at t); count it here
                    events["gcs_command"] = events.get("gcs_command", 0) + 1
                    ok = _handle_gcs_command(fleet, controllers, cmd, log, on_route, t)
                    telemetry.resolve(cmd, ok)
            if control is not None:
                control.serve(t)  # drains the viewers' commands; blocks here while paused
            cmds: dict[int, Commands] = {}
            for ctl in controllers:
                cmds.update(ctl.commands(t, believed, dt_g))
            for uid, st in fleet.step(cmds):
                log(fleet.t_s, st, f"UAV {uid} {st}: {fleet.members[uid].end_reason}", uid)
            if on_tick is not None:
                on_tick(fleet.t_s, fleet)
            pacer.wait(fleet.t_s)
            if k % 20 == 0:
                bar.update(fleet.t_s, len(fleet.alive_ids()), len(fleet.members))
            if not fleet.any_alive():
                break
        bar.update(fleet.t_s, len(fleet.alive_ids()), len(fleet.members))
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        bar.close()
        if telemetry is not None:
            telemetry.on_tick(fleet.t_s, fleet.states())
            telemetry.close()
        if server is not None:
            server.close()
        wall = time.perf_counter() - wall0
        summary = {
            "scenario": sc.name,
            "scenario_file": str(sc.path),
            "seed": seed,
            "status": status,
            "sim_time_s": round(fleet.t_s, 6),
            "wall_time_s": round(wall, 3),
            "setup_wall_s": round(t_run0 - wall0, 3),
            "realtime_factor": round(fleet.t_s / wall, 3) if wall > 0 else None,
            "n_uavs": len(fleet.members),
            "uavs": [uav_summary(m) for m in fleet.members.values()],
        }
        if fleet.wind is not None:  # only with an [environment] section: what was flown
            summary["environment"] = fleet.wind.summary()
        for part in extra_summary:
            summary.update(part(fleet.t_s))
        if navigation is not None:
            summary["navigation"] = navigation_summary(navigation, fleet)
        summary["events"] = dict(sorted(events.items()))
        if out is not None:
            write_json_atomic(out / "summary.json", summary)
    return summary


class _Pacer:
    """Paces sim time at ``factor`` x wall clock (None: as fast as possible); pause and speed changes
    re-anchor the clock so the run neither races to catch up after a pause nor jumps."""

    def __init__(self, factor: float | None) -> None:
        self.factor = factor
        self.paused = False
        self._anchor(0.0)

    def _anchor(self, t_s: float) -> None:
        self._w0, self._s0 = time.perf_counter(), t_s

    def set_speed(self, t_s: float, factor: float) -> None:
        self.factor = factor
        self._anchor(t_s)

    def pause(self) -> None:
        self.paused = True

    def resume(self, t_s: float) -> None:
        self.paused = False
        self._anchor(t_s)

    def wait(self, t_s: float) -> None:
        if self.factor is None:
            return
        lag = self._w0 + (t_s - self._s0) / self.factor - time.perf_counter()
        if lag > 0:
            time.sleep(lag)

    def describe(self) -> dict[str, Any]:
        return {"paused": self.paused, "speed": self.factor}


class _SimControl:
    """Applies the live viewers' simulation-control commands between guidance ticks."""

    def __init__(
        self,
        server: Any,
        pacer: _Pacer,
        fleet: Fleet,
        controllers: list,
        log: Callable[..., None],
        on_route: Callable[[int, np.ndarray], None],
    ) -> None:
        self.server, self.pacer, self.fleet, self.controllers = server, pacer, fleet, controllers
        self.log, self.on_route = log, on_route
        self._n_popup = 0

    def serve(self, t_s: float) -> None:
        """Apply every queued command; while paused, wait here (sim time stands still)."""
        cmds = self.server.take_commands()
        while cmds or self.pacer.paused:
            for c in cmds:
                self._apply(c, t_s)
            cmds = []
            if self.pacer.paused:
                self.server.broadcast_time(t_s)
                c = self.server.wait_command(0.1)
                cmds = [c] if c is not None else []

    def _apply(self, c: Any, t: float) -> None:
        a, src = c.args, c.source
        uav = a.get("uav")
        self.log(
            t,
            "sim_control",
            f"{c.kind} {json.dumps(a)} from {src}",
            uav,
            {"command": c.kind, "source": src, **a},
        )
        if c.kind == "pause":
            self.pacer.pause()
        elif c.kind == "resume":
            self.pacer.resume(t)
        elif c.kind == "speed":
            self.pacer.set_speed(t, a["factor"])
        elif c.kind == "rtl":
            cmd = type("Rtl", (), {"sysid": uav, "kind": "rtl"})()
            _handle_gcs_command(self.fleet, self.controllers, cmd, self.log, self.on_route, t)
        elif c.kind == "popup_threat":
            self._popup(a, t, src)

    def _popup(self, a: dict[str, Any], t: float, src: str) -> None:
        from decision.errors import InvalidInput
        from decision.threats import WeaponSite
        from uavsim.mission.spec import ScheduledEvent

        self._n_popup += 1
        try:
            site = WeaponSite(
                pos_enu_m=tuple(a["pos_enu_m"]),
                r_min_m=a["r_min_m"],
                r_max_m=a["r_max_m"],
                alt_max_m=a["alt_max_m"],
                pk_per_shot=a["pk_per_shot"],
                id=a["id"] or f"console{self._n_popup}",
            )
        except (InvalidInput, ValueError) as exc:
            self.log(t, "sim_control_rejected", f"popup_threat from {src}: {exc}")
            return
        ev = ScheduledEvent(t, "popup_threat", weapon=site)
        for ctl in self.controllers:
            hook = getattr(ctl, "inject_event", None)
            if hook is not None and hook(ev):
                return
        self.log(
            t, "sim_control_rejected", f"popup_threat from {src}: this scenario has no mission to re-plan"
        )


def _start_live(port: int, name: str) -> Any:
    from uavsim.core.errors import UserError
    from uavsim.io.live import LiveServer

    if not 0 <= port <= 65535:
        raise UserError(f"--live: port must be 0..65535, got {port}")
    try:
        return LiveServer(port, name=f"uavsim {name}")
    except Exception as exc:  # port taken, no permission: the user's input
        raise UserError(f"--live: cannot serve Foxglove on 127.0.0.1:{port}: {exc}") from None


def navigation_summary(navigation: dict[str, Any], fleet: Fleet) -> dict[str, Any]:
    """The ``navigation`` block: the sensor set-up and each UAV's estimate-vs-truth position RMS."""
    rms: dict[int, dict[str, Any]] = {}
    if fleet.navigation is not None and hasattr(fleet.navigation, "error_rms"):
        rms.update(fleet.navigation.error_rms())
    for uid, nav in fleet.navigators.items():
        if hasattr(nav, "error_rms"):
            rms[uid] = nav.error_rms()
    per_uav = [
        {"id": uid, **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}}
        for uid, r in sorted(rms.items())
    ]
    return {**navigation, "uavs": per_uav}


def build_controllers(
    sc: Scenario,
    fleet: Fleet,
    rng: np.random.Generator,
    log: Callable[..., None],
    on_route: Callable[[int, np.ndarray], None],
) -> tuple[list[Controller], list[Callable[[float], dict[str, Any]]]]:
    """The controllers that fly this scenario, and callables adding their summary blocks.

    A scenario with ``[mission]`` is flown by :class:`uavsim.mission.controller.MissionController`
    alone; otherwise formation groups (``[[formations]]``) fly under their
    :class:`~uavsim.formation.controller.FormationController` and every other aircraft with
    a route under :class:`RouteController`.
    """
    from uavsim.mission.spec import has_mission

    if has_mission(sc):
        from uavsim.mission.controller import MissionController
        from uavsim.mission.operator import OperatorDesk
        from uavsim.mission.spec import parse_mission

        ctl = MissionController(sc, parse_mission(sc), fleet, rng, log, on_route)
        return [ctl, OperatorDesk(ctl)], [ctl.summary]
    from uavsim.formation.run import formation_controllers

    formation, parts = formation_controllers(sc, fleet, log, rng)
    owned = {u for c in formation for u in c.group.members}
    groups: list[Controller] = [_FormationGroupController(c, c.group.members) for c in formation]
    return [*groups, RouteController(fleet, exclude=owned)], parts


class _FormationGroupController(ControllerBase):
    """A formation group's controller (non-mission scenarios) behind the :class:`Controller` hooks."""

    def __init__(self, ctl: Any, members: Any):
        self.ctl = ctl
        self.members = set(members)

    def commands(self, t_s: float, states: dict[int, Any], dt_s: float) -> dict[int, Commands]:
        return self.ctl.commands(t_s, states, dt_s)

    def release(self, uid: int) -> None:
        if uid in self.members:
            self.ctl.release(uid)


def _handle_gcs_command(
    fleet: Fleet,
    controllers: list[Controller],
    cmd: Any,
    log: Callable[..., None],
    on_route: Callable[[int, np.ndarray], None],
    t_s: float,
) -> bool:
    """Act on a GCS request at sim time ``t_s``: the controller owning the UAV decides; an
    RTL no controller handles sends the UAV straight home. True when the command was carried
    out, False when it was refused or nobody flies that UAV."""
    m = fleet.members.get(cmd.sysid)
    if m is None or not m.alive:
        return False
    for ctl in controllers:
        if ctl.operator_command(t_s, cmd.kind, cmd.sysid, "GCS command", cmd=cmd):
            return True
    if cmd.kind != "rtl":
        return False
    from uavsim.flight.guidance import RouteTracker

    home, here = m.spec.position_enu_m, m.state.pos_enu_m
    speed = m.tracker.v_route_mps if m.tracker is not None else m.spec.speed_mps
    if not (math.isfinite(speed) and speed > 0.0):
        speed = m.spec.speed_mps
    for ctl in controllers:  # hand the UAV to the route controller, away from its group
        if not ctl.adopt(cmd.sysid):
            ctl.release(cmd.sysid)
    m.tracker = RouteTracker(m.autopilot, np.array([here, home]), speed)
    m.loiter_at = np.array(home, float)
    log(t_s, "rtl", f"UAV {m.id} returning to launch on GCS command", m.id)
    on_route(m.id, np.array([here, home]))
    return True


def _connect_gcs(telemetry: Any, desks: list[Any]) -> None:
    """Wire a mission's operator desk to the GCS link: modes, route checks, parameters."""
    link = telemetry.link
    for d in desks:
        d.on_mode = telemetry.set_mode
        link.validator = d.validate_route
        for uid in d.ctl.tasks:
            for name, value, setter in d.parameters(uid):
                link.add_param(uid, name, value, setter)


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON through a temporary file so a crash never leaves half a summary."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, sort_keys=False)
        fh.write("\n")
    os.replace(tmp, path)
