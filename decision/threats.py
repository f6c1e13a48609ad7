"""Threat descriptions and vectorised threat evaluation along paths (ENU metres).

Frame: local ENU about the scenario origin, ``x`` east, ``y`` north, ``z`` up [m]; the
ground is the plane ``z = 0`` (so ``z`` is height above ground for the radar horizon).

Threat cost model (one scalar *cost density* rho >= 0 [1/1], summed over threats):

* :class:`Radar` -- detection range from the radar equation's R^4 law,
  ``R = R_ref * (rcs / rcs_ref) ** 0.25 * jam_factor``, optionally capped by the 4/3-earth
  radar horizon ``sqrt(2 k Re h_radar) + sqrt(2 k Re h_target)``. Inside the slant range
  ``d < R`` the density is ``weight * (1 - (d / R)**2)`` (largest over the radar, zero at
  the edge of cover, so it is continuous there); outside it is 0.
* :class:`WeaponSite` -- engagement envelope ``r_min <= d_h <= r_max`` (horizontal range)
  and ``z <= alt_max``; inside, ``weight * pk_per_shot * (1 - (d_h / r_max)**2)``.
* :class:`WeatherZone` -- polygon or circle with an altitude band; inside, ``weight``.
* :class:`NoFlyZone` -- polygon prism; *hard*: it contributes no density, routes must not
  enter it (:meth:`ThreatField.segments_hit_no_fly` is an exact geometric test).

Path quantities (paper eqs. 1-2 use ``L`` and ``L_h``): length ``L`` [m]; high-threat length
``L_h`` [m] = length where rho > 0 (inside any radar cover, weapon envelope or bad weather);
exposure = integral of rho along the path [m]. Integrals use the midpoint rule on
sub-segments no longer than ``sample_m``; the planner, the grid reference and
:meth:`ThreatField.evaluate_path` all call the same :meth:`ThreatField.segment_costs`, so
they are compared on the same cost integral.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidInput

EARTH_RADIUS_M = 6_371_000.0
K_REFRACTION = 4.0 / 3.0  # standard-atmosphere effective earth radius factor


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InvalidInput(f"{name} must be 3 finite ENU coordinates [m], got {v!r}")
    return a


def _polygon(poly, name: str) -> np.ndarray:
    p = np.asarray(poly, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3 or not np.all(np.isfinite(p)):
        raise InvalidInput(f"{name} polygon must be (M>=3, 2) finite xy [m], got shape {p.shape}")
    return p


def _positive(x: float, name: str, allow_zero: bool = False) -> float:
    x = float(x)
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise InvalidInput(f"{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {x!r}")
    return x


@dataclass(frozen=True)
class Radar:
    """Search/track radar.

    Parameters
    ----------
    pos_enu_m : (3,) ENU position of the antenna [m].
    detect_range_ref_m : detection range against ``rcs_ref_m2`` with no jamming [m].
    rcs_ref_m2 : reference radar cross-section [m^2].
    weight : peak cost density at the radar [1].
    use_horizon : if True, cap the range at the 4/3-earth radar horizon.
    id : unique name (keys of ``jam_factors``); ``""`` means ``"radar<index>"``.
    """

    pos_enu_m: Sequence[float]
    detect_range_ref_m: float
    rcs_ref_m2: float = 1.0
    weight: float = 1.0
    use_horizon: bool = False
    id: str = ""

    def __post_init__(self) -> None:
        _vec3(self.pos_enu_m, "Radar.pos_enu_m")
        _positive(self.detect_range_ref_m, "Radar.detect_range_ref_m")
        _positive(self.rcs_ref_m2, "Radar.rcs_ref_m2")
        _positive(self.weight, "Radar.weight", allow_zero=True)

    def detection_range_m(self, rcs_m2: float, jam_factor: float = 1.0) -> float:
        """Free-space detection range: ``R_ref (rcs/rcs_ref)^(1/4) jam_factor`` (R^4 law).

        Parameters
        ----------
        rcs_m2 : float
            Aircraft radar cross-section [m^2].
        jam_factor : float
            Range multiplier from jamming [1] (1 = none).

        Returns
        -------
        float
            Detection range [m].
        """
        return float(self.detect_range_ref_m * (rcs_m2 / self.rcs_ref_m2) ** 0.25 * jam_factor)


@dataclass(frozen=True)
class WeaponSite:
    """Surface-to-air weapon site.

    Parameters
    ----------
    pos_enu_m : (3,) ENU position [m].
    r_min_m, r_max_m : horizontal engagement range limits [m].
    alt_max_m : highest target height it can engage [m] (ENU ``z``).
    pk_per_shot : kill probability per shot [0..1].
    weight : density scale [1]; density peaks at ``weight * pk_per_shot``.
    id : name.
    """

    pos_enu_m: Sequence[float]
    r_min_m: float
    r_max_m: float
    alt_max_m: float
    pk_per_shot: float
    weight: float = 1.0
    id: str = ""

    def __post_init__(self) -> None:
        _vec3(self.pos_enu_m, "WeaponSite.pos_enu_m")
        _positive(self.r_min_m, "WeaponSite.r_min_m", allow_zero=True)
        _positive(self.r_max_m, "WeaponSite.r_max_m")
        if self.r_min_m >= self.r_max_m:
            raise InvalidInput(f"WeaponSite r_min_m {self.r_min_m} must be < r_max_m {self.r_max_m}")
        if not (0.0 <= self.pk_per_shot <= 1.0):
            raise InvalidInput(f"WeaponSite.pk_per_shot must be in [0, 1], got {self.pk_per_shot}")
        _positive(self.weight, "WeaponSite.weight", allow_zero=True)


@dataclass(frozen=True)
class NoFlyZone:
    """Hard no-fly prism.

    Parameters
    ----------
    polygon_xy : sequence of (x, y), (M >= 3, 2)
        Polygon in the horizontal plane, ENU [m].
    z_min_m, z_max_m : float
        Altitude band of the prism [m] (default unbounded).
    id : str
        Name.
    """

    polygon_xy: Sequence[Sequence[float]]
    z_min_m: float = -math.inf
    z_max_m: float = math.inf
    id: str = ""

    def __post_init__(self) -> None:
        _polygon(self.polygon_xy, "NoFlyZone")
        if not self.z_min_m < self.z_max_m:
            raise InvalidInput(f"NoFlyZone z_min_m {self.z_min_m} must be < z_max_m {self.z_max_m}")


@dataclass(frozen=True)
class WeatherZone:
    """Bad-weather volume with a uniform cost density inside.

    Parameters
    ----------
    z_min_m, z_max_m : float
        Altitude band [m].
    polygon_xy : sequence of (x, y), optional
        Polygon ENU [m] (exactly one of polygon or circle).
    center_xy : (2,) float, optional
        Circle centre ENU [m].
    radius_m : float, optional
        Circle radius [m].
    weight : float
        Cost density inside [1].
    id : str
        Name.
    """

    z_min_m: float
    z_max_m: float
    polygon_xy: Sequence[Sequence[float]] | None = None
    center_xy: Sequence[float] | None = None
    radius_m: float | None = None
    weight: float = 0.5
    id: str = ""

    def __post_init__(self) -> None:
        if (self.polygon_xy is None) == (self.center_xy is None):
            raise InvalidInput("WeatherZone needs exactly one of polygon_xy or center_xy+radius_m")
        if self.polygon_xy is not None:
            _polygon(self.polygon_xy, "WeatherZone")
        else:
            c = np.asarray(self.center_xy, dtype=float).reshape(-1)
            if c.shape != (2,) or self.radius_m is None:
                raise InvalidInput("WeatherZone circle needs center_xy (2,) and radius_m")
            _positive(self.radius_m, "WeatherZone.radius_m")
        if not self.z_min_m < self.z_max_m:
            raise InvalidInput(f"WeatherZone z_min_m {self.z_min_m} must be < z_max_m {self.z_max_m}")
        _positive(self.weight, "WeatherZone.weight", allow_zero=True)


@dataclass(frozen=True, eq=False)
class PathCost:
    """Threat evaluation of a polyline.

    Parameters
    ----------
    length_m : total length ``L`` [m].
    high_threat_length_m : length inside high-threat areas ``L_h`` (rho > 0) [m].
    exposure : integral of the cost density along the path [m].
    enters_no_fly : True if any leg enters a no-fly zone.
    leg_length_m, leg_high_threat_m, leg_exposure : per-leg values, shape (K-1,).
    """

    length_m: float
    high_threat_length_m: float
    exposure: float
    enters_no_fly: bool
    leg_length_m: np.ndarray
    leg_high_threat_m: np.ndarray
    leg_exposure: np.ndarray


def points_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Point-in-polygon test (even-odd rule).

    Parameters
    ----------
    xy : ndarray, (N, 2)
        Points ENU [m].
    poly : ndarray, (M, 2)
        Polygon vertices ENU [m].

    Returns
    -------
    ndarray of bool, (N,)
        Inside.
    """
    return _pip(xy, _edges(poly))


