"""The parts of the MAVLink link facade, each on its own: transport, parameter tables, streams.

Fake endpoints, encoders and sinks stand in for sockets and the rest of the link; the
expected bytes and values are written out here (datagram limit, tlog layout, rates).
"""

from __future__ import annotations

import errno
import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.frames import Origin
from uavsim.io.mavlink_mission import MissionProtocol
from uavsim.io.mavlink_params import ParamTable, check_rate
from uavsim.io.mavlink_streams import DEFAULT_RATES_HZ, LinkView, TelemetryStreams
from uavsim.io.mavlink_transport import MAX_DATAGRAM, EncoderSink, LinkStats, Transport
from uavsim.io.mavlink_wire import STREAM_MESSAGES, MavlinkConfigError
from uavsim.io.synth import circle_state, fleet_circles

ORIGIN = Origin(-33.90, 151.20, 35.0)


class _Endpoint:
    def __init__(self, fail: int | None = None, incoming=()) -> None:
        self.sent: list[bytes] = []
        self.fail = fail
        self.incoming = list(incoming)
        self.closed = False

    def send(self, data: bytes) -> None:
        if self.fail is not None:
            raise OSError(self.fail, "no")
        self.sent.append(data)

    def recv(self):
        out, self.incoming = self.incoming, []
        return out

    def close(self) -> None:
        self.closed = True


def _frames(n: int, size: int) -> list[bytes]:
    return [bytes([k % 256]) * size for k in range(n)]


def test_transport_packs_datagrams_under_the_limit_in_order():
    ep = _Endpoint()
    tr = Transport([ep], LinkStats())
    frames = _frames(10, 300)
    for f in frames[:5]:
        tr.queue(f)
    tr.queue_many(frames[5:])
    tr.send_buffer()
    assert all(len(d) <= MAX_DATAGRAM for d in ep.sent)
    assert [len(d) for d in ep.sent] == [1200, 1200, 600]  # 4 frames of 300 fit in 1400, 5 do not
    assert b"".join(ep.sent) == b"".join(frames)
    assert (tr.stats.packets_sent, tr.stats.datagrams_sent, tr.stats.bytes_sent) == (10, 3, 3000)


def test_transport_counts_send_errors_and_never_raises():
    good, bad = _Endpoint(), _Endpoint(fail=errno.ECONNREFUSED)
    tr = Transport([bad, good], LinkStats())
    tr.queue(b"x" * 10)
    tr.send_buffer()
    tr.send_buffer()  # nothing buffered: nothing sent
    assert good.sent == [b"x" * 10]
    assert tr.stats.send_errors == 1 and tr.stats.errnos == {errno.ECONNREFUSED: 1}
    assert tr.stats.last_send_error == "ECONNREFUSED"
    tr.close()
    assert good.closed and bad.closed


def test_transport_tlog_stamps_every_frame(tmp_path):
    base = 1_700_000_000_000_000
    for name, many in (("a.tlog", False), ("b.tlog", True)):
        tr = Transport([_Endpoint()], LinkStats(), tmp_path / name, base)
        tr.t_us = 250_000
        frames = _frames(3, 20)
        if many:
            tr.queue_many(frames)
        else:
            for f in frames:
                tr.queue(f)
        tr.close()
    data = (tmp_path / "a.tlog").read_bytes()
    assert data == (tmp_path / "b.tlog").read_bytes()
    stamp = struct.pack(">Q", base + 250_000)
    assert data == b"".join(stamp + f for f in _frames(3, 20))


class _Parser:
    def __init__(self, msgs=None) -> None:
        self.msgs = msgs

    def parse_buffer(self, data: bytes):
        if self.msgs is None:
            raise ValueError("garbage")
        return self.msgs


def test_transport_receive_yields_parsed_messages_and_counts_garbage():
    ep = _Endpoint(incoming=[(_Parser(), b"\xff"), (_Parser(["m1", "m2"]), b"ok"), (_Parser([]), b"")])
    tr = Transport([ep], LinkStats())
    assert list(tr.receive()) == ["m1", "m2"]
    assert tr.stats.bad_packets == 1


class _Enc:
    """Stands in for a pymavlink encoder: records what would be sent."""

    def __init__(self) -> None:
        self.sent: list[tuple] = []

    def param_value_encode(self, name, value, ptype, count, index):
        return (name, value, ptype, count, index)

    def send(self, msg) -> None:
        self.sent.append(msg)


class _Radius:
    accept_radius_m = 60.0


def _table():
    texts: list[tuple] = []
    rates = dict(DEFAULT_RATES_HZ)
    missions = _Radius()
    t = ParamTable(
        [1, 2], rates, missions, lambda sid, text, sev=6: texts.append((sid, text)), DEFAULT_RATES_HZ
    )
    return t, rates, missions, texts


def test_param_table_defaults_and_listing():
    t, rates, _, _ = _table()
    m = _Enc()
    t.send_all(m, 2)
    names = [s[0] for s in m.sent]
    assert names == [b"SYSID_THISMAV", b"TELEM_HB_HZ", b"TELEM_POS_HZ", b"WP_RADIUS"]
    assert [s[1] for s in m.sent] == [2.0, rates["heartbeat"], rates["global_position_int"], 60.0]
    assert [s[3:] for s in m.sent] == [(4, 0), (4, 1), (4, 2), (4, 3)]


