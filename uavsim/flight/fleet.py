"""The fleet loop: N JSBSim airframes stepped in blocks, one guidance period at a time.

Each guidance tick (10-50 Hz) the controllers turn the fleet's states into inner-loop
commands; then every live aircraft is stepped for a whole guidance period (block
stepping: one aircraft runs its ``steps_per_guidance`` JSBSim steps before the next
starts, which keeps each FDM's working set hot in cache).

A physical fault (ground contact, NaN, loss of control) ends that aircraft as
``crashed`` inside :class:`uavsim.flight.airframe.Airframe`; the loop flies the others on.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from uavsim.core.scenario import AircraftSpec, Scenario, ScenarioError
from uavsim.core.state import Commands, UAVState
from uavsim.flight import turbulence_field
from uavsim.flight.airframe import POST_STALL_SPEED_FLOOR_FACTOR, Airframe, TrimError
from uavsim.flight.environment import FIELD_MODEL, WIND_RAMP_S, WindField, turbulence_setting
from uavsim.flight.guidance import AIR_MASS_GAINS, Autopilot, RouteTracker
from uavsim.flight.navigation import FleetNavigation, Navigator
from uavsim.flight.turbulence_field import TurbulenceField

#: Radius of the orbit an aircraft flies at the end of an open route it must hold at [m].
LOITER_RADIUS_M = 600.0

#: Tracking statistics skip the first seconds of a run (capture transients).
TRACKING_SETTLE_S = 30.0

#: Spawn-key tag of the per-aircraft JSBSim seeds (keeps them apart from other streams spawned
#: from the run's SeedSequence; the value of the former turbulence-only stream, so runs with
#: turbulence and no [sensors] keep their noise).
JSBSIM_STREAM_TAG = 0x7EA1A1


def jsbsim_seed(run_seed: int, uav_id: int) -> int:
    """The one ``simulation/randomseed`` of aircraft ``uav_id``'s JSBSim instance.

    Drawn once from the aircraft's own child ``SeedSequence(run_seed, spawn_key=(tag, uav_id))``,
    so that it consumes nothing from the run's Generator and stays the same whichever other
    aircraft exist. JSBSim's generator feeds both the Milspec turbulence
    (``[environment]``) and the inner-loop sensor noise (``[sensors]``); the fleet sets it
    once after the trim, before the first flown step, and nothing else writes it.

    Returns
    -------
    int
        A seed in [0, 2^31).
    """
    ss = np.random.SeedSequence(int(run_seed), spawn_key=(JSBSIM_STREAM_TAG, int(uav_id)))
    return int(ss.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)


@dataclass
class TrackingStats:
    """Running sums for the route-tracking RMS figures, on straight legs only [m, m, m/s].

    The airspeed error is the true airspeed (relative to the air, gusts and turbulence
    included: what a pitot senses and the speed loop flies on) minus the shaped airspeed
    reference; why this metric and what part of it no controller can remove is in
    ``aircraft/README.md``, "Speed hold in moving air".
    """

    n: int = 0
    xt2: float = 0.0
    alt2: float = 0.0
    spd2: float = 0.0

    def add(self, cross_track_m: float, altitude_err_m: float, airspeed_err_mps: float) -> None:
        self.n += 1
        self.xt2 += cross_track_m * cross_track_m
        self.alt2 += altitude_err_m * altitude_err_m
        self.spd2 += airspeed_err_mps * airspeed_err_mps

    def as_dict(self) -> dict[str, float | None]:
        if self.n == 0:
            return {"cross_track_rms_m": None, "altitude_rms_m": None, "airspeed_rms_mps": None, "samples": 0}
        return {
            "cross_track_rms_m": math.sqrt(self.xt2 / self.n),
            "altitude_rms_m": math.sqrt(self.alt2 / self.n),
            "airspeed_rms_mps": math.sqrt(self.spd2 / self.n),
            "samples": self.n,
        }


@dataclass
class Member:
    """One aircraft of the fleet with its autopilot, route tracker and bookkeeping."""

    spec: AircraftSpec
    airframe: Airframe
    autopilot: Autopilot
    tracker: RouteTracker | None
    state: UAVState
    fuel0_kg: float
    distance_m: float = 0.0
    tracking: TrackingStats = field(default_factory=TrackingStats)
    end_reason: str = ""
    end_time_s: float | None = None
    #: Orbit centre ENU [m] once an open route is done (e.g. home after a GCS RTL).
    loiter_at: np.ndarray | None = None

    @property
    def id(self) -> int:
        return self.spec.id

    @property
    def alive(self) -> bool:
        return self.state.status == "ok"


class Controller(Protocol):
    """Anything that turns fleet states into commands for the aircraft it owns.

    These are all the hooks the runner (:mod:`uavsim.runner`) calls; :class:`ControllerBase`
    gives no-op defaults for all but :meth:`commands`.
    """

    #: Set by the runner: call it after the world (threats) changed, to re-log it.
    on_world_change: Callable[[], None]

    def commands(self, t_s: float, states: dict[int, UAVState], dt_s: float) -> dict[int, Commands]:
        """Commands for this tick, keyed by aircraft id (aircraft it does not own are absent)."""
        ...

    def world_update(self, world: dict[str, Any]) -> None:
        """Add what this controller knows (threats, targets, routes, bases) to the telemetry world."""
        ...

    def operator_command(self, t_s: float, kind: str, uid: int, why: str, **params: Any) -> bool:
        """An operator (GCS) command ``kind`` (``"rtl"``, ...) for ``uid`` at sim time ``t_s``:
        act on it and return True, or return False (not yours / not supported)."""
        ...

    def release(self, uid: int) -> None:
        """Stop commanding ``uid`` (it leaves its group; another controller takes it)."""
        ...

    def adopt(self, uid: int) -> bool:
        """Take ``uid`` over along its fleet route (``Member.tracker``); True when this controller does."""
        ...


class ControllerBase(abc.ABC):
    """No-op defaults for the optional :class:`Controller` hooks; :meth:`commands` is each
    controller's own."""

    on_world_change: Callable[[], None] = staticmethod(lambda: None)

    @abc.abstractmethod
    def commands(self, t_s: float, states: dict[int, UAVState], dt_s: float) -> dict[int, Commands]:
        """Commands for the UAVs this controller flies, at sim time ``t_s`` [s]."""

    def world_update(self, world: dict[str, Any]) -> None:
        """Nothing to add."""
        return None  # a default hook: concrete, so subclasses need not override it

    def operator_command(self, t_s: float, kind: str, uid: int, why: str, **params: Any) -> bool:
        """Not handled here (the runner flies an RTL'd UAV home along a straight route)."""
        return False

    def release(self, uid: int) -> None:
        """Nothing to release."""
        return None  # a default hook: concrete, so subclasses need not override it

    def adopt(self, uid: int) -> bool:
        """Does not take UAVs over."""
        return False


