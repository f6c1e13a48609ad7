"""Sparse A* (SAS) route planner with re-planning (paper section 2.3).

Frame: ENU [m]; heading is the paper's (0 = east, counter-clockwise, [rad]), measured in
the horizontal plane. A route is a polyline of waypoints; constraints hold on its legs:

* every leg >= ``min_leg_m`` (a re-planned route's first leg may be the remainder of the leg
  being flown; ``Route.partial_first_leg`` says so);
* heading change at every waypoint <= ``max_turn_rad`` (at the start relative to the start
  heading; at the goal relative to the optional approach heading);
* flight-path angle of every leg within ``[-max_dive_rad, max_climb_rad]``;
* every waypoint within ``[z_min_m, z_max_m]`` (legs are straight, so the whole leg is);
* total length <= ``max_route_m`` (fuel);
* no leg enters a no-fly zone (exact geometric test).

Cost of a route: ``w_len * L + w_threat * exposure`` with exposure the integral of the
threat cost density (:mod:`decision.threats`).

Search (SAS): from a node, expand a fan of ``n_headings`` headings within the turn limit
times ``n_climb`` flight-path angles, each a leg of ``leg_m``; nodes in the same
horizontal cell (``cell_m``), vertical cell (finer than one leg's climb) and heading bin are
merged (closed set). The heuristic is the cost-to-go on a coarse 8-connected grid of the
same density field (scipy csgraph Dijkstra from the goal), never below the straight-line
and climb-angle bounds ``w_len * max(d, |dz| / sin(gamma_max))``. Nodes are expanded in
weighted order ``g + 1.3 h`` and the search stops when the best goal connection is within
``optimality_tol`` of the lowest open ``g + h`` (focal-search style). The start and every
node within ``connect_m`` of the goal try a direct feasible leg to it. The route is then
post-optimised: shortcut smoothing (drop waypoints when the direct leg is feasible and
not dearer) and waypoint refinement (move waypoints along 8 directions with shrinking
steps while cost falls and constraints hold).

Re-planning (:func:`replan`): if the new threats leave the rest of the route no worse
(density compared along it with the field the route was planned on) it is kept as is.
Otherwise the route's whole-map grid gets the pop-ups' density only (a local update) and its
goal cost-to-go field is repaired locally, D* Lite / LPA*-style: the field is a backward
search from the goal, so it does not depend on where the aircraft now is, and since pop-ups
only raise costs, only the nodes whose shortest-path tree runs through a node the pop-ups
touched are solved again (:func:`decision.costmap.repair_cost_to_go`; equal to a
full Dijkstra). The old route is kept up to the first waypoint whose cost-to-go rose more
than here (the new optimum has left it before that) and ``replan_margin_legs`` before the
first worsened point; from there legs of ``leg_m`` pursue the repaired field's tree (turn
and climb limits clamped, no-fly zones avoided with the nearest clear heading of the fan)
until a straight leg to an old waypoint past the worsened stretch (or the goal) plus the old
suffix is no dearer than pursuing further; the detour is smoothed and refined (one sweep per
step, a quarter to an eighth of a leg). It is accepted if every constraint holds on the new
field and it costs at most ``1 + replan_accept`` times the repaired cost-to-go; otherwise the
route is planned from scratch on the repaired grid and field (no rebuild). With
``heuristic="euclid"`` a local SAS detour to rejoin points on the old route is searched
instead.
"""

from __future__ import annotations

import bisect
import heapq
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .costmap import CostGrid, Point, grid_key, planning_map, repair_cost_to_go, tree_path
from .errors import GoalInNoFlyZone, InvalidInput, PlanningError, StartInNoFlyZone, Unreachable
from .threats import ThreatField

_TWO_PI = 2.0 * math.pi
#: a re-plan keeps the old route only up to the first waypoint whose cost-to-go the pop-ups
#: raised by more than this fraction (of the cost-to-go from here) above the rise here
_REPLAN_RISE_TOL = 0.005
#: farthest shortcut (in waypoints) a re-plan's detour smoothing tries
_SMOOTH_SPAN = 8
#: routes up to this many waypoints have every shortcut costed in one batch by the smoothing
_SMOOTH_BATCH_MAX = 48
#: a re-plan's pursued detour drops points within this fraction of a leg of the straight
#: line (before smoothing; the refinement moves the kept ones)
_SIMPLIFY_TOL = 0.05


def _wrap(a):
    return (np.asarray(a) + math.pi) % _TWO_PI - math.pi


