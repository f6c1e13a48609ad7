"""The MCAP writer's one-pack Message Index records equal the mcap library's."""

from __future__ import annotations

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.records import MessageIndex

from uavsim.io.mcap_log import message_index_record


def test_message_index_record_is_the_mcap_librarys_bytes():
    rng = np.random.default_rng(5)
    for n in (0, 1, 2, 7, 300):
        recs = [(int(t), int(o)) for t, o in zip(rng.integers(0, 2**63, n), rng.integers(0, 2**40, n))]
        cid = int(rng.integers(1, 2**16))
        b = RecordBuilder()
        MessageIndex(channel_id=cid, records=recs).write(b)
        assert message_index_record(cid, recs) == b.end()
