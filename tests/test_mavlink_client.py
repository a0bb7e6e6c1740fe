"""A client this project did not write drives the running board: pymavlink's generic
ground-station tools (mavutil connection, param_fetch_all, mavparm.MAVParmDict.mavset,
arducopter_arm / motors_armed), and MAVProxy when it is installed. They list the parameters,
set one, read it back and arm, exactly as a user pointing a ground station at the board does
(README: "MAVProxy and QGroundControl")."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from afsmc.transport.base import BoardProcess, find_board_binary
from afsmc.transport.mavlink_udp import free_udp_port
from afsmc import params

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def running_board(tmp_path):
    subprocess.run(["make", "-s", "build/host/thruster-board"], cwd=ROOT, check=True)
    binary = find_board_binary(ROOT / "build" / "host" / "thruster-board")
    port = free_udp_port()
    proc = BoardProcess(binary, ["--mavlink", f"udp:127.0.0.1:{port}"],
                        stderr_path=tmp_path / "board.stderr")
    time.sleep(0.2)
    yield port, binary
    assert proc.stop() == 0, proc.stderr_text()


def test_pymavlink_ground_station_tools_list_set_read_back_and_arm(running_board):
    from pymavlink import mavparm, mavutil

    port, binary = running_board
    table = params.table()
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                   source_component=190, dialect="common")
    try:
        # a udpout link announces itself; the board answers whoever last sent to it. Announce
        # until it answers: on a loaded machine the board may not have bound its port yet.
        hb = None
        deadline = time.time() + 10
        while hb is None and time.time() < deadline:
            m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                 mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = m.wait_heartbeat(timeout=1)
        assert hb is not None and hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
        assert (m.target_system, hb.get_srcComponent()) == (1, 1)

        # list
        m.param_fetch_all()
        deadline = time.time() + 5
        while len(m.params) < len(table) and time.time() < deadline:
            m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        assert set(m.params) == {p.name for p in table}
        assert m.params["CTL_GAMMA"] == 150.0

        # set, with pymavlink's own set-and-confirm tool, then read back
        parms = mavparm.MAVParmDict()
        assert parms.mavset(m, "CTL_GAMMA", 120.0, retries=3)
        m.param_fetch_one("CTL_GAMMA")
        pv = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=2,
                          condition="PARAM_VALUE.param_id=='CTL_GAMMA'")
        assert pv is not None and pv.param_value == 120.0

        # arm
        m.arducopter_arm()
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        deadline = time.time() + 3
        while not m.motors_armed() and time.time() < deadline:
            m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        assert m.motors_armed()
    finally:
        m.close()


def _mavproxy() -> str | None:
    exe = os.environ.get("AFSMC_MAVPROXY") or shutil.which("mavproxy.py")
    if exe is None:
        cand = Path(sys.executable).parent / "mavproxy.py"
        exe = str(cand) if cand.exists() else None
    return exe


def test_mavproxy_lists_sets_and_arms(running_board, tmp_path):
    exe = _mavproxy()
    if exe is None:
        pytest.skip("MAVProxy is not installed (it pulls opencv and vtk: not a project "
                    "dependency); set AFSMC_MAVPROXY=/path/to/mavproxy.py to run this test")
    port, _ = running_board
    script = ("param fetch\n", None, 3.0, "param show CTL_GAMMA\n", "param set CTL_GAMMA 110\n",
              None, 1.5, "param show CTL_GAMMA\n", "arm throttle\n", None, 2.0)
    log = open(tmp_path / "mavproxy.out", "w")
    p = subprocess.Popen([exe, f"--master=udpout:127.0.0.1:{port}", "--source-system=255",
                          "--no-state"], stdin=subprocess.PIPE, stdout=log,
                         stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    try:
        time.sleep(2.0)
        for item in script:
            if isinstance(item, str):
                p.stdin.write(item)
                p.stdin.flush()
            elif isinstance(item, float):
                time.sleep(item)
        p.stdin.close()  # MAVProxy exits at the end of its input
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        log.close()
    out = (tmp_path / "mavproxy.out").read_text(errors="replace")
    # `param show` answers "CTL_GAMMA   150.0" before the set and "CTL_GAMMA   110.0" after
    shown = re.findall(r"CTL_GAMMA\s+([0-9.]+)", out)
    assert [float(v) for v in shown] == [150.0, 110.0], out[-2000:]
    assert "COMPONENT_ARM_DISARM: ACCEPTED" in out, out[-2000:]
