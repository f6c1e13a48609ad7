"""MAVLink link: telemetry set and rates, GCS requests, RTL, target filtering, signing, dead GCS.

Every peer is a pymavlink endpoint on loopback started by the test, on ports chosen at run time.
"""

from __future__ import annotations

import math
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.core.frames import Origin
from uavsim.io.mavlink_link import (
    CUSTOM_MODE_RTL,
    GcsCommand,
    MavlinkConfigError,
    MavlinkLink,
    load_signing_key,
    parse_gcs_url,
)
from uavsim.io.mcap_read import read_events, read_states
from uavsim.io.synth import circle_state, demo_world, fleet_circles, fleet_states
from uavsim.io.telemetry import Telemetry

ORIGIN = Origin(-33.90, 151.20, 35.0)
DT = 0.05
STREAM = ("SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD")


class _Sink:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, b: bytes) -> None:
        self.out.append(bytes(b))


class Gcs:
    """A minimal ground station: UDP socket + pymavlink parser/encoder (sysid 255)."""

    def __init__(self, key: bytes | None = None, sign: bool = False) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.rx = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        if key is not None:  # verify the vehicle's signatures
            self.rx.signing.secret_key = key
            self.rx.signing.allow_unsigned_callback = lambda *_: False
        self.sink = _Sink()
        self.tx = mavlink2.MAVLink(self.sink, srcSystem=255, srcComponent=190)
        if sign:
            self.tx.signing.secret_key = key
            self.tx.signing.sign_outgoing = True
            self.tx.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self.msgs: list = []
        self.peer: tuple[str, int] | None = None

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def drain(self) -> list:
        new = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            self.peer = addr
            new += self.rx.parse_buffer(data) or []
        self.msgs += new
        return new

    def send(self, msg) -> None:
        self.tx.send(msg)
        assert self.peer is not None, "GCS has not heard the vehicle yet"
        for b in self.sink.out:
            self.sock.sendto(b, self.peer)
        self.sink.out.clear()

    def close(self) -> None:
        self.sock.close()


def _of(msgs, mtype: str, sysid: int | None = None) -> list:
    return [m for m in msgs if m.get_type() == mtype and (sysid is None or m.get_srcSystem() == sysid)]


def _exchange(tel: Telemetry, gcs: Gcs, t: float, states, send=None, ticks: int = 3) -> list:
    """Send ``send`` to the vehicle then tick a few times, collecting what comes back."""
    if send is not None:
        gcs.send(send)
    got = []
    for _ in range(ticks):
        time.sleep(0.01)
        tel.on_tick(t, states)
        got += gcs.drain()
    return got


@pytest.fixture
def circles():
    return fleet_circles(3)


def _telemetry(tmp_path: Path, gcs: Gcs, circles, **kw) -> Telemetry:
    tel = Telemetry(tmp_path, ORIGIN, [(i, "A-ew") for i in circles], gcs_url=gcs.url, **kw)
    tel.on_start(demo_world(ORIGIN, circles))
    return tel


