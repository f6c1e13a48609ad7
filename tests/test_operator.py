"""Operator decisions over MAVLink in a flying mission (mini_raid on JSBSim, issue 13).

A pymavlink GCS on 127.0.0.1 sends its commands from the run's ``on_tick`` hook, so they land
at chosen sim times whatever the machine speed. Checked from the run's own event record:
LOITER on a jammer hands its radar to a reserve (re-allocation) and holds the UAV where it
was; a guided go-to into the no-fly zone is refused with a reason; AUTO gives the UAV back to
the mission; a mission uploaded through the zone is refused, one clear of it becomes the route.
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from uavsim.io.mcap_read import read_events, read_states
from uavsim.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]


class _Gcs:
    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.dest = ("127.0.0.1", port)
        self.tx = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True
        self.msgs: list = []

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.tx), self.dest)
        time.sleep(0.01)  # the link reads its socket at most every 5 ms of wall time

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            self.msgs += self.rx.parse_buffer(data) or []


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def test_loiter_goto_auto_and_upload_in_a_mission(tmp_path):
    from uavsim.core.frames import Origin

    port = _free_port()
    gcs = _Gcs(port)
    origin = Origin(40.10, 98.40, 0.0)
    custom = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    script = {
        40.0: lambda: gcs.send(gcs.tx.heartbeat_encode(6, 8, 0, 0, 0, 3)),
        41.0: lambda: gcs.send(
            gcs.tx.command_long_encode(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, custom, 12, 0, 0, 0, 0, 0)
        ),
        # guided go-to into NFZ1 (x 500..1500, y 450..1250): refused
        50.0: lambda: gcs.send(
            gcs.tx.command_int_encode(
                3,
                1,
                mavlink2.MAV_FRAME_GLOBAL,
                mavlink2.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1,
                1,
                0,
                0,
                *[int(round(v * 1e7)) for v in origin.enu_to_geodetic(1000.0, 850.0, 2000.0)[:2]],
                2000.0,
            )
        ),
        # DO_CHANGE_SPEED: UAV 1 (held by the operator) takes it; striker 5 flies to a
        # coordinated arrival time, so the mission refuses, and the ACK says so (it waits for
        # the mission's answer)
        45.0: lambda: gcs.send(
            gcs.tx.command_long_encode(1, 1, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 34.0, -1, 0, 0, 0, 0)
        ),
        46.0: lambda: gcs.send(
            gcs.tx.command_long_encode(5, 1, mavlink2.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 34.0, -1, 0, 0, 0, 0)
        ),
        60.0: lambda: gcs.send(
            gcs.tx.command_long_encode(1, 1, mavlink2.MAV_CMD_DO_SET_MODE, 0, custom, 10, 0, 0, 0, 0, 0)
        ),
    }
    uploads = {  # sysid -> route ENU [m]: UAV 3 through NFZ1 (refused), UAV 4 clear of it
        3: [(1000.0, 850.0, 2000.0), (2000.0, 900.0, 2000.0)],
        4: [(-2000.0, -2000.0, 2000.0), (-3000.0, -2500.0, 2000.0)],
    }

    def item(sid: int, seq: int):
        lat, lon, h = origin.enu_to_geodetic(*([-5000.0, 0.0, 2000.0] if seq == 0 else uploads[sid][seq - 1]))
        return gcs.tx.mission_item_int_encode(
            sid,
            1,
            seq,
            mavlink2.MAV_FRAME_GLOBAL_INT,
            16,
            0,
            1,
            0,
            0,
            0,
            0,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            h,
        )

    script[62.0] = lambda: gcs.send(gcs.tx.mission_count_encode(3, 1, 3, 0))
    script[66.0] = lambda: gcs.send(gcs.tx.mission_count_encode(4, 1, 3, 0))
    done: set[float] = set()
    answered: set[tuple[int, int]] = set()

    def on_tick(t: float, fleet) -> None:
        gcs.drain()
        for m in gcs.msgs:
            if m.get_type() == "MISSION_REQUEST_INT" and (m.get_srcSystem(), m.seq) not in answered:
                answered.add((m.get_srcSystem(), m.seq))
                gcs.send(item(m.get_srcSystem(), m.seq))
        for ts, act in script.items():
            if t >= ts and ts not in done:
                done.add(ts)
                act()

    out = tmp_path / "run"
    summary = run_scenario(
        ROOT / "scenarios" / "mini_raid.toml",
        out_dir=out,
        overrides={"duration_s": 92.0},
        gcs_url=f"udpin:127.0.0.1:{port}",
        on_tick=on_tick,
    )
    gcs.drain()
    gcs.sock.close()
    acks = [(m.get_srcSystem(), m.command, m.result) for m in gcs.msgs if m.get_type() == "COMMAND_ACK"]
    assert (1, mavlink2.MAV_CMD_DO_SET_MODE, 0) in acks
    ev = read_events(out / "run.mcap")
    text = [(round(e["t_s"], 1), e["kind"], e["uav_id"], e["text"]) for e in ev]
    speed = mavlink2.MAV_CMD_DO_CHANGE_SPEED
    assert [a for a in acks if a[1] == speed] == [
        (1, speed, mavlink2.MAV_RESULT_ACCEPTED),
        (5, speed, mavlink2.MAV_RESULT_DENIED),
    ], (acks, [x for x in text if x[2] == 5])
    assert any(x[1] == "operator_refused" and x[2] == 5 and "speed change refused" in x[3] for x in text)
    # LOITER on jammer 1: a reserve takes over its radar, and UAV 1 holds near where it was
    takeover = [
        x for x in text if x[1] == "reallocation" and "takes over jamming" in x[3] and "from UAV 1" in x[3]
    ]
    assert takeover and 40.0 <= takeover[0][0] <= 43.0, text
    assert any(x[1] == "operator" and x[2] == 1 and "holds" in x[3] for x in text)
    # the go-to into the no-fly zone is refused, naming it
    assert any(x[1] == "operator_refused" and x[2] == 3 and "NFZ1" in x[3] for x in text), text
    # AUTO: back under mission control
    assert any(x[1] == "operator" and x[2] == 1 and "back under mission control" in x[3] for x in text)
    # while held (41..60 s) UAV 1 stayed within its loiter circle of where it was told to hold
    s1 = read_states(out / "run.mcap")[1]
    t = s1["t_s"]
    k0 = int(np.searchsorted(t, 41.2))
    held = (t > 48.0) & (t < 60.0)
    p = s1["pos_enu_m"]
    d = np.hypot(*(p[held, :2] - p[k0, :2]).T)
    assert d.max() < 2 * 700.0 + 200.0  # loiter radius 700 m (mini_raid's orbit radius)
    # uploads: through the no-fly zone refused with a reason, clear of it flown
    mack = {m.get_srcSystem(): m.type for m in gcs.msgs if m.get_type() == "MISSION_ACK"}
    assert mack == {3: mavlink2.MAV_MISSION_DENIED, 4: mavlink2.MAV_MISSION_ACCEPTED}, mack
    refused = [m.text for m in gcs.msgs if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == 3]
    assert any("Mission refused" in x and "NFZ1" in x for x in refused), refused
    assert any(x[1] == "operator" and x[2] == 4 and "uploaded route" in x[3] for x in text), text
    p4 = read_states(out / "run.mcap")[4]
    late = p4["t_s"] > 85.0
    gap = np.hypot(*(p4["pos_enu_m"][late, :2] - np.array([-2000.0, -2000.0])).T)
    assert np.all(np.diff(gap) < 0.0)  # closing on the first uploaded waypoint (after its turn)
    assert summary["events"].get("operator", 0) >= 2
