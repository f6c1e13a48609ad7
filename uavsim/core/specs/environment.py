"""``[environment]``: mean wind (with optional shear profile), MIL-spec turbulence and 1-cosine gusts.

Directions are meteorological, as in a METAR: ``wind_from_deg`` is the direction the wind
blows FROM, degrees clockwise from true north (a wind from 270 blows towards the east).
This differs on purpose from the paper's heading convention (0 = east, counter-clockwise)
used everywhere else in scenarios. Omitting the section is still air (bit-identical runs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uavsim.core.sections import register

#: Turbulence levels, mapped in :mod:`uavsim.flight.environment` to MIL-F-8785C values.
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")


@dataclass(frozen=True)
class WindProfileSpec:
    """Wind speed versus height above ground (shear); the direction does not change with height."""

    kind: str = field(
        default="uniform",
        metadata={
            "choices": ("uniform", "power", "table"),
            "doc": "uniform: wind_speed_mps at every height; power: (h / reference_height_m) ** exponent; "
            "table: factors at heights_m, linear in between, held beyond the ends",
        },
    )
    reference_height_m: float = field(
        default=10.0,
        metadata={
            "unit": "m",
            "min": 0.0,
            "min_exclusive": True,
            "max": 20000.0,
            "doc": "height above ground where the power law gives wind_speed_mps",
        },
    )
    exponent: float = field(
        default=0.143,
        metadata={"min": 0.0, "max": 1.0, "doc": "power-law exponent (1/7 over open terrain)"},
    )
    heights_m: tuple[float, ...] = field(
        default=(),
        metadata={"unit": "m", "max_items": 64, "doc": "table heights above ground, increasing"},
    )
    factors: tuple[float, ...] = field(
        default=(),
        metadata={"max_items": 64, "doc": "multiples of wind_speed_mps at heights_m (>= 0)"},
    )

    def __post_init__(self) -> None:
        if self.kind == "table":
            h, f = self.heights_m, self.factors
            if len(h) < 2 or len(h) != len(f):
                raise ValueError("heights_m: a table needs >= 2 heights and as many factors")
            if any(b <= a for a, b in zip(h, h[1:])) or h[0] < 0.0:
                raise ValueError("heights_m: must be >= 0 and strictly increasing")
            if any(not (0.0 <= x <= 10.0) for x in f):
                raise ValueError("factors: must be within [0, 10]")


@dataclass(frozen=True)
class GustSpec:
    """One discrete 1-cosine gust: ``v(t) = A/2 (1 - cos(2 pi (t - start) / duration))``."""

    start_s: float = field(metadata={"unit": "s", "min": 0.0, "doc": "sim time the gust begins"})
    duration_s: float = field(
        metadata={"unit": "s", "min": 0.0, "min_exclusive": True, "max": 600.0, "doc": "gust length"}
    )
    amplitude_mps: float = field(
        metadata={"unit": "m/s", "min": 0.0, "max": 40.0, "doc": "peak horizontal gust speed"}
    )
    from_deg: float = field(
        default=0.0,
        metadata={
            "unit": "deg",
            "min": 0.0,
            "max": 360.0,
            "doc": "direction the gust blows FROM, clockwise from true north",
        },
    )
    vertical_mps: float = field(
        default=0.0,
        metadata={"unit": "m/s", "min": -20.0, "max": 20.0, "doc": "peak vertical gust, up positive"},
    )
    center_enu_m: tuple[float, float] | None = field(
        default=None,
        metadata={"unit": "m", "doc": "centre (east, north) of the gust region; omitted = everywhere"},
    )
    radius_m: float = field(
        default=1.0e9,
        metadata={"unit": "m", "min": 0.0, "min_exclusive": True, "doc": "radius of the gust region"},
    )


@register("environment")
@dataclass(frozen=True)
class EnvironmentSpec:
    """The air the aircraft fly in (see the module docstring for the direction convention)."""

    wind_speed_mps: float = field(
        default=0.0,
        metadata={"unit": "m/s", "min": 0.0, "max": 40.0, "doc": "mean horizontal wind speed"},
    )
    wind_from_deg: float = field(
        default=0.0,
        metadata={
            "unit": "deg",
            "min": 0.0,
            "max": 360.0,
            "doc": "meteorological direction the wind blows FROM, clockwise from true north (as in a METAR)",
        },
    )
    wind_profile: WindProfileSpec = field(default_factory=WindProfileSpec)
    turbulence: str = field(
        default="none",
        metadata={
            "choices": TURBULENCE_LEVELS,
            "doc": "MIL-F-8785C / MIL-HDBK-1797 intensity, flown by JSBSim's turbulence model",
        },
    )
    turbulence_model: str = field(
        default="dryden",
        metadata={
            "choices": ("dryden", "tustin", "field"),
            "doc": "dryden / tustin: JSBSim's Milspec filters, one independent stream per aircraft; "
            "field: one frozen Dryden field of the air mass shared by all aircraft (spatially "
            "correlated over the 533 m scale length, drifting with the mean wind), for formations",
        },
    )
    gusts: tuple[GustSpec, ...] = field(
        default=(), metadata={"max_items": 1000, "doc": "discrete 1-cosine gusts"}
    )