def test_full_message_set_at_rates_and_positions_match_mcap(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles, rates_hz={"attitude": 10.0})
    t_end = 10.0
    for k in range(int(round(t_end / DT))):
        t = k * DT
        tel.on_tick(t, fleet_states(circles, t, ORIGIN))
        gcs.drain()
    tel.close()
    time.sleep(0.05)
    gcs.drain()
    gcs.close()
    msgs = gcs.msgs
    assert {m.get_srcSystem() for m in msgs} == {1, 2, 3}
    assert all(m.get_srcComponent() == 1 for m in msgs)
    for sid in (1, 2, 3):
        hb = _of(msgs, "HEARTBEAT", sid)
        assert len(hb) == 10  # 1 Hz over 10 s of sim time
        assert (
            hb[0].type == mavlink2.MAV_TYPE_FIXED_WING
            and hb[0].autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        )
        assert hb[0].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb[0].system_status == mavlink2.MAV_STATE_ACTIVE
        for mtype in STREAM:
            want = 100 if mtype == "ATTITUDE" else 50
            assert len(_of(msgs, mtype, sid)) == want, mtype
        gpi = _of(msgs, "GLOBAL_POSITION_INT", sid)
        np.testing.assert_array_equal(np.diff([m.time_boot_ms for m in gpi]), 200)  # 5 Hz, sim time
        att = _of(msgs, "ATTITUDE", sid)
        np.testing.assert_array_equal(np.diff([m.time_boot_ms for m in att]), 100)
        gps = _of(msgs, "GPS_RAW_INT", sid)
        assert all(g.fix_type == mavlink2.GPS_FIX_TYPE_3D_FIX for g in gps)
        np.testing.assert_array_equal(np.diff([g.time_usec for g in gps]), 200_000)
    # positions agree with the MCAP log within 1 m (MCAP state at 10 Hz has every 0.2 s sample)
    states = read_states(tmp_path / "run.mcap")
    for sid in (1, 2, 3):
        s = states[sid]
        by_ms = {int(round(t * 1000)): k for k, t in enumerate(s["t_s"])}
        gpi = _of(msgs, "GLOBAL_POSITION_INT", sid)
        for m in gpi:
            k = by_ms[m.time_boot_ms]
            enu = np.array(ORIGIN.geodetic_to_enu(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3))
            assert np.linalg.norm(enu - s["pos_enu_m"][k]) < 1.0
            v = s["vel_enu_mps"][k]
            # NED cm/s; MCAP holds 0.1 mm/s, so allow one count of rounding
            np.testing.assert_allclose([m.vx, m.vy, m.vz], [v[1] * 100, v[0] * 100, -v[2] * 100], atol=0.51)


def test_heading_and_attitude_conventions(tmp_path):
    """Paper heading (0 = east, CCW) must reach the GCS as compass heading (0 = north, CW)."""
    gcs = Gcs()
    link = MavlinkLink(gcs.url, [1], ORIGIN)
    try:
        for k, (yaw, hdg_cdeg) in enumerate(
            [(math.pi / 2, 0), (0.0, 9000), (-math.pi / 2, 18000), (math.pi, 27000)]
        ):
            s = circle_state(fleet_circles(1)[1], 0.0, ORIGIN)
            s.yaw_rad = yaw
            s.t_s = float(k)
            link.tick(float(k), {1: s})
            time.sleep(0.01)
            got = gcs.drain()
            (gpi,) = _of(got, "GLOBAL_POSITION_INT")
            (att,) = _of(got, "ATTITUDE")
            (hud,) = _of(got, "VFR_HUD")
            assert gpi.hdg == hdg_cdeg and hud.heading == hdg_cdeg // 100
            assert math.degrees(att.yaw) % 360 == pytest.approx(hdg_cdeg / 100, abs=1e-4)
            assert att.roll == pytest.approx(s.roll_rad, abs=1e-6)
    finally:
        link.close()
        gcs.close()