def _edges(poly: np.ndarray) -> tuple:
    """Polygon edges (x1, y1, x2, y2) and the inverse slope used by the crossing test."""
    x1, y1 = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(y2 != y1, (x2 - x1) / (y2 - y1), 0.0)
    return x1, y1, x2, y2, inv


def _pip(xy: np.ndarray, e: tuple) -> np.ndarray:
    x1, y1, x2, y2, inv = e
    x = xy[:, 0:1]
    y = xy[:, 1:2]
    straddle = (y1 > y) != (y2 > y)
    crossings = straddle & (x < x1 + (y - y1) * inv)
    return (np.count_nonzero(crossings, axis=1) % 2) == 1


def _segments_cross_polygon(a: np.ndarray, b: np.ndarray, e: tuple) -> np.ndarray:
    """True where 2-D segment a->b (S, 2) touches or crosses any polygon edge (conservative)."""
    px, py, qx, qy, _ = e
    ax, ay = a[:, 0:1], a[:, 1:2]
    bx, by = b[:, 0:1], b[:, 1:2]
    ux, uy = bx - ax, by - ay
    o1 = ux * (py - ay) - uy * (px - ax)
    o2 = ux * (qy - ay) - uy * (qx - ax)
    vx, vy = qx - px, qy - py
    o3 = vx * (ay - py) - vy * (ax - px)
    o4 = vx * (by - py) - vy * (bx - px)
    hit = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0)
    # Collinear but disjoint segments also give all-zero orientations: reject by bounding boxes.
    box = (
        (np.minimum(ax, bx) <= np.maximum(px, qx))
        & (np.minimum(px, qx) <= np.maximum(ax, bx))
        & (np.minimum(ay, by) <= np.maximum(py, qy))
        & (np.minimum(py, qy) <= np.maximum(ay, by))
    )
    return np.any(hit & box, axis=1)


