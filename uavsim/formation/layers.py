"""Height layers for a re-slotting group in moving air: whose paths cross fly apart in height.

When a formed group changes shape or re-slots after a loss, each wingman moves from where it
is to its new slot. :func:`reslot_layers` draws each move as a straight segment in the
formation's horizontal frame and gives every pair of moves that come closer than a
clearance distinct heights (a greedy colouring of the conflict graph with the layers
0, +step, -step, +2 step, ...), so the moves that cross are flown at least one step apart in
height and the others stay on the slots' level. Members that do not move hold layer 0: a
move that passes one of them climbs or descends over it. The conflicts are returned too: a
move waits until every move it crosses is on its layer.

Frames and units: the formation frame's horizontal axes (any fixed pair), metres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


def point_segment_distance_m(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance [m] from point ``p`` to the segment ``a``-``b`` (2-D).

    Parameters
    ----------
    p, a, b : ndarray (2,)
        Point and segment ends [m].

    Returns
    -------
    float
    """
    ab = b - a
    n = float(ab @ ab)
    t = 0.0 if n <= 0.0 else min(max(float((p - a) @ ab) / n, 0.0), 1.0)
    return float(np.hypot(*(a + t * ab - p)))


def segment_distance_m(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Least distance [m] between the segments ``a0``-``a1`` and ``b0``-``b1`` (2-D; a segment
    may be a point): 0 where they cross, else the least of the four end-to-segment distances.

    Parameters
    ----------
    a0, a1, b0, b1 : ndarray (2,)
        Segment ends [m].

    Returns
    -------
    float
    """

    def cross(o: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
        return float((p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0]))

    d1, d2 = cross(b0, b1, a0), cross(b0, b1, a1)
    d3, d4 = cross(a0, a1, b0), cross(a0, a1, b1)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0  # proper crossing
    return min(
        point_segment_distance_m(a0, b0, b1),
        point_segment_distance_m(a1, b0, b1),
        point_segment_distance_m(b0, a0, a1),
        point_segment_distance_m(b1, a0, a1),
    )


def layer_sequence_m(step_m: float, n: int) -> list[float]:
    """The first ``n`` candidate layers: 0, +step, -step, +2 step, -2 step, ... [m]."""
    return [step_m * ((k + 1) // 2) * (1.0 if k % 2 else -1.0) if k else 0.0 for k in range(n)]


def reslot_layers(
    starts: Mapping[int, np.ndarray],
    goals: Mapping[int, np.ndarray],
    clear_m: float,
    step_m: float,
    still_m: float,
) -> tuple[dict[int, float], dict[int, set[int]]]:
    """Height offset [m] of each member's move (0 for those that do not move), and the moves
    each one's crosses.

    Parameters
    ----------
    starts, goals : mapping id -> ndarray (2,)
        Where each member is and where its new slot is, formation frame [m] (same keys).
    clear_m : float
        Two moves closer than this anywhere along their segments (whatever their timing)
        are in conflict and get different layers [m].
    step_m : float
        Height between layers [m]; more than the separation threshold.
    still_m : float
        A member moving less than this does not move: it keeps layer 0 [m].

    Returns
    -------
    layers : dict id -> float
        Offset from the slot's height while moving [m]; no two conflicting moves share one
        (greedy colouring, the longest moves first; members that stay are fixed at 0).
    conflicts : dict id -> set of id
        For each moving member, the members (moving or staying) its move comes within
        ``clear_m`` of.
    """
    ids = sorted(starts)
    seg = {m: (np.asarray(starts[m], float)[:2], np.asarray(goals[m], float)[:2]) for m in ids}
    length = {m: float(np.hypot(*(seg[m][1] - seg[m][0]))) for m in ids}
    moving = [m for m in ids if length[m] >= still_m]
    conflicts: dict[int, set[int]] = {
        m: {o for o in ids if o != m and segment_distance_m(*seg[m], *seg[o]) < clear_m} for m in moving
    }
    layer: dict[int, float] = {m: 0.0 for m in ids if length[m] < still_m}
    for m in sorted(moving, key=lambda u: (-length[u], u)):
        taken = {layer[o] for o in conflicts[m] if o in layer}
        for h in layer_sequence_m(step_m, 2 * len(ids) + 1):
            if not any(math.isclose(h, t) for t in taken):
                layer[m] = h
                break
    return layer, conflicts
