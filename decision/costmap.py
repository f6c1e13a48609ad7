"""Whole-map coarse cost grid: the planner's heuristic, completeness check and pair bounds.

Frame: ENU [m], one altitude per grid. The *map* is the region a route may use: by default
the bounding box of the start/goal points and of every threat's footprint (radar cover,
weapon envelope, no-fly and weather polygons), padded by ``pad_m`` (4 legs unless set);
``PlannerConfig.map_xy`` fixes it explicitly. A route that leaves this box never pays off
against one inside it except around obstacles that reach the box edge, which the padding
covers.

The grid is 8-connected over the map with spacing ``spacing_m``; node ``k = i * ny + j`` sits
at ``(x0 + i h, y0 + j h)``. Edge costs (``w_len`` per metre plus ``w_threat`` times the
exposure of the edge, exposure approximated from the end-node densities) come in three modes:

* ``"guide"`` -- mean end-node density; edges touching a no-fly node cost 50 times more but
  stay (the planner's exact no-fly test decides; a coarse grid must not close a gap wider
  than a leg). This is the A* heuristic and guidance field.
* ``"hard"`` -- mean density, edges touching a no-fly node removed: ``inf`` cost-to-go from a
  point means no grid path exists (the coarse connectivity check behind ``Unreachable``
  messages).
* ``"lower"`` -- the smaller of the two end nodes' densities, each first replaced by the
  smallest density of its 3 x 3 node neighbourhood (a path may pass anywhere between nodes),
  edges removed only at nodes whose whole 3 x 3 neighbourhood is no-fly, then divided by the
  8-connected stretch ``1 / cos(22.5 deg) = 1.0824`` (the most a grid path exceeds the
  straight segment it follows) and never below ``w_len`` times the straight-line distance:
  the relaxed cost-to-go used as a lower bound of a pair's planned cost in allocation (turn,
  leg, climb and range limits relaxed; see :mod:`decision.allocation`).

Re-planning keeps a goal's cost-to-go field with its shortest-path tree
(:meth:`CostGrid.cost_to_go_tree`) and, after pop-up threats (which only raise costs),
repairs it where they change it (:func:`repair_cost_to_go`, LPA*-style); :func:`tree_path`
reads the grid's optimal path off the tree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InvalidInput
from .threats import ThreatField

#: most an 8-connected grid path exceeds the straight line it approximates: 1 / cos(22.5 deg)
GRID_STRETCH_8 = 1.0 / math.cos(math.radians(22.5))
_NOFLY_PENALTY = 50.0
_OFFSETS = ((1, 0), (0, 1), (1, 1), (1, -1))
#: the 8 neighbours of a node in ascending index order (node k = i * ny + j, ny >= 3)
_NB_DI = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
_NB_DJ = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
#: the neighbours' edge lengths in grid spacings, each the length :meth:`CostGrid._edges` gives
#: the edge's canonical offset (hypot ignores signs)
_NB_LEN = np.hypot(np.abs(_NB_DI), np.abs(_NB_DJ))
#: the neighbour columns in the order the full edge list meets an edge at a node: the
#: canonical offsets with the node as tail, then as head (the order ties between exits are
#: broken in)
_NB_EXIT_ORDER = np.array([6, 4, 7, 5, 1, 3, 0, 2])
#: a point: a sequence of floats or an array, ENU [m]
Point = Sequence[float] | np.ndarray


def planning_map(
    field: ThreatField,
    points: Sequence[Point],
    pad_m: float,
    rcs_m2: float = 1.0,
    map_xy: tuple[float, float, float, float] | None = None,
) -> tuple[float, float, float, float]:
    """The map a route may use: ``(x0, x1, y0, y1)`` ENU [m].

    Parameters
    ----------
    field : ThreatField
        Threats; their footprints (radar cover at ``rcs_m2``, weapon envelopes, no-fly and
        weather polygons) are inside the map.
    points : sequence of (3,) ENU [m]
        Start, goal or any other point the map must contain.
    pad_m : float
        Padding around the footprints and points [m] (room to go round an obstacle).
    rcs_m2 : float
        Radar cross-section the radar cover is computed for [m^2].
    map_xy : tuple of 4 float or None
        Explicit map ``(x0, x1, y0, y1)`` [m]; returned (grown to contain ``points``) if given.

    Returns
    -------
    tuple of 4 float
        ``(x0, x1, y0, y1)`` [m].
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if map_xy is not None:
        x0, x1, y0, y1 = (float(v) for v in map_xy)
        if not (x0 < x1 and y0 < y1 and all(math.isfinite(v) for v in (x0, x1, y0, y1))):
            raise InvalidInput(f"PlannerConfig.map_xy must be finite (x0 < x1, y0 < y1), got {map_xy!r}")
        return (
            min(x0, float(P[:, 0].min())),
            max(x1, float(P[:, 0].max())),
            min(y0, float(P[:, 1].min())),
            max(y1, float(P[:, 1].max())),
        )
    lo = [P[:, :2].min(axis=0)]
    hi = [P[:, :2].max(axis=0)]
    if field.radars:
        rng = field.radar_ranges(rcs_m2)
        pos = np.array([r.pos_enu_m for r in field.radars], dtype=float)[:, :2]
        lo.append((pos - rng[:, None]).min(axis=0))
        hi.append((pos + rng[:, None]).max(axis=0))
    for w in field.weapons:
        c = np.asarray(w.pos_enu_m, dtype=float)[:2]
        lo.append(c - w.r_max_m)
        hi.append(c + w.r_max_m)
    for z in field.no_fly:
        p = np.asarray(z.polygon_xy, dtype=float)
        lo.append(p.min(axis=0))
        hi.append(p.max(axis=0))
    for wz in field.weather:
        if wz.polygon_xy is not None:
            p = np.asarray(wz.polygon_xy, dtype=float)
            lo.append(p.min(axis=0))
            hi.append(p.max(axis=0))
        else:
            c = np.asarray(wz.center_xy, dtype=float)
            lo.append(c - float(wz.radius_m or 0.0))
            hi.append(c + float(wz.radius_m or 0.0))
    a = np.min(lo, axis=0) - pad_m
    b = np.max(hi, axis=0) + pad_m
    return (float(a[0]), float(b[0]), float(a[1]), float(b[1]))


