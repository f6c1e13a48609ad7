"""Separation monitor: an event whenever two UAVs come closer than a threshold.

An event is raised when a pair *enters* the violation (distance drops below the
threshold); the pair re-arms once it opens beyond ``threshold + rearm_margin``, so a pair
hovering at the threshold counts once.

Small sets (up to :data:`BRUTE_FORCE_MAX_N` aircraft) check every pair at once with numpy
(upper triangle of the distance matrix). Larger ones find the candidate pairs with a k-d
tree (``scipy.spatial.cKDTree``: the pairs within the re-arm distance and the pairs at the
nearest-neighbour distance), O(N log N) instead of O(N^2), and compute those pairs'
distances with the same expression as the all-pairs path, so both give identical events,
minimum distances and pairs (tested against a brute-force scalar reference).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from uavsim.formation.geometry import FormationError

#: Up to this many aircraft every pair is checked (cheaper than building a k-d tree).
BRUTE_FORCE_MAX_N = 64
#: Relative widening of the k-d tree's search radii, far above the rounding difference
#: between its distances and :func:`_pair_distances` (a few ulp), so no candidate is missed.
_KD_SLACK = 1e-9


@dataclass(frozen=True)
class SeparationEvent:
    """Two UAVs came closer than the threshold.

    Attributes
    ----------
    t_s : float
        Sim time of the tick that saw it [s].
    id_a, id_b : int
        The pair (id_a < id_b).
    distance_m : float
        Their 3-D distance at that tick [m].
    """

    t_s: float
    id_a: int
    id_b: int
    distance_m: float


class SeparationMonitor:
    """Pairwise 3-D separation over a set of UAVs.

    Parameters
    ----------
    threshold_m : float
        Violation distance [m].
    rearm_margin_m : float
        Hysteresis before the same pair can raise another event [m].
    """

    def __init__(self, threshold_m: float, rearm_margin_m: float = 5.0):
        if not (math.isfinite(threshold_m) and threshold_m > 0.0):
            raise FormationError(f"separation threshold must be > 0, got {threshold_m!r}")
        if not (math.isfinite(rearm_margin_m) and rearm_margin_m >= 0.0):
            raise FormationError(f"rearm margin must be >= 0, got {rearm_margin_m!r}")
        self.threshold_m = threshold_m
        self.rearm_margin_m = rearm_margin_m
        self.events: list[SeparationEvent] = []
        self.min_distance_m = math.inf
        self.min_pair: tuple[int, int] | None = None
        self._inside: set[tuple[int, int]] = set()
        self._pairs: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def count(self) -> int:
        return len(self.events)

    def update(self, t_s: float, ids: Sequence[int], positions_enu_m: np.ndarray) -> list[SeparationEvent]:
        """Check one tick.

        Parameters
        ----------
        t_s : float
            Sim time [s].
        ids : sequence of int
            UAV ids (live aircraft only), in the order of ``positions_enu_m`` rows.
        positions_enu_m : ndarray (N, 3)
            ENU positions [m].

        Returns
        -------
        list of SeparationEvent
            The events newly raised at this tick.
        """
        pos = np.asarray(positions_enu_m, dtype=float).reshape(-1, 3)
        if len(ids) != len(pos):
            raise FormationError(f"{len(ids)} ids for {len(pos)} positions")
        n = len(pos)
        if n < 2:
            return []
        dist: np.ndarray | None = None
        if n <= BRUTE_FORCE_MAX_N:
            iu, ju = self._pairs.get(n) or self._pairs.setdefault(n, np.triu_indices(n, k=1))
            dist = _pair_distances(pos, iu, ju)
            k = int(np.argmin(dist))
            d_min, i_min, j_min = float(dist[k]), int(iu[k]), int(ju[k])
            if d_min < self.threshold_m:
                close = np.flatnonzero(dist < self.threshold_m)
                ci, cj, cd = iu[close].tolist(), ju[close].tolist(), dist[close].tolist()
            else:  # the usual tick: nobody is close
                ci = cj = cd = []
        else:
            d_min, i_min, j_min, ci, cj, cd = self._kd_candidates(pos)
        if d_min < self.min_distance_m:
            self.min_distance_m = d_min
            self.min_pair = _pair(ids[i_min], ids[j_min])
        new: list[SeparationEvent] = []
        for i, j, d in zip(ci, cj, cd):
            pair = _pair(ids[i], ids[j])
            if pair not in self._inside:
                self._inside.add(pair)
                ev = SeparationEvent(t_s, pair[0], pair[1], d)
                self.events.append(ev)
                new.append(ev)
        if self._inside:
            index = {uid: i for i, uid in enumerate(ids)}
            rearm = self.threshold_m + self.rearm_margin_m
            for pair in list(self._inside):
                a, b = index.get(pair[0]), index.get(pair[1])
                if a is None or b is None:
                    self._inside.discard(pair)  # one of them is gone
                    continue
                i, j = (a, b) if a < b else (b, a)
                d = dist[_tri_index(i, j, n)] if dist is not None else _pair_distances(pos, [i], [j])[0]
                if d >= rearm:
                    self._inside.discard(pair)
        return new

    def _kd_candidates(self, pos: np.ndarray) -> tuple[float, int, int, list, list, list]:
        """The all-pairs results from a k-d tree: minimum distance [m] and its pair (i < j,
        the first in upper-triangle order on a tie), and the pairs closer than the threshold
        (rows i, cols j, distances [m]) in upper-triangle order."""
        tree = cKDTree(pos)
        nn_d, _ = tree.query(pos, k=2)
        d_kd = float(nn_d[:, 1].min())
        # Every pair at (about) the nearest-neighbour distance, then the exact minimum.
        near = tree.query_pairs(d_kd * (1.0 + _KD_SLACK) + _KD_SLACK, output_type="ndarray")
        near = near[np.lexsort((near[:, 1], near[:, 0]))]
        dn = _pair_distances(pos, near[:, 0], near[:, 1])
        k = int(np.argmin(dn))
        if float(dn[k]) >= self.threshold_m:  # the usual tick: nobody is close
            return float(dn[k]), int(near[k, 0]), int(near[k, 1]), [], [], []
        cand = tree.query_pairs(self.threshold_m * (1.0 + _KD_SLACK), output_type="ndarray")
        if len(cand):
            cand = cand[np.lexsort((cand[:, 1], cand[:, 0]))]
        ci, cj = cand[:, 0], cand[:, 1]
        cd = _pair_distances(pos, ci, cj)
        inside = cd < self.threshold_m
        return (
            float(dn[k]),
            int(near[k, 0]),
            int(near[k, 1]),
            ci[inside].tolist(),
            cj[inside].tolist(),
            cd[inside].tolist(),
        )

    def summary(self) -> dict:
        """``{"threshold_m", "events", "min_separation_m", "min_pair"}`` for summary.json."""
        return {
            "threshold_m": self.threshold_m,
            "events": self.count,
            "min_separation_m": None if math.isinf(self.min_distance_m) else round(self.min_distance_m, 3),
            "min_pair": list(self.min_pair) if self.min_pair else None,
        }


def _pair(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


def _tri_index(i: int, j: int, n: int) -> int:
    """Index of pair (i, j), i < j, in ``np.triu_indices(n, 1)`` order."""
    return i * n - i * (i + 1) // 2 + (j - i - 1)


def _pair_distances(pos: np.ndarray, i: Any, j: Any) -> np.ndarray:
    """3-D distances [m] of the pairs (i[k], j[k]) of ``pos`` rows; one expression for every
    path, so a pair's distance does not depend on which path computed it."""
    diff = pos[i] - pos[j]
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))