@dataclass(frozen=True)
class PlatformLimits:
    """Platform limits the route must respect (SI units, radians).

    Parameters
    ----------
    min_leg_m : shortest leg [m].
    max_turn_rad : largest heading change at a waypoint [rad].
    max_climb_rad, max_dive_rad : flight-path angle limits (both >= 0) [rad].
    z_min_m, z_max_m : altitude band (ENU z) [m].
    max_route_m : longest route (fuel) [m].
    """

    min_leg_m: float = 2_000.0
    max_turn_rad: float = math.radians(60.0)
    max_climb_rad: float = math.radians(8.0)
    max_dive_rad: float = math.radians(8.0)
    z_min_m: float = 100.0
    z_max_m: float = 6_000.0
    max_route_m: float = math.inf

    def __post_init__(self) -> None:
        for name in ("min_leg_m", "max_turn_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidInput(f"PlatformLimits.{name} must be finite and > 0, got {v!r}")
        if not 0.0 < self.max_turn_rad <= math.pi:
            raise InvalidInput(f"PlatformLimits.max_turn_rad must be in (0, pi], got {self.max_turn_rad}")
        for name in ("max_climb_rad", "max_dive_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < math.pi / 2):
                raise InvalidInput(f"PlatformLimits.{name} must be in [0, pi/2), got {v!r}")
        if not self.z_min_m <= self.z_max_m:
            raise InvalidInput(f"PlatformLimits z_min_m {self.z_min_m} > z_max_m {self.z_max_m}")
        if not self.max_route_m > 0.0:
            raise InvalidInput(f"PlatformLimits.max_route_m must be > 0, got {self.max_route_m}")


@dataclass(frozen=True)
class PlannerConfig:
    """Search and cost settings.

    Parameters
    ----------
    leg_m : expansion leg length [m] (must be >= ``PlatformLimits.min_leg_m``).
    n_headings : headings in the fan, spread evenly over +-max turn (odd keeps "straight on").
    n_climb : flight-path angles per heading (1 = level only; 3 = dive, level, climb).
    w_len : cost per metre of route [1/m].
    w_threat : cost per unit of exposure (integral of threat density) [1/m].
    rcs_m2 : aircraft radar cross-section seen by the radars [m^2].
    connect_m : goal-connection radius [m]; ``None`` -> ``4 * leg_m``.
    cell_m : closed-set cell size [m]; ``None`` -> ``leg_m / 2``.
    pad_m : padding of the local detour box of a re-plan [m]; ``None`` -> ``replan_pad_legs``.
    map_xy : the map ``(x0, x1, y0, y1)`` [m] routes may use; ``None`` -> the bounding box of
        start, goal and every threat footprint padded by ``map_pad_m`` (:func:`planning_bounds`).
    map_pad_m : padding of the derived map [m]; ``None`` -> ``4 * leg_m``.
    max_grid_nodes : node budget of the whole-map heuristic grid (its spacing widens on huge maps).
    max_expansions : search budget before :class:`Unreachable` is raised.
    smooth, refine : post-optimisation steps (see module notes).
    heuristic : ``"grid"`` -- cost-to-go from a coarse 8-connected grid Dijkstra on the
        same density field (at the start/goal mean altitude, no-fly cells penalised), scaled
        by ``heuristic_scale`` and never below the straight-line bound; focuses the search
        on the right corridor (scale > 1 is weighted A*: faster, not guaranteed optimal; the
        post-optimisation recovers most of the gap). ``"euclid"`` -- ``w_len * distance``
        (admissible, slower).
    heuristic_grid_m : spacing of that grid [m]; ``None`` -> ``leg_m / 2``.
    optimality_tol : the search expands in weighted order (``g + scale h``) but stops only
        when the best goal connection costs at most ``1 + optimality_tol`` times the lowest
        unweighted ``g + h`` still open (a focal-search style bound; exact when ``h`` is a
        lower bound).
    replan_refine : run waypoint refinement on a searched re-plan detour too (the
        ``heuristic="euclid"`` path; shortcut smoothing always runs). The grid re-plan's
        pursued detour is refined whenever ``refine`` is set.
    replan_margin_legs : the repaired stretch starts/ends this many legs before/after the
        part of the old route where the threat got worse.
    replan_pad_legs : padding of the local detour search box, in legs (at least the length
        of the worsened stretch; searched detours only).
    replan_accept : a repaired route is kept only if its cost is at most ``1 + replan_accept``
        times the grid cost-to-go from the current position on the new field (about 2 %
        above the optimum); otherwise plan from scratch (reusing that grid).
    replan_consistency : without the old route's cost-to-go field, a re-plan keeps the old
        route from the current position only up to the last waypoint where (cost flown so
        far on the new field) + (new grid cost-to-go there) is within this fraction of the
        cost-to-go from the current position (with the old field, the rise of the cost-to-go
        is compared instead; module notes).
    extra_expansions : once a goal connection exists, the search stops after this many
        times the expansions spent so far (plus 200) even if the optimality bound is not proven
        (caps the rare case of a heuristic far below the true cost).
    search_sample_m : integration step while searching [m]; ``None`` ->
        ``max(field.sample_m, leg_m / 5)``. Returned routes are always re-evaluated with
        the field's own ``sample_m``.
    """

    leg_m: float = 5_000.0
    n_headings: int = 9
    n_climb: int = 3
    w_len: float = 1.0
    w_threat: float = 5.0
    rcs_m2: float = 1.0
    connect_m: float | None = None
    cell_m: float | None = None
    pad_m: float | None = None
    max_expansions: int = 20_000
    smooth: bool = True
    refine: bool = True
    heuristic: str = "grid"
    heuristic_grid_m: float | None = None
    heuristic_scale: float = 1.3
    optimality_tol: float = 0.02
    search_sample_m: float | None = None
    replan_refine: bool = False
    replan_margin_legs: float = 2.0
    replan_pad_legs: float = 6.0
    replan_accept: float = 0.08
    replan_consistency: float = 0.03
    extra_expansions: float = 1.0
    map_xy: tuple[float, float, float, float] | None = None
    map_pad_m: float | None = None
    max_grid_nodes: int = 250_000

    def __post_init__(self) -> None:
        if not (math.isfinite(self.leg_m) and self.leg_m > 0):
            raise InvalidInput(f"PlannerConfig.leg_m must be > 0, got {self.leg_m!r}")
        if self.n_headings < 1 or self.n_climb < 1:
            raise InvalidInput("PlannerConfig.n_headings and n_climb must be >= 1")
        if self.w_len <= 0 or self.w_threat < 0:
            raise InvalidInput("PlannerConfig needs w_len > 0 and w_threat >= 0")
        if self.max_expansions < 1:
            raise InvalidInput("PlannerConfig.max_expansions must be >= 1")
        if self.heuristic not in ("grid", "euclid"):
            raise InvalidInput(f"PlannerConfig.heuristic must be 'grid' or 'euclid', got {self.heuristic!r}")
        if not 0.0 < self.heuristic_scale <= 1.5:
            raise InvalidInput(
                f"PlannerConfig.heuristic_scale must be in (0, 1.5], got {self.heuristic_scale}"
            )


@dataclass(frozen=True, eq=False)
class Route:
    """A planned route.

    Parameters
    ----------
    waypoints : (K, 3) ENU [m], first = start, last = goal.
    leg_length_m, leg_threat, leg_high_threat_m : (K-1,) per-leg length [m], exposure [m],
        high-threat length ``L_h`` [m].
    length_m, high_threat_length_m, exposure : totals.
    total_cost : ``w_len * length_m + w_threat * exposure``.
    start_heading_rad : heading at the start [rad]; goal_heading_rad : approach heading or None.
    partial_first_leg : first leg is the remainder of a leg being flown (may be < min leg).
    expansions : A* node expansions spent producing it.
    reuse : ``"scratch"`` (fresh plan), ``"kept"`` (old route still valid) or
        ``"repaired"`` (old prefix/suffix kept around a local detour).
    search_cache : opaque planner state (the heuristic grid) that :func:`replan` reuses.
    """

    waypoints: np.ndarray
    leg_length_m: np.ndarray
    leg_threat: np.ndarray
    leg_high_threat_m: np.ndarray
    length_m: float
    high_threat_length_m: float
    exposure: float
    total_cost: float
    start_heading_rad: float
    goal_heading_rad: float | None = None
    partial_first_leg: bool = False
    expansions: int = 0
    reuse: str = "scratch"
    search_cache: object = field(default=None, repr=False, compare=False)

    @property
    def leg_headings_rad(self) -> np.ndarray:
        """Horizontal heading of every leg [rad] (0 = east, CCW)."""
        d = np.diff(self.waypoints, axis=0)
        return np.arctan2(d[:, 1], d[:, 0])


@dataclass
class _Cache:
    """What a route remembers for re-planning: the field it was planned on, the heuristic,
    the whole-map grid (updated locally after pop-ups) and the inputs that grid depends on."""

    field: ThreatField
    heuristic: object
    grid: CostGrid | None = None
    key: tuple | None = None


class PlanCache:
    """Grids and heuristics shared by many :func:`plan_route` calls on one field.

    Planning many pairs to the same targets (allocation) rebuilds the same whole-map grid
    and the same goal cost-to-go; with a cache they are built once. Results are identical
    with and without a cache (the same inputs build the same objects).

    Parameters
    ----------
    max_items : int
        Entries kept per kind (oldest dropped first).
    """

    def __init__(self, max_items: int = 256):
        self.max_items = int(max_items)
        self.grids: dict = {}
        self.heuristics: dict = {}
        self._fields: dict = {}

    def _put(self, d: dict, k, v) -> None:
        if len(d) >= self.max_items:
            d.pop(next(iter(d)))
        d[k] = v

    def grid(self, field: ThreatField, key: tuple, build) -> CostGrid:
        """The grid for ``field`` and ``key``, built with ``build()`` when missing.

        Parameters
        ----------
        field : ThreatField
            Threats (identity is part of the key).
        key : tuple
            :func:`decision.costmap.grid_key` of the grid's inputs.
        build : callable
            Returns a new :class:`decision.costmap.CostGrid`.

        Returns
        -------
        CostGrid
        """
        self._fields[id(field)] = field  # keep it alive so its id is not reused
        k = (id(field), key)
        if k not in self.grids:
            self._put(self.grids, k, build())
        return self.grids[k]

    def heuristic(self, grid: CostGrid, goal: np.ndarray, build):
        """The goal heuristic on ``grid`` for ``goal``, built when missing.

        Parameters
        ----------
        grid : CostGrid
            The whole-map grid.
        goal : ndarray, (3,)
            Goal ENU [m].
        build : callable
            Returns the heuristic.

        Returns
        -------
        object
            The cached heuristic.
        """
        k = (id(grid), tuple(float(v) for v in goal))
        if k not in self.heuristics:
            self._put(self.heuristics, k, (grid, build()))
        return self.heuristics[k][1]


@dataclass
class _Goal:
    pos: np.ndarray
    ctg: float  # cost-to-go after reaching this point
    ctg_len: float  # length-to-go after reaching this point [m]
    psi_out: float | None  # heading the route continues with (None: free)
    index: int  # index into the suffix waypoints (-1 for the final goal)


class _Ctx:
    """Per-call evaluation context: field, RCS, jamming, weights (ranges computed once)."""

    def __init__(
        self,
        field: ThreatField,
        cfg: PlannerConfig,
        limits: PlatformLimits,
        jam_factors: Mapping[str, float] | None,
    ):
        self.field = field
        self.cfg = cfg
        self.lim = limits
        self.ranges = field.radar_ranges(cfg.rcs_m2, jam_factors)
        self.jam = jam_factors
        self.search_sample = cfg.search_sample_m or max(field.sample_m, cfg.leg_m / 5.0)

    def legs(self, a: np.ndarray, b: np.ndarray, exact: bool = False):
        """Cost, length, L_h, exposure, no-fly hit of segments; ``exact`` uses the field's
        own integration step, otherwise the (coarser) search step."""
        length, high, expo, hit = self.field.segment_costs(
            a, b, radar_ranges=self.ranges, sample_m=None if exact else self.search_sample
        )
        cost = self.cfg.w_len * length + self.cfg.w_threat * expo
        return cost, length, high, expo, hit

    def climb_ok(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = b - a
        h = np.hypot(d[..., 0], d[..., 1])
        gam = np.arctan2(d[..., 2], h)
        tol = 1e-9
        return (gam <= self.lim.max_climb_rad + tol) & (gam >= -self.lim.max_dive_rad - tol)


class _GridHeuristic:
    """Cost-to-go on the whole-map coarse grid (:class:`decision.costmap.CostGrid`,
    ``"guide"`` edges, scipy csgraph Dijkstra).

    Several goals with their own cost-to-go (re-planning rejoin points) are handled with a
    virtual source linked to each goal's node by that goal's cost-to-go.
    """

    def __init__(self, grid: CostGrid, goals: Sequence[_Goal], tree: tuple | None = None):
        self.grid = grid
        if tree is None:
            tree = grid.cost_to_go_tree([(g.pos, g.ctg) for g in goals], "guide")
        self.ctg, self.succ = tree
        self.gpos = np.array([g.pos for g in goals])
        self.gctg = np.array([g.ctg for g in goals])
        self.w_len = grid.w_len

    def repaired(self, grid: CostGrid) -> _GridHeuristic:
        """This field on ``grid`` (this one's grid plus pop-ups), repaired locally."""
        ctg, succ, _ = repair_cost_to_go(grid, self.grid, self.ctg, self.succ, "guide")
        out = _GridHeuristic.__new__(_GridHeuristic)
        out.grid, out.ctg, out.succ = grid, ctg, succ
        out.gpos, out.gctg, out.w_len = self.gpos, self.gctg, self.w_len
        return out

    def many(self, Q: np.ndarray) -> np.ndarray:
        """Heuristic at points Q (N, 3): bilinear grid cost-to-go, never below straight line."""
        v = self.grid.interp(self.ctg, Q)
        if self.gpos.shape[0] == 1:  # one goal: the same values without the goal axis
            d = Q - self.gpos[0]
            dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
            return np.maximum(v, self.w_len * np.sqrt((dx * dx + dy * dy) + dz * dz) + self.gctg[0])
        lb = np.min(
            self.w_len * np.linalg.norm(Q[:, None, :] - self.gpos[None, :, :], axis=2) + self.gctg, axis=1
        )
        return np.maximum(v, lb)


def _check_point(p, name: str, limits: PlatformLimits) -> np.ndarray:
    a = np.asarray(p, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InvalidInput(f"{name} must be 3 finite ENU coordinates [m], got {p!r}")
    if not limits.z_min_m - 1e-9 <= a[2] <= limits.z_max_m + 1e-9:
        raise InvalidInput(f"{name} altitude {a[2]:.1f} m outside [{limits.z_min_m}, {limits.z_max_m}] m")
    return a


def _turn_ok(psi_a: float | np.ndarray, psi_b, max_turn: float):
    return np.abs(_wrap(np.asarray(psi_b) - psi_a)) <= max_turn + 1e-9


def _astar_gen(
    ctx: _Ctx,
    start: np.ndarray,
    psi0: float,
    goals: list[_Goal],
    len_budget: float,
    box: tuple[float, float, float, float],
    first_leg_free: bool = False,
    heur=None,
):
    """:func:`_astar` as a costing generator (see :func:`_drive`): each fan is costed by a
    ``(ctx, a, b, LEGS)`` request."""
    cfg, lim = ctx.cfg, ctx.lim
    leg = cfg.leg_m
    cell = cfg.cell_m or leg / 2.0
    connect = cfg.connect_m or 4.0 * leg
    nh = cfg.n_headings
    offsets = np.linspace(-lim.max_turn_rad, lim.max_turn_rad, nh) if nh > 1 else np.zeros(1)
    dpsi = (2 * lim.max_turn_rad / (nh - 1)) if nh > 1 else lim.max_turn_rad
    n_bins = max(4, int(round(_TWO_PI / dpsi)))
    if cfg.n_climb > 1 and (lim.max_climb_rad > 0 or lim.max_dive_rad > 0):
        gammas = np.linspace(-lim.max_dive_rad, lim.max_climb_rad, cfg.n_climb)
    else:
        gammas = np.zeros(1)
    off_2, gam_2 = np.meshgrid(offsets, gammas, indexing="ij")
    off_g, gam_g = off_2.ravel(), gam_2.ravel()
    cos_g, sin_g = np.cos(gam_g), np.sin(gam_g)
    gz_reach = float(np.max(np.abs(sin_g)))  # largest climb of one leg, per metre
    gpos = np.array([g.pos for g in goals])
    gctg = np.array([g.ctg for g in goals])
    gctl = np.array([g.ctg_len for g in goals])
    w_len = cfg.w_len

    def h_euclid(Q):
        return np.min(w_len * np.linalg.norm(Q[:, None, :] - gpos[None, :, :], axis=2) + gctg, axis=1)

    h_base = heur.many if heur is not None else h_euclid
    sin_c, sin_d = math.sin(lim.max_climb_rad), math.sin(lim.max_dive_rad)
    one_goal = len(goals) == 1

    def h_many(Q):
        # a route climbs at most sin(gamma_max) per metre flown: length >= |dz| / sin(gamma)
        dz = gpos[None, :, 2] - Q[:, None, 2]
        if sin_c > 0 and sin_d > 0:  # no inf / nan possible: the same values, fewer calls
            need = np.where(dz > 0, dz / sin_c, -dz / sin_d)
            lb = (w_len * need + gctg)[:, 0] if one_goal else np.min(w_len * need + gctg, axis=1)
            return np.maximum(h_base(Q), lb)
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.where(
                dz > 0,
                dz / sin_c if sin_c > 0 else np.where(dz > 1e-6, np.inf, 0.0),
                -dz / sin_d if sin_d > 0 else np.where(dz < -1e-6, np.inf, 0.0),
            )
        lb = np.min(w_len * np.nan_to_num(need, nan=0.0) + gctg, axis=1)
        return np.maximum(h_base(Q), lb)

    # vertical cell finer than one leg's climb, or climbing and level successors would merge
    gmax = max(lim.max_climb_rad, lim.max_dive_rad)
    cell_z = min(cell, max(25.0, 0.5 * leg * math.sin(gmax))) if gammas.size > 1 else cell

    def key(p, psi):
        return (
            int(math.floor(p[0] / cell)),
            int(math.floor(p[1] / cell)),
            int(math.floor(p[2] / cell_z)),
            int(math.floor((psi % _TWO_PI) / _TWO_PI * n_bins)) % n_bins,
        )

    # node arrays: position, heading, g, length so far, parent
    P = [start]
    PSI = [psi0]
    G = [0.0]
    GL = [0.0]
    PAR = [-1]
    scale = cfg.heuristic_scale if heur is not None else 1.0
    h0 = float(h_many(start[None, :])[0])
    open_heap = [(scale * h0, 0.0, 0)]  # expansion order: weighted f = g + scale * h
    lb_heap = [(h0, 0)]  # unweighted f = g + h, a (near) lower bound
    best_goal = None  # (cost, node, goal index)
    best = {key(start, psi0): 0.0}
    closed = set()
    expansions = 0
    x0, x1, y0, y1 = box
    tol = 1.0 + cfg.optimality_tol
    stop_at = math.inf
    while True:
        while lb_heap and lb_heap[0][1] in closed:
            heapq.heappop(lb_heap)
        if best_goal is not None and (
            not lb_heap or best_goal[0] <= tol * lb_heap[0][0] or expansions >= stop_at
        ):
            return best_goal[1], best_goal[2], P, PAR, expansions
        if not open_heap:
            break
        f, g, n = heapq.heappop(open_heap)
        if n in closed:
            continue
        closed.add(n)
        expansions += 1
        if expansions > cfg.max_expansions:
            if best_goal is not None:
                return best_goal[1], best_goal[2], P, PAR, expansions
            break
        p, psi = P[n], PSI[n]
        # goal connections (direct feasible leg to a goal within reach)
        dg = np.linalg.norm(gpos - p, axis=1)
        cand = np.nonzero((dg <= connect) | (n == 0))[0]
        if cand.size:
            cand = cand[(dg[cand] >= lim.min_leg_m - 1e-6) | ((n == 0) & first_leg_free)]
        if cand.size:
            d = gpos[cand] - p
            psi_leg = np.arctan2(d[:, 1], d[:, 0])
            ok = _turn_ok(psi, psi_leg, lim.max_turn_rad) & ctx.climb_ok(p, gpos[cand])
            ok &= np.array(
                [
                    goals[c].psi_out is None or bool(_turn_ok(psi_leg[k], goals[c].psi_out, lim.max_turn_rad))
                    for k, c in enumerate(cand)
                ]
            )
            ok &= GL[n] + dg[cand] + gctl[cand] <= len_budget + 1e-6
            cand = cand[ok]
        # fan expansion
        hd = psi + off_g
        q = p + np.stack([leg * cos_g * np.cos(hd), leg * cos_g * np.sin(hd), leg * sin_g], axis=1)
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        if not (
            x0 <= px - leg
            and px + leg <= x1
            and y0 <= py - leg
            and py + leg <= y1
            and lim.z_min_m <= pz - leg * gz_reach
            and pz + leg * gz_reach <= lim.z_max_m
        ):
            # near the map edge or the altitude band (otherwise every successor is inside:
            # it is at most one leg away, and rounding is monotone)
            keep = (
                (q[:, 2] >= lim.z_min_m)
                & (q[:, 2] <= lim.z_max_m)
                & (q[:, 0] >= x0)
                & (q[:, 0] <= x1)
                & (q[:, 1] >= y0)
                & (q[:, 1] <= y1)
            )
            q, hd = q[keep], hd[keep]
        nc = cand.size
        if nc + q.shape[0] == 0:
            continue
        ends = np.concatenate([gpos[cand], q]) if nc else q
        cost, length, hit = yield (ctx, np.repeat(p[None, :], ends.shape[0], axis=0), ends, _LEGS)
        for k in range(nc):
            if not hit[k]:
                gg = g + cost[k] + gctg[cand[k]]
                if best_goal is None:
                    stop_at = expansions * (1.0 + cfg.extra_expansions) + 200
                if best_goal is None or gg < best_goal[0]:
                    best_goal = (gg, n, int(cand[k]))
        if q.shape[0] == 0:
            continue
        cost, length, hit = cost[nc:], length[nc:], hit[nc:]
        gl = GL[n] + length
        if one_goal:  # the same values without the goal axis
            dq = q - gpos[0]
            dqx, dqy, dqz = dq[:, 0], dq[:, 1], dq[:, 2]
            dist_lb = np.sqrt((dqx * dqx + dqy * dqy) + dqz * dqz) + gctl[0]
        else:
            dist_lb = np.min(np.linalg.norm(q[:, None, :] - gpos[None, :, :], axis=2) + gctl, axis=1)
        ok = (~hit) & (gl + dist_lb <= len_budget + 1e-6)
        if not np.any(ok):
            continue
        idx = np.nonzero(ok)[0]
        hq = h_many(q[idx])
        # plain floats in the per-successor loop (the same IEEE arithmetic as numpy scalars)
        cost_l, hd_l, gl_l, hq_l, q_l = cost.tolist(), hd.tolist(), gl.tolist(), hq.tolist(), q.tolist()
        for t, k in enumerate(idx.tolist()):
            gk = g + cost_l[k]
            kk = key(q_l[k], hd_l[k])
            if best.get(kk, math.inf) <= gk:
                continue
            best[kk] = gk
            P.append(q[k])
            PSI.append(hd_l[k])
            G.append(gk)
            GL.append(gl_l[k])
            PAR.append(n)
            heapq.heappush(open_heap, (gk + scale * hq_l[t], gk, len(P) - 1))
            heapq.heappush(lb_heap, (gk + hq_l[t], len(P) - 1))
    if expansions > cfg.max_expansions:
        raise Unreachable(
            f"search budget of {cfg.max_expansions} expansions exhausted before any route to the goal"
            " was found (raise PlannerConfig.max_expansions)"
        )
    raise Unreachable(
        f"every sequence of legs was searched ({expansions} expansions): turn limit"
        f" {math.degrees(lim.max_turn_rad):.0f} deg, climb/dive limits, minimum leg {lim.min_leg_m:.0f} m,"
        f" altitude band [{lim.z_min_m:.0f}, {lim.z_max_m:.0f}] m, no-fly zones or max route length"
        f" {len_budget:.0f} m block every path inside the map"
    )


def _astar(
    ctx: _Ctx,
    start: np.ndarray,
    psi0: float,
    goals: list[_Goal],
    len_budget: float,
    box: tuple[float, float, float, float],
    first_leg_free: bool = False,
    heur=None,
):
    """Core SAS search. Returns (waypoints list, goal reached, expansions)."""
    return _drive(_astar_gen(ctx, start, psi0, goals, len_budget, box, first_leg_free, heur))


def _trace(n: int, P, PAR) -> list[np.ndarray]:
    out = []
    while n >= 0:
        out.append(P[n])
        n = PAR[n]
    return out[::-1]


def _feasible_mask(ctx: _Ctx, a: np.ndarray, b: np.ndarray, free_short: np.ndarray | None) -> np.ndarray:
    """Segments a->b (S, 3) that pass the min-leg and climb tests (the ones worth costing)."""
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = ctx.climb_ok(a, b) & (length >= ctx.lim.min_leg_m - 1e-6)
    if free_short is not None:
        ok |= free_short & ctx.climb_ok(a, b)
    return ok


def _feasible_cost(ctx: _Ctx, ok: np.ndarray, length, expo, hit) -> np.ndarray:
    """Costs of all S segments from the integrals of the ``ok`` ones (``inf`` elsewhere)."""
    cost = np.full(ok.shape[0], math.inf)
    if length is not None:
        c = ctx.cfg.w_len * length + ctx.cfg.w_threat * expo
        c[hit] = math.inf
        cost[ok] = c
    return cost


def _segments_feasible(ctx: _Ctx, a: np.ndarray, b: np.ndarray, free_short: np.ndarray | None = None):
    """Min-leg, climb and no-fly feasibility of segments a->b (S, 3); returns ok and costs."""
    ok = _feasible_mask(ctx, a, b, free_short)
    if not np.any(ok):
        return _feasible_cost(ctx, ok, None, None, None)
    length, _, expo, hit = ctx.field.segment_costs(
        a[ok], b[ok], radar_ranges=ctx.ranges, sample_m=ctx.search_sample
    )
    return _feasible_cost(ctx, ok, length, expo, hit)


# the ``free_short`` of a request that asks for the plain leg costs (the search's fans)
_LEGS = object()


def _drive(gen):
    """Run a costing generator (``_astar_gen``, ``_smooth_gen``, ``_refine_gen``,
    ``_post_gen``, ``_plan_route_gen``) alone. A request ``(ctx, a, b, free_short)`` is
    answered by :func:`_segments_feasible`; one with ``free_short`` ``_LEGS`` by the search
    step's ``(cost, length, hits_no_fly)`` of every segment (:meth:`_Ctx.legs`)."""
    res = None
    while True:
        try:
            req = gen.send(res)
        except StopIteration as stop:
            return stop.value
        ctx, a, b, free = req
        if free is _LEGS:
            cost, length, _, _, hit = ctx.legs(a, b)
            res = (cost, length, hit)
        else:
            res = _segments_feasible(ctx, a, b, free)


def _drive_many(gens: list) -> list:
    """Run costing generators in lockstep: the requests of one round that share a field, RCS
    and integration step are integrated in one :meth:`ThreatField.segment_costs` call.

    Segment integrals do not depend on the batch they are computed in (each sample's density
    and each segment's sum are computed alone), so every generator sees the numbers
    :func:`_drive` would give it; only the per-call overhead is shared. Returns each
    generator's value, or the exception it raised.
    """
    out: list = [None] * len(gens)
    res: list = [None] * len(gens)
    live = list(range(len(gens)))
    while live:
        reqs = {}
        for q in live:
            try:
                reqs[q] = gens[q].send(res[q])
            except StopIteration as stop:
                out[q] = stop.value
            except PlanningError as exc:
                out[q] = exc
        live = list(reqs)
        groups: dict[tuple, list] = {}
        for q, (ctx, a, b, free) in reqs.items():
            ok = None if free is _LEGS else _feasible_mask(ctx, a, b, free)
            key = (id(ctx.field), ctx.ranges.tobytes(), ctx.search_sample)
            groups.setdefault(key, []).append((q, ctx, a, b, ok))
        for members in groups.values():
            sel = [
                (q, ctx, a, b, ok) if ok is None else (q, ctx, a[ok], b[ok], ok)
                for q, ctx, a, b, ok in members
            ]
            n_ok = [x[2].shape[0] for x in sel]
            L = X = np.zeros(0)
            H = np.zeros(0, dtype=bool)
            if sum(n_ok):
                ctx0 = sel[0][1]
                L, _, X, H = ctx0.field.segment_costs(
                    np.concatenate([x[2] for x in sel]),
                    np.concatenate([x[3] for x in sel]),
                    radar_ranges=ctx0.ranges,
                    sample_m=ctx0.search_sample,
                )
            o = 0
            for (q, ctx, _, _, ok), k in zip(sel, n_ok):
                if ok is None:  # plain leg costs, as _Ctx.legs computes them
                    c = ctx.cfg.w_len * L[o : o + k] + ctx.cfg.w_threat * X[o : o + k]
                    res[q] = (c, L[o : o + k], H[o : o + k])
                elif k:
                    res[q] = _feasible_cost(ctx, ok, L[o : o + k], X[o : o + k], H[o : o + k])
                else:
                    res[q] = _feasible_cost(ctx, ok, None, None, None)
                o += k
    return out


def _smooth_gen(ctx: _Ctx, W: np.ndarray, psi_in: float, psi_out: float | None, first_free: bool):
    """:func:`_smooth` as a costing generator (see :func:`_drive`).

    Greedy shortcut: from each kept waypoint jump to the farthest one reachable by a
    feasible direct leg that is not dearer than the sub-path it replaces."""
    lim = ctx.lim
    K = W.shape[0]
    if K <= 2:
        return W
    C = None
    if K <= _SMOOTH_BATCH_MAX:
        # every shortcut costed in one integration call (segment costs do not depend on the
        # batch, so the rule below sees the same numbers as costing each waypoint's in turn)
        ia, ja = np.triu_indices(K, 1)
        dw = np.diff(W, axis=0)
        dp = W[ja] - W[ia]
        land = _landing_ok(
            ia, ja, np.arctan2(dp[:, 1], dp[:, 0]), np.arctan2(dw[:, 1], dw[:, 0]), psi_out, lim.max_turn_rad
        )
        ia, ja = ia[land], ja[land]
        c_all = yield (ctx, W[ia], W[ja], (ia == 0) if first_free else None)
        C = np.full((K, K), math.inf)
        C[ia, ja] = c_all
        leg_cost = C[np.arange(K - 1), np.arange(1, K)]
    else:
        leg_cost = yield (ctx, W[:-1], W[1:], np.arange(K - 1) == 0 if first_free else None)
    cum = np.concatenate([[0.0], np.cumsum(leg_cost)])
    kept = [0]
    i = 0
    psi_prev = psi_in
    while i < K - 1:
        js = np.arange(i + 2, K)
        best_j = i + 1
        if js.size:
            a = np.repeat(W[i][None, :], js.size, axis=0)
            b = W[js]
            d = b - a
            psi_ij = np.arctan2(d[:, 1], d[:, 0])
            ok = _turn_ok(psi_prev, psi_ij, lim.max_turn_rad)
            # turn at the landing waypoint onto the next (kept, original) leg
            nxt = np.empty(js.size)
            for k, j in enumerate(js):
                if j < K - 1:
                    dn = W[j + 1] - W[j]
                    nxt[k] = math.atan2(dn[1], dn[0])
                else:
                    nxt[k] = psi_ij[k] if psi_out is None else psi_out
            ok &= _turn_ok(psi_ij, nxt, lim.max_turn_rad)
            if np.any(ok):
                if C is not None:
                    c = C[i, js[ok]]
                else:
                    free = np.full(int(ok.sum()), first_free and i == 0)
                    c = yield (ctx, a[ok], b[ok], free)
                sub = cum[js[ok]] - cum[i]
                good = c <= sub + 1e-9
                if np.any(good):
                    best_j = int(js[ok][np.nonzero(good)[0][-1]])
        kept.append(best_j)
        d = W[best_j] - W[i]
        psi_prev = math.atan2(d[1], d[0])
        i = best_j
    return W[kept]


def _smooth(ctx: _Ctx, W: np.ndarray, psi_in: float, psi_out: float | None, first_free: bool) -> np.ndarray:
    """Greedy shortcut: from each kept waypoint jump to the farthest one reachable by a
    feasible direct leg that is not dearer than the sub-path it replaces."""
    return _drive(_smooth_gen(ctx, W, psi_in, psi_out, first_free))


def _landing_ok(
    ia: np.ndarray,
    ja: np.ndarray,
    psi_ij: np.ndarray,
    leg_psi: np.ndarray,
    psi_out: float | None,
    max_turn: float,
) -> np.ndarray:
    """Shortcuts ``i -> j`` worth costing for the smoothing: every consecutive leg (the
    sub-path costs) and the shortcuts whose turn onto the leg after ``j`` (or the approach
    heading) may be within the limit. The margin keeps any shortcut the exact test could
    accept, so the smoothing chooses as if every shortcut were costed."""
    K = leg_psi.size + 1
    nxt = np.where(ja < K - 1, leg_psi[np.minimum(ja, K - 2)], psi_ij if psi_out is None else psi_out)
    return (ja == ia + 1) | (np.abs(_wrap(nxt - psi_ij)) <= max_turn + 1e-7)


def _simplify(P: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the points Douglas-Peucker keeps of a polyline P (K, 2) at tolerance [m]."""
    # plain floats: the detours are short, numpy's per-call cost dominated (same arithmetic)
    X, Y = P[:, 0].tolist(), P[:, 1].tolist()
    keep = [False] * len(X)
    keep[0] = keep[-1] = True
    stack = [(0, len(X) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        ax, ay = X[i], Y[i]
        dx, dy = X[j] - ax, Y[j] - ay
        n = math.hypot(dx, dy)
        if n > 0:
            dist = [abs((X[m] - ax) * dy - (Y[m] - ay) * dx) / n for m in range(i + 1, j)]
        else:
            dist = np.hypot(np.array(X[i + 1 : j]) - ax, np.array(Y[i + 1 : j]) - ay).tolist()
        k = max(range(len(dist)), key=dist.__getitem__)  # first maximum, as argmax
        if dist[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(np.array(keep))


def _smooth_pairs(
    ctx: _Ctx, W: np.ndarray, psi_in: float, psi_out: float | None, first_free: bool
) -> np.ndarray:
    """:func:`_smooth`'s greedy shortcut with every candidate leg costed in one batch.

    The same rule (from each kept waypoint jump to the farthest one reachable by a feasible
    direct leg no dearer than the sub-path it replaces, turn limits checked at both ends),
    for the short detours of a re-plan: one integration call instead of one per kept
    waypoint.
    """
    lim = ctx.lim
    K = W.shape[0]
    if K <= 2:
        return W
    ia, ja = np.triu_indices(K, 1)
    near = ja - ia <= _SMOOTH_SPAN
    ia, ja = ia[near], ja[near]
    d = W[None, :, :] - W[:, None, :]
    psi_ij = np.arctan2(d[..., 1], d[..., 0])
    leg_psi = np.diff(W, axis=0)
    leg_psi = np.arctan2(leg_psi[:, 1], leg_psi[:, 0])
    land = _landing_ok(ia, ja, psi_ij[ia, ja], leg_psi, psi_out, lim.max_turn_rad)
    ia, ja = ia[land], ja[land]
    c = _segments_feasible(ctx, W[ia], W[ja], free_short=(ia == 0) if first_free else None)
    C = np.full((K, K), math.inf)
    C[ia, ja] = c
    cum = np.concatenate([[0.0], np.cumsum(C[np.arange(K - 1), np.arange(1, K)])])
    # the tests that do not depend on the heading into i, for every (i, j) at once (the same
    # elementwise arithmetic): the turn at j onto the next leg, and no dearer than the sub-path
    jj = np.arange(K)
    nxt = np.where(jj < K - 1, leg_psi[np.minimum(jj, K - 2)], psi_ij if psi_out is None else psi_out)
    with np.errstate(invalid="ignore"):  # inf - inf past an infeasible leg: nan, never <=
        fixed = _turn_ok(psi_ij, nxt, lim.max_turn_rad) & (C <= cum[None, :] - cum[:, None] + 1e-9)
    kept = [0]
    i = 0
    psi_prev = psi_in
    while i < K - 1:
        best_j = i + 1
        if i + 2 < K:
            ok = _turn_ok(psi_prev, psi_ij[i, i + 2 :], lim.max_turn_rad) & fixed[i, i + 2 :]
            if np.any(ok):
                best_j = i + 2 + int(np.nonzero(ok)[0][-1])
        kept.append(best_j)
        psi_prev = float(psi_ij[i, best_j])
        i = best_j
    return W[kept]


_DIRS = np.array([[math.cos(a), math.sin(a), 0.0] for a in np.linspace(0, _TWO_PI, 8, endpoint=False)])


def _turn_violations(W: np.ndarray, psi_in: float, psi_out: float | None, max_turn: float) -> np.ndarray:
    """Bool (K,): heading change at waypoint k exceeds the limit (k=0 vs psi_in, K-1 vs psi_out)."""
    d = np.diff(W, axis=0)
    psi = np.arctan2(d[:, 1], d[:, 0])
    seq = np.concatenate([[psi_in], psi, [psi[-1] if psi_out is None else psi_out]])
    return np.abs(_wrap(np.diff(seq))) > max_turn + 1e-9


def _refine_gen(
    ctx: _Ctx,
    W: np.ndarray,
    psi_in: float,
    psi_out: float | None,
    first_free: bool,
    step0: float,
    step_min: float,
    max_sweeps: int = 2,
):
    """:func:`_refine` as a costing generator (see :func:`_drive`).

    Local descent on interior waypoints (horizontal moves, altitude kept).

    Waypoints of one parity move together (their cost terms are independent given the
    other parity); moves that break a turn limit are reverted until the route is valid.
    """
    lim = ctx.lim
    W = W.copy()
    K = W.shape[0]
    if K <= 2:
        return W
    step = step0
    sweeps = 0
    # a waypoint's option costs depend only on it, its two neighbours and the step: a
    # waypoint whose neighbourhood no move touched since it was last costed at this step is
    # not costed again (the same numbers: segment costs do not depend on the batch)
    memo: dict[tuple[float, int, bytes], np.ndarray] = {}
    while step >= step_min:
        moved_any = False
        for parity in (1, 2):
            ks = np.arange(parity, K - 1, 2)
            if ks.size == 0:
                continue
            m = ks.size
            cand = W[ks][:, None, :] + step * _DIRS[None, :, :]  # (m, 8, 3)
            cand = np.concatenate([W[ks][:, None, :], cand], axis=1)  # option 0 = stay
            if max_sweeps > 1:
                keys = [(step, k, W[k - 1 : k + 2].tobytes()) for k in ks.tolist()]
                todo = [q for q, key in enumerate(keys) if key not in memo]
            else:  # one sweep per step: no waypoint is costed twice at a step
                keys, todo = [], list(range(m))
            if todo:
                kt, ct, mt = (ks, cand, m) if not keys else (ks[todo], cand[todo], len(todo))
                a0 = np.repeat(W[kt - 1][:, None, :], 9, axis=1)
                b1 = np.repeat(W[kt + 1][:, None, :], 9, axis=1)
                free_in = np.repeat(((kt - 1 == 0) & first_free)[:, None], 9, axis=1)
                A = np.concatenate([a0.reshape(-1, 3), ct.reshape(-1, 3)])
                B = np.concatenate([ct.reshape(-1, 3), b1.reshape(-1, 3)])
                free = np.concatenate([free_in.ravel(), np.zeros(mt * 9, dtype=bool)])
                c = yield (ctx, A, B, free)
                tt = (c[: mt * 9] + c[mt * 9 :]).reshape(mt, 9)
                # local turn at the moved point itself
                din = ct - a0
                dout = b1 - ct
                tturn = np.abs(
                    _wrap(np.arctan2(dout[..., 1], dout[..., 0]) - np.arctan2(din[..., 1], din[..., 0]))
                )
                tt = np.where(tturn <= lim.max_turn_rad + 1e-9, tt, np.inf)
                tt[:, 0] = np.minimum(tt[:, 0], (c[: mt * 9] + c[mt * 9 :]).reshape(mt, 9)[:, 0])
                for q, row in zip(todo, tt) if keys else ():
                    memo[keys[q]] = row
            tot = np.array([memo[key] for key in keys]) if keys else tt
            best = np.argmin(tot, axis=1)
            gain = tot[np.arange(m), 0] - tot[np.arange(m), best]
            move = (best > 0) & (gain > 1e-9)
            if not np.any(move):
                continue
            trial = W.copy()
            trial[ks[move]] = cand[np.nonzero(move)[0], best[move]]
            moved = set(ks[move].tolist())
            while moved:
                bad = np.nonzero(_turn_violations(trial, psi_in, psi_out, lim.max_turn_rad))[0]
                culprits = {k for b in bad for k in (b - 1, b, b + 1) if k in moved}
                if not culprits:
                    break
                for k in culprits:
                    trial[k] = W[k]
                    moved.discard(k)
            if moved:
                W = trial
                moved_any = True
        sweeps += 1
        if not moved_any or sweeps >= max_sweeps:
            step /= 2.0
            sweeps = 0
    return W


def _refine_once(
    ctx: _Ctx,
    W: np.ndarray,
    psi_in: float,
    psi_out: float | None,
    first_free: bool,
    step0: float,
    step_min: float,
) -> np.ndarray:
    """:func:`_refine` with one sweep per step (a re-plan's detour): the same requests to
    :func:`_segments_feasible` and the same moves, with fewer array operations around them
    (the detours are short: the per-operation cost dominates)."""
    max_turn = ctx.lim.max_turn_rad
    W = W.copy()
    K = W.shape[0]
    if K <= 2:
        return W
    step = step0
    while step >= step_min:
        for parity in (1, 2):
            ks = np.arange(parity, K - 1, 2)
            m = ks.size
            if m == 0:
                continue
            Wk = W[ks]
            cand = np.empty((m, 9, 3))
            cand[:, 0] = Wk  # option 0 = stay
            cand[:, 1:] = Wk[:, None, :] + step * _DIRS[None, :, :]
            ct = cand.reshape(-1, 3)
            a0 = np.repeat(W[ks - 1], 9, axis=0)
            b1 = np.repeat(W[ks + 1], 9, axis=0)
            # only a leg from the first waypoint may be short (an all-False mask changes nothing)
            free = None
            if first_free and parity == 1:
                free = np.zeros(2 * m * 9, dtype=bool)
                free[:9] = True
            c = _segments_feasible(ctx, np.concatenate([a0, ct]), np.concatenate([ct, b1]), free)
            n9 = m * 9
            both = c[:n9] + c[n9:]
            din = ct - a0
            dout = b1 - ct
            # local turn at the moved point itself; staying is always allowed
            turn = np.abs(_wrap(np.arctan2(dout[:, 1], dout[:, 0]) - np.arctan2(din[:, 1], din[:, 0])))
            tt = np.where(turn <= max_turn + 1e-9, both, np.inf).reshape(m, 9)
            tt[:, 0] = both[::9]
            best = np.argmin(tt, axis=1)
            move = (best > 0) & (tt[:, 0] - tt[np.arange(m), best] > 1e-9)
            if not np.any(move):
                continue
            qs = np.nonzero(move)[0]
            trial = W.copy()
            trial[ks[qs]] = cand[qs, best[qs]]
            moved = set(ks[move].tolist())
            while moved:
                bad = np.nonzero(_turn_violations(trial, psi_in, psi_out, max_turn))[0]
                culprits = {k for b in bad for k in (b - 1, b, b + 1) if k in moved}
                if not culprits:
                    break
                for k in culprits:
                    trial[k] = W[k]
                    moved.discard(k)
            if moved:
                W = trial
        step /= 2.0
    return W


def _refine(
    ctx: _Ctx,
    W: np.ndarray,
    psi_in: float,
    psi_out: float | None,
    first_free: bool,
    step0: float,
    step_min: float,
    max_sweeps: int = 2,
) -> np.ndarray:
    """Local descent on interior waypoints (horizontal moves, altitude kept); see
    :func:`_refine_gen`."""
    return _drive(_refine_gen(ctx, W, psi_in, psi_out, first_free, step0, step_min, max_sweeps))


def _make_route(
    ctx: _Ctx,
    W: np.ndarray,
    psi0: float,
    psi_goal: float | None,
    *,
    partial: bool,
    expansions: int,
    reuse: str,
    cache=None,
) -> Route:
    return _make_route_hits(
        ctx, W, psi0, psi_goal, partial=partial, expansions=expansions, reuse=reuse, cache=cache
    )[0]


def _make_route_hits(
    ctx: _Ctx,
    W: np.ndarray,
    psi0: float,
    psi_goal: float | None,
    *,
    partial: bool,
    expansions: int,
    reuse: str,
    cache=None,
) -> tuple[Route, np.ndarray]:
    """:func:`_make_route` and the no-fly hits of its legs (the exact evaluation tests them)."""
    cost, length, high, expo, hit = ctx.legs(W[:-1], W[1:], exact=True)
    L = float(length.sum())
    X = float(expo.sum())
    route = Route(
        W.copy(),
        length,
        expo,
        high,
        L,
        float(high.sum()),
        X,
        float(ctx.cfg.w_len * L + ctx.cfg.w_threat * X),
        float(psi0),
        None if psi_goal is None else float(psi_goal),
        partial,
        expansions,
        reuse,
        cache,
    )
    return route, hit


def _box(start, goal, cfg: PlannerConfig, extra: Sequence[np.ndarray] = ()):
    pts = np.array([start, goal, *extra])
    dist = float(np.linalg.norm(goal[:2] - start[:2]))
    pad = cfg.pad_m if cfg.pad_m is not None else max(0.3 * dist, 4.0 * cfg.leg_m)
    return (pts[:, 0].min() - pad, pts[:, 0].max() + pad, pts[:, 1].min() - pad, pts[:, 1].max() + pad)


def _validate_common(field: ThreatField, limits: PlatformLimits, cfg: PlannerConfig) -> None:
    if not isinstance(field, ThreatField):
        raise InvalidInput(f"field must be a ThreatField, got {type(field).__name__}")
    if cfg.leg_m < limits.min_leg_m:
        raise InvalidInput(f"PlannerConfig.leg_m {cfg.leg_m} m is below the minimum leg {limits.min_leg_m} m")


def _post_gen(ctx: _Ctx, W: np.ndarray, psi0: float, psi_goal: float | None, first_free: bool):
    cfg = ctx.cfg
    if cfg.smooth:
        W = yield from _smooth_gen(ctx, W, psi0, psi_goal, first_free)
    if cfg.refine:
        W = yield from _refine_gen(ctx, W, psi0, psi_goal, first_free, cfg.leg_m / 4.0, cfg.leg_m / 32.0)
        if cfg.smooth:
            W = yield from _smooth_gen(ctx, W, psi0, psi_goal, first_free)
    return W


def _post(ctx: _Ctx, W: np.ndarray, psi0: float, psi_goal: float | None, first_free: bool) -> np.ndarray:
    return _drive(_post_gen(ctx, W, psi0, psi_goal, first_free))


def plan_route(
    field: ThreatField,
    start_pos: Point,
    start_heading_rad: float,
    goal_pos: Point,
    limits: PlatformLimits = PlatformLimits(),
    config: PlannerConfig = PlannerConfig(),
    *,
    goal_heading_rad: float | None = None,
    jam_factors: Mapping[str, float] | None = None,
    cache: PlanCache | None = None,
) -> Route:
    """Plan a threat-avoiding route with sparse A* over the whole map.

    Parameters
    ----------
    field : ThreatField
        Threats (ENU [m]).
    start_pos, goal_pos : (3,) float
        Start and goal ENU [m]; both inside the altitude band.
    start_heading_rad : float
        Current heading [rad], 0 = east, CCW.
    limits : PlatformLimits
        Platform limits (legs [m], turn and climb [rad], band [m], max route [m]).
    config : PlannerConfig
        Search and cost settings (the map: ``map_xy`` / ``map_pad_m``).
    goal_heading_rad : float, optional
        Approach heading at the goal [rad].
    jam_factors : mapping of str -> float, optional
        Radar id -> detection-range factor (jamming hook) [1].
    cache : PlanCache, optional
        Grids and heuristics shared by calls on the same field (same result, less work).

    Returns
    -------
    Route
        The route; its cost is within a few % of the whole-map optimum.

    Raises
    ------
    InvalidInput, StartInNoFlyZone, GoalInNoFlyZone
        Bad input.
    Unreachable
        No route exists inside the map; the message says why (no-fly zones close every way,
        or the platform limits / search budget).
    """
    return _plan_route(
        field,
        start_pos,
        start_heading_rad,
        goal_pos,
        limits,
        config,
        goal_heading_rad=goal_heading_rad,
        jam_factors=jam_factors,
        cache=cache,
    )


def _plan_route_gen(
    field: ThreatField,
    start_pos: Point,
    start_heading_rad: float,
    goal_pos: Point,
    limits: PlatformLimits,
    config: PlannerConfig,
    *,
    goal_heading_rad: float | None = None,
    jam_factors: Mapping[str, float] | None = None,
    cache: PlanCache | None = None,
    _heuristic=None,
    _grid: tuple[CostGrid, tuple] | None = None,
):
    _validate_common(field, limits, config)
    s = _check_point(start_pos, "start_pos", limits)
    g = _check_point(goal_pos, "goal_pos", limits)
    if not math.isfinite(start_heading_rad):
        raise InvalidInput(f"start_heading_rad must be finite, got {start_heading_rad!r}")
    if field.points_in_no_fly(s[None, :])[0]:
        raise StartInNoFlyZone(f"start {s.tolist()} lies inside a no-fly zone")
    if field.points_in_no_fly(g[None, :])[0]:
        raise GoalInNoFlyZone(f"goal {g.tolist()} lies inside a no-fly zone")
    if np.linalg.norm(g - s) > limits.max_route_m:
        raise Unreachable(
            f"goal is {np.linalg.norm(g - s):.0f} m away, beyond max_route_m {limits.max_route_m:.0f} m"
        )
    ctx = _Ctx(field, config, limits, jam_factors)
    goals = [_Goal(g, 0.0, 0.0, goal_heading_rad, -1)]
    z = 0.5 * (s[2] + g[2])
    if _grid is not None:
        grid, gkey = _grid
    else:
        grid, gkey = _map_grid(ctx, planning_bounds(field, [s, g], config), z, cache)
    heur = _heuristic
    if heur is None and config.heuristic == "grid":
        if cache is not None:
            heur = cache.heuristic(grid, g, lambda: _GridHeuristic(grid, goals))
        else:
            heur = _GridHeuristic(grid, goals)
    box = grid.bounds
    try:
        n, gi, P, PAR, exp = yield from _astar_gen(
            ctx, s, float(start_heading_rad), goals, limits.max_route_m, box, heur=heur
        )
    except Unreachable as exc:
        raise Unreachable(_why_unreachable(grid, s, g, str(exc))) from None
    W = np.array(_trace(n, P, PAR) + [g])
    W = yield from _post_gen(ctx, W, float(start_heading_rad), goal_heading_rad, False)
    route = _make_route(
        ctx,
        W,
        start_heading_rad,
        goal_heading_rad,
        partial=False,
        expansions=exp,
        reuse="scratch",
        cache=_Cache(field, heur, grid, gkey),
    )
    if route.length_m > limits.max_route_m + 1e-6:
        raise Unreachable(
            f"best route is {route.length_m:.0f} m, beyond max_route_m {limits.max_route_m:.0f} m"
        )
    return route


def _plan_route(*args, **kw) -> Route:
    """:func:`plan_route`'s work (internal keywords ``_heuristic``, ``_grid``)."""
    return _drive(_plan_route_gen(*args, **kw))


#: Searches run in lockstep at most at once by :func:`_plan_routes` (bounds its memory).
LOCKSTEP_WAVE = 256


def _plan_routes(calls: Sequence[tuple[tuple, dict]]) -> list:
    """Several :func:`plan_route` calls ``(args, kwargs)`` with their smoothing and refinement
    run in lockstep (:func:`_drive_many`): the same routes, fewer integration calls.

    Returns
    -------
    list of Route or PlanningError
        Each call's route, or the planning error it raised (other errors propagate).
    """
    out: list = []
    # in waves: every live search holds its whole node set, and 3500 of them at once (the
    # jammer allocation of raid_224) took gigabytes; a wave of a few hundred still shares
    # the integration calls well
    for i in range(0, len(calls), LOCKSTEP_WAVE):
        out += _drive_many([_plan_route_gen(*a, **kw) for a, kw in calls[i : i + LOCKSTEP_WAVE]])
    return out


def planning_bounds(
    field: ThreatField, points: Sequence[Point], config: PlannerConfig
) -> tuple[float, float, float, float]:
    """The map the planner searches for a route between ``points``.

    Parameters
    ----------
    field : ThreatField
        Threats (their footprints lie inside the map).
    points : sequence of (3,) ENU [m]
        Start and goal (or every UAV and target of an allocation).
    config : PlannerConfig
        ``map_xy`` (explicit map), ``map_pad_m`` (padding, default 4 legs), ``rcs_m2``.

    Returns
    -------
    tuple of 4 float
        ``(x0, x1, y0, y1)`` ENU [m].
    """
    pad = config.map_pad_m if config.map_pad_m is not None else 4.0 * config.leg_m
    return planning_map(field, points, pad, config.rcs_m2, config.map_xy)


def _map_grid(ctx: _Ctx, bounds, z: float, cache: PlanCache | None) -> tuple[CostGrid, tuple]:
    cfg = ctx.cfg
    spacing = cfg.heuristic_grid_m or cfg.leg_m / 2.0
    key = grid_key(bounds, spacing, z, cfg.rcs_m2, ctx.jam, cfg.w_len, cfg.w_threat)

    def build() -> CostGrid:
        return CostGrid.build(
            ctx.field, bounds, spacing, z, ctx.ranges, cfg.w_len, cfg.w_threat, cfg.max_grid_nodes
        )

    return (cache.grid(ctx.field, key, build) if cache is not None else build()), key


def _why_unreachable(grid: CostGrid, s: np.ndarray, g: np.ndarray, search_msg: str) -> str:
    x0, x1, y0, y1 = grid.bounds
    where = (
        f"inside the map x [{x0 / 1e3:.1f}, {x1 / 1e3:.1f}] km, y [{y0 / 1e3:.1f}, {y1 / 1e3:.1f}] km"
        f" at {grid.z_m:.0f} m"
    )
    hard = grid.cost_to_go([(g, 0.0)], "hard")
    if not np.isfinite(hard.ravel()[grid.node(s)]):
        return (
            f"no route from {np.round(s).tolist()} to {np.round(g).tolist()}: no-fly zones close every way"
            f" {where} (grid check at {grid.spacing_m:.0f} m); {search_msg}"
        )
    return f"no route from {np.round(s).tolist()} to {np.round(g).tolist()} {where}: {search_msg}"


def _added_threats(old: ThreatField, new: ThreatField) -> ThreatField | None:
    """The threats ``new`` adds to ``old`` if ``new`` is ``old`` plus appended threats, else None."""
    parts = []
    for name in ("radars", "weapons", "no_fly", "weather"):
        a, b = getattr(old, name), getattr(new, name)
        if len(b) < len(a):
            return None
        try:
            if any(x is not y and x != y for x, y in zip(a, b)):
                return None
        except ValueError:  # array-valued fields compare elementwise: treat as changed
            return None
        parts.append(b[len(a) :])
    if old.sample_m != new.sample_m:
        return None
    rad = tuple(r if r.id else replace(r, id=f"radar{len(old.radars) + i}") for i, r in enumerate(parts[0]))
    return ThreatField(rad, parts[1], (), parts[3], new.sample_m)


def replan(
    previous: Route,
    field: ThreatField,
    position: Point,
    heading_rad: float,
    limits: PlatformLimits = PlatformLimits(),
    config: PlannerConfig = PlannerConfig(),
    *,
    jam_factors: Mapping[str, float] | None = None,
    flown_m: float = 0.0,
    previous_field: ThreatField | None = None,
    affected_tol: float = 1e-6,
) -> Route:
    """Re-plan from the current state with an updated threat field, reusing the old route.

    Parameters
    ----------
    previous : the route being flown (its goal and approach heading are kept).
    field : the updated threats.
    position : current ENU position [m] (assumed near the old route's current leg).
    heading_rad : current heading [rad].
    limits : platform limits (as for :func:`plan_route`; ``max_route_m`` is the whole route's).
    config : search and cost settings (the ``replan_*`` keys steer the repair).
    jam_factors : radar id -> detection-range factor [1].
    flown_m : length already flown since ``previous`` was planned [m], counted against
        ``limits.max_route_m``.
    previous_field : the field ``previous`` was planned on; by default the one remembered in
        ``previous.search_cache``. Where the new field's density exceeds the old one along
        the route marks the part to repair; without an old field, whole legs whose exposure
        rose are repaired.
    affected_tol : relative exposure increase marking a leg as affected (no old field).

    Returns
    -------
    Route
        With ``reuse`` = ``"kept"``, ``"repaired"`` or ``"scratch"``; constraints re-checked
        on the new field.

    Notes
    -----
    The old route's whole-map cost grid is updated with the pop-ups' density only (a local
    update, no rebuild) and its goal cost-to-go field repaired where the pop-ups change it
    (LPA*-style); the old route is kept from here while it stays consistent with the
    repaired field, a detour pursuing the field's tree rejoins it (or reaches the goal) and
    is accepted within ``replan_accept`` of the field's cost-to-go when every constraint
    holds, else the route is planned afresh on the repaired grid (module notes).
    """
    _validate_common(field, limits, config)
    p = _check_point(position, "position", limits)
    if not math.isfinite(heading_rad):
        raise InvalidInput(f"heading_rad must be finite, got {heading_rad!r}")
    W_old = np.asarray(previous.waypoints, dtype=float)
    goal = W_old[-1]
    in_nfz = field.points_in_no_fly(np.stack([p, goal]))  # both ends in one test
    if in_nfz[0]:
        raise StartInNoFlyZone(f"current position {p.tolist()} lies inside a no-fly zone")
    if in_nfz[1]:
        raise GoalInNoFlyZone(f"goal {goal.tolist()} lies inside a (new) no-fly zone")
    budget = limits.max_route_m - flown_m
    ctx = _Ctx(field, config, limits, jam_factors)
    psi_goal = previous.goal_heading_rad

    # locate the leg being flown: nearest leg by point-to-segment distance
    a, b = W_old[:-1], W_old[1:]
    d = b - a
    t = np.clip(np.sum((p - a) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-12), 0.0, 1.0)
    m = int(np.argmin(np.linalg.norm(a + t[:, None] * d - p, axis=1)))
    skip = 1
    if np.linalg.norm(W_old[m + 1] - p) < 1e-6 and m + 2 < W_old.shape[0]:
        skip = 2  # exactly at a waypoint: the next leg is the one to fly
    rem = np.vstack([p[None, :], W_old[m + skip :]])
    oc = previous.search_cache if isinstance(previous.search_cache, _Cache) else None
    # the leg costs steer the repair only (the result is re-evaluated exactly); they are
    # compared with the old route's exact exposures only when no old field is known
    exact = previous_field is None and oc is None
    cost: np.ndarray | None = None
    if exact:
        cost, length, high, expo, hit = ctx.legs(rem[:-1], rem[1:], exact=True)
    else:
        # the old legs' costs on the new field are needed only by a repair, and by the grid
        # repair only past its rejoin points: it integrates them with its rejoin tests (one
        # integration call less; the same numbers, segment costs do not depend on the batch).
        # Here only the lengths (segment_costs' arithmetic) and the no-fly hits.
        dr = rem[1:] - rem[:-1]
        dx, dy, dz = dr[:, 0], dr[:, 1], dr[:, 2]
        length = np.sqrt((dx * dx + dy * dy) + dz * dz)
        hit = field.segments_hit_no_fly(rem[:-1], rem[1:])
    d0 = rem[1] - rem[0]
    heading_ok = bool(_turn_ok(heading_rad, math.atan2(d0[1], d0[0]), limits.max_turn_rad))
    partial = bool(length[0] < limits.min_leg_m - 1e-6)
    cum = np.concatenate([[0.0], np.cumsum(length)])

    # where along the remaining route did the threat get worse? compare densities of the
    # old and new fields at the integration samples (or whole legs without an old field)
    old_field = previous_field
    if old_field is None and oc is not None:
        old_field = oc.field
    extra = _added_threats(old_field, field) if old_field is not None else None
    grids: dict = {}

    def cheap_grid() -> tuple[CostGrid, tuple] | None:
        """The old route's whole-map grid updated with the pop-ups only (a local update)."""
        if "cheap" in grids:
            return grids["cheap"]
        out = None
        if (
            oc is not None
            and oc.grid is not None
            and oc.key is not None
            and extra is not None
            and old_field is not None
        ):
            old_ids = set(old_field.radar_ids)
            jam_old = tuple(sorted((k, v) for k, v in (jam_factors or {}).items() if k in old_ids))
            if oc.key[3:] == (config.rcs_m2, jam_old, config.w_len, config.w_threat):
                jam_x = {k: v for k, v in (jam_factors or {}).items() if k in extra.radar_ids}
                new_nfz = field.no_fly[len(old_field.no_fly) :]
                # the pop-ups with their no-fly zones (``extra`` itself when there are none)
                add = (
                    ThreatField(extra.radars, extra.weapons, new_nfz, extra.weather, field.sample_m)
                    if new_nfz
                    else extra
                )
                out = (oc.grid.with_added(add, add.radar_ranges(config.rcs_m2, jam_x)), oc.key)
        grids["cheap"] = out
        return out

    def new_grid() -> tuple[CostGrid, tuple]:
        got = cheap_grid()
        if got is None:
            if "full" not in grids:
                grids["full"] = _map_grid(ctx, planning_bounds(field, [p, goal], config), float(p[2]), None)
            got = grids["full"]
        return got

    if old_field is not None:
        ds = field.sample_m
        n_s = np.maximum(1, np.ceil(length / ds).astype(int))
        leg_of = np.repeat(np.arange(length.size), n_s)
        k = np.arange(leg_of.size) - np.repeat(np.cumsum(n_s) - n_s, n_s)
        frac = (k + 0.5) / n_s[leg_of]
        pts = rem[leg_of] + frac[:, None] * (rem[leg_of + 1] - rem[leg_of])
        arc = cum[leg_of] + frac * length[leg_of]
        if extra is not None:
            # the new field is the old one plus pop-ups: only their density can be new
            worse = (
                extra.density(
                    pts, config.rcs_m2, {k: v for k, v in (jam_factors or {}).items() if k in extra.radar_ids}
                )
                > 1e-9
            )
        else:
            old_ranges = old_field.radar_ranges(config.rcs_m2, jam_factors)
            worse = (
                field.density(pts, radar_ranges=ctx.ranges)
                > old_field.density(pts, radar_ranges=old_ranges) + 1e-9
            )
        arcs = arc[worse].tolist()  # plain floats: min / max over them are cheaper
    else:
        k0 = m + skip - 1
        old_expo = np.concatenate(
            [
                [previous.leg_threat[k0] * length[0] / max(float(previous.leg_length_m[k0]), 1e-9)],
                previous.leg_threat[k0 + 1 :],
            ]
        )
        arcs = [
            x
            for kk in np.nonzero(expo > old_expo * (1 + affected_tol) + 1e-9)[0]
            for x in (cum[kk], cum[kk + 1])
        ]
    arcs += [x for kk in np.nonzero(hit)[0] for x in (cum[kk], cum[kk + 1])]
    if not arcs and heading_ok and cum[-1] <= budget + 1e-6:
        return _make_route(
            ctx,
            rem,
            heading_rad,
            psi_goal,
            partial=partial,
            expansions=0,
            reuse="kept",
            cache=_Cache(field, None, *(cheap_grid() or (None, None))),
        )

    glob = None
    if config.heuristic == "grid":
        grid_new, key_new = new_grid()
        old_h = oc.heuristic if oc is not None else None
        if not (
            isinstance(old_h, _GridHeuristic)
            and oc is not None
            and cheap_grid() is not None
            and old_h.grid is oc.grid
            and old_h.gpos.shape == (1, 3)
            and all(abs(a - b) <= 1e-8 + 1e-5 * abs(b) for a, b in zip(old_h.gpos[0].tolist(), goal.tolist()))
            and float(old_h.gctg[0]) == 0.0
        ):
            old_h = None
        if old_h is not None:
            glob = old_h.repaired(grid_new)  # LPA*-style: only the pop-ups' dependants
        else:
            glob = _GridHeuristic(grid_new, [_Goal(goal, 0.0, 0.0, psi_goal, -1)])
        if heading_ok and arcs:
            fast = _grid_repair(
                ctx,
                glob,
                rem,
                cost,
                length,
                cum,
                heading_rad,
                psi_goal,
                partial,
                budget,
                arcs,
                key_new,
                old_h,
            )
            if fast is not None:
                return fast
    try:
        if glob is not None:
            # the repaired field's detour failed (or the heading / range rule it out): a
            # searched detour accepted against the same estimate would not be better than a
            # fresh plan on the repaired field, which is what follows
            raise Unreachable("no repair on the repaired field")
        if not heading_ok:
            raise Unreachable("current heading incompatible with the old route")
        if not arcs:
            raise Unreachable("old route too long for the remaining budget")
        if cost is None:
            cost = ctx.legs(rem[:-1], rem[1:])[0]
        leg_psi = np.arctan2(rem[1:, 1] - rem[:-1, 1], rem[1:, 0] - rem[:-1, 0])
        margin = config.replan_margin_legs * config.leg_m
        # detour start X: a point on the route one leg before the first worse sample;
        # snapped back to the leg's start when the kept piece would be shorter than a leg
        s_a = max(0.0, min(arcs) - margin)
        if config.heuristic == "grid":
            # LPA*-style consistency on the updated cost-to-go field h: the old route is kept
            # only as far as (its cost so far) + h(there) still matches h(here); past the first
            # waypoint where it does not, the new optimum has already left the old route
            if glob is None:
                glob = _GridHeuristic(new_grid()[0], [_Goal(goal, 0.0, 0.0, psi_goal, -1)])
            hw = glob.many(rem)
            cc = np.concatenate([[0.0], np.cumsum(cost)])
            bad = np.nonzero(cc + hw > (1.0 + config.replan_consistency) * hw[0])[0]
            if bad.size:
                s_a = min(s_a, float(cum[max(0, int(bad[0]) - 1)]))
        ka = min(int(np.searchsorted(cum, s_a, side="right")) - 1, length.size - 1)
        if s_a - cum[ka] < limits.min_leg_m:
            s_a = cum[ka]
        if s_a == cum[ka]:
            prefix = rem[:ka]
            x_pos = rem[ka]
            x_psi = float(heading_rad) if ka == 0 else float(leg_psi[ka - 1])
        else:
            x_pos = rem[ka] + (s_a - cum[ka]) / length[ka] * (rem[ka + 1] - rem[ka])
            prefix = rem[: ka + 1]
            x_psi = float(leg_psi[ka])
        free = ka == 0 and s_a == 0.0 and partial
        # rejoin candidates: a point one leg after the last worse sample, then the next waypoints
        s_b = min(cum[-1], max(arcs) + margin)
        kb = min(int(np.searchsorted(cum, s_b, side="right")) - 1, length.size - 1)
        cands: list[tuple[np.ndarray, int, float | None]] = []  # (pos, first tail index, psi_out)
        if cum[kb + 1] - s_b >= limits.min_leg_m and s_b > cum[kb]:
            y = rem[kb] + (s_b - cum[kb]) / length[kb] * (rem[kb + 1] - rem[kb])
            cands.append((y, kb + 1, float(leg_psi[kb])))
        for j in range(kb + 1, min(kb + 4, rem.shape[0])):
            psi_o = float(leg_psi[j]) if j < length.size else psi_goal
            cands.append((rem[j], j + 1, psi_o))
        if rem.shape[0] - 1 > kb + 3:
            cands.append((rem[-1], rem.shape[0], psi_goal))
        # cost-to-go of each candidate along the old route (first piece costed on the new field)
        firsts = [
            (c[0], rem[c[1]]) for c in cands if c[1] < rem.shape[0] and np.linalg.norm(rem[c[1]] - c[0]) > 0
        ]
        suffix_cost = np.concatenate([np.cumsum(cost[::-1])[::-1], [0.0]])
        suffix_len = np.concatenate([np.cumsum(length[::-1])[::-1], [0.0]])
        if firsts:
            pc, pl, *_ = ctx.legs(
                np.array([f[0] for f in firsts]), np.array([f[1] for f in firsts]), exact=True
            )
        goals: list[_Goal] = []
        tails: list[np.ndarray] = []
        q = 0
        for pos_c, j1, psi_o in cands:
            if j1 < rem.shape[0] and np.linalg.norm(rem[j1] - pos_c) > 0:
                c0, l0 = float(pc[q]), float(pl[q])
                q += 1
                ctg, ctl = c0 + suffix_cost[j1], l0 + suffix_len[j1]
            else:
                ctg, ctl = 0.0, 0.0
            if np.linalg.norm(pos_c - x_pos) < 1e-6:
                continue
            goals.append(_Goal(np.asarray(pos_c, dtype=float), float(ctg), float(ctl), psi_o, len(tails)))
            tails.append(rem[j1:])
        prefix_len = float(
            np.sum(np.linalg.norm(np.diff(np.vstack([prefix, x_pos[None, :]]), axis=0), axis=1))
        )
        # the detour may use the whole map: the updated cost-to-go field keeps it focused
        box = new_grid()[0].bounds
        heur = _GridHeuristic(new_grid()[0], goals) if config.heuristic == "grid" else None
        n, gi, P, PAR, exp = _astar(
            ctx, x_pos, x_psi, goals, budget - prefix_len, box, first_leg_free=free, heur=heur
        )
        detour = np.array(_trace(n, P, PAR) + [goals[gi].pos])
        detour = _post(
            ctx if config.replan_refine else _Ctx(field, replace(config, refine=False), limits, jam_factors),
            detour,
            x_psi,
            goals[gi].psi_out,
            free,
        )
        W = np.vstack([prefix, detour, tails[goals[gi].index]])
        route = _make_route(
            ctx,
            W,
            heading_rad,
            psi_goal,
            partial=bool(np.linalg.norm(W[1] - W[0]) < limits.min_leg_m - 1e-6),
            expansions=exp,
            reuse="repaired",
            cache=_Cache(field, None, *new_grid()),
        )
        # Quality check against the updated whole-map cost-to-go from here (the estimate a
        # fresh plan is guided by; the fallback reuses it)
        if glob is None:
            glob = _GridHeuristic(new_grid()[0], [_Goal(goal, 0.0, 0.0, psi_goal, -1)])
        est = float(glob.many(p[None, :])[0])
        good = route.total_cost <= (1.0 + config.replan_accept) * est
        if (
            good
            and route.length_m <= budget + 1e-6
            and not route_violations(route, field, replace(limits, max_route_m=budget))
        ):
            return route
    except Unreachable:
        pass
    fresh = _plan_route(
        field,
        p,
        heading_rad,
        goal,
        replace(limits, max_route_m=budget),
        config,
        goal_heading_rad=psi_goal,
        jam_factors=jam_factors,
        _heuristic=glob if config.heuristic == "grid" and glob is not None else None,
        _grid=new_grid(),
    )
    return fresh


def _grid_repair(
    ctx: _Ctx,
    heur: _GridHeuristic,
    rem: np.ndarray,
    cost: np.ndarray | None,
    length: np.ndarray,
    cum: np.ndarray,
    heading_rad: float,
    psi_goal: float | None,
    partial: bool,
    budget: float,
    arcs: list,
    key: tuple,
    old_heur: _GridHeuristic | None = None,
) -> Route | None:
    """Fast re-plan: a detour that pursues the repaired whole-map cost-to-go tree.

    The old route is kept from here as far as it stays consistent with the repaired field
    (``replan_consistency``) and up to ``replan_margin_legs`` before the first worsened
    sample. From there legs of ``leg_m`` pursue the grid's optimal path (the tree of the
    repaired field, a D* Lite-style backward search kept between plans), each turn clamped to
    the turn limit and each climb to the climb limit; at every step the legs straight to the
    rejoin points (old waypoints past the worsened stretch, and the goal) are costed, and
    the detour rejoins once that (plus the old suffix) is no dearer than one more pursuit leg
    plus the field's cost-to-go. The detour is then smoothed and refined like a fresh plan;
    the kept prefix and suffix were refined already and the pop-ups add no density there.
    ``None`` when a constraint breaks or the cost exceeds ``1 + replan_accept`` times the
    field's cost-to-go (the caller then searches).
    """
    cfg, lim = ctx.cfg, ctx.lim
    leg = cfg.leg_m
    p = rem[0]
    grid = heur.grid
    if not np.isfinite(heur.ctg.ravel()[grid.node(p)]):
        return None
    leg_psi = np.arctan2(rem[1:, 1] - rem[:-1, 1], rem[1:, 0] - rem[:-1, 0])
    margin = cfg.replan_margin_legs * leg
    a_lo, a_hi = min(arcs), max(arcs)  # the worsened stretch along rem [m]
    s_a = max(0.0, a_lo - margin)
    hw = heur.many(rem)
    if old_heur is not None:
        # LPA*-style consistency, free of the grid's bias: the old route was optimal on the
        # old field, so where the pop-ups raise the cost-to-go at a waypoint more than here,
        # the new optimum from here has left the old route before that waypoint
        rise = hw - old_heur.many(rem)
        bad = np.nonzero(rise - rise[0] > _REPLAN_RISE_TOL * hw[0])[0]
    else:
        if cost is None:
            cost = ctx.legs(rem[:-1], rem[1:])[0]
        cc = np.concatenate([[0.0], np.cumsum(cost)])
        bad = np.nonzero(cc + hw > (1.0 + cfg.replan_consistency) * hw[0])[0]
    if bad.size:
        s_a = min(s_a, float(cum[max(0, int(bad[0]) - 1)]))
    ka = min(int(np.searchsorted(cum, s_a, side="right")) - 1, length.size - 1)
    if s_a - cum[ka] < lim.min_leg_m:
        s_a = float(cum[ka])
    if s_a == cum[ka]:
        prefix, x_pos = rem[:ka], rem[ka]
        x_psi = float(heading_rad) if ka == 0 else float(leg_psi[ka - 1])
    else:
        x_pos = rem[ka] + (s_a - cum[ka]) / length[ka] * (rem[ka + 1] - rem[ka])
        prefix, x_psi = rem[: ka + 1], float(leg_psi[ka])
    free = ka == 0 and s_a == 0.0 and partial
    # rejoin points: old waypoints past the worsened stretch (and the goal)
    s_b = a_hi + cfg.replan_margin_legs * leg
    js = [j for j in range(ka + 1, rem.shape[0]) if cum[j] >= s_b][:3]
    if rem.shape[0] - 1 not in js:
        js.append(rem.shape[0] - 1)
    J = np.array(js)
    psi_o = [float(leg_psi[j]) if j < leg_psi.size else psi_goal for j in js]
    psi_free = np.array([v is None for v in psi_o])
    psi_o_arr = np.array([0.0 if v is None else v for v in psi_o])
    # cost of the old route from each rejoin point on: the legs from the first one on are
    # integrated with the first rejoin tests when not known (a reversed cumsum of the tail
    # legs gives the same sums as of all legs)
    j_lo = int(J[0])
    suffix = None if cost is None else np.concatenate([np.cumsum(cost[::-1])[::-1], [0.0]])[J]
    gp = tree_path(grid, heur.succ, x_pos)
    sg = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gp, axis=0), axis=1))]).tolist()
    gx, gy = gp[:, 0].tolist(), gp[:, 1].tolist()
    connect = cfg.connect_m or 4.0 * leg
    step_m = leg
    sin_c, sin_d = math.sin(lim.max_climb_rad), math.sin(lim.max_dive_rad)
    # the no-fly zones' xy boxes, as the field's exact test has them (the same min / max)
    boxes = [tuple(float(v) for v in b) for b in ctx.field._cache["nfz_box"]]
    s_past = a_hi
    rx, ry = rem[:, 0].tolist(), rem[:, 1].tolist()
    cum_l, len_l = cum.tolist(), length.tolist()
    z_aim = float(rem[J[0], 2])
    pts = [x_pos]
    pos, psi = x_pos, x_psi
    ig = int(np.argmin(np.hypot(gp[:, 0] - x_pos[0], gp[:, 1] - x_pos[1])))
    kseg = ka
    joined = None
    max_steps = int(2 * (sg[-1] + float(np.linalg.norm(rem[-1] - x_pos))) / leg) + 4
    # The pursuit is generated a chunk of steps ahead and the rejoin test of every step in
    # the chunk is costed in one integration call (segment costs do not depend on the
    # batch), then the steps are scanned in order: the same first rejoin as testing step by
    # step, without one integration call per step.
    step = 0
    chunk = 3
    dead = False  # the pursuit cannot go on (blocked fan or altitude band)
    while joined is None and not dead and step < max_steps:
        steps: list[tuple[int, np.ndarray, float, np.ndarray, float, bool]] = []
        while (len(steps) < chunk or not (steps and steps[-1][5])) and step < max_steps:
            px, py, pz = float(pos[0]), float(pos[1]), float(pos[2])
            # pursue the grid path: its point one leg beyond the node nearest here
            while ig + 1 < len(gx) and math.hypot(gx[ig + 1] - px, gy[ig + 1] - py) <= math.hypot(
                gx[ig] - px, gy[ig] - py
            ):
                ig += 1
            s_aim = sg[ig] + step_m
            m = min(bisect.bisect_left(sg, s_aim), len(sg) - 1)
            if m == 0 or s_aim >= sg[-1]:
                ax, ay = (gx[-1], gy[-1]) if ig < len(gx) - 1 else (float(rem[-1, 0]), float(rem[-1, 1]))
            else:
                f = (s_aim - sg[m - 1]) / max(sg[m] - sg[m - 1], 1e-9)
                ax, ay = gx[m - 1] + f * (gx[m] - gx[m - 1]), gy[m - 1] + f * (gy[m] - gy[m - 1])
            if math.hypot(ax - px, ay - py) < 1e-6:
                ax, ay = float(rem[-1, 0]), float(rem[-1, 1])
            turn = (math.atan2(ay - py, ax - px) - psi + math.pi) % _TWO_PI - math.pi
            hd = psi + max(-lim.max_turn_rad, min(lim.max_turn_rad, turn))
            dz = max(-step_m * sin_d, min(step_m * sin_c, z_aim - pz))
            h = math.sqrt(max(step_m * step_m - dz * dz, 0.0))
            qx, qy, qz = px + h * math.cos(hd), py + h * math.sin(hd), pz + dz
            nxt = np.array([qx, qy, qz])
            lo_x, hi_x = min(px, qx), max(px, qx)
            lo_y, hi_y = min(py, qy), max(py, qy)
            if any(lo_x <= b[1] and hi_x >= b[0] and lo_y <= b[3] and hi_y >= b[2] for b in boxes):
                # near a no-fly zone: the heading closest to the wanted one whose leg stays out
                fan = psi + np.linspace(-lim.max_turn_rad, lim.max_turn_rad, max(cfg.n_headings, 3))
                fan = fan[np.argsort(np.abs(_wrap(fan - hd)))]
                ends = pos + np.column_stack([h * np.cos(fan), h * np.sin(fan), np.full(fan.size, dz)])
                clear = ~ctx.field.segments_hit_no_fly(np.repeat(pos[None, :], fan.size, axis=0), ends)
                if not np.any(clear):
                    dead = True
                    break
                k = int(np.argmax(clear))
                hd, nxt = float(fan[k]), ends[k]
            # where along the old route are we (projection, the segment index only moves on)
            while True:
                sx, sy = rx[kseg + 1] - rx[kseg], ry[kseg + 1] - ry[kseg]
                t = ((px - rx[kseg]) * sx + (py - ry[kseg]) * sy) / max(sx * sx + sy * sy, 1e-12)
                if t > 1.0 and kseg + 1 < len(len_l):
                    kseg += 1
                    continue
                break
            past = cum_l[kseg] + min(max(t, 0.0), 1.0) * len_l[kseg] >= s_past
            steps.append((step, pos, psi, nxt, hd, past))
            step += 1
            if not lim.z_min_m <= nxt[2] <= lim.z_max_m:
                dead = True  # this step may still rejoin; none follows it
                break
            pos, psi = nxt, hd
        chunk *= 2
        # rejoin tests of the chunk's steps past the worsened stretch: legs straight to the
        # rejoin points, against one more pursuit leg plus the field's cost-to-go
        tests: list[tuple[int, np.ndarray]] = []
        qs = [q for q, stp in enumerate(steps) if stp[5]]
        if qs:
            # every (step, rejoin point) pair at once: the same elementwise tests
            PS = np.array([steps[q][1] for q in qs])
            PV = np.array([steps[q][2] for q in qs])
            first = np.array([free and steps[q][0] == 0 for q in qs])
            d = rem[J][None, :, :] - PS[:, None, :]
            dist = np.linalg.norm(d, axis=2)
            OK = (dist <= connect) & ((dist >= lim.min_leg_m - 1e-6) | first[:, None])
            if OK.any():
                psi_l = np.arctan2(d[..., 1], d[..., 0])
                OK &= _turn_ok(PV[:, None], psi_l, lim.max_turn_rad) & ctx.climb_ok(
                    PS[:, None, :], rem[J][None]
                )
                OK &= psi_free[None, :] | _turn_ok(psi_l, psi_o_arr[None, :], lim.max_turn_rad)
            for r, q in enumerate(qs):
                cand = np.nonzero(OK[r])[0]
                if cand.size:
                    tests.append((q, cand))
        last = len(steps)
        if tests:
            A = np.concatenate([np.repeat(steps[q][1][None, :], cand.size + 1, axis=0) for q, cand in tests])
            B = np.concatenate([np.vstack([rem[J[cand]], steps[q][3][None, :]]) for q, cand in tests])
            if suffix is None:
                n_ab = A.shape[0]
                c_all, _, _, _, hit_all = ctx.legs(
                    np.concatenate([A, rem[j_lo:-1]]), np.concatenate([B, rem[j_lo + 1 :]])
                )
                tail = c_all[n_ab:]
                suffix = np.concatenate([np.cumsum(tail[::-1])[::-1], [0.0]])[J - j_lo]
                c_all = c_all[:n_ab]
            else:
                c_all, _, _, _, hit_all = ctx.legs(A, B)
            h_nxt = heur.many(np.array([steps[q][3] for q, _ in tests]))
            o = 0
            for r, (q, cand) in enumerate(tests):
                c, hit = c_all[o : o + cand.size + 1], hit_all[o : o + cand.size + 1]
                o += cand.size + 1
                cont = float(c[-1] + h_nxt[r]) if not hit[-1] else math.inf
                tot = np.where(hit[:-1], np.inf, c[:-1] + suffix[cand])
                b = int(np.argmin(tot))
                if tot[b] <= cont:
                    joined = int(cand[b])
                    last = q
                    break
        # the points flown before the rejoin (or the whole chunk)
        for q in range(last):
            pts.append(steps[q][3])
        if joined is None and dead:
            return None
    if joined is None:
        return None
    # no pursuit leg enters a no-fly zone: each one whose box meets a zone's box was chosen
    # from the fan's legs that the exact test found clear, and the others cannot touch a zone
    # (the exact test starts from the same box test); the route is re-checked whole below
    j = int(J[joined])
    detour = np.vstack([np.array(pts), rem[j][None, :]])
    detour = detour[_simplify(detour[:, :2], _SIMPLIFY_TOL * leg)]
    # the detour gets the fresh plan's post-optimisation, on a shorter schedule: smoothing,
    # then one refinement sweep per step from a quarter to an eighth of a leg
    detour = _smooth_pairs(ctx, detour, x_psi, psi_o[joined], free)
    if cfg.refine:
        detour = _refine_once(ctx, detour, x_psi, psi_o[joined], free, leg / 4.0, leg / 8.0)
    W = np.vstack([prefix, detour, rem[j + 1 :]]) if prefix.size else np.vstack([detour, rem[j + 1 :]])
    route, hit = _make_route_hits(
        ctx,
        W,
        heading_rad,
        psi_goal,
        partial=bool(np.linalg.norm(W[1] - W[0]) < lim.min_leg_m - 1e-6),
        expansions=0,
        reuse="repaired",
        cache=_Cache(ctx.field, heur, grid, key),
    )
    est = float(hw[0])  # the field's cost-to-go from here (rem[0] is here; many() is per point)
    if (
        route.total_cost <= (1.0 + cfg.replan_accept) * est
        and route.length_m <= budget + 1e-6
        and not _route_violations(route, ctx.field, replace(lim, max_route_m=budget), hit)
    ):
        return route

    return None


def route_violations(route: Route, field: ThreatField, limits: PlatformLimits) -> list[str]:
    """Human-readable list of constraint violations of ``route`` (empty when valid).

    Parameters
    ----------
    route : Route
        The route (waypoints ENU [m]).
    field : ThreatField
        Threats (no-fly zones).
    limits : PlatformLimits
        Limits checked (legs [m], turns and climb [rad], band [m], length [m]).

    Returns
    -------
    list of str
    """
    return _route_violations(route, field, limits)


def _route_violations(
    route: Route, field: ThreatField, limits: PlatformLimits, hit: np.ndarray | None = None
) -> list[str]:
    """:func:`route_violations`; ``hit`` are the legs' no-fly hits when already known (the
    exact evaluation of the route tested them)."""
    W = np.asarray(route.waypoints, dtype=float)
    out: list[str] = []
    d = np.diff(W, axis=0)
    L = np.linalg.norm(d, axis=1)
    for k, leg_m in enumerate(L):
        if leg_m < limits.min_leg_m - 1e-6 and not (k == 0 and route.partial_first_leg):
            out.append(f"leg {k} is {leg_m:.1f} m < min leg {limits.min_leg_m} m")
    psi = np.arctan2(d[:, 1], d[:, 0])
    parts: list[np.ndarray] = [np.array([route.start_heading_rad]), psi]
    if route.goal_heading_rad is not None:
        parts.append(np.array([route.goal_heading_rad]))
    seq = np.concatenate(parts)
    turns = np.abs(_wrap(np.diff(seq)))
    for k, tr in enumerate(turns):
        if tr > limits.max_turn_rad + 1e-9:
            out.append(
                f"turn {k} is {math.degrees(tr):.2f} deg > max {math.degrees(limits.max_turn_rad):.2f} deg"
            )
    gam = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    for k, gm in enumerate(gam):
        if gm > limits.max_climb_rad + 1e-9 or gm < -limits.max_dive_rad - 1e-9:
            out.append(f"leg {k} flight-path angle {math.degrees(gm):.2f} deg outside limits")
    if np.any(W[:, 2] < limits.z_min_m - 1e-6) or np.any(W[:, 2] > limits.z_max_m + 1e-6):
        out.append("a waypoint is outside the altitude band")
    if L.sum() > limits.max_route_m + 1e-6:
        out.append(f"route length {L.sum():.0f} m > max {limits.max_route_m:.0f} m")
    if np.any(field.segments_hit_no_fly(W[:-1], W[1:]) if hit is None else hit):
        out.append("a leg enters a no-fly zone")
    return out