@dataclass
class CostGrid:
    """Coarse 8-connected grid over a map at one altitude (see module notes).

    Parameters
    ----------
    bounds : ``(x0, x1, y0, y1)`` of the map [m]; the grid starts at ``(x0, y0)``.
    spacing_m : node spacing [m]; nx, ny : nodes along x and y.
    z_m : altitude of the nodes (ENU z) [m].
    rho : (nx * ny,) threat cost density at the nodes [1].
    blocked : (nx * ny,) node inside a no-fly zone.
    w_len, w_threat : cost weights [1/m].
    """

    bounds: tuple[float, float, float, float]
    spacing_m: float
    nx: int
    ny: int
    z_m: float
    rho: np.ndarray
    blocked: np.ndarray
    w_len: float
    w_threat: float

    @classmethod
    def build(
        cls,
        field: ThreatField,
        bounds: tuple[float, float, float, float],
        spacing_m: float,
        z_m: float,
        radar_ranges: np.ndarray,
        w_len: float,
        w_threat: float,
        max_nodes: int = 250_000,
    ) -> CostGrid:
        """Evaluate ``field`` on the grid.

        Parameters
        ----------
        field : ThreatField
            Threats.
        bounds : tuple of 4 float
            Map ``(x0, x1, y0, y1)`` [m].
        spacing_m : float
            Wanted node spacing [m]; widened so that the grid has at most ``max_nodes`` nodes.
        z_m : float
            Altitude of the grid [m].
        radar_ranges : ndarray
            Detection range of every radar for the aircraft's RCS and jamming [m].
        w_len, w_threat : float
            Cost per metre and per unit exposure [1/m].
        max_nodes : int
            Node budget (bounds memory and time on huge maps).

        Returns
        -------
        CostGrid
        """
        x0, x1, y0, y1 = bounds
        area = max(x1 - x0, 1.0) * max(y1 - y0, 1.0)
        h = max(float(spacing_m), math.sqrt(area / max_nodes))
        nx = max(2, int(math.ceil((x1 - x0) / h)) + 1)
        ny = max(2, int(math.ceil((y1 - y0) / h)) + 1)
        X, Y = np.meshgrid(x0 + h * np.arange(nx), y0 + h * np.arange(ny), indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, float(z_m))], axis=1)
        rho = field.density(pts, radar_ranges=radar_ranges)
        blocked = field.points_in_no_fly(pts)
        return cls(bounds, h, nx, ny, float(z_m), rho, blocked, float(w_len), float(w_threat))

    # ------------------------------------------------------------------ geometry
    def points(self) -> np.ndarray:
        """Node positions.

        Returns
        -------
        ndarray, (nx * ny, 3)
            ENU [m].
        """
        x0, _, y0, _ = self.bounds
        X, Y = np.meshgrid(
            x0 + self.spacing_m * np.arange(self.nx), y0 + self.spacing_m * np.arange(self.ny), indexing="ij"
        )
        return np.stack([X.ravel(), Y.ravel(), np.full(X.size, self.z_m)], axis=1)

    def node(self, p: Point) -> int:
        """Index of the node nearest ``p`` (clipped to the grid).

        Parameters
        ----------
        p : sequence of float
            (x, y[, z]) ENU [m].

        Returns
        -------
        int
        """
        x0, _, y0, _ = self.bounds
        # plain ints (round half to even, as numpy's): the same index without scalar numpy calls
        i = min(max(int(round(float(p[0] - x0) / self.spacing_m)), 0), self.nx - 1)
        j = min(max(int(round(float(p[1] - y0) / self.spacing_m)), 0), self.ny - 1)
        return i * self.ny + j

    def with_added(self, extra: ThreatField, radar_ranges: np.ndarray) -> CostGrid:
        """The grid with the density of ``extra`` threats added at the nodes (pop-ups).

        Only the new threats are evaluated: a local update, not a rebuild.

        Parameters
        ----------
        extra : ThreatField
            The added threats only.
        radar_ranges : ndarray
            Detection ranges of ``extra``'s radars [m].

        Returns
        -------
        CostGrid
        """
        reach = _reach_box(extra, radar_ranges)
        if reach is None:
            pts = self.points()
            rho = self.rho + extra.density(pts, radar_ranges=radar_ranges)
        else:
            # only the nodes the new threats can reach (elsewhere they add exact zeros)
            x0, _, y0, _ = self.bounds
            h = self.spacing_m
            i0 = max(0, int(math.floor((reach[0] - x0) / h)) - 1)
            i1 = min(self.nx - 1, int(math.ceil((reach[1] - x0) / h)) + 1)
            j0 = max(0, int(math.floor((reach[2] - y0) / h)) - 1)
            j1 = min(self.ny - 1, int(math.ceil((reach[3] - y0) / h)) + 1)
            rho = self.rho.copy()
            if i0 <= i1 and j0 <= j1:
                gi, gj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
                k = (gi * self.ny + gj).ravel()
                sub = np.stack([x0 + h * gi.ravel(), y0 + h * gj.ravel(), np.full(k.size, self.z_m)], axis=1)
                rho[k] = self.rho[k] + extra.density(sub, radar_ranges=radar_ranges)
            pts = None
        if extra.no_fly:
            blocked = self.blocked | extra.points_in_no_fly(self.points() if pts is None else pts)
        else:
            blocked = self.blocked
        return CostGrid(
            self.bounds, self.spacing_m, self.nx, self.ny, self.z_m, rho, blocked, self.w_len, self.w_threat
        )

    # ------------------------------------------------------------------ graphs
    def _edges(self, mode: str):
        memo = self.__dict__.setdefault("_memo", {})
        if mode not in memo:
            memo[mode] = self._build_edges(mode)
        return memo[mode]

    def _build_edges(self, mode: str):
        idx = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        if mode == "lower":
            # a path may pass anywhere between nodes: bound the density by the smallest value
            # in each node's 3 x 3 neighbourhood
            from scipy.ndimage import minimum_filter

            rlow = minimum_filter(self.rho.reshape(self.nx, self.ny), size=3, mode="nearest").ravel()
            # and a node counts as no-fly only when its whole 3 x 3 neighbourhood is (a path may
            # pass a no-fly corner closer than the grid does)
            blk = minimum_filter(self.blocked.reshape(self.nx, self.ny), size=3, mode="nearest").ravel()
        else:
            blk = self.blocked
        A, B, C = [], [], []
        for di, dj in _OFFSETS:
            a = idx[0 : self.nx - di, max(0, -dj) : self.ny - max(0, dj)].ravel()
            b = idx[di:, max(0, dj) : self.ny - max(0, -dj)].ravel()
            L = self.spacing_m * math.hypot(di, dj)
            if mode == "lower":
                dens = np.minimum(rlow[a], rlow[b])
            else:
                dens = 0.5 * (self.rho[a] + self.rho[b])
            c = L * (self.w_len + self.w_threat * dens)
            bad = blk[a] | blk[b]
            if mode == "guide":
                c = np.where(bad, c * _NOFLY_PENALTY, c)
            else:
                a, b, c = a[~bad], b[~bad], c[~bad]
            A.append(a)
            B.append(b)
            C.append(c)
        return np.concatenate(A), np.concatenate(B), np.concatenate(C)

    def _neighbour_edges(self, nodes: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``"guide"`` / ``"hard"`` edges of ``nodes`` to their 8 neighbours, as (k, 8) arrays.

        Columns are the neighbours in ascending index order (``_NB_DI`` / ``_NB_DJ``); each cost
        is the one :meth:`_edges` gives that edge (the same arithmetic: the length of the
        canonical offset, the mean of the two end densities, x50 at a no-fly end in
        ``"guide"``), so the repair sees the grid's own edges without building all of them.

        Returns
        -------
        nb : ndarray of int, (k, 8)
            Neighbour index (meaningless where ``ok`` is False).
        cost : ndarray, (k, 8)
            Edge cost [1].
        ok : ndarray of bool, (k, 8)
            The edge exists (inside the grid; in ``"hard"`` mode no end is no-fly).
        """
        ny = self.ny
        # neighbours looked up in the node-index map padded with -1 (no bounds tests):
        # node i * ny + j sits at (i + 1) * (ny + 2) + j + 1 there
        pad = _padded_index(self.nx, ny)
        at = nodes + 2 * (nodes // ny) + (ny + 3)
        nb = pad[at[:, None] + (_NB_DI * (ny + 2) + _NB_DJ)]
        ok = nb >= 0
        rho = self.rho
        cost = (
            _NB_LEN * self.spacing_m * (self.w_len + self.w_threat * (0.5 * (rho[nodes][:, None] + rho[nb])))
        )
        bad = self.blocked[nodes][:, None] | self.blocked[nb]
        if mode == "guide":
            cost = np.where(bad, cost * _NOFLY_PENALTY, cost)
        else:
            ok &= ~bad
        return nb, cost, ok

    def cost_to_go(self, goals: Sequence[tuple[Point, float]], mode: str = "guide") -> np.ndarray:
        """Grid cost-to-go to the cheapest of several goals (scipy csgraph Dijkstra).

        Parameters
        ----------
        goals : sequence of (pos (3,) ENU [m], terminal cost [1])
            Each goal joins the grid at its nearest node with its own terminal cost (a
            virtual source linked to every goal node).
        mode : {"guide", "hard", "lower"}
            Edge-cost mode (module notes).

        Returns
        -------
        ndarray, shape (nx, ny)
            Cost-to-go at every node [1]; ``inf`` where no grid path exists.
        """
        from scipy.sparse.csgraph import dijkstra

        graph, n = self._goal_graph(goals, mode)
        return dijkstra(graph, indices=n)[:n].reshape(self.nx, self.ny)

    def _goal_graph(self, goals: Sequence[tuple[Point, float]], mode: str) -> tuple[Any, int]:
        """The grid's edges both ways plus a virtual source (node ``n``) joined to every goal
        node with its terminal cost: one Dijkstra from it is the cost-to-go to the cheapest goal."""
        from scipy.sparse import coo_matrix

        a, b, c = self._edges(mode)
        n = self.nx * self.ny
        gi = np.array([self.node(p) for p, _ in goals])
        gc = np.array([float(v) for _, v in goals]) + 1e-9
        rows = np.concatenate([a, b, np.full(gi.size, n)])
        cols = np.concatenate([b, a, gi])
        graph = coo_matrix((np.concatenate([c, c, gc]), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
        return graph, n

    def cost_to_go_tree(
        self, goals: Sequence[tuple[Point, float]], mode: str = "guide"
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`cost_to_go` plus the shortest-path tree toward the goals.

        Parameters
        ----------
        goals : sequence of (pos (3,) ENU [m], terminal cost [1])
            As for :meth:`cost_to_go`.
        mode : {"guide", "hard", "lower"}
            Edge-cost mode (module notes).

        Returns
        -------
        ctg : ndarray, shape (nx, ny)
            Cost-to-go [1] (``inf`` where no grid path exists).
        succ : ndarray of int, (nx * ny,)
            Next node toward the cheapest goal; ``-1`` at a goal node (a root) and where
            no path exists.
        """
        from scipy.sparse.csgraph import dijkstra

        graph, n = self._goal_graph(goals, mode)
        dist, pred = dijkstra(graph, indices=n, return_predecessors=True)
        succ = pred[:n].astype(np.int64)
        succ[(succ < 0) | (succ >= n)] = -1
        return dist[:n].reshape(self.nx, self.ny), succ

    def lower_bounds(
        self, goals: Sequence[Point], starts: Sequence[Point], mode: str = "lower"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Relaxed cost, length and exposure from every start to every goal (mode ``"lower"``).

        One Dijkstra per goal (all in one csgraph call, from the goals: the graph is
        undirected). The length and exposure split follow the grid path (pointer jumping on
        the predecessor tree) and are scaled like the cost.

        Parameters
        ----------
        goals : sequence of (3,) ENU [m]
            Targets (M).
        starts : sequence of (3,) ENU [m]
            UAV positions (N).
        mode : {"lower", "hard"}
            ``"lower"``: the relaxed lower bound; ``"hard"``: the plain grid cost (mean
            densities, no stretch correction), an estimate close to the planned cost.

        Returns
        -------
        cost, length_m, exposure : ndarray, shape (N, M)
            ``cost >= w_len * |start - goal|``; ``inf`` where no grid path exists.
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        a, b, c = self._edges(mode)
        stretch = GRID_STRETCH_8 if mode == "lower" else 1.0
        n = self.nx * self.ny
        graph = coo_matrix(
            (np.concatenate([c, c]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n)
        )
        G = np.asarray(goals, dtype=float).reshape(-1, 3)
        S = np.asarray(starts, dtype=float).reshape(-1, 3)
        gi = np.array([self.node(p) for p in G])
        si = np.array([self.node(p) for p in S])
        dist, pred = dijkstra(graph.tocsr(), indices=gi, return_predecessors=True)
        # path length from every node to its goal: pointer jumping on the predecessor tree
        P = self.points()[:, :2]
        par = np.where(pred < 0, np.arange(n)[None, :], pred)
        # |P - P[par]| per node (np.linalg.norm's sum of squares, fewer calls)
        dx, dy = P[None, :, 0] - P[par, 0], P[None, :, 1] - P[par, 1]
        acc = np.sqrt(dx * dx + dy * dy)
        # flat indices into the (goals, nodes) arrays: take_along_axis without its overhead
        row = (np.arange(par.shape[0]) * n)[:, None]
        anc = par + row
        for _ in range(int(math.ceil(math.log2(max(n, 2)))) + 1):
            acc = acc + acc.ravel()[anc]
            anc2 = anc.ravel()[anc]
            if (anc2 == anc).all():
                break
            anc = anc2
        # the leftover (start -> its node) piece is flown at no threat: keep the bound honest
        off = np.linalg.norm(S[:, None, :2] - P[si][:, None, :], axis=2)  # (N, 1)
        cost = dist[:, si].T / stretch - (self.w_len * off if mode == "lower" else 0.0)
        length = acc[:, si].T / stretch
        straight = np.linalg.norm(S[:, None, :] - G[None, :, :], axis=2)
        cost = np.where(np.isfinite(cost), np.maximum(cost, self.w_len * straight), np.inf)
        length = np.maximum(np.minimum(length, cost / self.w_len), straight)
        exposure = (
            np.maximum(cost - self.w_len * length, 0.0) / self.w_threat if self.w_threat > 0 else 0 * cost
        )
        return cost, length, exposure

    def interp(self, ctg: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of a node field at points.

        Parameters
        ----------
        ctg : ndarray, (nx, ny)
            Node values (e.g. cost-to-go) [1].
        Q : ndarray, (N, >= 2)
            Points ENU [m].

        Returns
        -------
        ndarray, (N,)
        """
        x0, _, y0, _ = self.bounds
        fx = (Q[:, 0] - x0) / self.spacing_m
        fy = (Q[:, 1] - y0) / self.spacing_m
        # clip as minimum/maximum and flat indices: the same values with fewer numpy calls
        # (this runs once per search expansion)
        i = np.minimum(np.maximum(fx.astype(int), 0), self.nx - 2)
        j = np.minimum(np.maximum(fy.astype(int), 0), self.ny - 2)
        tx = np.minimum(np.maximum(fx - i, 0.0), 1.0)
        ty = np.minimum(np.maximum(fy - j, 0.0), 1.0)
        flat = ctg.reshape(-1)
        k = i * self.ny + j
        ux, uy = 1 - tx, 1 - ty
        return (
            ux * uy * flat[k]
            + tx * uy * flat[k + self.ny]
            + ux * ty * flat[k + 1]
            + tx * ty * flat[k + self.ny + 1]
        )


_PAD_CACHE: dict[tuple[int, int], np.ndarray] = {}


def _padded_index(nx: int, ny: int) -> np.ndarray:
    """Node indices of an ``nx`` x ``ny`` grid in an (nx + 2) x (ny + 2) frame of -1, flat
    (kept per grid shape: the re-plans of one map share it)."""
    key = (nx, ny)
    pad = _PAD_CACHE.get(key)
    if pad is None:
        full = np.full((nx + 2, ny + 2), -1, dtype=np.int64)
        full[1:-1, 1:-1] = np.arange(nx * ny).reshape(nx, ny)
        pad = full.ravel()
        pad.setflags(write=False)
        if len(_PAD_CACHE) >= 16:
            _PAD_CACHE.pop(next(iter(_PAD_CACHE)))
        _PAD_CACHE[key] = pad
    return pad


def _reach_box(extra: ThreatField, radar_ranges: np.ndarray) -> tuple[float, float, float, float] | None:
    """``(x0, x1, y0, y1)`` [m] outside which ``extra``'s radars and weapon sites add no density
    (padded by 1 m), or ``None`` when it has threats without a bounded reach (weather, radars
    with a horizon cap) or none at all."""
    if extra.weather or not (extra.radars or extra.weapons) or any(r.use_horizon for r in extra.radars):
        return None
    lo, hi = [], []
    for r, R in zip(extra.radars, radar_ranges):
        lo.append((r.pos_enu_m[0] - R, r.pos_enu_m[1] - R))
        hi.append((r.pos_enu_m[0] + R, r.pos_enu_m[1] + R))
    for w in extra.weapons:
        lo.append((w.pos_enu_m[0] - w.r_max_m, w.pos_enu_m[1] - w.r_max_m))
        hi.append((w.pos_enu_m[0] + w.r_max_m, w.pos_enu_m[1] + w.r_max_m))
    return (
        min(p[0] for p in lo) - 1.0,
        max(p[0] for p in hi) + 1.0,
        min(p[1] for p in lo) - 1.0,
        max(p[1] for p in hi) + 1.0,
    )


def repair_cost_to_go(
    new: CostGrid, old: CostGrid, ctg: np.ndarray, succ: np.ndarray, mode: str = "guide"
) -> tuple[np.ndarray, np.ndarray, int]:
    """Update ``old``'s cost-to-go field for ``new``'s higher costs (pop-ups), locally.

    ``new`` must have ``old``'s geometry with densities no lower and no-fly nodes kept
    (:meth:`CostGrid.with_added`). Since no edge got cheaper, a node keeps its cost-to-go exactly
    when its tree path (``succ``) to the goal touches no node whose density or no-fly
    flag changed; only those dependants (an LPA*-style "inconsistent" set) are solved
    again: a Dijkstra on the subgraph they span, seeded from every edge into an
    unaffected neighbour at ``c(u, w) + ctg(w)``. The result equals a full
    :meth:`CostGrid.cost_to_go_tree` on ``new`` up to ties.

    Parameters
    ----------
    new : CostGrid
        The grid with the pop-ups (:meth:`CostGrid.with_added` of ``old``).
    old : CostGrid
        The grid ``ctg`` / ``succ`` were computed on.
    ctg : ndarray, (nx, ny)
        Cost-to-go on ``old`` [1].
    succ : ndarray of int, (nx * ny,)
        Tree of ``ctg`` (:meth:`CostGrid.cost_to_go_tree`).
    mode : {"guide", "hard", "lower"}
        Edge-cost mode ``ctg`` was computed with.

    Returns
    -------
    ctg : ndarray, (nx, ny)
        Updated cost-to-go [1].
    succ : ndarray of int, (nx * ny,)
        Updated tree.
    n_solved : int
        Nodes solved again (0: nothing the field depends on changed).
    """
    from scipy.sparse.csgraph import dijkstra

    if (old.nx, old.ny, old.bounds, old.spacing_m) != (new.nx, new.ny, new.bounds, new.spacing_m):
        raise InvalidInput("repair_cost_to_go needs grids of the same geometry")
    n = new.nx * new.ny
    changed = (new.rho > old.rho) | (new.blocked & ~old.blocked)
    val = ctg.ravel().copy()
    succ = succ.copy()
    if not np.any(changed):
        return val.reshape(new.nx, new.ny), succ, 0
    ar = np.arange(n)
    root = succ < 0
    nxt = np.where(root, ar, succ)
    # a node's tree edge changed when either end did; its dependants are every node whose
    # tree path runs through it (closure along succ by pointer jumping)
    flag = (changed | changed[nxt]) & ~root
    anc = nxt
    for _ in range(int(math.ceil(math.log2(max(n, 2)))) + 2):
        flag = flag | flag[anc]
        anc2 = anc[anc]
        if (anc2 == anc).all():
            break
        anc = anc2
    aff = flag & np.isfinite(val)
    k = int(aff.sum())
    if k == 0:
        return val.reshape(new.nx, new.ny), succ, 0
    nodes = np.flatnonzero(aff)
    loc = np.full(n, -1)
    loc[nodes] = np.arange(k)
    if mode == "lower" or new.ny < 3:
        su, sw, graph = _local_graph_edges(new, aff, nodes, loc, val, mode)
    else:
        su, sw, graph = _local_graph_nb(new, aff, nodes, loc, val, mode)
    dist, pred = dijkstra(graph, indices=k, return_predecessors=True)
    val[nodes] = dist[:k]
    exit_of = np.full(k, -1)
    exit_of[loc[su]] = sw
    p = pred[:k]
    new_succ = np.where((p >= 0) & (p < k), nodes[np.clip(p, 0, k - 1)], exit_of)
    new_succ[~np.isfinite(dist[:k])] = -1
    succ[nodes] = new_succ
    return val.reshape(new.nx, new.ny), succ, k


def _local_graph_edges(
    new: CostGrid, aff: np.ndarray, nodes: np.ndarray, loc: np.ndarray, val: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray, Any]:
    """:func:`repair_cost_to_go`'s subgraph from the grid's edge list (any mode, any grid):
    the affected nodes' edges among themselves plus a virtual source (row ``k``) joined to
    every affected node with an exit into the unaffected part at its best exit's
    ``c(u, w) + ctg(w)``. Returns the exit nodes ``su`` (ascending), their exits ``sw`` and
    the CSR graph (rows and columns sorted)."""
    from scipy.sparse import csr_matrix

    k = nodes.size
    a, b, c = new._edges(mode)
    fa, fb = aff[a], aff[b]
    touch = fa | fb
    a, b, c, fa, fb = a[touch], b[touch], c[touch], fa[touch], fb[touch]
    # directed view u -> w of the edges that touch the affected set
    u = np.concatenate([a, b])
    w = np.concatenate([b, a])
    cc = np.concatenate([c, c])
    fu, fw = np.concatenate([fa, fb]), np.concatenate([fb, fa])
    inner = fu & fw
    bnd = fu & ~fw & np.isfinite(val[w])
    # best exit of each affected node into the unaffected part
    bu, bw, bcost = u[bnd], w[bnd], cc[bnd] + val[w[bnd]]
    order = np.lexsort((bcost, bu))
    bu, bw, bcost = bu[order], bw[order], bcost[order]
    first = np.r_[True, bu[1:] != bu[:-1]] if bu.size else np.zeros(0, bool)
    su, sw, sc = bu[first], bw[first], bcost[first]
    rows = np.concatenate([loc[w[inner]], np.full(su.size, k)])
    cols = np.concatenate([loc[u[inner]], loc[su]])
    data = np.concatenate([cc[inner], sc])
    order = np.argsort(rows * (k + 1) + cols)  # (row, column) keys are unique
    indptr = np.zeros(k + 2, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=k + 1), out=indptr[1:])
    return su, sw, csr_matrix((data[order], cols[order], indptr), shape=(k + 1, k + 1))


def _local_graph_nb(
    new: CostGrid, aff: np.ndarray, nodes: np.ndarray, loc: np.ndarray, val: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray, Any]:
    """:func:`_local_graph_edges` for ``"guide"`` / ``"hard"`` on a grid with ``ny >= 3``, from
    the affected nodes' 8 neighbours (:meth:`CostGrid._neighbour_edges`) instead of the edge
    list: the same graph, entry for entry and in the same order, and the same exits.

    A node's neighbours in ascending index order are its CSR row already sorted (``loc`` is
    increasing), so no sort is needed; an exit tie is broken as the edge list's stable sort
    breaks it (``_NB_EXIT_ORDER``)."""
    from scipy.sparse import csr_matrix

    k = nodes.size
    nb, cost, ok = new._neighbour_edges(nodes, mode)
    to_aff = aff[nb]
    inner = ok & to_aff
    # exits into the unaffected part (only the rows at the affected set's edge have any):
    # c(u, w) + ctg(w), the first minimum in the edge list's order
    rb = np.flatnonzero(np.any(ok & ~to_aff, axis=1))
    nbb = nb[rb][:, _NB_EXIT_ORDER]
    vb = val[nbb]
    ex = (ok[rb] & ~to_aff[rb])[:, _NB_EXIT_ORDER] & np.isfinite(vb)
    bcost = np.where(ex, cost[rb][:, _NB_EXIT_ORDER] + vb, np.inf)
    best = np.argmin(bcost, axis=1)
    has = np.any(ex, axis=1)
    su_loc = rb[has]
    sw = nbb[has, best[has]]
    sc = bcost[has, best[has]]
    # 32-bit index arrays, the ones csr_matrix would convert these to (it then skips the
    # conversion and its scan of the values)
    counts = np.empty(k + 1, dtype=np.int32)
    counts[:k] = inner.sum(axis=1)
    counts[k] = su_loc.size
    indptr = np.zeros(k + 2, dtype=np.int32)
    np.cumsum(counts, out=indptr[1:])
    indices = np.concatenate([loc[nb[inner]], su_loc]).astype(np.int32)
    data = np.concatenate([cost[inner], sc])
    return nodes[su_loc], sw, csr_matrix((data, indices, indptr), shape=(k + 1, k + 1))


def tree_path(grid: CostGrid, succ: np.ndarray, p: Point) -> np.ndarray:
    """Grid path from the node nearest ``p`` along ``succ`` to its goal node.

    Parameters
    ----------
    grid : CostGrid
        The grid.
    succ : ndarray of int, (nx * ny,)
        Tree of a cost-to-go field (:meth:`CostGrid.cost_to_go_tree`).
    p : sequence of float
        Start (x, y[, z]) ENU [m].

    Returns
    -------
    ndarray, (K, 2)
        Node positions (x, y) [m], first the node nearest ``p``.
    """
    x0, _, y0, _ = grid.bounds
    k = grid.node(p)
    out = [k]
    cap = grid.nx * grid.ny
    nxt = succ.item  # plain ints: this walks a few hundred nodes one by one
    while (k := nxt(k)) >= 0 and len(out) <= cap:
        out.append(k)
    idx = np.array(out)
    return np.column_stack([x0 + grid.spacing_m * (idx // grid.ny), y0 + grid.spacing_m * (idx % grid.ny)])


def grid_key(
    bounds: tuple[float, float, float, float],
    spacing_m: float,
    z_m: float,
    rcs_m2: float,
    jam_factors: Mapping[str, float] | None,
    w_len: float,
    w_threat: float,
) -> tuple:
    """Hashable key of a grid's inputs (for :class:`decision.planning.PlanCache`).

    Parameters
    ----------
    bounds : tuple of 4 float
        Map ``(x0, x1, y0, y1)`` [m].
    spacing_m : float
        Node spacing [m].
    z_m : float
        Altitude [m].
    rcs_m2 : float
        Aircraft radar cross-section [m^2].
    jam_factors : mapping of str -> float or None
        Radar id -> range multiplier [1].
    w_len, w_threat : float
        Cost weights [1/m].

    Returns
    -------
    tuple
    """
    jam = tuple(sorted((jam_factors or {}).items()))
    return (
        tuple(float(v) for v in bounds),
        float(spacing_m),
        float(z_m),
        float(rcs_m2),
        jam,
        w_len,
        w_threat,
    )