# radar-point pairs of a density batch above which the radars are culled per segment (a batch
# of many routes' segments spans the map, so its own box culls almost nothing)
_SPARSE_MIN = 20_000


def _reaching(pos: np.ndarray, r2: np.ndarray, lo: np.ndarray, hi: np.ndarray, dims: int) -> np.ndarray:
    """Indices of the threats at ``pos`` (T, 3) whose reach (squared radius ``r2`` [m^2], over
    the first ``dims`` axes) may touch the box ``[lo, hi]`` [m]; the margin keeps every
    threat whose density term could be nonzero (a dropped one contributes exact zeros)."""
    p = pos[:, :dims]
    q = np.minimum(np.maximum(p, lo[:dims]), hi[:dims]) - p
    return ((q * q).sum(axis=1) <= r2 * (1.0 + 1e-6) + 1.0).nonzero()[0]


def _radar_terms_sparse(
    c: dict,
    n_radars: int,
    pts: np.ndarray,
    act: np.ndarray,
    radar_ranges: np.ndarray,
    seg_info: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray | None:
    """The (N, n_radars) radar cover terms of :meth:`ThreatField.density` (field cache ``c``), computed only where a radar reaches the box of
    the point's segment (``None`` when most pairs do: the dense product is cheaper).

    A pair skipped here has the point beyond the radar's range (the point lies in its
    segment's box, the margin absorbs rounding), so its dense term is an exact zero; the
    others use the dense arithmetic element by element: the same matrix, bit for bit.
    """
    seg, slo, shi = seg_info
    rp = c["r_pos"][act]
    R = radar_ranges[act]
    q = np.minimum(np.maximum(rp[None, :, :], slo[:, None, :]), shi[:, None, :]) - rp[None, :, :]
    reach = (q * q).sum(axis=2) <= (R * R) * (1.0 + 1e-6) + 1.0  # (S, A), conservative
    M = reach[seg]  # (N, A): the pairs worth evaluating
    n_pairs = int(np.count_nonzero(M))
    if 2 * n_pairs > M.size:
        return None
    inv = 1.0 / (R * R)
    # built radar by radar (rows of the transpose: contiguous gathers), copied to the
    # C-ordered (N, n_radars) matrix the dense product uses
    TT = np.zeros((n_radars, pts.shape[0]))
    for k, r in enumerate(act.tolist()):
        rows = M[:, k].nonzero()[0]
        if rows.size == 0:
            continue
        p = pts[rows]
        dx = p[:, 0] - rp[k, 0]
        dy = p[:, 1] - rp[k, 1]
        dz = p[:, 2] - rp[k, 2]
        d2 = (dx * dx + dz * dz) + dy * dy
        TT[r, rows] = np.maximum(1.0 - d2 * inv[k], 0.0)
    T = np.ascontiguousarray(TT.T)
    return T


def _weapon_terms_sparse(
    c: dict,
    n_weapons: int,
    pts: np.ndarray,
    act: np.ndarray,
    seg_info: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray | None:
    """The (N, n_weapons) weapon-envelope terms of :meth:`ThreatField.density`, computed only
    where a site's envelope reaches the box of the point's segment (``None`` when most do).

    A skipped term is a zero (the dense one may be ``-0.0``, outside the envelope): the
    product's row sums then differ at most in the sign of a zero, and ``rho`` (a sum started
    at ``+0.0``) does not change by a bit.
    """
    seg, slo, shi = seg_info
    wp = c["w_pos"][act]
    r2 = c["w_rmax2"][act]
    p = wp[None, :, :2]
    q = np.minimum(np.maximum(p, slo[:, None, :2]), shi[:, None, :2]) - p
    reach = ((q * q).sum(axis=2) <= r2 * (1.0 + 1e-6) + 1.0) & (c["w_alt"][act] >= slo[:, None, 2])
    M = reach[seg]
    if 2 * int(np.count_nonzero(M)) > M.size:
        return None
    TT = np.zeros((n_weapons, pts.shape[0]))
    for k, w in enumerate(act.tolist()):
        rows = M[:, k].nonzero()[0]
        if rows.size == 0:
            continue
        pr = pts[rows]
        dx = pr[:, 0] - wp[k, 0]
        dy = pr[:, 1] - wp[k, 1]
        dh2 = dx * dx + dy * dy
        inside = (dh2 >= c["w_rmin2"][w]) & (dh2 <= c["w_rmax2"][w]) & (pr[:, 2] <= c["w_alt"][w])
        TT[w, rows] = inside * (1.0 - dh2 * c["w_inv_rmax2"][w])
    return np.ascontiguousarray(TT.T)


@dataclass(frozen=True)
class ThreatField:
    """The threat world: radars, weapon sites, no-fly zones, weather zones.

    Parameters
    ----------
    radars, weapons, no_fly, weather : tuples of the threat dataclasses.
    sample_m : longest sub-segment of the midpoint-rule integration [m].

    Notes
    -----
    Immutable; :meth:`with_added` returns a new field (e.g. with a pop-up threat).
    """

    radars: tuple[Radar, ...] = ()
    weapons: tuple[WeaponSite, ...] = ()
    no_fly: tuple[NoFlyZone, ...] = ()
    weather: tuple[WeatherZone, ...] = ()
    sample_m: float = 200.0
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("radars", "weapons", "no_fly", "weather"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        _positive(self.sample_m, "ThreatField.sample_m")
        ids = self.radar_ids
        if len(set(ids)) != len(ids):
            raise InvalidInput(f"radar ids must be unique, got {ids}")
        c = self._cache
        c["r_pos"] = np.array([r.pos_enu_m for r in self.radars], dtype=float).reshape(-1, 3)
        c["r_ref"] = np.array([r.detect_range_ref_m for r in self.radars], dtype=float)
        c["r_rcs"] = np.array([r.rcs_ref_m2 for r in self.radars], dtype=float)
        c["r_w"] = np.array([r.weight for r in self.radars], dtype=float)
        c["r_hor"] = np.array([r.use_horizon for r in self.radars], dtype=bool)
        c["w_pos"] = np.array([w.pos_enu_m for w in self.weapons], dtype=float).reshape(-1, 3)
        c["w_rmin"] = np.array([w.r_min_m for w in self.weapons], dtype=float)
        c["w_rmax"] = np.array([w.r_max_m for w in self.weapons], dtype=float)
        c["w_alt"] = np.array([w.alt_max_m for w in self.weapons], dtype=float)
        c["w_peak"] = np.array([w.weight * w.pk_per_shot for w in self.weapons], dtype=float)
        c["w_rmin2"] = c["w_rmin"] ** 2
        c["w_rmax2"] = c["w_rmax"] ** 2
        c["w_inv_rmax2"] = 1.0 / c["w_rmax2"]
        c["r_any_hor"] = bool(c["r_hor"].any())
        c["nfz"] = [(np.asarray(z.polygon_xy, dtype=float), z.z_min_m, z.z_max_m) for z in self.no_fly]
        c["nfz_edges"] = [_edges(p) for p, _, _ in c["nfz"]]
        c["nfz_box"] = [(p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()) for p, _, _ in c["nfz"]]

    # ----------------------------------------------------------------- construction
    @property
    def radar_ids(self) -> list[str]:
        """Radar names in order (``"radar<i>"`` where a radar has no id)."""
        return [r.id or f"radar{i}" for i, r in enumerate(self.radars)]

    def with_added(
        self,
        radars: Sequence[Radar] = (),
        weapons: Sequence[WeaponSite] = (),
        no_fly: Sequence[NoFlyZone] = (),
        weather: Sequence[WeatherZone] = (),
    ) -> ThreatField:
        """A new field with extra threats appended (pop-up threats).

        Parameters
        ----------
        radars, weapons, no_fly, weather : sequences
            Threats to append (ENU [m]).

        Returns
        -------
        ThreatField
        """
        return ThreatField(
            self.radars + tuple(radars),
            self.weapons + tuple(weapons),
            self.no_fly + tuple(no_fly),
            self.weather + tuple(weather),
            self.sample_m,
        )

    # ----------------------------------------------------------------- radar ranges
    def radar_ranges(self, rcs_m2: float = 1.0, jam_factors: Mapping[str, float] | None = None) -> np.ndarray:
        """Free-space detection range of every radar for ``rcs_m2`` and jamming.

        ``jam_factors`` is the hook for the mission's jamming model (jam-to-signal ratio /
        burn-through).

        Parameters
        ----------
        rcs_m2 : float
            Aircraft radar cross-section [m^2].
        jam_factors : mapping of str -> float, optional
            Radar id -> range multiplier (> 0, 1 = no jamming) [1].

        Returns
        -------
        ndarray, (n_radars,)
            Detection ranges [m].
        """
        rcs_m2 = _positive(rcs_m2, "rcs_m2")
        jam = np.ones(len(self.radars))
        if jam_factors:
            index = {rid: i for i, rid in enumerate(self.radar_ids)}
            for rid, f in jam_factors.items():
                if rid not in index:
                    raise InvalidInput(f"jam_factors names unknown radar {rid!r}; known: {list(index)}")
                if not (math.isfinite(f) and f > 0.0):
                    raise InvalidInput(f"jam factor for {rid!r} must be finite and > 0, got {f!r}")
                jam[index[rid]] = f
        c = self._cache
        return c["r_ref"] * (rcs_m2 / c["r_rcs"]) ** 0.25 * jam

    def _radar_eff_range(self, pts: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """(N, nr) effective range including the optional radar horizon [m]."""
        c = self._cache
        R = np.broadcast_to(ranges, (pts.shape[0], ranges.size))
        if np.any(c["r_hor"]):
            k2 = 2.0 * K_REFRACTION * EARTH_RADIUS_M
            h_t = np.maximum(pts[:, 2:3], 0.0)
            h_r = np.maximum(c["r_pos"][:, 2], 0.0)[None, :]
            horizon = np.sqrt(k2 * h_r) + np.sqrt(k2 * h_t)
            R = np.where(c["r_hor"][None, :], np.minimum(R, horizon), R)
        return R

    # ----------------------------------------------------------------- densities
    def density(
        self,
        points,
        rcs_m2: float = 1.0,
        jam_factors: Mapping[str, float] | None = None,
        *,
        radar_ranges: np.ndarray | None = None,
        _box: tuple[np.ndarray, np.ndarray] | None = None,
        _seg: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Threat cost density rho at ENU points.

        Parameters
        ----------
        points : array_like, (N, 3)
            ENU points [m].
        rcs_m2 : float
            Aircraft radar cross-section [m^2].
        jam_factors : mapping of str -> float, optional
            Radar id -> range multiplier [1].
        radar_ranges : ndarray, optional
            Precomputed :meth:`radar_ranges` [m] (skips recomputing them in hot loops).
        _box : tuple of two (3,) ndarray, optional
            A box ``(lo, hi)`` ENU [m] known to hold every point (internal: given by
            :meth:`segment_costs`); only radars and weapon sites that reach it are evaluated.
        _seg : tuple of (N,) int, (S, 3) and (S, 3) ndarray, optional
            Each point's segment and the segments' boxes ``(lo, hi)`` ENU [m] (internal:
            given by :meth:`segment_costs`); in large batches a radar is evaluated only at the
            points of segments whose box it reaches.

        Returns
        -------
        ndarray, (N,)
            Density [1] (exposure per metre flown).
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if radar_ranges is None:
            radar_ranges = self.radar_ranges(rcs_m2, jam_factors)
        c = self._cache
        rho = np.zeros(pts.shape[0])
        if pts.shape[0] == 0:
            return rho
        if len(self.radars) or len(self.weapons):
            # bounding box of the points (given by segment_costs from the segment ends)
            if _box is None:
                lo = np.array([pts[:, 0].min(), pts[:, 1].min(), pts[:, 2].min()])
                hi = np.array([pts[:, 0].max(), pts[:, 1].max(), pts[:, 2].max()])
            else:
                lo, hi = _box
        if len(self.radars):
            if c["r_any_hor"]:
                diff = pts[:, None, :] - c["r_pos"][None, :, :]
                d2 = np.einsum("ijk,ijk->ij", diff, diff)
                R = self._radar_eff_range(pts, radar_ranges)
                rho += np.maximum(1.0 - d2 / (R * R), 0.0) @ c["r_w"]
            else:
                # only radars whose cover reaches the points' bounding box are evaluated (the
                # planner integrates short batches that see a few of the field's radars); the
                # others' terms are exact zeros, kept in the product so no bit of it changes
                act = _reaching(c["r_pos"], radar_ranges * radar_ranges, lo, hi, 3)
                sparse = None
                if act.size and _seg is not None and pts.shape[0] * act.size >= _SPARSE_MIN:
                    sparse = _radar_terms_sparse(c, len(self.radars), pts, act, radar_ranges, _seg)
                if sparse is not None:
                    T = sparse
                elif act.size:
                    rp = c["r_pos"][act]
                    dx = pts[:, 0:1] - rp[:, 0]
                    dy = pts[:, 1:2] - rp[:, 1]
                    dz = pts[:, 2:3] - rp[:, 2]
                    # summed in the order numpy's einsum over (x, y, z) uses: (x^2 + z^2) + y^2
                    d2 = (dx * dx + dz * dz) + dy * dy
                    R = radar_ranges[act]
                    t = np.maximum(1.0 - d2 * (1.0 / (R * R)), 0.0)
                    if act.size == len(self.radars):
                        T = t
                    else:
                        T = np.zeros((pts.shape[0], len(self.radars)))
                        T[:, act] = t
                if act.size:
                    # the product over every radar, zeros included: BLAS sums in its own order
                    rho += T @ c["r_w"]
        if len(self.weapons):
            act = _reaching(c["w_pos"], c["w_rmax2"], lo, hi, 2)
            act = act[c["w_alt"][act] >= lo[2]]
            W = None
            if act.size and _seg is not None and pts.shape[0] * act.size >= _SPARSE_MIN:
                W = _weapon_terms_sparse(c, len(self.weapons), pts, act, _seg)
            if W is not None:
                rho += W @ c["w_peak"]
            elif act.size:
                wp = c["w_pos"][act]
                dx = pts[:, 0:1] - wp[:, 0]
                dy = pts[:, 1:2] - wp[:, 1]
                dh2 = dx * dx + dy * dy
                inside = (
                    (dh2 >= c["w_rmin2"][act]) & (dh2 <= c["w_rmax2"][act]) & (pts[:, 2:3] <= c["w_alt"][act])
                )
                t = inside * (1.0 - dh2 * c["w_inv_rmax2"][act])
                if act.size == len(self.weapons):
                    T = t
                else:
                    T = np.zeros((pts.shape[0], len(self.weapons)))
                    T[:, act] = t
                rho += T @ c["w_peak"]
        for wz in self.weather:
            band = (pts[:, 2] >= wz.z_min_m) & (pts[:, 2] <= wz.z_max_m)
            if wz.polygon_xy is not None:
                inside = points_in_polygon(pts[:, :2], np.asarray(wz.polygon_xy, dtype=float))
            else:
                cxy = np.asarray(wz.center_xy, dtype=float)
                inside = np.sum((pts[:, :2] - cxy) ** 2, axis=1) <= float(wz.radius_m or 0.0) ** 2
            rho += np.where(band & inside, wz.weight, 0.0)
        return rho

    def detected_by(
        self, points, rcs_m2: float = 1.0, jam_factors: Mapping[str, float] | None = None
    ) -> np.ndarray:
        """Which radars see each point (jammed, horizon-capped cover).

        Parameters
        ----------
        points : array_like, (N, 3)
            ENU points [m].
        rcs_m2 : float
            Aircraft radar cross-section [m^2].
        jam_factors : mapping of str -> float, optional
            Radar id -> range multiplier [1].

        Returns
        -------
        ndarray of bool, (N, n_radars)
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        ranges = self.radar_ranges(rcs_m2, jam_factors)
        d = np.linalg.norm(pts[:, None, :] - self._cache["r_pos"][None, :, :], axis=2)
        return d < self._radar_eff_range(pts, ranges)

    # ----------------------------------------------------------------- no-fly zones
    def points_in_no_fly(self, points) -> np.ndarray:
        """Points inside any no-fly prism.

        Parameters
        ----------
        points : array_like, (N, 3)
            ENU points [m].

        Returns
        -------
        ndarray of bool, (N,)
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(pts.shape[0], dtype=bool)
        for (_poly, z0, z1), e in zip(self._cache["nfz"], self._cache["nfz_edges"]):
            band = (pts[:, 2] >= z0) & (pts[:, 2] <= z1)
            if np.any(band):
                out |= band & _pip(pts[:, :2], e)
        return out

    def segments_hit_no_fly(self, p0, p1) -> np.ndarray:
        """Exact test: segments that enter a no-fly prism.

        The segment is clipped to each prism's altitude band first (z is linear along it),
        then tested in 2-D: an end inside the polygon or a crossing of any edge is a hit.
        Touching an edge counts as a hit (conservative).

        Parameters
        ----------
        p0, p1 : array_like, (S, 3)
            Segment ends, ENU [m].

        Returns
        -------
        ndarray of bool, (S,)
        """
        a = np.asarray(p0, dtype=float).reshape(-1, 3)
        b = np.asarray(p1, dtype=float).reshape(-1, 3)
        if not self.no_fly or a.shape[0] == 0:
            return np.zeros(a.shape[0], dtype=bool)
        return _segments_hit_prisms(
            a, b, self._cache["nfz"], self._cache["nfz_box"], self._cache["nfz_edges"]
        )

    # ----------------------------------------------------------------- integrals
    def segment_costs(
        self,
        p0,
        p1,
        rcs_m2: float = 1.0,
        jam_factors: Mapping[str, float] | None = None,
        *,
        radar_ranges: np.ndarray | None = None,
        check_no_fly: bool = True,
        sample_m: float | None = None,
    ):
        """Length, high-threat length and exposure of straight segments, vectorised.

        Parameters
        ----------
        p0, p1 : (S, 3) segment ends, ENU [m].
        rcs_m2 : aircraft RCS [m^2].
        jam_factors : radar id -> range factor [1].
        radar_ranges : precomputed :meth:`radar_ranges` [m] (hot loops).
        check_no_fly : also run the exact no-fly test (else ``hits_no_fly`` is all False).
        sample_m : integration step override [m] (default ``self.sample_m``).

        Returns
        -------
        length_m (S,), high_threat_m (S,), exposure (S,) [m], hits_no_fly (S,) bool.
        """
        a = np.asarray(p0, dtype=float).reshape(-1, 3)
        b = np.asarray(p1, dtype=float).reshape(-1, 3)
        if radar_ranges is None:
            radar_ranges = self.radar_ranges(rcs_m2, jam_factors)
        return _segment_costs_chunked(self, a, b, radar_ranges, check_no_fly, sample_m or self.sample_m)

    def evaluate_path(
        self, points, rcs_m2: float = 1.0, jam_factors: Mapping[str, float] | None = None
    ) -> PathCost:
        """Evaluate a polyline: ``L``, ``L_h``, exposure, no-fly entry.

        Parameters
        ----------
        points : array_like, (K >= 2, 3)
            Waypoints ENU [m].
        rcs_m2 : float
            Aircraft radar cross-section [m^2].
        jam_factors : mapping of str -> float, optional
            Radar id -> range multiplier [1].

        Returns
        -------
        PathCost
            Lengths [m] and exposure [m], totals and per leg.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            raise InvalidInput(f"path must be (K>=2, 3) finite ENU points [m], got shape {pts.shape}")
        length, high, expo, hits = self.segment_costs(pts[:-1], pts[1:], rcs_m2, jam_factors)
        return PathCost(
            float(length.sum()), float(high.sum()), float(expo.sum()), bool(hits.any()), length, high, expo
        )


#: Integration samples per density batch of :func:`_segment_costs_chunked`. The lockstep planner
#: integrates every live route's segments in one call (millions of samples at 128 UAVs), and the
#: (samples x radars) term matrices of a single batch then took over 1.5 GB.
_CHUNK_SAMPLES = 1 << 17


def _segment_costs_chunked(
    field: ThreatField,
    a: np.ndarray,
    b: np.ndarray,
    radar_ranges: np.ndarray,
    check_no_fly: bool,
    step: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`ThreatField.segment_costs` of segments ``a`` -> ``b`` (S, 3) ENU [m], integrated in
    runs of whole segments of at most :data:`_CHUNK_SAMPLES` samples (one segment may exceed it).

    Each sample's density and each segment's sum are computed alone (the culling only drops
    exact zeros), so the split gives the same numbers bit for bit as one batch, with bounded memory.
    """
    d = b - a
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    length = np.sqrt((dx * dx + dy * dy) + dz * dz)  # np.sum(d * d, axis=1), fewer calls
    n = np.maximum(1, np.ceil(length / step).astype(int))
    S = a.shape[0]
    if S == 0:
        z = np.zeros(0)
        return z, z.copy(), z.copy(), np.zeros(0, dtype=bool)
    csum = np.cumsum(n)
    if S == 1 or int(csum[-1]) <= _CHUNK_SAMPLES:
        return _segment_integrals(field, a, b, d, length, n, radar_ranges, check_no_fly)
    parts, i = [], 0
    while i < S:
        base = int(csum[i - 1]) if i else 0
        j = max(i + 1, int(np.searchsorted(csum, base + _CHUNK_SAMPLES, side="right")))
        parts.append(
            _segment_integrals(field, a[i:j], b[i:j], d[i:j], length[i:j], n[i:j], radar_ranges, check_no_fly)
        )
        i = j
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))  # type: ignore[return-value]


def _segment_integrals(
    field: ThreatField,
    a: np.ndarray,
    b: np.ndarray,
    d: np.ndarray,
    length: np.ndarray,
    n: np.ndarray,
    radar_ranges: np.ndarray,
    check_no_fly: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Length, high-threat length, exposure [m] and no-fly hits of segments ``a`` -> ``b`` (S >= 1)
    with ``d = b - a``, their lengths [m] and ``n`` midpoint-rule samples each."""
    S = a.shape[0]
    n_lo, n_hi = (int(n.min()), int(n.max())) if S else (1, 1)
    if n_lo == n_hi:
        # every segment has the same sample count (a search fan): the same fractions
        # without the per-sample index arithmetic
        seg = np.repeat(np.arange(S), n_lo)
        frac = np.tile((np.arange(n_lo) + 0.5) / n_lo, S)
    else:
        seg = np.repeat(np.arange(S), n)
        # within-segment sample index k -> midpoint fraction (k + 0.5) / n
        starts = np.cumsum(n) - n
        k = np.arange(seg.size) - np.repeat(starts, n)
        frac = (k + 0.5) / n[seg]
    pts = a[seg] + frac[:, None] * d[seg]
    # the samples lie between the segment ends (the culling margin absorbs rounding)
    e0, e1 = np.minimum(a, b), np.maximum(a, b)
    box = (
        np.array([e0[:, 0].min(), e0[:, 1].min(), e0[:, 2].min()]),
        np.array([e1[:, 0].max(), e1[:, 1].max(), e1[:, 2].max()]),
    )
    rho = field.density(pts, radar_ranges=radar_ranges, _box=box, _seg=(seg, e0, e1))
    dl = (length / n)[seg]
    exposure = np.bincount(seg, weights=rho * dl, minlength=S)
    high = np.bincount(seg, weights=(rho > 0.0) * dl, minlength=S)
    hits = field.segments_hit_no_fly(a, b) if check_no_fly else np.zeros(S, dtype=bool)
    return length, high, exposure, hits


def _segments_hit_prisms(a: np.ndarray, b: np.ndarray, zones, boxes, edges) -> np.ndarray:
    """:meth:`ThreatField.segments_hit_no_fly` for segments ``a`` -> ``b`` (S, 3) ENU [m] and
    the no-fly prisms' (polygon, z0, z1), xy boxes and polygon edges."""
    hit = np.zeros(a.shape[0], dtype=bool)
    d = b - a
    lo_xy = np.minimum(a[:, :2], b[:, :2])
    hi_xy = np.maximum(a[:, :2], b[:, :2])
    z_lo = np.minimum(a[:, 2], b[:, 2])
    z_hi = np.maximum(a[:, 2], b[:, 2])
    # zones whose box misses the box of all the segments are skipped before any per-segment test
    gx0, gy0 = float(lo_xy[:, 0].min()), float(lo_xy[:, 1].min())
    gx1, gy1 = float(hi_xy[:, 0].max()), float(hi_xy[:, 1].max())
    gz0, gz1 = float(z_lo.min()), float(z_hi.max())
    for (_poly, z0, z1), (bx0, bx1, by0, by1), e in zip(zones, boxes, edges):
        if gx0 > bx1 or gx1 < bx0 or gy0 > by1 or gy1 < by0 or gz0 > z1 or gz1 < z0:
            continue
        # cheap bounding-box rejection before the exact test
        near = (lo_xy[:, 0] <= bx1) & (hi_xy[:, 0] >= bx0) & (lo_xy[:, 1] <= by1) & (hi_xy[:, 1] >= by0)
        near &= (z_lo <= z1) & (z_hi >= z0)
        if not near.any():
            continue
        if z0 <= gz0 and gz1 <= z1:
            # every segment lies inside the altitude band: the clip below would give
            # t in [0, 1] exactly (rounding is monotone), so skip it
            idx = near.nonzero()[0]
            q0 = a[idx, :2]
            q1 = q0 + d[idx, :2]
            ends_in = _pip(np.concatenate([q0, q1]), e)
            hit[idx] |= ends_in[: idx.size] | ends_in[idx.size :] | _segments_cross_polygon(q0, q1, e)
            continue
        dz = d[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.where(dz != 0.0, (z0 - a[:, 2]) / dz, -np.inf)
            tb = np.where(dz != 0.0, (z1 - a[:, 2]) / dz, np.inf)
        flat_in = (dz == 0.0) & (a[:, 2] >= z0) & (a[:, 2] <= z1)
        lo = np.where(dz == 0.0, 0.0, np.maximum(0.0, np.minimum(ta, tb)))
        hi = np.where(dz == 0.0, 1.0, np.minimum(1.0, np.maximum(ta, tb)))
        ok = near & np.where(dz == 0.0, flat_in, lo <= hi)
        if not np.any(ok):
            continue
        idx = np.nonzero(ok)[0]
        q0 = a[idx, :2] + lo[idx, None] * d[idx, :2]
        q1 = a[idx, :2] + hi[idx, None] * d[idx, :2]
        ends_in = _pip(np.concatenate([q0, q1]), e)
        h = ends_in[: idx.size] | ends_in[idx.size :] | _segments_cross_polygon(q0, q1, e)
        hit[idx] |= h
    return hit
