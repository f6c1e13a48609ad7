"""The MAVLink parameter protocol of the link: one table per UAV, read, list and PARAM_SET.

Every UAV has ``SYSID_THISMAV`` (read-only), ``TELEM_HB_HZ`` / ``TELEM_POS_HZ`` (the link's
heartbeat and stream rates [Hz], one rate for the whole link), ``WP_RADIUS`` (mission
acceptance radius [m]) and whatever the mission adds (:meth:`ParamTable.add`); a parameter
with a setter is writable in flight. Answers are PARAM_VALUE messages, REAL32.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from uavsim.io.mavlink_wire import STREAM_MESSAGES, MavlinkConfigError

#: The link's rates a parameter sets (heartbeat alone; every stream message at once).
_RATE_PARAMS = (("TELEM_HB_HZ", "heartbeat"), ("TELEM_POS_HZ", "global_position_int"))


@dataclass
class Param:
    """One parameter: its value in effect and, if writable, the setter that applies a new one."""

    value: float
    setter: Callable[[float], float] | None = None  # returns the value in effect


class Texts(Protocol):
    """STATUSTEXT out (:meth:`~uavsim.io.mavlink_link.MavlinkLink.status_text`)."""

    def __call__(self, sysid: int | None, text: str, severity: int = ...) -> None: ...


class Radius(Protocol):
    """What owns the mission acceptance radius (:class:`~uavsim.io.mavlink_mission.MissionProtocol`)."""

    accept_radius_m: float


def check_rate(k: str, v: Any, keys: Any) -> None:
    """Raise :class:`MavlinkConfigError` unless ``k`` is one of ``keys`` and ``v`` a rate in 0..1000 Hz."""
    if k not in keys:
        raise MavlinkConfigError(f"unknown MAVLink rate key {k!r}; expected one of {sorted(keys)}")
    if not (isinstance(v, (int, float)) and v >= 0.0 and math.isfinite(v)) or v > 1000.0:
        raise MavlinkConfigError(f"rate {k}={v!r}: must be a finite number in 0..1000 Hz (0 disables)")


class ParamTable:
    """The parameters of every UAV of a link.

    Parameters
    ----------
    sysids : list[int]
        The UAVs.
    rates_hz : dict[str, float]
        The link's message rates [Hz], changed in place by the rate parameters.
    missions : Radius
        Owner of ``accept_radius_m`` [m] (``WP_RADIUS``).
    texts : Texts
        Where refusals are reported (STATUSTEXT).
    rate_keys : collection of str
        Valid rate keys (for :func:`check_rate`).
    """

    def __init__(
        self,
        sysids: list[int],
        rates_hz: dict[str, float],
        missions: Radius,
        texts: Texts,
        rate_keys: Any,
    ) -> None:
        self.rates_hz = rates_hz
        self.missions = missions
        self._texts = texts
        self._rate_keys = rate_keys
        self.params: dict[int, dict[str, Param]] = {}
        for sid in sysids:
            p = {"SYSID_THISMAV": Param(float(sid))}
            for name, key in _RATE_PARAMS:
                p[name] = Param(self.rates_hz[key], self._rate_setter(key))
            p["WP_RADIUS"] = Param(self.missions.accept_radius_m, self._set_wp_radius)
            self.params[sid] = p

    def _rate_setter(self, key: str) -> Callable[[float], float]:
        def setter(v: float) -> float:
            check_rate(key, v, self._rate_keys)
            keys = STREAM_MESSAGES if key == "global_position_int" else (key,)
            for k in keys:
                self.rates_hz[k] = float(v)
            for sid in self.params:  # one rate for the whole link: every UAV shows it
                name = "TELEM_HB_HZ" if key == "heartbeat" else "TELEM_POS_HZ"
                self.params[sid][name].value = float(v)
            return float(v)

        return setter

    def _set_wp_radius(self, v: float) -> float:
        if not (math.isfinite(v) and 10.0 <= v <= 5000.0):
            raise ValueError("WP_RADIUS must be 10..5000 m")
        self.missions.accept_radius_m = float(v)
        for sid in self.params:
            self.params[sid]["WP_RADIUS"].value = float(v)
        return float(v)

    def add(
        self, sysid: int, name: str, value: float, setter: Callable[[float], float] | None = None
    ) -> None:
        """Parameter ``name`` of ``sysid`` (see :meth:`uavsim.io.mavlink_link.MavlinkLink.add_param`).

        Raises
        ------
        MavlinkConfigError
            If ``name`` is longer than MAVLink's 16 characters.
        """
        if len(name) > 16:
            raise MavlinkConfigError(f"parameter name {name!r} longer than 16 characters")
        self.params[int(sysid)][name] = Param(float(value), setter)

    def send_value(self, m: mavlink2.MAVLink, sid: int, name: str, val: float, idx: int) -> None:
        """PARAM_VALUE of ``name`` (index ``idx``) from ``sid`` with encoder ``m``."""
        n = len(self.params[sid])
        m.send(m.param_value_encode(name.encode(), float(val), mavlink2.MAV_PARAM_TYPE_REAL32, n, idx))

    def send_all(self, m: mavlink2.MAVLink, sid: int) -> None:
        """Answer PARAM_REQUEST_LIST: every parameter of ``sid`` in order."""
        for i, (name, p) in enumerate(self.params[sid].items()):
            self.send_value(m, sid, name, p.value, i)

    @staticmethod
    def _pid(pid: str | bytes) -> str:
        if isinstance(pid, bytes):
            pid = pid.decode("utf-8", "replace")
        return pid.rstrip("\x00")

    def read(self, m: mavlink2.MAVLink, sid: int, pid: str | bytes, index: int) -> None:
        """Answer PARAM_REQUEST_READ by index (>= 0) or name; an unknown one gets no answer."""
        names = list(self.params[sid])
        pid = self._pid(pid)
        if index >= 0:
            if index < len(names):
                self.send_value(m, sid, names[index], self.params[sid][names[index]].value, index)
        elif pid in self.params[sid]:
            self.send_value(m, sid, pid, self.params[sid][pid].value, names.index(pid))

    def write(self, m: mavlink2.MAVLink, sid: int, pid: str | bytes, value: float) -> None:
        """Answer PARAM_SET: apply through the setter, always answer the value in effect."""
        name = self._pid(pid)
        p = self.params[sid].get(name)
        if p is None:
            return  # unknown name: no answer, as ArduPilot (the GCS times out and reports it)
        if p.setter is None:
            self._texts(sid, f"{name} is read-only", mavlink2.MAV_SEVERITY_WARNING)
        else:
            try:
                p.value = float(p.setter(float(value)))
            except (ValueError, TypeError, MavlinkConfigError) as exc:
                self._texts(sid, f"{name}={value:g} refused: {exc}", mavlink2.MAV_SEVERITY_WARNING)
        self.read(m, sid, name, -1)


__all__ = ["Param", "ParamTable", "check_rate"]
