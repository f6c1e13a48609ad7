"""Gain schedule on dynamic pressure: the ``[schedule]`` table of ``aircraft/<type>/gains.toml``.

``uavsim tune AIRFRAME --envelope`` designs every loop over a grid of flight conditions and
writes one breakpoint table per scheduled gain, indexed on dynamic pressure ``qbar`` [lbf/ft^2]
(issue 18). The same numbers reach both controllers:

* inner loops: ``aircraft/<type>/gain_schedule.xml``, one JSBSim ``<table>`` per gain indexed on
  ``sensors/qbar-psf``, selected by ``ap/gains/schedule = 1`` in ``aircraft/systems/uav_fcs.xml``;
* outer loops: :class:`uavsim.flight.guidance.Autopilot` interpolates the ``[schedule.guidance]``
  arrays at the ISA dynamic pressure of the measured true airspeed and altitude.

Interpolation is linear between breakpoints and clamped at the ends, as JSBSim's 1-D
``<table>`` does, so the two sides agree at every ``qbar`` (tests/test_gain_schedule.py).

The schedule is active when ``[inner] schedule = 1``; without it (or ``schedule = 0``) every
loop flies the constant ``[inner]`` / ``[guidance]`` gains as before.
"""

from __future__ import annotations

import zlib
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

#: Sea-level ISA density [kg/m^3] and the pascal -> lbf/ft^2 factor of the guidance-side qbar.
RHO0_KGPM3 = 1.225
PA_TO_PSF = 0.020885434

#: JSBSim property the inner-loop tables are indexed on (the pitot's dynamic pressure, the same
#: signal ``ap/gain-scale`` uses).
QBAR_PROPERTY = "sensors/qbar-psf"


def qbar_psf(v_tas_mps: float, sigma: float) -> float:
    """Dynamic pressure ``0.5 rho0 sigma V^2`` [lbf/ft^2] from true airspeed [m/s] and ISA density ratio."""
    return 0.5 * RHO0_KGPM3 * sigma * v_tas_mps * v_tas_mps * PA_TO_PSF


@dataclass(frozen=True)
class GainSchedule:
    """Breakpoint tables of the scheduled gains of one airframe.

    Attributes
    ----------
    qbar_psf : tuple of float
        Strictly increasing dynamic-pressure breakpoints [lbf/ft^2].
    inner : dict[str, tuple of float]
        ``[inner]`` gain name (``ap/gains/<name>``) -> value at each breakpoint.
    guidance : dict[str, tuple of float]
        :class:`~uavsim.flight.guidance.GuidanceGains` field -> value at each breakpoint.
    """

    qbar_psf: tuple[float, ...]
    inner: dict[str, tuple[float, ...]]
    guidance: dict[str, tuple[float, ...]]

    def __post_init__(self) -> None:
        q = self.qbar_psf
        if len(q) < 2 or any(not (b > a) for a, b in zip(q, q[1:])):
            raise ValueError(f"schedule breakpoints must be >= 2 and strictly increasing, got {q}")
        for table in (self.inner, self.guidance):
            for name, values in table.items():
                if len(values) != len(q):
                    raise ValueError(
                        f"schedule gain {name!r} has {len(values)} values for {len(q)} breakpoints"
                    )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> GainSchedule:
        """Build from the ``[schedule]`` TOML table (``qbar_psf``, ``inner``, ``guidance``).

        Raises
        ------
        ValueError
            On missing breakpoints or tables of the wrong length.
        """
        try:
            q = tuple(float(x) for x in data["qbar_psf"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"[schedule] needs a qbar_psf array: {exc!r}") from exc
        inner = {str(k): tuple(float(x) for x in v) for k, v in dict(data.get("inner", {})).items()}
        guidance = {str(k): tuple(float(x) for x in v) for k, v in dict(data.get("guidance", {})).items()}
        return cls(q, inner, guidance)

    def segment(self, qbar: float) -> tuple[int, float]:
        """Index ``i`` and weight ``w`` so a gain is ``(1 - w) v[i] + w v[i + 1]`` (clamped ends)."""
        q = self.qbar_psf
        if qbar <= q[0]:
            return 0, 0.0
        if qbar >= q[-1]:
            return len(q) - 2, 1.0
        i = bisect_right(q, qbar) - 1
        return i, (qbar - q[i]) / (q[i + 1] - q[i])

    def lookup(self, qbar: float) -> tuple[dict[str, float], dict[str, float]]:
        """Scheduled ``(inner, guidance)`` gains at dynamic pressure ``qbar`` [lbf/ft^2]."""
        i, w = self.segment(qbar)

        def at(values: tuple[float, ...]) -> float:
            return (1.0 - w) * values[i] + w * values[i + 1]

        return (
            {k: at(v) for k, v in self.inner.items()},
            {k: at(v) for k, v in self.guidance.items()},
        )

    def checksum(self) -> float:
        """CRC-32 of the tables (as a float): ties a gains file to its generated JSBSim tables."""
        text = repr((self.qbar_psf, sorted(self.inner.items()), sorted(self.guidance.items())))
        return float(zlib.crc32(text.encode()))


__all__ = ["GainSchedule", "PA_TO_PSF", "QBAR_PROPERTY", "qbar_psf", "RHO0_KGPM3"]