class Fleet:
    """All aircraft of a scenario, trimmed at their initial state.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    seed : int, optional
        The run's seed (default: the scenario's); seeds each aircraft's JSBSim generator
        (:func:`jsbsim_seed`: turbulence and inner-loop sensor noise).

    Attributes
    ----------
    wind : WindField or None
        The air mass of the scenario's ``[environment]`` section; None = still air (the
        section is omitted), and then nothing about the wind is touched.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None):
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else int(seed)
        env = scenario.section("environment")
        self.wind: WindField | None = None if env is None else WindField(env)
        #: The one turbulence field of the air mass (``turbulence_model = "field"``), else None.
        self.turbulence: TurbulenceField | None = None
        if env is not None and env.turbulence != "none" and env.turbulence_model == FIELD_MODEL:
            rng = np.random.default_rng(turbulence_field.seed_sequence(self.seed))
            self.turbulence = TurbulenceField(env.turbulence, rng)
        #: True once the wind is steady and written to every aircraft (then step() skips it).
        self._wind_steady = False
        self.dt_s = scenario.dt_s
        self.n_block = scenario.steps_per_guidance
        self.guidance_dt_s = self.n_block * self.dt_s
        self.t_s = 0.0
        self.members: dict[int, Member] = {}
        for spec in scenario.aircraft:
            self.members[spec.id] = self._make_member(spec)
        #: The injected navigation per aircraft (issue 12); an aircraft without one flies on the
        #: truth (the ``ideal`` sensors), see :meth:`estimates`.
        self.navigators: dict[int, Navigator] = {}
        #: Or one navigation for the whole fleet at once (takes precedence when set).
        self.navigation: FleetNavigation | None = None

    def _make_member(self, spec: AircraftSpec) -> Member:
        af = Airframe(spec.type, self.scenario.origin, dt_s=self.dt_s)
        if spec.fuel_fraction < 1.0:
            af.set_fuel_fraction(spec.fuel_fraction)
        models = self.scenario.section("airframe_model")
        if models is not None:
            af.set_models(
                models.actuators == "servo", models.aerodynamics == "post_stall", models.alpha_limiter
            )
        try:
            af.trim(spec.position_enu_m, spec.heading_rad, spec.speed_mps)
        except TrimError as exc:  # an initial state the airframe cannot fly is a scenario mistake
            raise ScenarioError(f"{self.scenario.path.name}: aircraft id {spec.id}: {exc}") from None
        sc = self.scenario
        if self.wind is not None or sc.section("sensors") is not None:  # JSBSim's noise is used
            af.set_random_seed(jsbsim_seed(self.seed, spec.id))
        if self.wind is not None:
            env = self.wind.spec
            turb = turbulence_setting(env.turbulence, env.turbulence_model)
            if turb is not None:
                af.set_turbulence(turb.jsbsim_type, turb.w20_mps, turb.severity)
        ap = Autopilot.for_airframe(af)
        if self.wind is not None:  # moving air: the speed loop's gust couplings (guidance.py)
            ap.gains = replace(ap.gains, **AIR_MASS_GAINS)
        if models is not None and models.aerodynamics == "post_stall":  # floor >= 1.25 x 1-g stall
            g = ap.gains
            if g.min_speed_stall_factor < POST_STALL_SPEED_FLOOR_FACTOR:
                ap.gains = replace(g, min_speed_stall_factor=POST_STALL_SPEED_FLOOR_FACTOR)
        route = self.scenario.route_for(spec)
        tracker = None
        if route is not None:
            tracker = RouteTracker(ap, route.waypoints_enu_m, route.speed_mps, loop=route.loop)
        st = af.state()
        return Member(spec, af, ap, tracker, st, fuel0_kg=st.fuel_kg)

    # ----------------------------------------------------------------------------------

    def states(self) -> dict[int, UAVState]:
        """Latest state of every aircraft (dead ones keep their last state and status)."""
        return {uid: m.state for uid, m in self.members.items()}

    def estimates(self, t_s: float) -> dict[int, UAVState]:
        """What each aircraft believes its state is: the states guidance, formation and mission fly on.

        Call once per guidance tick (navigators are stateful). With no navigator installed this
        is :meth:`states` itself (the same objects: bit-identical to flying on the truth); the
        truth stays in ``Member.state`` for scoring, engagement and logs.
        """
        if self.navigation is not None:
            return self.navigation.estimates(self.states(), t_s)
        navs = self.navigators
        if not navs:
            return self.states()
        out: dict[int, UAVState] = {}
        for uid, m in self.members.items():
            nav = navs.get(uid)
            out[uid] = m.state if nav is None else nav.estimate(m.state, t_s)
        return out

    def alive_ids(self) -> list[int]:
        return [uid for uid, m in self.members.items() if m.alive]

    def any_alive(self) -> bool:
        """True while at least one aircraft flies (stops at the first: a per-tick check)."""
        for m in self.members.values():
            if m.state.status == "ok":
                return True
        return False

    def step(self, commands: dict[int, Commands]) -> list[tuple[int, str]]:
        """Apply ``commands`` and advance every live aircraft by one guidance period.

        Aircraft without a command keep their previous one. Returns the
        ``(id, status)`` pairs of aircraft that stopped flying during this period.
        """
        ended: list[tuple[int, str]] = []
        n = self.n_block
        sqrt = math.sqrt
        wind = self.wind
        if wind is not None and self._wind_steady:
            wind = None  # steady: held by every airframe since the last write
        gusts = None if wind is None or self.turbulence is None else self._field_gusts(wind)
        for uid, m in self.members.items():
            prev = m.state
            if prev.status != "ok":  # not m.alive, without the property call
                continue
            af = m.airframe
            if wind is not None:  # the air mass here, held for this guidance block
                w = wind.wind_enu(self.t_s, prev.pos_enu_m)
                if gusts is not None:
                    g = gusts[uid]
                    w = (w[0] + g[0], w[1] + g[1], w[2] + g[2])
                af.set_wind_enu(*w)
            st = m.state = af.advance(n, commands.get(uid))
            # Plain floats: numpy on two 3-vectors costs more than the whole sum.
            x0, y0, z0 = prev.pos_enu_m.tolist()
            x1, y1, z1 = st.pos_enu_m.tolist()
            dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
            m.distance_m += sqrt(dx * dx + dy * dy + dz * dz)
            if st.status != "ok":
                m.end_reason = m.end_reason or af.crash_reason
                m.end_time_s = st.t_s
                ended.append((uid, st.status))
        if wind is not None and self.turbulence is None and self.t_s >= wind.steady_after_s:
            self._wind_steady = True
        self.t_s += self.guidance_dt_s
        return ended

    def _field_gusts(self, wind: WindField) -> dict[int, tuple[float, float, float]]:
        """The shared turbulence field at every live aircraft now, ENU [m/s], by id.

        Ramped in with the mean wind (:data:`~uavsim.flight.environment.WIND_RAMP_S`): the
        aircraft were trimmed in still air.
        """
        field = self.turbulence
        assert field is not None
        live = [(uid, m.state.pos_enu_m) for uid, m in self.members.items() if m.state.status == "ok"]
        if not live:
            return {}
        pos = np.array([p for _, p in live], dtype=float)
        drift = np.array([wind.mean_wind_enu(float(p[2])) for _, p in live], dtype=float)
        g = field.gust_enu(pos, self.t_s, drift)
        if self.t_s < WIND_RAMP_S:
            g *= max(self.t_s, 0.0) / WIND_RAMP_S
        return {uid: (float(r[0]), float(r[1]), float(r[2])) for (uid, _), r in zip(live, g.tolist())}

    def mark(self, uid: int, status: str, reason: str) -> None:
        """End aircraft ``uid`` for a non-physical reason (shot down, returned home)."""
        m = self.members[uid]
        if m.alive:
            m.state.status = status
            m.airframe.status = status
            m.end_reason = reason
            m.end_time_s = self.t_s


class RouteController(ControllerBase):
    """Flies every aircraft that has a route and no other owner along its route.

    Also accumulates the tracking statistics (cross-track, altitude, airspeed errors on
    straight legs after :data:`TRACKING_SETTLE_S`).
    """

    def __init__(self, fleet: Fleet, exclude: set[int] | None = None):
        self.fleet = fleet
        self.exclude = set(exclude or ())

    def adopt(self, uid: int) -> bool:
        """Fly ``uid`` along its fleet route from now on."""
        self.exclude.discard(uid)
        return True

    def commands(self, t_s: float, states: dict[int, UAVState], dt_s: float) -> dict[int, Commands]:
        out: dict[int, Commands] = {}
        exclude = self.exclude
        settled = t_s >= TRACKING_SETTLE_S
        for uid, m in self.fleet.members.items():
            tr = m.tracker
            if tr is None or uid in exclude or m.state.status != "ok":
                continue
            st = states[uid]
            if m.loiter_at is not None and tr.done:
                c = m.loiter_at
                out[uid] = m.autopilot.track_orbit(
                    st, c, LOITER_RADIUS_M, True, float(c[2]), tr.v_route_mps, dt_s
                )
                continue
            out[uid] = tr.update(st, dt_s)
            if settled and tr.on_straight:
                truth = m.state
                if st is truth:
                    m.tracking.add(
                        tr.cross_track_m, float(st.pos_enu_m[2]) - tr.h_cmd_m, st.airspeed_mps - tr.v_cmd_mps
                    )
                else:  # flown on a navigation estimate (issue 12): score the truth against the leg
                    m.tracking.add(
                        _true_cross_track(tr, truth),
                        float(truth.pos_enu_m[2]) - tr.h_cmd_m,
                        truth.airspeed_mps - tr.v_cmd_mps,
                    )
        return out


def _true_cross_track(tr: RouteTracker, truth: UAVState) -> float:
    """Cross-track error [m] of the true position from the leg the tracker flies (left +)."""
    leg = tr._legs[tr.leg_index]
    x, y = float(truth.pos_enu_m[0]), float(truth.pos_enu_m[1])
    return float(leg.ux * (y - leg.ay) - leg.uy * (x - leg.ax))


def uav_summary(m: Member) -> dict:
    """The per-UAV block of ``summary.json``."""
    st = m.state
    out = {
        "id": m.id,
        "type": m.spec.type,
        "status": st.status,
        "distance_m": round(m.distance_m, 3),
        "fuel_used_kg": round(m.fuel0_kg - st.fuel_kg, 5),
        "fuel_remaining_kg": round(st.fuel_kg, 5),
        "final_position_enu_m": [round(float(v), 3) for v in st.pos_enu_m],
        "tracking": {
            k: (round(v, 6) if isinstance(v, float) else v) for k, v in m.tracking.as_dict().items()
        },
    }
    if m.end_reason:
        out["end_reason"] = m.end_reason
        out["end_time_s"] = None if m.end_time_s is None else round(m.end_time_s, 3)
    return out


def positions(states: dict[int, UAVState]) -> np.ndarray:
    """Stack ENU positions [m] of ``states`` (in dict order) into an (N, 3) array."""
    return np.array([s.pos_enu_m for s in states.values()]) if states else np.zeros((0, 3))