def test_param_rate_write_sets_every_stream_and_shows_on_every_uav():
    t, rates, _, _ = _table()
    m = _Enc()
    t.write(m, 1, b"TELEM_POS_HZ\x00\x00", 2.0)
    assert all(rates[k] == 2.0 for k in STREAM_MESSAGES)
    assert rates["heartbeat"] == DEFAULT_RATES_HZ["heartbeat"]
    assert m.sent == [(b"TELEM_POS_HZ", 2.0, mavlink2.MAV_PARAM_TYPE_REAL32, 4, 2)]
    m2 = _Enc()
    t.read(m2, 2, "TELEM_POS_HZ", -1)
    assert m2.sent[0][1] == 2.0


def test_param_refusals_are_reported_and_answer_the_value_in_effect():
    t, _, missions, texts = _table()
    m = _Enc()
    t.write(m, 1, "WP_RADIUS", 5.0)  # below 10 m
    assert missions.accept_radius_m == 60.0 and m.sent[-1][1] == 60.0
    assert texts[-1][0] == 1 and "refused" in texts[-1][1]
    t.write(m, 1, "WP_RADIUS", 120.0)
    assert missions.accept_radius_m == 120.0 and t.params[2]["WP_RADIUS"].value == 120.0
    t.write(m, 2, "SYSID_THISMAV", 9.0)
    assert texts[-1] == (2, "SYSID_THISMAV is read-only") and m.sent[-1][1] == 2.0
    n = len(m.sent)
    t.write(m, 1, "NO_SUCH", 1.0)  # unknown: no answer at all
    t.read(m, 1, "", 99)
    assert len(m.sent) == n
    with pytest.raises(MavlinkConfigError, match="longer than 16"):
        t.add(1, "A_VERY_LONG_PARAMETER", 1.0)
    with pytest.raises(MavlinkConfigError, match="unknown MAVLink rate key"):
        check_rate("nope", 1.0, DEFAULT_RATES_HZ)
    with pytest.raises(MavlinkConfigError, match="0..1000"):
        check_rate("heartbeat", 2000.0, DEFAULT_RATES_HZ)


class _Sink:
    def __init__(self) -> None:
        self.t_us = 0
        self.frames: list[bytes] = []

    def queue(self, pkt: bytes) -> None:
        self.frames.append(bytes(pkt))

    def queue_many(self, pkts: list[bytes]) -> None:
        self.frames.extend(bytes(p) for p in pkts)


def _streams():
    sink = _Sink()
    enc = {1: mavlink2.MAVLink(EncoderSink(sink.queue), srcSystem=1, srcComponent=1)}
    view = LinkView(enc, ORIGIN, 1.7e9)
    missions = MissionProtocol(
        ORIGIN, [1], lambda sid, msg: enc[sid].send(msg), lambda *a: None, lambda *a: None
    )
    return TelemetryStreams(view, sink, missions, dict(DEFAULT_RATES_HZ), signed=False), sink, view


def _types(frames: list[bytes]) -> list[str]:
    parser = mavlink2.MAVLink(None)
    return [m.get_type() for f in frames for m in (parser.parse_buffer(f) or [])]


def test_streams_send_what_is_due_at_its_rate():
    st, sink, view = _streams()
    s = circle_state(fleet_circles(1)[1], 0.0, ORIGIN)
    st.emit(0.0, {1: s, 7: s})  # sysid 7 is not on this link: skipped
    got = _types(sink.frames)
    assert got[0] == "HEARTBEAT"
    assert set(got) == {"HEARTBEAT", "MISSION_CURRENT", "EXTENDED_SYS_STATE", "HOME_POSITION"} | {
        m.upper() for m in STREAM_MESSAGES
    }
    sink.frames.clear()
    st.emit(0.1, {1: s})  # 5 Hz streams next due at 0.2 s, 1 Hz at 1 s
    assert sink.frames == []
    st.emit(0.2, {1: s})
    assert sorted(_types(sink.frames)) == sorted(m.upper() for m in STREAM_MESSAGES)
    sink.frames.clear()
    s.status = "crashed"
    st.emit(1.0, {1: s})
    assert view.status[1] == "crashed" and not view.flying(1)
    hb = [m for f in sink.frames for m in (mavlink2.MAVLink(None).parse_buffer(f) or [])][0]
    assert hb.get_type() == "HEARTBEAT" and hb.system_status == mavlink2.MAV_STATE_EMERGENCY


def test_streams_due_is_once_per_period_and_zero_rate_disables():
    st, _, _ = _streams()
    st.rates_hz["attitude"] = 0.0
    assert st.due(0.0)["heartbeat"] and not st.due(0.0)["heartbeat"]  # the same period: once
    assert not st.due(0.5)["heartbeat"] and st.due(1.0)["heartbeat"]
    assert not any(st.due(t)["attitude"] for t in (0.0, 0.2, 5.0))