def test_mission_download_params_and_replan(tmp_path, circles):
    gcs = Gcs()
    world = demo_world(ORIGIN, circles)
    tel = Telemetry(
        tmp_path, ORIGIN, [(i, "A-ew") for i in circles], gcs_url=gcs.url, params={2: {"CRUISE_SPEED": 45.0}}
    )
    tel.on_start(world)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)

    def download(sid: int) -> np.ndarray:
        got = _exchange(tel, gcs, 0.0, st, gcs.tx.mission_request_list_encode(sid, 1, 0))
        (cnt,) = _of(got, "MISSION_COUNT", sid)
        assert (cnt.target_system, cnt.target_component) == (255, 190)
        pts = []
        for seq in range(cnt.count):
            got = _exchange(tel, gcs, 0.0, st, gcs.tx.mission_request_int_encode(sid, 1, seq, 0))
            (item,) = _of(got, "MISSION_ITEM_INT", sid)
            assert item.seq == seq and item.command == mavlink2.MAV_CMD_NAV_WAYPOINT
            assert item.frame == mavlink2.MAV_FRAME_GLOBAL_INT
            pts.append(ORIGIN.geodetic_to_enu(item.x * 1e-7, item.y * 1e-7, item.z))
        gcs.send(gcs.tx.mission_ack_encode(sid, 1, mavlink2.MAV_MISSION_ACCEPTED, 0))
        return np.array(pts[1:])  # item 0 is home (ArduPilot convention)

    np.testing.assert_allclose(download(2), np.array(world["routes"]["2"]), atol=0.05)
    new = [[0.0, 0.0, 700.0], [2500.0, 1200.0, 800.0]]
    tel.set_route(2, new)
    np.testing.assert_allclose(download(2), new, atol=0.05)
    np.testing.assert_allclose(download(1), np.array(world["routes"]["1"]), atol=0.05)  # others untouched
    # out-of-range item -> MISSION_ACK with an error
    got = _exchange(tel, gcs, 0.0, st, gcs.tx.mission_request_int_encode(2, 1, 99, 0))
    (ack,) = _of(got, "MISSION_ACK", 2)
    assert ack.type == mavlink2.MAV_MISSION_INVALID_SEQUENCE
    # parameters
    got = _exchange(tel, gcs, 0.0, st, gcs.tx.param_request_list_encode(2, 1))
    pv = _of(got, "PARAM_VALUE", 2)
    assert len(pv) == pv[0].param_count >= 2
    vals = {p.param_id: p.param_value for p in pv}
    assert vals["CRUISE_SPEED"] == pytest.approx(45.0) and vals["SYSID_THISMAV"] == 2
    assert sorted(p.param_index for p in pv) == list(range(len(pv)))
    tel.close()
    gcs.close()


