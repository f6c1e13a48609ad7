"""Issue 13 link semantics against pymavlink as the reference client (decoding, mode table).

Modes are read back with pymavlink's own ArduPlane table (``mavutil.mode_string_v10``), the
one MAVProxy uses; geodetic <-> ENU through :class:`Origin` (tested elsewhere against pyproj).
"""

from __future__ import annotations

import hashlib
import socket
import struct
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from test_mavlink import ORIGIN, Gcs, _exchange, _of, _telemetry

from uavsim.io.mavlink_link import GcsCommand, MavlinkLink
from uavsim.io.mavlink_wire import GuardedMAVLink, signing_timestamp_now, statustext_chunks
from uavsim.io.synth import fleet_circles, fleet_states
from uavsim.io.telemetry import Telemetry


@pytest.fixture
def circles():
    return fleet_circles(3)


def _cmd(gcs: Gcs, sid: int, command: int, *p: float):
    p = tuple(p) + (0.0,) * (7 - len(p))
    return gcs.tx.command_long_encode(sid, 1, command, 0, *p)


def _hb_modes(msgs) -> dict[int, str]:
    return {m.get_srcSystem(): mavutil.mode_string_v10(m) for m in _of(msgs, "HEARTBEAT")}


def test_arduplane_modes_and_mode_changes(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    got = _exchange(tel, gcs, 0.0, st)
    (hb,) = _of(got, "HEARTBEAT", 1)
    assert hb.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == mavlink2.MAV_TYPE_FIXED_WING
    assert _hb_modes(got) == {1: "AUTO", 2: "AUTO", 3: "AUTO"}
    need = (
        mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
    )
    assert hb.base_mode & need == need and not hb.base_mode & mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    custom = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    # DO_SET_MODE LOITER (12) for UAV 2, SET_MODE GUIDED (15) for UAV 3
    got = _exchange(tel, gcs, 0.1, st, _cmd(gcs, 2, mavlink2.MAV_CMD_DO_SET_MODE, custom, 12))
    (ack,) = _of(got, "COMMAND_ACK", 2)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    got = _exchange(tel, gcs, 0.2, st, gcs.tx.set_mode_encode(3, custom, 15))
    (ack,) = _of(got, "COMMAND_ACK", 3)
    assert ack.command == mavlink2.MAVLINK_MSG_ID_SET_MODE and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert tel.poll_commands() == [GcsCommand(2, "loiter"), GcsCommand(3, "guided")]
    got = _exchange(tel, gcs, 1.0, st, ticks=1)
    assert _hb_modes(got) == {1: "AUTO", 2: "LOITER", 3: "GUIDED"}
    hb3 = _of(got, "HEARTBEAT", 3)[0]
    assert hb3.base_mode & mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    # modes we do not fly are denied, a base mode without the custom flag is unsupported
    got = _exchange(tel, gcs, 1.1, st, _cmd(gcs, 1, mavlink2.MAV_CMD_DO_SET_MODE, custom, 0))  # MANUAL
    assert _of(got, "COMMAND_ACK", 1)[0].result == mavlink2.MAV_RESULT_DENIED
    assert any("MANUAL" in m.text for m in _of(got, "STATUSTEXT", 1))
    got = _exchange(tel, gcs, 1.1, st, _cmd(gcs, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, 11))
    assert _of(got, "COMMAND_ACK", 1)[0].result == mavlink2.MAV_RESULT_UNSUPPORTED
    # RTL through DO_SET_MODE, then AUTO resumes
    _exchange(tel, gcs, 1.2, st, _cmd(gcs, 1, mavlink2.MAV_CMD_DO_SET_MODE, custom, 11))
    _exchange(tel, gcs, 1.3, st, _cmd(gcs, 2, mavlink2.MAV_CMD_DO_SET_MODE, custom, 10))
    assert [(c.sysid, c.kind) for c in tel.poll_commands()] == [(1, "rtl"), (2, "auto")]
    got = _exchange(tel, gcs, 2.0, st, ticks=1)
    assert _hb_modes(got) == {1: "RTL", 2: "AUTO", 3: "GUIDED"}
    # the mission layer may overrule (e.g. a refused go-to): the mode it sets is what is shown
    tel.set_mode(3, "LOITER")
    got = _exchange(tel, gcs, 3.0, st, ticks=1)
    assert _hb_modes(got)[3] == "LOITER"
    tel.close()
    gcs.close()


def test_reposition_guided_item_and_change_speed(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    lat, lon = ORIGIN.lat_deg + 0.01, ORIGIN.lon_deg - 0.02
    home_alt = tel.link._home_alt[1]
    rel = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    msg = gcs.tx.command_int_encode(
        1, 1, rel, mavlink2.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 300.0
    )
    got = _exchange(tel, gcs, 0.1, st, msg)
    assert _of(got, "COMMAND_ACK", 1)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    (c,) = tel.poll_commands()
    want = ORIGIN.geodetic_to_enu(int(lat * 1e7) / 1e7, int(lon * 1e7) / 1e7, 300.0 + home_alt)
    assert c.kind == "goto" and np.allclose(c.params, want, atol=0.01)
    # MAVProxy's "guided LAT LON ALT": a MISSION_ITEM_INT with current = 2
    item = gcs.tx.mission_item_int_encode(
        2, 1, 0, rel, mavlink2.MAV_CMD_NAV_WAYPOINT, 2, 0, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 250.0
    )
    got = _exchange(tel, gcs, 0.2, st, item)
    assert _of(got, "MISSION_ACK", 2)[0].type == mavlink2.MAV_MISSION_ACCEPTED
    (c,) = tel.poll_commands()
    assert c.sysid == 2 and c.kind == "goto"
    got = _exchange(tel, gcs, 1.0, st, ticks=1)
    assert _hb_modes(got) == {1: "GUIDED", 2: "GUIDED", 3: "AUTO"}
    # DO_CHANGE_SPEED: param2 airspeed [m/s]; -1 = no change; absurd speeds denied at once
    got = _exchange(tel, gcs, 1.1, st, _cmd(gcs, 3, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 1e6, -1))
    assert _of(got, "COMMAND_ACK", 3)[0].result == mavlink2.MAV_RESULT_DENIED
    got = _exchange(tel, gcs, 1.1, st, _cmd(gcs, 3, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, -1, -1))
    assert _of(got, "COMMAND_ACK", 3)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    # a plausible speed: the ACK waits for the mission's answer (it may refuse: formation, t_a)
    got = _exchange(tel, gcs, 1.1, st, _cmd(gcs, 3, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 42.0, -1))
    assert not _of(got, "COMMAND_ACK", 3)
    (c,) = tel.poll_commands()
    assert c == GcsCommand(3, "speed", (42.0,)) and c.ack_token
    tel.resolve(c, True)
    got = _exchange(tel, gcs, 1.2, st, ticks=1)
    assert _of(got, "COMMAND_ACK", 3)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    _exchange(tel, gcs, 1.3, st, _cmd(gcs, 2, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 30.0, -1))
    (c,) = tel.poll_commands()
    tel.resolve(c, False)
    tel.resolve(c, False)  # answered once only
    got = _exchange(tel, gcs, 1.4, st, ticks=1)
    assert [a.result for a in _of(got, "COMMAND_ACK", 2)] == [mavlink2.MAV_RESULT_DENIED]
    assert tel.link.stats.commands_refused == 1
    tel.close()
    gcs.close()


def test_home_version_landed_state_ftp_and_health(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    got = []
    for k in range(25):  # 5 s of sim: HOME_POSITION streams at 0.2 Hz
        got += _exchange(tel, gcs, k * 0.2, fleet_states(circles, k * 0.2, ORIGIN), ticks=1)
    assert _of(got, "HOME_POSITION", 2) and len(_of(got, "EXTENDED_SYS_STATE", 2)) == 5
    assert _of(got, "EXTENDED_SYS_STATE", 2)[0].landed_state == mavlink2.MAV_LANDED_STATE_IN_AIR
    # SYS_STATUS: no sensor present-and-enabled but unhealthy (a GCS would report a failure,
    # e.g. a geofence breach)
    for s in _of(got, "SYS_STATUS"):
        assert s.onboard_control_sensors_enabled & ~s.onboard_control_sensors_health == 0
        assert not s.onboard_control_sensors_present & mavlink2.MAV_SYS_STATUS_GEOFENCE
    # on request: MAV_CMD_GET_HOME_POSITION and REQUEST_MESSAGE
    base = np.array(tel.link.origin.geodetic_to_enu(*tel.link.missions.missions[2].home))
    got = _exchange(tel, gcs, 5.0, st, _cmd(gcs, 2, mavlink2.MAV_CMD_GET_HOME_POSITION))
    home = _of(got, "HOME_POSITION", 2)[-1]
    assert _of(got, "COMMAND_ACK", 2)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    lat, lon, h = ORIGIN.enu_to_geodetic(*base)
    assert (home.latitude, home.longitude) == (round(lat * 1e7), round(lon * 1e7))
    assert home.altitude == round(h * 1000.0) and home.x == pytest.approx(base[0], abs=0.01)
    got = _exchange(tel, gcs, 5.1, st, _cmd(gcs, 2, mavlink2.MAV_CMD_REQUEST_MESSAGE, 148))
    (ver,) = _of(got, "AUTOPILOT_VERSION", 2)
    assert ver.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert ver.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    got = _exchange(tel, gcs, 5.1, st, _cmd(gcs, 2, mavlink2.MAV_CMD_REQUEST_MESSAGE, 242))
    assert _of(got, "HOME_POSITION", 2) and _of(got, "COMMAND_ACK", 2)[0].result == 0
    # FTP (MAVProxy asks for @PARAM/param.pck first): a NAK comes back at once
    req = struct.pack("<HBBBBBBI", 7, 0, 4, 20, 0, 0, 0, 0) + b"@PARAM/param.pck"  # OpenFileRO
    got = _exchange(
        tel, gcs, 5.2, st, gcs.tx.file_transfer_protocol_encode(0, 2, 1, list(req.ljust(251, b"\0")))
    )
    (ftp,) = _of(got, "FILE_TRANSFER_PROTOCOL", 2)
    seq, _sess, opcode, size, req_op = struct.unpack_from("<HBBBB", bytes(ftp.payload))
    assert (seq, opcode, size, req_op) == (8, 129, 1, 4) and bytes(ftp.payload)[12] != 0
    tel.close()
    gcs.close()


def test_statustext_severity_chunks_and_mission_wide_events(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    long = "UAVs 1 and 2 12.3 m apart (threshold 20.0 m) during the layered join — check the slots"
    tel.on_event(0.1, "separation", long, 1)
    tel.on_event(0.1, "allocation", "strikers: UAV 5 -> T1, UAV 6 -> T2; objective 0.40", None)
    tel.on_event(0.1, "uav_lost", "UAV 3 lost: weapon site W1", 3)
    got = _exchange(tel, gcs, 0.1, st)
    texts = _of(got, "STATUSTEXT")
    sep = [m for m in texts if m.get_srcSystem() == 1 and m.severity == mavlink2.MAV_SEVERITY_WARNING]
    assert len(sep) >= 2 and len({m.id for m in sep}) == 1 and sep[0].id != 0
    assert [m.chunk_seq for m in sep] == list(range(len(sep)))
    whole = b"".join(_payload(m)[1:51].rstrip(b"\0") for m in sep)  # raw bytes: pymavlink decodes per chunk
    assert whole.decode("utf-8") == f"separation: {long}"
    alloc = [m for m in texts if "allocation" in m.text]
    assert alloc and alloc[0].get_srcSystem() == 1 and alloc[0].severity == mavlink2.MAV_SEVERITY_NOTICE
    lost = [m for m in texts if m.get_srcSystem() == 3]
    assert lost and lost[0].severity == mavlink2.MAV_SEVERITY_CRITICAL
    tel.close()
    gcs.close()


def test_statustext_chunking_never_splits_a_character():
    text = "é" * 60  # 120 bytes
    chunks = statustext_chunks(text)
    assert all(len(c) <= 50 for c in chunks) and b"".join(chunks).decode() == text
    assert statustext_chunks("x" * 100)[-1] == b""  # an exact multiple ends with an empty chunk
    assert statustext_chunks("short") == [b"short"]


def _payload(m) -> bytes:
    """The wire payload of a received message (MAVLink 2 header is 10 bytes)."""
    buf = bytes(m.get_msgbuf())
    return buf[10 : 10 + buf[1]]


def _mission_current(msgs, sid):
    """(seq, total, mission_id) of MISSION_CURRENT, the extension fields read from the raw payload."""
    out = []
    for m in _of(msgs, "MISSION_CURRENT", sid):
        raw = _payload(m).ljust(18, b"\0")
        seq, total, _state, _mode, mid = struct.unpack_from("<HHBBI", raw)
        out.append((seq, total, mid))
    return out


def test_replan_bumps_mission_id_and_progress_is_reported(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    got = _exchange(tel, gcs, 0.0, st)
    mc = _mission_current(got, 2)
    assert mc, "MISSION_CURRENT is streamed"
    mid0 = mc[-1][2]
    here = st[2].pos_enu_m
    route = [here + [50.0, 0.0, 0.0], here + [3000.0, 0.0, 0.0], here + [6000.0, 0.0, 0.0]]
    tel.set_route(2, route)  # a re-plan: announced at once with a new mission id
    got = _exchange(tel, gcs, 0.05, st, ticks=1)
    mc = _mission_current(got, 2)
    assert mc and mc[0][2] != mid0 and mc[0][1] == 4  # home + 3 items
    cnt = _of(_exchange(tel, gcs, 0.05, st, gcs.tx.mission_request_list_encode(2, 1, 0)), "MISSION_COUNT", 2)
    assert cnt[0].count == 4 and struct.unpack_from("<I", _payload(cnt[0]).ljust(9, b"\0"), 5)[0] == mc[0][2]
    # the UAV is within the acceptance radius of item 1: MISSION_ITEM_REACHED 1, current -> 2
    got = _exchange(tel, gcs, 0.2, st, ticks=2)
    assert [m.seq for m in _of(got, "MISSION_ITEM_REACHED", 2)] == [1]
    assert _mission_current(got, 2)[-1][0] == 2
    # a further re-plan keeps the reached item and replaces the rest
    tel.set_route(2, [here + [4000.0, 500.0, 0.0]])
    assert len(tel.link.mission(2)) == 2
    tel.close()
    gcs.close()


def _upload(tel, gcs, st, sid, pts_geo, t=0.0):
    """Upload home + points as GLOBAL_INT waypoints; returns every message received."""
    home = tel.link.missions.missions[sid].home
    items = [home, *pts_geo]
    got = _exchange(tel, gcs, t, st, gcs.tx.mission_count_encode(sid, 1, len(items), 0))
    for _ in range(len(items) + 1):
        reqs = _of(got, "MISSION_REQUEST_INT", sid)
        if not reqs:
            break
        seq = reqs[-1].seq
        lat, lon, alt = items[seq]
        item = gcs.tx.mission_item_int_encode(
            sid,
            1,
            seq,
            mavlink2.MAV_FRAME_GLOBAL_INT,
            mavlink2.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            alt,
        )
        got = _exchange(tel, gcs, t, st, item)
        if _of(got, "MISSION_ACK", sid):
            return got
    return got


def test_mission_upload_accepted_or_refused_by_the_validator(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    tel.link.validator = lambda sid, pts: (
        "leg 2 enters no-fly zone NFZ-A" if np.any(pts[:, 0] > 5000.0) else None
    )
    enu = [(1000.0, 200.0, 600.0), (2000.0, -300.0, 650.0)]
    geo = [ORIGIN.enu_to_geodetic(*p) for p in enu]
    got = _upload(tel, gcs, st, 1, geo)
    (ack,) = _of(got, "MISSION_ACK", 1)
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED
    (c,) = tel.poll_commands()
    assert c.kind == "mission" and np.allclose(c.points, enu, atol=0.05)
    assert np.allclose([ORIGIN.geodetic_to_enu(*p) for p in tel.link.mission(1)], enu, atol=0.05)
    # into the no-fly zone: refused with a clear STATUSTEXT, nothing changes
    bad = [ORIGIN.enu_to_geodetic(*p) for p in [(1000.0, 0.0, 600.0), (9000.0, 0.0, 600.0)]]
    got = _upload(tel, gcs, st, 1, bad)
    assert _of(got, "MISSION_ACK", 1)[0].type == mavlink2.MAV_MISSION_DENIED
    txt = [m.text for m in _of(got, "STATUSTEXT", 1)]
    assert any("Mission refused" in t and "NFZ-A" in t for t in txt), txt
    assert tel.poll_commands() == []
    assert np.allclose([ORIGIN.geodetic_to_enu(*p) for p in tel.link.mission(1)], enu, atol=0.05)
    tel.close()
    gcs.close()


def test_param_set_takes_effect(tmp_path, circles):
    gcs = Gcs()
    tel = _telemetry(tmp_path, gcs, circles)
    box = {"gain": 0.01}

    def set_gain(v: float) -> float:
        if v > 1.0:
            raise ValueError("too large")
        box["gain"] = v
        return v

    tel.link.add_param(1, "GD_K_XTRACK", box["gain"], set_gain)
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    got = _exchange(tel, gcs, 0.0, st, gcs.tx.param_set_encode(1, 1, b"GD_K_XTRACK", 0.02, 9))
    (pv,) = _of(got, "PARAM_VALUE", 1)
    assert pv.param_value == pytest.approx(0.02, rel=1e-6) and box["gain"] == pytest.approx(0.02, rel=1e-6)
    got = _exchange(tel, gcs, 0.0, st, gcs.tx.param_set_encode(1, 1, b"GD_K_XTRACK", 5.0, 9))
    assert _of(got, "PARAM_VALUE", 1)[0].param_value == pytest.approx(
        0.02, rel=1e-6
    )  # refused: old value stands
    assert any("refused" in m.text for m in _of(got, "STATUSTEXT", 1))
    got = _exchange(tel, gcs, 0.0, st, gcs.tx.param_set_encode(1, 1, b"SYSID_THISMAV", 9.0, 9))
    assert _of(got, "PARAM_VALUE", 1)[0].param_value == 1.0  # read-only
    # a telemetry rate written in flight changes the stream at once (5 Hz -> 1 Hz)
    _exchange(tel, gcs, 0.0, st, gcs.tx.param_set_encode(2, 1, b"TELEM_POS_HZ", 1.0, 9))
    got = []
    for k in range(1, 41):
        got += _exchange(tel, gcs, 1.0 + k * 0.05, st, ticks=1)
    assert 2 <= len(_of(got, "GLOBAL_POSITION_INT", 3)) <= 3  # 1 Hz over 2 s (5 Hz would be 10)
    tel.close()
    gcs.close()


def _tcp_read_until(sock: socket.socket, parser, want: str, timeout_s: float = 5.0, tick=None) -> list:
    msgs, t_end = [], time.monotonic() + timeout_s
    sock.settimeout(0.05)
    while time.monotonic() < t_end:
        if tick is not None:
            tick()
        try:
            data = sock.recv(65535)
        except TimeoutError:
            continue
        msgs += parser.parse_buffer(data) or []
        if any(m.get_type() == want for m in msgs):
            return msgs
    return msgs


def test_tcp_listen_tcp_connect_and_udp_at_once(circles):
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)  # a GCS listening for our "tcp:"
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    gcs_port = srv.getsockname()[1]
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    probe.bind(("127.0.0.1", 0))
    tcpin_port = probe.getsockname()[1]
    probe.close()
    udp = Gcs()
    link = MavlinkLink(
        [f"tcpin:127.0.0.1:{tcpin_port}", f"tcp:127.0.0.1:{gcs_port}", udp.url], list(circles), ORIGIN
    )
    t = [0.0]

    def tick():
        t[0] += 0.05
        link._last_poll = -1e9
        link.tick(t[0], fleet_states(circles, t[0], ORIGIN))

    try:
        cli = socket.create_connection(("127.0.0.1", tcpin_port), timeout=2.0)  # a GCS connecting to us
        srv.settimeout(5.0)
        for _ in range(40):
            tick()
        conn, _ = srv.accept()
        for sock in (cli, conn):
            msgs = _tcp_read_until(sock, mavlink2.MAVLink(None), "GLOBAL_POSITION_INT", tick=tick)
            assert {m.get_srcSystem() for m in msgs if m.get_type() == "HEARTBEAT"} >= {1}
        time.sleep(0.02)
        assert _of(udp.drain(), "GLOBAL_POSITION_INT")
        # a command over the TCP connection we accepted is answered there
        tx = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        cli.sendall(
            tx.command_long_encode(2, 1, mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0).pack(
                tx
            )
        )
        msgs = _tcp_read_until(cli, mavlink2.MAVLink(None), "COMMAND_ACK", tick=tick)
        assert [m.result for m in msgs if m.get_type() == "COMMAND_ACK"] == [0]
        assert [(c.sysid, c.kind) for c in link.take_commands()] == [(2, "rtl")]
        # the GCS we connected to goes away: the link keeps running and reconnects later
        conn.close()
        cli.close()
        for _ in range(20):
            tick()
        assert link.stats.packets_sent > 0
    finally:
        link.close()
        srv.close()
        udp.close()


def _forged(key_wrong: bytes, ts: int, sysid=255, comp=190) -> bytes:
    enc = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=comp)
    enc.signing.secret_key = key_wrong
    enc.signing.sign_outgoing = True
    enc.signing.link_id = 0
    enc.signing.timestamp = ts
    return enc.command_long_encode(1, 1, mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0).pack(
        enc
    )


def _signed_cmd(key: bytes) -> bytes:
    enc = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    enc.signing.secret_key = key
    enc.signing.sign_outgoing = True
    enc.signing.link_id = 0
    enc.signing.timestamp = signing_timestamp_now()
    return enc.command_long_encode(1, 1, mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0).pack(
        enc
    )


def _accepts_after_forgery(parser) -> bool:
    parser.robust_parsing = True
    key = hashlib.sha256(b"right").digest()
    parser.signing.secret_key = key
    parser.signing.timestamp = signing_timestamp_now()
    parser.signing.allow_unsigned_callback = lambda *_: False
    year = 365 * 24 * 3600 * 100_000
    forged = _forged(hashlib.sha256(b"wrong").digest(), signing_timestamp_now() + year)
    assert [m.get_type() for m in parser.parse_buffer(forged)] == ["BAD_DATA"]
    good = parser.parse_buffer(_signed_cmd(key)) or []
    return [m.get_type() for m in good] == ["COMMAND_LONG"]


def test_forged_future_packet_does_not_lock_the_signing_stream_out():
    """Issue 16: plain pymavlink records the forged packet's timestamp, then refuses the real GCS."""
    assert not _accepts_after_forgery(mavlink2.MAVLink(None))  # the reference shows the defect
    assert _accepts_after_forgery(GuardedMAVLink(None))


def test_signed_link_keeps_accepting_the_gcs_after_a_forgery(tmp_path, circles):
    key = hashlib.sha256(b"right").digest()
    (tmp_path / "key").write_bytes(key)
    gcs = Gcs(key=key, sign=True)
    tel = Telemetry(
        tmp_path, ORIGIN, [(i, "A") for i in circles], gcs_url=gcs.url, signing_key_file=tmp_path / "key"
    )
    st = fleet_states(circles, 0.0, ORIGIN)
    _exchange(tel, gcs, 0.0, st)
    year = 365 * 24 * 3600 * 100_000
    gcs.sock.sendto(_forged(hashlib.sha256(b"wrong").digest(), signing_timestamp_now() + year), gcs.peer)
    got = _exchange(tel, gcs, 0.1, st, gcs.tx.command_long_encode(1, 1, 20, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [a.result for a in _of(got, "COMMAND_ACK", 1)] == [mavlink2.MAV_RESULT_ACCEPTED]
    assert tel.link.stats.rejected_unsigned == 1
    tel.close()
    gcs.close()


def test_fast_extended_mission_current_equals_pymavlink_plus_extensions():
    """The 1 Hz MISSION_CURRENT skips pymavlink; its bytes equal pymavlink's framing of the same payload."""
    from uavsim.io.mavlink_wire import FAST, mission_current_msg

    if "mission_current" not in FAST:
        pytest.skip("fastcrc not installed: pymavlink path only")
    ref = mavlink2.MAVLink(None, srcSystem=4, srcComponent=1)
    mine = mavlink2.MAVLink(None, srcSystem=4, srcComponent=1)
    for k in range(20):
        msg = mission_current_msg(k, 30, 2, 1, 1000 + k)
        want = msg.pack(ref)
        ref.seq = (ref.seq + 1) % 256
        assert FAST["mission_current"].frame_payload(mine, msg._payload) == bytes(want)
