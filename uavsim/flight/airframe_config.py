"""An airframe type's gains file ``aircraft/<type>/gains.toml``: metadata, inner-loop and guidance gains.

Plain data, no JSBSim: :class:`~uavsim.flight.airframe.Airframe` writes the inner-loop gains to
its JSBSim instance; the guidance and the tuning tools read the rest.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavsim.core.aircraft import AIRCRAFT_DIR
from uavsim.core.errors import ModelError
from uavsim.flight.schedule import GainSchedule


class AirframeError(ModelError, RuntimeError):
    """An airframe type cannot be found or loaded, or its gains file is invalid."""


@dataclass(frozen=True)
class AirframeMeta:
    """Per-type metadata from the ``[meta]`` table of ``aircraft/<type>/gains.toml``.

    Attributes
    ----------
    type_name : str
        Airframe type, e.g. ``"ew_uav"``.
    uav_class : str
        Mission class, ``"A"`` (electronic warfare) or ``"B"`` (strike).
    stall_speed_eas_mps : float
        1-g wings-level stall speed, equivalent airspeed at maximum gross mass [m/s].
    cruise_speed_mps : float
        Design cruise true airspeed at 2000 m [m/s].
    min_speed_mps, max_speed_mps : float
        Commandable true-airspeed band [m/s].
    max_bank_rad : float
        Bank limit of the guidance loops [rad].
    nz_min_g, nz_max_g : float
        Normal-overload command limits [g].
    cruise_fuel_flow_kg_s : float or None
        Fuel flow in level flight at ``cruise_speed_mps`` and 2000 m [kg/s] (for range
        estimates); None if the file does not state it.
    """

    type_name: str
    uav_class: str
    stall_speed_eas_mps: float
    cruise_speed_mps: float
    min_speed_mps: float
    max_speed_mps: float
    max_bank_rad: float
    nz_min_g: float
    nz_max_g: float
    cruise_fuel_flow_kg_s: float | None = None


@dataclass
class AirframeConfig:
    """Contents of one ``gains.toml``: metadata, inner-loop gains and guidance gains.

    Attributes
    ----------
    meta : AirframeMeta
    inner : dict[str, float]
        Inner-loop gains, written to ``ap/gains/<name>``.
    guidance : dict[str, float]
        Outer-loop gains (see :class:`uavsim.flight.guidance.GuidanceGains`).
    schedule : GainSchedule or None
        The ``[schedule]`` tables (issue 18), whether active or not.
    """

    meta: AirframeMeta
    inner: dict[str, float] = field(default_factory=dict)
    guidance: dict[str, float] = field(default_factory=dict)
    schedule: GainSchedule | None = None

    @property
    def active_schedule(self) -> GainSchedule | None:
        """The gain schedule when ``[inner] schedule = 1`` switches it on, else None."""
        return self.schedule if self.inner.get("schedule", 0.0) > 0.5 else None


def gains_path(type_name: str) -> Path:
    """Path of the gains / metadata file of an airframe type."""
    return AIRCRAFT_DIR / type_name / "gains.toml"


def load_config(type_name: str, gains: dict | Path | str | None = None) -> AirframeConfig:
    """Read an airframe's gains file.

    Parameters
    ----------
    type_name : str
        Airframe type.
    gains : dict, Path, str or None
        ``None`` reads ``aircraft/<type>/gains.toml``; a path reads that file; a dict with
        optional ``inner`` / ``guidance`` / ``meta`` tables overrides entries of the default file.

    Raises
    ------
    AirframeError
        If the file is missing or malformed.
    """
    base_file = gains_path(type_name)
    data = _read_toml(base_file, type_name)
    if isinstance(gains, (str, Path)):
        data = _read_toml(Path(gains), type_name)
    elif isinstance(gains, dict):
        for table in ("meta", "inner", "guidance"):
            if table in gains:
                if not isinstance(gains[table], dict):
                    raise AirframeError(f"{type_name}: gains override [{table}] must be a table")
                data.setdefault(table, {}).update(gains[table])
        unknown = set(gains) - {"meta", "inner", "guidance"}
        if unknown:
            raise AirframeError(f"{type_name}: unknown gains tables {sorted(unknown)}")
    elif gains is not None:
        raise AirframeError(f"{type_name}: gains must be a dict, a path or None, not {type(gains).__name__}")
    try:
        m = data["meta"]
        meta = AirframeMeta(
            type_name=type_name,
            uav_class=str(m["class"]),
            stall_speed_eas_mps=float(m["stall_speed_eas_mps"]),
            cruise_speed_mps=float(m["cruise_speed_mps"]),
            min_speed_mps=float(m["min_speed_mps"]),
            max_speed_mps=float(m["max_speed_mps"]),
            max_bank_rad=float(m["max_bank_rad"]),
            nz_min_g=float(m["nz_min_g"]),
            nz_max_g=float(m["nz_max_g"]),
            cruise_fuel_flow_kg_s=(
                float(m["cruise_fuel_flow_kg_s"]) if "cruise_fuel_flow_kg_s" in m else None
            ),
        )
        inner = {str(k): float(v) for k, v in data.get("inner", {}).items()}
        guidance = {str(k): float(v) for k, v in data.get("guidance", {}).items()}
        schedule = GainSchedule.from_mapping(data["schedule"]) if "schedule" in data else None
    except (KeyError, TypeError, ValueError) as exc:
        raise AirframeError(f"{type_name}: bad gains file {base_file}: {exc!r}") from exc
    if inner.get("schedule", 0.0) > 0.5 and schedule is None:
        raise AirframeError(f"{type_name}: [inner] schedule = 1 but the gains file has no [schedule] table")
    return AirframeConfig(meta=meta, inner=inner, guidance=guidance, schedule=schedule)


def _read_toml(path: Path, type_name: str) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise AirframeError(f"airframe {type_name!r}: gains file {path} not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError(f"airframe {type_name!r}: gains file {path} is not valid TOML: {exc}") from exc


__all__ = ["AirframeConfig", "AirframeError", "AirframeMeta", "gains_path", "load_config"]