def test_rtl_acknowledged_other_commands_unsupported_other_sysid_ignored(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    rtl = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
    got = _exchange(tel, gcs, 0.1, st, gcs.tx.command_long_encode(2, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    acks = _of(got, "COMMAND_ACK")
    assert len(acks) == 1 and acks[0].get_srcSystem() == 2
    assert (acks[0].command, acks[0].result) == (rtl, mavlink2.MAV_RESULT_ACCEPTED)
    assert (acks[0].target_system, acks[0].target_component) == (255, 190)
    assert tel.poll_commands() == [GcsCommand(2, "rtl", (0.0, 0.0, 0.0, 0.0))]
    assert tel.poll_commands() == []
    # HEARTBEAT of UAV 2 now reports RTL, UAV 1 still its mission
    got = _exchange(tel, gcs, 1.0, st, ticks=1)
    modes = {m.get_srcSystem(): m.custom_mode for m in _of(got, "HEARTBEAT")}
    assert modes[2] == CUSTOM_MODE_RTL and modes[1] != CUSTOM_MODE_RTL and modes[3] != CUSTOM_MODE_RTL
    # unsupported command
    got = _exchange(
        tel,
        gcs,
        1.1,
        st,
        gcs.tx.command_long_encode(3, 1, mavlink2.MAV_CMD_DO_FLIGHTTERMINATION, 0, 1, 0, 0, 0, 0, 0, 0),
    )
    (ack,) = _of(got, "COMMAND_ACK")
    assert ack.get_srcSystem() == 3 and ack.result == mavlink2.MAV_RESULT_UNSUPPORTED
    # RTL for a sysid that is not ours, and for a component that is not the autopilot: ignored
    got = _exchange(tel, gcs, 1.2, st, gcs.tx.command_long_encode(9, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    got += _exchange(tel, gcs, 1.2, st, gcs.tx.command_long_encode(1, 42, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    assert _of(got, "COMMAND_ACK") == [] and tel.poll_commands() == []
    assert tel.link.stats.ignored_other_target == 2
    # COMMAND_INT RTL works too
    got = _exchange(tel, gcs, 1.3, st, gcs.tx.command_int_encode(3, 1, 0, rtl, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    (ack,) = _of(got, "COMMAND_ACK")
    assert ack.get_srcSystem() == 3 and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert [c.sysid for c in tel.poll_commands()] == [3]
    tel.close()
    gcs.close()
    logged = [(e["kind"], e["uav_id"]) for e in read_events(tmp_path / "run.mcap")]
    assert logged == [("gcs_command", 2), ("gcs_command", 3)]


def test_signing_rejects_unsigned_and_wrong_key(tmp_path, circles):
    key_file = tmp_path / "key.txt"
    key_file.write_text("correct horse battery staple\n")
    key = load_signing_key(key_file)
    assert len(key) == 32
    rtl = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
    # vehicle packets are signed: a GCS holding the key accepts them all
    gcs = Gcs(key=key, sign=True)
    tel = _telemetry(tmp_path / "a", gcs, circles, signing_key_file=key_file)
    st = fleet_states(circles, 0.0, ORIGIN)
    got = _exchange(tel, gcs, 0.0, st)
    assert got and all(m.get_type() != "BAD_DATA" for m in got)
    assert all(m.get_header().incompat_flags & mavlink2.MAVLINK_IFLAG_SIGNED for m in got)
    got = _exchange(tel, gcs, 0.1, st, gcs.tx.command_long_encode(1, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [a.result for a in _of(got, "COMMAND_ACK", 1)] == [mavlink2.MAV_RESULT_ACCEPTED]
    assert [c.sysid for c in tel.poll_commands()] == [1]
    # unsigned GCS
    unsigned = Gcs(key=key, sign=False)
    unsigned.peer = gcs.peer
    unsigned.sock.close()
    unsigned.sock = gcs.sock  # same socket, so replies would reach the test
    got = _exchange(
        tel, unsigned, 0.2, st, unsigned.tx.command_long_encode(2, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0)
    )
    assert _of(got, "COMMAND_ACK") == [] and tel.poll_commands() == []
    assert tel.link.stats.rejected_unsigned == 1
    # signed with the wrong key
    wrong = Gcs(key=b"\x01" * 32, sign=True)
    wrong.peer = gcs.peer
    wrong.sock.close()
    wrong.sock = gcs.sock
    got = _exchange(tel, wrong, 0.3, st, wrong.tx.command_long_encode(2, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    assert _of(got, "COMMAND_ACK") == [] and tel.poll_commands() == []
    assert tel.link.stats.rejected_unsigned == 2
    tel.close()
    gcs.close()


def test_signing_key_file_formats(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw").write_bytes(raw)
    (tmp_path / "hex").write_text(raw.hex())
    (tmp_path / "empty").write_text("  \n")
    assert load_signing_key(tmp_path / "raw") == raw
    assert load_signing_key(tmp_path / "hex") == raw
    with pytest.raises(MavlinkConfigError):
        load_signing_key(tmp_path / "empty")


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_nobody_listening_run_unchanged(tmp_path, circles):
    port = _free_udp_port()  # closed again: nothing listens there
    runs = {}
    for name, url in (("bare", None), ("gcs", f"udpout:127.0.0.1:{port}")):
        tel = Telemetry(tmp_path / name, ORIGIN, [(i, "A") for i in circles], gcs_url=url)
        tel.on_start(demo_world(ORIGIN, circles))
        for k in range(100):
            tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
        assert tel.poll_commands() == []
        tel.close()
        tel.close()
        runs[name] = read_states(tmp_path / name / "run.mcap")
    for sid in circles:
        for field, arr in runs["bare"][sid].items():
            np.testing.assert_array_equal(arr, runs["gcs"][sid][field])
    assert (tmp_path / "gcs" / "run.tlog").stat().st_size > 0
    assert not (tmp_path / "bare" / "run.tlog").exists()


def test_send_errors_are_swallowed_and_counted(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)

    class Refusing:
        def __init__(self, real):
            self.real = real

        def sendto(self, *_):
            raise ConnectionRefusedError(111, "Connection refused")

        def __getattr__(self, name):
            return getattr(self.real, name)

    tel.link.endpoints[0].sock = Refusing(tel.link.endpoints[0].sock)
    for k in range(40):
        tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
    assert tel.link.stats.send_errors > 0 and tel.link.stats.datagrams_sent == 0
    tel.close()
    tel.close()
    gcs.close()
    assert len(read_states(tmp_path / "run.mcap")[1]["t_s"]) == 20


def test_tlog_holds_every_packet_sent(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    for k in range(60):
        tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
    n_sent = tel.link.stats.packets_sent
    tel.close()
    data = (tmp_path / "run.tlog").read_bytes()
    parser = mavlink2.MAVLink(None)
    pos, stamps, n = 0, [], 0
    while pos < len(data):
        (us,) = struct.unpack_from(">Q", data, pos)
        stamps.append(us)
        pos += 8
        ln = data[pos + 1]
        sig = 13 if data[pos + 2] & mavlink2.MAVLINK_IFLAG_SIGNED else 0
        pkt = data[pos : pos + 10 + ln + 2 + sig]
        msgs = parser.parse_buffer(pkt)
        assert msgs and msgs[0].get_type() != "BAD_DATA"
        n += 1
        pos += len(pkt)
    assert n == n_sent and np.all(np.diff(stamps) >= 0)
    # sim-time stamped: last 5 Hz burst of the 3 s run is at 2.8 s
    assert (stamps[-1] - stamps[0]) == 2_800_000
    gcs.close()


def test_bad_configuration_is_rejected(tmp_path):
    for url in (
        "tcpx:127.0.0.1:5760",
        "tcp:127.0.0.1:0",
        "udpout:127.0.0.1",
        "udpout:host:abc",
        "udpout:127.0.0.1:0",
    ):
        with pytest.raises(MavlinkConfigError):
            parse_gcs_url(url)
    with pytest.raises(MavlinkConfigError):
        MavlinkLink("udpout:127.0.0.1:14550", [0], ORIGIN)
    with pytest.raises(MavlinkConfigError):
        MavlinkLink("udpout:127.0.0.1:14550", [1], ORIGIN, rates_hz={"bogus": 1.0})
    with pytest.raises(ValueError):
        Telemetry(tmp_path, ORIGIN, [(1, "A")], rates_hz={"state": 5.0})


def test_fast_framing_is_byte_identical_to_pymavlink():
    from uavsim.io.mavlink_link import FAST as _FAST

    assert set(_FAST) == {
        "heartbeat",
        "sys_status",
        "gps_raw_int",
        "global_position_int",
        "attitude",
        "vfr_hud",
        "extended_sys_state",
        "mission_current",
    }
    rng = np.random.default_rng(3)
    ref = mavlink2.MAVLink(_Sink(), srcSystem=7, srcComponent=1)
    mine = mavlink2.MAVLink(_Sink(), srcSystem=7, srcComponent=1)
    for _ in range(30):
        cases = {
            "heartbeat": (1, 0, int(rng.integers(0, 256)), int(rng.integers(0, 2)), 4, 3),
            "sys_status": (
                7,
                7,
                int(rng.integers(0, 2)) * 7,
                0,
                0xFFFF,
                -1,
                int(rng.integers(-1, 101)),
                0,
                0,
                0,
                0,
                0,
                0,
            ),
            "gps_raw_int": (
                int(rng.integers(0, 2**40)),
                3,
                int(rng.integers(-9e8, 9e8)),
                int(rng.integers(-1.8e9, 1.8e9)),
                int(rng.integers(-1000, 10**6)),
                100,
                150,
                int(rng.integers(0, 6000)),
                int(rng.integers(0, 36000)),
                12,
            ),
            "global_position_int": (
                int(rng.integers(0, 2**32)),
                int(rng.integers(-9e8, 9e8)),
                int(rng.integers(-1.8e9, 1.8e9)),
                int(rng.integers(0, 10**6)),
                int(rng.integers(-(10**5), 10**6)),
                int(rng.integers(-5000, 5000)),
                int(rng.integers(-5000, 5000)),
                0,
                int(rng.integers(0, 36000)),
            ),
            "attitude": (int(rng.integers(0, 2**32)), *rng.normal(size=6).tolist()),
            "vfr_hud": (
                *rng.uniform(0, 80, 2).tolist(),
                int(rng.integers(0, 360)),
                int(rng.integers(0, 101)),
                *rng.normal(500, 100, 2).tolist(),
            ),
            "extended_sys_state": (0, int(rng.integers(0, 5))),
            "mission_current": (int(rng.integers(0, 400)), int(rng.integers(0, 400)), 2, 1),
        }
        for name, args in cases.items():
            want = getattr(ref, name + "_encode")(*args).pack(ref)
            ref.seq = (ref.seq + 1) % 256
            assert _FAST[name].frame(mine, *args) == bytes(want), name
    assert mine.seq == ref.seq


def test_dead_uav_reports_status_and_refuses_rtl(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    st[1] = circle_state(circles[1], 0.0, ORIGIN, status="lost")
    st[3] = circle_state(circles[3], 0.0, ORIGIN, status="crashed")
    got = _exchange(tel, gcs, 0.0, st, ticks=1)
    hb = {m.get_srcSystem(): m for m in _of(got, "HEARTBEAT")}
    assert hb[1].system_status == mavlink2.MAV_STATE_FLIGHT_TERMINATION
    assert hb[3].system_status == mavlink2.MAV_STATE_EMERGENCY
    assert hb[2].system_status == mavlink2.MAV_STATE_ACTIVE
    assert not hb[1].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb[2].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    rtl = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH
    got = _exchange(tel, gcs, 0.1, st, gcs.tx.command_long_encode(1, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0))
    (ack,) = _of(got, "COMMAND_ACK")
    assert ack.result == mavlink2.MAV_RESULT_FAILED and tel.poll_commands() == []
    tel.close()
    gcs.close()


def test_udpin_answers_the_gcs_that_calls(tmp_path, circles):
    port = _free_udp_port()
    tel = Telemetry(tmp_path, ORIGIN, [(i, "A") for i in circles], gcs_url=f"udpin:127.0.0.1:{port}")
    tel.on_start(demo_world(ORIGIN, circles))
    st = fleet_states(circles, 0.0, ORIGIN)
    tel.on_tick(0.0, st)  # nobody has called yet: nothing can be sent, nothing raises
    gcs = Gcs()
    gcs.peer = ("127.0.0.1", port)
    gcs.send(gcs.tx.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    time.sleep(0.02)
    got = []
    for k in range(1, 25):
        tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
        time.sleep(0.002)
        got += gcs.drain()
    assert {m.get_srcSystem() for m in _of(got, "HEARTBEAT")} == {1, 2, 3}
    tel.close()
    gcs.close()


def test_realtime_pacer_sleeps_to_sim_time():
    from uavsim.io.telemetry import RealtimePacer

    now = [100.0]
    slept = []

    def sleep(d):
        slept.append(d)
        now[0] += d

    p = RealtimePacer(2.0, clock=lambda: now[0], sleep=sleep)
    p.wait(0.0)
    now[0] += 0.1  # the sim step took 0.1 s of wall time
    p.wait(1.0)  # 1 s of sim at 2x must be shown at wall 100.5
    assert now[0] == pytest.approx(100.5)
    now[0] += 2.0  # a slow step: never sleep to catch up backwards
    assert p.wait(2.0) == 0.0
    assert RealtimePacer(None).wait(5.0) == 0.0
    with pytest.raises(ValueError):
        RealtimePacer(0.0)


def test_remote_gcs_needs_a_non_loopback_listen_address():
    with pytest.raises(MavlinkConfigError, match="listen"):
        MavlinkLink("udpout:192.0.2.10:14550", [1], ORIGIN)
    port = _free_udp_port()
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", port))
    try:
        with pytest.raises(MavlinkConfigError, match="GCS link"):
            MavlinkLink(f"udpin:127.0.0.1:{port}", [1], ORIGIN)  # port already in use
    finally:
        taken.close()


def test_cli_arguments_and_rate_keys(tmp_path):
    import argparse

    from uavsim.io.telemetry import add_cli_arguments

    p = argparse.ArgumentParser()
    add_cli_arguments(p)
    a = p.parse_args(["--gcs", "--realtime", "4", "--no-plots"])
    assert a.gcs == "udpout:127.0.0.1:14550" and a.realtime == 4.0 and a.no_plots
    assert p.parse_args([]).gcs is None
    gcs = Gcs()
    tel = Telemetry(tmp_path, ORIGIN, [(1, "A")], gcs_url=gcs.url, rates_hz={"mavlink": 2.0, "attitude": 8.0})
    r = tel.link.rates_hz
    assert r["heartbeat"] == 1.0 and r["attitude"] == 8.0
    assert all(r[m] == 2.0 for m in ("sys_status", "gps_raw_int", "global_position_int", "vfr_hud"))
    tel.close()
    gcs.close()
    with pytest.raises(MavlinkConfigError):
        Telemetry(tmp_path / "x", ORIGIN, [(1, "A")], rates_hz={"mavlink": 2.0})  # no link to rate


def test_live_mavlink_without_a_run_directory(circles):
    gcs = Gcs()
    tel = Telemetry(None, ORIGIN, [(i, "A") for i in circles], gcs_url=gcs.url)
    tel.on_start(demo_world(ORIGIN, circles))
    for k in range(30):
        tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
        tel.on_event(k * DT, "tick", "x", 1)
    tel.close()
    time.sleep(0.02)
    gcs.drain()
    assert {m.get_srcSystem() for m in _of(gcs.msgs, "GLOBAL_POSITION_INT")} == {1, 2, 3}
    assert tel.mcap_path is None and tel.tlog_path is None and tel.stats["mcap_messages"] == 0
    gcs.close()


def test_fast_stream_path_matches_careful_path_and_handles_nan():
    """The unsigned fast path must emit exactly the bytes of the clamping pymavlink path."""
    circles = fleet_circles(1)
    due = {
        k: True
        for k in ("heartbeat", "sys_status", "gps_raw_int", "global_position_int", "attitude", "vfr_hud")
    }
    fast = MavlinkLink("udpout:127.0.0.1:9", [1], ORIGIN)
    slow = MavlinkLink("udpout:127.0.0.1:9", [1], ORIGIN)
    got_slow: list[bytes] = []
    slow.streams._queue = got_slow.append  # the frames the careful path queues
    rng = np.random.default_rng(11)
    try:
        for k in range(200):
            s = circle_state(circles[1], 0.37 * k, ORIGIN)
            s.yaw_rad = float(rng.uniform(-math.pi, math.pi))
            s.course_rad = float(rng.uniform(-math.pi, math.pi))
            s.vel_enu_mps = rng.normal(0, 40, 3)
            s.fuel_kg = float(rng.uniform(0, 30))
            tb, tu = int(k * 370), k * 370_000
            pk = fast.streams.stream_fast(fast._enc[1], 1, s, due, tb, tu)
            slow.streams.stream_slow(slow._enc[1], 1, s, due, tb, tu)
            assert pk == got_slow, k
            got_slow.clear()
        s.roll_rad = float("nan")
        s.lat_deg = float("nan")
        fast.tick(999.0, {1: s})  # must not raise: falls back to the clamping path
        assert fast.stats.packets_sent > 0
    finally:
        fast.close()
        slow.close()


def test_aircraft_beyond_the_system_ids_are_logged_but_not_on_the_link(tmp_path):
    """A fleet over 250 aircraft: ids 1..250 are MAVLink system ids; the one above them (300)
    is in the MCAP log with its own channel, and the GCS hears nothing from it."""
    circles = {1: fleet_circles(2)[1], 250: fleet_circles(2)[2], 300: fleet_circles(3)[3]}
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    assert tel.unlinked == [300]
    got = []
    for k in range(30):
        tel.on_tick(k * DT, fleet_states(circles, k * DT, ORIGIN))
        tel.on_event(k * DT, "replan", "a re-plan", 300)  # per-UAV text from the unlinked one
        tel.set_mode(300, "RTL")
        tel.set_route(300, [[0.0, 0.0, 500.0], [1000.0, 0.0, 500.0]])
        time.sleep(0.002)
        got += gcs.drain()
    stats = tel.stats
    tel.close()
    gcs.close()
    assert {m.get_srcSystem() for m in _of(got, "HEARTBEAT")} == {1, 250}
    assert stats["mavlink_unlinked_uavs"] == 1
    states = read_states(tmp_path / "run.mcap")
    assert {1, 250, 300} <= set(states) and len(states[300]) > 0
