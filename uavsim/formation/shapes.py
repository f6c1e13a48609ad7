"""Formation shapes from a spec, slot assignment with least total motion, leader succession.

A shape spec names the geometry (wedge/V, echelon, line abreast, column, box) and its
spacings; :func:`build_slots` turns it into N slot offsets (eq. 9's D_w right +, D_f
back +, D_h up +) with the leader's slot at the origin. Slots are typed: with
``strike_position = "rear"`` the strike UAVs get the rearmost slots (the EW aircraft
lead and screen them), so assignment is solved per aircraft kind. A kind is an airframe
type (``"ew_uav"``) or a UAV class letter; whether it is a strike UAV comes from the
airframe metadata (:func:`uavsim.core.aircraft.uav_class`), nowhere else.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavsim.core.aircraft import STRIKE_CLASS, uav_class
from uavsim.core.frames import G0_MPS2
from uavsim.formation.geometry import FormationError, Slot, slot_positions

SHAPES = ("wedge", "echelon", "line_abreast", "column", "box")
STRIKE_POSITIONS = ("rear", "any")
#: Slot label of the rear slots reserved for strike UAVs under ``strike_position = "rear"``
#: (the strike class letter; ``"!" + STRIKE_KIND`` = any kind but a strike UAV).
STRIKE_KIND = STRIKE_CLASS


@dataclass(frozen=True)
class ShapeSpec:
    """Geometry of a formation.

    Attributes
    ----------
    shape : str
        One of :data:`SHAPES` (``v`` is accepted as a synonym of ``wedge``).
    lateral_spacing_m : float
        Spacing between neighbouring slots across the heading [m].
    longitudinal_spacing_m : float
        Spacing between neighbouring ranks along the heading [m].
    height_step_m : float
        Height added per rank behind the leader [m] (0: all level).
    side : str
        ``right`` or ``left``: the side an echelon trails to.
    columns : int
        Box width in slots (0: ceil(sqrt(N))).
    strike_position : str
        ``rear``: strike UAVs take the rearmost slots; ``any``: no constraint.
    """

    shape: str = "wedge"
    lateral_spacing_m: float = 60.0
    longitudinal_spacing_m: float = 60.0
    height_step_m: float = 0.0
    side: str = "right"
    columns: int = 0
    strike_position: str = "rear"

    def __post_init__(self) -> None:
        if self.shape == "v":
            object.__setattr__(self, "shape", "wedge")
        if self.shape not in SHAPES:
            raise FormationError(f"unknown formation shape {self.shape!r} (known: {', '.join(SHAPES)}, v)")
        for name in ("lateral_spacing_m", "longitudinal_spacing_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise FormationError(f"ShapeSpec.{name} must be finite and > 0, got {v!r}")
        if not math.isfinite(self.height_step_m):
            raise FormationError(f"ShapeSpec.height_step_m must be finite, got {self.height_step_m!r}")
        if self.side not in ("right", "left"):
            raise FormationError(f"ShapeSpec.side must be 'right' or 'left', got {self.side!r}")
        if self.columns < 0:
            raise FormationError(f"ShapeSpec.columns must be >= 0, got {self.columns}")
        if self.strike_position not in STRIKE_POSITIONS:
            raise FormationError(
                f"ShapeSpec.strike_position must be one of {STRIKE_POSITIONS}, got {self.strike_position!r}"
            )

    @property
    def nominal_spacing_m(self) -> float:
        """The shape's slot spacing [m]: the smaller of the two spacing parameters.

        The separation monitor's default threshold is half of it. (Diagonal neighbours of a
        wedge or echelon sit farther apart, sqrt(2) x for equal spacings.)
        """
        return float(min(self.lateral_spacing_m, self.longitudinal_spacing_m))


def shape_offsets(spec: ShapeSpec, n: int) -> np.ndarray:
    """Slot offsets ``[D_w, D_f, D_h]`` (N, 3) [m] for ``n`` aircraft; row 0 is the leader at 0."""
    if n < 1:
        raise FormationError(f"a formation needs at least 1 aircraft, got {n}")
    sw, sf, dh = spec.lateral_spacing_m, spec.longitudinal_spacing_m, spec.height_step_m
    rows: list[tuple[float, float, int]] = []  # (D_w, D_f, rank)
    if spec.shape == "wedge":
        for i in range(n):
            k = (i + 1) // 2
            sign = 1.0 if i % 2 == 1 else -1.0
            rows.append((sign * k * sw if k else 0.0, k * sf, k))
    elif spec.shape == "echelon":
        sign = 1.0 if spec.side == "right" else -1.0
        rows = [(sign * i * sw, i * sf, i) for i in range(n)]
    elif spec.shape == "line_abreast":
        for i in range(n):
            k = (i + 1) // 2
            sign = 1.0 if i % 2 == 1 else -1.0
            rows.append((sign * k * sw if k else 0.0, 0.0, k))
    elif spec.shape == "column":
        rows = [(0.0, i * sf, i) for i in range(n)]
    else:  # box: a grid, leader at the front row's centre slot
        ncol = spec.columns or int(math.ceil(math.sqrt(n)))
        lead = (0, min((ncol - 1) // 2, n - 1))
        cells = [lead] + [c for c in (divmod(i, ncol) for i in range(n)) if c != lead]
        rows = [((cidx - lead[1]) * sw, r * sf, r) for r, cidx in cells]
    out = np.array([[w, f, k * dh] for w, f, k in rows], dtype=float)
    # A grid's first slot is not always the leader's: shift so slot 0 is the origin.
    return out - out[0]


def typed_slots(spec: ShapeSpec, kinds: Sequence[str]) -> tuple[np.ndarray, list[str | None]]:
    """Slot offsets for a group and the aircraft kind each slot is reserved for.

    Parameters
    ----------
    spec : ShapeSpec
    kinds : sequence of str
        Kind of every member (leader included), e.g. ``["ew_uav", ..., "strike_uav"]``.

    Returns
    -------
    offsets : ndarray (N, 3)
        ``[D_w, D_f, D_h]`` per slot [m]; slot 0 is the leader's.
    slot_kind : list
        ``None`` (any kind) or the kind reserved for that slot.
    """
    n = len(kinds)
    off = shape_offsets(spec, n)
    slot_kind: list[str | None] = [None] * n
    n_strike = sum(1 for k in kinds if _is_strike(k))
    if spec.strike_position == "rear" and 0 < n_strike < n:
        # Rearmost slots (largest D_f, then outermost) go to strike UAVs; every other
        # slot (the leader's included) is barred to them ("!" = any kind but).
        order = sorted(range(1, n), key=lambda i: (-off[i, 1], -abs(off[i, 0]), i))
        rear = set(order[:n_strike])
        slot_kind = [STRIKE_KIND if i in rear else "!" + STRIKE_KIND for i in range(n)]
    return off, slot_kind


def _is_strike(kind: str) -> bool:
    return uav_class(kind) == STRIKE_CLASS


def _matches(slot_kind: str, kind: str) -> bool:
    # The strike label matches every strike airframe type; any other label is a kind.
    return _is_strike(kind) if slot_kind == STRIKE_KIND else kind == slot_kind


def _kind_ok(slot_kind: str | None, kind: str) -> bool:
    if slot_kind is None:
        return True
    if slot_kind.startswith("!"):
        return not _matches(slot_kind[1:], kind)
    return _matches(slot_kind, kind)


def assign_slots(
    positions_enu_m: Mapping[int, np.ndarray],
    kinds: Mapping[int, str],
    slot_world_enu_m: np.ndarray,
    slot_kind: Sequence[str | None],
) -> dict[int, int]:
    """Assign aircraft to slots with least total motion (sum of straight-line distances).

    Parameters
    ----------
    positions_enu_m : mapping id -> ndarray (3,)
        Current positions of the aircraft to place [m].
    kinds : mapping id -> str
        Kind of each aircraft.
    slot_world_enu_m : ndarray (M, 3)
        Slot positions in the world [m] (M >= number of aircraft).
    slot_kind : sequence of length M
        Kind reserved for each slot (see :func:`typed_slots`).

    Returns
    -------
    dict id -> slot index

    Raises
    ------
    FormationError
        If the kinds cannot be placed (more aircraft of a kind than slots that accept it).

    Notes
    -----
    One rectangular assignment problem (scipy's ``linear_sum_assignment``, an exact
    Hungarian-type solver); a slot the aircraft's kind may not take costs a prohibitive
    amount, and an answer that uses one is rejected.
    """
    ids = list(positions_enu_m)
    if not ids:
        return {}
    m = len(slot_world_enu_m)
    if len(ids) > m:
        raise FormationError(f"{len(ids)} aircraft but only {m} slots")
    pos = np.array([positions_enu_m[i] for i in ids], dtype=float)
    cost = np.linalg.norm(pos[:, None, :] - slot_world_enu_m[None, :, :], axis=2)
    allowed = np.array([[_kind_ok(slot_kind[j], kinds[i]) for j in range(m)] for i in ids])
    big = 1e3 * (float(cost.max()) + 1.0) * (len(ids) + 1)
    rows, cols = linear_sum_assignment(np.where(allowed, cost, big))
    if not np.all(allowed[rows, cols]):
        raise FormationError("aircraft kinds cannot be placed in this shape's typed slots")
    return {ids[r]: int(c) for r, c in zip(rows, cols)}


def choose_leader(
    candidates: Sequence[int],
    kinds: Mapping[int, str],
    slot_of: Mapping[int, np.ndarray],
    preferred_kind: str | None,
) -> int:
    """Leader succession: the surviving member nearest the leader's slot.

    Parameters
    ----------
    candidates : sequence of int
        Surviving member ids.
    kinds : mapping id -> str
    slot_of : mapping id -> ndarray (3,)
        Each candidate's current slot offset ``[D_w, D_f, D_h]`` [m].
    preferred_kind : str or None
        Kind of the lost leader; a candidate of that kind wins over the others (an EW
        aircraft replaces an EW leader while any remains).

    Returns
    -------
    int
        The new leader's id (ties: lowest id).
    """
    if not candidates:
        raise FormationError("no surviving member can take the lead")
    pool = [c for c in candidates if kinds[c] == preferred_kind] or list(candidates)
    return min(pool, key=lambda c: (float(np.linalg.norm(slot_of[c])), c))


def span_turn_bank_rad(
    slots: Iterable[Slot], v_mps: float, v_min_mps: float, v_max_mps: float, use: float = 0.8
) -> float:
    """Steepest leader bank [rad] at which every slot can keep its place through a turn.

    A slot ``d_w`` to the side of a leader turning on radius ``R = v^2 / (g tan(bank))``
    flies radius ``R +- d_w``, so at ``v (1 +- d_w / R)``: the outer one faster, the inner
    one slower. The bank is the one at which the widest slot (both sides, a turn may go
    either way) reaches ``use`` of the room the speed band leaves it on the tighter side.

    Parameters
    ----------
    slots : iterable of Slot
        The group's slots (leader at 0).
    v_mps : float
        Formation speed [m/s].
    v_min_mps, v_max_mps : float
        Wingmen's speed band [m/s].
    use : float, optional
        Fraction of the band's room the turn may take (default 0.8: the rest for gusts).

    Returns
    -------
    float
        Bank [rad]; pi/2 when no slot is to the side, 0 when the band leaves no room.
    """
    d = max((abs(s.d_w_m) for s in slots), default=0.0)
    if d <= 0.0:
        return 0.5 * math.pi
    room = use * min(v_max_mps / v_mps - 1.0, 1.0 - v_min_mps / v_mps)
    if room <= 0.0:
        return 0.0
    return math.atan(room * v_mps * v_mps / (G0_MPS2 * d))


def layout(
    spec: ShapeSpec,
    leader: int,
    members: Sequence[int],
    kinds: Mapping[int, str],
    positions_enu_m: Mapping[int, np.ndarray],
    leader_heading_rad: float,
) -> dict[int, Slot]:
    """Slots for a whole group: the leader at the origin, the others by least total motion.

    Parameters
    ----------
    spec : ShapeSpec
    leader : int
        Leader id (gets slot 0).
    members : sequence of int
        All member ids, leader included.
    kinds, positions_enu_m : mappings by id
    leader_heading_rad : float
        Leader heading [rad] (places the slots in the world for the motion cost).

    Returns
    -------
    dict id -> Slot
    """
    if leader not in members:
        raise FormationError(f"leader {leader} is not a member")
    order = [leader] + sorted(m for m in members if m != leader)
    off, slot_kind = typed_slots(spec, [kinds[m] for m in order])
    if not _kind_ok(slot_kind[0], kinds[leader]):
        # Only happens when every survivor but strike UAVs is gone; lift the constraint.
        off, slot_kind = typed_slots(
            ShapeSpec(**{**spec.__dict__, "strike_position": "any"}), [kinds[m] for m in order]
        )
    world = slot_positions(positions_enu_m[leader], leader_heading_rad, off)
    wing = {m: positions_enu_m[m] for m in order[1:]}
    try:
        assign = assign_slots(wing, kinds, world[1:], slot_kind[1:])
    except FormationError:
        off, slot_kind = typed_slots(
            ShapeSpec(**{**spec.__dict__, "strike_position": "any"}), [kinds[m] for m in order]
        )
        world = slot_positions(positions_enu_m[leader], leader_heading_rad, off)
        assign = assign_slots(wing, kinds, world[1:], slot_kind[1:])
    out = {leader: Slot(0.0, 0.0, 0.0)}
    for m, j in assign.items():
        o = off[j + 1]
        out[m] = Slot(float(o[0]), float(o[1]), float(o[2]))
    return out
