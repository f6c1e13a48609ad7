"""The radar track bookkeeping, visiting only the pairs that can change, against the scalar
reference that walks every radar x UAV pair (kept here), on random pictures over time."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from decision.threats import Radar
from uavsim.mission.engagement import Engagement, EngagementEvent, EngagementParams, _db


def _reference_update_tracks(eng, t_s, pic, events):
    """The nested radar x UAV loop the engagement used before (the scalar reference)."""
    ids = [int(i) for i in pic["ids"]]
    tracked_ids = set()
    for ri, rid in enumerate(eng.radar_ids):
        for ui, uid in enumerate(ids):
            key = (ri, uid)
            rng_m = float(pic["range_m"][ri, ui])
            if pic["detected"][ri, ui]:
                eng._jammed.discard(key)
                if key not in eng._first_detect:
                    eng._first_detect[key] = t_s
                    events.append(
                        EngagementEvent(
                            t_s, "detected", uid, f"radar {rid} detects UAV {uid} at {rng_m:.0f} m",
                            threat_id=rid, data={"range_m": rng_m, "sjnr_db": _db(pic["sjnr"][ri, ui])},
                        )
                    )  # fmt: skip
                if t_s - eng._first_detect[key] >= eng.params.dwell_s:
                    if key not in eng._tracked:
                        eng._tracked.add(key)
                        events.append(
                            EngagementEvent(
                                t_s, "tracked", uid, f"radar {rid} tracks UAV {uid} at {rng_m:.0f} m",
                                threat_id=rid, data={"range_m": rng_m},
                            )
                        )  # fmt: skip
                    tracked_ids.add(uid)
            else:
                eng._first_detect.pop(key, None)
                eng._tracked.discard(key)
                if pic["jammed"][ri, ui] and key not in eng._jammed:
                    eng._jammed.add(key)
                    events.append(
                        EngagementEvent(
                            t_s, "jammed", uid,
                            f"radar {rid} is jammed and cannot see UAV {uid} at {rng_m:.0f} m", threat_id=rid,
                            data={"range_m": rng_m, "snr_db": _db(pic["snr"][ri, ui]),
                                  "sjnr_db": _db(pic["sjnr"][ri, ui])},
                        )
                    )  # fmt: skip
                elif not pic["jammed"][ri, ui]:
                    eng._jammed.discard(key)
    return tracked_ids


def _picture(rng, n_radars, all_ids):
    """A random picture: a random subset of the UAVs active, sticky-ish detection / jamming."""
    ids = np.array(sorted(rng.choice(all_ids, size=rng.integers(1, len(all_ids) + 1), replace=False)))
    shape = (n_radars, ids.size)
    detected = rng.random(shape) < 0.3
    jammed = ~detected & (rng.random(shape) < 0.3)
    return {
        "ids": ids,
        "range_m": rng.uniform(1e3, 1e5, shape),
        "snr": rng.uniform(0.1, 100.0, shape),
        "sjnr": rng.uniform(0.1, 100.0, shape),
        "visible": np.ones(shape, dtype=bool),
        "detected": detected,
        "jammed": jammed,
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_track_bookkeeping_equals_the_all_pairs_reference(seed):
    rng = np.random.default_rng(seed)
    n_radars = 5
    radars = [Radar([1e4 * k, 0.0, 10.0], 5e4, 1.0, id=f"R{k}") for k in range(n_radars)]
    eng = Engagement(radars, [], [], np.random.default_rng(0), EngagementParams(dwell_s=1.0))
    ref = copy.deepcopy(eng)
    all_ids = np.arange(1, 41)
    n_events = 0
    for k in range(60):
        t = 0.25 * k
        pic = _picture(rng, n_radars, all_ids)
        got_ev: list = []
        ref_ev: list = []
        got = eng._update_tracks(t, {key: v.copy() for key, v in pic.items()}, got_ev)
        want = _reference_update_tracks(ref, t, pic, ref_ev)
        assert got == want
        assert got_ev == ref_ev  # the same events in the same order
        assert eng._first_detect == ref._first_detect
        assert eng._tracked == ref._tracked and eng._jammed == ref._jammed
        n_events += len(ref_ev)
    assert n_events > 200 and ref._tracked and ref._jammed  # every branch was taken
